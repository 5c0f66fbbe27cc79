"""``scripts/bench_peer.py``: the compiled peer (LSODA through numbalsoda) integrates the
same model as the simulator -- an independent integrator on the same right-hand side,
bit-rock law and regenerative profile -- and the script says in one line when the
optional extra is missing."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "bench_peer.py"


def _env():
    env = os.environ.copy()
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    return env


def test_missing_extra_is_one_line():
    """Without numbalsoda (hidden from the import system): exit status 2, one line naming
    the extra, no traceback."""
    code = ("import sys; sys.modules['numbalsoda'] = None; "
            "from agents.cli.bench_peer import entry; "
            "sys.argv = ['bench_peer.py', '--window', '0.1']; sys.exit(entry())")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=_env(),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "numbalsoda is not installed" in lines[0], r.stderr
    assert ".[peer]" in lines[0] and "Traceback" not in r.stderr


def test_front_and_cpu_at_equal_error():
    """The peer's CPU at an error: interpolated log-log on its front (dominated runs
    dropped), and a bound outside its range."""
    from agents.cli.bench_peer import cpu_at, front

    rows = [{"error": 1e-3, "cpu_s": 1.0}, {"error": 1e-5, "cpu_s": 4.0},
            {"error": 1e-4, "cpu_s": 5.0},  # dominated by the 1e-5 run
            {"failed": "x"}]
    f = front(rows)
    assert f == [(1e-5, 4.0), (1e-3, 1.0)]
    c, how = cpu_at(f, 1e-4)
    assert how == "=" and c == pytest.approx(2.0)  # halfway in log error: sqrt(4 * 1)
    assert cpu_at(f, 1e-2) == (1.0, "<=")
    assert cpu_at(f, 1e-6) == (4.0, ">")


def test_peer_agrees_with_the_simulator(tmp_path):
    """On 0.3 s of the soft absorber's chatter (the bit turns 3.7 rad, more than a blade
    spacing of 2.09 rad, so the profile the peer writes is read again inside the window),
    LSODA at tol 1e-7 reproduces our reference (dt 1e-4 s, tol 1e-11): the bit speed
    within 1e-5 w_d at every millisecond and SI_BHA, SI_bit within 1e-4 relative; the
    tolerance ladder converges towards it (LSODA's tightest run closer than its loosest)."""
    pytest.importorskip("numbalsoda", reason="the peer extra is not installed "
                                             "(pip install -e '.[peer]')")
    js = tmp_path / "peer.json"
    r = subprocess.run([sys.executable, str(SCRIPT), "--windows", "soft absorber",
                        "--window", "0.3", "--quick", "--repeat", "1", "--sub-dt", "2.5e-5",
                        "--json", str(js)], cwd=ROOT, env=_env(), capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "LSODA" in r.stdout and "less CPU" in r.stdout
    data = json.loads(js.read_text())
    (w,) = data["windows"]
    peer = {row["tol"]: row for row in w["rows"] if row["method"] == "LSODA"}
    assert all("failed" not in row for row in peer.values()), peer
    tight = peer[1e-7]
    assert tight["w_dev"] < 1e-5, tight
    assert tight["error"] < 1e-4, tight
    assert peer[1e-7]["w_dev"] < peer[1e-5]["w_dev"], peer
    ours = [row for row in w["rows"] if row["method"] == "ours"]
    assert ours[-1]["error"] < ours[0]["error"] or ours[0]["error"] < 1e-8, ours
    assert w["ratio"] > 0 and w["default_cpu_s"] > 0
