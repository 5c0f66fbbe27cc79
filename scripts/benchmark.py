"""The benchmark: every controller over a scenario suite, ranked by smoothness.

The command lives in :mod:`agents.cli.benchmark` (installed as ``drill-env-benchmark``);
this file runs it: ``python scripts/benchmark.py --help``.
"""

import sys

from agents.cli.benchmark import entry

if __name__ == "__main__":
    sys.exit(entry())
