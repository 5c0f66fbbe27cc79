"""Run a declarative sweep: a grid or random draws over scenario parameters, absorber
settings and controllers, one simulation per point, on this machine or a Ray cluster.

The command lives in :mod:`agents.cli.sweep` (installed as ``drill-env-sweep``);
this file runs it: ``python scripts/sweep.py --help``.
"""

import sys

from agents.cli.sweep import entry

if __name__ == "__main__":
    sys.exit(entry())
