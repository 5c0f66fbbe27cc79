"""Throughput of the sweep engine: the same sweep on the local backend with 1 and 2
workers and on Ray, side by side, with the overhead per task.

The command lives in :mod:`agents.cli.bench_sweep` (installed as ``drill-env-bench-sweep``);
this file runs it: ``python scripts/bench_sweep.py --help``.
"""

import sys

from agents.cli.bench_sweep import entry

if __name__ == "__main__":
    sys.exit(entry())
