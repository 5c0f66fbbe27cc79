"""Convergence under random actions: the absorber switched at every control step.

The command lives in :mod:`agents.cli.action_convergence` (installed as ``drill-env-action-convergence``);
this file runs it: ``python scripts/action_convergence.py --help``.
"""

import sys

from agents.cli.action_convergence import entry

if __name__ == "__main__":
    sys.exit(entry())
