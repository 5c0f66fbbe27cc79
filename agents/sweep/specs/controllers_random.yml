# Classical controllers on random operating points and rocks: 3 controllers x 8 draws,
# 20 s episodes from each scenario's cached steady start (the benchmark's loop).
#   python scripts/sweep.py agents/sweep/specs/controllers_random.yml
name: controllers_random
kind: episode
seed: 0
fixed:
  episode_s: 20.0
grid:
  controller: [open_loop, pid, soft_torque]
random:
  wd_rpm: {low: 90.0, high: 150.0}
  vd_mm_s: {low: 5.0, high: 9.0}
  eps_mpa: {low: 35.0, high: 65.0, log: true}
samples: 8
