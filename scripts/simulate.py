"""Simulate the paper's scenario: lower the hanging string onto the rock, drill,
print the metrics over a window, optionally write them as JSON and plot Fig. 4.

The command lives in :mod:`agents.cli.simulate` (installed as ``drill-env-simulate``);
this file runs it: ``python scripts/simulate.py --help``.
"""

import sys

from agents.cli.simulate import entry

if __name__ == "__main__":
    sys.exit(entry())
