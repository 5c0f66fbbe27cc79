# Recurrent PPO on the surface-only rock task with the best classical controller on
# surface signals as the residual's base: the config of recurrent_ppo_residual_rock.yml
# (same scale, box, reward floor, 20 s episodes, eval scenarios) with two changes:
#   * base: mpc_lqg (the linear MPC with the LQG observer on the surface signals,
#     absorber held at K 0.2 % / C 100 %) in place of soft_torque_absorber at K 0.3 % /
#     C 100 % (the base that scores SI 1.94 on low_speed); with a zero residual the rig
#     runs mpc_lqg exactly, the controller the surface claim is measured against;
#   * the eval block every 10 k env steps instead of 25 k (selection granularity).
#   python scripts/train.py --algo recurrent_ppo --config agents/hyperparams/recurrent_ppo_residual_rock_mpc.yml --timesteps 300000 --seed S --out runs/recurrent_ppo_residual_rock_mpc_sS
# Selection rule, fixed before any run of this config (2026-12-25): seeds 0, 1, 2 on the
# 300 k schedule of the shipped surface pool (linear learning rate over 300 k), each
# stopped after its 100 k evaluation (a third of that pool's budget, which this session
# could afford); each seed's best.* (lowest eval-block mean SI over the evaluations at
# 0, 10, ..., 100 k) is shipped and the benchmark pools the three.
# Result (2026-12-25, three runs at once on 2 cores beside the field benchmark, one numba
# thread each, 40 env steps/s each): eval-block mean SI (20 s episodes) at 0 / 10 / 20 k
# and its best and last --
#   seed 0: 0.882 / 0.975 / 0.980, 1.107 at 100 k (shipped: the initial policy);
#   seed 1: 0.881 / 0.868 / 0.836 (shipped at 20 k), 0.978 at 100 k;
#   seed 2: 0.884 / 0.830 / 0.816 (shipped at 20 k), 0.958 at 100 k.
# The base starts near the shipped surface pool's base (0.90) and no seed improved after
# 20 k; low_speed rose from 0.99 to 1.3-1.9 in seeds 0 and 2.
DrillString-v0:
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: MlpLstmPolicy
  normalize: {norm_obs: true, norm_reward: true, gamma: 0.99}
  env_wrapper:
    - agents.rl.zoo.ResidualWrapper:
        base: mpc_lqg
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
    freq: 10000
    episode_s: 20.0
    n_episodes: 1
    scenarios: [critical, hard_rock, low_speed, "wd_rpm=160,vd_mm_s=8",
                "eps_mpa=85,sigma_mpa=85", "eps_mpa=70,sigma_mpa=70,ln_mm=2"]
  checkpoint_freq: 100000
