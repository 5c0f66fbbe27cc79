"""Samples do not touch the trajectory, and the window metrics come from the steps.

The simulator samples from the steps' interpolants (``drill_env.sim.dynamics.advance``),
so the steps taken, the final state and the step integrals are the same for any
``sample_dt`` and with or without the progress pauses; :func:`summarize` takes its
integral metrics from the step integrals, so they agree to rounding whenever the
window's ends lie on both sample grids.
"""

import math

import numpy as np
import pytest

from drill_env.sim.simulator import Scenario, Simulator, summarize

INTEGRAL = ("si_bha", "si_bit", "rms_w", "rms_v_bha", "rms_v_bit", "stick_fraction",
            "off_bottom_fraction", "max_bit_speed_ratio", "min_bit_speed_ratio",
            "rop_mm_s", "mse_mpa", "energy_per_m_mj", "window_s")


@pytest.mark.parametrize("kmr, cmr", [(100.0, 100.0), (0.4, 50.0)])
def test_sample_dt_does_not_change_the_trajectory_or_the_metrics(kmr, cmr):
    sc = Scenario.paper(kmr_pct=kmr, cmr_pct=cmr)
    runs = []
    for sdt, progress in ((0.01, False), (0.004, False), (0.02, True), (None, False)):
        sim = Simulator(sc)
        sim.reset_hanging()
        rec = sim.run(12.0, sample_dt=sdt, progress=progress)
        runs.append((sim.state, sim.steps, rec))
    st0, steps0, rec0 = runs[0]
    for st, steps, rec in runs[1:]:
        assert steps == steps0
        assert st.y.tobytes() == st0.y.tobytes()
        assert st.profile.tobytes() == st0.profile.tobytes()
        assert rec.acc == rec0.acc
    m = [summarize(r, sc, window_start=4.0) for _, _, r in runs[:3]]
    for k in INTEGRAL:
        for other in m[1:]:
            assert other[k] == pytest.approx(m[0][k], rel=1e-9, abs=1e-12), k


def test_window_integrals_equal_split_runs():
    """The integrals between two samples of one run equal the step integrals of a run
    split at those times -- up to the steps the split forces onto them."""
    sc = Scenario.paper(kmr_pct=100.0, cmr_pct=100.0)
    sim = Simulator(sc)
    sim.reset_hanging()
    rec = sim.run(12.0, sample_dt=0.01)
    m = summarize(rec, sc, window_start=6.0)
    split = Simulator(sc)
    split.reset_hanging()
    split.run(6.0, sample_dt=None)
    w = split.run(12.0, sample_dt=None).acc
    T = w["time"]
    si_bha = math.sqrt(0.5 * (w["int_ew2"] + w["int_eva2"]) / T)
    assert T == pytest.approx(6.0, rel=1e-12)
    assert m["window_s"] == pytest.approx(6.0, rel=1e-9)
    # one forced landing at 6 s moves a stick-slip trajectory only slightly
    assert m["si_bha"] == pytest.approx(si_bha, rel=2e-2)
    assert m["stick_fraction"] == pytest.approx(w["stick_time"] / T, abs=5e-3)


def test_interpolated_samples_follow_the_steps():
    """A sample between steps lies on the trajectory: it matches the state of a run
    that ends a step exactly there, to the integrator's accuracy."""
    sc = Scenario.paper(kmr_pct=100.0, cmr_pct=100.0)
    sim = Simulator(sc, tol=1e-6)
    sim.reset_hanging()
    sim.run(8.0, sample_dt=None)
    state = sim.state
    rec = sim.run(8.5, sample_dt=0.05)
    ref = Simulator(sc, tol=1e-6)
    ref.reset(state)
    ws, vs = [], []
    for t in rec.t:
        ref.run(float(t), sample_dt=None)
        ws.append(ref.state.y[10])
        vs.append(ref.state.y[6])
    assert np.max(np.abs(rec.w - ws)) < 2e-3 * sc.wd
    assert np.max(np.abs(rec.v_a - vs)) < 2e-2 * sc.vd


def test_fine_sampling_with_a_long_step_keeps_every_sample():
    """The step that passes a pause may hold many samples (sample_dt << dt)."""
    sc = Scenario.paper(kmr_pct=100.0, cmr_pct=100.0)
    sim = Simulator(sc, dt=0.01)
    sim.reset_hanging()
    rec = sim.run(3.0, sample_dt=1e-4)
    assert len(rec) == 30000
    assert np.allclose(np.diff(rec.t), 1e-4)
