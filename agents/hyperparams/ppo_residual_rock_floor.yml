# ppo_residual_rock.yml with the training reward floored at -4 per step and twice the
# rollout per update (n_steps 512: 4,096 env steps, minibatches of 512).  Why: in the
# first run of ppo_residual_rock.yml (seeds 0 and 1, 2026-12-14) the eval SI improved
# (0.90 -> 0.52 at 75 k and 0.40 at 275 k env steps) and then drifted back to 0.65-0.78
# by 575 k; the value function never fitted (explained variance mostly < 0) because a
# few bouncing rigs of the wide box (SI 15-50 at low feed set-points) returned 10^2-10^3
# times a typical episode.  The floor (env_wrapper agents.rl.zoo.RewardFloorWrapper; in
# train.py agents.rl.training.RewardFloor) caps such steps at an SI integrand of 4;
# evaluation and the benchmark use the true SI.  Same base, box, eval block and held-out set (agents.bench.protocol.HELD_OUT, not seen) as ppo_residual_rock.yml.
#   python scripts/train.py --algo ppo --config agents/hyperparams/ppo_residual_rock_floor.yml --out runs/ppo_residual_rock_floor
# Selection rule, fixed before any result on HELD_OUT: the shipped full-observation policy
# is the best.* (lowest eval-block mean SI) of the runs of this file -- seeds 0 and 1 at
# 1 M env steps (--seed 0|1) and seed 0 at 2 M (--timesteps 2000000) -- and only that
# policy is then scored on HELD_OUT, once, by the benchmark.
DrillString-v0:
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true, gamma: 0.99}
  env_wrapper:
    - agents.rl.zoo.ResidualWrapper:
        base: soft_torque_absorber
        base_kw: {absorber_kw: {k_pct: 0.3, c_pct: 100.0}}
        scale: 0.3
    - agents.rl.zoo.RewardFloorWrapper: {floor: -4.0}
  learning_rate: lin_3e-4
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-1.0)"
  env_kwargs:
    obs: full
    action_set: full
    episode_s: 20.0
    start: steady
    randomize:
      wd_rpm: [80.0, 170.0]
      vd_mm_s: [4.0, 10.0]
      eps_mpa: [30.0, 90.0]
      sigma_mpa: [30.0, 90.0]
      ln_mm: [0.5, 2.6]
project:
  eval:
    freq: 25000
    episode_s: 20.0
    n_episodes: 1
    scenarios: [critical, hard_rock, low_speed, "wd_rpm=160,vd_mm_s=8",
                "eps_mpa=85,sigma_mpa=85", "eps_mpa=70,sigma_mpa=70,ln_mm=2"]
  checkpoint_freq: 100000
