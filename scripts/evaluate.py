"""Evaluate a saved Stable-Baselines3 policy on the benchmark's scenarios.

The command lives in :mod:`agents.cli.evaluate` (installed as ``drill-env-evaluate``);
this file runs it: ``python scripts/evaluate.py --help``.
"""

import sys

from agents.cli.evaluate import entry

if __name__ == "__main__":
    sys.exit(entry())
