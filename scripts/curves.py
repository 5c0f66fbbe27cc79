"""Learning curves across training seeds: IQM of the eval-block SI with 95 % intervals.

The command lives in :mod:`agents.cli.curves` (installed as ``drill-env-curves``);
this file runs it: ``python scripts/curves.py --help``.
"""

import sys

from agents.cli.curves import entry

if __name__ == "__main__":
    sys.exit(entry())
