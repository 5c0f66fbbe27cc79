"""End-to-end checks of the command-line scripts (run in a subprocess)."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SIMULATE = ROOT / "scripts" / "simulate.py"

METRIC_KEYS = ("si_bha", "si_bit", "ssi", "stick_fraction", "stick_period_s",
               "max_bit_speed_ratio", "off_bottom_fraction", "rop_mm_s", "wall_s", "sim_s")


def _run(*args, timeout=600):
    env = os.environ.copy()
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    return subprocess.run([sys.executable, str(SIMULATE), *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_simulate_short_run_writes_json_and_plot(tmp_path):
    js = tmp_path / "out" / "paper.json"
    png = tmp_path / "fig" / "fig4.png"
    proc = _run("--t-end", "8", "--window-start", "4", "--json", str(js), "--plot", str(png),
                "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert "si_bha" in proc.stdout  # the printed table
    with open(js) as fh:
        data = json.load(fh)  # strict JSON: NaN/inf were written as null
    for key in METRIC_KEYS:
        assert key in data, key
        v = data[key]
        assert v is None or (isinstance(v, (int, float)) and math.isfinite(v)), (key, v)
    assert data["sim_s"] == 8
    assert data["wall_s"] > 0
    assert data["window_s"] == pytest.approx(4.0)
    assert data["steps_accepted"] > 0 and data["steps_rejected"] >= 0
    assert data["wd_rpm"] == 120 and data["vd_mm_s"] == 7
    assert png.exists() and png.stat().st_size > 20_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("args", [
    ("--wd-rpm", "-5"),
    ("--vd-mm-s", "0"),
    ("--kmr-pct", "150"),
    ("--cmr-pct", "0"),
    ("--t-end", "10", "--window-start", "20"),
    ("--dt", "0.5"),
])
def test_simulate_bad_arguments_are_usage_errors(args):
    proc = _run(*args, "--no-progress", timeout=120)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "error:" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stdout == ""  # rejected before any simulation


def test_simulate_bad_speed_message_names_the_option():
    proc = _run("--wd-rpm", "-5", timeout=120)
    assert proc.returncode == 2
    assert "--wd-rpm" in proc.stderr
