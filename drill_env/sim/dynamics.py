"""Right-hand side and integrator of the 14-state rig model (numba kernels).

:func:`rhs_core` and its analytic banded Jacobian, :func:`apply_inputs` (the semi-active
absorber law) and :func:`advance` (adaptive ROS34PW2 steps).  The equations, the choices
beyond the paper and the integrator's design are on the documentation pages "The model"
and "Numerics" (``docs/model.md``, ``docs/notes/dynamics.rst``).

State vector ``y`` (SI; axial positions positive down, ordered so that the
Jacobian is banded with 3 sub- and 2 super-diagonals)::

    0 I      drawworks armature current [A]      7  x_bit  bit position [m]
    1 th_dw  drum angle [rad]                    8  v_bit  bit velocity [m/s]
    2 w_dw   drum speed [rad/s]                  9  th     bit angle (unwrapped) [rad]
    3 x_top  top (suspension) mass position [m]  10 w      bit speed [rad/s]
    4 v_top  top mass velocity [m/s]             11 th_rt  table angle [rad]
    5 x_a    BHA + pipe lump position [m]        12 w_rt   table speed [rad/s]
    6 v_a    BHA velocity [m/s]                  13 I_m    table armature current [A]

plus the bottom-hole profile (:mod:`drill_env.sim.bottomhole`).  Inputs
``u = (V_CD [V], V_c [V], K_mr [N/m], C_mr [N s/m])``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .bitrock import (F_DTOB_DD, F_DTOB_DV, F_DTOB_DW, F_DWOB_DD, F_DWOB_DV, F_PHASE, F_TOB,
                      F_WOB, NF)
from .._support import fixedmath as fm
from .bitrock import bit_forces
from .._support.fixedla import rosenbrock_tableau
from .params import (P_CDS, P_CRT, P_CV, P_ESA, P_G, P_J, P_JDW, P_JRT, P_K, P_KDS, P_KM, P_KMO,
                     P_LC, P_LI, P_LO, P_MA, P_MBIT, P_MTOP, P_N, P_NDW, P_NL, P_NO, P_RDW, P_RM,
                     P_RMO, P_TFR, P_WBR)
from .params import P_IMDW, P_IMRT, P_RIGID, P_TIDW, P_TIRT
from .bottomhole import read_surface, sweep

NX = 14
(I_DW, TH_DW, W_DW, X_TOP, V_TOP, X_A, V_A, X_BIT, V_BIT, TH, W, TH_RT, W_RT, I_RT) = range(NX)
STATE_NAMES = ("I", "th_dw", "w_dw", "x_top", "v_top", "x_a", "v_a", "x_bit", "v_bit",
               "th", "w", "th_rt", "w_rt", "I_m")
KL, KU = 3, 2  # Jacobian bandwidths

# drive vector: held inputs, the absorber's spring anchor, the drawworks start-up ramp
U_VCD, U_VC, U_KMR, U_CMR, U_Z0, U_RAMP_ON, U_RAMP_T0, U_RAMP_B, U_VHOLD = range(9)
NU = 9
NUH = 5  # the slots rhs_core reads: V_CD, V_c, K_mr, C_mr, z0

# recorded observables (columns of the record array)
OBS_NAMES = ("t", "w", "w_rt", "v_bit", "v_a", "v_top", "wob", "tob", "doc", "hook_load",
             "surface_torque", "motor_torque", "phase", "x_bit", "x_a", "x_top", "w_dw",
             "I", "I_m", "k_mr", "c_mr", "v_cd", "v_c", "th")
NOBS = len(OBS_NAMES)
(O_T, O_W, O_WRT, O_VBIT, O_VA, O_VTOP, O_WOB, O_TOB, O_DOC, O_HOOK, O_STQ, O_MTQ, O_PHASE,
 O_XBIT, O_XA, O_XTOP, O_WDW, O_I, O_IM, O_KMR, O_CMR, O_VCD, O_VC, O_TH) = range(NOBS)

# accumulators (exact trapezoid integrals over every step)
ACC_NAMES = ("int_ew2", "int_eva2", "int_evbit2", "work_tob", "work_wob", "stick_time",
             "off_bottom_time", "time", "w_max", "w_min", "wob_max", "tob_max")
NACC = len(ACC_NAMES)
(A_EW2, A_EVA2, A_EVB2, A_WTOB, A_WWOB, A_STICK, A_OFF, A_TIME, A_WMAX, A_WMIN, A_WOBMAX,
 A_TOBMAX) = range(NACC)
STICK_THRESHOLD = 0.01  # a stick is w < 1 % of the speed set-point

# status codes of advance()
OK, NONFINITE, SWEEP, BOUNDS, PIVOT = range(5)
STATUS_TEXT = ("ok", "non-finite state", "bit swept more than half a blade spacing in one step",
               "state beyond physical bounds", "singular implicit matrix")
W_LIMIT = 2000.0  # |bit or table speed| beyond this [rad/s] is divergence
V_LIMIT = 50.0  # |axial velocity| beyond this [m/s] is divergence



# ROS34PW2 (Rang & Angermann, BIT 45, 2005): 4 stages, order 3 with an embedded
# order-2 solution, L-stable, stiffly accurate, a W-method (order kept with an
# inexact Jacobian).
_G = 4.3586652150845900e-01
# (the coefficients in a fixed order of operations, no BLAS: the same bits on every CPU)
TAB_A, TAB_C, TAB_M, TAB_E, TAB_CT, TAB_GT, GAMMA = rosenbrock_tableau(
    [[0.0, 0.0, 0.0, 0.0],
     [8.7173304301691801e-01, 0.0, 0.0, 0.0],
     [8.4457060015369423e-01, -1.1299064236484185e-01, 0.0, 0.0],
     [0.0, 0.0, 1.0, 0.0]],
    [[_G, 0.0, 0.0, 0.0],
     [-8.7173304301691801e-01, _G, 0.0, 0.0],
     [-9.0338057013044082e-01, 5.4180672388095326e-02, _G, 0.0],
     [2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01, _G]],
    [2.4212380706095346e-01, -1.2232505839045147e+00, 1.5452602553351020e+00, _G],
    [3.7810903145819369e-01, -9.6042292212423178e-02, 0.5, 2.1793326075422950e-01])
NSTAGE = 4
ERR_EXP = 1.0 / 3.0  # the error estimate is O(h^3)
FAC_MAX = 3.0  # largest step growth per accepted step


@nb.njit(cache=True)
def _lump_rows(jac, k_ds, C_ds, dW_dx, dW_dv, M):
    """The rigid bit's Jacobian rows of ``v_a`` and ``v_bit`` (see :func:`rhs_core`):
    one row, the lump's acceleration differentiated in the columns both bands hold."""
    jac[V_A, X_TOP] = 0.0
    jac[V_A, V_TOP] = 0.0
    jac[V_BIT, TH] = 0.0
    for r in (V_A, V_BIT):
        jac[r, X_A] = -k_ds / M
        jac[r, V_A] = -C_ds / M
        jac[r, X_BIT] = -dW_dx / M
        jac[r, V_BIT] = -dW_dv / M


@nb.njit(cache=True, inline="always")
def current_limit(V, I, emf, R, L, I_max, tau):
    """The voltage a current-limited DC drive applies to its armature.

    The armature obeys ``L I' = V - R I - emf`` (``emf`` the back-EMF).  Below its limit
    the drive applies the commanded ``V``; where ``V`` would drive ``|I|`` past ``I_max``
    faster than the drive's current loop closes the gap (time constant ``tau``), the loop
    takes over and applies the voltage of ``I' = (+-I_max - I) / tau``::

        V_applied = min(max(V, V_lo), V_hi),
        V_hi = emf + R I + L (I_max - I) / tau,   V_lo = emf + R I + L (-I_max - I) / tau

    so ``|I| <= I_max`` holds (from a start within it), the motor torque is bounded by
    ``K n I_max``, and below the limit nothing changes (bit for bit).  ``I_max = inf``:
    no limit (``Drawworks.I_max_dw``, ``RotaryTable.I_max_rt``; callable from Python).
    """
    base = emf + R * I
    hi = base + L * (I_max - I) / tau
    if V > hi:
        return hi
    lo = base + L * (-I_max - I) / tau
    if V < lo:
        return lo
    return V


@nb.njit(cache=True)
def rhs_core(y, u, S, Sp, p, f, jac, frc, want_jac):
    """Evaluate ``f = dy/dt`` (and the banded Jacobian into ``jac`` if ``want_jac``)
    for surface height ``S`` [m] and slope ``Sp = dS/dtheta`` under the bit.

    ``u`` holds ``(V_CD, V_c, K_mr, C_mr, z0)`` (see ``U_*``); ``frc`` receives
    the bit forces (see :func:`drill_env.sim.bitrock.bit_forces`).  Returns the depth
    of cut [m] and the hook load [N].

    **Rigid bit** (``Absorber.rigid``, the 4-DOF rig without absorber): BHA and bit
    are one mass, ``(m_a + m_bit) a = (m_a + m_bit) g + F_ds - WOB`` with ``F_ds =
    C_ds (v_top - v_a) + k_ds (x_top - x_a)``, and ``v_a' = v_bit' = a``,
    ``x_a' = v_a``, ``x_bit' = v_bit``: started with ``v_bit = v_a`` (every state
    :mod:`drill_env.sim.simulator` builds), the bit follows the BHA, ``x_bit - x_a``
    stays at its initial value (0 from the hanging start, to rounding: ~1e-15 m
    after 150 s).  The string force acts at ``x_a``, the rock at ``x_bit``; ``K_mr``,
    ``C_mr`` and ``z0`` are ignored.  The Jacobian rows of ``v_a`` and ``v_bit``
    are the same row, the derivatives of ``a`` in the columns that both bands hold
    (``x_a, v_a, x_bit, v_bit``), so the stage solves give the BHA and the bit
    the same increments (to rounding) and the reduced tridiagonal solve keeps its
    pivots ``1 + gh^2 k/M + gh c/M > 0``.  Two small terms are left out of the
    Jacobian (not out of ``f``): the string's pull of the top mass on the lump
    (``k_ds / M = 14 1/s^2``, columns ``x_top, v_top``) and the profile slope
    ``n dWOB/dd Sp / M`` (column ``th``); ROS34PW2 is a W-method, so its order does
    not depend on them and they are far too slow (``sqrt(14) = 3.7 rad/s``) to
    matter for stability at the steps taken.
    """
    V_CD = u[0]
    V_c = u[1]
    K_mr = u[2]
    C_mr = u[3]
    I = y[I_DW]
    th_dw = y[TH_DW]
    w_dw = y[W_DW]
    x_top = y[X_TOP]
    v_top = y[V_TOP]
    x_a = y[X_A]
    v_a = y[V_A]
    x_bit = y[X_BIT]
    v_bit = y[V_BIT]
    th = y[TH]
    w = y[W]
    th_rt = y[TH_RT]
    w_rt = y[W_RT]
    I_m = y[I_RT]
    g = p[P_G]
    # drawworks and drill line
    RN = p[P_RDW] / p[P_NL]
    L = p[P_LO] + th_dw * RN
    if L < 0.05 * p[P_LO]:
        L = 0.05 * p[P_LO]
    Ks = p[P_ESA] / L
    stretch = x_top - th_dw * RN
    if stretch > 0.0:
        F_hook = Ks * stretch
        dF_dx = Ks
        dF_dth = -Ks * RN - stretch * Ks * RN / L
    else:
        F_hook = 0.0
        dF_dx = 0.0
        dF_dth = 0.0
    tb = fm.tanh(w_dw / p[P_WBR])
    Kn = p[P_KM] * p[P_NDW]
    # the drive's current limit (current_limit): its current loop takes over at I_max
    Lc = p[P_LC]
    V_app = current_limit(V_c, I, Kn * w_dw, p[P_RM], Lc, p[P_IMDW], p[P_TIDW])
    sat_dw = V_app != V_c
    f[I_DW] = (V_app - p[P_RM] * I - Kn * w_dw) / Lc
    f[TH_DW] = w_dw
    f[W_DW] = (F_hook * RN + Kn * I - p[P_TFR] * tb) / p[P_JDW]
    # axial chain
    m_top = p[P_MTOP]
    m_a = p[P_MA]
    m_bit = p[P_MBIT]
    k_ds = p[P_KDS]
    C_ds = p[P_CDS]
    F_ds = C_ds * (v_top - v_a) + k_ds * (x_top - x_a)
    F_mr = C_mr * (v_a - v_bit) + K_mr * (x_a - x_bit - u[U_Z0])
    n = p[P_N]
    d = n * (x_bit - S)
    bit_forces(d, v_bit, w, p, frc)
    f[X_TOP] = v_top
    f[V_TOP] = g - (F_hook + F_ds) / m_top
    f[X_A] = v_a
    f[V_A] = g + (F_ds - F_mr) / m_a
    f[X_BIT] = v_bit
    f[V_BIT] = g + (F_mr - frc[F_WOB]) / m_bit
    # (the rigid bit overrides the two rows: the absorber model's code path stays as
    # it was, measured ~4 % faster than branching around it)
    rigid = p[P_RIGID] != 0.0
    if rigid:
        # no absorber: BHA and bit are one mass, the constraint force replaces F_mr
        a_lump = g + (F_ds - frc[F_WOB]) / (m_a + m_bit)
        f[V_A] = a_lump
        f[V_BIT] = a_lump
    # torsion
    K = p[P_K]
    J = p[P_J]
    J_rt = p[P_JRT]
    Kmo = p[P_KMO] * p[P_NO]
    twist = th_rt - th
    f[TH] = w
    f[W] = (-p[P_CV] * w + K * twist - frc[F_TOB]) / J
    f[TH_RT] = w_rt
    f[W_RT] = (Kmo * I_m - K * twist - p[P_CRT] * w_rt) / J_rt
    Li = p[P_LI]
    V_app = current_limit(V_CD, I_m, Kmo * w_rt, p[P_RMO], Li, p[P_IMRT], p[P_TIRT])
    sat_rt = V_app != V_CD
    f[I_RT] = (V_app - p[P_RMO] * I_m - Kmo * w_rt) / Li
    if want_jac:
        for i in range(NX):
            for j in range(max(0, i - KL), min(NX, i + KU + 1)):
                jac[i, j] = 0.0
        Jdw = p[P_JDW]
        if sat_dw:  # I' = (+-I_max - I) / tau_i
            jac[I_DW, I_DW] = -1.0 / p[P_TIDW]
        else:
            jac[I_DW, I_DW] = -p[P_RM] / p[P_LC]
            jac[I_DW, W_DW] = -Kn / p[P_LC]
        jac[TH_DW, W_DW] = 1.0
        jac[W_DW, I_DW] = Kn / Jdw
        jac[W_DW, TH_DW] = dF_dth * RN / Jdw
        jac[W_DW, W_DW] = -p[P_TFR] * (1.0 - tb * tb) / p[P_WBR] / Jdw
        jac[W_DW, X_TOP] = dF_dx * RN / Jdw
        jac[X_TOP, V_TOP] = 1.0
        jac[V_TOP, TH_DW] = -dF_dth / m_top
        jac[V_TOP, X_TOP] = -(dF_dx + k_ds) / m_top
        jac[V_TOP, V_TOP] = -C_ds / m_top
        jac[V_TOP, X_A] = k_ds / m_top
        jac[V_TOP, V_A] = C_ds / m_top
        jac[X_A, V_A] = 1.0
        jac[V_A, X_TOP] = k_ds / m_a
        jac[V_A, V_TOP] = C_ds / m_a
        jac[V_A, X_A] = -(k_ds + K_mr) / m_a
        jac[V_A, V_A] = -(C_ds + C_mr) / m_a
        jac[V_A, X_BIT] = K_mr / m_a
        jac[V_A, V_BIT] = C_mr / m_a
        jac[X_BIT, V_BIT] = 1.0
        dW_dd = frc[F_DWOB_DD]
        dT_dd = frc[F_DTOB_DD]
        jac[V_BIT, X_A] = K_mr / m_bit
        jac[V_BIT, V_A] = C_mr / m_bit
        jac[V_BIT, X_BIT] = -(K_mr + dW_dd * n) / m_bit
        jac[V_BIT, V_BIT] = -(C_mr + frc[F_DWOB_DV]) / m_bit
        jac[V_BIT, TH] = dW_dd * n * Sp / m_bit
        if rigid:
            _lump_rows(jac, k_ds, C_ds, dW_dd * n, frc[F_DWOB_DV], m_a + m_bit)
        jac[TH, W] = 1.0
        jac[W, X_BIT] = -dT_dd * n / J
        jac[W, V_BIT] = -frc[F_DTOB_DV] / J
        jac[W, TH] = (-K + dT_dd * n * Sp) / J
        jac[W, W] = (-p[P_CV] - frc[F_DTOB_DW]) / J
        jac[W, TH_RT] = K / J
        jac[TH_RT, W_RT] = 1.0
        jac[W_RT, TH] = K / J_rt
        jac[W_RT, TH_RT] = -K / J_rt
        jac[W_RT, W_RT] = -p[P_CRT] / J_rt
        jac[W_RT, I_RT] = Kmo / J_rt
        if sat_rt:
            jac[I_RT, I_RT] = -1.0 / p[P_TIRT]
        else:
            jac[I_RT, W_RT] = -Kmo / p[P_LI]
            jac[I_RT, I_RT] = -p[P_RMO] / p[P_LI]
    return d, F_hook


def rhs_py(y, u, S, Sp, p, want_jac=False):
    """Python convenience wrapper of :func:`rhs_core`: ``(f, jac, frc)`` as new arrays
    (``jac`` a dense ``(NX, NX)`` array, zero outside the band)."""
    f = np.empty(NX)
    jac = np.zeros((NX, NX))
    frc = np.empty(NF)
    rhs_core(np.asarray(y, dtype=np.float64), np.asarray(u, dtype=np.float64), float(S),
             float(Sp), p, f, jac, frc, bool(want_jac))
    return f, jac, frc


# The six position-like states obey x' = v exactly, so the stage equations
# (I - gamma h J) k = r give k_x = r_x + gamma h k_v: eliminating them leaves a
# tridiagonal system in the chain I - w_dw - v_top - v_a - v_bit - w - w_rt - I_m.
RED = np.array([I_DW, W_DW, V_TOP, V_A, V_BIT, W, W_RT, I_RT])  # reduced unknowns
NRED = 8
POS = np.array([TH_DW, X_TOP, X_A, X_BIT, TH, TH_RT])  # position states, velocity = index + 1
IS_POS = np.zeros(NX, dtype=np.bool_)
IS_POS[POS] = True
RED_OF = np.full(NX, -1)
RED_OF[RED] = np.arange(NRED)


# The reduced chain's rows (``RED``): velocity row ``r`` couples to the unknowns
# before and after it through the band ``r - KL .. r + KU``; a position column ``c``
# stands for its velocity ``c + 1`` (times ``gh``).  For the middle rows (``a = 2..5``,
# ``r = 2a``: v_top, v_a, v_bit, w) the columns are ``r-3, r-2 | r-1, r | r+1, r+2``
# (position, velocity of the unknown before | of this one | of the next one); the
# first two and the last two rows are written out.  The sums run over the band in
# ascending column order (so the bits do not depend on which entries are zero).
assert tuple(RED) == (0, 2, 4, 6, 8, 10, 12, 13) and (KL, KU) == (3, 2) and NX == 14


@nb.njit(cache=True)
def tri_factor(m, gh, lo, dg, up):
    """Factor the reduced tridiagonal form of ``m = I - gh J`` (banded, see KL/KU).

    Writes the Thomas multipliers into ``lo``, the reciprocal pivots into ``dg``
    and the super-diagonal into ``up``.  Returns False on a vanishing pivot (no
    pivoting: the matrix has the mechanical ``M + gh C + gh^2 K`` pattern)."""
    # I (row 0): I | th_dw, w_dw
    lo[0] = 0.0
    dg[0] = m[0, 0]
    up[0] = m[0, 1] * gh + m[0, 2]
    # w_dw (row 2): I | th_dw, w_dw | x_top, v_top
    lo[1] = m[2, 0]
    dg[1] = m[2, 1] * gh + m[2, 2]
    up[1] = m[2, 3] * gh + m[2, 4]
    for a in range(2, 6):
        r = 2 * a
        lo[a] = m[r, r - 3] * gh + m[r, r - 2]
        dg[a] = m[r, r - 1] * gh + m[r, r]
        up[a] = m[r, r + 1] * gh + m[r, r + 2]
    # w_rt (row 12): th, w | th_rt, w_rt | I_m
    lo[6] = m[12, 9] * gh + m[12, 10]
    dg[6] = m[12, 11] * gh + m[12, 12]
    up[6] = m[12, 13]
    # I_m (row 13): th_rt, w_rt | I_m (its band also holds column w, two unknowns back:
    # zero, as the motor current does not see the bit, and outside the tridiagonal form)
    lo[7] = m[13, 11] * gh + m[13, 12]
    dg[7] = m[13, 13]
    up[7] = 0.0
    for a in range(NRED):
        if a > 0:
            lo[a] *= dg[a - 1]
            dg[a] -= lo[a] * up[a - 1]
        if not abs(dg[a]) > 1e-300:
            return False
        dg[a] = 1.0 / dg[a]
    return True


@nb.njit(cache=True, inline="always")
def tri_solve(m, gh, lo, dg, up, b, z):
    """Solve ``m k = b`` in place in ``b`` with the factors of :func:`tri_factor`
    (``z`` is work space of length ``NRED``): the position columns of each reduced row
    move to the right-hand side, the chain is solved, the positions follow from
    ``k_x = b_x + gh k_v``."""
    z[0] = b[0] - m[0, 1] * b[1]
    z[1] = b[2] - m[2, 1] * b[1] - m[2, 3] * b[3]
    for a in range(2, 6):
        r = 2 * a
        z[a] = b[r] - m[r, r - 3] * b[r - 3] - m[r, r - 1] * b[r - 1] - m[r, r + 1] * b[r + 1]
    z[6] = b[12] - m[12, 9] * b[9] - m[12, 11] * b[11]
    z[7] = b[13] - m[13, 11] * b[11]
    for a in range(1, NRED):
        z[a] -= lo[a] * z[a - 1]
    z[NRED - 1] *= dg[NRED - 1]
    for a in range(NRED - 2, -1, -1):
        z[a] = (z[a] - up[a] * z[a + 1]) * dg[a]
    b[0] = z[0]
    for a in range(1, 7):
        b[2 * a] = z[a]
    b[13] = z[7]
    for c in range(1, 12, 2):  # the position states th_dw, x_top, x_a, x_bit, th, th_rt
        b[c] += gh * b[c + 1]


@nb.njit(cache=True)
def apply_inputs(drive, y, v_cd, v_c, k_mr, c_mr):
    """Hold new inputs in ``drive`` (ends the start-up ramp).

    A change of ``K_mr`` never raises the energy stored in the absorber spring (a
    semi-active device cannot inject energy): *stiffening* keeps the spring force
    (the anchor ``z0`` moves; the new stiffness acts on further deformation, stored
    energy ``F^2 / 2K`` drops), *softening* keeps the elastic deflection
    ``x_a - x_bit - z0`` (the force drops with ``K`` as for an elastomer whose modulus
    falls at fixed strain; stored energy ``K e^2 / 2`` drops).  Force-continuous
    softening would let a switching policy pump energy into the bit (load stiff,
    soften, unload soft: the spring returns ``F^2 / 2K_soft`` after absorbing
    ``F^2 / 2K_stiff``); random absorber actions did exactly that (measured).
    """
    k_old = drive[U_KMR]
    if k_mr > k_old:
        defl = y[X_A] - y[X_BIT]
        drive[U_Z0] = defl - k_old * (defl - drive[U_Z0]) / k_mr
    drive[U_VCD] = v_cd
    drive[U_VC] = v_c
    drive[U_KMR] = k_mr
    drive[U_CMR] = c_mr
    drive[U_RAMP_ON] = 0.0


@nb.njit(cache=True)
def drawworks_voltage(drive, t):
    """Drawworks voltage at time ``t``: held, or the paper's ``tanh`` ramp from the
    holding voltage ``V_hold`` to ``V_c``."""
    if drive[U_RAMP_ON] > 0.0:
        s = t - drive[U_RAMP_T0]
        if s <= 0.0:
            return drive[U_VHOLD]
        return drive[U_VHOLD] + (drive[U_VC] - drive[U_VHOLD]) * fm.tanh(drive[U_RAMP_B] * s)
    return drive[U_VC]


@nb.njit(cache=True)
def drawworks_voltage_rate(drive, t):
    """Time derivative [V/s] of :func:`drawworks_voltage` (the only explicit time
    dependence of the right-hand side)."""
    if drive[U_RAMP_ON] > 0.0:
        s = t - drive[U_RAMP_T0]
        if s <= 0.0:
            return 0.0
        c = fm.cosh(drive[U_RAMP_B] * s)
        return (drive[U_VC] - drive[U_VHOLD]) * drive[U_RAMP_B] / (c * c)
    return 0.0


@nb.njit(cache=True, inline="always")
def _integrand_of(w, v_a, v_bit, wob, tob, phase, wd, vd, out):
    """The integrands of the step integrals (``ACC_NAMES[:7]``) at one instant."""
    ew = 1.0 - w / wd
    ea = 1.0 - v_a / vd
    eb = 1.0 - v_bit / vd
    out[0] = ew * ew
    out[1] = ea * ea
    out[2] = eb * eb
    out[3] = tob * w
    out[4] = wob * v_bit
    out[5] = 1.0 if w < STICK_THRESHOLD * wd else 0.0
    out[6] = 1.0 if phase == 0.0 else 0.0


@nb.njit(cache=True)
def _integrand(y, frc, wd, vd, out):
    _integrand_of(y[W], y[V_A], y[V_BIT], frc[F_WOB], frc[F_TOB], frc[F_PHASE], wd, vd, out)




@nb.njit(cache=True)
def observe_core(y, u, S, Sp, p, row, t):
    """Fill one record row (see ``OBS_NAMES``) for state ``y`` at time ``t`` with the
    surface height ``S`` and slope ``Sp`` under the bit."""
    f = np.empty(NX)
    jac = np.empty((1, 1))
    frc = np.empty(NF)
    d, hook = rhs_core(y, u, S, Sp, p, f, jac, frc, False)
    row[O_T] = t
    row[O_W] = y[W]
    row[O_WRT] = y[W_RT]
    row[O_VBIT] = y[V_BIT]
    row[O_VA] = y[V_A]
    row[O_VTOP] = y[V_TOP]
    row[O_WOB] = frc[F_WOB]
    row[O_TOB] = frc[F_TOB]
    row[O_DOC] = d
    row[O_HOOK] = hook
    row[O_STQ] = p[P_K] * (y[TH_RT] - y[TH])
    row[O_MTQ] = p[P_KMO] * p[P_NO] * y[I_RT]
    row[O_PHASE] = frc[F_PHASE]
    row[O_XBIT] = y[X_BIT]
    row[O_XA] = y[X_A]
    row[O_XTOP] = y[X_TOP]
    row[O_WDW] = y[W_DW]
    row[O_I] = y[I_DW]
    row[O_IM] = y[I_RT]
    row[O_KMR] = u[2]
    row[O_CMR] = u[3]
    row[O_VCD] = u[0]
    row[O_VC] = u[1]
    row[O_TH] = y[TH]



@nb.njit(cache=True)
def observe(y, u, prof, period, p, row, t):
    """:func:`observe_core` with the surface read from the cell profile."""
    S, Sp = read_surface(prof, y[TH], period)
    observe_core(y, u, S, Sp, p, row, t)


@nb.njit(cache=True, inline="always")
def _check(y):
    for i in range(NX):
        if not math.isfinite(y[i]):
            return NONFINITE
    if abs(y[W]) > W_LIMIT or abs(y[W_RT]) > W_LIMIT:
        return BOUNDS
    if abs(y[V_BIT]) > V_LIMIT or abs(y[V_A]) > V_LIMIT or abs(y[V_TOP]) > V_LIMIT:
        return BOUNDS
    return OK


# -- the Rosenbrock-W step, in pieces shared with drill_env.models.kernel ----------------
# The error norm, the step verdict and the step-size controller are written once, here,
# and inlined by numba into both integrators (same floating-point operations, measured
# speed unchanged).  The stage combinations and the step bookkeeping stay written out in
# advance() below: inlining those too cost the main model 3-6 % (measured); the kernel
# has its n-state versions (drill_env.models.kernel).
RW_ACCEPT, RW_REJECT, RW_FAIL = 0, 1, 2  # verdicts of rw_judge
#: smallest step [s] of the variants' kernel (drill_env.models.kernel; this model's is
#: H_FLOOR_RIG): below it a step is accepted whatever the estimate
H_FLOOR = 1e-6


@nb.njit(cache=True, inline="always")
def rw_solution(y, us, yn, tol, scale, rel, n):
    """The third-order solution into ``yn`` and the RMS of the embedded error estimate
    measured against ``tol (scale + rel |y|)``."""
    err = 0.0
    for i in range(n):
        acc_y = y[i]
        acc_e = 0.0
        for j in range(NSTAGE):
            acc_y += TAB_M[j] * us[j, i]
            acc_e += TAB_E[j] * us[j, i]
        yn[i] = acc_y
        sc = tol * (scale[i] + rel[i] * abs(y[i]))
        e = acc_e / sc
        err += e * e
    return math.sqrt(err / n)


@nb.njit(cache=True, inline="always")
def rw_judge(finite, err, h, hh, hstate, floor=H_FLOOR):
    """Verdict on a tried step: ``(RW_ACCEPT, h)``; ``(RW_REJECT, h_new)`` with the shrunk
    step (``hstate[2]`` counts it); ``(RW_FAIL, h)`` when a non-finite step cannot shrink.

    At the floor -- the controller's step (before landing on a sample time) or the step
    taken (a short remainder) cannot shrink any further -- a finite step is accepted
    however large its estimate (forced, counted in ``hstate[3]``)."""
    if finite and not err > 1.0:
        return RW_ACCEPT, h
    at_floor = min(h, hh) <= floor * (1.0 + 1e-9)
    if finite and at_floor:
        hstate[3] += 1.0
        return RW_ACCEPT, h
    if at_floor:
        return RW_FAIL, h
    fac = 0.25 if not finite else max(0.2, 0.9 * fm.powr(err, -ERR_EXP))
    hstate[2] += 1.0
    return RW_REJECT, max(hh * fac, floor)


@nb.njit(cache=True, inline="always")
def rw_valid(status, err, th_new, th_old, period):
    """Whether a tried step is usable: state check ``status`` OK, a finite estimate, the
    bit turned by at most a quarter blade spacing."""
    return status == OK and math.isfinite(err) and not abs(th_new - th_old) > 0.25 * period


@nb.njit(cache=True, inline="always")
def rw_fail_status(status, err):
    """Status of a step that failed at the floor: the state check's, else ``SWEEP`` (a
    finite estimate: the bit turned too far) or ``NONFINITE``."""
    if status == OK:
        return SWEEP if math.isfinite(err) else NONFINITE
    return status


@nb.njit(cache=True, inline="always")
def rw_next_step(hh, h, err, rejected, clipped, h_max, hstate, floor=H_FLOOR):
    """The controller's next step after an accepted step ``hh`` (``hstate[1]`` counts it):
    growth by ``0.9 err^(-1/3)`` up to :data:`FAC_MAX`, none right after a rejection, no
    shrinking for a step shortened to land on a sample time, never above ``h_max``."""
    hstate[1] += 1.0
    fac = FAC_MAX if err < 1e-10 else min(FAC_MAX, 0.9 * fm.powr(err, -ERR_EXP))
    if rejected:
        fac = min(fac, 1.0)
    hnew = max(hh * fac, floor)
    if clipped and hnew < h:
        hnew = h
    return min(hnew, h_max)


@nb.njit(cache=True, inline="always")
def acc_trapezoid(acc, g0, g1, h, k):
    """Add the trapezoid ``h (g0 + g1) / 2`` of the first ``k`` integrands to ``acc``."""
    for i in range(k):
        acc[i] += 0.5 * h * (g0[i] + g1[i])


@nb.njit(cache=True, inline="always")
def acc_extrema(acc, w, wob, tob):
    """Time and the running extrema of the bit speed, WOB and TOB (``ACC_NAMES``)."""
    if w > acc[A_WMAX]:
        acc[A_WMAX] = w
    if w < acc[A_WMIN]:
        acc[A_WMIN] = w
    if wob > acc[A_WOBMAX]:
        acc[A_WOBMAX] = wob
    if tob > acc[A_TOBMAX]:
        acc[A_TOBMAX] = tob


@nb.njit(cache=True)
def _accumulate(acc, g0, g1, h, y, frc):
    acc_trapezoid(acc, g0, g1, h, 7)
    acc[A_TIME] += h
    acc_extrema(acc, y[W], frc[F_WOB], frc[F_TOB])


@nb.njit(cache=True, inline="always")
def _seg_extrema(seg, w, wob, tob):
    if w > seg[0]:
        seg[0] = w
    if w < seg[1]:
        seg[1] = w
    if wob > seg[2]:
        seg[2] = wob
    if tob > seg[3]:
        seg[3] = tob


@nb.njit(cache=True)
def _hermite(y0, f0, y1, f1, h, s, m, gh, rigid, out):
    """The cubic Hermite interpolant of a step of length ``h`` at fraction ``s``; a
    component that is stiff over the step (``h |J_ii| > 1``, read from the step's
    matrix ``m = I - gh J``: the bit held in a friction band, where its speed is a
    fast function of the forces) is interpolated linearly, as its derivative says
    nothing of its path between the step's ends."""
    s2 = s * s
    s3 = s2 * s
    h00 = 2.0 * s3 - 3.0 * s2 + 1.0
    h10 = (s3 - 2.0 * s2 + s) * h
    h01 = 3.0 * s2 - 2.0 * s3
    h11 = (s3 - s2) * h
    stiff = gh / h  # = gamma: |1 - m_ii| = gh |J_ii| > gamma  <=>  h |J_ii| > 1
    # the rigid bit (one lump, the rows of v_a and v_bit alike): both as the stiffer
    lump = rigid and (abs(1.0 - m[V_A, V_A]) > stiff or abs(1.0 - m[V_BIT, V_BIT]) > stiff)
    for i in range(NX):
        if abs(1.0 - m[i, i]) > stiff or (lump and (i == V_A or i == V_BIT)):
            out[i] = (1.0 - s) * y0[i] + s * y1[i]
        else:
            out[i] = h00 * y0[i] + h10 * f0[i] + h01 * y1[i] + h11 * f1[i]


@nb.njit(cache=True)
def _sample_acc(row, acc, g0, gs, ds, seg, wd, vd):
    """The step-integral columns of a sample row (see :func:`advance`): ``acc`` (through
    the step's start) plus the trapezoid over the ``ds`` [s] from the step's start to
    the sample, and the extremes of the step ends since the previous sample, which
    restart here."""
    _integrand_of(row[O_W], row[O_VA], row[O_VBIT], row[O_WOB], row[O_TOB], row[O_PHASE],
                  wd, vd, gs)
    for i in range(7):
        row[NOBS + i] = acc[i] + 0.5 * ds * (g0[i] + gs[i])
    row[NOBS + A_TIME] = acc[A_TIME] + ds
    # extremes of the step ends only (not of the samples), so they do not depend on
    # the sampling; a step's end counts in the segment of the next sample after it
    row[NOBS + A_WMAX] = seg[0]
    row[NOBS + A_WMIN] = seg[1]
    row[NOBS + A_WOBMAX] = seg[2]
    row[NOBS + A_TOBMAX] = seg[3]
    seg[0] = seg[2] = seg[3] = -np.inf
    seg[1] = np.inf


# error-norm scales: tolerance * typical magnitude of each state [SI]
ERR_SCALE = np.array([100.0, 1e-2, 1e-1, 1e-3, 7e-3, 1e-3, 7e-3, 1e-3, 7e-3,
                      1.0, 12.0, 1.0, 12.0, 100.0])
# components whose scale also grows with |y| (currents and speeds, not positions/angles)
ERR_REL = np.array([1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 1.0])
DEFAULT_TOL = 1e-5
#: smallest step [s] of this model's kernel.  Where the bit crosses the wear-flat band
#: of the smoothed law (``f(v_bit)``, 20^4 s/m: the force changes by the full contact
#: force within ~0.1 us) the step must shrink to the crossing; a floor of 1e-6 s
#: accepted such steps unresolved (thousands per 150 s, each off by ~1e-5 m/s in
#: ``v_bit``); at 1e-10 s none is forced on the validation set (scripts/convergence.py)
H_FLOOR_RIG = 1e-10
#: resolution frequency [Hz]: every mode of the bit on the absorber and the rock below
#: it is resolved with at least ``2 pi / RES_THETA`` steps per period (the step bound
#: ``h <= RES_THETA / omega``, ``omega^2 = (K_mr + n dWOB/dd) / m_bit`` from the
#: Jacobian at the step's start): 70-210 Hz for K_mr <= 1 %, the 80-105 Hz bounce and
#: chatter of a soft absorber included, 400-430 Hz at 10 %.  The 1.3 kHz mode of the
#: 100 % absorber is left to the error control and damped by the L-stable method (its
#: metrics converge but for the stick fraction at C_mr <= 10 %: scripts/convergence.py).
RES_HZ = 500.0
#: steps per radian of the resolved modes' period: at 0.2 the method's numerical
#: damping ratio is 2e-4 and its frequency error 2e-5 (the 0.4 %/50 % chatter grows
#: at a damping ratio of -2.7e-3)
RES_THETA = 0.2
RES_W2 = (2.0 * math.pi * RES_HZ) ** 2
# controller state: next step, accepted, rejected, forced (accepted at the floor), steps
# shortened by the resolution bound
NHST = 5
H_RESCAP = 4


@nb.njit(cache=True)
def advance(y, prof, meta, t, t_end, h_max, tol, hstate, drive, p, wd, vd, sample_dt,
            t_origin, rec, acc, t_pause=math.inf):
    """Integrate from ``t`` to ``t_end`` [s] in place with adaptive ROS34PW2 steps.

    The step is chosen by the embedded error estimate (the difference of the
    third- and second-order solutions) measured against ``tol * ERR_SCALE``
    (relative for currents and speeds), never above ``h_max`` [s]; the last step ends
    exactly at ``t_end``.  **Samples do not touch the trajectory**: at each sample time
    ``t_origin + k sample_dt`` (when ``sample_dt > 0``) inside an accepted step, a row
    of ``rec`` is written from the step's cubic Hermite interpolant (the state and
    its derivative at both ends; third order, as the method), the surface read as the
    blade found it.  When ``rec`` has ``NOBS + NACC`` columns, the extra ones hold the
    integrals of :data:`ACC_NAMES` from the call's start to the sample (the step
    trapezoids, the last one cut at the sample) and the extremes over the steps since
    the previous sample, so that window metrics come from the step integrals
    (:func:`drill_env.sim.simulator.summarize`).  The call returns early, after the first
    accepted step that reaches ``t_pause`` (the step is not shortened to it), so a
    long integration in chunks takes the same steps as one call.  ``hstate[0]`` carries the controller's
    step between calls (0: start at ``h_max``); ``hstate[1]`` counts accepted,
    ``hstate[2]`` rejected and ``hstate[3]`` forced steps (a step of ``H_FLOOR_RIG``
    accepted although its estimate is above tolerance; none on the validation set),
    ``hstate[4]`` the steps the resolution bound shortened: a step never exceeds
    ``RES_THETA / omega`` for the bit's mode on the absorber and the rock when that
    mode is below ``RES_HZ``, as the embedded estimate of an L-stable method does not
    see the self-excited chatter it damps.  ``y``, ``prof``/``meta`` and ``acc`` are updated
    in place.  Returns ``(status, t, rows_written)``; on a non-zero status ``y``
    holds the last good state.
    """
    period = 2.0 * math.pi / p[P_N]
    f1 = np.empty(NX)
    rs = np.empty(NX)
    us = np.empty((NSTAGE, NX))
    y2 = np.empty(NX)
    yn = np.empty(NX)
    m = np.zeros((NX, NX))
    jraw = np.zeros((NX, NX))
    frc = np.empty(NF)
    frc2 = np.empty(NF)
    u1 = np.empty(NUH)
    u2 = np.empty(NUH)
    g0 = np.empty(7)
    g1 = np.empty(7)
    lo = np.empty(NRED)
    dg = np.empty(NRED)
    up = np.empty(NRED)
    z = np.empty(NRED)
    cj = np.empty(NSTAGE)
    for k in range(NUH):
        u1[k] = drive[k]
        u2[k] = drive[k]
    h = hstate[0]
    if not (h > 0.0) or h > h_max:
        h = h_max
    n_sample = 0
    t_sample = t_end + 1.0
    if sample_dt > 0.0:
        n_sample = int(math.floor((t - t_origin) / sample_dt + 1e-6)) + 1
        t_sample = t_origin + n_sample * sample_dt
    want_cum = rec.shape[1] >= NOBS + NACC
    fn = np.empty(NX)
    ys = np.empty(NX)
    gs = np.empty(7)
    seg = np.empty(4)  # extremes since the last sample: w max, w min, WOB max, TOB max
    seg[0] = seg[2] = seg[3] = -np.inf
    seg[1] = np.inf
    nrow = 0
    status = OK
    have_prev = False
    rejected = False
    h_acc = 0.0
    eps_t = 1e-12 * max(1.0, abs(t_end))
    while t_end - t > eps_t:
        u1[1] = drawworks_voltage(drive, t)
        if not rejected:
            # (a retry from the same state reuses f, the bit forces and the Jacobian
            # jraw: only the step changes)
            S, Sp = read_surface(prof, y[TH], period)
            rhs_core(y, u1, S, Sp, p, f1, jraw, frc, True)
        # resolution bound: the bit's mode on the absorber and the rock (RES_HZ)
        w2 = -jraw[V_BIT, X_BIT]
        if w2 > 0.0 and w2 < RES_W2:
            hcap = RES_THETA / math.sqrt(w2)
            if h > hcap:
                h = hcap
                hstate[H_RESCAP] += 1.0
        target = t_end
        hh = min(h, target - t)
        clipped = hh < h
        if target - t - hh < eps_t:
            hh = target - t
        u2[1] = drawworks_voltage(drive, t + hh)
        if not have_prev:
            _integrand(y, frc, wd, vd, g1)
            if h_acc > 0.0:
                _accumulate(acc, g0, g1, h_acc, y, frc)
                _seg_extrema(seg, y[W], frc[F_WOB], frc[F_TOB])
            for k in range(7):
                g0[k] = g1[k]
            have_prev = True
        gh = GAMMA * hh
        # m = I - gh J (the whole array: off the band both are zero, and never read)
        for i in range(NX):
            for j in range(NX):
                m[i, j] = -gh * jraw[i, j]
            m[i, i] += 1.0
        if not tri_factor(m, gh, lo, dg, up):
            status = PIVOT
            break
        ft = drawworks_voltage_rate(drive, t) / p[P_LC]  # df/dt (drawworks current only)
        for st in range(NSTAGE):
            if st == 0:
                for i in range(NX):
                    rs[i] = f1[i]
            else:
                for i in range(NX):
                    acc_y = y[i]
                    for j in range(st):
                        acc_y += TAB_A[st, j] * us[j, i]
                    y2[i] = acc_y
                u2[1] = drawworks_voltage(drive, t + TAB_CT[st] * hh)
                S2, Sp2 = read_surface(prof, y2[TH], period)
                rhs_core(y2, u2, S2, Sp2, p, rs, m, frc2, False)
            for j in range(st):
                cj[j] = TAB_C[st, j] / hh
            for i in range(NX):
                acc_r = rs[i]
                for j in range(st):
                    acc_r += cj[j] * us[j, i]
                us[st, i] = gh * acc_r
            us[st, I_DW] += gh * TAB_GT[st] * hh * ft
            tri_solve(m, gh, lo, dg, up, us[st], z)
        err = rw_solution(y, us, yn, tol, ERR_SCALE, ERR_REL, NX)
        ok = rw_valid(_check(yn), err, yn[TH], y[TH], period)
        verdict, h = rw_judge(ok, err, h, hh, hstate, H_FLOOR_RIG)
        if verdict == RW_REJECT:
            rejected = True
            continue
        if verdict == RW_FAIL:
            status = rw_fail_status(_check(yn), err)
            break
        t_new = t + hh
        if target - t_new < eps_t:
            t_new = target
        if sample_dt > 0.0 and t_sample <= t_new + eps_t:
            # the derivative at the step's end, the surface as the blade finds it
            u2[1] = drawworks_voltage(drive, t_new)
            S2, Sp2 = read_surface(prof, yn[TH], period)
            rhs_core(yn, u2, S2, Sp2, p, fn, m, frc2, False)
            while t_sample <= t_new + eps_t:
                if nrow < rec.shape[0]:
                    s = (t_sample - t) / hh
                    if s > 1.0:
                        s = 1.0
                    _hermite(y, f1, yn, fn, hh, s, m, gh, p[P_RIGID] != 0.0, ys)
                    u2[1] = drawworks_voltage(drive, t_sample)
                    row = rec[nrow]
                    observe(ys, u2, prof, period, p, row, t_sample)
                    if want_cum:
                        _sample_acc(row, acc, g0, gs, s * hh, seg, wd, vd)
                    nrow += 1
                n_sample += 1
                t_sample = t_origin + n_sample * sample_dt
        if not sweep(prof, meta, y[TH], y[X_BIT], yn[TH], yn[X_BIT], period):
            status = SWEEP
            break
        for i in range(NX):
            y[i] = yn[i]
        t = t_new
        h_acc = hh
        have_prev = False
        h = rw_next_step(hh, h, err, rejected, clipped, h_max, hstate, H_FLOOR_RIG)
        rejected = False
        if t >= t_pause:
            break
    if status == OK and h_acc > 0.0:
        # close the last trapezoid interval at the final state
        u1[1] = drawworks_voltage(drive, t)
        S, Sp = read_surface(prof, y[TH], period)
        rhs_core(y, u1, S, Sp, p, f1, m, frc, False)
        _integrand(y, frc, wd, vd, g1)
        _accumulate(acc, g0, g1, h_acc, y, frc)
    hstate[0] = h
    return status, t, nrow


@nb.njit(cache=True)
def _advance_row(i, Y, PROF, META, T, t_end, h_max, tol, HST, DRIVE, P, WD, VD, ACC, STATUS,
                 OBS):
    if STATUS[i] != OK:
        return
    rec = np.empty((1, NOBS))
    status, t, _ = advance(Y[i], PROF[i], META[i], T[i], t_end[i], h_max, tol, HST[i],
                           DRIVE[i], P[i], WD[i], VD[i], 0.0, 0.0, rec, ACC[i], math.inf)
    T[i] = t
    STATUS[i] = status
    u = np.empty(NUH)
    for k in range(NUH):
        u[k] = DRIVE[i, k]
    u[1] = drawworks_voltage(DRIVE[i], t)
    observe(Y[i], u, PROF[i], 2.0 * math.pi / P[i, P_N], P[i], OBS[i], t)


@nb.njit(cache=True)
def advance_batch(Y, PROF, META, T, t_end, h_max, tol, HST, DRIVE, P, WD, VD, ACC, STATUS,
                  OBS):
    """:func:`advance` for a batch of independent rigs (row ``i`` of every array),
    each to its own ``t_end[i]``, without sample records; writes each rig's final
    observables into ``OBS[i]`` and its status into ``STATUS[i]``.  Rigs whose
    status is non-zero on entry are skipped.  Each rig runs exactly the scalar
    code path, so a batch reproduces scalar runs bit for bit."""
    for i in range(Y.shape[0]):
        _advance_row(i, Y, PROF, META, T, t_end, h_max, tol, HST, DRIVE, P, WD, VD, ACC,
                     STATUS, OBS)


@nb.njit(cache=True, parallel=True)
def advance_batch_parallel(Y, PROF, META, T, t_end, h_max, tol, HST, DRIVE, P, WD, VD, ACC,
                           STATUS, OBS):
    """:func:`advance_batch` with the rigs spread over numba's threads (rows are
    independent, so the results are the same bit for bit)."""
    for i in nb.prange(Y.shape[0]):
        _advance_row(i, Y, PROF, META, T, t_end, h_max, tol, HST, DRIVE, P, WD, VD, ACC,
                     STATUS, OBS)
