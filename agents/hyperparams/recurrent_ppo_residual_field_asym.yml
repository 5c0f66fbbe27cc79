# Recurrent PPO with an asymmetric actor-critic on the field track (agents.rl.asymmetric):
# the config of recurrent_ppo_residual_field.yml (same base soft_torque_fixed, scale, box,
# reward floor, eval block, budget), with `privileged: true` in the project mapping: in
# training the critic (its own LSTM) also sees the exact full-state observation, the actor
# only the field observation (noisy surface signals, late 8-bit MWD frames, mwd_age); the
# deployed policy reads the field observation alone.  Pinto et al. 2018 (arXiv:1710.06542).
# The one change against recurrent_ppo_residual_field (an ablation at equal budget):
#   python scripts/train.py --algo recurrent_ppo --config agents/hyperparams/recurrent_ppo_residual_field_asym.yml --timesteps 200000 --seed S --out runs/recurrent_ppo_residual_field_asym_sS
# Selection rule, fixed before any result on a held-out set: seeds 0, 1, 2 on the 200 k
# schedule (the linear learning rate over 200 k, as the symmetric runs), each stopped after
# its 50 k evaluation; each seed's best.* (lowest eval-block mean SI over the evaluations at
# 0, 25 and 50 k) is shipped and the field track pools the three.  The first rule stopped
# at 100 k; it was cut to 50 k on 2026-12-25 after the 25 k and 50 k evaluations of seeds
# 0 and 1 and the 25 k one of seed 2 (eval block only, no held-out run), because three runs
# at once made 11-17 env steps/s each and 100 k could not finish in the session.  The
# symmetric pool's shipped checkpoints came at 25 k, 0 and 50 k env steps, so the same rule
# (best of the first 50 k of the 200 k schedule) ships the same symmetric policies: the two
# pools are compared at equal budgets.  RL Zoo reads no project keys: from this
# file it trains the symmetric policy.
# Result (2026-12-25, three runs at once on 2 cores, 11-24 env steps/s each): eval-block
# mean SI at 0 / 25 k / 50 k env steps -- seed 0: 0.441 / 0.558 / 0.581 (shipped: the
# initial policy, i.e. the base and a near-zero residual); seed 1: 0.444 / 0.367 / 0.493
# (shipped at 25 k); seed 2: 0.442 / 0.369 / 0.427 (shipped at 25 k).  The critic's full
# state did not stop the drift the symmetric runs showed: low_speed 0.46 -> 1.65-1.88
# (seed 0), 0.36 -> 1.10 (seed 1), 0.38 -> 0.87 (seed 2) by 50 k, while the other five
# eval scenarios improved (critical 0.27 -> 0.18-0.24).
DrillString-v0:
  n_envs: 8
  n_timesteps: !!float 2e5
  policy: MlpLstmPolicy
  normalize: {norm_obs: true, norm_reward: true, gamma: 0.99}
  env_wrapper:
    - agents.rl.zoo.ResidualWrapper:
        base: soft_torque_fixed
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
  policy_kwargs: "dict(net_arch=[64], lstm_hidden_size=64, n_lstm_layers=1, activation_fn=nn.Tanh, log_std_init=-1.0)"
  env_kwargs:
    sensing: field
    action_set: full
    episode_s: 60.0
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
    episode_s: 60.0
    n_episodes: 1
    scenarios: [critical, hard_rock, low_speed, "wd_rpm=160,vd_mm_s=8",
                "eps_mpa=85,sigma_mpa=85", "eps_mpa=70,sigma_mpa=70,ln_mm=2"]
  checkpoint_freq: 100000
  privileged: true
