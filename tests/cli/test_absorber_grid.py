"""scripts/absorber_grid.py: the K_mr x C_mr grid search of the smoothness index."""

import csv
import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from subproc_util import script_env  # tests/subproc_util.py

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "absorber_grid.py"
COLUMNS = ("kmr_pct", "cmr_pct", "si_bha", "si_bit", "rms_w", "rms_v_bha", "rms_v_bit", "ssi",
           "stick_fraction", "off_bottom_fraction", "rop_mm_s", "wall_s")
# everything but the timing must be identical whatever the number of workers
DETERMINISTIC = tuple(c for c in COLUMNS if c != "wall_s") + (
    "status", "diverged_at_s", "steps_accepted", "steps_rejected")


def _run(*args, timeout=300):
    env = script_env()
    return subprocess.run([sys.executable, str(SCRIPT), *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


def _read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def quick_runs(tmp_path_factory):
    """``--quick`` in one worker (in-process) and in a pool of two."""
    out = {}
    for workers in (1, 2):
        d = tmp_path_factory.mktemp(f"grid_w{workers}")
        proc = _run("--quick", "--workers", str(workers), "--out", str(d), "--no-progress")
        assert proc.returncode == 0, proc.stderr
        out[workers] = (d, proc)
    return out


def test_quick_writes_csv_json_png(quick_runs):
    d, proc = quick_runs[2]
    rows = _read_csv(d / "absorber_grid.csv")
    assert len(rows) == 9  # 3 x 3
    assert all(c in rows[0] for c in COLUMNS)
    assert sorted({float(r["kmr_pct"]) for r in rows}) == [0.4, 10.0, 100.0]
    assert sorted({float(r["cmr_pct"]) for r in rows}) == [10.0, 50.0, 100.0]
    for r in rows:
        assert r["status"] == "ok", r
        for c in COLUMNS:
            assert math.isfinite(float(r[c])), (c, r)
        assert float(r["si_bha"]) >= 0 and float(r["si_bit"]) >= 0
        assert 0 <= float(r["stick_fraction"]) <= 1
        assert float(r["rop_mm_s"]) > 0
        assert float(r["wall_s"]) > 0

    with open(d / "absorber_grid.json") as fh:
        data = json.load(fh)
    assert data["grid"]["kmr_pct"] == [0.4, 10.0, 100.0]
    assert data["grid"]["cmr_pct"] == [10.0, 50.0, 100.0]
    si = {(float(r["kmr_pct"]), float(r["cmr_pct"])): float(r["si_bha"]) for r in rows}
    assert data["best"]["si_bha"]["si_bha"] == min(si.values())
    assert data["grid"]["si_bha"][0][1] == si[(0.4, 50.0)]  # rows K, columns C
    assert data["reference"]["at_100_100"]["kmr_pct"] == 100.0
    assert data["settings"]["t_end"] == 40 and data["settings"]["window_start"] == 20

    png = d / "absorber_grid.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    for text in ("best si_bha", "best si_bit", "100 %/100 %", "0.4 %/50 %"):
        assert text in proc.stdout


def test_worker_count_does_not_change_the_numbers(quick_runs):
    a = _read_csv(quick_runs[1][0] / "absorber_grid.csv")
    b = _read_csv(quick_runs[2][0] / "absorber_grid.csv")
    assert len(a) == len(b) == 9
    for ra, rb in zip(a, b):
        assert {c: ra[c] for c in DETERMINISTIC} == {c: rb[c] for c in DETERMINISTIC}


@pytest.mark.parametrize("args", [
    ("--kmr-pct", "0,1"),
    ("--cmr-pct", "50,150"),
    ("--kmr-pct", "abc"),
    ("--t-end", "10", "--window-start", "20"),
    ("--quick", "--t-end", "20"),  # equal to the quick window start
    ("--workers", "0"),
    ("--alpha", "2"),
])
def test_bad_arguments_exit_2(args, tmp_path):
    proc = _run(*args, "--out", str(tmp_path / "out"), timeout=60)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "error:" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()  # rejected before anything ran


def _load_script():
    return importlib.import_module("agents.cli.absorber_grid")


def test_diverged_point_is_a_row_not_a_crash(monkeypatch, tmp_path):
    from drill_env.sim import simulator

    grid = _load_script()

    def diverge(self, t_end, sample_dt=0.01, progress=False):
        raise simulator.SimulationDiverged("state beyond physical bounds", 1.25, self.state)

    task = (0.4, 50.0, 120.0, 7.0, 2.0, 1.0, 0.5, 0.01)
    monkeypatch.setattr(simulator.Simulator, "run", diverge)
    bad = grid.run_point(task)
    monkeypatch.undo()
    assert bad["status"] == "diverged" and bad["diverged_at_s"] == 1.25
    assert all(math.isnan(bad[m]) for m in grid.METRICS)

    good = grid.run_point((0.4, 100.0, *task[2:]))
    assert good["status"] == "ok" and math.isfinite(good["si_bha"])
    rows = sorted([bad, good], key=lambda r: (r["kmr_pct"], r["cmr_pct"]))
    a = grid.parse_args(["--kmr-pct", "0.4", "--cmr-pct", "50,100", "--t-end", "2",
                         "--window-start", "1", "--out", str(tmp_path)])
    grid.write_csv(rows, tmp_path / "g.csv")
    data = grid.write_json(rows, a, 1.0, tmp_path / "g.json")
    grid.plot_grid(rows, a, tmp_path / "g.png")
    out = _read_csv(tmp_path / "g.csv")
    assert [r["status"] for r in out] == ["diverged", "ok"]
    assert out[0]["si_bha"] == "nan"
    assert data["n_diverged"] == 1 and data["grid"]["si_bha"][0][0] is None
    assert data["best"]["si_bha"]["cmr_pct"] == 100.0
    assert (tmp_path / "g.png").stat().st_size > 10_000
