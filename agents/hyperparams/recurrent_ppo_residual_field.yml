# Recurrent PPO (sb3-contrib, an LSTM policy) on the field track: the rock task of
# recurrent_ppo_residual_rock.yml (same box, reward floor, eval block; the held-out set
# agents.bench.protocol.HELD_OUT not seen) under the env's sensing="field" preset -- noisy surface
# signals at the control rate, the downhole signals only through mud-pulse telemetry
# (a frame every 6 s, 7 s late, 8 bit, 5 % lost; the observation's mwd_age says how
# old), MR actuator lag, drive rate limits and drive current limits (drill_env/task/sensing.py).  The LSTM's memory
# stands in for the downhole state the telemetry shows late.  The residual's base is the
# field classical soft_torque_fixed (SoftTorque on the table from the noisy surface
# signals, the absorber held at K 0.2 % / C 100 %, tuned once on the training box: no
# per-scenario search), which runs unchanged under the preset.
#   python scripts/train.py --algo recurrent_ppo --config agents/hyperparams/recurrent_ppo_residual_field.yml --timesteps 200000 --seed S --out runs/recurrent_ppo_residual_field_sS
# Selection rule, fixed before any result on HELD_OUT: seeds 0, 1, 2 at 200 k env steps
# each; each seed's best.* (lowest eval-block mean SI) is shipped and the benchmark's
# field track pools the three.
# Episodes (training and eval block) are 60 s, the benchmark's length: the first version
# trained on 20 s episodes from the steady start and learned the start transient, not
# the developed low-speed limit cycle (low_speed 1.63 against 0.55 for the classical
# skyhook over the benchmark's 60 s).  Retrained so when the field preset gained the
# drives' current limits.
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
