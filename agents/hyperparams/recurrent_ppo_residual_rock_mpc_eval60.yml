# Recurrent PPO on the surface-only rock task on mpc_lqg, selected on 60 s evaluations:
# the config of recurrent_ppo_residual_rock_mpc.yml, training unchanged, with one change in
# the selection: the eval block's episodes last 60 s (the benchmark's length) instead of
# 20 s.  The 20 s block did not see the developed low-speed stick-slip: that config's
# seed 1 at 20 k scored SI 0.91 on low_speed in its 20 s evaluation and 1.38 over the
# benchmark's 60 s, and the pool lost to mpc_lqg on held-out set 1 (+8 % [-12, +29] %).
# Training is deterministic given the seed and the evaluations draw nothing from it, so
# seeds 0, 1, 2 here retrace that config's trainings; only which checkpoint is kept can
# change.
#   python scripts/train.py --algo recurrent_ppo --config agents/hyperparams/recurrent_ppo_residual_rock_mpc_eval60.yml --timesteps 300000 --seed S --out runs/recurrent_ppo_residual_rock_mpc_eval60_sS
# Selection rule, fixed before any run of this config (2026-12-25): seeds 0, 1, 2 on the
# 300 k schedule, each stopped after its 100 k evaluation; each seed's best.* (lowest
# eval-block mean SI over 0, 10, ..., 100 k, 60 s episodes) is shipped and the benchmark
# pools the three.
# Result (2026-12-25, three runs at once on 2 cores beside two benchmarks, one numba thread
# each, 44-50 env steps/s): eval-block mean SI (60 s episodes) at 0, 10, ..., 100 k --
#   seed 0: 0.517 / 0.606 / 0.598 / 0.593 / 0.526 / 0.578 / 0.649 / 0.714 / 0.668 / 0.709 /
#           0.729 (shipped: the initial policy);
#   seed 1: 0.516 / 0.510 / 0.651 / 0.709 / 0.694 / 0.602 / 0.553 / 0.540 / 0.549 / 0.562 /
#           0.587 (shipped at 10 k);
#   seed 2: 0.517 / 0.487 / 0.478 / 0.509 / 0.576 / 0.594 / 0.673 / 0.670 / 0.626 / 0.629 /
#           0.573 (shipped at 20 k).
# The trainings retraced recurrent_ppo_residual_rock_mpc.yml's: seed 0's 100 k checkpoint
# has the same parameters and normalisation statistics as that run's.  So seeds 0 and 2
# ship the same policies as that pool (its initial policy and its 20 k checkpoint); seed
# 1 ships its 10 k checkpoint instead of the 20 k one, which scores 0.651 over 60 s
# (0.836 over 20 s, where it was the best).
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
    episode_s: 60.0
    n_episodes: 1
    scenarios: [critical, hard_rock, low_speed, "wd_rpm=160,vd_mm_s=8",
                "eps_mpa=85,sigma_mpa=85", "eps_mpa=70,sigma_mpa=70,ln_mm=2"]
  checkpoint_freq: 100000
