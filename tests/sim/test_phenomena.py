"""The paper's phenomena and the numerics' convergence, on full simulations.

Each scenario is simulated the paper's way (hanging start, lowered onto the rock,
150 s, metrics over 60-150 s) once per test session.
"""

import functools

import numpy as np
import pytest

from drill_env.sim import metrics
from drill_env.sim.simulator import (DEFAULT_DT, DEFAULT_TOL, Inputs, Scenario,
                                     SimulationDiverged, Simulator, operating_point, steady_start,
                                     summarize)


@functools.lru_cache(maxsize=None)
def paper_run(kmr_pct, cmr_pct, dt=DEFAULT_DT, tol=DEFAULT_TOL):
    sc = Scenario.paper(kmr_pct=kmr_pct, cmr_pct=cmr_pct)
    sim = Simulator(sc, dt=dt, tol=tol)
    sim.reset_hanging()
    rec = sim.run(150.0, sample_dt=0.01)
    return sc, rec, summarize(rec, sc, window_start=60.0)


def test_steady_drilling_reaches_the_analytic_operating_point():
    sc, rec, s = paper_run(0.4, 100)  # smooth drilling: the mean is the steady state
    w = rec.window(60.0)
    op = operating_point(sc)
    for name, ref in (("doc", op.doc), ("wob", op.wob), ("tob", op.tob)):
        assert np.mean(getattr(w, name)) == pytest.approx(ref, rel=0.01), name
    # and the analytic point is the model page's (docs/model.md): 3.5 mm/rev, 63.4 kN, 5.34 kN m
    assert np.mean(w.doc) == pytest.approx(3.5e-3, rel=0.01)
    assert np.mean(w.wob) == pytest.approx(63.4e3, rel=0.01)
    assert np.mean(w.tob) == pytest.approx(5.34e3, rel=0.01)
    assert s["rop_mm_s"] == pytest.approx(op.v * 1e3, rel=0.01)


@pytest.mark.chaos
def test_rigid_absorber_gives_stick_slip_at_the_torsional_mode():
    sc, rec, s = paper_run(100, 100)
    assert s["stick_fraction"] > 0.02
    assert s["min_bit_speed_ratio"] < 0.01  # the bit stops
    assert 1.7 < s["max_bit_speed_ratio"] < 2.5  # and slips to about twice w_d
    f_mode = np.sqrt(sc.params.K / sc.params.J) / (2 * np.pi)  # 0.42 Hz
    assert 0.9 < 1.0 / (s["stick_period_s"] * f_mode) < 1.05  # stick-slip near ~0.4 Hz
    assert s["si_bha"] > 0.5
    # strong coupled axial oscillation: the BHA velocity swings well beyond the feed
    w = rec.window(60.0)
    assert w.v_a.max() > 2 * sc.vd and w.v_a.min() < 0.2 * sc.vd


def test_soft_damped_absorber_gives_smooth_drilling():
    sc, rec, s = paper_run(0.4, 100)
    assert s["stick_fraction"] == 0.0
    # resolved, the soft absorber keeps a small chaotic chatter of the bit after the
    # paper's start (SI 0.03-0.045 over [60, 150] s on the convergence ladder; the
    # under-resolved integrator of old damped it to 0.009): smooth next to 0.84 at 100 %
    assert s["si_bha"] < 0.06 and s["si_bit"] < 0.06
    assert s["off_bottom_fraction"] == 0.0


@pytest.mark.chaos
def test_paper_optimum_reduces_torsional_and_bha_axial_rms():
    """100 %/100 % -> 0.4 %/50 %: the paper reports 96 % (torsional) and 92 % (axial)."""
    _, _, rigid = paper_run(100, 100)
    _, _, tuned = paper_run(0.4, 50)
    assert 1 - tuned["rms_w"] / rigid["rms_w"] > 0.92
    assert 1 - tuned["rms_v_bha"] / rigid["rms_v_bha"] > 0.90
    assert tuned["stick_fraction"] == 0.0
    # ... but the soft absorber lets the bit chatter on it (seen only with v_bit)
    assert tuned["si_bit"] > 10 * tuned["si_bha"]


def test_too_soft_absorber_bit_violent_bha_calm():
    _, _, s = paper_run(0.001, 100)
    assert s["rms_v_bit"] > 1.0 and s["rms_v_bha"] < 0.2


@pytest.mark.chaos
def test_halving_the_step_converges():
    """Halving every step (max step / 2, tolerance / 8: the error estimate is
    O(h^3)) changes si_bit and the stick-slip period of 100 %/100 % by < 1 %."""
    _, _, a = paper_run(100, 100)
    _, _, b = paper_run(100, 100, DEFAULT_DT / 2, DEFAULT_TOL / 8)
    assert a["si_bit"] == pytest.approx(b["si_bit"], rel=0.01)
    assert a["stick_period_s"] == pytest.approx(b["stick_period_s"], rel=0.01)
    assert a["si_bha"] == pytest.approx(b["si_bha"], rel=0.01)


@pytest.mark.slow
def test_random_inputs_over_full_actuator_range_stay_finite():
    """Ten simulated minutes of random inputs (new every 0.5 s) over the whole range:
    V_CD 0-1.5x, V_c 0-2x nominal, K_mr 0.001-100 %, C_mr 1-100 % (log-uniform).

    Nothing returned is ever NaN/inf.  A nearly free bit (K_mr ~ 0.003 %, C_mr ~ 1 %)
    can run away on the rock -- tens of m/s, a 0.4 m depth of cut: the lumped model
    has no absorber stroke limit, and scipy's Radau reproduces it -- and that must
    be reported as divergence, with a finite last good state; the run then goes on
    from a new steady start.
    """
    sc = Scenario.paper()
    rng = np.random.default_rng(2025)
    sim = Simulator(sc)
    sim.reset_hanging()
    sim.run(20.0, sample_dt=None)
    simulated, runaways = 0.0, 0
    for _ in range(1200):
        u = Inputs(sc.v_cd * rng.uniform(0, 1.5), sc.v_c * rng.uniform(0, 2.0),
                   sc.params.K_mr_max * 10 ** rng.uniform(-5, 0),
                   sc.params.C_mr_max * 10 ** rng.uniform(-2, 0))
        try:
            rec = sim.advance(0.5, u, sample_dt=0.05)
        except SimulationDiverged as exc:
            assert exc.reason == "state beyond physical bounds"
            assert np.all(np.isfinite(exc.state.y))
            runaways += 1
            sim.reset(steady_start(sc))
            continue
        simulated += 0.5
        assert np.all(np.isfinite(rec.data))
        assert np.all(np.isfinite(sim.state.y))
    assert simulated >= 590.0 and runaways <= 5
