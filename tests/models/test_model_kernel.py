"""The generic variant-model kernel (drill_env.models.kernel): linear algebra, the
integrator against scipy's Radau (with and without the regenerative delay), sample
times, accumulators, divergence reporting."""

import math

import numba as nb
import numpy as np
import pytest
from scipy.integrate import Radau, solve_ivp

from drill_env.sim import dynamics as dyn
from drill_env.sim.bitrock import NF
from drill_env.models import kernel
from drill_env.models.base import ModelSimulator, SimulationDiverged
from drill_env.models.rgd import RGDModel, family_rhs
from drill_env.sim.reference import _History


# -- linear algebra -------------------------------------------------------------------
def test_lu_partial_pivoting_matches_numpy():
    rng = np.random.default_rng(0)
    for n in (2, 6, 17):
        for _ in range(5):
            A = rng.normal(size=(n, n))
            A[0, 0] = 0.0  # no pivoting would divide by zero here
            b = rng.normal(size=n)
            a = A.copy()
            piv = np.zeros(n, dtype=np.int64)
            assert kernel.lu_factor(a, piv)
            x = b.copy()
            kernel.lu_solve(a, piv, x)
            np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)


def test_lu_reports_a_singular_matrix():
    a = np.array([[1.0, 2.0], [2.0, 4.0]])
    assert not kernel.lu_factor(a, np.zeros(2, dtype=np.int64))


# -- a delay-free stiff test model ------------------------------------------------------
# Van der Pol (mu = 50, stiff) in slots 0-1, an angle turning at 1 rad/s in slot 2 (the
# profile's bit angle) and an axial position held above the rock in slot 3 (d < 0: no
# bit forces), to test the integrator alone.
MU = 50.0


@nb.njit
def _vdp_rhs(y, t, u, S, Sp, p, f, jac, frc, want_jac):
    for i in range(NF):
        frc[i] = 0.0
    f[0] = y[1]
    f[1] = p[0] * (1.0 - y[0] * y[0]) * y[1] - y[0]
    f[2] = u[0]
    f[3] = 0.0
    if want_jac:
        for i in range(4):
            for j in range(4):
                jac[i, j] = 0.0
        jac[0, 1] = 1.0
        jac[1, 0] = -2.0 * p[0] * y[0] * y[1] - 1.0
        jac[1, 1] = p[0] * (1.0 - y[0] * y[0])
    return 3.0 * (y[3] - S)


@nb.njit
def _vdp_integrand(y, u, frc, p, out):
    for k in range(kernel.NG):
        out[k] = 0.0
    out[0] = y[0] * y[0]
    out[kernel.G_SPEED] = u[0]


def _fresh_acc():
    acc = np.zeros(dyn.NACC)
    acc[dyn.A_WMAX] = acc[dyn.A_WOBMAX] = acc[dyn.A_TOBMAX] = -np.inf
    acc[dyn.A_WMIN] = np.inf
    return acc


def _run_vdp(t_end, tol, sample_dt=0.0, h_max=0.05):
    y = np.array([2.0, 0.0, 0.0, -1.0])
    prof = np.zeros(64)
    meta = np.array([-1.0, 0.0])
    hst = np.zeros(kernel.NHST)
    acc = _fresh_acc()
    nrec = int(t_end / sample_dt) + 1 if sample_dt > 0 else 1
    rec = np.empty((nrec, kernel.rec_width(4)))
    status, t, nrow = kernel.advance(
        _vdp_rhs, _vdp_integrand, y, prof, meta, 0.0, t_end, h_max, tol, hst, np.array([1.0]),
        np.array([MU]), 2, 3, 2 * math.pi / 3, np.array([1.0, 1.0, 1.0, 1.0]),
        np.array([1.0, 1.0, 0.0, 0.0]), np.full(4, np.inf), sample_dt, 0.0, rec, acc)
    return status, t, y, rec[:nrow], acc, hst


def test_kernel_matches_radau_on_a_stiff_oscillator():
    ref = solve_ivp(lambda t, y: [y[1], MU * (1 - y[0] ** 2) * y[1] - y[0]], (0, 20.0),
                    [2.0, 0.0], method="Radau", rtol=1e-11, atol=1e-12)
    errs = []
    for tol in (1e-5, 1e-7):
        status, t, y, _, _, hst = _run_vdp(20.0, tol)
        assert status == kernel.OK and t == 20.0
        errs.append(abs(y[0] - ref.y[0, -1]) + abs(y[1] - ref.y[1, -1]) / MU)
        assert hst[1] > 0
    assert errs[1] < 1e-4
    assert errs[1] < errs[0] / 10  # converges as the tolerance tightens


def test_kernel_lands_on_sample_times_and_integrates_exactly():
    status, t, y, rec, acc, _ = _run_vdp(5.0, 1e-7, sample_dt=0.25)
    assert status == kernel.OK
    np.testing.assert_array_equal(rec[:, kernel.REC_T], 0.25 * np.arange(1, 21))
    assert acc[dyn.A_TIME] == pytest.approx(5.0, abs=1e-12)
    # the angle advances at u = 1 exactly; the trapezoid integral of x^2 against Radau
    np.testing.assert_allclose(rec[:, kernel.REC_Y0 + 2], rec[:, kernel.REC_T], rtol=1e-12)
    ref = solve_ivp(lambda t, z: [z[1], MU * (1 - z[0] ** 2) * z[1] - z[0], z[0] ** 2],
                    (0, 5.0), [2.0, 0.0, 0.0], method="Radau", rtol=1e-11, atol=1e-12)
    assert acc[dyn.A_EW2] == pytest.approx(ref.y[2, -1], rel=2e-3)
    assert acc[dyn.A_WMAX] == acc[dyn.A_WMIN] == 1.0


def test_one_long_call_equals_calls_ending_on_sample_times():
    _, _, y1, _, acc1, h1 = _run_vdp(4.0, 1e-6, sample_dt=0.5)
    y = np.array([2.0, 0.0, 0.0, -1.0])
    prof, meta = np.zeros(64), np.array([-1.0, 0.0])
    hst = np.zeros(kernel.NHST)
    acc = _fresh_acc()
    rec = np.empty((2, kernel.rec_width(4)))
    t = 0.0
    for k in range(8):
        _, t, _ = kernel.advance(
            _vdp_rhs, _vdp_integrand, y, prof, meta, t, 0.5 * (k + 1), 0.05, 1e-6, hst,
            np.array([1.0]), np.array([MU]), 2, 3, 2 * math.pi / 3, np.ones(4),
            np.array([1.0, 1.0, 0.0, 0.0]), np.full(4, np.inf), 0.5, 0.0, rec, acc)
    np.testing.assert_array_equal(y, y1)
    np.testing.assert_array_equal(hst, h1)


def test_bounds_are_reported_as_divergence():
    y = np.array([2.0, 0.0, 0.0, -1.0])
    status, t, nrow = kernel.advance(
        _vdp_rhs, _vdp_integrand, y, np.zeros(64), np.array([-1.0, 0.0]), 0.0, 5.0, 0.05,
        1e-6, np.zeros(kernel.NHST), np.array([1.0]), np.array([MU]), 2, 3, 2 * math.pi / 3,
        np.ones(4), np.array([1.0, 1.0, 0.0, 0.0]), np.array([np.inf, np.inf, 3.0, np.inf]),
        0.0, 0.0, np.empty((1, 9)), _fresh_acc())
    # the angle turns at 1 rad/s: beyond its bound 3 rad just before t = 3
    assert status == kernel.BOUNDS and 2.9 < t <= 3.0
    assert abs(y[2]) <= 3.0 and np.all(np.isfinite(y))


def test_simulator_raises_simulation_diverged_with_the_status_text():
    m = RGDModel()
    sim = ModelSimulator(m)
    st = m.stationary()
    st.y[3] = 1e5  # bit speed beyond the model's bound
    sim.reset(st)
    with pytest.raises(SimulationDiverged) as ei:
        sim.advance(1.0)
    assert "beyond physical bounds" in str(ei.value)


# -- with the regenerative delay: RGD against a Radau + history reference -------------
def _radau_delay_reference(model, state, duration, rtol=1e-9):
    """scipy's Radau on the same right-hand side with an independent delay: the surface
    as the history H(psi) of the blade path, S(theta) = H(theta - period) (the history
    class of drill_env.sim.reference), sampled from Radau's dense output."""
    period = model.period
    nc = state.profile.shape[0]
    dphi = period / nc
    m_now = math.floor(state.y[model.i_theta] / dphi - 0.5)
    ms = np.arange(m_now, m_now + nc)
    hist = _History(np.append((ms + 0.5) * dphi - period, (m_now + 0.5) * dphi),
                    np.append(state.profile[np.mod(ms, nc)], state.meta[1]))
    n = model.n
    f, jac, frc = np.empty(n), np.zeros((n, n)), np.empty(NF)
    u, p = state.u, model.p

    def fun(t, y):
        S, Sp = hist(y[model.i_theta] - period)
        family_rhs(y, t, u, S, Sp, p, f, jac, frc, False)
        return f.copy()

    def jacf(t, y):
        S, Sp = hist(y[model.i_theta] - period)
        family_rhs(y, t, u, S, Sp, p, f, jac, frc, True)
        return jac.copy()

    solver = Radau(fun, 0.0, state.y.copy(), duration, rtol=rtol,
                   atol=rtol * model.err_scale(), jac=jacf, max_step=0.02)
    while solver.status == "running":
        solver.step()
        dense = solver.dense_output()
        for tt in np.linspace(solver.t_old, solver.t, 6)[1:]:
            yy = dense(tt)
            q = yy[model.i_theta]
            if q > hist.psi[hist.n - 1]:
                hist.append(q, max(hist(q - period)[0], yy[model.i_xbit]))
    assert solver.status == "finished"
    return solver.y


def test_rgd_with_the_delay_matches_radau():
    """A 40 % speed kick at beta = 0.31: large axial and torsional transients through
    the regenerative delay (the bit decelerates towards stick)."""
    m = RGDModel()
    st = m.stationary()
    st.y[3] *= 1.4
    ref = _radau_delay_reference(m, st, 4.0)
    sim = ModelSimulator(m, tol=1e-7)
    sim.reset(st)
    sim.advance(4.0)
    y = sim.state.y
    scale = m.err_scale()
    assert np.max(np.abs(y - ref) / scale) < 2e-3
    assert abs(y[3] - ref[3]) < 2e-3 * m.setpoints()[0]
