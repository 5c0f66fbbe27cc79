"""``scripts/bench_peer.py``: the compiled peers (LSODA through numbalsoda, diffrax's
Kvaerno5 on JAX) integrate the same model as the simulator -- independent integrators on
the same right-hand side, bit-rock law and regenerative profile -- and the script says in
one line when the optional extra is missing."""

import importlib.util

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from subproc_util import script_env  # tests/subproc_util.py

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "bench_peer.py"


def _env():
    return script_env()


def _hidden(hide, *args):
    """Run the script with the modules ``hide`` hidden from the import system."""
    code = ("import sys\n"
            f"for m in {list(hide)!r}: sys.modules[m] = None\n"
            "from agents.cli.bench_peer import entry\n"
            f"sys.argv = ['bench_peer.py', *{list(args)!r}]; sys.exit(entry())")
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=_env(),
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("hide,args,names", [
    (("numbalsoda", "jax", "diffrax"), ["--window", "0.1"], ["numbalsoda", "jax"]),
    (("numbalsoda",), ["--peers", "lsoda", "--window", "0.1"], ["numbalsoda"]),
    (("jax", "diffrax"), ["--peers", "kvaerno5", "--window", "0.1"], ["jax and diffrax"]),
])
def test_missing_extra_is_one_line(hide, args, names):
    """Without the peers' packages (hidden from the import system): exit status 2, one
    line naming what is missing and the extra, no traceback."""
    r = _hidden(hide, *args)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and all(n in lines[0] for n in names), r.stderr
    assert ".[peer]" in lines[0] and "Traceback" not in r.stderr


def test_jax_port_is_the_right_hand_side():
    """The JAX peer's equations (a port: JAX traces Python) give ``rhs_core``'s ``f`` to
    rounding at perturbed states of three windows (stick-slip, chatter, the rigid bit),
    the surface read from the same profile and the drawworks ramp on."""
    pytest.importorskip("jax", reason="jax is not installed (pip install -e '.[peer]')")
    import jax
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    from agents.cli import bench_peer as bp
    from drill_env.sim import dynamics as dyn
    from drill_env.sim.bottomhole import read_surface

    rhs = jax.jit(bp.jax_rhs(jnp), static_argnums=5)
    rng = np.random.default_rng(0)
    for name in ("paper point", "soft absorber", "stuck bit", "bit bounce"):
        sc, st = bp.start_state(name)
        p, period = sc.params.to_array(), sc.params.blade_angle
        drive = st.drive.copy()
        drive[dyn.U_RAMP_ON], drive[dyn.U_RAMP_T0], drive[dyn.U_RAMP_B] = 1.0, 0.0, 5.0
        for _ in range(50):
            y = st.y + rng.normal(size=dyn.NX) * dyn.ERR_SCALE * 3
            t = rng.uniform(0.0, 0.5)
            u = drive[:dyn.NUH].copy()
            u[1] = dyn.drawworks_voltage(drive, t)
            S, Sp = read_surface(st.profile, y[dyn.TH], period)
            f, _, _ = dyn.rhs_py(y, u, S, Sp, p)
            fj = np.asarray(rhs(t, y, drive, st.profile, p, period))
            np.testing.assert_allclose(fj, f, rtol=1e-10, atol=1e-12 * np.max(np.abs(f)),
                                       err_msg=name)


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


def test_peers_agree_with_the_simulator(tmp_path):
    """On 0.3 s of the soft absorber's chatter (the bit turns 3.7 rad, more than a blade
    spacing of 2.09 rad, so the profile a peer writes is read again inside the window),
    each peer at tol 1e-7 reproduces our reference (dt 1e-4 s, tol 1e-11): the bit speed
    within 1e-5 w_d at every millisecond and SI_BHA, SI_bit within 1e-4 relative (LSODA
    without its profile writes: 0.14 w_d); its ladder converges towards it (the tightest
    run closer than the loosest)."""
    pytest.importorskip("numbalsoda", reason="the peer extra is not installed "
                                             "(pip install -e '.[peer]')")
    peers = {"lsoda": "LSODA"}
    if importlib.util.find_spec("jax") and importlib.util.find_spec("diffrax"):
        peers["kvaerno5"] = "Kvaerno5"
    js = tmp_path / "peer.json"
    r = subprocess.run([sys.executable, str(SCRIPT), "--windows", "soft absorber",
                        "--window", "0.3", "--quick", "--repeat", "1", "--sub-dt", "2.5e-5",
                        "--peers", *peers, "--json", str(js)], cwd=ROOT, env=_env(),
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "LSODA" in r.stdout and "less CPU" in r.stdout
    data = json.loads(js.read_text())
    (w,) = data["windows"]
    for label in peers.values():
        peer = {row["tol"]: row for row in w["rows"] if row["method"] == label}
        assert set(peer) == {1e-5, 1e-6, 1e-7}, (label, peer)
        assert all("failed" not in row for row in peer.values()), peer
        tight = peer[1e-7]
        assert tight["w_dev"] < 1e-5, tight
        assert tight["error"] < 1e-4, tight
        assert peer[1e-7]["w_dev"] < peer[1e-5]["w_dev"], peer
    ours = [row for row in w["rows"] if row["method"] == "ours"]
    assert ours[-1]["error"] < ours[0]["error"] or ours[0]["error"] < 1e-8, ours
    assert w["ratio"] > 0 and w["default_cpu_s"] > 0


def test_numerics_page_block_is_generated_and_says_what_its_table_shows():
    """The committed ``bench-peer`` block of docs/numerics.md (CPU times: a figure of one
    machine, so not re-run here): written by the script on a clean committed tree, and
    its verdict is the one its own table gives (the least ratio, holds or not)."""
    import re

    from agents.cli import docblocks
    from agents.cli.bench_peer import BLOCK, CLAIM

    text = docblocks.read_block((ROOT / "docs" / "numerics.md").read_text(), BLOCK)
    assert "<!-- generated by scripts/bench_peer.py --update-readme docs/numerics.md" in text
    prov = re.search(r"Measured at commit ([0-9a-f]{10})( \(dirty tree\))?, CPU ", text)
    assert prov, "the block has no provenance line: regenerate it"
    assert not prov.group(2), "the block was measured on a dirty tree: regenerate it"
    rows = [line for line in text.splitlines() if line.startswith("| ") and "---" not in line
            and not line.startswith("| window")]
    assert len(rows) >= 4
    ratios = {}
    for line in rows:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        ratios[cells[0].split(" (")[0]] = float(re.search(r"([0-9.]+)x", cells[-2]).group(1))
    least = min(ratios, key=ratios.get)
    holds = all(v >= CLAIM for v in ratios.values())
    assert ("holds" if holds else "does not hold") + f" (least: " in text
    assert re.search(rf"least: (at most |more than )?{ratios[least]:.1f}x on {least}\)", text)
