"""Work-precision of the simulator against compiled stiff peers on short windows.

The command lives in :mod:`agents.cli.bench_peer` (installed as ``drill-env-bench-peer``);
this file runs it: ``python scripts/bench_peer.py --help``.
"""

import sys

from agents.cli.bench_peer import entry

if __name__ == "__main__":
    sys.exit(entry())
