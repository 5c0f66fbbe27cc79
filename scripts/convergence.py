"""Convergence of the simulator's metrics on the validation set, on a ladder of (dt, tol).

The command lives in :mod:`agents.cli.convergence` (installed as ``drill-env-convergence``);
this file runs it: ``python scripts/convergence.py --help``.
"""

import sys

from agents.cli.convergence import entry

if __name__ == "__main__":
    sys.exit(entry())
