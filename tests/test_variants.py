"""Controllers on the literature's variant models, and the benchmark's variant table."""

import csv
import math

import gymnasium as gym
import numpy as np
import pytest

import drill_env  # noqa: F401  (registers the ids)
from agents.variants import CONTROLLERS, VARIANT_IDS, TopDriveImpedance, run_variant


#: seeded developed starts per controller (each a different phase of the stick-slip
#: cycle, ``ModelEnv``'s ``U(0, 2 pi)`` extra settling): one chaotic episode's figures
#: depend on the machine's last bits, their mean over starts does not
K_SEEDS = 5


def _seeded(env_id, controller):
    rows = [run_variant(env_id, controller, seed=s) for s in range(K_SEEDS)]
    assert not any(r["terminated"] for r in rows), rows
    out = {}
    for key in ("si_bha", "stick_fraction"):
        v = np.array([r[key] for r in rows])
        out[key] = (float(v.mean()), float(v.std(ddof=1) / math.sqrt(len(v))))  # mean, s.e.
    return out


def _below(a, b, factor=1.0):
    """``a`` (mean, s.e.) clearly below ``factor`` times ``b``: two standard errors
    apart."""
    return a[0] + 2.0 * a[1] < factor * (b[0] - 2.0 * b[1])


@pytest.mark.chaos
@pytest.mark.parametrize("env_id", VARIANT_IDS)
def test_top_drive_impedance_beats_open_loop(env_id):
    """The top speed yielding to the string torque lowers the SI of every variant
    from its developed stick-slip, and on the torsional stick-slip model (Liu) it
    removes most of the sticking.  Over ``K_SEEDS`` developed starts (seeds 0-4,
    measured: RGD 0.404 -> 0.050; Liu 1.76 / 31 % stick -> 1.45 / 2.5 % (0-4.8 % per
    start); Besselink's axial instability is out of its reach: 1.51 -> 1.41), means
    two standard errors apart: a single episode's stick fraction moves by a few
    percent with the last bit of its start (3.8 % vs 2.4 % between OpenBLAS kernels
    before the variants' stationary solve was made BLAS-free)."""
    ol = _seeded(env_id, "open_loop")
    imp = _seeded(env_id, "top_drive_impedance")
    assert _below(imp["si_bha"], ol["si_bha"]), (ol, imp)
    s_imp, s_ol = imp["stick_fraction"], ol["stick_fraction"]
    assert s_imp[0] + 2.0 * s_imp[1] <= max(0.25 * s_ol[0], 0.03), (ol, imp)
    if env_id == "DrillString-RGD-v0":
        assert _below(imp["si_bha"], ol["si_bha"], 0.25), (ol, imp)
    if env_id == "DrillString-Liu8DOF-v0":
        assert _below(s_imp, s_ol, 0.25), (ol, imp)


def test_impedance_action_and_validation():
    env = gym.make("DrillString-RGD-v0")
    ctrl = TopDriveImpedance.from_env(env, gain=0.5)
    obs, info = env.reset(seed=0)
    a = ctrl.act(obs, info)
    assert a.dtype == np.float32 and a.shape == env.action_space.shape and a[1] == 0.0
    s = dict(info["signals"])
    s["theta_top"] += 0.1  # more twist than the stationary: the top slows down
    assert ctrl.act(obs, {"signals": s})[0] < a[0]
    with pytest.raises(ValueError, match="gain"):
        TopDriveImpedance.from_env(env, gain=-1.0)
    with pytest.raises(ValueError, match="unknown variant controller"):
        run_variant("DrillString-RGD-v0", "nope")
    assert list(CONTROLLERS) == ["open_loop", "top_drive_impedance"]


def test_benchmark_variants_table(tmp_path):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "benchmark.py"
    spec = importlib.util.spec_from_file_location("bench_variants_cli", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = tmp_path / "o"
    assert bench.main(["--quick", "--controllers", "open_loop", "--variants", "--out",
                       str(out), "--no-progress"]) == 0
    rows = list(csv.DictReader(open(out / "variants.csv")))
    rig4 = [(bench.RIG4DOF, c) for c in bench.ENVS[bench.RIG4DOF]]
    assert [(r["env_id"], r["controller"]) for r in rows] == rig4 + [
        (e, c) for e in VARIANT_IDS for c in CONTROLLERS]
    ol = next(r for r in rows if r["env_id"] == bench.RIG4DOF and r["controller"] == "open_loop")
    assert float(ol["stick_fraction"]) > 0.03  # the rigid rig sticks and slips too
    assert "Variant models" in (out / "leaderboard.md").read_text()
