# PPO on DrillString-v0 and -v1: an RL Baselines3 Zoo hyperparameter file.  Used unchanged by
#   python scripts/train.py --algo ppo --config agents/hyperparams/ppo.yml
#   python -m rl_zoo3.train --algo ppo --env DrillString-v1 --gym-packages drill_env \
#       -conf agents/hyperparams/ppo.yml        (pip install -e ".[interop]"; or -v0)
# The zoo keys hyperparameters by env id, so the DrillString-v1 mapping repeats the
# DrillString-v0 one (the project reads files without YAML anchors/aliases;
# tests/envs/test_interop.py keeps the two equal); scripts/train.py reads the v0 mapping.
# (--algo ppo_lstm in the zoo for the recurrent_ppo*.yml files).  The DrillString-v0
# mapping holds only keys the zoo knows: the algorithm's keyword arguments, n_envs,
# n_timesteps, policy, normalize (VecNormalize kwargs, saved with the model; the zoo sets
# its gamma to the algorithm's), policy_kwargs (the zoo's Python expression; train.py
# reads it without evaluating it), env_kwargs (DrillString-v0 constructor arguments, among
# them randomize: {name: [lo, hi]} or [lo, hi, log], domain randomisation through the
# env's reset options) and env_wrapper (agents/rl/zoo.py: the residual base of the
# ppo_residual*.yml files, agents.rl.zoo.ResidualWrapper, and the training reward floor,
# agents.rl.zoo.RewardFloorWrapper).  The top-level `project` mapping holds what only
# scripts/train.py reads (the zoo reads only the env id's mapping): eval (held-out
# scenarios for checkpoint selection: benchmark suite names or "key=val,..." strings as
# the benchmark's --scenario; started from the cached steady state, fully developed
# stick-slip, which the equilibrium-start training episodes never use) and
# checkpoint_freq (env steps; the zoo's --save-freq).
DrillString-v0:
  n_envs: 8
  n_timesteps: !!float 2e6
  policy: MlpPolicy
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
  policy_kwargs: "dict(net_arch=[128, 128], activation_fn=nn.Tanh, log_std_init=-1.0)"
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
DrillString-v1:
  n_envs: 8
  n_timesteps: !!float 2e6
  policy: MlpPolicy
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
  policy_kwargs: "dict(net_arch=[128, 128], activation_fn=nn.Tanh, log_std_init=-1.0)"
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
    freq: 50000
    episode_s: 20.0
    n_episodes: 1
    scenarios: [critical, hard_rock, worn_bit, "wd_rpm=100,vd_mm_s=6,ln_mm=1.5"]
  checkpoint_freq: 200000
