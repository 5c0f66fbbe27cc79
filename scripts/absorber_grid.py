"""The paper's tuned fixed absorber: a grid search of the smoothness index (SI) over
the absorber stiffness K_mr x damping C_mr at one operating point (its Fig. 8).

The command lives in :mod:`agents.cli.absorber_grid` (installed as ``drill-env-absorber-grid``);
this file runs it: ``python scripts/absorber_grid.py --help``.
"""

import sys

from agents.cli.absorber_grid import entry

if __name__ == "__main__":
    sys.exit(entry())
