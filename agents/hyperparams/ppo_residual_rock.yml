# Residual PPO over the whole operating box, hard rock included (an RL Zoo file; keys
# as documented in ppo.yml, plus the residual base, env_wrapper
# agents.rl.zoo.ResidualWrapper).  The policy's action is a correction added to a
# classical controller's, a = clip(a_base + scale * a_rl, -1, 1)
# (agents/rl/residual.py): SoftTorque on the table + the absorber held at K 0.3 % / C 100 %.
# Why this base: the composite's closed-loop grids (60 s) pick C 100 % in every scenario
# measured (critical, 90 rpm / 5 mm/s, eps = sigma = 60 and 85 MPa) and K 0.2-0.4 %;
# from the earlier base's C 25 % the residual (scale 0.3 = 0.6 decades of C) could not
# reach C 100 %, which hard rock needs (SoftTorque + K 0.3 %: SI 0.835 at C 25 %, 0.515 at
# C 100 %, eps = sigma = 85 MPa).  The box now spans the rock up to 90 MPa, where the
# earlier wide run (ppo_residual_wide.yml, rock <= 75 MPa) bounced the bit at 85 MPa.
# Held-out: the benchmark's pre-registered scenarios agents.bench.protocol.HELD_OUT, four points
# drawn from this box (seed 20261214) and committed with this file, before training.  The
# eval block (checkpoint selection) uses other scenarios; eval_scenarios refuses HELD_OUT.
#   python scripts/train.py --algo ppo --config agents/hyperparams/ppo_residual_rock.yml --out runs/ppo_residual_rock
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
  learning_rate: lin_3e-4
  n_steps: 256
  batch_size: 256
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
