"""The README's convergence block is generated (``python scripts/convergence.py
--update-readme docs/numerics.md``): its default-rung figures must be what the simulator
computes now.  A converged cell must agree within a third of its tolerance (it does on
any machine: that is what converged means); a chaotic cell (the median of the default's
four starts, printed with the spread of the tight rungs and their perturbed starts) must
have that median inside that spread, or the printed median, widened by the tolerance --
never a tight threshold on one chaotic trajectory."""

import importlib.util
import re
import statistics
from pathlib import Path

import pytest

from agents.cli import docblocks

ROOT = Path(__file__).resolve().parents[2]
NUM = r"[-+]?[0-9.]+(?:e[-+]?[0-9]+)?"


def _convergence():
    mod = importlib.import_module('agents.cli.convergence')
    return mod


def _parse(cell: str):
    """``(value, None)`` for a converged cell, ``(value, (lo, hi))`` for a chaotic one."""
    m = re.match(rf"({NUM}) in \[({NUM}), ({NUM})\]", cell)
    if m:
        return float(m.group(1)), (float(m.group(2)), float(m.group(3)))
    return float(re.match(NUM, cell).group()), None


@pytest.fixture(scope="module")
def block_rows():
    text = docblocks.read_block((ROOT / "docs/numerics.md").read_text(), "convergence")
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 6 and cells[0] != "point" and cells[1] in ("start-up", "window"):
            rows[(cells[0], cells[1])] = [_parse(c) for c in cells[2:]]
    return rows


@pytest.mark.parametrize("point", ["100/100", "0.4/100", "90/5 rigid"])
def test_readme_block_matches_the_default_rung(point, block_rows):
    conv = _convergence()
    assert (point, "window") in block_rows, "README convergence block lacks the point"
    r = conv.run_point(point, *conv.LADDER[0])
    chaotic = any(sp is not None for w in conv.WINDOWS for _, sp in block_rows[(point, w)])
    starts = [r] + ([conv.run_point(point, *conv.LADDER[0], g) for g in conv.PERTURB_NM]
                    if chaotic else [])
    for wname in conv.WINDOWS:
        for mname, (printed, spread) in zip(conv.METRICS, block_rows[(point, wname)]):
            got = r[wname][mname]
            if spread is None:
                assert conv._close(got, printed, mname, 1.0 / 3.0), (point, wname, mname, got)
            else:
                # a chaotic cell prints the median of the default's four starts; the
                # documented range: the spread and that median
                got = statistics.median(q[wname][mname] for q in starts)
                lo, hi = min(spread[0], printed), max(spread[1], printed)
                pad = conv.TOL[mname] * max(abs(lo), abs(hi))
                if mname == "stick":
                    pad = max(pad, conv.STICK_ABS)
                assert lo - pad <= got <= hi + pad, (point, wname, mname, got, spread)


def test_block_format_round_trips():
    conv = _convergence()
    e = {"converged": True, "limit": 1.0, "spread": [1.0, 1.0],
         "rungs": [{"value": 1.23456, "rel_err": 0.0123, "pass": False}]}
    assert conv._cell(e) == "1.235 (1.2 %) ✗"
    assert _parse(conv._cell(e)) == (1.235, None)
    e = {"converged": False, "limit": 1.0, "spread": [0.5, 2.0],
         "rungs": [{"value": 1.0, "rel_err": float("nan"), "pass": True}]}
    assert conv._cell(e) == "1 in [0.5, 2]"
    assert _parse(conv._cell(e)) == (1.0, (0.5, 2.0))


def _run(dt, v, gap=0.0):
    m = {"si_bit": v, "si_bha": v, "stick": 0.0, "peak": 1.0}
    return {"dt": dt, "tol": 1e-5, "gap_nm": gap, "start-up": m, "window": dict(m)}


def test_judge_compares_the_default_like_with_like():
    """A chaotic metric: the default rung passes by the median of its own starts
    inside the tight family's spread, not by its one unperturbed trajectory; a
    converged metric ignores the default's perturbed starts."""
    conv = _convergence()
    runs = [_run(4, 1.77), _run(3, 1.81), _run(2, 1.83), _run(1, 2.12)]
    tight_pert = [_run(2, v, g) for v, g in ((2.64, 1), (2.70, 2), (2.34, 3))]
    e = conv.judge(runs, tight_pert)["start-up"]["si_bit"]
    assert not e["converged"] and not e["rungs"][0]["pass"]  # 1.77 < 1.81 - 1 %
    near = [_run(4, v, g) for v, g in ((2.38, 1), (2.30, 2), (2.31, 3))]
    e = conv.judge(runs, tight_pert, near)["start-up"]["si_bit"]
    assert e["rungs"][0]["pass"] and e["rungs"][0]["value"] == pytest.approx(2.305)
    assert e["rungs"][0]["starts"] == sorted([1.77, 2.38, 2.30, 2.31])
    assert "starts" not in e["rungs"][1]
    low = [_run(4, v, g) for v, g in ((1.70, 1), (1.60, 2), (2.40, 3))]
    assert not conv.judge(runs, tight_pert, low)["start-up"]["si_bit"]["rungs"][0]["pass"]
    flat = [_run(d, 1.0) for d in (4, 3, 2, 1)]
    e = conv.judge(flat, [_run(2, 1.0, 1)], [_run(4, 1.005, 1)])["start-up"]["si_bit"]
    assert e["converged"] and e["rungs"][0]["value"] == 1.0 and e["rungs"][0]["pass"]
    assert e["rungs"][0]["rel_err"] == pytest.approx(0.005)  # the worst of its starts


def test_a_converged_default_passes_only_on_all_its_starts():
    """A converged limit does not depend on the start, so a default whose perturbed
    start lands elsewhere fails, though its unperturbed start sits on the limit."""
    conv = _convergence()
    flat = [_run(d, 1.0) for d in (4, 3, 2, 1)]
    e = conv.judge(flat, [_run(2, 1.0, 1)], [_run(4, 1.0, 1), _run(4, 1.3, 2)])
    r0 = e["start-up"]["si_bit"]["rungs"][0]
    assert e["start-up"]["si_bit"]["converged"] and r0["value"] == 1.0
    assert not r0["pass"] and r0["rel_err"] == pytest.approx(0.3)
    assert r0["starts"] == [1.0, 1.0, 1.3]
    assert all(r["pass"] for r in e["start-up"]["si_bit"]["rungs"][1:])
