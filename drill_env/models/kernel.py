"""The generic integrator of the variant models: adaptive ROS34PW2 with a dense Jacobian.

:func:`advance` integrates any small model (``n`` states, ``n <= ~20``) whose right-hand
side and episode integrands are numba functions passed as **first-class arguments**
(numba specialises :func:`advance` on each function it is given, so a call costs what
a hand-written kernel would).  Everything else is the main rig's machinery:

* the Rosenbrock-W method: its tableau (``dynamics.TAB_*``, ``GAMMA``), and the error
  norm, step verdict and step-size controller (``ERR_EXP``, ``FAC_MAX``, ``H_FLOOR``)
  are the functions :func:`drill_env.sim.dynamics.advance` itself calls
  (``dynamics.rw_solution, rw_valid, rw_judge, rw_fail_status, rw_next_step``), so both
  integrators take the same decisions the same way; the stage combinations and the
  step bookkeeping (exact landing on sample times and ``t_end``, the profile sweep),
  written out in ``dynamics.advance`` for its speed, are here for ``n`` states;
* the regenerative delay is the angle-domain bottom-hole profile of
  :mod:`drill_env.sim.bottomhole` (``read_surface`` under the bit before every evaluation,
  ``sweep`` of the bit path after every accepted step);
* the episode accumulators have the layout of ``dynamics.ACC_NAMES`` (exact trapezoid
  integrals over every step), so :class:`drill_env.task.rig.SmoothnessReward` reads them;
* status codes are ``dynamics.OK, NONFINITE, SWEEP, BOUNDS, PIVOT``.

What differs is only the linear algebra: the stage matrix ``I - gamma h J`` is a dense
``n x n`` matrix, factored once per step by LU with **partial pivoting**
(:func:`lu_factor`, :func:`lu_solve`, from :mod:`drill_env._support.fixedla`: explicit loops in
a fixed order, no BLAS/LAPACK, so the same bits on every machine); a pivot below
``1e-300`` is reported as ``PIVOT``.  The right-hand side is treated as autonomous
within a step (no ``df/dt`` term: inputs are held over a step; a model with an explicit
time dependence must keep it slow against the step).

Model functions (the contract, see :mod:`drill_env.models.base`)::

    rhs(y, t, u, S, Sp, p, f, jac, frc, want_jac) -> d     # depth of cut
    integrand(y, u, frc, p, out)                            # out: NG slots

Record rows (``rec`` of shape ``(rows, rec_width(n))``): ``t, y[0..n-1], WOB, TOB,
d, phase`` (see :data:`REC_T`, :func:`rec_width`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..sim import dynamics as dyn
from ..sim.bitrock import F_PHASE, F_TOB, F_WOB, NF
from ..sim.dynamics import (A_TIME, BOUNDS, GAMMA, NONFINITE, NSTAGE, OK, PIVOT, RW_FAIL,
                            RW_REJECT, SWEEP, TAB_A, TAB_C, TAB_CT, acc_extrema, acc_trapezoid,
                            rw_fail_status, rw_judge, rw_next_step, rw_solution, rw_valid)
from .._support.fixedla import lu_factor, lu_solve  # noqa: F401  (re-exported: the stage solves)
from ..sim.bottomhole import read_surface, sweep

__all__ = ["advance", "lu_factor", "lu_solve", "check_state", "observe_row", "rec_width",
           "NG", "G_SPEED", "REC_T", "REC_Y0", "OK", "NONFINITE", "SWEEP", "BOUNDS", "PIVOT",
           "STATUS_TEXT", "NHST"]

#: integrand slots: the seven trapezoid integrands of ``dynamics.ACC_NAMES[:7]``
#: (``int_ew2, int_eva2, int_evbit2, work_tob, work_wob, stick_time,
#: off_bottom_time``) and, in slot :data:`G_SPEED`, the bit speed whose extrema
#: ``w_max``/``w_min`` are kept.
NG = 8
G_SPEED = 7
NTRAP = 7
STATUS_TEXT = dyn.STATUS_TEXT
NHST = dyn.NHST
REC_T, REC_Y0 = 0, 1  #: record columns: time, first state


def rec_width(n: int) -> int:
    """Columns of a record row for an ``n``-state model: ``t, y (n), WOB, TOB, d, phase``."""
    return 1 + n + 4


# -- the step bookkeeping of dynamics.advance (written out there for speed), n states --
@nb.njit(cache=True, inline="always")
def _next_sample(t, t_origin, sample_dt):
    """Index and time of the first sample time ``t_origin + k sample_dt`` after ``t``."""
    k = int(math.floor((t - t_origin) / sample_dt + 1e-6)) + 1
    return k, t_origin + k * sample_dt


@nb.njit(cache=True, inline="always")
def _target(t, t_end, t_sample, h, eps_t):
    """The step to try from ``t``: ``(hh, target, clipped)``, ending exactly on the next
    sample time or ``t_end`` when it would reach it."""
    target = min(t_end, t_sample)
    hh = min(h, target - t)
    clipped = hh < h
    if target - t - hh < eps_t:
        hh = target - t
    return hh, target, clipped


@nb.njit(cache=True, inline="always")
def _stage_point(y, us, st, out, n):
    """Stage point ``out = y + sum_j TAB_A[st, j] us[j]``."""
    for i in range(n):
        acc_y = y[i]
        for j in range(st):
            acc_y += TAB_A[st, j] * us[j, i]
        out[i] = acc_y


@nb.njit(cache=True, inline="always")
def _stage_rhs(rs, us, st, gh, hh, n):
    """Right-hand side of stage ``st``: ``us[st] = gh (rs + sum_j TAB_C[st, j] us[j] / hh)``
    (then solved in place with ``I - gh J``)."""
    for i in range(n):
        acc_r = rs[i]
        for j in range(st):
            acc_r += TAB_C[st, j] / hh * us[j, i]
        us[st, i] = gh * acc_r


@nb.njit(cache=True, inline="always")
def _commit(prof, meta, y, yn, i_th, i_x, period, t, hh, target, eps_t, n):
    """Take an accepted step: sweep the bit path into the profile, ``y = yn``, advance
    the time (exactly onto ``target`` when within ``eps_t``).  Returns ``(ok, t)``;
    ``ok`` False (nothing taken) when the sweep spans more than half a blade spacing."""
    if not sweep(prof, meta, y[i_th], y[i_x], yn[i_th], yn[i_x], period):
        return False, t
    for i in range(n):
        y[i] = yn[i]
    t = t + hh
    if target - t < eps_t:
        t = target
    return True, t



@nb.njit(cache=True)
def check_state(y, bound):
    """``NONFINITE`` for a NaN/inf entry, ``BOUNDS`` for ``|y_i| > bound_i``, else ``OK``."""
    for i in range(y.shape[0]):
        if not math.isfinite(y[i]):
            return NONFINITE
    for i in range(y.shape[0]):
        if abs(y[i]) > bound[i]:
            return BOUNDS
    return OK


@nb.njit
def observe_row(rhs, y, t, u, prof, i_th, i_x, period, p, row):
    """Write the record row ``t, y, WOB, TOB, d, phase`` of state ``y`` at time ``t``."""
    n = y.shape[0]
    f = np.empty(n)
    jac = np.empty((1, 1))
    frc = np.empty(NF)
    S, Sp = read_surface(prof, y[i_th], period)
    d = rhs(y, t, u, S, Sp, p, f, jac, frc, False)
    row[REC_T] = t
    for i in range(n):
        row[REC_Y0 + i] = y[i]
    row[1 + n] = frc[F_WOB]
    row[2 + n] = frc[F_TOB]
    row[3 + n] = d
    row[4 + n] = frc[F_PHASE]


@nb.njit(cache=True)
def _accumulate(acc, g0, g1, h, frc):
    """One trapezoid interval of the accumulators (``dynamics.ACC_NAMES`` layout)."""
    acc_trapezoid(acc, g0, g1, h, NTRAP)
    acc[A_TIME] += h
    acc_extrema(acc, g1[G_SPEED], frc[F_WOB], frc[F_TOB])


@nb.njit
def advance(rhs, integrand, y, prof, meta, t, t_end, h_max, tol, hstate, u, p, i_th, i_x,
            period, err_scale, err_rel, bound, sample_dt, t_origin, rec, acc,
            t_pause=math.inf):
    """Integrate an ``n``-state model from ``t`` to ``t_end`` in place (adaptive ROS34PW2).

    Parameters
    ----------
    rhs, integrand : numba functions
        The model (signatures in the module docstring and :mod:`drill_env.models.base`).
    y : (n,) float64
        State, updated in place (on failure: the last good state).
    prof, meta : arrays
        The bottom-hole profile (:mod:`drill_env.sim.bottomhole`), updated in place.
    t, t_end : float
        Start and end time (model time units).
    h_max, tol : float
        Largest step and local error tolerance: the embedded estimate is measured
        against ``tol (err_scale + err_rel |y|)`` (RMS over the states).
    hstate : (NHST,) float64
        Controller state: ``[0]`` the next step (0: start at ``h_max``), ``[1]``
        accepted, ``[2]`` rejected, ``[3]`` forced steps (accepted at ``H_FLOOR``).
    u : float64 array
        Inputs held over the call.
    p : float64 array
        The model's parameters.
    i_th, i_x : int
        Indices of the bit angle and the bit axial position (for the profile).
    period : float
        Blade spacing ``2 pi / n_blades`` [rad].
    err_scale, err_rel : (n,) float64
        Error scales (absolute, and relative to ``|y|``).
    bound : (n,) float64
        ``|y_i| > bound_i`` is divergence (``BOUNDS``; ``inf``: no bound).
    sample_dt, t_origin : float
        Record a row at every ``t_origin + k sample_dt`` (landing on it exactly);
        ``sample_dt <= 0``: no records.
    rec : (rows, rec_width(n)) float64
        Record rows (filled up to its length).
    acc : (NACC,) float64
        Accumulators (``dynamics.ACC_NAMES``), added to.
    t_pause : float
        Return early, after the first accepted step that reaches ``t_pause`` (the step
        is not shortened to it, and not while a resumed call would see another next
        sample time), so a long integration in chunks takes the same steps, samples
        and accumulator sums as one call.

    Returns
    -------
    (status, t, rows_written)
    """
    n = y.shape[0]
    m = np.zeros((n, n))  # the Jacobian, then the stage matrix and its LU factors
    piv = np.zeros(n, dtype=np.int64)
    us = np.empty((NSTAGE, n))  # stage increments
    f1, rs, y2, yn = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    frc, frc2 = np.empty(NF), np.empty(NF)
    g0, g1 = np.empty(NG), np.empty(NG)  # integrands at the ends of the last step
    h = hstate[0] if 0.0 < hstate[0] <= h_max else h_max  # carried over, else h_max
    n_sample, t_sample = 0, t_end + 1.0  # no sample time within the call
    if sample_dt > 0.0:
        n_sample, t_sample = _next_sample(t, t_origin, sample_dt)
    eps_t = 1e-12 * max(1.0, abs(t_end))
    nrow = 0
    status = OK
    have_prev = False
    rejected = False
    h_acc = 0.0
    while t_end - t > eps_t:
        hh, target, clipped = _target(t, t_end, t_sample, h, eps_t)
        S, Sp = read_surface(prof, y[i_th], period)
        rhs(y, t, u, S, Sp, p, f1, m, frc, True)
        if not have_prev:
            integrand(y, u, frc, p, g1)
            if h_acc > 0.0:
                _accumulate(acc, g0, g1, h_acc, frc)
            for k in range(NG):
                g0[k] = g1[k]
            have_prev = True
        gh = GAMMA * hh
        for i in range(n):
            for j in range(n):
                m[i, j] = -gh * m[i, j]
            m[i, i] += 1.0
        if not lu_factor(m, piv):
            status = PIVOT
            break
        for st in range(NSTAGE):
            if st == 0:
                for i in range(n):
                    rs[i] = f1[i]
            else:
                _stage_point(y, us, st, y2, n)
                S2, Sp2 = read_surface(prof, y2[i_th], period)
                rhs(y2, t + TAB_CT[st] * hh, u, S2, Sp2, p, rs, m, frc2, False)
            _stage_rhs(rs, us, st, gh, hh, n)
            lu_solve(m, piv, us[st])
        err = rw_solution(y, us, yn, tol, err_scale, err_rel, n)
        verdict, h = rw_judge(rw_valid(check_state(yn, bound), err, yn[i_th], y[i_th], period),
                              err, h, hh, hstate)
        if verdict == RW_REJECT:
            rejected = True
            continue
        if verdict == RW_FAIL:
            status = rw_fail_status(check_state(yn, bound), err)
            break
        taken, t = _commit(prof, meta, y, yn, i_th, i_x, period, t, hh, target,
                             eps_t, n)
        if not taken:
            status = SWEEP
            break
        h = rw_next_step(hh, h, err, rejected, clipped, h_max, hstate)
        rejected, have_prev, h_acc = False, False, hh
        if sample_dt > 0.0 and t >= t_sample - eps_t:  # on a sample time: record a row
            if nrow < rec.shape[0]:
                observe_row(rhs, y, t, u, prof, i_th, i_x, period, p, rec[nrow])
                nrow += 1
            n_sample, t_sample = _next_sample(t, t_origin, sample_dt)
        if t >= t_pause:
            if sample_dt <= 0.0 or _next_sample(t, t_origin, sample_dt)[1] == t_sample:
                break
    if status == OK and h_acc > 0.0:
        # close the last trapezoid interval at the final state
        S, Sp = read_surface(prof, y[i_th], period)
        rhs(y, t, u, S, Sp, p, f1, m, frc, False)
        integrand(y, u, frc, p, g1)
        _accumulate(acc, g0, g1, h_acc, frc)
    hstate[0] = h
    return status, t, nrow
