"""The 4-DOF rig without absorber (``DrillString-Rig4DOF-v0``, ``RigParams.rig4dof``).

The bit rigid on the BHA is a configuration of the main model (``Absorber.rigid``);
these tests validate it against the main model with a very stiff, damped absorber
(``K_mr`` and ``C_mr`` at 100 %, 1 000 %, 10 000 % of the device's maxima), whose
results must converge to it, and against what the 2016 thesis (Eliyathamby 2016) reports
for its rig.
"""

import math
import warnings

import numpy as np
import pytest

import gymnasium as gym

import drill_env  # noqa: F401  (registers the ids)
from drill_env.sim import dynamics as dyn
from drill_env.analysis.linear import linearize, rightmost_roots
from drill_env.sim.params import P_RIGID, Absorber, RigParams
from drill_env.sim.simulator import (Inputs, Scenario, Simulator, equilibrium_state,
                                     hanging_state, operating_point, summarize)

RIGID = RigParams.rig4dof()
#: the stiff absorbers of the validation: K_mr, C_mr maxima scaled by these factors
STIFF = (1.0, 10.0, 100.0)


def stiff_params(factor: float) -> RigParams:
    """The main model with the absorber's 100 % values scaled by ``factor``."""
    p = RigParams()
    return p.replace(K_mr_max=p.K_mr_max * factor, C_mr_max=p.C_mr_max * factor)


def run(params, T, wd_rpm=120.0, start="hanging", inputs_scale=None, sample_dt=0.01,
        tol=dyn.DEFAULT_TOL):
    """Simulate ``T`` s from the hanging start (the paper's, ramped feed) or from the
    steady-drilling equilibrium under nominal inputs scaled by ``inputs_scale``."""
    sc = Scenario.paper(wd_rpm=wd_rpm, params=params)
    sim = Simulator(sc, tol=tol)
    if start == "hanging":
        sim.reset_hanging()
        return sc, sim, sim.run(T, sample_dt=sample_dt)
    sim.reset_equilibrium()
    s = inputs_scale
    inp = Inputs(sc.v_cd * s, sc.v_c * s, sc.k_mr, sc.c_mr)
    return sc, sim, sim.advance(T, inp, sample_dt=sample_dt)


def max_errors(rec, ref, names=("w", "v_bit", "wob")):
    return np.array([np.max(np.abs(getattr(rec, k) - getattr(ref, k))) for k in names])


# -- the configuration ----------------------------------------------------------------------
def test_configuration_flag_and_thesis_table():
    assert RIGID.absorber.rigid and not RigParams().absorber.rigid
    assert RIGID.rigid  # flat access
    assert RIGID.to_array()[P_RIGID] == 1.0 and RigParams().to_array()[P_RIGID] == 0.0
    assert RigParams().replace(rigid=True) == RIGID
    with pytest.raises(ValueError, match="rigid"):
        Absorber(rigid=1)
    th = RigParams.thesis()
    # every value of the thesis's Table 4 (Eliyathamby 2016) that the model uses
    table = {"C_v": 3.75, "C_ds": 18753.0, "D_line": 0.025, "E_s": 200e9, "E_p": 200e9,
             "F_brake": 130e3, "g": 9.81, "J_dw": 930.0, "J_ms": 23.0, "J_rt": 930.0,
             "J_m": 23.0, "J_bha": 102.5, "J_pipe": 97.5, "J": 135.0, "K_m": 6.0, "K_mo": 6.0,
             "k_ds": 701.4e3, "K": 937.2, "L_p": 1000.0, "L_b": 200.0, "L_o": 20.0,
             "L_c": 0.005, "m_top": 20000.0, "m_f": 10631.0, "m_bha": 30159.3,
             "m_pipe": 28054.5, "m_a": 50142.0, "n_blades": 3, "n_dw": 14.3, "N_lines": 14,
             "n_o": 7.2, "R_b": 0.22, "R_dw": 1.05, "R_m": 0.001, "R_mo": 0.001, "gamma": 1.3,
             "eps": 45e6, "zeta": 0.8, "mu": 0.3, "mu_p": 0.3, "rho_b": 8000.0, "sigma": 45e6}
    for name, value in table.items():
        assert getattr(th, name) == pytest.approx(value, rel=1e-4), name
    # eq. (23): l = l_n = 1.2 mm for the whole bit (Kamel: n l_n = 3.6 mm)
    assert th.wear_length == pytest.approx(1.2e-3) and RIGID.wear_length == pytest.approx(3.6e-3)
    assert th.rigid and RigParams.thesis(L_p=2000.0).L_p == 2000.0


def test_rhs_is_one_mass_and_jacobian_keeps_the_tridiagonal_solve():
    """v_a' = v_bit' = the lump's acceleration under string + rock forces (the
    constraint force cancels); the two rows of the Jacobian are one row, equal to the
    derivatives of f but for the two documented terms; the reduced tridiagonal solve
    equals the dense one and gives BHA and bit the same increments."""
    sc = Scenario.paper(params=RIGID)
    p = RIGID.to_array()
    p2 = RigParams().to_array()  # the two-mass model, here without absorber force
    y0 = equilibrium_state(sc).y
    rng = np.random.default_rng(1)
    m_a, m_bit = RIGID.m_a, RIGID.m_bit
    for k in range(4):
        y = y0 + rng.normal(0, 1, dyn.NX) * np.array([1, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4, 1e-4, 0, 0,
                                                     1e-3, 1.0, 1e-3, 1e-2, 1])
        y[dyn.V_BIT] = y[dyn.V_A] = y0[dyn.V_A] + 1e-3 * (k - 1.5)
        y[dyn.X_BIT] = y[dyn.X_A]
        u = [sc.v_cd, sc.v_c, 3e9 * k, 1e4 * k, 1e-3]  # absorber inputs: ignored
        S, Sp = y[dyn.X_BIT] - 1.2e-3, 5.6e-4 * (1 + 100 * k)
        f, jac, _ = dyn.rhs_py(y, u, S, Sp, p, True)
        f2, _, _ = dyn.rhs_py(y, [sc.v_cd, sc.v_c, 0.0, 0.0, 0.0], S, Sp, p2)
        assert f[dyn.V_A] == f[dyn.V_BIT]
        assert f[dyn.V_A] == pytest.approx((m_a * f2[dyn.V_A] + m_bit * f2[dyn.V_BIT])
                                           / (m_a + m_bit), rel=1e-12, abs=1e-12)
        np.testing.assert_array_equal(np.delete(f, [dyn.V_A, dyn.V_BIT]),
                                      np.delete(f2, [dyn.V_A, dyn.V_BIT]))
        assert np.array_equal(jac[dyn.V_A], jac[dyn.V_BIT])
        # central differences along the constraint (x_bit, v_bit moved with x_a, v_a)
        num = np.empty_like(jac)
        th0 = y[dyn.TH]
        fS = lambda z: dyn.rhs_py(z, u, S + Sp * (z[dyn.TH] - th0), Sp, p)[0]
        for j in range(dyn.NX):
            h = 1e-7 * max(1e-3, abs(y[j])) if j not in (dyn.V_A, dyn.V_BIT, dyn.W) else 1e-10
            e = np.zeros(dyn.NX)
            e[j] = h
            num[:, j] = (fS(y + e) - fS(y - e)) / (2 * h)
        M = m_a + m_bit
        left_out = np.zeros_like(jac)  # the terms the band cannot hold in both rows
        for r in (dyn.V_A, dyn.V_BIT):
            left_out[r, dyn.X_TOP] = RIGID.k_ds / M
            left_out[r, dyn.V_TOP] = RIGID.C_ds / M
            left_out[r, dyn.TH] = num[r, dyn.TH]
        assert abs(num[dyn.V_A, dyn.TH]) > 0  # the profile-slope term is there in f
        scale = np.maximum(np.abs(jac), np.abs(num)).max(axis=1, keepdims=True) + 1e-30
        np.testing.assert_allclose((jac + left_out) / scale, num / scale, atol=2e-5)
        i, j = np.nonzero(jac)
        assert np.all(j - i <= dyn.KU) and np.all(i - j <= dyn.KL)
        for gh in (1e-6, 1e-3, 3e-2):
            m = np.eye(dyn.NX) - gh * jac
            lo, dg, up, z = (np.empty(dyn.NRED) for _ in range(4))
            assert dyn.tri_factor(m, gh, lo, dg, up)
            # the lump's pivots (v_a, v_bit): 1 + gh^2 k / M + gh c / M and its Schur
            # complement, positive (the torsion's may not be with a steep profile)
            assert dg[dyn.RED_OF[dyn.V_A]] > 0 and dg[dyn.RED_OF[dyn.V_BIT]] > 0
            b = rng.normal(size=dyn.NX)
            b[dyn.V_BIT], b[dyn.X_BIT] = b[dyn.V_A], b[dyn.X_A]  # a constrained stage rhs
            x = b.copy()
            dyn.tri_solve(m, gh, lo, dg, up, x, z)
            np.testing.assert_allclose(x, np.linalg.solve(m, b), rtol=1e-8, atol=1e-12)
            assert x[dyn.V_BIT] == pytest.approx(x[dyn.V_A], rel=1e-14, abs=1e-300)


# -- fixed points, operating point -------------------------------------------------------------
def test_hanging_state_is_an_exact_fixed_point():
    sc = Scenario.paper(params=RIGID)
    y, v_hold = hanging_state(sc)
    assert y[dyn.X_BIT] == y[dyn.X_A]
    f, _, frc = dyn.rhs_py(y, [sc.v_cd, v_hold, sc.k_mr, sc.c_mr, 0.0], y[dyn.X_BIT], 0.0,
                    RIGID.to_array())
    assert frc[7] == 0  # off bottom, the bit just touching the rock
    spin = np.zeros(dyn.NX)
    spin[dyn.TH] = spin[dyn.TH_RT] = y[dyn.W]
    assert np.max(np.abs(f - spin) / np.array([1e3] + [1] * 12 + [1e3])) < 1e-12  # measured 0
    # held there (holding voltage, no ramp) it stays put: every axial quantity to rounding
    sim = Simulator(sc)
    sim.reset_hanging()
    rec = sim.advance(2.0, Inputs(sc.v_cd, v_hold, sc.k_mr, sc.c_mr), sample_dt=0.1)
    for name in ("x_top", "x_a", "x_bit", "w_dw"):
        assert np.max(np.abs(getattr(rec, name) - getattr(rec, name)[0])) < 1e-12, name  # 0
    assert np.all(rec.wob < 1e-6) and np.max(np.abs(rec.v_bit)) < 1e-12


def test_operating_point_is_a_relative_equilibrium_and_is_held():
    """The analytic operating point does not depend on the absorber (same WOB, TOB,
    feed); equilibrium_state is a relative equilibrium of the rigid rig, held at a
    stable operating point (240 rpm) but for the slow drift of the paid-out line's
    stiffness (K_s falls 0.035 %/s: 4e-4 of v_bit in 5 s, as for the absorber rig)."""
    for wd in (120.0, 240.0):
        op = operating_point(Scenario.paper(wd_rpm=wd, params=RIGID))
        op2 = operating_point(Scenario.paper(wd_rpm=wd))
        assert op == op2
    sc = Scenario.paper(wd_rpm=240.0, params=RIGID)
    op = operating_point(sc)
    st = equilibrium_state(sc)
    assert st.y[dyn.X_BIT] == st.y[dyn.X_A]
    model = linearize(sc)
    assert np.max(np.abs(model.residual)) < 1e-8
    _, sim, rec = run(RIGID, 5.0, wd_rpm=240.0, start="equilibrium", inputs_scale=1.0)
    for name, ref in (("w", op.w), ("v_bit", op.v), ("v_a", op.v), ("wob", op.wob),
                      ("tob", op.tob), ("doc", op.doc)):
        assert np.max(np.abs(getattr(rec, name) / ref - 1)) < 1e-3, name
    assert np.max(np.abs(rec.w / op.w - 1)) < 5e-5
    assert np.all(rec.phase == 2)


# -- agreement with the stiff absorber -------------------------------------------------------------
def test_step_response_converges_to_the_stiff_absorber_as_one_over_k():
    """Steady drilling at 240 rpm (stable), both voltages stepped by +5 %: over 5 s the
    stiff-absorber traces approach the rigid rig's by ~10x per decade of K_mr."""
    _, _, ref = run(RIGID, 5.0, wd_rpm=240.0, start="equilibrium", inputs_scale=1.05)
    errs = np.array([max_errors(run(stiff_params(f), 5.0, wd_rpm=240.0, start="equilibrium",
                                    inputs_scale=1.05)[2], ref) for f in STIFF])
    # w [rad/s], v_bit [m/s], WOB [N]: measured 6.4e-6, 4.2e-8, 0.067 at 100 %
    assert np.all(errs[0] < [2e-5, 1e-7, 0.2]), errs
    assert np.all(errs[2] < [5e-7, 2e-9, 3e-3]), errs
    assert np.all(errs[1:, 2] < errs[:-1, 2] / 7)  # WOB: 1 / K_mr
    assert np.all(errs[1, :2] < errs[0, :2] / 7)


def test_bit_bounce_traces_converge_to_the_stiff_absorber():
    """The paper's start at 120 rpm / 7 mm/s over its first 2 s: the string is lowered,
    the bit touches the rock and bounces (phase I, off bottom part of the time).  The
    traces agree to a tolerance that shrinks ~10x per decade of K_mr."""
    _, _, ref = run(RIGID, 2.0)
    assert 0.02 < np.mean(ref.phase == 0) < 0.5  # bit bounce in the window
    errs = np.array([max_errors(run(stiff_params(f), 2.0)[2], ref) for f in STIFF])
    # w [rad/s], v_bit [m/s], WOB [N]: measured 3.1e-2, 1.35e-3, 3.1e3 at 100 %
    assert np.all(errs[0] < [0.06, 3e-3, 6e3]), errs
    assert np.all(errs[2] < [6e-4, 3e-5, 60.0]), errs
    assert np.all(errs[1:] < errs[:-1] / 5), errs


@pytest.fixture(scope="module")
def critical_runs():
    """300 s at the critical point (120 rpm / 7 mm/s) from the hanging start, metrics
    over 60-300 s: the rigid rig and the stiff absorbers at 100 % and 10 000 %."""
    out = {}
    for name, params in (("rigid", RIGID), ("k100", stiff_params(1.0)),
                         ("k10000", stiff_params(100.0))):
        sc, sim, rec = run(params, 300.0)
        out[name] = (sim, rec, summarize(rec, sc, window_start=60.0))
    return out


@pytest.mark.chaos
def test_stick_slip_statistics_agree_with_the_stiff_absorber(critical_runs):
    ref = critical_runs["rigid"][2]
    # relative tolerances at 100 % and 10 000 % (measured: SI -1.1 %, -0.26 %; stick
    # fraction -7.6 %, -1.3 %; period -0.19 %, -0.07 %)
    for name, tol in (("k100", 1.0), ("k10000", 0.25)):
        m = critical_runs[name][2]
        for key, rel in (("si_bha", 0.02), ("si_bit", 0.025), ("stick_fraction", 0.12),
                         ("stick_period_s", 0.004), ("max_bit_speed_ratio", 0.004),
                         ("rms_w", 0.008), ("mse_mpa", 0.002)):
            assert m[key] == pytest.approx(ref[key], rel=rel * tol), (name, key)


def test_bit_follows_the_bha_exactly(critical_runs):
    sim, rec, _ = critical_runs["rigid"]
    assert np.max(np.abs(rec.x_bit - rec.x_a)) < 1e-12  # measured 4e-15 m
    assert np.max(np.abs(rec.v_bit - rec.v_a)) < 1e-14  # measured 1e-16 m/s
    assert sim.forced_steps == 0


@pytest.mark.chaos
def test_stick_slip_and_bit_bounce_at_the_critical_point_as_the_thesis_reports(critical_runs):
    """Thesis (Eliyathamby 2016), Figs 6-11: at 120 the bit first bounces on the formation,
    then sticks and slips; at 180 the vibration is reduced.  Both the Kamel values
    (rig4dof) and the thesis's own table (thesis) do that at 7 mm/s."""
    sim, rec, m = critical_runs["rigid"]
    sc = sim.scenario
    assert summarize(rec, sc, 0.0, 20.0)["off_bottom_fraction"] > 0.03  # bit bounce
    assert m["stick_fraction"] > 0.05 and m["min_bit_speed_ratio"] < 0.01
    assert 1.8 < m["max_bit_speed_ratio"] < 2.3
    f_mode = math.sqrt(RIGID.K / RIGID.J) / (2 * math.pi)  # 0.42 Hz
    assert 0.9 < 1.0 / (m["stick_period_s"] * f_mode) < 1.05
    assert m["si_bha"] > 0.7
    for params in (RIGID, RigParams.thesis()):
        sc120, _, r120 = run(params, 150.0)
        sc180, _, r180 = run(params, 150.0, wd_rpm=180.0)
        m120, m180 = summarize(r120, sc120, 60.0), summarize(r180, sc180, 60.0)
        # stick-slip at 120: the bit stops.  Not a threshold on the stick fraction: one
        # 90 s window's is a chaotic figure (thesis table: 4.6 % with one BLAS kernel's
        # Rosenbrock tableau, 0.4 % with another's; the rigid rig 8.2 % with both)
        assert m120["stick_fraction"] > 0.0 and m120["min_bit_speed_ratio"] < 0.01
        assert m180["stick_fraction"] == 0.0 and m180["ssi"] < 0.5 * m120["ssi"]
        assert m180["si_bha"] < 0.6 * m120["si_bha"]


# -- linear model -------------------------------------------------------------------------------
def test_linearisation_drops_the_absorber_chain_and_converges():
    model = linearize(Scenario.paper(params=RIGID))
    assert model.n_sym == 4 and model.A0.shape == (dyn.NX, dyn.NX)
    assert np.max(np.abs((model.A0 + model.A1) @ model.sym_vectors)) < 1e-10
    assert np.max(np.abs((model.C + model.C1)[:-1] @ model.sym_vectors)) < 1e-10
    assert not model.B[:, 2:].any()  # no absorber, no authority
    # the bit's columns are read by nothing (the rows of x_bit, v_bit copy the BHA's)
    assert not model.A0[:, [dyn.X_BIT, dyn.V_BIT]].any() and not model.C[:, dyn.V_BIT].any()
    lam = np.linalg.eigvals(model.A0)
    assert np.max(np.abs(lam)) < 1e3  # the 1.26 kHz bit-on-absorber mode is gone
    res = rightmost_roots(model, k=2)
    assert res.verified
    s0 = res.rightmost
    assert s0.real == pytest.approx(3.887, abs=2e-3) and s0.imag == pytest.approx(24.87, abs=0.01)
    d = [abs(rightmost_roots(linearize(Scenario(params=stiff_params(f))), k=1).rightmost - s0)
         for f in (1.0, 100.0)]
    assert d[0] < 0.05 and d[1] < d[0] / 30  # measured 0.031, 3.7e-4
    # stable above ~193 rpm like the rigid absorber
    assert rightmost_roots(linearize(Scenario.paper(wd_rpm=200.0, params=RIGID)),
                           k=1).rightmost.real < 0


def test_lifted_model_matches_the_nonlinear_step_response():
    """At 240 rpm, V_CD stepped by +1 %: the lifted linear model (reduced, 4 structural
    modes removed) gives the simulated bit speed and WOB."""
    sc = Scenario.paper(wd_rpm=240.0, params=RIGID)
    model = linearize(sc)
    Ts, N = 0.01, 300
    sys = model.lifted(Ts=Ts, substeps=4, reduced=True)
    A, B, C = (np.asarray(x) for x in (sys.A, sys.B, sys.C))
    du = np.array([0.01 * sc.v_cd, 0.0, 0.0, 0.0])
    x = np.zeros(A.shape[0])
    Y = np.empty((N, C.shape[0]))
    for k in range(N):
        x = A @ x + B @ du
        Y[k] = C @ x
    recs = []
    for scale in (1.01, 1.0):  # the step, and the unstepped motion (the line's slow drift)
        sim = Simulator(sc, tol=1e-6)
        sim.reset_equilibrium()
        recs.append(sim.advance(N * Ts, Inputs(sc.v_cd * scale, sc.v_c, sc.k_mr, sc.c_mr),
                                sample_dt=Ts))  # samples at Ts, 2 Ts, ...
    outs = list(sys.output_labels)
    for name in ("w", "v_bit", "wob", "tob"):
        lin = Y[:, outs.index(name)]
        nl = getattr(recs[0], name) - getattr(recs[1], name)
        # measured: 1.1e-4 (w), 4.4e-3 (v_bit), 4.0e-3 (WOB, TOB) of the peak response
        assert np.max(np.abs(lin - nl)) < 0.01 * np.max(np.abs(nl)), name


# -- the environment ----------------------------------------------------------------------------
def test_registered_env_passes_both_checkers():
    from gymnasium.utils.env_checker import check_env

    spec = gym.spec("DrillString-Rig4DOF-v0")
    assert spec.max_episode_steps == 1200
    env = gym.make("DrillString-Rig4DOF-v0")
    assert env.unwrapped.action_names == ("v_cd", "v_c")
    assert env.unwrapped.core.params == RIGID
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    # (the checker tries render_mode="human"; headless, the viewer says once that it
    # shows nothing -- the machine's state, not the env's)
    assert [str(r.message) for r in rec if "not interactive (no display?)" not in
            str(r.message)] == []
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make("DrillString-Rig4DOF-v0")  # (Gymnasium notes that -v1 exists)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        sb3_checker.check_env(env, warn=True)
    assert [str(r.message) for r in rec] == []


def test_env_is_deterministic_and_ignores_absorber_actions():
    rng = np.random.default_rng(5)
    surf = rng.uniform(-0.3, 0.3, (30, 2)).astype(np.float32)

    def rollout(actions, **kw):
        env = gym.make("DrillString-Rig4DOF-v0", **kw)
        out = [env.reset(seed=3)]
        out += [env.step(a) for a in actions]
        return out

    r1, r2 = rollout(surf), rollout(surf)
    for a, b in zip(r1, r2):
        assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]
    assert r1[-1][4]["si_bha"] > 0.1  # drilling through stick-slip
    # the full action set: the absorber channels change nothing but their own echo
    lo = np.hstack([surf, -np.ones((30, 2), np.float32)])
    hi = np.hstack([surf, np.ones((30, 2), np.float32)])
    f_lo, f_hi = rollout(lo, action_set="full"), rollout(hi, action_set="full")
    for a, b, c in zip(f_lo[1:], f_hi[1:], r1[1:]):
        assert np.array_equal(a[0][:14], b[0][:14]) and np.array_equal(a[0][:14], c[0][:14])
        assert a[1] == b[1] == c[1]
        assert a[4]["w"] == b[4]["w"]
    # a state of the absorber model (bit moving on the BHA) is refused
    st = equilibrium_state(Scenario.paper())
    st.y[dyn.V_BIT] += 1e-3
    with pytest.raises(ValueError, match="rigid"):
        Simulator(Scenario.paper(params=RIGID)).reset(st)
