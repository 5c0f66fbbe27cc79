"""The main rig's control step in one compiled call, and the row arithmetic it is made of.

A control step of :class:`~drill_env.task.rig.DrillCore` is, for every active row: the
action to normalised inputs ``z`` (clip, the ``action_zero`` map, the optional actuator
lag and rate limit), ``z`` to the physical inputs ``U``, the inputs held in the drive,
one control period of the integrator, the reward from the kernel's accumulators, the
termination test and the observation.  Done by numpy on a 1-row batch, the Python and
numpy overhead around the integrator was half of a held-smooth step.  :func:`step_rows`
does it all in one call (:func:`step_rows_parallel` spreads the rows over numba's
threads), with the episode's bookkeeping (steps, the termination charge), the sensing
layer's step count and the flat ``info`` numbers (:func:`info_flat_row`); the ``field``
sensing preset then replaces the observation.

Each idea is written once, here, as a function of one row: :func:`from_z_row` (and its
inverse :func:`to_z_row`), :func:`command_row`, :func:`lag_row`, :func:`apply_row`, :func:`obs_row`,
:func:`reward_row`, :func:`terminated_row`, :func:`info_row`, :func:`piecewise_row` (and its inverse
:func:`piecewise_inverse_row`; :func:`to_action_rows` composes the inverse map).  The core's parts
(:class:`~drill_env.task.rig.ActionMap`, :class:`~drill_env.task.rig.Observer`,
:class:`~drill_env.task.rig.SmoothnessReward`, :class:`~drill_env.task.rig.Termination`,
:func:`~drill_env.task.rig.piecewise_action`) call the same functions through the batch
loops below, so the fused step and the parts' own methods are one arithmetic:
plain IEEE operations in a fixed order (no ``fastmath``, so no fused multiply-add), the
logarithms and powers those of :mod:`drill_env._support.fixedmath`.  A row's numbers therefore
do not depend on the batch size, the thread count, or which path computed them.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..sim import dynamics as dyn
from .._support import fixedmath as fm

__all__ = ["piecewise_row", "piecewise_flat", "from_z_row", "from_z_rows", "to_z_row",
           "to_z_rows", "piecewise_inverse_row", "piecewise_inverse_flat", "to_action_rows",
           "command_row",
           "command_rows", "lag_row", "apply_row", "apply_rows", "obs_row", "obs_rows",
           "reward_row", "reward_rows", "terminated_row", "terminated_rows", "info_row",
           "info_rows", "info_flat_row", "all_finite", "step_rows", "step_rows_parallel", "N_OBS_RAW",
           "N_INFO", "OBS_COLS"]

#: raw columns of ``RigBatch.OBS`` feeding the observation entries 0..13 (in the order
#: of :data:`drill_env.task.rig.OBS_SPEC`); entry 5 is then the block's lead over the
#: nominal feed, 14/15 the log10 of K_mr/C_mr, 16/17 the set-points
OBS_COLS = (dyn.O_WRT, dyn.O_STQ, dyn.O_IM, dyn.O_HOOK, dyn.O_WDW, dyn.O_XTOP, dyn.O_W,
            dyn.O_VBIT, dyn.O_VA, dyn.O_WOB, dyn.O_TOB, dyn.O_DOC, dyn.O_VCD, dyn.O_VC)
N_OBS_RAW = 18  #: raw signals of the observation (len(OBS_SPEC))


# -- actions -------------------------------------------------------------------------
@nb.njit(cache=True)
def from_z_row(z, v_cd_nom, v_c_nom, k_max, c_max, k_dec, c_dec, out):
    """Normalised inputs ``z (4,)`` of one row to ``(V_CD, V_c, K_mr, C_mr)`` in ``out``
    (the map of :class:`~drill_env.task.rig.ActionMap`)."""
    z0 = z[0]
    out[0] = v_cd_nom * (1.0 + (z0 if z0 < 0.0 else 0.5 * z0))
    out[1] = v_c_nom * (1.0 + z[1])
    out[2] = k_max * fm.exp10(0.5 * k_dec * (z[2] - 1.0))
    out[3] = c_max * fm.exp10(0.5 * c_dec * (z[3] - 1.0))


@nb.njit(cache=True)
def to_z_row(U, v_cd_nom, v_c_nom, k_max, c_max, k_dec, c_dec, out):
    """The inverse of :func:`from_z_row`: physical inputs ``U (4,)`` of one row to their
    normalised ``z`` in ``out``."""
    r = U[0] / v_cd_nom - 1.0
    out[0] = r if r < 0.0 else 2.0 * r
    out[1] = U[1] / v_c_nom - 1.0
    out[2] = 1.0 + 2.0 * fm.log10(U[2] / k_max) / k_dec
    out[3] = 1.0 + 2.0 * fm.log10(U[3] / c_max) / c_dec


@nb.njit(cache=True)
def to_z_rows(U, v_cd_nom, v_c_nom, k_max, c_max, k_dec, c_dec, out):
    """:func:`to_z_row` for every row of ``U (N, 4)``."""
    for i in range(U.shape[0]):
        to_z_row(U[i], v_cd_nom[i], v_c_nom[i], k_max[i], c_max[i], k_dec[i], c_dec[i],
                 out[i])


@nb.njit(cache=True)
def piecewise_row(a, mid, lo, hi):
    """The value ``a`` in ``[-1, 1]`` commands on ``[lo, hi]`` with ``a = 0`` at ``mid``
    (:func:`drill_env.task.rig.piecewise_action`, one element)."""
    return mid + a * (mid - lo) if a < 0.0 else mid + a * (hi - mid)


@nb.njit(cache=True)
def piecewise_flat(a, mid, lo, hi, out):
    """:func:`piecewise_row` of every element of equally long 1-D arrays."""
    for j in range(a.shape[0]):
        out[j] = piecewise_row(a[j], mid[j], lo[j], hi[j])


@nb.njit(cache=True)
def piecewise_inverse_row(x, mid, lo, hi):
    """The (unclipped) ``a`` of :func:`piecewise_row` that commands ``x`` (0 where the
    side of the range it falls on is empty)."""
    if x < mid:
        dn = mid - lo
        return (x - mid) / dn if dn > 0.0 else 0.0
    up = hi - mid
    return (x - mid) / up if up > 0.0 else 0.0


@nb.njit(cache=True)
def piecewise_inverse_flat(x, mid, lo, hi, out):
    """:func:`piecewise_inverse_row` of every element of equally long 1-D arrays."""
    for j in range(x.shape[0]):
        out[j] = piecewise_inverse_row(x[j], mid[j], lo[j], hi[j])


@nb.njit(cache=True)
def to_action_rows(rows, z_start, U_set, given, channels, zero_start, v_cd_nom, v_c_nom,
                   k_max, c_max, k_dec, c_dec, out):
    """The (unclipped) actions of ``rows`` that command the physical inputs ``U_set
    (len(rows), 4)`` in the ``given`` channels and the start inputs in the others
    (:meth:`drill_env.task.rig.ActionMap.to_action`): :func:`from_z_row` of the start,
    :func:`to_z_row`, and with ``zero_start`` :func:`piecewise_inverse_row` around the
    start."""
    U = np.empty(4)
    z = np.empty(4)
    for j in range(rows.shape[0]):
        i = rows[j]
        from_z_row(z_start[i], v_cd_nom[i], v_c_nom[i], k_max[i], c_max[i], k_dec[i],
                   c_dec[i], U)
        for c in range(4):
            if given[c]:
                U[c] = U_set[j, c]
        to_z_row(U, v_cd_nom[i], v_c_nom[i], k_max[i], c_max[i], k_dec[i], c_dec[i], z)
        for k in range(channels.shape[0]):
            c = channels[k]
            out[j, k] = (piecewise_inverse_row(z[c], z_start[i, c], -1.0, 1.0) if zero_start
                         else z[c])


@nb.njit(cache=True)
def command_row(a, mid, zero_start):
    """The commanded ``z`` of one channel for the action ``a``: clipped to [-1, 1]; with
    ``zero_start`` then mapped by :func:`piecewise_row` around ``mid`` onto [-1, 1]."""
    if a > 1.0:
        a = 1.0
    elif a < -1.0:
        a = -1.0
    if zero_start:
        return piecewise_row(a, mid, -1.0, 1.0)
    return a


@nb.njit(cache=True)
def command_rows(actions, channels, z_start, zero_start, out):
    """:func:`command_row` of every row and action channel (``out (N, dim)``)."""
    for i in range(actions.shape[0]):
        for k in range(channels.shape[0]):
            out[i, k] = command_row(actions[i, k], z_start[i, channels[k]], zero_start)


@nb.njit(cache=True)
def lag_row(z_old, cmd, lam, mean_c, step_max):
    """One control period of the actuator lag and rate limit of one channel:
    ``(z_new, held)``, the lag state at the period's end and the period-mean input."""
    z_new = lam * z_old + (1.0 - lam) * cmd
    dz = z_new - z_old
    if dz > step_max:
        dz = step_max
    elif dz < -step_max:
        dz = -step_max
    z_new = z_old + dz
    return z_new, z_old + mean_c * (z_new - z_old)


@nb.njit(cache=True)
def from_z_rows(z, v_cd_nom, v_c_nom, k_max, c_max, k_dec, c_dec, out):
    """:func:`from_z_row` for every row of ``z (N, 4)``."""
    for i in range(z.shape[0]):
        from_z_row(z[i], v_cd_nom[i], v_c_nom[i], k_max[i], c_max[i], k_dec[i], c_dec[i],
                   out[i])


@nb.njit(cache=True)
def apply_row(i, actions, channels, zero_start, lagged, lam, mean_c, step_max, z, z_start,
              z_held, U_held, v_cd_nom, v_c_nom, k_max, c_max, k_dec, c_dec):
    """Row ``i`` of :meth:`drill_env.task.rig.ActionMap.apply`: the commanded ``z`` of every
    channel (the action's by :func:`command_row`, the others held: the lag state, or the
    held input without lag), through :func:`lag_row` when ``lagged``, into ``z`` and
    ``z_held``; the physical inputs of ``z_held`` into ``U_held`` (:func:`from_z_row`)."""
    cmd = np.empty(4)
    for c in range(4):
        cmd[c] = z[i, c] if lagged else z_held[i, c]
    for k in range(channels.shape[0]):
        c = channels[k]
        cmd[c] = command_row(actions[i, k], z_start[i, c], zero_start)
    for c in range(4):
        if lagged:
            z_new, held = lag_row(z[i, c], cmd[c], lam[c], mean_c[c], step_max[c])
        else:
            z_new = held = cmd[c]
        z[i, c] = z_new
        z_held[i, c] = held
    from_z_row(z_held[i], v_cd_nom[i], v_c_nom[i], k_max[i], c_max[i], k_dec[i], c_dec[i],
               U_held[i])


@nb.njit(cache=True)
def apply_rows(active, actions, channels, zero_start, lagged, lam, mean_c, step_max, z,
               z_start, z_held, U_held, v_cd_nom, v_c_nom, k_max, c_max, k_dec, c_dec):
    """:func:`apply_row` for the rows with ``active[i]``."""
    for i in range(z.shape[0]):
        if active[i]:
            apply_row(i, actions, channels, zero_start, lagged, lam, mean_c, step_max, z,
                      z_start, z_held, U_held, v_cd_nom, v_c_nom, k_max, c_max, k_dec, c_dec)


# -- observation, reward -------------------------------------------------------------
@nb.njit(cache=True)
def obs_row(obs, wd, vd, t, v_op, center, scale, index, clip, raw, out):
    """The normalised observation of one row: the raw signals (``raw``, scratch of
    :data:`N_OBS_RAW`) from the observables ``obs``, then ``(raw - center) / scale``
    clipped to ``[-clip, clip]`` for the entries ``index``, into ``out`` (float32)."""
    for j in range(len(OBS_COLS)):
        raw[j] = obs[OBS_COLS[j]]
    raw[5] -= v_op * t  # block position: lead over the nominal feed
    raw[14] = fm.log10(obs[dyn.O_KMR])
    raw[15] = fm.log10(obs[dyn.O_CMR])
    raw[16] = wd
    raw[17] = vd
    for jj in range(index.shape[0]):
        j = index[jj]
        z = (raw[j] - center[j]) / scale[j]
        if z > clip:
            z = clip
        elif z < -clip:
            z = -clip
        out[jj] = z


@nb.njit(cache=True)
def obs_rows(OBS, WD, VD, T, v_op, center, scale, index, clip, out):
    """:func:`obs_row` for every row."""
    raw = np.empty(N_OBS_RAW)
    for i in range(OBS.shape[0]):
        obs_row(OBS[i], WD[i], VD[i], T[i], v_op[i], center[i], scale[i], index, clip, raw,
                out[i])


@nb.njit(cache=True)
def reward_row(acc_before, acc_after, col_v, alpha, control_dt):
    """Minus the control-period mean of the smoothness-index integrand of one row, from
    its accumulators before and after the period (:class:`~drill_env.task.rig.SmoothnessReward`)."""
    dw = acc_after[dyn.A_EW2] - acc_before[dyn.A_EW2]
    dv = acc_after[col_v] - acc_before[col_v]
    return -(alpha * dw + (1.0 - alpha) * dv) / control_dt


@nb.njit(cache=True)
def reward_rows(acc_before, acc_after, col_v, alpha, control_dt, out):
    """:func:`reward_row` for every row."""
    for i in range(acc_before.shape[0]):
        out[i] = reward_row(acc_before[i], acc_after[i], col_v, alpha, control_dt)


@nb.njit(cache=True)
def terminated_row(status, obs, twist_off):
    """A real failure of one row (:class:`~drill_env.task.rig.Termination`): the kernel
    status is not OK, or the pipe torque at the surface exceeds ``twist_off`` [N m]."""
    return status != dyn.OK or abs(obs[dyn.O_STQ]) > twist_off


@nb.njit(cache=True)
def terminated_rows(STATUS, OBS, twist_off, out):
    """:func:`terminated_row` for every row."""
    for i in range(STATUS.shape[0]):
        out[i] = terminated_row(STATUS[i], OBS[i], twist_off)


# -- info -----------------------------------------------------------------------------
#: columns of :func:`info_row` (the scalar ``info`` entries, ``drill_env.task.rig.INFO_KEYS``)
N_INFO = 12


@nb.njit(cache=True)
def info_row(i, ACC, OBS, Y, T, WD, th0, x_bit0, alpha, out):
    """The :data:`N_INFO` scalar ``info`` values of row ``i`` (the order of
    ``drill_env.task.rig.INFO_KEYS``; booleans as 0/1) into ``out[:N_INFO]``: plain IEEE
    arithmetic, so a row's values do not depend on the batch size."""
    acc = ACC[i]
    T_ep = acc[dyn.A_TIME]
    w = OBS[i, dyn.O_W]
    out[0] = T[i]
    if T_ep > 0.0:
        ew = alpha * acc[dyn.A_EW2]
        out[1] = math.sqrt(max(ew + (1.0 - alpha) * acc[dyn.A_EVA2], 0.0) / T_ep)
        out[2] = math.sqrt(max(ew + (1.0 - alpha) * acc[dyn.A_EVB2], 0.0) / T_ep)
        mean_w = (Y[i, dyn.TH] - th0[i]) / T_ep
        spread = acc[dyn.A_WMAX] - acc[dyn.A_WMIN]
        out[6] = acc[dyn.A_STICK] / T_ep
        out[7] = acc[dyn.A_OFF] / T_ep
        out[11] = (Y[i, dyn.X_BIT] - x_bit0[i]) / T_ep
    else:
        out[1] = out[2] = 0.0
        mean_w = w
        spread = 0.0
        out[6] = out[7] = out[11] = 0.0
    out[3] = spread / (2.0 * mean_w) if mean_w > 0.0 else 0.0
    out[4] = 1.0 if w < dyn.STICK_THRESHOLD * WD[i] else 0.0
    out[5] = 1.0 if OBS[i, dyn.O_PHASE] == 0.0 else 0.0
    out[8] = OBS[i, dyn.O_WOB]
    out[9] = OBS[i, dyn.O_TOB]
    out[10] = OBS[i, dyn.O_DOC]


@nb.njit(cache=True)
def info_rows(ACC, OBS, Y, T, WD, th0, x_bit0, alpha, out):
    """:func:`info_row` for every row (``out (N, N_INFO)``)."""
    for i in range(ACC.shape[0]):
        info_row(i, ACC, OBS, Y, T, WD, th0, x_bit0, alpha, out[i])


@nb.njit(cache=True)
def info_flat_row(i, ACC, OBS, Y, T, WD, th0, x_bit0, alpha, U_held, out):
    """Every number of row ``i``'s flat ``info`` into ``out``: :func:`info_row`, then
    the observables ``OBS[i]``, then the held inputs ``U_held[i]`` (the order of
    ``drill_env.task.rig.INFO_FLAT_KEYS``)."""
    info_row(i, ACC, OBS, Y, T, WD, th0, x_bit0, alpha, out)
    nobs = OBS.shape[1]
    for j in range(nobs):
        out[N_INFO + j] = OBS[i, j]
    for c in range(4):
        out[N_INFO + nobs + c] = U_held[i, c]


# -- the fused control step ------------------------------------------------------------
@nb.njit(cache=True)
def all_finite(x):
    """Whether every element of the 1-D array ``x`` is finite."""
    for j in range(x.shape[0]):
        if not np.isfinite(x[j]):
            return False
    return True


@nb.njit(cache=True)
def _step_row(i, actions, active, channels, zero_start, lagged, lag, inputs, scales,
              Y, PROF, META, TV, h_max, tol, HST, DRIVE, P, ACC, STATUS, OBS, control_dt,
              col_v, alpha, twist_off, steps, done, horizon, charge, v_op, norm, index, clip,
              start, va, k_sense, reward, term, obs_out, info_out):
    T, T_END, WD, VD = TV[0], TV[1], TV[2], TV[3]
    U_held = inputs[3]
    if active[i]:
        apply_row(i, actions, channels, zero_start, lagged, lag[0], lag[1], lag[2],
                  inputs[0], inputs[1], inputs[2], U_held, scales[0], scales[1], scales[2],
                  scales[3], scales[4], scales[5])
        U = U_held[i]
        dyn.apply_inputs(DRIVE[i], Y[i], U[0], U[1], U[2], U[3])
        T_END[i] = T[i] + control_dt
    else:
        T_END[i] = T[i] + 0.0
    acc_before = ACC[i].copy()
    dyn._advance_row(i, Y, PROF, META, T, T_END, h_max, tol, HST, DRIVE, P, WD, VD, ACC,
                     STATUS, OBS)
    if active[i]:
        reward[i] = reward_row(acc_before, ACC[i], col_v, alpha, control_dt)
        term[i] = terminated_row(STATUS[i], OBS[i], twist_off)
        steps[i] += 1
        if term[i]:
            if charge > 0.0:  # the steps a failure leaves undone
                left = horizon - steps[i]
                if left < 0:
                    left = 0
                reward[i] = reward[i] - charge * left
            done[i] = True
        k_sense[i] += 1
        va[0, i] = va[1, i]
        va[1, i] = OBS[i, dyn.O_VA]
    else:
        reward[i] = 0.0
        term[i] = False
    raw = np.empty(N_OBS_RAW)
    obs_row(OBS[i], WD[i], VD[i], T[i], v_op[i], norm[0, i], norm[1, i], index, clip, raw,
            obs_out[i])
    info_flat_row(i, ACC, OBS, Y, T, WD, start[0], start[1], alpha, U_held, info_out[i])


@nb.njit(cache=True)
def step_rows(actions, active, channels, zero_start, lagged, lag, inputs, scales, Y, PROF,
              META, TV, h_max, tol, HST, DRIVE, P, ACC, STATUS, OBS, control_dt, col_v,
              alpha, twist_off, steps, done, horizon, charge, v_op, norm, index, clip, start,
              va, k_sense, reward, term, obs_out, info_out):
    """One control period of every row of :class:`~drill_env.task.rig.DrillCore`;
    returns how many rows terminated.

    The arrays are the core's parts' (stacked per-row arrays in one argument each, so
    the call from Python unboxes few): ``actions (N, dim)`` (already checked finite);
    ``active (N,)``; the action map's ``channels``, ``zero_start``, ``lagged`` and its
    ``lag (3, 4)`` (``lam``, ``mean_c``, ``step_max``), ``inputs (4, N, 4)`` (``z``,
    ``z_start``, ``z_held``, ``U_held``) and ``scales (6, N)`` tables
    (:meth:`~drill_env.task.rig.ActionMap.packed_args`); the batch's arrays, ``TV (4,
    N)`` its ``T``, ``T_END``, ``WD``, ``VD``; the reward's and termination's settings;
    the episode's ``steps``, ``done``, ``horizon`` and termination ``charge``; the
    observer's ``v_op``, ``norm (2, N, 18)`` (centre, scale), ``index``, ``clip``; the
    episode start's ``start (2, N)`` (``th0``, ``x_bit0``); the sensing layer's ``va
    (2, N)`` (``v_a`` at the last two control instants) and step count ``k_sense``;
    the outputs.

    Rows with ``active[i]`` False keep their inputs and state, reward 0, not
    terminated.  For the active rows: the action map into ``z``, ``z_held``,
    ``U_held`` (:func:`apply_row`); the inputs held
    (:func:`drill_env.sim.dynamics.apply_inputs`); the integrator to ``T + control_dt``
    with the observables (:func:`drill_env.sim.dynamics.advance_batch`'s rows); the
    reward and the termination flag (kernel status or the twist-off torque); the step
    counted; on termination ``charge`` per step left to ``horizon`` taken off the
    reward and ``done`` set; the sensing layer's count and ``v_a`` history.  For every
    row: the observation into ``obs_out`` (:func:`obs_row`) and the flat ``info``
    numbers into ``info_out`` (:func:`info_flat_row`)."""
    n_term = 0
    for i in range(Y.shape[0]):
        _step_row(i, actions, active, channels, zero_start, lagged, lag, inputs, scales, Y,
                  PROF, META, TV, h_max, tol, HST, DRIVE, P, ACC, STATUS, OBS, control_dt,
                  col_v, alpha, twist_off, steps, done, horizon, charge, v_op, norm, index,
                  clip, start, va, k_sense, reward, term, obs_out, info_out)
        if term[i]:
            n_term += 1
    return n_term


@nb.njit(cache=True, parallel=True)
def step_rows_parallel(actions, active, channels, zero_start, lagged, lag, inputs, scales, Y,
                       PROF, META, TV, h_max, tol, HST, DRIVE, P, ACC, STATUS, OBS,
                       control_dt, col_v, alpha, twist_off, steps, done, horizon, charge,
                       v_op, norm, index, clip, start, va, k_sense, reward, term, obs_out,
                       info_out):
    """:func:`step_rows` with the rows spread over numba's threads (rows are independent:
    the same bits)."""
    for i in nb.prange(Y.shape[0]):
        _step_row(i, actions, active, channels, zero_start, lagged, lag, inputs, scales, Y,
                  PROF, META, TV, h_max, tol, HST, DRIVE, P, ACC, STATUS, OBS, control_dt,
                  col_v, alpha, twist_off, steps, done, horizon, charge, v_op, norm, index,
                  clip, start, va, k_sense, reward, term, obs_out, info_out)
    n_term = 0
    for i in range(Y.shape[0]):
        if term[i]:
            n_term += 1
    return n_term
