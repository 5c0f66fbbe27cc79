# SAC on DrillString-v0 (an RL Zoo file); keys as documented in ppo.yml.
#   python scripts/train.py --algo sac --config agents/hyperparams/sac.yml
DrillString-v0:
  n_envs: 4
  n_timesteps: !!float 5e5
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: false}
  learning_rate: !!float 3e-4
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: "dict(net_arch=[256, 256])"
  env_kwargs:
    obs: full
    action_set: full
    episode_s: 20.0
    start: equilibrium
    settle_s: 5.0
    randomize:
      wd_rpm: [90.0, 150.0]
      vd_mm_s: [5.0, 9.0]
      eps_mpa: [35.0, 65.0]
      sigma_mpa: [35.0, 65.0]
      ln_mm: [0.6, 2.4]
project:
  eval:
    freq: 25000
    episode_s: 20.0
    n_episodes: 1
    scenarios: [critical, hard_rock, worn_bit, "wd_rpm=100,vd_mm_s=6,ln_mm=1.5"]
  checkpoint_freq: 100000
