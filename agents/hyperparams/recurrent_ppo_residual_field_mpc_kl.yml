# Recurrent PPO on the field track on mpc_lqg with conservative updates: the config of
# recurrent_ppo_residual_field_mpc.yml (same base, scale, box, reward floor, 60 s
# episodes, eval block every 10 k, 200 k schedule) with two changes, both aimed at the
# drift every earlier field config showed (low_speed into stick-slip after 10-25 k env
# steps while the training return still rose):
#   * learning_rate lin_1e-4 instead of lin_3e-4 (a third of the step);
#   * target_kl 0.02: SB3 stops an update's epochs once the approximate KL of the policy
#     to the one that collected the rollout exceeds 1.5 x 0.02 (none did before).
#   python scripts/train.py --algo recurrent_ppo --config agents/hyperparams/recurrent_ppo_residual_field_mpc_kl.yml --timesteps 200000 --seed S --out runs/recurrent_ppo_residual_field_mpc_kl_sS
# Selection rule, fixed before any run of this config (2026-12-25): seeds 0, 1, 2 on the
# 200 k schedule, each stopped after its 50 k evaluation (the budget of the other field
# pools); each seed's best.* (lowest eval-block mean SI over 0, 10, ..., 50 k) is shipped
# and the field track pools the three.
# Result (2026-12-25, two runs at once on 2 cores beside a benchmark and a third training,
# one numba thread each, 71-78 env steps/s): eval-block mean SI at 0 / 10 / 20 / 30 / 40 /
# 50 k env steps --
#   seed 0: 0.434 / 0.422 / 0.399 / 0.384 / 0.377 / 0.538 (shipped at 40 k);
#   seed 1: 0.430 / 0.434 / 0.449 / 0.410 / 0.449 / 0.610 (shipped at 30 k);
#   seed 2: 0.431 / 0.427 / 0.412 / 0.376 / 0.369 / 0.560 (shipped at 40 k).
# Every seed improved on the base (0.43), but the drift was not stopped, only delayed:
# at 50 k low_speed jumped to 1.52, 1.25 and 1.73 (0.36-0.46 before) in all three, while
# the other five eval scenarios still improved.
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
  learning_rate: lin_1e-4
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: 0.02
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
