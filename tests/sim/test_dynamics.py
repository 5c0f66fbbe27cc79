"""Right-hand side and integrator kernels: fixed points, Jacobian, energy, linear algebra."""

import math

import numpy as np
import pytest

from drill_env.sim import dynamics as dyn
from drill_env.sim.bitrock import NF
from drill_env.sim.simulator import (Inputs, Scenario, Simulator, equilibrium_state,
                                     hanging_state, operating_point)


def rhs(y, u, S, Sp, p, want_jac=False):
    f = np.empty(dyn.NX)
    jac = np.zeros((dyn.NX, dyn.NX))
    frc = np.empty(NF)
    dyn.rhs_core(y, np.asarray(u, float), S, Sp, p, f, jac, frc, want_jac)
    return f, jac, frc


@pytest.mark.parametrize("kmr_pct", [100.0, 0.4, 0.001])
def test_hanging_equilibrium_is_a_fixed_point(kmr_pct):
    sc = Scenario.paper(kmr_pct=kmr_pct)
    y, v_hold = hanging_state(sc)
    p = sc.params.to_array()
    f, _, frc = rhs(y, [sc.v_cd, v_hold, sc.k_mr, sc.c_mr, 0.0], y[dyn.X_BIT], 0.0, p)
    assert frc[7] == 0  # off bottom, the bit just touching the rock
    spin = np.zeros(dyn.NX)
    spin[dyn.TH] = spin[dyn.TH_RT] = y[dyn.W]  # the bit spins at the set speed
    scale = np.array([1e3, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1e3])
    np.testing.assert_allclose(f / scale, spin / scale, atol=1e-9)
    assert y[dyn.W] == pytest.approx(sc.wd, rel=1e-5)


def test_steady_drilling_is_a_relative_equilibrium(soft):
    st = equilibrium_state(soft)
    op = operating_point(soft)
    p = soft.params.to_array()
    from drill_env.sim.bottomhole import read_surface
    S, Sp = read_surface(st.profile, st.y[dyn.TH], soft.params.blade_angle)
    f, _, frc = rhs(st.y, st.drive[:dyn.NUH], S, Sp, p)
    assert frc[0] == pytest.approx(op.wob, rel=1e-9)
    assert n_blades_doc(st.y[dyn.X_BIT] - S, soft) == pytest.approx(op.doc, rel=1e-9)
    for i in (dyn.W_DW, dyn.V_TOP, dyn.V_A, dyn.V_BIT, dyn.W, dyn.W_RT, dyn.I_RT):
        assert abs(f[i]) < 1e-6 * (1 + abs(st.y[i])) * 1e3, dyn.STATE_NAMES[i]


def n_blades_doc(dx, sc):
    return sc.params.n_blades * dx


def _states():
    sc = Scenario.paper()
    st = equilibrium_state(sc)
    y = st.y.copy()
    out = []
    rng = np.random.default_rng(3)
    for dx, dv, dw in [(0.0, 0.0, 0.0), (-2.6e-3 / 3, -1e-5, 0.0), (-1.2e-3, 2e-3, -1e-6),
                       (5e-3, -2e-5, 3.0), (-5e-3, 0.0, 0.0)]:
        z = y + rng.normal(0, 1, dyn.NX) * np.array([1, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4, 1e-4, 0, 0,
                                                      1e-3, 0, 1e-3, 1e-2, 1])
        z[dyn.X_BIT] += dx
        z[dyn.V_BIT] = dv if dv != 0.0 else z[dyn.V_BIT]
        z[dyn.W] += dw
        out.append(z)
    return sc, out


@pytest.mark.parametrize("k", range(5))
def test_jacobian_matches_central_differences(k):
    sc, states = _states()
    y = states[k]
    p = sc.params.to_array()
    u = [sc.v_cd, sc.v_c, sc.k_mr * 0.3, sc.c_mr * 0.5, 1e-4]
    S0, Sp = y[dyn.X_BIT] - 3.0e-3 / 3, 5.6e-4
    th0 = y[dyn.TH]
    fS = lambda z: rhs(z, u, S0 + Sp * (z[dyn.TH] - th0), Sp, p)[0]
    _, jac, _ = rhs(y, u, S0, Sp, p, True)
    num = np.empty_like(jac)
    for j in range(dyn.NX):
        h = 1e-7 * max(1e-3, abs(y[j])) if j not in (dyn.V_BIT, dyn.W) else 1e-10
        e = np.zeros(dyn.NX)
        e[j] = h
        num[:, j] = (fS(y + e) - fS(y - e)) / (2 * h)
    scale = np.maximum(np.abs(jac), np.abs(num)).max(axis=1, keepdims=True) + 1e-30
    np.testing.assert_allclose(jac / scale, num / scale, atol=2e-5)
    # every entry outside the band is zero (the reduced tridiagonal solve relies on it)
    i, j = np.nonzero(num)
    assert np.all(j - i <= dyn.KU) and np.all(i - j <= dyn.KL)


def test_reduced_tridiagonal_solve_equals_dense_solve():
    sc, states = _states()
    p = sc.params.to_array()
    rng = np.random.default_rng(0)
    for y in states:
        for gh in (1e-5, 1e-3, 3e-2):
            _, jac, _ = rhs(y, [sc.v_cd, sc.v_c, sc.k_mr, sc.c_mr, 0.0], y[dyn.X_BIT] - 1e-3, 5e-4,
                            p, True)
            m = np.eye(dyn.NX) - gh * jac
            lo, dg, up, z = (np.empty(dyn.NRED) for _ in range(4))
            assert dyn.tri_factor(m, gh, lo, dg, up)
            b = rng.normal(size=dyn.NX)
            x = b.copy()
            dyn.tri_solve(m, gh, lo, dg, up, x, z)
            np.testing.assert_allclose(x, np.linalg.solve(m, b), rtol=1e-8, atol=1e-12)


def _generic_tri(m, gh, b):
    """The reduced solve written for any band (the kernel's form before it was written
    out row by row for speed): the band's entries of each chain row, in ascending
    column order, a position column standing for its velocity times ``gh``."""
    lo, dg, up = (np.zeros(dyn.NRED) for _ in range(3))
    for a, r in enumerate(dyn.RED):
        for c in range(max(0, r - dyn.KL), min(dyn.NX, r + dyn.KU + 1)):
            val = m[r, c]
            if val == 0.0:
                continue
            col = c
            if dyn.IS_POS[c]:
                val *= gh
                col = c + 1
            k = dyn.RED_OF[col]
            if k == a:
                dg[a] += val
            elif k == a - 1:
                lo[a] += val
            else:
                up[a] += val
    for a in range(dyn.NRED):
        if a > 0:
            lo[a] *= dg[a - 1]
            dg[a] -= lo[a] * up[a - 1]
        dg[a] = 1.0 / dg[a]
    z = np.empty(dyn.NRED)
    for a, r in enumerate(dyn.RED):
        s = b[r]
        for c in range(max(0, r - dyn.KL), min(dyn.NX, r + dyn.KU + 1)):
            if dyn.IS_POS[c]:
                s -= m[r, c] * b[c]
        z[a] = s
    for a in range(1, dyn.NRED):
        z[a] -= lo[a] * z[a - 1]
    z[-1] *= dg[-1]
    for a in range(dyn.NRED - 2, -1, -1):
        z[a] = (z[a] - up[a] * z[a + 1]) * dg[a]
    x = b.copy()
    x[dyn.RED] = z
    for c in dyn.POS:
        x[c] += gh * x[c + 1]
    return x


@pytest.mark.parametrize("rigid", [False, True])
def test_written_out_tridiagonal_solve_is_the_generic_one_bit_for_bit(rigid):
    """The kernel's row-by-row factor and solve give the same bits as the generic band
    loop, for the model's Jacobians (saturated drives, rigid bit, off bottom) and for
    matrices with every band entry random."""
    sc, states = _states()
    params = sc.params.replace(rigid=True) if rigid else sc.params
    p = params.to_array()
    rng = np.random.default_rng(7)
    mats = []
    for y in states:
        for u in ([sc.v_cd, sc.v_c, sc.k_mr, sc.c_mr, 0.0], [400.0, -400.0, sc.k_mr, 0.0, 1e-4]):
            _, jac, _ = rhs(y, u, y[dyn.X_BIT] - 1e-3 * rng.choice([-1, 1]), 5e-4, p, True)
            mats.append(jac)
    for _ in range(20):  # any band entry, zeros included
        jac = np.zeros((dyn.NX, dyn.NX))
        for i in range(dyn.NX):
            for j in range(max(0, i - dyn.KL), min(dyn.NX, i + dyn.KU + 1)):
                jac[i, j] = rng.normal() * 10.0 ** rng.uniform(-2, 6) * (rng.random() > 0.2)
        mats.append(jac)
    lo, dg, up, z = (np.empty(dyn.NRED) for _ in range(4))
    for jac in mats:
        for gh in (1e-6, 1e-4, 3e-3):
            m = np.eye(dyn.NX) - gh * jac
            if not dyn.tri_factor(m, gh, lo, dg, up):
                continue
            b = rng.normal(size=dyn.NX)
            x = b.copy()
            dyn.tri_solve(m, gh, lo, dg, up, x, z)
            np.testing.assert_array_equal(x.view(np.uint64), _generic_tri(m, gh, b).view(np.uint64))


def mechanical_energy(sim):
    """Kinetic + elastic + gravitational + magnetic energy [J] of the current state."""
    p = sim.scenario.params
    st = sim.state
    y, u = st.y, st.drive
    RN = p.R_dw / p.N_lines
    L = p.L_o + y[dyn.TH_DW] * RN
    stretch = max(y[dyn.X_TOP] - y[dyn.TH_DW] * RN, 0.0)
    e = 0.5 * (p.L_c * y[dyn.I_DW] ** 2 + p.L_i * y[dyn.I_RT] ** 2
               + p.J_dw_eff * y[dyn.W_DW] ** 2 + p.J_rt_eff * y[dyn.W_RT] ** 2
               + p.J * y[dyn.W] ** 2 + p.m_top * y[dyn.V_TOP] ** 2 + p.m_a * y[dyn.V_A] ** 2
               + p.m_bit * y[dyn.V_BIT] ** 2)
    e += 0.5 * (p.k_line(L) * stretch**2 + p.k_ds * (y[dyn.X_TOP] - y[dyn.X_A]) ** 2
                + u[dyn.U_KMR] * (y[dyn.X_A] - y[dyn.X_BIT] - u[dyn.U_Z0]) ** 2
                + p.K * (y[dyn.TH_RT] - y[dyn.TH]) ** 2)
    e -= p.g * (p.m_top * y[dyn.X_TOP] + p.m_a * y[dyn.X_A] + p.m_bit * y[dyn.X_BIT])
    return e


@pytest.mark.parametrize("kmr_pct, cmr_pct", [(100, 100), (0.4, 50), (0.001, 1)])
def test_no_power_off_bottom_energy_never_increases(kmr_pct, cmr_pct):
    sc = Scenario.paper(kmr_pct=kmr_pct, cmr_pct=cmr_pct).replace(rock_gap=1.0)
    sim = Simulator(sc)
    sim.reset_hanging()
    sim.set_inputs(Inputs(0.0, 0.0, sc.k_mr, sc.c_mr))  # motors unpowered (shorted)
    energies = [mechanical_energy(sim)]
    for _ in range(400):
        rec = sim.advance(0.025, sample_dt=0.025)
        assert rec.phase[-1] == 0  # still off bottom
        energies.append(mechanical_energy(sim))
    de = np.diff(energies)
    # the variable-length drill line (K_s(L)) is not exactly conservative: allow 1e-6 J/step
    assert de.max() < 1e-6 * abs(energies[0]) / 400 + 1e-3, de.max()
    assert energies[-1] < energies[0] - 1e3  # the spinning string has slowed down


def _spring_force(y, drive):
    return drive[dyn.U_KMR] * (y[dyn.X_A] - y[dyn.X_BIT] - drive[dyn.U_Z0])


def test_absorber_stiffening_keeps_force_softening_keeps_deflection():
    y = np.zeros(dyn.NX)
    y[dyn.X_A], y[dyn.X_BIT] = 0.010, 0.002  # 8 mm compression
    drive = np.zeros(dyn.NU)
    drive[dyn.U_KMR] = 1e6
    F0 = _spring_force(y, drive)
    dyn.apply_inputs(drive, y, 1.0, 1.0, 4e6, 1e3)  # stiffen: force continuous
    assert _spring_force(y, drive) == pytest.approx(F0, rel=1e-12)
    e_el = y[dyn.X_A] - y[dyn.X_BIT] - drive[dyn.U_Z0]
    dyn.apply_inputs(drive, y, 1.0, 1.0, 2e6, 1e3)  # soften: deflection kept
    assert y[dyn.X_A] - y[dyn.X_BIT] - drive[dyn.U_Z0] == pytest.approx(e_el, rel=1e-12)
    assert _spring_force(y, drive) == pytest.approx(F0 / 2.0, rel=1e-12)


def test_absorber_switching_cannot_pump_energy():
    """Off bottom with the motors unpowered, the absorber stiffness switched every
    25 ms at random over its whole range (and the damping too): the mechanical
    energy never increases -- a semi-active device cannot inject energy."""
    sc = Scenario.paper().replace(rock_gap=1.0)
    p = sc.params
    sim = Simulator(sc)
    sim.reset_hanging()
    rng = np.random.default_rng(1)
    sim.set_inputs(Inputs(0.0, 0.0, sc.k_mr, sc.c_mr))
    sim.advance(0.5)  # let the string start to swing
    energies = [mechanical_energy(sim)]
    for _ in range(200):
        k = p.k_mr(10.0 ** rng.uniform(-5.0, 0.0))
        c = p.c_mr(10.0 ** rng.uniform(-2.0, 0.0))
        sim.set_inputs(Inputs(0.0, 0.0, k, c))
        energies.append(mechanical_energy(sim))  # the switch itself
        sim.advance(0.025)
        energies.append(mechanical_energy(sim))
    de = np.diff(energies)
    assert de.max() < 1e-6 * abs(energies[0]) / 400 + 1e-3, de.max()


def rosenbrock_step(f, jac, t, y, h, ft=None):
    """One step of the kernel's Rosenbrock tableau on a small dense ODE (reference
    implementation of the same stage equations, for the order tests)."""
    n = y.size
    M = np.eye(n) / (h * dyn.GAMMA) - jac(t, y)
    us = []
    for i in range(dyn.NSTAGE):
        yi = y + sum(dyn.TAB_A[i, j] * us[j] for j in range(i))
        r = f(t + dyn.TAB_CT[i] * h, yi) + sum(dyn.TAB_C[i, j] / h * us[j] for j in range(i))
        if ft is not None:
            r = r + dyn.TAB_GT[i] * h * ft(t, y)
        us.append(np.linalg.solve(M, r))
    y_new = y + sum(dyn.TAB_M[j] * us[j] for j in range(dyn.NSTAGE))
    err = sum(dyn.TAB_E[j] * us[j] for j in range(dyn.NSTAGE))
    return y_new, err


def _global_error(f, jac, ft, y0, exact, n):
    h, y, t = 1.0 / n, np.array(y0, float), 0.0
    for _ in range(n):
        y, _ = rosenbrock_step(f, jac, t, y, h, ft)
        t += h
    return np.abs(y - exact).max()


def test_tableau_is_third_order_with_second_order_embedding():
    # nonlinear: y' = -y^2, y(1) = 1/2
    f = lambda t, y: -y**2
    jac = lambda t, y: np.array([[-2.0 * y[0]]])
    errs = [_global_error(f, jac, None, [1.0], 0.5, n) for n in (10, 20, 40, 80)]
    assert np.all(np.log2(np.array(errs[:-1]) / np.array(errs[1:])) > 2.8), errs
    local = [np.abs(rosenbrock_step(f, jac, 0.0, np.array([1.0]), h)[1]).max()
             for h in (0.1, 0.05, 0.025)]
    assert np.all(np.log2(np.array(local[:-1]) / np.array(local[1:])) > 2.6), local
    # stiff and non-autonomous (Prothero-Robinson): y' = lam (y - sin t) + cos t, y = sin t;
    # in the stiff limit h |lam| >> 1 the order is 2 (the stiff order)
    lam = -1e4
    f = lambda t, y: lam * (y - np.sin(t)) + np.cos(t)
    jac = lambda t, y: np.array([[lam]])
    ft = lambda t, y: np.array([-lam * np.cos(t) - np.sin(t)])
    errs = [_global_error(f, jac, ft, [0.0], np.sin(1.0), n) for n in (10, 20, 40)]
    assert np.all(np.log2(np.array(errs[:-1]) / np.array(errs[1:])) > 1.9), errs
    assert errs[-1] < 1e-8
    # non-autonomous, non-stiff: y' = cos(t) y, y = exp(sin t): third order; the f_t
    # stage terms (the kernel applies them to the drawworks ramp) lower the error
    # constant, and as a W-method the order holds without them too
    f = lambda t, y: np.cos(t) * y
    jac = lambda t, y: np.array([[np.cos(t)]])
    ft = lambda t, y: -np.sin(t) * y
    exact = np.exp(np.sin(1.0))
    errs = [_global_error(f, jac, ft, [1.0], exact, n) for n in (10, 20, 40)]
    assert np.all(np.log2(np.array(errs[:-1]) / np.array(errs[1:])) > 2.8), errs
    no_ft = [_global_error(f, jac, None, [1.0], exact, n) for n in (10, 20, 40)]
    assert np.all(np.log2(np.array(no_ft[:-1]) / np.array(no_ft[1:])) > 2.8), no_ft
    assert np.all(np.array(errs) < 0.7 * np.array(no_ft))


def test_tableau_is_l_stable():
    # stability function on y' = z y / h: R(z) -> 0 as z -> -inf, |R| <= 1 on the left half plane
    def R(z):
        y, _ = rosenbrock_step(lambda t, y: z * y, lambda t, y: np.array([[z]]), 0.0,
                               np.array([1.0 + 0j]), 1.0)
        return y[0]
    assert abs(R(-1e9)) < 1e-6
    for z in (-1.0, -10.0, -100.0, 1j * 5.0, -0.1 + 30j, -1e3 + 1e3j):
        assert abs(R(complex(z))) <= 1.0 + 1e-12
    for z in (-0.2, -0.1):  # R(z) = e^z + O(z^4): a third-order method
        assert abs(R(z) - np.exp(z)) < 0.2 * abs(z) ** 4
