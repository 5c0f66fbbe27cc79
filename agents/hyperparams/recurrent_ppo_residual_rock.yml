# Recurrent PPO (sb3-contrib, an LSTM policy) on the surface-only rock task: as
# ppo_residual_rock_surface.yml (same base, box, reward floor, eval block; held-out set
# agents.bench.protocol.HELD_OUT not seen), with the policy's memory standing in for the
# downhole state the surface signals do not show.
#   python scripts/train.py --algo recurrent_ppo --config agents/hyperparams/recurrent_ppo_residual_rock.yml --out runs/recurrent_ppo_residual_rock
DrillString-v0:
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: MlpLstmPolicy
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
  policy_kwargs: "dict(net_arch=[64], lstm_hidden_size=64, n_lstm_layers=1, activation_fn=nn.Tanh, log_std_init=-1.0)"
  env_kwargs:
    obs: surface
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
