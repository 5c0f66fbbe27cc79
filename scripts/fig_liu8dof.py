"""The Liu et al. 2013 8-DOF model (``DrillString-Liu8DOF-v0``): bit speed and whirl
orbits at a low and a high drive speed, and stick-slip and whirl over the drive speed.

The command lives in :mod:`agents.cli.fig_liu8dof` (installed as ``drill-env-fig-liu8dof``);
this file runs it: ``python scripts/fig_liu8dof.py --help``.
"""

import sys

from agents.cli.fig_liu8dof import entry

if __name__ == "__main__":
    sys.exit(entry())
