"""The README's physics results block is what ``scripts/results.py`` computes now: the
same text with every number within 3 % (or 0.01 absolute) of the recomputed one, so
that last-bit differences of another machine pass and a stale README does not."""

import importlib.util
import re
from pathlib import Path

from agents.cli import docblocks

ROOT = Path(__file__).resolve().parents[2]
NUM = re.compile(r"[-+−]?\d+(?:\.\d+)?")


def test_readme_results_block_is_current():
    mod = importlib.import_module('agents.cli.results')
    readme = docblocks.read_block((ROOT / "docs/results.md").read_text(), mod.BLOCK)
    fresh = mod.block(mod.rows())
    hint = "README results block is stale: python scripts/results.py --update-readme docs/results.md"
    assert NUM.sub("#", readme) == NUM.sub("#", fresh), hint
    for a, b in zip(NUM.findall(readme), NUM.findall(fresh)):
        x, y = (float(v.replace("−", "-")) for v in (a, b))
        assert abs(x - y) <= max(0.03 * abs(y), 0.01), (hint, a, b)
