# The paper's Fig. 8 in small: SI over the absorber stiffness x damping, 40 s runs from
# the hanging start (the grid of `scripts/absorber_grid.py --quick`).
#   python scripts/sweep.py agents/sweep/specs/absorber_quick.yml
name: absorber_quick
kind: simulate
seed: 0
fixed:
  wd_rpm: 120.0
  vd_mm_s: 7.0
  t_end: 40.0
  window_start: 20.0
grid:
  kmr_pct: [0.4, 10.0, 100.0]
  cmr_pct: [10.0, 50.0, 100.0]
