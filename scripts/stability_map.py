"""Stability maps of steady drilling from the linearised delay model.

The command lives in :mod:`agents.cli.stability_map` (installed as ``drill-env-stability-map``);
this file runs it: ``python scripts/stability_map.py --help``.
"""

import sys

from agents.cli.stability_map import entry

if __name__ == "__main__":
    sys.exit(entry())
