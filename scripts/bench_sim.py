"""Benchmark the simulator: simulated seconds per wall second on one core.

The command lives in :mod:`agents.cli.bench_sim` (installed as ``drill-env-bench-sim``);
this file runs it: ``python scripts/bench_sim.py --help``.
"""

import sys

from agents.cli.bench_sim import entry

if __name__ == "__main__":
    sys.exit(entry())
