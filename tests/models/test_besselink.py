"""Besselink, van de Wouw & Nijmeijer 2011 on the shared machinery: the axial
stability chart (the paper's Fig. 3, Eq. 21) against the kernel's linearisation and the
simulated growth/decay of small perturbations, and the axial stick-slip limit cycle
whose period is slightly above the delay."""

import math
import warnings

import numpy as np
import pytest

from drill_env.analysis.linear import rightmost_roots
from drill_env.models.base import ModelSimulator, growth_rate, mean_period
from drill_env.models.besselink import (BesselinkModel, BesselinkParams, axial_chart, axial_P,
                                        axial_roots, axial_unstable_count)

D0 = 2 * math.pi * 3.09 / 4.77  # the default depth of cut (phase II), kept at every point


def _model(xi_bar, kappa2_bar, tau_bar, **kw):
    """A frozen-rotation model at a chart point: the bit speed sets tau_bar, the feed
    keeps the stationary depth of cut (phase II, full contact: the paper's Eq. 21)."""
    stretch = math.sqrt(3 * 200.0)
    w0 = stretch * 2 * math.pi / (3 * tau_bar)
    return BesselinkModel(xi_bar=xi_bar, kappa2_bar=kappa2_bar, w0=w0,
                          v0=D0 * w0 / (2 * math.pi), torsion=kw.pop("torsion", False), **kw)


def test_chart_regions_of_the_seed():
    """The paper's Fig. 3: without damping stability only for small delays, the range
    shrinking with the stiffness, several regions at high stiffness; damping 0.5 widens
    it (stable at any delay for a stiff string); the realistic point is unstable."""
    k2 = np.geomspace(1e-2, 1e2, 9)
    tb = np.geomspace(1e-2, 1e2, 9)
    c0 = axial_chart(k2, tb, 0.0)
    c5 = axial_chart(k2, tb, 0.5)
    assert np.all(c0[:3] == 0) and np.all(c0[-1] > 0)  # small delays stable, large not
    assert np.any(np.diff((c0[:, -1] == 0).astype(int)) != 0)
    assert np.sum(c5 == 0) > np.sum(c0 == 0)
    assert np.all(c5[:, -1] == 0)  # kappa_bar^2 = 100, xi_bar = 0.5: stable at any delay
    assert axial_unstable_count(0.1, 0.1, BesselinkParams().tau_bar()) > 0


@pytest.mark.parametrize("point", [(0.5, 10.0, 0.5), (0.0, 1.0, 0.3), (0.5, 0.1, 3.0),
                                   (0.1, 0.1, 10.755)])
def test_eq21_roots_are_the_kernel_linearisation_roots(point):
    m = _model(*point)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = rightmost_roots(m.linear_model(), k=2)
    assert res.verified
    s = res.roots[0] / m.params.stretch  # to stretched time
    r = axial_roots(*point, k=1)[0]
    assert abs(s - r) < 1e-7 * (1 + abs(r))
    assert abs(axial_P(s, *point)) < 1e-7
    assert (r.real > 0) == (axial_unstable_count(*point) > 0)


def test_coupled_torsion_barely_moves_the_axial_root():
    """Fast axial, slow torsional dynamics: at the paper's example the coupled model's
    axial root is Eq. 21's to < 1 %."""
    point = (0.1, 0.1, 10.755)
    r = axial_roots(*point, k=1)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        m = _model(*point, torsion=True)
        rc = rightmost_roots(m.linear_model(), k=4).roots / m.params.stretch
    assert np.min(np.abs(rc - r)) < 0.01 * abs(r)


@pytest.mark.parametrize("point, window", [((0.5, 10.0, 0.5), (0.05, 0.6)),
                                           ((0.5, 0.1, 3.0), (0.5, 12.0))])
def test_simulated_growth_or_decay_matches_eq21(point, window):
    """Both sides of the chart: a stable point (decay -0.436 + 3.33i) and one just past
    the boundary (growth +0.0158 + 1.324i), stretched time."""
    m = _model(*point)
    r = axial_roots(*point, k=1)[0]
    sim = ModelSimulator(m, tol=1e-8, h_max=2e-3)
    st = m.stationary()
    v0 = m.setpoints()[1]
    st.y[1] *= 1.01
    sim.reset(st)
    rec = sim.advance(window[1], sample_dt=2e-4)
    sel = rec.t >= window[0]
    sigma, omega = growth_rate(rec.t[sel], rec.v_bit[sel] - v0)
    stretch = m.params.stretch
    assert sigma / stretch == pytest.approx(r.real, abs=0.01 * abs(r))
    assert omega / stretch == pytest.approx(r.imag, rel=0.01)


def _limit_cycle(model, t_end=40.0, t0=20.0):
    sim = ModelSimulator(model)
    st = model.stationary()
    st.y[1] *= 1.01
    sim.reset(st)
    rec = sim.advance(t_end, sample_dt=1e-3)
    v0 = model.setpoints()[1]
    sel = rec.t >= t0
    period = mean_period(rec.t, rec.v_bit, v0, t0) * model.params.stretch
    return rec, sel, period


def test_axial_stick_slip_limit_cycle_period_slightly_above_the_delay():
    """The paper's Sec. 3.2: the unstable equilibrium (xi_bar = kappa_bar^2 = 0.1,
    tau_bar_n = 10.75) falls into an axial stick-slip cycle -- a long stick (the bit
    standing axially, the wear flats carrying the force) and a short slip -- of period
    tau_bar_n + tau_b, slightly above the delay."""
    m = BesselinkModel(torsion=False)
    tau = m.params.tau_bar()
    rec, sel, period = _limit_cycle(m)
    v0 = m.setpoints()[1]
    assert tau < period < 1.25 * tau
    stick = np.mean(np.abs(rec.v_bit[sel]) < 0.01 * v0)
    assert 0.5 < stick < 0.9
    assert np.all(rec.phase[sel] > 0)  # no bit bounce
    # the steeper contact step: the same cycle
    _, _, p2 = _limit_cycle(BesselinkModel(torsion=False, k_q=3200.0))
    assert p2 == pytest.approx(period, rel=5e-3)


def test_coupled_model_has_the_axial_cycle_at_its_own_delay():
    """With the torsion free the bit speed varies (the axial cycle drives the torsion),
    the delay with it: the axial cycle is still slightly longer than the delay at the
    mean bit speed."""
    m = BesselinkModel()
    rec, sel, period = _limit_cycle(m, t_end=12.0, t0=6.0)
    tau = m.params.tau_bar(float(np.mean(rec.w[sel])))
    assert tau < period < 1.25 * tau
    assert np.all(rec.w[sel] > 0)


def test_params_are_validated():
    with pytest.raises(ValueError, match="kappa2_bar"):
        BesselinkParams(kappa2_bar=0.0)
    with pytest.raises(ValueError, match="torsion"):
        BesselinkParams(torsion=1)
    p = BesselinkParams()
    assert p.kappa2() == pytest.approx(0.1 * 600) and p.xi() == pytest.approx(0.1 * math.sqrt(600))

