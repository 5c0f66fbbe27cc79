"""The multirate integrator (``drill_env.sim.multirate``) against the single-rate reference.

* its order in the macro step on a smooth window (steady drilling after a feed step: no
  bounce, no stick), every macro step fixed, against a tight single-rate run;
* its samples do not touch the trajectory, pauses do not change the steps;
* a macro step it repeats leaves no trace (the profile cells, the integrals);
* the rigid bit stays one lump; a bad ``method`` is one line naming the option.
"""

import math

import numpy as np
import pytest

from drill_env.sim import dynamics as dyn
from drill_env.sim import multirate as mr
from drill_env.sim.bottomhole import sweep
from drill_env.sim.options import OptionError
from drill_env.sim.params import RigParams
from drill_env.sim.simulator import Inputs, Scenario, Simulator, summarize

SLOW = [dyn.I_DW, dyn.TH_DW, dyn.W_DW, dyn.X_TOP, dyn.V_TOP, dyn.TH_RT, dyn.W_RT, dyn.I_RT]
FAST = list(range(mr.F_LO, mr.F_HI))


def _run(sc, method, dt, tol, T, fixed=False):
    """From the analytic steady drilling, V_CD stepped up 10 %, integrate to ``T`` [s]
    with the kernel itself: ``(y, acc, hstate, profile)``."""
    sim = Simulator(sc, dt=dt, tol=tol, method=method)
    sim.reset_equilibrium()
    nom = sc.nominal_inputs
    sim.set_inputs(Inputs(1.1 * nom.v_cd, nom.v_c, nom.k_mr, nom.c_mr))
    st = sim._state
    acc = np.zeros(dyn.NACC)
    acc[dyn.A_WMAX] = acc[dyn.A_WOBMAX] = acc[dyn.A_TOBMAX] = -np.inf
    acc[dyn.A_WMIN] = np.inf
    rec = np.empty((1, dyn.NOBS))
    args = (st.y, st.profile, st.meta, 0.0, T, dt, tol, sim._hstate, st.drive, sim.p,
            sc.wd, sc.vd, 0.0, 0.0, rec, acc, math.inf)
    if method == "multirate":
        status, t, _ = mr.advance_mr(*args, fixed)
    else:
        status, t, _ = dyn.advance(*args)
    assert status == dyn.OK and t == T
    return st.y.copy(), acc, sim._hstate.copy(), st.profile.copy()


@pytest.fixture(scope="module")
def smooth():
    sc = Scenario.paper(kmr_pct=100.0, cmr_pct=100.0)
    T = 0.5
    yr, ar, _, _ = _run(sc, "ros34pw2", 2e-5, 1e-11, T)
    # the window is smooth: always on bottom, never stuck
    assert ar[dyn.A_OFF] == 0.0 and ar[dyn.A_STICK] == 0.0
    return sc, T, yr, ar


def _scaled(y, yr, idx):
    e = (y - yr) / (dyn.ERR_SCALE + dyn.ERR_REL * np.abs(yr))
    return float(np.sqrt(np.mean(e[idx] ** 2)))


def test_macro_step_order_is_three_on_a_smooth_window(smooth):
    """Fixed macro steps H = 2, 1, 0.5 ms (the fast block adaptive at tol 1e-10): the
    slow states' error falls as H^3 (measured 3.05, 3.03, 3.02 at 4 ... 0.5 ms), the
    fast block's stays at its own tolerance's level, the step integrals agree."""
    sc, T, yr, ar = smooth
    errs = []
    for H in (2e-3, 1e-3, 5e-4):
        y, acc, hst, _ = _run(sc, "multirate", H, 1e-10, T, fixed=True)
        assert hst[1] == round(T / H) and hst[2] == 0  # every macro step H, none repeated
        errs.append(_scaled(y, yr, SLOW))
        assert _scaled(y, yr, FAST) < 1e-7
        # (trapezoids over different steps: their own O(h^2) error)
        assert acc[dyn.A_EW2] == pytest.approx(ar[dyn.A_EW2], rel=1e-5)
        assert acc[dyn.A_EVB2] == pytest.approx(ar[dyn.A_EVB2], rel=1e-5)
    orders = [math.log2(a / b) for a, b in zip(errs, errs[1:])]
    assert all(2.7 < o < 3.5 for o in orders), (errs, orders)


def test_adaptive_error_follows_the_tolerance(smooth):
    """Adaptive at the default step bound: the error at the end of the window falls
    with the tolerance, and at 1e-5 lies within 10 tolerance units of the reference."""
    sc, T, yr, _ = smooth
    errs = []
    for tol in (1e-5, 1e-7):
        y, _, _, _ = _run(sc, "multirate", 2e-3, tol, T)
        errs.append(_scaled(y, yr, SLOW + FAST) / tol)
    assert errs[0] < 10.0 and errs[1] < 10.0, errs


def test_samples_and_pauses_do_not_change_the_trajectory():
    sc = Scenario.paper(kmr_pct=0.4, cmr_pct=50.0)
    runs = []
    for sdt, progress in ((0.01, False), (0.005, True), (None, False)):
        sim = Simulator(sc, method="multirate")
        sim.reset_hanging()
        rec = sim.run(2.5, sample_dt=sdt, progress=progress)
        runs.append((sim.state, sim.steps, sim.fast_steps, rec))
    st0, steps0, fast0, rec0 = runs[0]
    assert steps0[0] > 0 and fast0[0] > steps0[0]
    for st, steps, fast, rec in runs[1:]:
        assert steps == steps0 and fast == fast0
        assert st.y.tobytes() == st0.y.tobytes()
        assert st.profile.tobytes() == st0.profile.tobytes()
        assert rec.acc == rec0.acc
    m = [summarize(r, sc, window_start=0.5) for _, _, _, r in runs[:2]]
    for k in ("si_bit", "si_bha", "stick_fraction", "off_bottom_fraction", "window_s"):
        assert m[1][k] == pytest.approx(m[0][k], rel=1e-9, abs=1e-12), k
    # the samples lie on the single-rate trajectory (the start-up, before any chaos)
    ref = Simulator(sc)
    ref.reset_hanging()
    r = ref.run(2.5, sample_dt=0.01)
    for col in ("w", "x_top", "v_top", "w_rt", "x_bit", "hook_load"):
        a, b = getattr(rec0, col)[:100], getattr(r, col)[:100]
        assert np.max(np.abs(a - b)) <= 1e-4 * max(1.0, np.max(np.abs(b))), col


def test_a_repeated_macro_step_leaves_no_trace():
    """Macro steps tried at 10 ms are repeated (the slow estimate shrinks them); the
    state, the profile and the integrals still match a tight single-rate run, and the
    integrals cover the window once (a rejected step's integrals kept would not)."""
    sc = Scenario.paper(kmr_pct=100.0, cmr_pct=100.0)
    T = 0.3
    yr, ar, _, pr = _run(sc, "ros34pw2", 2e-5, 1e-11, T)
    y, acc, hst, prof = _run(sc, "multirate", 1e-2, 1e-7, T)
    assert hst[2] >= 2  # macro steps repeated
    assert _scaled(y, yr, SLOW + FAST) < 1e-6
    assert np.max(np.abs(prof - pr)) < 1e-9
    assert acc[dyn.A_TIME] == pytest.approx(T, rel=1e-12)
    assert acc[dyn.A_EVB2] == pytest.approx(ar[dyn.A_EVB2], rel=1e-4)


@pytest.mark.parametrize("seed", range(4))
def test_undo_log_restores_the_profile_bit_for_bit(seed):
    """A random walk of the blade (forward, backward, reversals, a pending cell at the
    start) swept into the profile cell by cell and undone: the profile and its pending
    slot are as before, bit for bit; a walk over more than half the profile is refused."""
    rng = np.random.default_rng(seed)
    period = 2.0 * math.pi / 3.0
    nc = 64
    prof0 = rng.normal(0.0, 1e-3, nc)
    prof, meta = prof0.copy(), np.array([-1.0, 0.0])
    th, x = 0.3, 0.01
    sweep(prof, meta, th - 0.05, x, th, x, period)  # leaves a pending cell
    prof0, meta0 = prof.copy(), meta.copy()
    pend0 = prof[int(meta[0])]
    pbuf, win = np.empty(nc), np.zeros(3)
    moved = False
    for _ in range(60):
        th1 = th + rng.normal(0.0, 0.02)
        x1 = x + rng.normal(0.0, 1e-3)
        assert mr._log_cells(prof, pbuf, win, th, th1, period)
        assert sweep(prof, meta, th, x, th1, x1, period)
        th, x = th1, x1
    moved = not np.array_equal(prof, prof0)
    assert moved
    mr._undo_cells(prof, meta, pbuf, win, meta0, pend0)
    assert prof.tobytes() == prof0.tobytes()
    assert meta.tobytes() == meta0.tobytes()
    assert not mr._log_cells(prof, pbuf, np.zeros(3), 0.0, 0.6 * period, period)


def test_rigid_bit_stays_one_lump():
    sc = Scenario.paper(params=RigParams.rig4dof())
    sim = Simulator(sc, method="multirate")
    sim.reset_hanging()
    d0 = sim.state.y[dyn.X_BIT] - sim.state.y[dyn.X_A]
    sim.run(3.0, sample_dt=None)
    y = sim.state.y
    assert abs(y[dyn.X_BIT] - y[dyn.X_A] - d0) < 1e-12
    assert abs(y[dyn.V_BIT] - y[dyn.V_A]) < 1e-12


@pytest.mark.parametrize("bad", ["rk4", "", None, 3])
def test_bad_method_is_one_line_naming_the_option(bad):
    with pytest.raises(OptionError, match=r"^method must be one of ros34pw2, multirate"):
        Simulator(method=bad)
