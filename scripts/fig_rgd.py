"""The RGD model's key plot (Germay et al., Fig. 3): response to an angular perturbation.

The command lives in :mod:`agents.cli.fig_rgd` (installed as ``drill-env-fig-rgd``);
this file runs it: ``python scripts/fig_rgd.py --help``.
"""

import sys

from agents.cli.fig_rgd import entry

if __name__ == "__main__":
    sys.exit(entry())
