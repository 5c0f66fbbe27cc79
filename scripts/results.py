"""The README's physics results, generated: the paper's settings simulated at the default
integrator settings (hanging start, 150 s, window [60, 150] s), written as the rows of
the ``results`` block of the README.

The command lives in :mod:`agents.cli.results` (installed as ``drill-env-results``);
this file runs it: ``python scripts/results.py --help``.
"""

import sys

from agents.cli.results import entry

if __name__ == "__main__":
    sys.exit(entry())
