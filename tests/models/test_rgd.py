"""Richard-Germay-Detournay (Germay, Detournay et al.) on the shared machinery: the paper's characteristic
equation P(s) against the kernel's linearisation and against simulated growth/decay of
small perturbations on both sides of the stability boundary; the slow quasi-periodic
transient and the coexistence of regimes (the paper's Fig. 3)."""

import math
import warnings

import numpy as np
import pytest

from drill_env.analysis.linear import rightmost_roots
from drill_env.models.base import ModelSimulator, growth_rate, mean_period
from drill_env.models.rgd import RGDModel, RGDParams, seed_coefficients, seed_P


def _roots(m, k=3):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = rightmost_roots(m.linear_model(), k=k)
    assert res.verified
    return res.roots


@pytest.mark.parametrize("changes", [{}, {"beta": 3.0}, {"delta_star": 8.0},
                                     {"alpha_star": 1e-3, "theta_wf": -1e-3}])
def test_seed_P_vanishes_at_the_kernel_linearisation_roots(changes):
    """P(s) of the paper (Eq. 1), with the kappa, v, chi of the implemented law, is the
    characteristic function of the kernel's own Jacobian + delay: every rightmost root
    of the latter is a root of P (phase II, phase I, another contact transition)."""
    m = RGDModel(**changes)
    c = seed_coefficients(m)
    for s in _roots(m):
        scale = abs(seed_P(s + 0.01 * (1 + abs(s)), **c))
        assert abs(seed_P(s, **c)) < 1e-7 * scale


def test_seed_coefficients_of_the_mapping():
    c = seed_coefficients(RGDModel())
    assert c["chi"] == 0.0  # phase II at the stationary depth of cut (4.07 > delta* 1.1)
    assert c["kappa"] == pytest.approx(0.2676, rel=1e-3)
    # the trajectory-slope argument gives the paper's geometric v = (v0/omega0) kappa
    assert c["v"] == pytest.approx(c["kappa"] * 3.09 / 4.77, rel=1e-4)
    c1 = seed_coefficients(RGDModel(delta_star=8.0))  # phase I: chi = n lambda / delta*
    assert c1["chi"] == pytest.approx(3 * 1.74 / 8.0, rel=1e-12) and c1["kappa"] == 0.0


def test_stationary_motion_is_an_exact_solution():
    m = RGDModel()
    sim = ModelSimulator(m)
    sim.reset_stationary()
    rec = sim.advance(50.0, sample_dt=1.0)
    assert np.max(np.abs(rec.w - 4.77)) < 1e-9 and np.max(np.abs(rec.v_bit - 3.09)) < 1e-9


@pytest.mark.parametrize("beta", [0.31, 1.5, 3.0])
def test_growth_rates_of_small_perturbations_match_the_roots(beta):
    """The boundary lies near beta = 1.85: two weakly unstable roots near +-i below it
    (+7.2e-4 at 0.31, +1.6e-4 at 1.5), stable above (-5.6e-4 at 3).  A small kick of
    the bit speed grows or decays at the rightmost root's rate (to 1e-5)."""
    m = RGDModel(beta=beta)
    s = _roots(m, k=2)[0]
    assert abs(s.imag - 1.0) < 0.05  # the torsional pendulum's pair
    sim = ModelSimulator(m, tol=1e-6)
    st = m.stationary()
    st.y[3] += 1e-3 * 4.77
    sim.reset(st)
    rec = sim.advance(1500.0, sample_dt=0.05)
    sigma, omega = growth_rate(rec.t, rec.w - 4.77, t0=50.0)
    assert sigma == pytest.approx(s.real, abs=1.5e-5)
    assert np.sign(sigma) == np.sign(s.real)
    assert omega == pytest.approx(s.imag, rel=1e-3)


def _kick(m, kick, duration, sample_dt):
    sim = ModelSimulator(m)
    st = m.stationary()
    st.y[3] *= 1.0 + kick
    sim.reset(st)
    return sim.advance(duration, sample_dt=sample_dt)


def test_fig3_slow_transient_and_coexisting_regimes():
    """A small angular perturbation: a slow quasi-periodic transient (the amplitude still
    below 2 % of omega0 after 2000 t*) that eventually converges to the stick-slip limit
    cycle; a large one: the same limit cycle at once (within 50 t*)."""
    m = RGDModel()
    w0 = 4.77
    small = _kick(m, 1e-3, 12000.0, 0.1)
    early = small.t < 2000.0
    assert np.max(np.abs(small.w[early] - w0)) < 0.02 * w0
    late = small.t > 11000.0
    large = _kick(m, -1.0, 300.0, 0.01)  # the bit stopped
    after = large.t > 50.0
    for rec, sel in ((small, late), (large, after)):
        stuck = np.mean(rec.w[sel] < 0.01 * w0)
        assert 0.04 < stuck < 0.08  # stick phases of ~6 % of the cycle
        assert rec.w[sel].max() == pytest.approx(9.60, rel=0.01)  # ~2 omega0 in the slip
    p_small = mean_period(small.t, small.w, w0, 11000.0)
    p_large = mean_period(large.t, large.w, w0, 50.0)
    assert p_large == pytest.approx(6.211, rel=2e-3)
    assert p_small == pytest.approx(p_large, rel=5e-3)  # one attractor


def test_regularisation_effect_is_small():
    """Halving the trajectory-slope regularisation w_eps and doubling the sign steepness
    k_w move the stick-slip period, peak speed and stick fraction by < 1 %."""
    out = []
    for kw in ({}, {"w_eps": 5e-3, "k_w": 2e4}):
        rec = _kick(RGDModel(**kw), -1.0, 200.0, 0.01)
        sel = rec.t > 100.0
        out.append((mean_period(rec.t, rec.w, 4.77, 100.0), rec.w[sel].max(),
                    np.mean(rec.w[sel] < 0.0477)))
    for a, b in zip(*out):
        assert b == pytest.approx(a, rel=1e-2)


def test_params_are_validated():
    with pytest.raises(ValueError, match="psi"):
        RGDParams(psi=-1.0)
    with pytest.raises(ValueError, match="n_blades"):
        RGDParams(n_blades=2.5)
    with pytest.raises(ValueError, match="finite"):
        RGDParams(beta=math.nan)
    with pytest.raises(ValueError, match="unknown"):
        RGDModel(no_such=1.0)

