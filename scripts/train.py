"""Train a Stable-Baselines3 agent (PPO, SAC, TD3; or sb3-contrib's RecurrentPPO for
the surface-only observations) on ``DrillString-v0``.

The command lives in :mod:`agents.cli.train` (installed as ``drill-env-train``);
this file runs it: ``python scripts/train.py --help``.
"""

import sys

from agents.cli.train import entry

if __name__ == "__main__":
    sys.exit(entry())
