# RecurrentPPO (sb3-contrib, pip install sb3-contrib) for the surface-only observation
# mode, where the downhole state is only partly observed; keys as documented in ppo.yml.
#   python scripts/train.py --algo recurrent_ppo --config agents/hyperparams/recurrent_ppo.yml
DrillString-v0:
  n_envs: 8
  n_timesteps: !!float 2e6
  policy: MlpLstmPolicy
  normalize: {norm_obs: true, norm_reward: true, gamma: 0.99}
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
  policy_kwargs: "dict(net_arch=[64], lstm_hidden_size=64, n_lstm_layers=1, activation_fn=nn.Tanh, log_std_init=-1.0)"
  env_kwargs:
    obs: surface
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
    freq: 50000
    episode_s: 20.0
    n_episodes: 1
    scenarios: [critical, hard_rock, worn_bit, "wd_rpm=100,vd_mm_s=6,ln_mm=1.5"]
  checkpoint_freq: 200000
