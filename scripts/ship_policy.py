"""Ship a training run's best policy into ``agents/policies`` (or ``--dest``).

The command lives in :mod:`agents.cli.ship_policy` (installed as ``drill-env-ship-policy``);
this file runs it: ``python scripts/ship_policy.py --help``.
"""

import sys

from agents.cli.ship_policy import entry

if __name__ == "__main__":
    sys.exit(entry())
