"""End-to-end checks of the command-line scripts (run in a subprocess)."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from subproc_util import script_env  # tests/subproc_util.py

ROOT = Path(__file__).resolve().parents[2]
SIMULATE = ROOT / "scripts" / "simulate.py"

METRIC_KEYS = ("si_bha", "si_bit", "ssi", "stick_fraction", "stick_period_s",
               "max_bit_speed_ratio", "off_bottom_fraction", "rop_mm_s", "wall_s", "sim_s")


def _run(*args, timeout=600):
    env = script_env()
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


def _bench_compare():
    import importlib.util

    mod = importlib.import_module('agents.cli.bench_compare')
    return mod


def test_bench_compare_runs_the_exported_tree_not_this_checkout(tmp_path):
    """``scripts/bench_compare.py`` times ``--ref``'s code: the export holds that commit's
    ``drill_env`` and a workload process imports it, not this checkout (nor an editable
    install of it); a name that is not a commit is a one-line error."""
    bc = _bench_compare()
    if subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"],
                      capture_output=True).returncode != 0:
        pytest.skip("not a git checkout")
    (tmp_path / "ref").mkdir()
    (tmp_path / "cache").mkdir()
    commit = bc.export("HEAD", tmp_path / "ref")
    assert len(commit) == 40
    exported = tmp_path / "ref" / "drill_env" / "sim" / "dynamics.py"
    shown = subprocess.run(["git", "-C", str(ROOT), "show", f"{commit}:drill_env/sim/dynamics.py"],
                           capture_output=True, check=True).stdout
    assert exported.read_bytes() == shown
    probe = "import drill_env.sim.params, sys; print(drill_env.sim.params.__file__)"
    out = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path / "cache",
                         env=bc.child_env(tmp_path / "ref", tmp_path / "cache"),
                         capture_output=True, text=True, check=True).stdout.strip()
    assert Path(out).resolve().parent == (tmp_path / "ref" / "drill_env" / "sim").resolve()
    with pytest.raises(ValueError, match="--ref 'no-such-ref' is not a commit"):
        bc.export("no-such-ref", tmp_path / "ref")


def test_bench_sim_phase_split_adds_up_to_the_simulators_steps():
    """``bench_sim.steps_by_phase`` pauses the kernel after every step: its split adds up
    to the steps the simulator takes over the same window in one call, and at the
    paper's rigid point the stuck bit takes far more than its share of the rejections
    (the switch into and out of the stick)."""
    import importlib.util

    from drill_env.sim.simulator import Scenario, Simulator

    bench_sim = importlib.import_module('agents.cli.bench_sim')
    sc = Scenario.paper(kmr_pct=100.0, cmr_pct=100.0)
    sim = Simulator(sc)
    sim.reset_hanging()
    sim.run(60.0, sample_dt=None)
    start = sim.state
    phases = bench_sim.steps_by_phase(sim, 70.0)
    assert sim.t == 60.0  # the split ran on a copy
    one = Simulator(sc)
    one.reset(start)
    one.run(70.0, sample_dt=None)
    assert sum(q["n_accepted"] for q in phases) == one.steps[0]
    assert sum(q["n_rejected"] for q in phases) == one.steps[1]
    for key in ("time", "accepted", "rejected"):
        assert sum(q[key] for q in phases) == pytest.approx(1.0)
    stuck = phases[0]
    assert stuck["time"] > 0.0 and stuck["rejected"] > 2.0 * stuck["time"]
    # the ceiling of a switched stick phase: the stuck attempts' share of the split
    share, ceiling = bench_sim.stuck_ceiling(phases)
    n_all = one.steps[0] + one.steps[1]
    assert share == pytest.approx((stuck["n_accepted"] + stuck["n_rejected"]) / n_all, rel=1e-12)
    assert ceiling == pytest.approx(1.0 / (1.0 - share), rel=1e-12) and ceiling > 1.0
    # two consecutive windows pool their attempts
    both, _ = bench_sim.stuck_ceiling(phases, phases)
    assert both == pytest.approx(share, rel=1e-12)


def test_bench_env_contact_split_replays_the_env_and_adds_up():
    """``bench_env.steps_by_contact`` replays each control step one integrator step at a
    time from a copy of the row (and raises if the replay does not end on the env's state
    bit for bit).  Its split adds up to the env's own step counters over the same
    actions, its time to the control steps' time, and its off-bottom time (the steps in
    flight, and half of each step with a touchdown or lift-off inside: the trapezoid of
    the indicator) to the env's own integral; the stiffness split derived from it is the
    one counted control step by control step.  Under random actions the bit is both in
    flight and on bottom, and in flight on an absorber whose mode is above ``RES_HZ``
    the error control follows the ringing with far shorter steps than on a soft one."""
    import importlib.util

    import gymnasium as gym
    import numpy as np

    bench_env = importlib.import_module('agents.cli.bench_env')
    n = 160  # inside one episode (1,200 steps): the env's counters are never reset
    actions = np.random.default_rng(1).uniform(-1, 1, (n, 4)).astype(np.float32)
    split = bench_env.steps_by_contact(lambda: gym.make(bench_env.ENV_ID), actions, n)
    tab = split["table"]
    env = gym.make(bench_env.ENV_ID)
    env.reset(seed=1)
    hst = env.unwrapped.core.batch.HST[0]
    k_max = env.unwrapped.params.absorber.K_mr_max
    bands = [(lo, hi) for _, lo, hi in bench_env._k_bands(env.unwrapped.params)]
    band_of, cost = np.empty(n, dtype=int), np.empty(n)
    for i, a in enumerate(actions):
        c0 = hst[1] + hst[2]
        _, _, _, _, info = env.step(a)
        cost[i] = hst[1] + hst[2] - c0
        band_of[i] = next(k for k, (lo, hi) in enumerate(bands)
                          if lo <= info["k_mr"] / k_max < hi)
    # the stiffness split, derived from the contact table, is the per-control-step one
    for k, (_, share, per, of_all) in enumerate(bench_env.steps_by_stiffness(split, n)):
        sel = band_of == k
        assert share == pytest.approx(sel.mean(), rel=1e-12)
        if sel.any():
            assert per == pytest.approx(cost[sel].mean(), rel=1e-9)
            assert of_all == pytest.approx(cost[sel].sum() / cost.sum(), rel=1e-9)
    assert tab[..., 1].sum() == hst[1] and tab[..., 2].sum() == hst[2]
    assert tab[..., 3].sum() == hst[4]
    assert tab[..., 0].sum() == pytest.approx(n * env.unwrapped.core.control_dt, rel=1e-12)
    flight = tab[:, 0, 0].sum() + 0.5 * tab[:, 3, 0].sum()
    assert flight == pytest.approx(split["off_bottom_s"], rel=1e-9)
    # the stuck steps (classified at their start) against the env's own stick-time
    # integral (the trapezoid of w < 1 % w_d): they differ by at most the steps that enter
    # or leave the stick
    from drill_env.sim import dynamics as dyn
    stuck_t, stuck_n = split["stuck"]
    assert 0.0 <= stuck_n <= hst[1] + hst[2]
    b = env.unwrapped.core.batch
    assert stuck_t == pytest.approx(b.ACC[0, dyn.A_STICK], abs=1e-3)
    assert tab[:, 0, 1].sum() > 0 and tab[:, 1:3, 1].sum() > 0
    soft, stiff = tab[0, 0], tab[2, 0]
    assert soft[1] > 0 and stiff[1] > 0
    assert stiff[0] / stiff[1] < soft[0] / soft[1] / 3.0


def test_a_closed_output_pipe_ends_a_script_quietly(capsys):
    """``script.py | head``: once the reader has closed the pipe, a script ends with status
    141 (as a tool killed by SIGPIPE) and nothing on stderr -- no one-line error, no
    "Exception ignored" from the interpreter's last flush.  A ``BrokenPipeError`` that is
    not the output's (standard output still open) stays a one-line error, exit 2."""
    env = script_env()
    r, w = os.pipe()
    os.close(r)  # the reader is gone before the script writes
    try:
        proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "sweep.py"), "--kinds"],
                              stdout=w, stderr=subprocess.PIPE, cwd=ROOT, env=env,
                              timeout=300)
    finally:
        os.close(w)
    assert proc.returncode == 141, proc.stderr
    assert proc.stderr == b""
    from agents.cli import common as _cli

    def broken_socket(argv):
        raise BrokenPipeError(32, "Broken pipe")

    assert _cli.run(broken_socket) == 2
    assert "error: [Errno 32] Broken pipe" in capsys.readouterr().err
