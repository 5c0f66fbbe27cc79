# Residual PPO with a wider randomisation box (an experiment; no shipped policy yet) on
# DrillString-v0 (an RL Zoo file; keys as documented in ppo.yml, plus
# the residual base, env_wrapper agents.rl.zoo.ResidualWrapper): the policy's action is a correction added to a classical controller's,
# a = clip(a_base + scale * a_rl, -1, 1) (agents/rl/residual.py), here SoftTorque on the
# table + the absorber held at K 0.3 % / C 25 % (the composite's closed-loop choice at
# the critical point; no per-episode grid search).  Training starts from the cached
# steady state of each randomised scenario (fully developed stick-slip, as the
# benchmark), so the policy learns on the benchmark's start.
# Pre-registered held-out scenarios for this run (never in the eval block, never seen in
# training; evaluate with the benchmark's --scenario):
#   wd_rpm=180,vd_mm_s=7            eps_mpa=85,sigma_mpa=85            (outside the box)
#   wd_rpm=105,vd_mm_s=8.5,eps_mpa=62,ln_mm=2.2                       (inside, unsampled)
# Run once (2026-12-14, 1.0 M env steps, 1,338 s): best.* at 900 k scored 0.157 / 0.958 /
# 0.410 on them (mean 0.508) against 0.164 / 0.515 / 0.576 (0.418) for soft_torque_absorber:
# it bounces the bit in the 85 MPa rock.  These scenarios are now spent: pre-register new
# ones for the next attempt.
#   python scripts/train.py --algo ppo --config agents/hyperparams/ppo_residual_wide.yml
DrillString-v0:
  n_envs: 8
  n_timesteps: !!float 1e6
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
      wd_rpm: [80.0, 170.0]
      vd_mm_s: [4.0, 10.0]
      eps_mpa: [30.0, 75.0]
      sigma_mpa: [30.0, 75.0]
      ln_mm: [0.5, 2.6]
project:
  eval:
    freq: 25000
    episode_s: 20.0
    n_episodes: 1
    scenarios: [critical, hard_rock, low_speed, "wd_rpm=160,vd_mm_s=8",
                "eps_mpa=70,sigma_mpa=70,ln_mm=2"]
  checkpoint_freq: 100000
