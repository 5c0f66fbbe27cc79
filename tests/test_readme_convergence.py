"""The README's convergence block is generated: its default-rung figures are what the
simulator computes now (``python scripts/convergence.py --update-readme README.md``
rewrites the block; a physics or default change that moves them fails here)."""

import importlib.util
import re
from pathlib import Path

import pytest

from drill_env import docblocks

ROOT = Path(__file__).resolve().parents[1]


def _convergence():
    spec = importlib.util.spec_from_file_location("convergence", ROOT / "scripts" / "convergence.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def block_rows():
    text = docblocks.read_block((ROOT / "README.md").read_text(), "convergence")
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 6 and cells[1] in ("start-up", "window"):
            rows[(cells[0], cells[1])] = [float(re.match(r"[-+0-9.eE]+", c).group()) for c in cells[2:]]
    return rows


@pytest.mark.parametrize("point", ["100/100", "0.4/100", "90/5 rigid"])
def test_readme_block_matches_the_default_rung(point, block_rows):
    conv = _convergence()
    assert (point, "window") in block_rows, "README convergence block lacks the point"
    r = conv.run_point(point, *conv.LADDER[0])
    for wname in conv.WINDOWS:
        got = [float(f"{r[wname][m]:.4g}") for m in conv.METRICS]
        assert got == block_rows[(point, wname)], (point, wname)


def test_block_format_round_trips():
    conv = _convergence()
    e = {"converged": True, "limit": 1.0, "spread": [1.0, 1.0],
         "rungs": [{"value": 1.23456, "rel_err": 0.0123, "pass": False}]}
    assert conv._cell(e) == "1.235 (1.2 %) ✗"
    e = {"converged": False, "limit": 1.0, "spread": [0.5, 2.0],
         "rungs": [{"value": 1.0, "rel_err": float("nan"), "pass": True}]}
    assert conv._cell(e) == "1 in [0.5, 2]"
