# Recurrent PPO with an asymmetric actor-critic on the field track (agents.rl.asymmetric):
# the config of recurrent_ppo_residual_field.yml (same base soft_torque_fixed, scale, box,
# reward floor, eval block, budget), with `privileged: true` in the project mapping: in
# training the critic (its own LSTM) also sees the exact full-state observation, the actor
# only the field observation (noisy surface signals, late 8-bit MWD frames, mwd_age); the
# deployed policy reads the field observation alone.  Pinto et al. 2018 (arXiv:1710.06542).
# The one change against recurrent_ppo_residual_field (an ablation at equal budget):
#   python scripts/train.py --algo recurrent_ppo --config agents/hyperparams/recurrent_ppo_residual_field_asym.yml --timesteps 200000 --seed S --out runs/recurrent_ppo_residual_field_asym_sS
# Selection rule, fixed before any result on a held-out set: seeds 0, 1, 2 on the 200 k
# schedule (the linear learning rate over 200 k, as the symmetric runs), each stopped
# (Ctrl-C) after its 100 k evaluation -- the compute of one session on 2 cores (31 env
# steps/s per run with three at once); each seed's best.* (lowest eval-block mean SI over
# the evaluations at 0, 25, 50, 75, 100 k) is shipped and the field track pools the three.
# The symmetric pool's shipped checkpoints came at 25 k, 0 and 50 k env steps, so the same
# rule (best of the first 100 k of the 200 k schedule) ships the same symmetric policies:
# the two pools are compared at equal budgets.  RL Zoo reads no project keys: from this
# file it trains the symmetric policy.
DrillString-v0:
  n_envs: 8
  n_timesteps: !!float 2e5
  policy: MlpLstmPolicy
  normalize: {norm_obs: true, norm_reward: true, gamma: 0.99}
  env_wrapper:
    - agents.rl.zoo.ResidualWrapper:
        base: soft_torque_fixed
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
    freq: 25000
    episode_s: 60.0
    n_episodes: 1
    scenarios: [critical, hard_rock, low_speed, "wd_rpm=160,vd_mm_s=8",
                "eps_mpa=85,sigma_mpa=85", "eps_mpa=70,sigma_mpa=70,ln_mm=2"]
  checkpoint_freq: 100000
  privileged: true
