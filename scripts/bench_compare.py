"""Speed of this checkout against another commit, measured in one run.

The command lives in :mod:`agents.cli.bench_compare` (installed as ``drill-env-bench-compare``);
this file runs it: ``python scripts/bench_compare.py --help``.
"""

import sys

from agents.cli.bench_compare import entry

if __name__ == "__main__":
    sys.exit(entry())
