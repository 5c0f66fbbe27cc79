"""Drilling-performance metrics computed from sampled time series.

All functions are pure numpy and use SI units (s, m, rad, N, N*m, Pa, J).
Every function takes a time grid ``t`` [s] that must be one-dimensional,
finite and strictly increasing; it may be non-uniform.  Time integrals are
evaluated with the trapezoid rule over ``t``, so a non-uniform grid gives the
same answer as a uniform one for the same underlying function (up to the
discretisation error of the rule).

Time window
-----------
The keyword arguments ``t0`` and ``t1`` [s] select the closed window
``t0 <= t <= t1`` (default: the whole record).  Only the samples that fall
inside the window are used -- the signals are *not* interpolated onto the
window edges -- and the window duration is ``T = t_last - t_first`` of those
samples.  A window containing fewer than two samples raises ``ValueError``.

Metrics
-------
Smoothness index (``smoothness_index``)
    ``SI = sqrt( (1/T) * int [ alpha (1 - w/wd)^2 + (1 - alpha)(1 - v/vd)^2 ] dt )``
    with bit angular speed ``w`` [rad/s], axial velocity ``v`` [m/s] and their
    set-points ``wd``, ``vd``.  ``alpha`` in [0, 1] weights the torsional
    against the axial term.  Pass the BHA velocity as ``v`` for the variant
    used in the paper, the bit velocity for the bit variant.  SI = 0 for
    perfectly smooth drilling at the set-points; a constant relative
    deviation ``d`` in both channels gives ``SI = |d|``.
RMS deviation (``rms_deviation``)
    ``sqrt( (1/T) * int (1 - x/ref)^2 dt )``: one term of the SI alone, used to
    report the torsional or axial % reductions.  By construction
    ``SI^2 = alpha * rms_w^2 + (1 - alpha) * rms_v^2``.
Stick detection (``stick_mask``, ``stick_fraction``, ``stick_onsets``, ``stick_slip_period``)
    The bit is *stuck* where ``w < threshold * wd`` (default 1 % of the
    set-point).  An exact ``w == 0`` test is wrong because the smoothed
    (regularised) friction law lets the bit creep at about 1e-5 rad/s during
    a stick.  The stick fraction is the trapezoid-weighted time average of
    the 0/1 stick indicator (each interval counts fully if both end samples
    are stuck, half if one is), so its error is at most one sample interval
    per transition.  Stick onsets are the not-stuck -> stuck transitions,
    with the crossing time of ``w = threshold * wd`` linearly interpolated
    between the two samples.  The stick-slip period is the mean interval
    between consecutive onsets; it is ``float('nan')`` when fewer than two
    onsets are found (e.g. no stick-slip).
Stick-slip severity (``stick_slip_severity``)
    ``SSI = (max(w) - min(w)) / (2 * mean(w))`` in the window, with the
    trapezoid time-mean.  SSI = 0 for a constant speed; a full stick-slip
    cycle peaking at twice the mean gives SSI = 1.  A non-positive mean raises
    ``ValueError``.
Oscillation period (``oscillation_period``)
    Mean interval between consecutive upward crossings of the (trapezoid
    time-) mean, with interpolated crossing times.  Intended for smooth
    drilling without stick, where ``stick_slip_period`` is undefined.
    ``float('nan')`` when fewer than two upward crossings are found.
Off-bottom fraction (``off_bottom_fraction``)
    Trapezoid-weighted time fraction where the boolean / 0-1 flag is true.
Mean rate of penetration (``mean_rop``)
    ``(x_bit(end) - x_bit(start)) / T`` [m/s], bit position positive
    downward.
Mechanical specific energy (``mechanical_specific_energy``)
    Teale (1965) in integral form: the mechanical work done at the bit per
    unit volume of rock drilled,
    ``MSE = (int TOB*w dt + int WOB*v_bit dt) / (pi R_b^2 * dx_bit)`` [Pa =
    J/m^3].  For constant inputs this reduces to Teale's
    ``WOB/A + TOB*w/(A*ROP)``.  If the bit made no progress
    (``dx_bit <= 0``) the result is ``float('inf')``.
Energy per metre (``energy_per_metre``)
    The same work divided by ``dx_bit`` only [J/m]; ``float('inf')`` if
    ``dx_bit <= 0``.

Validation
----------
Mismatched lengths, non 1-D inputs, NaN/inf values, a non-increasing time
grid, fewer than two samples in the window, non-positive set-points or bit
radius, ``alpha`` outside [0, 1] and a stick threshold outside (0, 1) raise
``ValueError`` with a message naming the offending argument.  No function
silently returns NaN except the two period functions documented above.
"""

from __future__ import annotations

import math
from numbers import Real
from typing import Any, Optional

import numpy as np

__all__ = [
    "window_mask",
    "smoothness_index",
    "rms_deviation",
    "stick_mask",
    "stick_fraction",
    "stick_slip_severity",
    "stick_onsets",
    "stick_slip_period",
    "oscillation_period",
    "off_bottom_fraction",
    "mean_rop",
    "mechanical_specific_energy",
    "energy_per_metre",
    "summary",
    "to_jsonable",
]


# ---------------------------------------------------------------------------
# validation helpers
# ---------------------------------------------------------------------------

def _as_1d(name: str, x: Any) -> np.ndarray:
    """Return ``x`` as a finite 1-D float array or raise ValueError."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array: {exc}") from None
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if np.isnan(arr).any():
        raise ValueError(f"{name} contains NaN")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains inf")
    return arr


def _check_time(t: Any) -> np.ndarray:
    t = _as_1d("t", t)
    if t.size >= 2 and not np.all(np.diff(t) > 0):
        raise ValueError("t must be strictly increasing")
    return t


def _check_same_length(t: np.ndarray, **arrays: np.ndarray) -> None:
    for name, arr in arrays.items():
        if arr.shape[0] != t.shape[0]:
            raise ValueError(
                f"length mismatch: {name} has {arr.shape[0]} samples but t has "
                f"{t.shape[0]}"
            )


def _scalar(name: str, value: Any) -> float:
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a real number, got bool")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if arr.ndim != 0:
        raise ValueError(f"{name} must be a scalar, got shape {arr.shape}")
    v = float(arr)
    if math.isnan(v):
        raise ValueError(f"{name} is NaN")
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def _positive(name: str, value: Any) -> float:
    v = _scalar(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be positive, got {v}")
    return v


def _check_alpha(alpha: Any) -> float:
    a = _scalar("alpha", alpha)
    if not 0.0 <= a <= 1.0:
        raise ValueError(f"alpha must lie in [0, 1], got {a}")
    return a


def _check_threshold(threshold: Any) -> float:
    th = _scalar("threshold", threshold)
    if not 0.0 < th < 1.0:
        raise ValueError(f"threshold must lie in (0, 1), got {th}")
    return th


def _window_slice(t: np.ndarray, t0: Optional[float], t1: Optional[float]) -> slice:
    """Contiguous slice of the (strictly increasing) grid inside [t0, t1]."""
    lo = -np.inf if t0 is None else _scalar("t0", t0)
    hi = np.inf if t1 is None else _scalar("t1", t1)
    if lo > hi:
        raise ValueError(f"empty window: t0={lo} > t1={hi}")
    i0 = int(np.searchsorted(t, lo, side="left"))
    i1 = int(np.searchsorted(t, hi, side="right"))
    if i1 - i0 < 2:
        raise ValueError(
            f"fewer than 2 samples in the window [t0={lo}, t1={hi}] "
            f"({max(i1 - i0, 0)} found)"
        )
    return slice(i0, i1)


def _trapz(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def _time_mean(y: np.ndarray, t: np.ndarray) -> float:
    return _trapz(y, t) / float(t[-1] - t[0])


def _prepare(t: Any, t0: Optional[float], t1: Optional[float], **arrays: Any):
    """Validate ``t`` and the arrays, return windowed copies (t first)."""
    tt = _check_time(t)
    arrs = {name: _as_1d(name, a) for name, a in arrays.items()}
    _check_same_length(tt, **arrs)
    sl = _window_slice(tt, t0, t1)
    return (tt[sl],) + tuple(a[sl] for a in arrs.values())


def _upward_crossings(t: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Interpolated times where ``s`` goes from < 0 to >= 0."""
    idx = np.nonzero((s[:-1] < 0.0) & (s[1:] >= 0.0))[0]
    s0 = s[idx]
    s1 = s[idx + 1]
    frac = -s0 / (s1 - s0)  # s1 - s0 > 0 here
    return t[idx] + frac * (t[idx + 1] - t[idx])


def _mean_interval(times: np.ndarray) -> float:
    if times.size < 2:
        return float("nan")
    return float(np.mean(np.diff(times)))


# ---------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------

def window_mask(t, t0: Optional[float] = None, t1: Optional[float] = None) -> np.ndarray:
    """Boolean mask of the samples inside the closed window [t0, t1].

    Parameters
    ----------
    t : array_like, shape (n,)
        Strictly increasing sample times [s].
    t0, t1 : float, optional
        Window start and end [s]; ``None`` means unbounded on that side.

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
        ``True`` where ``t0 <= t <= t1``.  Unlike the metric functions this
        does not require two samples in the window (the mask may be all
        ``False``).

    Raises
    ------
    ValueError
        If ``t`` is not 1-D, finite and strictly increasing, or ``t0 > t1``.

    Examples
    --------
    >>> window_mask([0.0, 1.0, 2.0, 3.0], t0=1.0, t1=2.5).tolist()
    [False, True, True, False]
    """
    tt = _check_time(t)
    lo = -np.inf if t0 is None else _scalar("t0", t0)
    hi = np.inf if t1 is None else _scalar("t1", t1)
    if lo > hi:
        raise ValueError(f"empty window: t0={lo} > t1={hi}")
    return (tt >= lo) & (tt <= hi)


def rms_deviation(t, x, ref, t0: Optional[float] = None, t1: Optional[float] = None) -> float:
    """Root-mean-square relative deviation from a set-point.

    ``sqrt( (1/T) * int (1 - x/ref)^2 dt )`` over the window (trapezoid rule).

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s].
    x : array_like, shape (n,)
        Signal, e.g. bit speed [rad/s] or axial velocity [m/s].
    ref : float
        Positive set-point in the units of ``x``.
    t0, t1 : float, optional
        Time window [s].

    Returns
    -------
    float
        Dimensionless RMS deviation (0 = always at the set-point).

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> round(rms_deviation(t, np.full(11, 9.0), 10.0), 12)
    0.1
    """
    ref = _positive("ref", ref)
    tw, xw = _prepare(t, t0, t1, x=x)
    return math.sqrt(max(_time_mean((1.0 - xw / ref) ** 2, tw), 0.0))


def smoothness_index(t, w, v, wd, vd, alpha: float = 0.5,
                     t0: Optional[float] = None, t1: Optional[float] = None) -> float:
    """Smoothness index combining torsional and axial deviations.

    ``SI = sqrt( (1/T) * int [ alpha (1 - w/wd)^2 + (1 - alpha)(1 - v/vd)^2 ] dt )``

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s].
    w : array_like, shape (n,)
        Bit angular speed [rad/s].
    v : array_like, shape (n,)
        Axial velocity [m/s]: the BHA velocity (paper's variant) or the bit
        velocity (bit variant).
    wd : float
        Angular-speed set-point [rad/s], > 0.
    vd : float
        Axial-velocity set-point [m/s], > 0.
    alpha : float, default 0.5
        Torsional weight in [0, 1]; ``1 - alpha`` weights the axial term.
    t0, t1 : float, optional
        Time window [s].

    Returns
    -------
    float
        Dimensionless smoothness index, >= 0 (0 = perfectly smooth).

    Examples
    --------
    >>> t = np.linspace(0.0, 2.0, 201)
    >>> w = np.full_like(t, 9.0)          # 10 % below wd = 10 rad/s
    >>> v = np.full_like(t, 0.009)        # 10 % below vd = 0.01 m/s
    >>> round(smoothness_index(t, w, v, wd=10.0, vd=0.01), 12)
    0.1
    """
    wd = _positive("wd", wd)
    vd = _positive("vd", vd)
    a = _check_alpha(alpha)
    tw, ww, vw = _prepare(t, t0, t1, w=w, v=v)
    integrand = a * (1.0 - ww / wd) ** 2 + (1.0 - a) * (1.0 - vw / vd) ** 2
    return math.sqrt(max(_time_mean(integrand, tw), 0.0))


def stick_mask(w, wd, threshold: float = 0.01) -> np.ndarray:
    """Samples where the bit is stuck: ``w < threshold * wd``.

    The default threshold is 1 % of the set-point.  An exact zero test would
    be wrong because the smoothed friction law lets the bit creep at about
    1e-5 rad/s during a stick.

    Parameters
    ----------
    w : array_like, shape (n,)
        Bit angular speed [rad/s].
    wd : float
        Angular-speed set-point [rad/s], > 0.
    threshold : float, default 0.01
        Fraction of ``wd`` below which the bit counts as stuck, in (0, 1).

    Returns
    -------
    numpy.ndarray of bool, shape (n,)

    Examples
    --------
    >>> stick_mask([0.0, 1e-5, 0.5, 10.0], wd=10.0).tolist()
    [True, True, False, False]
    """
    wd = _positive("wd", wd)
    th = _check_threshold(threshold)
    ww = _as_1d("w", w)
    return ww < th * wd


def stick_fraction(t, w, wd, threshold: float = 0.01,
                   t0: Optional[float] = None, t1: Optional[float] = None) -> float:
    """Fraction of the window during which the bit is stuck.

    Trapezoid-weighted time average of the 0/1 indicator ``stick_mask``: an
    interval counts fully if both end samples are stuck and half if one of
    them is.  The error is at most one sample interval per stick transition.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s].
    w : array_like, shape (n,)
        Bit angular speed [rad/s].
    wd : float
        Angular-speed set-point [rad/s], > 0.
    threshold : float, default 0.01
        Stick threshold as a fraction of ``wd``.
    t0, t1 : float, optional
        Time window [s].

    Returns
    -------
    float
        Stick time fraction in [0, 1].

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 101)
    >>> w = np.where(t < 0.25, 0.0, 10.0)
    >>> round(stick_fraction(t, w, wd=10.0), 3)
    0.245
    """
    wd = _positive("wd", wd)
    th = _check_threshold(threshold)
    tw, ww = _prepare(t, t0, t1, w=w)
    return _time_mean((ww < th * wd).astype(float), tw)


def stick_slip_severity(t, w, t0: Optional[float] = None, t1: Optional[float] = None) -> float:
    """Stick-slip severity ``(max(w) - min(w)) / (2 * mean(w))``.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s].
    w : array_like, shape (n,)
        Bit angular speed [rad/s].
    t0, t1 : float, optional
        Time window [s].

    Returns
    -------
    float
        Dimensionless severity (0 = constant speed; about 1 for full
        stick-slip peaking at twice the mean).  The mean is the trapezoid time
        mean over the window.

    Raises
    ------
    ValueError
        If the mean bit speed in the window is <= 0 (severity undefined).

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 5)
    >>> stick_slip_severity(t, [10.0, 12.0, 10.0, 8.0, 10.0])
    0.2
    """
    tw, ww = _prepare(t, t0, t1, w=w)
    mean = _time_mean(ww, tw)
    if mean <= 0.0:
        raise ValueError(
            f"mean bit speed in the window is {mean} <= 0; stick-slip severity "
            "is undefined"
        )
    return float((ww.max() - ww.min()) / (2.0 * mean))


def stick_onsets(t, w, wd, threshold: float = 0.01,
                 t0: Optional[float] = None, t1: Optional[float] = None) -> np.ndarray:
    """Times at which the bit enters a stick.

    An onset is a transition from not stuck (``w >= threshold*wd``) at one
    sample to stuck (``w < threshold*wd``) at the next; its time is the
    linearly interpolated crossing of ``w = threshold*wd``.  A window that
    starts inside a stick does not count that stick as an onset.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s].
    w : array_like, shape (n,)
        Bit angular speed [rad/s].
    wd : float
        Angular-speed set-point [rad/s], > 0.
    threshold : float, default 0.01
        Stick threshold as a fraction of ``wd``.
    t0, t1 : float, optional
        Time window [s].

    Returns
    -------
    numpy.ndarray of float
        Onset times [s], increasing (possibly empty).

    Examples
    --------
    >>> t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    >>> stick_onsets(t, [10.0, 0.0, 10.0, 10.0, 0.0], wd=10.0).tolist()
    [0.99, 3.99]
    """
    wd = _positive("wd", wd)
    th = _check_threshold(threshold)
    tw, ww = _prepare(t, t0, t1, w=w)
    # not stuck -> stuck  <=>  s = w - th*wd goes from >= 0 to < 0
    s = ww - th * wd
    idx = np.nonzero((s[:-1] >= 0.0) & (s[1:] < 0.0))[0]
    s0 = s[idx]
    s1 = s[idx + 1]
    frac = s0 / (s0 - s1)  # s0 - s1 > 0 here
    return tw[idx] + frac * (tw[idx + 1] - tw[idx])


def stick_slip_period(t, w, wd, threshold: float = 0.01,
                      t0: Optional[float] = None, t1: Optional[float] = None) -> float:
    """Mean interval between consecutive stick onsets.

    Parameters
    ----------
    t, w, wd, threshold, t0, t1
        As for :func:`stick_onsets`.

    Returns
    -------
    float
        Mean stick-slip period [s], or ``float('nan')`` if fewer than two
        stick onsets are found in the window (no periodic stick-slip).

    Examples
    --------
    >>> t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    >>> round(stick_slip_period(t, [10.0, 0.0, 10.0, 10.0, 0.0], wd=10.0), 12)
    3.0
    """
    return _mean_interval(stick_onsets(t, w, wd, threshold=threshold, t0=t0, t1=t1))


def oscillation_period(t, x, t0: Optional[float] = None, t1: Optional[float] = None) -> float:
    """Dominant period of a signal from its upward mean-crossings.

    The mean is the trapezoid time mean over the window; crossing times are
    linearly interpolated.  Use this for smooth drilling, where there is no
    stick and :func:`stick_slip_period` is undefined.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s].
    x : array_like, shape (n,)
        Signal (any units).
    t0, t1 : float, optional
        Time window [s].

    Returns
    -------
    float
        Mean interval between consecutive upward mean-crossings [s], or
        ``float('nan')`` if fewer than two such crossings are found.

    Examples
    --------
    >>> t = np.linspace(0.0, 10.0, 10001)
    >>> round(oscillation_period(t, np.sin(2 * np.pi * t / 2.5)), 6)
    2.5
    """
    tw, xw = _prepare(t, t0, t1, x=x)
    s = xw - _time_mean(xw, tw)
    return _mean_interval(_upward_crossings(tw, s))


def off_bottom_fraction(t, off_bottom, t0: Optional[float] = None,
                        t1: Optional[float] = None) -> float:
    """Fraction of the window during which the bit is off bottom.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s].
    off_bottom : array_like of bool or {0, 1}, shape (n,)
        Off-bottom flag.
    t0, t1 : float, optional
        Time window [s].

    Returns
    -------
    float
        Trapezoid-weighted time fraction in [0, 1].

    Raises
    ------
    ValueError
        Also if the flag has values other than 0/1 (or False/True).

    Examples
    --------
    >>> off_bottom_fraction([0.0, 1.0, 2.0, 3.0, 4.0], [0, 0, 1, 1, 1])
    0.625
    """
    tw, fw = _prepare(t, t0, t1, off_bottom=off_bottom)
    if not np.all((fw == 0.0) | (fw == 1.0)):
        raise ValueError("off_bottom must contain only booleans or 0/1 values")
    return _time_mean(fw, tw)


def mean_rop(t, x_bit, t0: Optional[float] = None, t1: Optional[float] = None) -> float:
    """Mean rate of penetration ``(x_bit(end) - x_bit(start)) / T``.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s].
    x_bit : array_like, shape (n,)
        Bit position [m], positive downward.
    t0, t1 : float, optional
        Time window [s].

    Returns
    -------
    float
        Mean ROP [m/s] (negative if the bit moved up overall).

    Examples
    --------
    >>> round(mean_rop([0.0, 1.0, 2.0], [1.0, 1.01, 1.02]), 12)
    0.01
    """
    tw, xw = _prepare(t, t0, t1, x_bit=x_bit)
    return float((xw[-1] - xw[0]) / (tw[-1] - tw[0]))


def _bit_work(t, wob, tob, w, v_bit, x_bit, t0, t1):
    tw, wobw, tobw, ww, vw, xw = _prepare(
        t, t0, t1, wob=wob, tob=tob, w=w, v_bit=v_bit, x_bit=x_bit
    )
    work = _trapz(tobw * ww, tw) + _trapz(wobw * vw, tw)
    dx = float(xw[-1] - xw[0])
    return work, dx


def mechanical_specific_energy(t, wob, tob, w, v_bit, x_bit, bit_radius,
                               t0: Optional[float] = None,
                               t1: Optional[float] = None) -> float:
    """Mechanical specific energy (Teale 1965, integral form).

    ``MSE = (int TOB*w dt + int WOB*v_bit dt) / (pi * R_b^2 * dx_bit)``

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s].
    wob : array_like, shape (n,)
        Weight on bit [N].
    tob : array_like, shape (n,)
        Torque on bit [N*m].
    w : array_like, shape (n,)
        Bit angular speed [rad/s].
    v_bit : array_like, shape (n,)
        Bit axial velocity [m/s], positive downward.
    x_bit : array_like, shape (n,)
        Bit position [m], positive downward.
    bit_radius : float
        Bit radius R_b [m], > 0.
    t0, t1 : float, optional
        Time window [s].

    Returns
    -------
    float
        MSE [Pa = J/m^3]; ``float('inf')`` if the bit made no progress
        (``dx_bit <= 0``) in the window.

    Examples
    --------
    >>> t = np.linspace(0.0, 10.0, 11)
    >>> c = np.ones_like(t)
    >>> mse = mechanical_specific_energy(t, 1e5 * c, 1e3 * c, 10.0 * c,
    ...                                  0.01 * c, 0.01 * t, bit_radius=0.1)
    >>> round(mse / 1e6, 6)   # WOB/A + TOB*w/(A*v) in MPa
    35.014087
    """
    r = _positive("bit_radius", bit_radius)
    work, dx = _bit_work(t, wob, tob, w, v_bit, x_bit, t0, t1)
    if dx <= 0.0:
        return float("inf")
    return float(work / (math.pi * r * r * dx))


def energy_per_metre(t, wob, tob, w, v_bit, x_bit,
                     t0: Optional[float] = None, t1: Optional[float] = None) -> float:
    """Mechanical work at the bit per metre drilled.

    ``E = (int TOB*w dt + int WOB*v_bit dt) / dx_bit``

    Parameters
    ----------
    t, wob, tob, w, v_bit, x_bit, t0, t1
        As for :func:`mechanical_specific_energy`.

    Returns
    -------
    float
        Energy per metre [J/m]; ``float('inf')`` if ``dx_bit <= 0``.

    Examples
    --------
    >>> t = np.linspace(0.0, 10.0, 11)
    >>> c = np.ones_like(t)
    >>> energy_per_metre(t, 1e5 * c, 1e3 * c, 10.0 * c, 0.01 * c, 0.01 * t)
    1100000.0
    """
    work, dx = _bit_work(t, wob, tob, w, v_bit, x_bit, t0, t1)
    if dx <= 0.0:
        return float("inf")
    return float(work / dx)


def summary(t, w, v_a, v_bit, x_bit, wob, tob, off_bottom, wd, vd, bit_radius,
            alpha: float = 0.5, t0: Optional[float] = None,
            t1: Optional[float] = None, stick_threshold: float = 0.01) -> dict:
    """All metrics for one run in a flat dictionary of Python floats.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s].
    w : array_like, shape (n,)
        Bit angular speed [rad/s].
    v_a : array_like, shape (n,)
        BHA axial velocity [m/s].
    v_bit : array_like, shape (n,)
        Bit axial velocity [m/s].
    x_bit : array_like, shape (n,)
        Bit position [m], positive downward.
    wob, tob : array_like, shape (n,)
        Weight on bit [N] and torque on bit [N*m].
    off_bottom : array_like of bool or {0, 1}, shape (n,)
        Off-bottom flag.
    wd, vd : float
        Angular-speed [rad/s] and axial-velocity [m/s] set-points, > 0.
    bit_radius : float
        Bit radius [m], > 0.
    alpha : float, default 0.5
        SI torsional weight in [0, 1].
    t0, t1 : float, optional
        Time window [s].
    stick_threshold : float, default 0.01
        Stick threshold as a fraction of ``wd``.

    Returns
    -------
    dict
        Keys ``si_bha``, ``si_bit``, ``rms_w``, ``rms_v_bha``, ``rms_v_bit``,
        ``ssi``, ``stick_fraction``, ``stick_period_s``,
        ``max_bit_speed_ratio``, ``min_bit_speed_ratio``,
        ``off_bottom_fraction``, ``rop_mm_s`` [mm/s], ``mse_mpa`` [MPa],
        ``energy_per_m_mj`` [MJ/m], ``osc_period_s`` [s], ``window_s`` [s].
        ``stick_period_s`` and ``osc_period_s`` may be NaN; ``mse_mpa`` and
        ``energy_per_m_mj`` are ``inf`` if the bit made no progress.  Use
        :func:`to_jsonable` before ``json.dumps(..., allow_nan=False)``.

    Raises
    ------
    ValueError
        On any invalid input, including a non-positive mean bit speed (SSI
        undefined).

    Examples
    --------
    >>> t = np.linspace(0.0, 10.0, 101)
    >>> c = np.ones_like(t)
    >>> s = summary(t, 10.0 * c, 0.01 * c, 0.01 * c, 0.01 * t, 1e5 * c, 1e3 * c,
    ...             0 * c, wd=10.0, vd=0.01, bit_radius=0.1)
    >>> s["si_bha"], s["stick_fraction"], round(s["rop_mm_s"], 9)
    (0.0, 0.0, 10.0)
    """
    wd = _positive("wd", wd)
    vd = _positive("vd", vd)
    _positive("bit_radius", bit_radius)
    _check_alpha(alpha)
    _check_threshold(stick_threshold)
    tw, ww = _prepare(
        t, t0, t1, w=w, v_a=v_a, v_bit=v_bit, x_bit=x_bit, wob=wob, tob=tob,
        off_bottom=off_bottom,
    )[:2]
    kw = dict(t0=t0, t1=t1)
    out = {
        "si_bha": smoothness_index(t, w, v_a, wd, vd, alpha=alpha, **kw),
        "si_bit": smoothness_index(t, w, v_bit, wd, vd, alpha=alpha, **kw),
        "rms_w": rms_deviation(t, w, wd, **kw),
        "rms_v_bha": rms_deviation(t, v_a, vd, **kw),
        "rms_v_bit": rms_deviation(t, v_bit, vd, **kw),
        "ssi": stick_slip_severity(t, w, **kw),
        "stick_fraction": stick_fraction(t, w, wd, threshold=stick_threshold, **kw),
        "stick_period_s": stick_slip_period(t, w, wd, threshold=stick_threshold, **kw),
        "max_bit_speed_ratio": float(ww.max() / wd),
        "min_bit_speed_ratio": float(ww.min() / wd),
        "off_bottom_fraction": off_bottom_fraction(t, off_bottom, **kw),
        "rop_mm_s": mean_rop(t, x_bit, **kw) * 1e3,
        "mse_mpa": mechanical_specific_energy(
            t, wob, tob, w, v_bit, x_bit, bit_radius, **kw) / 1e6,
        "energy_per_m_mj": energy_per_metre(t, wob, tob, w, v_bit, x_bit, **kw) / 1e6,
        "osc_period_s": oscillation_period(t, w, **kw),
        "window_s": float(tw[-1] - tw[0]),
    }
    return {k: float(v) for k, v in out.items()}


def to_jsonable(d: dict) -> dict:
    """Copy of ``d`` with NaN/inf floats replaced by ``None``.

    Numpy scalars are converted to Python scalars; nested dicts, lists and
    tuples are processed recursively (tuples become lists).  The result can
    be serialised with ``json.dumps(..., allow_nan=False)``.

    Parameters
    ----------
    d : dict
        E.g. the output of :func:`summary`.

    Returns
    -------
    dict

    Examples
    --------
    >>> to_jsonable({"a": 1.5, "b": float("nan"), "c": float("inf")})
    {'a': 1.5, 'b': None, 'c': None}
    """
    if not isinstance(d, dict):
        raise ValueError(f"to_jsonable expects a dict, got {type(d).__name__}")
    return _jsonable(d)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_jsonable(v) for v in obj.tolist()]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)) or isinstance(obj, Real):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj
