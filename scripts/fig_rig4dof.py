"""The 4-DOF rig without absorber against the main model with a stiff absorber.

The command lives in :mod:`agents.cli.fig_rig4dof` (installed as ``drill-env-fig-rig4dof``);
this file runs it: ``python scripts/fig_rig4dof.py --help``.
"""

import sys

from agents.cli.fig_rig4dof import entry

if __name__ == "__main__":
    sys.exit(entry())
