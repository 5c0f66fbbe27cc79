# Residual PPO on DrillString-v0 (an RL Zoo file; keys as documented in ppo.yml, plus
# the residual base, env_wrapper agents.rl.zoo.ResidualWrapper): the policy's action is a correction added to a classical controller's,
# a = clip(a_base + scale * a_rl, -1, 1) (agents/rl/residual.py), here SoftTorque on the
# table + the absorber held at K 0.3 % / C 25 % (the composite's closed-loop choice at
# the critical point; no per-episode grid search).  Training starts from the cached
# steady state of each randomised scenario (fully developed stick-slip, as the
# benchmark), so the policy learns on the benchmark's start.
#   python scripts/train.py --algo ppo --config agents/hyperparams/ppo_residual.yml
DrillString-v0:
  n_envs: 8
  n_timesteps: !!float 3e5
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true, gamma: 0.99}
  env_wrapper:
    - agents.rl.zoo.ResidualWrapper:
        base: soft_torque_absorber
        base_kw: {absorber_kw: {k_pct: 0.3, c_pct: 25.0}}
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
    scenarios: [critical, hard_rock, low_speed, "wd_rpm=160,vd_mm_s=8"]
  checkpoint_freq: 100000
