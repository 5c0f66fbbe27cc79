"""The Liu, Vlajic, Long, Meng & Balachandran 2013 8-DOF model (drill_env.models.liu8dof):
the paper's stiffnesses, the analytic Jacobian, equilibria, energy, the synchronous whirl
against its linear response, the kernel against scipy's Radau with an independent delay,
stick-slip at low and not at high drive speed, wall contact and backward whirl, and
both environment checkers."""

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import Radau

from drill_env.sim.bitrock import F_PHASE, NF, bit_forces_py
from drill_env.models import liu8dof as L
from drill_env.models.base import ModelSimulator
from drill_env.sim.bottomhole import read_surface

RPM = math.pi / 30.0


def _eval(model, y, u, S, Sp, want_jac=False):
    f = np.empty(L.NX)
    jac = np.full((L.NX, L.NX), np.nan)  # the contract: rhs writes every entry
    frc = np.empty(NF)
    d = L.rhs(y, 0.0, np.asarray(u, float), S, Sp, model.p, f, jac, frc, want_jac)
    return f, jac, frc, d


def _run(model, state, duration, sample_dt=0.01, **kw):
    sim = ModelSimulator(model, **kw)
    sim.reset(state)
    return sim, sim.advance(duration, sample_dt=sample_dt)


# -- the paper's quantities and the parameters ------------------------------------------
def test_seed_stiffnesses_sections_and_masses():
    P = L.Liu8DOFParams()
    D1, D2 = P.pipe.D_p1, P.pipe.D_p2
    assert P.pipe.A == pytest.approx(math.pi / 4 * (D1**2 - D2**2))
    assert P.pipe.I_0 == pytest.approx(math.pi / 32 * (D1**4 - D2**4))
    assert P.pipe.I_x == pytest.approx(P.pipe.I_0 / 2)
    Lp = P.pipe.L_p
    assert P.k_a == pytest.approx(2 * P.pipe.E * P.pipe.A / Lp)
    assert P.k_t == pytest.approx(2 * P.pipe.G * P.pipe.I_0 / Lp)
    assert P.k_b == pytest.approx(48 * P.pipe.E * P.pipe.I_x / Lp**3)
    # the documented values of the module docstring's table
    assert (round(P.k_a / 1e6, 2), round(P.k_t), round(P.k_b, 4)) == (1.41, 1885, 0.0590)
    assert (round(P.m_1), round(P.m_2), round(P.J_1, 1), round(P.J_2, 1)) == (13364, 39000,
                                                                           46.6, 282.0)
    assert (round(P.clearance_1, 4), round(P.clearance_2, 4)) == (0.1588, 0.0994)
    # the set-point feed: the shared bit law gives WOB_0 at d = 2 pi v_0 / omega_0
    d = 2 * math.pi * P.v_0 / P.operation.omega_0
    wob = bit_forces_py(d, P.v_0, P.operation.omega_0, P.to_array())["wob"]
    assert wob == pytest.approx(P.operation.wob_0, rel=1e-9)
    assert round(P.v_0 * 1e3, 2) == 3.08


@pytest.mark.parametrize("bad, match", [
    (dict(L_p=-1.0), "L_p"), (dict(D_p2=0.2), "D_p2"), (dict(c_t=float("nan")), "c_t"),
    (dict(mu_k2=-0.1), "mu_k2"), (dict(incl_2_deg=95.0), "incl_2_deg"),
    (dict(D_c1=0.5), "collars"), (dict(R_tj=0.3), "tool joint"), (dict(omega_0=0.0), "omega_0"),
    (dict(n_blades=2.5), "n_blades"), (dict(nonsense=1.0), "unknown"),
    (dict(geometric_stiffness=1), "geometric_stiffness"), (dict(pipe=3.0), "Pipe"),
    (dict(wob_0=-5.0), "wob_0"), (dict(k_w=0.0), "k_w")])
def test_bad_parameters_raise_clear_errors(bad, match):
    with pytest.raises(ValueError, match=match):
        L.Liu8DOFModel(**bad)


# -- right-hand side --------------------------------------------------------------------
def _random_states(rng, model, k):
    st = model.stationary()
    out = []
    for i in range(k):
        y = st.y.copy()
        for ix, iy, c in ((L.X1, L.Y1, model.params.clearance_1),
                          (L.X2, L.Y2, model.params.clearance_2)):
            a = rng.uniform(0, 2 * math.pi)
            r = c * (1.02 if (i + ix) % 2 else rng.uniform(0.2, 0.9))  # in and out of contact
            y[ix], y[iy] = r * math.cos(a), r * math.sin(a)
        y[L.NQ:2 * L.NQ] += rng.normal(0.0, 0.2, L.NQ)
        y[[L.W1, L.W2]] += rng.normal(0.0, 3.0, 2)
        y[[L.P1, L.P2, L.TH0]] += rng.normal(0.0, 2.0, 3)
        y[[L.XW, L.YW]] = y[[L.X2, L.Y2]] + rng.normal(0.0, 1e-3, 2)
        y[L.Z2] += rng.normal(0.0, 1e-3)
        out.append(y)
    return out


@pytest.mark.parametrize("doc_mm", [-0.5, 0.5, 3.0])  # off bottom, phase I, phase II
def test_jacobian_matches_finite_differences(doc_mm):
    m = L.Liu8DOFModel(e_1=0.01, e_2=0.004)
    rng = np.random.default_rng(7)
    u = m.nominal_inputs()
    for y in _random_states(rng, m, 6):
        S, Sp = y[L.Z2] - doc_mm * 1e-3 / m.n_blades, 2e-4
        f0, J, frc, _ = _eval(m, y, u, S, Sp, True)
        assert np.all(np.isfinite(J))
        Jn = np.empty_like(J)
        for j in range(L.NX):
            h = 1e-7 * max(1.0, abs(y[j]))
            yp, ym = y.copy(), y.copy()
            yp[j] += h
            ym[j] -= h
            dS = Sp * h if j == L.P2 else 0.0  # the surface under the bit moves with it
            Jn[:, j] = (_eval(m, yp, u, S + dS, Sp)[0] - _eval(m, ym, u, S - dS, Sp)[0]) / (2 * h)
        scale = 1e-9 + np.max(np.abs(Jn), axis=1, keepdims=True)
        assert np.max(np.abs(J - Jn) / scale) < 1e-5


def test_hanging_vertical_string_is_a_static_equilibrium():
    """Vertical hole, no drive, the hook carrying the whole weight, bit just off bottom:
    the analytic equilibrium (positions from the unstretched reference) is exact."""
    m = L.Liu8DOFModel(incl_2_deg=0.0)
    P = m.params
    y = np.zeros(L.NX)
    y[L.Z2] = P.m_2 * P.g / P.k_a
    f, _, frc, d = _eval(m, y, [0.0, P.weight], y[L.Z2] + 1e-6, 0.0)
    assert frc[F_PHASE] == 0 and d < 0
    assert np.max(np.abs(f)) < 1e-12 * P.g


def test_stationary_motion_is_a_relative_equilibrium():
    """The balanced string drilling steadily at the set-points in the inclined hole
    (disk 2 resting on the low side, pushed sideways by the wall friction): every
    acceleration vanishes, the surface is the helix, WOB is the set-point."""
    m = L.Liu8DOFModel(e_1=0.0, e_2=0.0)
    st = m.stationary()
    wd, vd = m.setpoints()
    S, Sp = read_surface(st.profile, st.y[L.P2], m.period)
    f, _, frc, d = _eval(m, st.y, st.u, S, Sp)
    assert frc[0] == pytest.approx(m.params.operation.wob_0, rel=1e-9)
    assert d == pytest.approx(2 * math.pi * vd / wd, rel=1e-9)
    acc = f[[L.VX1, L.VY1, L.VZ1, L.W1, L.VX2, L.VY2, L.VZ2, L.W2, L.XW, L.YW]]
    assert np.max(np.abs(acc)) < 1e-8
    r2 = math.hypot(st.y[L.X2], st.y[L.Y2])
    assert r2 > m.params.clearance_2  # in contact
    # friction against the forward-turning disk pushes it backward up the wall: the
    # resting angle is about atan(mu) (kinetic: the contact point slides at R w)
    ang = math.degrees(math.atan2(-st.y[L.Y2], st.y[L.X2]))
    assert ang == pytest.approx(math.degrees(math.atan(m.params.borehole.mu_k2)), abs=1.0)
    # and the kernel stays on it (rotation and feed at the set-points)
    _, rec = _run(m, st, 1.0)
    assert np.max(np.abs(rec.w2 / wd - 1)) < 1e-5 and np.max(np.abs(rec.vz2 / vd - 1)) < 1e-4


# -- energy ----------------------------------------------------------------------------
def test_energy_balance_without_drive_or_cutting():
    """No drive (Omega_0 = 0), bit off bottom, no side cutting: dE/dt along the right-hand
    side is minus the viscous dissipation where no disk touches the wall (the eccentric
    inertia, geometric stiffness and gravity terms conserve energy), and negative where
    one does (wall damping and friction)."""
    m = L.Liu8DOFModel(h_g=0.0, e_1=0.01, e_2=0.005)
    P = m.params
    u = np.array([0.0, m.nominal_inputs()[1]])
    rng = np.random.default_rng(3)
    n_contact = 0
    for y in _random_states(rng, m, 40):
        f, _, frc, _ = _eval(m, y, u, y[L.Z2] + 0.1, 0.0)
        assert frc[F_PHASE] == 0
        h = 1e-6
        dE = (L.energy(y + h * f, u, m.p) - L.energy(y - h * f, u, m.p)) / (2 * h)
        D = (P.damping.c_b * (y[L.VX1]**2 + y[L.VY1]**2 + y[L.VX2]**2 + y[L.VY2]**2)
             + P.damping.c_a * (y[L.VZ1]**2 + y[L.VZ2]**2)
             + P.damping.c_t * (y[L.W1]**2 + y[L.W2]**2))
        contact = any(v["contact"] for k, v in _whirl_flags(m, y).items())
        if contact:
            n_contact += 1
            assert dE < -D * (1 - 1e-6)
        else:
            assert dE == pytest.approx(-D, rel=1e-5)
    assert 5 < n_contact < 40


def _whirl_flags(m, y):
    ws = m.whirl_state(y)
    return {k: {"contact": bool(ws[f"contact{k}"])} for k in (1, 2)}


def test_energy_decays_along_the_kernel_trajectory():
    """Released against the wall with both disks spinning, no drive, off bottom: the
    sampled energy never rises (to the integrator's tolerance)."""
    m = L.Liu8DOFModel(h_g=0.0, e_1=0.01, e_2=0.005, incl_2_deg=10.0)
    st = m.stationary()
    st.profile += 0.5  # the rock 0.5 m below the bit (positions are positive down)
    st.meta[1] += 0.5
    st.u = np.array([0.0, m.params.weight])
    st.y[[L.X1, L.Y1]] = [0.0, -(m.params.clearance_1 + 2e-3)]
    st.y[L.VX1] = 1.0
    sim, rec = _run(m, st, 3.0, sample_dt=0.005, tol=1e-6)
    E = np.array([L.energy(row[1:1 + L.NX], st.u, m.p) for row in rec.data])
    assert np.all(rec.phase == 0)
    E0 = E[0] - E.min()
    assert np.max(np.diff(E)) < 1e-6 * E0
    assert E[-1] < E[0] - 0.5 * E0  # most of it dissipated


# -- the synchronous whirl of the eccentric disks --------------------------------------
def _forced_whirl(m, y, u):
    """Complex amplitudes ``(Z1, Z2, Z_w)`` (``x + i y``) of the synchronous whirl the
    eccentric masses drive at the drive speed ``u[0]``, phases from ``y``: the lateral
    equations are linear off the wall, ``(-w^2 M + i w c_b + K + side) Z = w^2 m e
    e^{i phi}``, the side-cutting force ``k_lc (Z2 - Z_w)`` with ``Z_w = Z2 / (1 + i P)``
    (the angle-domain memory)."""
    P = m.params
    om, H, Lp, kb = u[0], u[1], P.pipe.L_p, P.k_b
    Nb = P.k_a * (y[L.Z2] - y[L.Z1])
    K = np.array([[kb + 2.4 * (H + Nb) / Lp, -kb / 2 - (0.2 * H + 2.2 * Nb) / Lp],
                  [-kb / 2 - (0.2 * H + 2.2 * Nb) / Lp, kb / 4 + (0.1 * H + 2.1 * Nb) / Lp]])
    side = P.k_lc * (1 - 1 / (1 + 1j * m.period))
    A = (-om**2 * np.diag([P.m_1, P.m_2]) + 1j * om * P.damping.c_b * np.eye(2) + K
         + np.diag([0, side]))
    Z = np.linalg.solve(A, om**2 * np.array([P.m_1 * P.pipe.e_1 * np.exp(1j * y[L.P1]),
                                             P.m_2 * P.bha.e_2 * np.exp(1j * y[L.P2])]))
    return Z[0], Z[1], Z[1] / (1 + 1j * m.period)


def test_synchronous_whirl_is_the_linear_forced_response():
    """Off bottom in a vertical hole at 150 rpm the eccentric masses drive a circular
    forward whirl.  Started on the linear forced response (the stretch of the lower pipe
    including the axial pull of the bending), the kernel stays on it: this checks the
    centrifugal and Euler terms of the eccentric inertia, the stiffness K and the
    side-cutting memory against an independent solution."""
    m = L.Liu8DOFModel(incl_2_deg=0.0, omega_0=150 * RPM, e_1=0.02, e_2=0.01, c_t=500.0)
    P = m.params
    st = m.stationary()
    st.profile += 0.5  # off bottom, hanging from the hook, turning at omega_0
    st.meta[1] += 0.5
    st.u = np.array([st.u[0], P.weight])
    ct, kt, om = P.damping.c_t, P.k_t, st.u[0]
    y = st.y
    y[[L.VZ1, L.VZ2]] = 0.0
    y[L.P1] = y[L.P2] + ct * om / kt
    y[L.TH0] = y[L.P1] + 2 * ct * om / kt

    def place(y):
        for _ in range(5):  # the bending's axial pull changes the stretch, K
            Z1, Z2, Zw = _forced_whirl(m, y, st.u)
            for z, (ix, iy, ivx, ivy) in ((Z1, (L.X1, L.Y1, L.VX1, L.VY1)),
                                          (Z2, (L.X2, L.Y2, L.VX2, L.VY2))):
                y[[ix, iy, ivx, ivy]] = [z.real, z.imag, (1j * om * z).real, (1j * om * z).imag]
            y[[L.XW, L.YW]] = [Zw.real, Zw.imag]
            gb = sum(2.4 * a * a - 4.4 * a * b + 2.1 * b * b for a, b in
                     ((y[L.X1], y[L.X2]), (y[L.Y1], y[L.Y2]))) / P.pipe.L_p
            y[L.Z2] = y[L.Z1] + P.m_2 * P.g / P.k_a - 0.5 * gb
        return Z1, Z2

    Z1, Z2 = place(y)
    assert 0.01 < abs(Z1) < P.clearance_1 and 0.005 < abs(Z2) < P.clearance_2
    sim, rec = _run(m, st, 20.0, sample_dt=0.01)
    y = sim.state.y
    assert np.max(np.abs(rec.w2[rec.t > 10] / om - 1)) < 1e-6  # after the twist settles
    Z1, Z2, _ = _forced_whirl(m, y, st.u)
    for z, (ix, iy) in ((Z1, (L.X1, L.Y1)), (Z2, (L.X2, L.Y2))):
        assert abs(y[ix] + 1j * y[iy] - z) < 2e-3 * abs(z)
    for k, c in ((1, P.clearance_1), (2, P.clearance_2)):
        s = L.whirl_summary(rec.t, getattr(rec, f"x{k}"), getattr(rec, f"y{k}"), c, rec.w2)
        assert s["direction"] == "forward" and s["contact_fraction"] == 0
        assert s["whirl_rate"] == pytest.approx(om, rel=1e-2)


# -- the kernel against an independent reference ---------------------------------------
class _AngleHistory:
    """The surface the previous blade left, as a growing list over the unwrapped bit
    angle (independent of the cell profile): ``S(theta) = H(theta - P)``."""

    def __init__(self, model, state):
        self.per = model.period
        nc = state.profile.size
        step = self.per / nc
        first = math.floor(state.y[model.i_theta] / step - 0.5)
        cells = first + np.arange(nc)
        self.ang = ((cells + 0.5) * step - self.per).tolist() + [(first + 0.5) * step]
        self.z = state.profile[cells % nc].tolist() + [state.meta[1]]

    def at(self, theta):
        a, z = np.asarray(self.ang), np.asarray(self.z)
        k = int(np.clip(np.searchsorted(a, theta) - 1, 0, a.size - 2))
        slope = (z[k + 1] - z[k]) / (a[k + 1] - a[k])
        return z[k] + slope * (theta - a[k]), slope

    def grow(self, theta, z_bit):
        if theta > self.ang[-1]:
            self.ang.append(theta)
            self.z.append(max(self.at(theta - self.per)[0], z_bit))


def _radau_reference(model, state, duration, rtol=1e-7):
    hist = _AngleHistory(model, state)
    n = model.n
    f, jac, frc = np.empty(n), np.zeros((n, n)), np.empty(NF)

    def evaluate(y, want):
        S, Sp = hist.at(y[model.i_theta] - model.period)
        L.rhs(y, 0.0, state.u, S, Sp, model.p, f, jac, frc, want)
        return (jac if want else f).copy()

    sol = Radau(lambda t, y: evaluate(y, False), 0.0, state.y.copy(), duration, rtol=rtol,
                atol=rtol * model.err_scale(), jac=lambda t, y: evaluate(y, True),
                max_step=2e-3)
    w_min = np.inf
    while sol.status == "running":
        sol.step()
        dense = sol.dense_output()
        for tt in np.linspace(sol.t_old, sol.t, 5)[1:]:
            yy = dense(tt)
            hist.grow(yy[model.i_theta], yy[model.i_xbit])
            w_min = min(w_min, yy[model.i_w])
    assert sol.status == "finished"
    return sol.y, w_min


def test_kernel_matches_radau_through_a_stick():
    """From the stationary motion with the bit slowed to 20 %: it sticks (0.36-0.62 s)
    and slips, the BHA resting on the wall (contact and friction throughout)."""
    m = L.Liu8DOFModel()
    st = m.stationary()
    st.y[m.i_w] *= 0.2
    ref, w_min = _radau_reference(m, st, 1.2)
    assert w_min < 0.01 * m.setpoints()[0]
    sim, _ = _run(m, st, 1.2, tol=1e-6)
    y = sim.state.y
    assert np.max(np.abs(y - ref) / m.err_scale()) < 1e-3
    assert y[L.W2] == pytest.approx(ref[L.W2], abs=1e-4)


# -- what the paper reports: stick-slip at low drive speed only -------------------------
def _stick_fraction(rpm, duration=60.0):
    m = L.Liu8DOFModel(omega_0=rpm * RPM)
    st = m.stationary()
    st.y[m.i_w] *= 1.05
    _, rec = _run(m, st, duration)
    k = rec.t > duration / 2
    wd = m.setpoints()[0]
    return float(np.mean(rec.w2[k] < 0.01 * wd)), rec.w2[k] / wd


@pytest.mark.chaos
def test_stick_slip_at_low_drive_speed_and_not_at_high():
    low, w_low = _stick_fraction(40)
    high, w_high = _stick_fraction(220)
    assert low > 0.25 and w_low.max() > 3.0  # full stick-slip, slip peaks above 3 w_d
    assert high == 0.0 and np.max(np.abs(w_high - 1)) < 0.05  # smooth


# -- whirl and wall contact -------------------------------------------------------------
def _pipe_rolling_start(rpm):
    """Disk 1 (the pipe, vertical casing) thrown against the wall, rolling backward."""
    m = L.Liu8DOFModel(omega_0=rpm * RPM)
    st = m.stationary()
    c1 = m.params.clearance_1
    st.y[[L.X1, L.Y1, L.VX1]] = [-(c1 + 1e-3), 0.0, 0.0]
    st.y[L.VY1] = m.params.pipe.R_tj * m.setpoints()[0]  # centre moving backward
    _, rec = _run(m, st, 30.0, sample_dt=0.005)
    k = rec.t > 15.0
    return m, rec, L.whirl_summary(rec.t[k], rec.x1[k], rec.y1[k], c1, rec.w1[k])


def test_backward_whirl_of_the_pipe_sustains_at_high_speed_only():
    """Dry-friction backward whirl needs the wall friction to outrun the mud damping,
    ``|whirl rate| > c_b / (mu m_1)``, i.e. a drive speed above ~80-110 rpm (rolling:
    whirl rate -R_tj/c_1 w).  At 60 rpm the pipe leaves the wall; at 240 rpm it rolls."""
    _, _, low = _pipe_rolling_start(60)
    assert low["direction"] == "none" and low["contact_fraction"] == 0.0
    m, rec, high = _pipe_rolling_start(240)
    P = m.params
    assert high["direction"] == "backward" and high["contact_fraction"] == 1.0
    rolling = -P.pipe.R_tj / P.clearance_1 * m.setpoints()[0]
    assert high["whirl_rate"] == pytest.approx(rolling, rel=0.05)
    sig = m.signals(rec)
    assert np.all(sig["direction1"][-100:] == -1) and np.all(sig["contact1"][-100:])
    assert np.all(sig["r1"][-100:] > P.clearance_1)


def test_contact_and_whirl_are_reported_by_the_environment():
    import gymnasium as gym

    import drill_env.models  # noqa: F401  (registers DrillString-Liu8DOF-v0)

    env = gym.make("DrillString-Liu8DOF-v0")
    obs, info = env.reset(seed=1)
    names = env.unwrapped.obs_names
    for name in ("whirl_r1", "whirl_r2", "whirl_rate1", "whirl_rate2", "pipe_speed"):
        assert name in names
    for _ in range(10):
        obs, r, term, trunc, info = env.step(np.zeros(env.action_space.shape))
    assert not term and math.isfinite(r)
    # the BHA rests on the low side of the inclined hole: in contact, not whirling
    assert obs[names.index("whirl_r2")] > 1.0
    m = env.unwrapped.model
    ws = m.whirl_state([info[s] for s in L.STATE_NAMES])
    assert bool(ws["contact2"]) and int(ws["direction2"]) == 0 and not bool(ws["contact1"])
    env.close()


@pytest.mark.slow
def test_bha_bounces_on_the_wall_at_very_high_speed():
    """At 400 rpm the BHA's imbalance (m_2 e_2 w^2 ~ 0.7 of its lateral weight) lifts it
    off the low side: repeated wall impacts (contact events), no stick-slip."""
    m = L.Liu8DOFModel(omega_0=400 * RPM)
    _, rec = _run(m, m.stationary(), 60.0)
    k = rec.t > 30
    s = L.whirl_summary(rec.t[k], rec.x2[k], rec.y2[k], m.params.clearance_2, rec.w2[k])
    assert s["contact_events"] > 50 and 0.1 < s["contact_fraction"] < 0.9
    assert np.all(rec.w2[k] > 0.5 * m.setpoints()[0])


# -- the environment ---------------------------------------------------------------------
def test_env_passes_gymnasium_and_sb3_checkers():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import drill_env.models  # noqa: F401

    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make("DrillString-Liu8DOF-v0")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped, skip_render_check=True)
        sb3_checker.check_env(env.unwrapped, warn=True)
    env.close()


def test_module_docstring_example_runs():
    import doctest

    result = doctest.testmod(L)
    assert result.attempted > 0 and result.failed == 0


def test_env_info_reports_whirl_and_contact():
    """``info`` carries the whirl/contact state of both disks: at the steady drilling
    state the BHA lies on the low side of the inclined hole (contact) and the pipe
    hangs free."""
    import gymnasium as gym

    env = gym.make("DrillString-Liu8DOF-v0")
    _, info = env.reset(seed=0)
    assert info["contact2"] is True and info["contact1"] is False
    p = env.unwrapped.model.params
    assert 0.0 <= info["r1"] < p.clearance_1 and info["r2"] >= p.clearance_2  # [m]
    for k in ("rate1", "rate2", "direction1", "direction2"):
        assert isinstance(info[k], float)
    _, _, _, _, info = env.step(env.action_space.sample() * 0.0)
    assert {"r1", "contact1", "rate1", "direction1", "r2", "contact2"} <= set(info)
