"""Controllers on the literature's variant models, and the benchmark's variant table."""

import csv
import math

import gymnasium as gym
import numpy as np
import pytest

import drill_env  # noqa: F401  (registers the ids)
from agents.controllers.variants import CONTROLLERS, VARIANT_IDS, TopDriveImpedance, run_variant


#: seeded developed starts per controller (each a different phase of the stick-slip
#: cycle, the variant task's ``U(0, 2 pi)`` extra settling): one chaotic episode's figures
#: depend on the machine's last bits, their distribution over starts does not
K_SEEDS = 5
#: starts of the Liu impedance loop, whose outcome is bimodal (see the test)
K_LIU = 10


def _rows(env_id, controller, k=K_SEEDS):
    rows = [run_variant(env_id, controller, seed=s) for s in range(k)]
    assert not any(r["terminated"] for r in rows), rows
    return rows


def _mean_se(rows, key):
    v = np.array([r[key] for r in rows])
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(len(v)))


def _below(a, b, factor=1.0):
    """``a`` (mean, s.e.) clearly below ``factor`` times ``b``: two standard errors
    apart."""
    return a[0] + 2.0 * a[1] < factor * (b[0] - 2.0 * b[1])


@pytest.mark.chaos
@pytest.mark.parametrize("env_id", VARIANT_IDS)
def test_top_drive_impedance_beats_open_loop(env_id):
    """The top speed yielding to the string torque lowers the SI of every variant
    from its developed stick-slip (means over seeded developed starts, two standard
    errors apart; measured over seeds 0-4: RGD 0.404 -> 0.050, Besselink 1.51 -> 1.41
    -- its instability is axial, out of the loop's reach -- Liu 1.76 -> 1.45).

    On the torsional stick-slip of the Liu model the loop removes most of the
    sticking from most starts, not from all: the outcome is bimodal.  Over seeds 0-9
    (open loop 28-33 % stick) 7 of 10 starts drill with 0-5 % stick, the other 3 stall
    into 13-17 % -- or 37-38 % on another BLAS kernel's last bits (OpenBLAS Prescott:
    the same 7 of 10 below 5 %).  So: at least 4 of the 10 below a quarter of the open
    loop's stick (a 1 % chance to fail at a 70 % success rate per start), and the mean
    not above the open loop's.  (One episode's stick fraction, 2.4 % in the README,
    was 3.8 % on another machine.)"""
    ol = _rows(env_id, "open_loop")
    imp = _rows(env_id, "top_drive_impedance", K_LIU if "Liu" in env_id else K_SEEDS)
    si_ol, si_imp = _mean_se(ol, "si_bha"), _mean_se(imp, "si_bha")
    assert _below(si_imp, si_ol), (si_ol, si_imp)
    st_ol, st_imp = _mean_se(ol, "stick_fraction"), _mean_se(imp, "stick_fraction")
    if env_id == "DrillString-RGD-v0":
        assert _below(si_imp, si_ol, 0.25), (si_ol, si_imp)
    if env_id == "DrillString-Liu8DOF-v0":
        assert st_ol[0] > 0.2, st_ol  # open loop: full stick-slip
        good = sum(r["stick_fraction"] < 0.25 * st_ol[0] for r in imp)
        assert good >= 4, [r["stick_fraction"] for r in imp]
        assert st_imp[0] <= st_ol[0], (st_ol, st_imp)
    else:  # RGD and Besselink do not stick in these episodes
        assert st_imp[0] <= max(st_ol[0], 0.03), (st_ol, st_imp)


def test_impedance_action_and_validation():
    env = gym.make("DrillString-RGD-v0")
    ctrl = TopDriveImpedance.from_env(env, gain=0.5)
    obs, info = env.reset(seed=0)
    a = ctrl.act(obs, info)
    assert a.dtype == np.float32 and a.shape == env.action_space.shape and a[1] == 0.0
    s = dict(info)
    s["theta_top"] += 0.1  # more twist than the stationary: the top slows down
    assert ctrl.act(obs, s)[0] < a[0]
    with pytest.raises(ValueError, match="gain"):
        TopDriveImpedance.from_env(env, gain=-1.0)
    with pytest.raises(ValueError, match="unknown variant controller"):
        run_variant("DrillString-RGD-v0", "nope")
    assert list(CONTROLLERS) == ["open_loop", "top_drive_impedance"]


def test_benchmark_variants_table(tmp_path):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "scripts" / "benchmark.py"
    bench = importlib.import_module("agents.cli.benchmark")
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
