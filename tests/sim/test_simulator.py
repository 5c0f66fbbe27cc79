"""Simulator API: states, schedules, errors, steady start cache, reference solver."""

import math
import time

import numpy as np
import pytest

from drill_env.sim import dynamics as dyn
from drill_env.sim import metrics
from drill_env.sim.reference import solve_radau
from drill_env.sim.simulator import (DEFAULT_TOL, Inputs, Recording, Scenario, SimState,
                                     SimulationDiverged, Simulator, cache_dir, operating_point,
                                     steady_start)


def test_restore_state_reproduces_bit_for_bit(rigid, rigid_steady):
    sim = Simulator(rigid)
    sim.reset(rigid_steady)
    a = sim.advance(1.5, sample_dt=0.01)
    sim.reset(rigid_steady)
    b = sim.advance(1.5, sample_dt=0.01)
    np.testing.assert_array_equal(a.data, b.data)
    assert a.acc == b.acc


def test_schedule_equals_sequential_holds(rigid, rigid_steady):
    lo = Inputs(rigid.v_cd * 0.8, rigid.v_c, rigid.k_mr * 0.01, rigid.c_mr)
    hi = rigid.nominal_inputs
    sim = Simulator(rigid)
    sim.reset(rigid_steady)
    a = sim.advance(1.0, schedule=[(0.0, lo), (0.4, hi)], sample_dt=0.05)
    sim.reset(rigid_steady)
    b = Recording.concat([sim.advance(0.4, lo, sample_dt=0.05),
                          sim.advance(0.6, hi, sample_dt=0.05)])
    np.testing.assert_array_equal(a.data, b.data)
    np.testing.assert_allclose(a.t, np.arange(1, 21) * 0.05, atol=1e-12)
    assert a.k_mr[0] == lo.k_mr and a.k_mr[-1] == hi.k_mr


def test_samples_land_on_exact_times(rigid, rigid_steady):
    sim = Simulator(rigid)
    sim.reset(rigid_steady)
    rec = sim.advance(0.37, sample_dt=0.01)
    assert len(rec) == 37
    np.testing.assert_allclose(rec.t, np.arange(1, 38) * 0.01, atol=1e-12)
    assert sim.t == pytest.approx(0.37, abs=1e-12)


@pytest.mark.parametrize("bad", [(np.nan, 8.0, 1e9, 1e4), (540.0, np.inf, 1e9, 1e4),
                                 (540.0, 8.0, -1.0, 1e4), (540.0, 8.0, 1e9, np.nan)])
def test_nan_or_invalid_inputs_raise(rigid, bad):
    with pytest.raises(ValueError):
        Inputs(*bad)
    sim = Simulator(rigid)
    sim.reset_hanging()
    with pytest.raises(ValueError):
        sim.set_inputs(bad)


def test_invalid_arguments_raise(rigid):
    sim = Simulator(rigid)
    with pytest.raises(RuntimeError, match="reset"):
        sim.advance(1.0)
    sim.reset_hanging()
    for kw in ({"duration": -1.0}, {"duration": float("nan")}, {"duration": 1.0, "sample_dt": 0.0}):
        with pytest.raises(ValueError):
            sim.advance(**kw)
    with pytest.raises(ValueError):
        Simulator(rigid, dt=0.0)
    with pytest.raises(ValueError):
        Scenario.paper(wd_rpm=-10)
    with pytest.raises(ValueError):
        Scenario.paper(kmr_pct=0.0)
    with pytest.raises(ValueError):
        Scenario.paper(vd_mm_s=float("nan"))


def test_diverging_state_raises_and_keeps_last_good_state(rigid, rigid_steady):
    st = rigid_steady.copy()
    st.y[dyn.V_BIT] = 1e3  # a runaway bit: beyond any physical bound
    sim = Simulator(rigid)
    sim.reset(st)
    with pytest.raises(SimulationDiverged, match="diverged") as exc:
        sim.advance(0.1)
    assert np.all(np.isfinite(exc.value.state.y))
    # a blow-up inside the integration (absurd absorber stiffness) is caught as well
    sim.reset(rigid_steady)
    with pytest.raises(SimulationDiverged):
        sim.advance(0.5, Inputs(rigid.v_cd, rigid.v_c, 1e30, 0.0))


def test_state_roundtrip_npz(tmp_path, rigid_steady):
    rigid_steady.to_npz(tmp_path / "s.npz")
    back = SimState.from_npz(tmp_path / "s.npz")
    for f in ("y", "profile", "meta", "drive"):
        np.testing.assert_array_equal(getattr(back, f), getattr(rigid_steady, f))


def test_steady_start_cached_in_memory_and_on_disk(rigid):
    sc = rigid.replace(wd=rigid.wd * 1.05)  # a scenario no other test uses
    t0 = time.perf_counter()
    a = steady_start(sc, settle=20.0)
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    b = steady_start(sc, settle=20.0)
    t_second = time.perf_counter() - t0
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.profile, b.profile)
    assert a.t == 0.0 and a.drive[dyn.U_RAMP_ON] == 0.0
    assert t_second < t_first
    files = list(cache_dir().glob(f"steady-*-{sc.key()}-*-20.npz"))
    assert files, "no disk cache file"
    # the copy handed out is independent of the cache
    a.y[:] = 0.0
    np.testing.assert_array_equal(steady_start(sc, settle=20.0).y, b.y)


def test_operating_point_matches_model_md(rigid):
    op = operating_point(rigid)
    # docs/model.md: d = 3.5 mm/rev, WOB ~ 63.4 kN, TOB ~ 5.34 kN m at 120 rpm / 7 mm/s
    # (the drawworks feed at the formula's 8.01 V is 7.06 mm/s: the brake-balancing
    # current drops R_m I across the armature)
    assert op.v == pytest.approx(7.06e-3, rel=2e-3)
    assert op.doc == pytest.approx(3.5e-3, rel=0.01)
    assert op.wob == pytest.approx(63.4e3, rel=0.01)
    assert op.tob == pytest.approx(5.34e3, rel=0.01)
    assert op.phase == 2


def test_agrees_with_radau_over_a_stick(rigid, rigid_steady):
    """Over 2 s containing a stick phase, the production kernel (adaptive ROS34PW2,
    cell profile) agrees with scipy's Radau (tight tolerances, angle-history delay),
    and converges to it as its tolerance is tightened."""
    sim = Simulator(rigid)
    sim.reset(rigid_steady)
    probe = sim.advance(3.0, sample_dt=0.002)
    on = metrics.stick_onsets(probe.t, probe.w, rigid.wd)
    assert len(on) >= 1
    t_start = round(on[0] - 0.8, 3)
    sim.reset(rigid_steady)
    if t_start > 0:
        sim.advance(t_start)
    st = sim.state
    ref = solve_radau(rigid, st, 2.0, rigid.nominal_inputs, sample_dt=0.002)
    assert (ref.w < 0.01 * rigid.wd).sum() * 0.002 > 0.05  # the window holds a stick

    def errors(tol):
        s = Simulator(rigid, tol=tol)
        s.reset(st)
        rec = s.advance(2.0, sample_dt=0.002)
        rms = lambda a, b: np.sqrt(np.mean((a - b) ** 2))
        return np.array([np.max(np.abs(rec.w - ref.w)) / rigid.wd,
                         rms(rec.v_a, ref.v_a) / rigid.vd, rms(rec.v_bit, ref.v_bit) / rigid.vd,
                         np.max(np.abs(rec.doc - ref.doc)) / 3.5e-3,
                         rms(rec.wob, ref.wob) / 63.4e3])

    default = errors(DEFAULT_TOL)  # w, v_a, v_bit, doc, WOB
    assert np.all(default < [5e-3, 2e-2, 2e-2, 3e-2, 2e-2]), default
    tight = errors(DEFAULT_TOL / 100)
    assert np.all(tight < [2e-4, 2e-4, 5e-4, 5e-4, 5e-4]), tight
    assert np.all(tight < default / 5)
