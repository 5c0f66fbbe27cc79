"""The linearised delay model, its delay-free representations and the stability
analysis (drill_env.analysis.linear), checked against the nonlinear right-hand side and the
nonlinear simulator."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

control = pytest.importorskip("control")

from drill_env.sim import dynamics as dyn  # noqa: E402
from drill_env.sim.bitrock import NF  # noqa: E402
from drill_env.analysis.linear import (OUTPUT_NAMES, _generator, _newton, absorber_map,
                                       count_roots, is_stable, linearize, rightmost_roots,
                                       stability_map, stability_margin)
from drill_env.sim.bottomhole import read_surface  # noqa: E402
from drill_env.sim.simulator import Inputs, Scenario, Simulator, equilibrium_state, operating_point

from subproc_util import script_env  # tests/subproc_util.py

ROOT = Path(__file__).resolve().parents[2]

# the full (reduced=False) models below are used on purpose (physical states)
pytestmark = pytest.mark.filterwarnings("ignore::drill_env.analysis.linear.StructuralModesWarning")


@pytest.fixture(scope="module")
def soft_model():
    return linearize(Scenario.paper(kmr_pct=0.4, cmr_pct=100))


@pytest.fixture(scope="module")
def rigid_model():
    return linearize(Scenario.paper(kmr_pct=100, cmr_pct=100))


# -- the nonlinear right-hand side at the equilibrium, with a surface that carries the
#    delayed perturbation ------------------------------------------------------------
class _RHS:
    """``F(x, xd, u)``: rhs_core at ``y_eq + x`` with the surface read from the
    equilibrium profile (the previous blade's helix) displaced by the delayed
    deviation ``xd``: a previous pass at angle offset ``dth_d`` and height offset
    ``dx_d`` leaves the helix shifted by ``dx_d - (V/Omega) dth_d``."""

    def __init__(self, sc):
        self.sc = sc
        self.st = equilibrium_state(sc)
        self.op = operating_point(sc)
        self.p = sc.params.to_array()
        self.period = sc.params.blade_angle
        self.Sp = self.op.v / self.op.w

    def _surface(self, y, xd):
        prof = self.st.profile + xd[dyn.X_BIT] - self.Sp * xd[dyn.TH]
        return read_surface(prof, y[dyn.TH], self.period)

    def __call__(self, x, xd=None, du=None):
        y = self.st.y + x
        xd = np.zeros(dyn.NX) if xd is None else xd
        u = self.st.drive[:dyn.NUH].copy()
        if du is not None:
            u[:4] += du
        S, Sp = self._surface(y, xd)
        f = np.empty(dyn.NX)
        frc = np.empty(NF)
        dyn.rhs_core(y, u, S, Sp, self.p, f, np.zeros((dyn.NX, dyn.NX)), frc, False)
        return f

    def observe(self, x, xd=None):
        y = self.st.y + x
        xd = np.zeros(dyn.NX) if xd is None else xd
        S, Sp = self._surface(y, xd)
        row = np.empty(dyn.NOBS)
        dyn.observe_core(y, self.st.drive[:dyn.NUH].copy(), S, Sp, self.p, row, 0.0)
        return row


# finite-difference steps per state (SI): currents, angles, speeds, positions, velocities
_H = np.array([1e-3, 1e-7, 1e-6, 1e-8, 1e-7, 1e-8, 1e-7, 1e-8, 1e-7, 1e-7, 1e-6, 1e-7, 1e-6,
               1e-3])


def _fd(fun, n, h):
    cols = []
    for j in range(n):
        e = np.zeros(n)
        e[j] = h[j]
        cols.append((fun(e) - fun(-e)) / (2 * h[j]))
    return np.array(cols).T


def _close(A, B, rtol=1e-6):
    """Entry-wise agreement relative to each row's scale."""
    scale = np.maximum(np.abs(A).max(axis=1, keepdims=True), np.abs(B).max(axis=1, keepdims=True))
    return np.abs(A - B) <= rtol * scale + 1e-12


@pytest.mark.parametrize("kmr, cmr", [(100, 100), (0.4, 50)])
def test_A0_and_A1_match_finite_differences_of_rhs_core(kmr, cmr):
    sc = Scenario.paper(kmr_pct=kmr, cmr_pct=cmr)
    F = _RHS(sc)
    assert np.abs(F(np.zeros(dyn.NX)) - F(np.zeros(dyn.NX))).max() == 0.0
    J = _fd(lambda e: F(e), dyn.NX, _H)
    Jd = _fd(lambda e: F(np.zeros(dyn.NX), e), dyn.NX, _H)
    exact = linearize(sc, freeze_line=False)
    assert _close(J, exact.A0).all()
    assert _close(Jd, exact.A1).all()
    # the delayed part is rank one: only x_bit and th, only into v_bit' and w'
    assert np.linalg.matrix_rank(exact.A1) == 1
    assert set(np.flatnonzero(np.abs(exact.A1).sum(axis=0))) == {dyn.X_BIT, dyn.TH}
    assert set(np.flatnonzero(np.abs(exact.A1).sum(axis=1))) == {dyn.V_BIT, dyn.W}
    # the frozen line differs only in the line-length term of dF_hook/dth_dw (tiny)
    frozen = linearize(sc)
    diff = np.argwhere(frozen.A0 != exact.A0)
    assert {tuple(d) for d in diff} <= {(dyn.W_DW, dyn.TH_DW), (dyn.V_TOP, dyn.TH_DW)}
    rel = np.abs(frozen.A0 - exact.A0)[dyn.V_TOP, dyn.TH_DW] / abs(exact.A0[dyn.V_TOP, dyn.TH_DW])
    assert 0 < rel < 1e-3
    # and the equilibrium is one: rhs_core minus the steady drift vanishes
    assert np.abs(frozen.residual[[dyn.V_TOP, dyn.V_A, dyn.W, dyn.W_RT]]).max() < 1e-9
    assert abs(frozen.residual[dyn.V_BIT]) < 1e-6  # 120 kg between 63 kN forces


def test_B_matches_finite_differences_and_absorber_laws():
    sc = Scenario.paper(kmr_pct=0.4, cmr_pct=50)
    F = _RHS(sc)
    hu = np.array([1e-3, 1e-4, 1e3, 1.0])
    Bfd = _fd(lambda e: F(np.zeros(dyn.NX), None, e), 4, hu)
    anchored = linearize(sc, kmr_law="anchored")
    assert _close(Bfd, anchored.B, 1e-6).all()
    p = sc.params
    op = operating_point(sc)
    comp = (op.wob - p.m_bit * p.g) / sc.k_mr  # static compression of the spring [m]
    assert anchored.B[dyn.V_BIT, 2] == pytest.approx(comp / p.m_bit, rel=1e-9)
    # C_mr multiplies v_a - v_bit = 0: no first-order authority under either law
    assert np.abs(anchored.B[:, 3]).max() == 0.0
    semi = linearize(sc)  # the simulator's semi-active law: K_mr re-anchors
    assert np.abs(semi.B[:, 2:]).max() == 0.0
    assert np.array_equal(semi.B[:, :2], anchored.B[:, :2])


def test_C_and_C1_match_finite_differences_of_the_observables(soft_model):
    sc = soft_model.scenario
    F = _RHS(sc)
    cols = {"w": dyn.O_W, "w_rt": dyn.O_WRT, "v_bit": dyn.O_VBIT, "v_a": dyn.O_VA,
            "v_top": dyn.O_VTOP, "wob": dyn.O_WOB, "tob": dyn.O_TOB, "doc": dyn.O_DOC,
            "hook_load": dyn.O_HOOK, "surface_torque": dyn.O_STQ, "motor_torque": dyn.O_MTQ,
            "w_dw": dyn.O_WDW, "I_m": dyn.O_IM, "x_top": dyn.O_XTOP}
    assert set(cols) == set(OUTPUT_NAMES)
    sel = [cols[n] for n in OUTPUT_NAMES]
    Cfd = _fd(lambda e: F.observe(e)[sel], dyn.NX, _H)
    C1fd = _fd(lambda e: F.observe(np.zeros(dyn.NX), e)[sel], dyn.NX, _H)
    exact = linearize(sc, freeze_line=False)
    assert _close(Cfd, exact.C).all()
    assert _close(C1fd, exact.C1).all()


def test_symmetries_are_exact_and_the_structural_root_is_double(soft_model, rigid_model):
    for m in (soft_model, rigid_model):
        assert m.n_sym == 2
        N = m.sym_vectors
        assert np.abs((m.A0 + m.A1) @ N).max() < 1e-9 * np.abs(m.A0).max()
        inv = [k for k, nm in enumerate(OUTPUT_NAMES) if nm != "x_top"]
        assert np.abs(((m.C + m.C1) @ N)[inv]).max() < 1e-9 * np.abs(m.C).max()
        # the collocated generator reproduces the double root exactly, and nothing else
        # lies near 0
        ev = np.sort(np.abs(np.linalg.eigvals(_generator(m, 64))))
        assert ev[1] < 1e-7 and ev[2] > 1e-2
        # det M(s) ~ kappa s^2 at 0: multiplicity exactly 2
        s = np.array([1e-2, 3e-3, 1e-3]) * 1j
        ratio = np.exp(m.char_logdet(s)).real / np.abs(s) ** 2
        assert np.ptp(np.log(np.abs(ratio))) < 0.05
        assert count_roots(m, -1e-3) == count_roots(m, 1e-3)
    # with the line length free the translation still is one (the drum turns a
    # little less): same roots to ~1e-7
    m = linearize(soft_model.scenario, freeze_line=False)
    assert np.abs((m.A0 + m.A1) @ m.sym_vectors).max() < 1e-9 * np.abs(m.A0).max()
    r0, r1 = rightmost_roots(soft_model, k=4), rightmost_roots(m, k=4)
    assert r1.verified and np.allclose(r0.roots, r1.roots, atol=1e-5)


# -- small perturbations: linear model vs the nonlinear simulator ---------------------
def _lin_response(model, N, T, x0=None, u=None):
    sysd = model.lifted(N=N, reduced=False)
    Ts = sysd.dt
    nT = int(round(T / Ts))
    X0 = np.zeros(sysd.nstates)
    if x0 is not None:
        X0[:model.n] = x0
    U = np.zeros((4, nT + 1))
    if u is not None:
        U[:] = np.asarray(u)[:, None]
    r = control.forced_response(sysd, T=np.arange(nT + 1) * Ts, U=U, X0=X0)
    return Ts, nT, r.outputs[:, 1:]


def _nl_response(sc, Ts, nT, dy=None, inputs=None, tol=1e-6):
    """Deviation of a perturbed run from the unperturbed one (both from the
    equilibrium state), sampled every Ts."""
    out = []
    for pert in (False, True):
        sim = Simulator(sc, tol=tol)
        sim.reset_equilibrium()
        st = sim.state
        if pert and dy is not None:
            st.y += dy
        sim.reset(st)
        inp = inputs if (pert and inputs is not None) else None
        if inp is None:
            out.append(sim.advance(nT * Ts, None, sample_dt=Ts))
        else:
            out.append(sim.advance(nT * Ts, inp, sample_dt=Ts))
    base, rec = out
    return {n: getattr(rec, n) - getattr(base, n) for n in
            ("w", "w_rt", "v_bit", "v_a", "v_top", "wob", "tob", "doc", "hook_load",
             "surface_torque", "w_dw", "I_m")}


def _rel(model, Y, nl, name):
    y = Y[model.output_names.index(name)][:nl[name].size]
    return np.abs(y - nl[name]).max() / np.abs(y).max()


def test_table_and_drawworks_voltage_steps_match_the_nonlinear_simulator(soft_model):
    m, sc = soft_model, soft_model.scenario
    T = 6.0
    Ts, nT, Y = _lin_response(m, 64, T, u=[5.0, 0.0, 0.0, 0.0])  # +5 V on the table (~1 %)
    nom = sc.nominal_inputs
    nl = _nl_response(sc, Ts, nT, inputs=Inputs(nom.v_cd + 5.0, nom.v_c, nom.k_mr, nom.c_mr))
    assert np.abs(nl["w"]).max() > 0.2  # a real response
    for name in ("w", "w_rt", "surface_torque", "I_m"):
        assert _rel(m, Y, nl, name) < 0.005, name
    for name in ("v_bit", "v_a", "wob", "tob", "doc", "hook_load"):
        assert _rel(m, Y, nl, name) < 0.02, name
    Ts, nT, Y = _lin_response(m, 64, T, u=[0.0, 0.2, 0.0, 0.0])  # +0.2 V drawworks (2.5 %)
    nl = _nl_response(sc, Ts, nT, inputs=Inputs(nom.v_cd, nom.v_c + 0.2, nom.k_mr, nom.c_mr))
    for name in ("w_dw", "v_top", "v_a", "hook_load", "wob", "w"):
        assert _rel(m, Y, nl, name) < 0.03, name


def test_bit_speed_kick_matches_the_nonlinear_simulator(soft_model):
    m, sc = soft_model, soft_model.scenario
    T = 6.0
    dy = np.zeros(dyn.NX)
    dy[dyn.W] = 0.02  # 0.16 % of the bit speed
    Ts, nT, Y = _lin_response(m, 64, T, x0=dy)
    nl = _nl_response(sc, Ts, nT, dy=dy)
    for name in ("w", "w_rt", "surface_torque"):
        assert _rel(m, Y, nl, name) < 0.005, name
    for name in ("v_a", "wob", "tob", "hook_load"):
        assert _rel(m, Y, nl, name) < 0.03, name
    # v_bit's response is tiny (0.02 mm/s); the state-dependent delay's second-order
    # term is what is left (it scales with the kick: 30 % at 0.5 rad/s)
    assert _rel(m, Y, nl, "v_bit") < 0.08


def test_kmr_input_anchored_vs_semi_active_in_the_simulator():
    sc = Scenario.paper(kmr_pct=0.4, cmr_pct=100)
    m = linearize(sc, kmr_law="anchored")
    dK = 1e-3 * sc.k_mr  # 0.1 % of K_mr: a 62 N step of the spring force (anchored)
    T = 3.0
    # N = 256: the step's echo one revolution later kicks the 80 Hz bit mode again
    Ts, nT, Y = _lin_response(m, 256, T, u=[0.0, 0.0, dK, 0.0])
    # anchored law in the simulator: change K_mr in the drive without re-anchoring
    base = Simulator(sc, tol=1e-7)
    base.reset_equilibrium()
    rb = base.advance(nT * Ts, None, sample_dt=Ts)
    sim = Simulator(sc, tol=1e-7)
    sim.reset_equilibrium()
    st = sim.state
    st.drive[dyn.U_KMR] += dK
    sim.reset(st)
    ra = sim.advance(nT * Ts, None, sample_dt=Ts)
    for name in ("v_a", "v_bit", "wob", "w", "hook_load"):
        y = Y[m.output_names.index(name)]
        d = getattr(ra, name) - getattr(rb, name)
        assert np.abs(y - d).max() < 0.03 * np.abs(y).max(), name
    # the simulator's semi-active law (Inputs re-anchor the spring): no first-order
    # response, as the default (semi-active) linear model says
    sim = Simulator(sc, tol=1e-7)
    sim.reset_equilibrium()
    nom = sc.nominal_inputs
    rs = sim.advance(nT * Ts, Inputs(nom.v_cd, nom.v_c, nom.k_mr + dK, nom.c_mr), sample_dt=Ts)
    y = Y[m.output_names.index("wob")]
    assert np.abs(rs.wob - rb.wob).max() < 0.01 * np.abs(y).max()
    assert np.abs(linearize(sc).B[:, 2]).max() == 0.0


# -- delay-free representations ----------------------------------------------------
def _slow_roots(model, wmax=100.0):
    r = rightmost_roots(model, k=8).roots
    return r[np.abs(r) < wmax]


@pytest.mark.parametrize("which", ["rigid", "soft"])
def test_pade_order_converges_to_the_slow_roots(which, rigid_model, soft_model):
    m = rigid_model if which == "rigid" else soft_model
    slow = _slow_roots(m)
    assert len(slow) >= 5
    errs = []
    for order in (4, 8, 12):
        ev = np.linalg.eigvals(m.pade(order, reduced=False).A)
        errs.append(max(np.min(np.abs(ev - s)) for s in slow))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-5
    # a cascade of low-order blocks reaches the same accuracy
    ev = np.linalg.eigvals(m.pade(6, sections=4, reduced=False).A)
    assert max(np.min(np.abs(ev - s)) for s in slow) < 1e-5
    # the rightmost Pade eigenvalue is the DDE's rightmost root at the slow points
    ev = np.linalg.eigvals(m.pade(12, reduced=True).A)
    assert np.max(ev.real) == pytest.approx(m_rightmost(m).real, abs=1e-5)


def m_rightmost(m):
    return rightmost_roots(m, k=1).rightmost


def test_pade_frequency_response_matches_the_exact_delay_system(soft_model):
    m = soft_model
    sys = m.pade(10, reduced=False)
    for w in (0.5, 2.6, 10.0, 25.0):
        s = 1j * w
        H = m.transfer(s)
        Hp = sys(s)
        k = m.output_names.index("w")
        assert Hp[k, 0] == pytest.approx(H[k, 0], rel=1e-4)
        k = m.output_names.index("wob")
        assert Hp[k, 1] == pytest.approx(H[k, 1], rel=1e-3)


@pytest.mark.parametrize("which", ["rigid", "soft"])
def test_lifted_eigenvalues_are_exp_s_Ts_of_the_slow_roots(which, rigid_model, soft_model):
    m = rigid_model if which == "rigid" else soft_model
    slow = _slow_roots(m)
    errs = []
    for N in (32, 64, 128):
        sysd = m.lifted(N=N, reduced=False)
        Ts = sysd.dt
        assert Ts == pytest.approx(m.tau / N)
        assert sysd.nstates == m.n + N
        mu = np.linalg.eigvals(sysd.A)
        errs.append(max(np.min(np.abs(mu - np.exp(s * Ts))) / Ts for s in slow))
    # second order in Ts (the delayed signal is linearly interpolated)
    assert 3.0 < errs[1] / errs[2] < 5.0 and 3.0 < errs[0] / errs[1] < 5.0
    assert errs[2] < 3e-3
    # a fractional delay (tau / Ts = 33.34) is as accurate as the integer neighbours
    sysd = m.lifted(Ts=0.005, reduced=False)
    mu = np.linalg.eigvals(sysd.A)
    err = max(np.min(np.abs(mu - np.exp(s * 0.005))) for s in slow) / 0.005
    assert err < 1.5 * errs[0]
    with pytest.raises(ValueError):
        m.lifted(Ts=2 * m.tau)
    # a coarse control period (the env's 0.05 s, beyond tau/4) keeps the fine grid's
    # accuracy with substeps: the same as the fine model sampled every 16th step
    coarse = m.lifted(Ts=0.05, substeps=16, reduced=False)
    assert coarse.dt == 0.05 and coarse.nstates == m.lifted(Ts=0.05 / 16, reduced=False).nstates
    mu = np.linalg.eigvals(coarse.A)
    assert max(np.min(np.abs(mu - np.exp(s * 0.05))) for s in slow) / 0.05 < 0.02
    crude = np.linalg.eigvals(m.lifted(Ts=0.05, reduced=False).A)
    assert max(np.min(np.abs(crude - np.exp(s * 0.05))) for s in slow) / 0.05 > 0.02


def test_reduced_models_drop_the_structural_modes_only(soft_model):
    m = soft_model
    full, red = m.pade(8, reduced=False), m.pade(8, reduced=True)
    assert red.nstates == full.nstates - 2
    assert np.min(np.abs(np.linalg.eigvals(full.A))) < 1e-8
    assert np.min(np.abs(np.linalg.eigvals(red.A))) > 1e-3
    keep = [full.output_labels.index(n) for n in red.output_labels]
    assert "x_top" not in red.output_labels
    for w in (0.3, 2.6, 20.0):
        assert np.allclose(red(1j * w), full(1j * w)[keep], rtol=1e-7, atol=1e-12)
    fd, rd = m.lifted(N=16, reduced=False), m.lifted(N=16, reduced=True)
    assert np.sort(np.abs(np.linalg.eigvals(fd.A) - 1.0))[1] < 1e-9  # exact at steady states
    assert np.min(np.abs(np.linalg.eigvals(rd.A) - 1.0)) > 1e-4
    z = np.exp(1j * 2.6 * fd.dt)
    assert np.allclose(rd(z), fd(z)[keep], rtol=1e-7, atol=1e-12)


def _op_outputs(sc, names, dv_cd=0.0, dv_c=0.0):
    """The analytic operating point's outputs (co-moving deviations' DC values) at
    the nominal voltages plus ``dv_cd``, ``dv_c``: independent of the linear model."""
    import types

    p = sc.params
    px = types.SimpleNamespace(params=p, wd=sc.wd, vd=sc.vd, v_cd=sc.v_cd + dv_cd,
                               v_c=sc.v_c + dv_c)
    op = operating_point(px)
    d = dict(w=op.w, w_rt=op.w, v_bit=op.v, v_a=op.v, v_top=op.v, wob=op.wob, tob=op.tob,
             doc=op.doc, hook_load=op.hook_load, surface_torque=op.surface_torque,
             motor_torque=p.K_mo * p.n_o * op.I_m, w_dw=op.v * p.N_lines / p.R_dw,
             I_m=op.I_m)
    return np.array([d[k] for k in names])


def _fd_static_gain(sc, names):
    """d(outputs)/d(V_CD, V_c) of :func:`operating_point` by Richardson-extrapolated
    central differences (relative step 1e-4)."""
    cols = []
    for j, v0 in enumerate((sc.v_cd, sc.v_c)):
        def f(e):
            return _op_outputs(sc, names, *((e, 0.0) if j == 0 else (0.0, e)))
        h = 1e-4 * v0
        d1 = (f(h) - f(-h)) / (2 * h)
        d2 = (f(h / 2) - f(-h / 2)) / h
        cols.append((4 * d2 - d1) / 3)
    return np.array(cols).T


def _assert_gain_close(G, ref, rtol):
    # per entry, against the column's scale (mixed units: rad/s, m/s, N, A)
    scale = np.abs(ref).max(axis=0, keepdims=True)
    assert np.all(np.abs(G - ref) <= rtol * np.maximum(np.abs(ref), 1e-6 * scale)), (G, ref)


@pytest.mark.parametrize("which", ["rigid", "soft", "rig4dof"])
def test_dcgain_of_the_default_models_is_the_static_gain(which, rigid_model, soft_model):
    """control.dcgain of pade()/lifted() (reduced by default) = the delay system's
    static gain, computed (a) from A0, A1 directly (bordered steady-drift solve) and
    (b) from the analytic operating point by finite differences of V_CD and V_c."""
    from drill_env.sim.params import RigParams

    m = {"rigid": rigid_model, "soft": soft_model}.get(which)
    if m is None:
        m = linearize(Scenario.paper(params=RigParams.rig4dof()))
    sysc = m.pade(6)
    assert "x_top" not in sysc.output_labels and sysc.nstates == m.n + 6 - m.n_sym
    G = m.static_gain()
    fd = _fd_static_gain(m.scenario, sysc.output_labels)
    _assert_gain_close(G[:, :2], fd, 1e-6)
    # dw/dV_CD: ~0.0232 rad/s per V at the paper's point (the full model: garbage)
    assert G[sysc.output_labels.index("w"), 0] == pytest.approx(0.023152, rel=1e-4)
    assert np.all(G[:, 2:] == 0.0)  # semi-active K_mr, C_mr: no first-order authority
    for sys in (sysc, m.pade(4, sections=3), m.lifted(N=32), m.lifted(Ts=0.05, substeps=16)):
        Gs = np.asarray(control.dcgain(sys))
        assert np.all(np.isfinite(Gs))
        _assert_gain_close(Gs, G, 1e-7)
        _assert_gain_close(Gs[:, :2], fd, 1e-6)


def test_full_models_warn_about_their_structural_modes(soft_model):
    from drill_env.analysis.linear import StructuralModesWarning

    with pytest.warns(StructuralModesWarning, match="dcgain"):
        full = soft_model.pade(6, reduced=False)
    assert full.nstates == soft_model.n + 6 and "x_top" in full.output_labels
    with pytest.warns(StructuralModesWarning):
        soft_model.lifted(N=8, reduced=False)


@pytest.mark.parametrize("which", ["rigid", "soft"])
def test_poles_of_the_default_pade_are_finite_and_match_the_roots(which, rigid_model,
                                                                  soft_model):
    m = rigid_model if which == "rigid" else soft_model
    poles = control.poles(m.pade(12))
    assert np.all(np.isfinite(poles)) and np.min(np.abs(poles)) > 1e-3  # no mode at 0
    # where they overlap (the slow roots, |s| tau << order) they are the DDE's roots
    slow = _slow_roots(m)
    assert len(slow) >= 5
    assert max(np.min(np.abs(poles - s)) for s in slow) < 1e-5
    assert np.max(poles.real) == pytest.approx(m_rightmost(m).real, abs=1e-5)
    # the lifted model's poles are exp(s Ts) of the same roots
    sysd = m.lifted(N=128)
    mu = control.poles(sysd)
    assert np.all(np.isfinite(mu)) and np.min(np.abs(mu - 1.0)) > 1e-5
    assert max(np.min(np.abs(mu - np.exp(s * sysd.dt))) for s in slow) / sysd.dt < 3e-3


def test_lqr_on_the_default_models_stabilises(rigid_model):
    m = rigid_model  # unstable (3.86 + 24.85i): the design must move it left
    sys = m.pade(6)
    A, B = np.asarray(sys.A), np.asarray(sys.B)[:, :2]  # the two surface voltages
    K, _, E = control.lqr(A, B, np.eye(A.shape[0]), np.eye(2), method="scipy")
    assert np.all(np.isfinite(K)) and np.max(E.real) < 0
    assert np.max(np.linalg.eigvals(A - B @ K).real) < 0
    # (slycot's SB02MD, control.lqr's default when slycot is installed, returns a
    # non-stabilising gain on this stiff, mixed-unit realisation: scipy's is used)
    sysd = m.lifted(Ts=0.05, substeps=16)
    Ad, Bd = np.asarray(sysd.A), np.asarray(sysd.B)[:, :2]
    Kd, _, Ed = control.dlqr(Ad, Bd, np.eye(Ad.shape[0]), np.eye(2))
    assert np.max(np.abs(Ed)) < 1.0


def _check_minreal(sys, mr, G):
    assert mr.nstates == sys.nstates  # the reduced models are minimal
    _assert_gain_close(np.asarray(control.dcgain(mr)), G, 1e-7)
    p0, p1 = np.sort_complex(control.poles(sys)), control.poles(mr)
    assert max(np.min(np.abs(p1 - p)) / max(1.0, abs(p)) for p in p0) < 1e-8


def test_minreal_without_slycot(soft_model):
    from drill_env.analysis.linear import minreal

    m = soft_model
    G = m.static_gain()
    for sys in (m.pade(6), m.lifted(N=16)):
        _check_minreal(sys, minreal(sys, method="numpy"), G)
    # on the full model the unobservable rotation goes (its dcgain is still singular:
    # x_top drifts), the input/output behaviour stays
    with pytest.warns(Warning):
        full = m.pade(6, reduced=False)
    mr = minreal(full, method="numpy")
    assert mr.nstates < full.nstates
    k = full.output_labels.index("w")
    for w in (0.3, 2.6, 25.0):
        # (evaluating these stiff, mixed-unit realisations is good to ~1e-6)
        assert mr(1j * w)[k, 0] == pytest.approx(full(1j * w)[k, 0], rel=1e-4)


def test_control_minreal_with_slycot(soft_model):
    pytest.importorskip("slycot", reason="control.minreal needs slycot (optional: "
                        "pip install -e '.[control]'); drill_env.analysis.linear.minreal falls back")
    from drill_env.analysis.linear import minreal

    m = soft_model
    G = m.static_gain()
    for sys in (m.pade(6), m.lifted(N=16)):
        _check_minreal(sys, control.minreal(sys, verbose=False), G)
        _check_minreal(sys, minreal(sys), G)


# -- characteristic roots -------------------------------------------------------------
def test_paper_points_rigid_unstable_soft_stable(rigid_model, soft_model):
    r = rightmost_roots(rigid_model)
    assert r.verified
    # the rigid absorber: BHA/bit on the regenerative cutting stiffness, 3.95 Hz
    assert r.rightmost == pytest.approx(3.8641 + 24.850j, abs=1e-3)
    assert not is_stable(rigid_model)
    assert count_roots(rigid_model, 0.0) == 2
    r = rightmost_roots(soft_model)
    assert r.verified
    # the soft absorber: only the lightly damped torsional mode is left (tau ~ 120 s)
    assert r.rightmost == pytest.approx(-0.00810 + 2.5936j, abs=1e-4)
    assert is_stable(soft_model) and stability_margin(soft_model) == pytest.approx(0.0081,
                                                                                    abs=1e-4)
    assert is_stable(Scenario.paper(kmr_pct=0.4, cmr_pct=100))


def test_roots_are_exact_and_complete_against_a_large_global_collocation():
    """0.4 %/50 %: bit chatter at omega tau ~ 110; a global N = 400 collocation
    (trusted to |s| tau <= 400, 2400 rad/s) gives every root right of -3 (the
    localisation discs end below 900 rad/s there)."""
    m = linearize(Scenario.paper(kmr_pct=0.4, cmr_pct=50))
    res = rightmost_roots(m, k=12)
    assert res.verified
    ev = np.linalg.eigvals(_generator(m, 400))
    ev = ev[(ev.imag >= 0) & (ev.real > -3) & (np.abs(ev) < 400 / m.tau) & (np.abs(ev) > 1e-6)]
    ref, ok = _newton(m, ev)
    ref = ref[ok]
    ref = np.unique(np.round(ref.real, 8) + 1j * np.round(np.abs(ref.imag), 8))
    ref = ref[np.argsort(-ref.real)][:12]
    assert np.allclose(np.sort_complex(res.roots), np.sort_complex(ref), atol=1e-6)
    # exact roots: M(s) is singular to machine precision
    for s in res.roots:
        sv = np.linalg.svd(m.char_matrix(s), compute_uv=False)
        assert sv[-1] / sv[0] < 1e-12
    # the paper's optimum chatters: unstable at ~106 Hz
    assert res.rightmost.real > 1.0 and 600 < res.rightmost.imag < 750


def test_high_frequency_bit_on_absorber_chatter_is_found():
    """K_mr 100 %, C_mr 1 %: the 1.26 kHz bit-on-absorber mode (omega tau ~ 1320,
    far beyond the base collocation) chatters; the band collocation finds it and
    the argument principle confirms it."""
    m = linearize(Scenario.paper(kmr_pct=100, cmr_pct=1))
    res = rightmost_roots(m, k=3)
    assert res.verified and len(res.bands) >= 2
    hf = [s for s in res.roots if s.imag > 5000]
    assert len(hf) == 1 and hf[0] == pytest.approx(3.8161 + 7945.88j, abs=1e-2)
    assert count_roots(m, 0.0) == 4  # the axial pair and the chatter pair


def test_count_roots_agrees_with_the_roots_found():
    m = linearize(Scenario.paper(kmr_pct=0.001, cmr_pct=100))
    res = rightmost_roots(m, k=20)
    assert res.verified
    r = res.roots
    mult = np.where(np.abs(r.imag) > 0, 2, 1)
    for sigma in np.linspace(r.real.min() + 0.05, r.real.max() + 0.5, 6):
        assert count_roots(m, sigma) == int(np.sum(mult[r.real > sigma])), sigma


# -- the stability verdict vs the nonlinear simulator -----------------------------------
def _amplitude(t, sig, a, b):
    """Half the peak-to-peak of ``sig`` on ``[a, b)`` about its linear trend (the
    steady motion's slow drift as the line pays out is no oscillation)."""
    sel = (t >= a) & (t < b)
    tt, ss = t[sel], sig[sel]
    return np.ptp(ss - np.polyval(np.polyfit(tt - a, ss, 1), tt - a)) / 2


def _growth_rate(sc, T=12.0, dt=5e-5, tol=1e-7):
    """Growth rate [1/s] of small perturbations of the steady drilling in the
    nonlinear simulator: kick the bit speed (1e-3 rad/s) and velocity (1e-5 m/s)
    from the equilibrium state, fit the log of the oscillation amplitude ((max -
    min)/2 over windows) of the bit speed, the bit-BHA relative velocity and the BHA
    velocity up to saturation; the largest slope.  A fine step: the simulator's
    default (1 ms, tol 1e-4) damps a 60-110 Hz bit chatter numerically by up to
    ~0.2 1/s (L-stable ROS2), which moves the chatter boundary a little."""
    op = operating_point(sc)
    sim = Simulator(sc, dt=dt, tol=tol)
    sim.reset_equilibrium()
    st = sim.state
    st.y[dyn.W] += 1e-3
    st.y[dyn.V_BIT] += 1e-5
    sim.reset(st)
    rec = sim.advance(T, None, sample_dt=1e-3)
    rates = []
    for sig, win in ((rec.w / op.w, 2.5), ((rec.v_bit - rec.v_a) / op.v, 0.5),
                     (rec.v_a / op.v, 0.5)):
        t0 = np.arange(0.3, T - win + 1e-9, win)
        amp = np.array([_amplitude(rec.t, sig, a, a + win) for a in t0])
        sat = np.flatnonzero(amp > 0.05)
        n = sat[0] if sat.size else amp.size
        if n >= 3:
            k = n // 3 if n >= 9 else 0  # let the faster-decaying modes die out first
            rates.append(np.polyfit(t0[k:n] + win / 2, np.log(amp[k:n]), 1)[0])
        elif sat.size:
            rates.append(np.inf)  # saturated (stick-slip, bit bounce) within 3 windows
    finite = [r for r in rates if np.isfinite(r)]
    return max(finite) if finite else max(rates)


def _rightmost_re(**kw):
    return rightmost_roots(linearize(Scenario.paper(**kw)), k=1).rightmost.real


@pytest.fixture(scope="module")
def boundaries():
    """Linear stability boundaries at 120 rpm / 7 mm/s and the rigid absorber."""
    from scipy.optimize import brentq
    return {
        "kmr_low": math.exp(brentq(lambda x: _rightmost_re(kmr_pct=math.exp(x)),
                                   math.log(0.05), math.log(0.2), xtol=1e-5)),
        "kmr_high": math.exp(brentq(lambda x: _rightmost_re(kmr_pct=math.exp(x)),
                                    math.log(0.2), math.log(1.0), xtol=1e-5)),
        "cmr": math.exp(brentq(lambda x: _rightmost_re(kmr_pct=0.4, cmr_pct=math.exp(x)),
                               math.log(30.0), math.log(99.99), xtol=1e-5)),
        "wd": brentq(lambda x: _rightmost_re(wd_rpm=x), 150.0, 240.0, xtol=1e-3),
    }


def test_stability_boundaries(boundaries):
    b = boundaries
    # stable window of K_mr at C_mr 100 %: bit chatter below, BHA/bit axial mode above
    assert 0.09 < b["kmr_low"] < 0.11 and 0.42 < b["kmr_high"] < 0.48
    assert 65 < b["cmr"] < 75  # C_mr needed at K_mr 0.4 % (the paper's 50 % chatters)
    assert 185 < b["wd"] < 200  # the rigid absorber drills smoothly only above ~193 rpm


# (label, scenario keywords from the boundaries, linear verdict expected)
VERDICT_POINTS = [
    ("paper rigid 100/100", lambda b: {}, False),
    ("paper soft 0.4/100", lambda b: {"kmr_pct": 0.4}, True),
    ("K below the chatter boundary", lambda b: {"kmr_pct": 0.7 * b["kmr_low"]}, False),
    ("K above the chatter boundary", lambda b: {"kmr_pct": 1.4 * b["kmr_low"]}, True),
    ("K below the axial boundary", lambda b: {"kmr_pct": 0.8 * b["kmr_high"]}, True),
    ("K above the axial boundary", lambda b: {"kmr_pct": 1.25 * b["kmr_high"]}, False),
    ("C below the chatter boundary", lambda b: {"kmr_pct": 0.4, "cmr_pct": 0.8 * b["cmr"]}, False),
    ("C above the chatter boundary", lambda b: {"kmr_pct": 0.4,
                                                "cmr_pct": min(100.0, 1.25 * b["cmr"])}, True),
    ("w_d below the boundary (rigid)", lambda b: {"wd_rpm": b["wd"] - 10}, False),
    ("w_d above the boundary (rigid)", lambda b: {"wd_rpm": b["wd"] + 10}, True),
]


@pytest.mark.parametrize("label, kw, stable", VERDICT_POINTS, ids=[p[0] for p in VERDICT_POINTS])
def test_verdict_agrees_with_the_nonlinear_simulator(label, kw, stable, boundaries):
    sc = Scenario.paper(**kw(boundaries))
    model = linearize(sc)
    assert is_stable(model) == stable
    sigma = rightmost_roots(model, k=1).rightmost.real
    g = _growth_rate(sc)
    if stable:
        assert g < 0.03, (sigma, g)  # small perturbations do not grow
    else:
        assert g > 0.1, (sigma, g)  # they grow ...
        if np.isfinite(g):
            assert g == pytest.approx(sigma, rel=0.3)  # ... at about the linear rate


# -- maps and the script ---------------------------------------------------------------
def test_maps_match_pointwise_roots():
    wd, vd = [100.0, 210.0], [5.0, 7.0, 9.0]
    re = stability_map(wd, vd)
    assert re.shape == (2, 3)
    assert re[0, 1] == pytest.approx(_rightmost_re(wd_rpm=100.0, vd_mm_s=7.0))
    assert (re[0] > 0).all() and (re[1] < 0).all()
    kg, cg = [0.01, 0.3, 100.0], [20.0, 100.0]
    re, im, ok = absorber_map(kg, cg, verify=True, return_all=True)
    assert re.shape == (3, 2) and ok.all()
    assert re[1, 1] < 0 < re[1, 0]  # 0.3 %: stable with full damping only
    assert re[2, 1] == pytest.approx(3.8641, abs=1e-3)
    assert im[2, 1] == pytest.approx(24.85, abs=1e-2)


def test_stability_map_script_runs(tmp_path):
    out = tmp_path / "map.png"
    env = script_env()
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "stability_map.py"),
                           "--out", str(out), "--json", str(tmp_path / "map.json"),
                           "--n-wd", "4", "--n-vd", "3", "--n-k", "4", "--n-c", "3"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert out.exists() and out.stat().st_size > 10_000
    assert "unstable" in proc.stdout
