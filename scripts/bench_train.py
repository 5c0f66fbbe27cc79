"""Training throughput with and without the start library, measured in one run.

The command lives in :mod:`agents.cli.bench_train` (installed as ``drill-env-bench-train``);
this file runs it: ``python scripts/bench_train.py --help``.
"""

import sys

from agents.cli.bench_train import entry

if __name__ == "__main__":
    sys.exit(entry())
