"""Frames per second of ``render_mode="rgb_array"`` (numbers printed, not a test).

The command lives in :mod:`agents.cli.bench_render` (installed as ``drill-env-bench-render``);
this file runs it: ``python scripts/bench_render.py --help``.
"""

import sys

from agents.cli.bench_render import entry

if __name__ == "__main__":
    sys.exit(entry())
