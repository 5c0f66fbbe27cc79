"""A multirate integrator of the rig model: the bit sub-stepped inside the slow chain's steps.

:func:`advance_mr` integrates the same model as :func:`drill_env.sim.dynamics.advance`
(the single-rate ROS34PW2, the default and the reference) with a *slow-fast* split by
components, in the spirit of the multirate Rosenbrock schemes of Savcenco, Hundsdorfer &
Verwer (BIT 47, 2007) and of the "fastest first" coupling of Gear & Wells (BIT 24, 1984):

* **fast block** ``{x_a, v_a, x_bit, v_bit, th, w}`` (the BHA, the bit's axial motion and
  the bit's torsion, ``y[5:11]``): everything the bit-rock law touches, with the profile
  read and swept.  Sub-stepped with its own adaptive ROS34PW2 steps (error norm over
  these six components, the resolution bound of the bit's mode, the sweep check, the
  bit-rock law implicit through a 3-unknown tridiagonal solve).
* **slow block** ``{I, th_dw, w_dw, x_top, v_top, th_rt, w_rt, I_m}`` (the drawworks,
  the top mass, the table and its motor): one ROS34PW2 macro step of length ``H`` (implicit
  as in the single-rate method, its own error estimate over these eight components).

**Why this split.**  The error of ``v_bit`` sets 94-96 % of the single-rate steps under
random actions (issue 32's measurement); the slow chain alone needs ~30-50 steps per
control period.  The bit's torsion is put with the fast block because the bit-rock law
couples it to the bit's axial motion through the torque on bit, which is stiff in ``w``
while the bit sticks (the regularised friction): averaging that torque over a macro step
for an explicit slow update would be an explicit treatment of a stiff term.  With the
split here every coupling between the blocks is a *linear* spring or damper of the
string -- ``k_ds``, ``C_ds`` between top mass and BHA (3.7-5.9 rad/s) and the torsional
``K`` between table and bit (2.6 rad/s) -- slow against the macro steps (``H omega <~
0.01`` at ``H = 2 ms``), so neither block needs the other implicitly.

**Coupling** (fastest first, then the slow step):

1. the fast block sees the slow states it reads (``x_top``, ``v_top``, ``th_rt``) through
   their second-order Taylor predictor from the macro step's start,
   ``z(tau) = z + tau z' + tau^2 z'' / 2`` (``z''`` from the banded Jacobian: ``v_top''
   = J_v_top . f``), so the fast forcing is wrong by ``O(tau^3)`` (coupling order 3);
2. while sub-stepping, the moments ``int s^k (y_f - y_f(t)) ds``, ``k = 0, 1, 2`` over the
   macro step (``s = tau / H``) of the fast states the slow block reads (``x_a``, ``v_a``,
   ``th``) are accumulated (per sub-step, the trapezoid corrected by the end derivatives:
   exact for cubics); their L2 projection on quadratics, ``q(s)``, is the fast block as the
   slow block sees it: exact to ``O(H^3)`` where the fast motion is smooth, and its
   *average* (no aliasing of the 80-1300 Hz bit modes by four stage samples) where it
   is not -- the coupling forces averaged over the macro step;
3. the slow macro step is ROS34PW2 on ``y_s' = f_s(y_s, q(tau))`` (the time derivative
   ``J_sf q'(0)`` in its ``gamma_i`` term), a W-method whose order (3) does not depend on the
   coupling columns left out of its matrix.

The macro step is accepted when the slow estimate and the coupling estimate (the effect on
the fast block's velocities of the predictor's error, ``H k delta / (4 m)``, measured in the
fast components' tolerance) are both within tolerance; else it is repeated with a smaller
``H``: the fast sub-steps, the profile cells they swept (an undo log), the step integrals
and the samples of the step are rolled back first.  Both error norms are the single-rate
norm's partial sums (divided by ``NX``), so each block meets the single-rate bound.

The step integrals (``ACC_NAMES``) are trapezoids over the *fast* sub-steps (every
integrand is a fast quantity); a sample row takes the fast states from the sub-step's
Hermite interpolant and the slow ones from the macro step's, the surface as the blade
found it.  Deterministic, no BLAS/LAPACK, the same operations on every CPU.

**Measured** (2-core EPYC, shared; ``python scripts/bench_env.py --methods``: the same 400
control steps of 0.05 s integrated by both kernels, CPU time): random actions 964 -> 685 us
of kernel per control step (1.41x; 915 single-rate attempts against 950 fast + 28 macro
ones: the fast block still takes the single-rate method's steps, each ~0.6 us instead of
~1.0, as the bit-rock law evaluation, on the critical path of every stage, costs nearly
as much in the fast right-hand side, 108 ns, as in the full one, 117 ns); held smooth
action 1.11x (175 fast attempts, set by the resolution bound).  Validation
(``scripts/convergence.py --method multirate``): the default rung passes 203 of 208 cells
against 207 of 208 for ros34pw2 (it misses 90/5 rigid's window stick and peak, where a
start visits the other stick-slip cycle, and three start-up cells of the chaotic points
1/10 and 0.01/50).  At 0.1 %/1 % (where every rung of the single-rate
method diverges too) a macro step shorter than the landing tolerance ``eps_t`` was accepted
without its sub-step, so a start crawled at the floor instead of stopping (fixed: the
last sub-step always lands; the start now ends as the single-rate runs do, diverged).

``hstate`` (length :data:`NHST_MR`): 0 the next macro step, 1/2/3 macro steps accepted,
rejected and forced, 4 the next fast sub-step, 5/6/7 fast sub-steps accepted, rejected and
forced, 8 fast sub-steps shortened by the resolution bound.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .bitrock import F_DTOB_DD, F_DTOB_DV, F_DTOB_DW, F_DWOB_DD, F_DWOB_DV, F_TOB, F_WOB, NF
from .bitrock import bit_forces
from .bottomhole import read_surface, sweep
from .dynamics import (A_TIME, ERR_EXP, ERR_REL, ERR_SCALE, GAMMA, H_FLOOR_RIG, I_DW, NACC,
                       NOBS, NSTAGE, NUH, NX, OK, BOUNDS, NONFINITE, PIVOT, RES_THETA, RES_W2,
                       RW_ACCEPT, RW_FAIL, RW_REJECT, SWEEP, TAB_A, TAB_C, TAB_CT, TAB_GT,
                       TAB_M, TAB_E, TH, TH_RT, V_A, V_BIT, V_LIMIT, V_TOP, W, W_LIMIT, W_RT,
                       X_A, X_BIT, X_TOP, _check, _hermite, _integrand, _sample_acc,
                       _seg_extrema, acc_extrema, acc_trapezoid, drawworks_voltage,
                       drawworks_voltage_rate, observe_core, rhs_core, rw_fail_status,
                       rw_judge, rw_next_step, rw_solution, tri_factor, tri_solve)
from .params import (P_CDS, P_CV, P_G, P_J, P_K, P_KDS, P_LC, P_MA, P_MBIT, P_N, P_RIGID)

NHST_MR = 9
#: the largest macro step as a multiple of ``h_max`` (the largest fast sub-step)
MACRO_MULT = 1.0
F_LO, F_HI = X_A, W + 1  #: the fast block is y[F_LO:F_HI]
#: the fast states the slow block reads (moments kept) and the slow ones the fast reads
COUP_F = (X_A, V_A, TH)
COUP_S = (X_TOP, V_TOP, TH_RT)


@nb.njit(cache=True, inline="always")
def fast_rhs(y, u, S, Sp, p, f, jac, frc, want_jac):
    """The fast block's rows of :func:`~drill_env.sim.dynamics.rhs_core` (``f[5:11]``)
    and their Jacobian entries within the block (rows ``v_a``, ``v_bit``, ``w``), the
    slow states ``x_top``, ``v_top``, ``th_rt`` read from ``y`` as given (the same
    expressions, in the same order, as ``rhs_core``)."""
    g = p[P_G]
    m_a = p[P_MA]
    m_bit = p[P_MBIT]
    k_ds = p[P_KDS]
    C_ds = p[P_CDS]
    K_mr = u[2]
    C_mr = u[3]
    x_a = y[X_A]
    v_a = y[V_A]
    x_bit = y[X_BIT]
    v_bit = y[V_BIT]
    w = y[W]
    F_ds = C_ds * (y[V_TOP] - v_a) + k_ds * (y[X_TOP] - x_a)
    F_mr = C_mr * (v_a - v_bit) + K_mr * (x_a - x_bit - u[4])
    n = p[P_N]
    d = n * (x_bit - S)
    bit_forces(d, v_bit, w, p, frc)
    f[X_A] = v_a
    f[V_A] = g + (F_ds - F_mr) / m_a
    f[X_BIT] = v_bit
    f[V_BIT] = g + (F_mr - frc[F_WOB]) / m_bit
    rigid = p[P_RIGID] != 0.0
    if rigid:
        a_lump = g + (F_ds - frc[F_WOB]) / (m_a + m_bit)
        f[V_A] = a_lump
        f[V_BIT] = a_lump
    K = p[P_K]
    J = p[P_J]
    f[TH] = w
    f[W] = (-p[P_CV] * w + K * (y[TH_RT] - y[TH]) - frc[F_TOB]) / J
    if want_jac:
        dW_dd = frc[F_DWOB_DD]
        dT_dd = frc[F_DTOB_DD]
        if rigid:
            M = m_a + m_bit
            for r in (V_A, V_BIT):
                jac[r, X_A] = -k_ds / M
                jac[r, V_A] = -C_ds / M
                jac[r, X_BIT] = -dW_dd * n / M
                jac[r, V_BIT] = -frc[F_DWOB_DV] / M
            jac[V_BIT, TH] = 0.0
        else:
            jac[V_A, X_A] = -(k_ds + K_mr) / m_a
            jac[V_A, V_A] = -(C_ds + C_mr) / m_a
            jac[V_A, X_BIT] = K_mr / m_a
            jac[V_A, V_BIT] = C_mr / m_a
            jac[V_BIT, X_A] = K_mr / m_bit
            jac[V_BIT, V_A] = C_mr / m_bit
            jac[V_BIT, X_BIT] = -(K_mr + dW_dd * n) / m_bit
            jac[V_BIT, V_BIT] = -(C_mr + frc[F_DWOB_DV]) / m_bit
            jac[V_BIT, TH] = dW_dd * n * Sp / m_bit
        jac[W, X_BIT] = -dT_dd * n / J
        jac[W, V_BIT] = -frc[F_DTOB_DV] / J
        jac[W, TH] = (-K + dT_dd * n * Sp) / J
        jac[W, W] = (-p[P_CV] - frc[F_DTOB_DW]) / J


@nb.njit(cache=True, inline="always")
def fast_factor(jf, gh, fac):
    """Factor the fast block's ``I - gh J`` in its reduced tridiagonal form (unknowns
    ``v_a, v_bit, w``; the positions follow as ``k_x = b_x + gh k_v``) into ``fac``
    (``[lo1, lo2, 1/dg0, 1/dg1, 1/dg2, up0, up1]``).  False on a vanishing pivot."""
    dg0 = 1.0 - gh * jf[V_A, V_A] - gh * gh * jf[V_A, X_A]
    up0 = -gh * gh * jf[V_A, X_BIT] - gh * jf[V_A, V_BIT]
    lo1 = -gh * gh * jf[V_BIT, X_A] - gh * jf[V_BIT, V_A]
    dg1 = 1.0 - gh * jf[V_BIT, V_BIT] - gh * gh * jf[V_BIT, X_BIT]
    up1 = -gh * gh * jf[V_BIT, TH]
    lo2 = -gh * gh * jf[W, X_BIT] - gh * jf[W, V_BIT]
    dg2 = 1.0 - gh * jf[W, W] - gh * gh * jf[W, TH]
    if not abs(dg0) > 1e-300:
        return False
    dg0 = 1.0 / dg0
    lo1 *= dg0
    dg1 -= lo1 * up0
    if not abs(dg1) > 1e-300:
        return False
    dg1 = 1.0 / dg1
    lo2 *= dg1
    dg2 -= lo2 * up1
    if not abs(dg2) > 1e-300:
        return False
    fac[0] = lo1
    fac[1] = lo2
    fac[2] = dg0
    fac[3] = dg1
    fac[4] = 1.0 / dg2
    fac[5] = up0
    fac[6] = up1
    return True


@nb.njit(cache=True, inline="always")
def fast_solve(jf, gh, fac, b):
    """Solve the fast block's ``(I - gh J) k = b`` in place in ``b[5:11]``."""
    z0 = b[V_A] + gh * jf[V_A, X_A] * b[X_A] + gh * jf[V_A, X_BIT] * b[X_BIT]
    z1 = (b[V_BIT] + gh * jf[V_BIT, X_A] * b[X_A] + gh * jf[V_BIT, X_BIT] * b[X_BIT]
          + gh * jf[V_BIT, TH] * b[TH])
    z2 = b[W] + gh * jf[W, X_BIT] * b[X_BIT] + gh * jf[W, TH] * b[TH]
    z1 -= fac[0] * z0
    z2 -= fac[1] * z1
    z2 *= fac[4]
    z1 = (z1 - fac[6] * z2) * fac[3]
    z0 = (z0 - fac[5] * z1) * fac[2]
    b[V_A] = z0
    b[V_BIT] = z1
    b[W] = z2
    b[X_A] += gh * z0
    b[X_BIT] += gh * z1
    b[TH] += gh * z2


@nb.njit(cache=True, inline="always")
def _predict(y, pc, tau):
    """The slow states the fast block reads, at ``tau`` after the macro step's start."""
    for k in range(3):
        y[COUP_S[k]] = pc[k, 0] + tau * (pc[k, 1] + 0.5 * tau * pc[k, 2])


@nb.njit(cache=True, inline="always")
def _fast_check(y):
    for i in range(F_LO, F_HI):
        if not math.isfinite(y[i]):
            return NONFINITE
    if abs(y[W]) > W_LIMIT or abs(y[V_BIT]) > V_LIMIT or abs(y[V_A]) > V_LIMIT:
        return BOUNDS
    return OK


@nb.njit(cache=True, inline="always")
def _add_moments(mom, y0, f0, y1, f1, ybase, sa, sb, H):
    """Add the sub-step ``[sa, sb]`` (fractions of the macro step ``H``) to the moments
    ``mom[c, k] = int s^k (y_c - ybase_c) ds``: the trapezoid of ``g = s^k (y - ybase)``
    corrected by its end derivatives (exact for cubic ``g``)."""
    ds = sb - sa
    c12 = ds * ds / 12.0
    for c in range(3):
        i = COUP_F[c]
        ga = y0[i] - ybase[i]
        gb = y1[i] - ybase[i]
        da = H * f0[i]
        db = H * f1[i]
        # g = s^k (y - ybase), g' = k s^(k-1) (y - ybase) + s^k H y'
        mom[c, 0] += 0.5 * ds * (ga + gb) + c12 * (da - db)
        mom[c, 1] += (0.5 * ds * (sa * ga + sb * gb)
                      + c12 * ((ga + sa * da) - (gb + sb * db)))
        mom[c, 2] += (0.5 * ds * (sa * sa * ga + sb * sb * gb)
                      + c12 * ((2.0 * sa * ga + sa * sa * da) - (2.0 * sb * gb + sb * sb * db)))


@nb.njit(cache=True, inline="always")
def _project(mom, qc):
    """The L2 projection on quadratics of each moment triple: ``q(s) = qc0 + qc1 s +
    qc2 s^2`` (the inverse Hilbert matrix of order 3)."""
    for c in range(3):
        m0 = mom[c, 0]
        m1 = mom[c, 1]
        m2 = mom[c, 2]
        qc[c, 0] = 9.0 * m0 - 36.0 * m1 + 30.0 * m2
        qc[c, 1] = -36.0 * m0 + 192.0 * m1 - 180.0 * m2
        qc[c, 2] = 30.0 * m0 - 180.0 * m1 + 180.0 * m2


@nb.njit(cache=True, inline="always")
def _log_cells(prof, pbuf, win, th0, th1, period):
    """Save, before a sweep from ``th0`` to ``th1``, the cells it may write that the
    macro step has not touched yet (``win = [lo, hi, used]``, unwrapped cell indices).
    False when the step's window would exceed half the profile."""
    nc = prof.shape[0]
    dphi = period / nc
    m0 = int(math.floor(th0 / dphi - 0.5))
    m1 = int(math.floor(th1 / dphi - 0.5))
    a = min(m0, m1)
    b = max(m0, m1) + 1
    if win[2] == 0.0:
        lo = a
        hi = a - 1
    else:
        lo = int(win[0])
        hi = int(win[1])
    if min(a, lo) < max(b, hi) - nc // 2:
        return False
    for m in range(a, lo):
        pbuf[m % nc] = prof[m % nc]
    for m in range(max(hi + 1, a), b + 1):
        pbuf[m % nc] = prof[m % nc]
    win[0] = float(min(a, lo))
    win[1] = float(max(b, hi))
    win[2] = 1.0
    return True


@nb.njit(cache=True, inline="always")
def _undo_cells(prof, meta, pbuf, win, meta0, pend0):
    nc = prof.shape[0]
    if win[2] != 0.0:
        for m in range(int(win[0]), int(win[1]) + 1):
            prof[m % nc] = pbuf[m % nc]
    k = int(meta0[0])
    if k >= 0:
        prof[k] = pend0
    meta[0] = meta0[0]
    meta[1] = meta0[1]
    win[2] = 0.0


@nb.njit(cache=True)
def advance_mr(y, prof, meta, t, t_end, h_max, tol, hstate, drive, p, wd, vd, sample_dt,
               t_origin, rec, acc, t_pause=math.inf, fixed_macro=False, macro_mult=MACRO_MULT):
    """Integrate from ``t`` to ``t_end`` [s] in place with multirate steps (see the module).

    The arguments and the return value ``(status, t, rows_written)`` are those of
    :func:`drill_env.sim.dynamics.advance`, but ``hstate`` has :data:`NHST_MR` slots (see
    the module).  A fast sub-step is at most ``h_max`` [s], a macro step at most
    ``macro_mult h_max``; the last ends exactly at ``t_end``; samples and step integrals as
    in ``advance``.  ``fixed_macro``: every macro step is ``h_max`` (or what is left to
    ``t_end``) and accepted whatever the slow and coupling estimates (the fast sub-steps
    keep their error control): for order studies.
    """
    period = 2.0 * math.pi / p[P_N]
    rigid = p[P_RIGID] != 0.0
    nc = prof.shape[0]
    # slow step
    f1 = np.empty(NX)
    rs = np.empty(NX)
    us = np.zeros((NSTAGE, NX))
    y2 = np.empty(NX)
    yn = np.empty(NX)
    fn = np.empty(NX)
    m = np.zeros((NX, NX))
    jraw = np.zeros((NX, NX))
    frc = np.empty(NF)
    frc2 = np.empty(NF)
    u1 = np.empty(NUH)
    u2 = np.empty(NUH)
    lo = np.empty(8)
    dg = np.empty(8)
    up = np.empty(8)
    z = np.empty(8)
    cj = np.empty(NSTAGE)
    pc = np.empty((3, 3))
    mom = np.empty((3, 3))
    qc = np.empty((3, 3))
    # fast sub-steps
    yc = np.empty(NX)
    yp = np.empty(NX)
    ff = np.zeros(NX)
    fp = np.empty(NX)
    fe = np.zeros(NX)
    rf = np.empty(NX)
    ufs = np.zeros((NSTAGE, NX))
    ynf = np.empty(NX)
    jf = np.zeros((NX, NX))
    mf = np.zeros((NX, NX))
    fac = np.empty(7)
    frcf = np.empty(NF)
    g0 = np.empty(7)
    g1 = np.empty(7)
    gs = np.empty(7)
    ys = np.empty(NX)
    seg = np.empty(4)
    seg[0] = seg[2] = seg[3] = -np.inf
    seg[1] = np.inf
    # roll-back copies of a macro step
    acc0 = np.empty(NACC)
    seg0 = np.empty(4)
    pbuf = np.empty(nc)
    win = np.zeros(3)
    meta0 = np.empty(2)
    hfast = hstate[4:]
    for k in range(NUH):
        u1[k] = drive[k]
        u2[k] = drive[k]
    hmacro = h_max if fixed_macro else macro_mult * h_max
    H = hstate[0]
    if not (H > 0.0) or H > hmacro:
        H = hmacro
    n_sample = 0
    t_sample = t_end + 1.0
    if sample_dt > 0.0:
        n_sample = int(math.floor((t - t_origin) / sample_dt + 1e-6)) + 1
        t_sample = t_origin + n_sample * sample_dt
    want_cum = rec.shape[1] >= NOBS + NACC
    cap = 1
    if sample_dt > 0.0:
        cap = min(rec.shape[0], int(hmacro / sample_dt) + 3)
    sbuf = np.empty((max(cap, 1), 9))  # per sample of a macro step: fast y, S, Sp, t
    nrow = 0
    status = OK
    rejected = False
    have_f = False
    eps_t = 1e-12 * max(1.0, abs(t_end))
    ft_s = np.zeros(NX)
    while t_end - t > eps_t:
        if not have_f:
            u1[1] = drawworks_voltage(drive, t)
            S, Sp = read_surface(prof, y[TH], period)
            rhs_core(y, u1, S, Sp, p, f1, jraw, frc, True)
            have_f = True
        if fixed_macro:
            H = h_max
        Hh = min(H, t_end - t)
        clipped = Hh < H
        if t_end - t - Hh < eps_t:
            Hh = t_end - t
        t_new = t + Hh
        if t_end - t_new < eps_t:
            t_new = t_end
        # the slow states the fast block reads: second-order Taylor predictor
        pc[0, 0] = y[X_TOP]
        pc[0, 1] = f1[X_TOP]
        pc[0, 2] = f1[V_TOP]
        jv = 0.0
        for j in range(1, 7):
            jv += jraw[V_TOP, j] * f1[j]
        pc[1, 0] = y[V_TOP]
        pc[1, 1] = f1[V_TOP]
        pc[1, 2] = jv
        pc[2, 0] = y[TH_RT]
        pc[2, 1] = f1[TH_RT]
        pc[2, 2] = f1[W_RT]
        # what a rejection rolls back
        for k in range(NACC):
            acc0[k] = acc[k]
        for k in range(4):
            seg0[k] = seg[k]
        nrow0 = nrow
        n_sample0 = n_sample
        t_sample0 = t_sample
        hf0 = hfast[0]
        meta0[0] = meta[0]
        meta0[1] = meta[1]
        pend0 = prof[int(meta[0])] if meta[0] >= 0.0 else 0.0
        win[2] = 0.0
        for k in range(3):
            for c in range(3):
                mom[k, c] = 0.0
        nbuf = 0
        # ---- the fast sub-steps over [t, t + Hh] ---------------------------------------
        for i in range(NX):
            yc[i] = y[i]
        tf = t
        hf = hfast[0]
        if not (hf > 0.0) or hf > h_max:
            hf = h_max
        h_prev = 0.0
        need_ff = True
        frej = False
        fstatus = OK
        while True:
            if need_ff:
                tau = tf - t
                _predict(yc, pc, tau)
                S, Sp = read_surface(prof, yc[TH], period)
                fast_rhs(yc, u1, S, Sp, p, ff, jf, frcf, True)
                _integrand(yc, frcf, wd, vd, g1)
                if h_prev > 0.0:
                    acc_trapezoid(acc, g0, g1, h_prev, 7)
                    acc[A_TIME] += h_prev
                    acc_extrema(acc, yc[W], frcf[F_WOB], frcf[F_TOB])
                    _seg_extrema(seg, yc[W], frcf[F_WOB], frcf[F_TOB])
                    _add_moments(mom, yp, fp, yc, ff, y, (tf - h_prev - t) / Hh, tau / Hh, Hh)
                for k in range(7):
                    g0[k] = g1[k]
                need_ff = False
            if tf >= t_new:  # (the last sub-step lands on t_new exactly; a macro step
                break        # shorter than eps_t still takes its one sub-step)
            w2 = -jf[V_BIT, X_BIT]
            if w2 > 0.0 and w2 < RES_W2:
                hcap = RES_THETA / math.sqrt(w2)
                if hf > hcap:
                    hf = hcap
                    hfast[4] += 1.0
            rem = t_new - tf
            hh = min(hf, rem)
            fclipped = hh < hf
            if rem - hh < eps_t:
                hh = rem
            gh = GAMMA * hh
            if not fast_factor(jf, gh, fac):
                fstatus = PIVOT
                break
            tau = tf - t
            # the fast forcing's time derivative through the predicted slow states
            dxt = pc[0, 1] + tau * pc[0, 2]
            dvt = pc[1, 1] + tau * pc[1, 2]
            dtr = pc[2, 1] + tau * pc[2, 2]
            ftl = p[P_KDS] * dxt + p[P_CDS] * dvt
            ft_va = ftl / (p[P_MA] + p[P_MBIT]) if rigid else ftl / p[P_MA]
            ft_vb = ft_va if rigid else 0.0
            ft_w = p[P_K] * dtr / p[P_J]
            for st in range(NSTAGE):
                if st == 0:
                    for i in range(F_LO, F_HI):
                        rf[i] = ff[i]
                else:
                    for i in range(F_LO, F_HI):
                        acc_y = yc[i]
                        for j in range(st):
                            acc_y += TAB_A[st, j] * ufs[j, i]
                        y2[i] = acc_y
                    _predict(y2, pc, tau + TAB_CT[st] * hh)
                    S2, Sp2 = read_surface(prof, y2[TH], period)
                    fast_rhs(y2, u1, S2, Sp2, p, rf, mf, frc2, False)
                for j in range(st):
                    cj[j] = TAB_C[st, j] / hh
                for i in range(F_LO, F_HI):
                    acc_r = rf[i]
                    for j in range(st):
                        acc_r += cj[j] * ufs[j, i]
                    ufs[st, i] = gh * acc_r
                gt = gh * TAB_GT[st] * hh
                ufs[st, V_A] += gt * ft_va
                ufs[st, V_BIT] += gt * ft_vb
                ufs[st, W] += gt * ft_w
                fast_solve(jf, gh, fac, ufs[st])
            errf = 0.0
            for i in range(F_LO, F_HI):
                acc_y = yc[i]
                acc_e = 0.0
                for j in range(NSTAGE):
                    acc_y += TAB_M[j] * ufs[j, i]
                    acc_e += TAB_E[j] * ufs[j, i]
                ynf[i] = acc_y
                e = acc_e / (tol * (ERR_SCALE[i] + ERR_REL[i] * abs(yc[i])))
                errf += e * e
            errf = math.sqrt(errf / NX)
            fchk = _fast_check(ynf)
            ok = (fchk == OK and math.isfinite(errf)
                  and not abs(ynf[TH] - yc[TH]) > 0.25 * period)
            verdict, hf = rw_judge(ok, errf, hf, hh, hfast, H_FLOOR_RIG)
            if verdict == RW_REJECT:
                frej = True
                continue
            if verdict == RW_FAIL:
                fstatus = rw_fail_status(fchk, errf)
                break
            tfn = tf + hh
            if t_new - tfn < eps_t:
                tfn = t_new
            if sample_dt > 0.0 and t_sample <= tfn + eps_t:
                for i in range(NX):
                    ys[i] = yc[i]
                for i in range(F_LO, F_HI):
                    ys[i] = ynf[i]
                _predict(ys, pc, tfn - t)
                S2, Sp2 = read_surface(prof, ys[TH], period)
                fast_rhs(ys, u1, S2, Sp2, p, fe, mf, frc2, False)
                for i in range(NX):
                    mf[i, i] = 1.0
                for i in range(F_LO, F_HI):
                    mf[i, i] = 1.0 - gh * jf[i, i]
                while t_sample <= tfn + eps_t:
                    if nrow < rec.shape[0] and nbuf < sbuf.shape[0]:
                        s = (t_sample - tf) / hh
                        if s > 1.0:
                            s = 1.0
                        for i in range(NX):
                            yp[i] = ynf[i] if (i >= F_LO and i < F_HI) else yc[i]
                        _hermite(yc, ff, yp, fe, hh, s, mf, gh, rigid, ys)
                        _predict(ys, pc, t_sample - t)
                        u2[1] = drawworks_voltage(drive, t_sample)
                        S2, Sp2 = read_surface(prof, ys[TH], period)
                        row = rec[nrow]
                        observe_core(ys, u2, S2, Sp2, p, row, t_sample)
                        if want_cum:
                            _sample_acc(row, acc, g0, gs, s * hh, seg, wd, vd)
                        for i in range(F_LO, F_HI):
                            sbuf[nbuf, i - F_LO] = ys[i]
                        sbuf[nbuf, 6] = S2
                        sbuf[nbuf, 7] = Sp2
                        sbuf[nbuf, 8] = t_sample
                        nbuf += 1
                        nrow += 1
                    n_sample += 1
                    t_sample = t_origin + n_sample * sample_dt
            if not _log_cells(prof, pbuf, win, yc[TH], ynf[TH], period):
                fstatus = SWEEP
                break
            if not sweep(prof, meta, yc[TH], yc[X_BIT], ynf[TH], ynf[X_BIT], period):
                fstatus = SWEEP
                break
            for i in range(F_LO, F_HI):
                yp[i] = yc[i]
                fp[i] = ff[i]
                yc[i] = ynf[i]
            tf = tfn
            h_prev = hh
            hf = rw_next_step(hh, hf, errf, frej, fclipped, h_max, hfast, H_FLOOR_RIG)
            frej = False
            need_ff = True
        # ---- the slow macro step -------------------------------------------------------
        err = 0.0
        mstatus = fstatus
        if fstatus == OK:
            _project(mom, qc)
            # the slow block's matrix: its own rows, the fast columns left out (explicit)
            gh = GAMMA * Hh
            for i in range(NX):
                for j in range(NX):
                    m[i, j] = 0.0 if (i >= F_LO and i < F_HI) else -gh * jraw[i, j]
                m[i, i] += 1.0
            m[V_TOP, X_A] = 0.0
            m[V_TOP, V_A] = 0.0
            m[W_RT, TH] = 0.0
            m[W_RT, W] = 0.0
            if not tri_factor(m, gh, lo, dg, up):
                mstatus = PIVOT
        if mstatus == OK:
            for i in range(NX):
                ft_s[i] = 0.0
            ft_s[I_DW] = drawworks_voltage_rate(drive, t) / p[P_LC]
            # d f_s / dt through the fast block as the slow block sees it: J_sf q'(0)
            ft_s[V_TOP] = (jraw[V_TOP, X_A] * qc[0, 1] + jraw[V_TOP, V_A] * qc[1, 1]) / Hh
            ft_s[W_RT] = jraw[W_RT, TH] * qc[2, 1] / Hh
            for st in range(NSTAGE):
                for i in range(NX):
                    acc_y = y[i]
                    for j in range(st):
                        acc_y += TAB_A[st, j] * us[j, i]
                    y2[i] = acc_y
                sc = TAB_CT[st]
                for c in range(3):
                    y2[COUP_F[c]] = y[COUP_F[c]] + qc[c, 0] + sc * (qc[c, 1] + sc * qc[c, 2])
                u2[1] = drawworks_voltage(drive, t + sc * Hh)
                S2, Sp2 = read_surface(prof, y2[TH], period)
                rhs_core(y2, u2, S2, Sp2, p, rs, mf, frc2, False)
                for i in range(F_LO, F_HI):
                    rs[i] = 0.0
                for j in range(st):
                    cj[j] = TAB_C[st, j] / Hh
                for i in range(NX):
                    acc_r = rs[i]
                    for j in range(st):
                        acc_r += cj[j] * us[j, i]
                    us[st, i] = gh * acc_r
                gt = gh * TAB_GT[st] * Hh
                for i in (I_DW, V_TOP, W_RT):
                    us[st, i] += gt * ft_s[i]
                tri_solve(m, gh, lo, dg, up, us[st], z)
                for i in range(F_LO, F_HI):
                    us[st, i] = 0.0
            err = rw_solution(y, us, yn, tol, ERR_SCALE, ERR_REL, NX)
            for i in range(F_LO, F_HI):
                yn[i] = yc[i]
            # the coupling estimate: the predictor's error at the step's end, as the
            # fast velocities feel it (~ H k delta / 4 m for an O(tau^3) error)
            dx = yn[X_TOP] - (pc[0, 0] + Hh * (pc[0, 1] + 0.5 * Hh * pc[0, 2]))
            dv = yn[V_TOP] - (pc[1, 0] + Hh * (pc[1, 1] + 0.5 * Hh * pc[1, 2]))
            dr = yn[TH_RT] - (pc[2, 0] + Hh * (pc[2, 1] + 0.5 * Hh * pc[2, 2]))
            Ma = p[P_MA] + p[P_MBIT] if rigid else p[P_MA]
            dva = 0.25 * Hh * (p[P_KDS] * dx + p[P_CDS] * dv) / Ma
            dw = 0.25 * Hh * p[P_K] * dr / p[P_J]
            e_a = dva / (tol * (ERR_SCALE[V_A] + ERR_REL[V_A] * abs(y[V_A])))
            e_w = dw / (tol * (ERR_SCALE[W] + ERR_REL[W] * abs(y[W])))
            e_b = e_a if rigid else 0.0
            err_c = math.sqrt((e_a * e_a + e_b * e_b + e_w * e_w) / NX)
            if err_c > err:
                err = err_c
            mstatus = _check(yn)
            if mstatus == OK and not math.isfinite(err):
                mstatus = NONFINITE
        if fixed_macro and mstatus == OK:
            verdict = RW_ACCEPT
            hstate[1] += 1.0
        else:
            verdict, H = rw_judge(mstatus == OK, err, H, Hh, hstate, H_FLOOR_RIG)
        if verdict != RW_ACCEPT:
            # roll the macro step back: profile, integrals, samples, fast controller
            _undo_cells(prof, meta, pbuf, win, meta0, pend0)
            for k in range(NACC):
                acc[k] = acc0[k]
            for k in range(4):
                seg[k] = seg0[k]
            nrow = nrow0
            n_sample = n_sample0
            t_sample = t_sample0
            hfast[0] = hf0
            if verdict == RW_FAIL:
                status = mstatus if mstatus != OK else rw_fail_status(OK, err)
                break
            rejected = True
            continue
        hfast[0] = hf
        # the new state, its derivative (the next step's start and the samples' slow end)
        for i in range(NX):
            y2[i] = y[i]
            y[i] = yn[i]
        t_old = t
        t = t_new
        u1[1] = drawworks_voltage(drive, t)
        S, Sp = read_surface(prof, y[TH], period)
        rhs_core(y, u1, S, Sp, p, fn, jraw, frc, True)
        for b in range(nbuf):
            ts = sbuf[b, 8]
            s = (ts - t_old) / Hh
            if s > 1.0:
                s = 1.0
            _hermite(y2, f1, y, fn, Hh, s, m, gh, rigid, ys)
            for i in range(F_LO, F_HI):
                ys[i] = sbuf[b, i - F_LO]
            u2[1] = drawworks_voltage(drive, ts)
            observe_core(ys, u2, sbuf[b, 6], sbuf[b, 7], p, rec[nrow0 + b], ts)
        for i in range(NX):
            f1[i] = fn[i]
        if not fixed_macro:
            H = rw_next_step(Hh, H, err, rejected, clipped, hmacro, hstate, H_FLOOR_RIG)
        rejected = False
        if t >= t_pause:
            break
    hstate[0] = H
    return status, t, nrow
