# The linear stability verdict against the simulator: the rightmost characteristic
# root and the simulated growth of a small kick of the steady drilling, across the
# stable window of K_mr at C_mr 100 % (boundaries ~0.1 % and ~0.45 %) and over w_d
# for the rigid absorber (boundary ~193 rpm).  `agree` says whether they match.
#   python scripts/sweep.py agents/sweep/specs/stability_check.yml
name: stability_check
kind: growth
seed: 0
fixed:
  cmr_pct: 100.0
grid:
  wd_rpm: [120.0, 180.0, 210.0]
  kmr_pct: [0.05, 0.2, 0.4, 1.0, 100.0]
