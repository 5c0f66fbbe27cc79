"""Environment throughput: DrillString-v0 scalar, native vector, SyncVectorEnv, Pendulum.

The command lives in :mod:`agents.cli.bench_env` (installed as ``drill-env-bench-env``);
this file runs it: ``python scripts/bench_env.py --help``.
"""

import sys

from agents.cli.bench_env import entry

if __name__ == "__main__":
    sys.exit(entry())
