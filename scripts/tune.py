"""Ray Tune hyperparameter search (ASHA) for the Stable-Baselines3 agents on
``DrillString-v0``; the best trial's config is written back as RL-Zoo style YAML.

The command lives in :mod:`agents.cli.tune` (installed as ``drill-env-tune``);
this file runs it: ``python scripts/tune.py --help``.
"""

import sys

from agents.cli.tune import entry

if __name__ == "__main__":
    sys.exit(entry())
