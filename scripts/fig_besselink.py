"""The Besselink model's key plots (Besselink et al. 2011): the axial stability chart (its Fig. 3)
checked by simulation, and the axial stick-slip limit cycle (its Fig. 4).

The command lives in :mod:`agents.cli.fig_besselink` (installed as ``drill-env-fig-besselink``);
this file runs it: ``python scripts/fig_besselink.py --help``.
"""

import sys

from agents.cli.fig_besselink import entry

if __name__ == "__main__":
    sys.exit(entry())
