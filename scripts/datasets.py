"""Write Minari offline-RL datasets of controller episodes on ``DrillString-v1`` (the
classical baselines and the shipped policies, scenarios drawn from the training box).

The command lives in :mod:`agents.cli.datasets` (installed as ``drill-env-datasets``);
this file runs it: ``python scripts/datasets.py --help``.
"""

import sys

from agents.cli.datasets import entry

if __name__ == "__main__":
    sys.exit(entry())
