"""The benchmark's shared names under their former import path, for the scripts and
tests that score controllers the benchmark's way (``agents/cli/evaluate.py``,
``agents/sweep/kinds.py``, ...).  The code lives by idea:

* :mod:`agents.bench.protocol` -- the scenario suite, the held-out set, the seeded starts;
* :mod:`agents.bench.stats` -- IQM, bootstrap intervals, paired differences, ranks;
* :mod:`agents.bench.runs` -- the episodes of a cell, the per-cell means, the CSV tables;
* :mod:`agents.cli.args` -- the argparse types ``positive_int``, ``positive_float``.
"""

from agents.bench.protocol import (CRITICAL, DEFAULT_EPISODE_S, DEFAULT_STARTS, ENVS,  # noqa: F401
                                   HELD_OUT, SCENARIO_KEYS, START_EXTRA_S, START_GAP_M,
                                   START_SEED, SUITE, parse_scenario, perturbed_start,
                                   scenario_name, start_extra_s, start_gap_m)
from agents.bench.runs import (CI_COLUMNS, COLUMNS, METRICS, RUN_COLUMNS, aggregate,  # noqa: F401
                               repo_files, run_cell, run_one, worker_init, write_csv)
from agents.bench.stats import (BOOTSTRAP_SEED, CONFIDENCE, N_RESAMPLES, _fmt,  # noqa: F401
                                bootstrap_ci, fmt_ci, iqm, overlap_ranks, point,
                                relative_difference_ci)
from agents.cli.args import positive_float, positive_int  # noqa: F401
