# Recurrent PPO on the field track with the field track's best classical controller as the
# residual's base: the config of recurrent_ppo_residual_field.yml (same scale, box,
# reward floor, eval scenarios, 200 k schedule) with two changes:
#   * base: mpc_lqg (the linear MPC on the lifted sampled-data model with the LQG
#     observer on the field signals, agents/controllers/mpc.py; absorber held at
#     K 0.2 % / C 100 %), the best non-oracle field classical on both held-out sets,
#     in place of soft_torque_fixed.  With a zero residual the rig runs mpc_lqg exactly,
#     so the policy starts from the controller the field claim is measured against.
#   * the eval block every 10 k env steps instead of 25 k: the symmetric and asymmetric
#     runs improved by 25 k and then drifted into low-speed stick-slip by 50 k, so the
#     selection looks more often in the same budget (selection granularity, not training).
#   python scripts/train.py --algo recurrent_ppo --config agents/hyperparams/recurrent_ppo_residual_field_mpc.yml --timesteps 200000 --seed S --out runs/recurrent_ppo_residual_field_mpc_sS
# Selection rule, fixed before any run of this config (2026-12-25): seeds 0, 1, 2 on the
# 200 k schedule (linear learning rate over 200 k), each stopped after its 50 k
# evaluation (the budget of the shipped symmetric and asymmetric pools); each seed's
# best.* (lowest eval-block mean SI over the evaluations at 0, 10, ..., 50 k) is shipped
# and the field track pools the three.
# Result (2026-12-25, three runs at once on 2 cores with NUMBA_NUM_THREADS=1, 141-146 env
# steps/s each): eval-block mean SI at 0 / 10 / 20 / 30 / 40 / 50 k env steps --
#   seed 0: 0.434 / 0.402 / 0.376 / 0.379 / 0.379 / 0.345 (shipped at 50 k);
#   seed 1: 0.430 / 0.449 / 0.574 / 0.499 / 0.542 / 0.659 (shipped: the initial policy);
#   seed 2: 0.431 / 0.403 / 0.346 / 0.378 / 0.479 / 0.414 (shipped at 20 k).
# low_speed drifted in seed 1 (0.46 -> 1.07 at 20 k -> 1.55) and seed 2 (0.34 at 20 k ->
# 1.34 at 40 k); seed 0 improved every eval scenario (low_speed 0.46 -> 0.34).
DrillString-v0:
  n_envs: 8
  n_timesteps: !!float 2e5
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
    freq: 10000
    episode_s: 60.0
    n_episodes: 1
    scenarios: [critical, hard_rock, low_speed, "wd_rpm=160,vd_mm_s=8",
                "eps_mpa=85,sigma_mpa=85", "eps_mpa=70,sigma_mpa=70,ln_mm=2"]
  checkpoint_freq: 100000
