"""The power table of the benchmark's paired comparisons (starts per cell for a held-out set).

The command lives in :mod:`agents.cli.power` (installed as ``drill-env-power``);
this file runs it: ``python scripts/power.py --help``.
"""

import sys

from agents.cli.power import entry

if __name__ == "__main__":
    sys.exit(entry())
