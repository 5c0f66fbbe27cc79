"""The benchmark's statistics: interquartile mean, stratified percentile-bootstrap
intervals (the starts resampled within each scenario), paired relative differences and
ranks that tie overlapping intervals.

The intervals are ``scipy.stats.bootstrap`` (percentile, :data:`N_RESAMPLES` resamples,
seed :data:`BOOTSTRAP_SEED`) with one sample per stratum; the IQM is
``scipy.stats.trim_mean(x, 0.25)``'s value computed on sorted arrays so that it
vectorises over the bootstrap's resamples.  (rliable's ``get_interval_estimates`` draws
its own stratified resamples with its own generator, so its intervals differ from the
published ones in the last digits; the hand-written statistic keeps them identical.)
"""

from __future__ import annotations

import math

import numpy as np

#: bootstrap resamples and the seed of every interval (the tables are reproducible)
N_RESAMPLES = 9999
BOOTSTRAP_SEED = 12345
CONFIDENCE = 0.95


def iqm(values) -> float:
    """Interquartile mean (rliable's IQM): the mean of the values left after dropping
    ``floor(n / 4)`` of the lowest and of the highest (``scipy.stats.trim_mean(x,
    0.25)``); NaN if any value is NaN or there is none."""
    return float(_iqm(np.asarray(values, dtype=float), axis=-1))


def _iqm(x: np.ndarray, axis: int = -1) -> np.ndarray:
    x = np.sort(np.moveaxis(np.asarray(x, dtype=float), axis, -1), axis=-1)
    n = x.shape[-1]
    if n == 0:
        return np.full(x.shape[:-1], np.nan)
    g = n // 4
    return x[..., g:n - g].mean(axis=-1)


_STATS = {"mean": lambda x, axis=-1: np.mean(x, axis=axis), "iqm": _iqm}


def _strata(strata) -> list[np.ndarray]:
    return [np.asarray(s, dtype=float).ravel() for s in strata]


def point(strata, stat: str = "mean") -> float:
    """The statistic of stratified data: the mean over the strata (scenarios) of each
    stratum's ``stat`` (``"mean"`` or ``"iqm"``) over its values (starts)."""
    xs = _strata(strata)
    if not xs or any(x.size == 0 for x in xs):
        return math.nan
    return float(np.mean([_STATS[stat](x) for x in xs]))


def bootstrap_ci(strata, stat: str = "mean") -> tuple[float, float]:
    """95 % percentile bootstrap interval of :func:`point` (``stat`` over the starts of
    each stratum, averaged over the strata), resampling the starts within each stratum
    (``scipy.stats.bootstrap`` with one sample per stratum, :data:`N_RESAMPLES`, seed
    :data:`BOOTSTRAP_SEED`).  Degenerate cases: all values equal -> ``(v, v)``; a NaN
    value, an empty stratum or a stratum of one value (``K = 1``: no start-to-start
    information) -> ``(nan, nan)``."""
    xs = _strata(strata)
    if not xs or any(x.size < 2 for x in xs) or any(not np.all(np.isfinite(x)) for x in xs):
        return math.nan, math.nan
    allv = np.concatenate(xs)
    if np.all(allv == allv[0]):
        v = point(xs, stat)
        return v, v
    from scipy import stats

    f = _STATS[stat]

    def statistic(*samples, axis=-1):
        return np.mean([f(s, axis=axis) for s in samples], axis=0)

    res = stats.bootstrap(tuple(xs), statistic, n_resamples=N_RESAMPLES, vectorized=True,
                          axis=-1, confidence_level=CONFIDENCE, method="percentile",
                          rng=np.random.default_rng(BOOTSTRAP_SEED))
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    v = point(xs, stat)  # percentile ends can miss the point by rounding when tight
    return min(lo, v), max(hi, v)


def relative_difference_ci(a_strata, b_strata) -> tuple[float, float, float]:
    """``mean(b) / mean(a) - 1`` (stratified means as in :func:`point`) and its 95 %
    bootstrap interval, *paired*: start ``k`` of a scenario is the same start state for
    every controller (:func:`perturbed_start` does not depend on the controller), so
    the same start indices are drawn for ``a`` and ``b`` within each scenario.
    Strata of unequal lengths fall back to independent resampling of ``a`` and ``b``.
    ``(value, lo, hi)``; NaN where undefined (see :func:`bootstrap_ci`)."""
    xa, xb = _strata(a_strata), _strata(b_strata)
    if len(xa) != len(xb) or not xa:
        return math.nan, math.nan, math.nan
    ma, mb = point(xa), point(xb)
    if not (math.isfinite(ma) and math.isfinite(mb)) or ma == 0.0:
        return math.nan, math.nan, math.nan
    v = mb / ma - 1.0
    if any(a.size < 2 or b.size < 2 for a, b in zip(xa, xb)):
        return v, math.nan, math.nan
    from scipy import stats

    paired = all(a.size == b.size for a, b in zip(xa, xb))
    if paired:
        data = tuple(np.stack([a, b]) for a, b in zip(xa, xb))  # (2, K): columns resampled

        def statistic(*samples, axis=-1):
            m = np.mean([s.mean(axis=axis) for s in samples], axis=0)  # (2, B)
            return m[1] / m[0] - 1.0
    else:
        n = len(xa)
        data = tuple(xa) + tuple(xb)

        def statistic(*samples, axis=-1):
            m_a = np.mean([s.mean(axis=axis) for s in samples[:n]], axis=0)
            m_b = np.mean([s.mean(axis=axis) for s in samples[n:]], axis=0)
            return m_b / m_a - 1.0
    if all(np.all(d == d.ravel()[0]) for d in data):
        return v, v, v
    res = stats.bootstrap(data, statistic, n_resamples=N_RESAMPLES, vectorized=True,
                          axis=-1, confidence_level=CONFIDENCE, method="percentile",
                          rng=np.random.default_rng(BOOTSTRAP_SEED))
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return v, min(lo, v), max(hi, v)


def overlap_ranks(items: list[tuple[float, float, float]]) -> list[tuple[int, bool]]:
    """Ranks of ``(value, lo, hi)`` items, lower is better: items whose intervals
    overlap, directly or through a chain of overlapping intervals, form one group and
    share its rank (competition ranking: 1 + the number of items in better groups);
    the flag is True for a shared (tied) rank.  A missing interval (NaN) counts as the
    point; a NaN value ranks last, alone."""
    n = len(items)
    iv = []
    for v, lo, hi in items:
        if not math.isfinite(v):
            iv.append(None)
        else:
            iv.append((lo if math.isfinite(lo) else v, hi if math.isfinite(hi) else v))
    parent = list(range(n))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if iv[i] is not None and iv[j] is not None and \
                    iv[i][0] <= iv[j][1] and iv[j][0] <= iv[i][1]:
                parent[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    order = sorted(groups.values(), key=lambda g: min(
        (items[i][0] for i in g if iv[i] is not None), default=math.inf))
    out: list[tuple[int, bool]] = [(0, False)] * n
    rank = 1
    for g in order:
        for i in g:
            out[i] = (rank, len(g) > 1)
        rank += len(g)
    return out


def fmt_ci(v: float, lo: float, hi: float, spec: str = ".3f") -> str:
    """``0.326 [0.301, 0.352]``; the point alone when the interval is undefined."""
    if not (isinstance(v, (int, float)) and math.isfinite(v)):
        return "–"
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return format(v, spec)
    return f"{format(v, spec)} [{format(lo, spec)}, {format(hi, spec)}]"




def _fmt(v, spec=".3f"):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return format(v, spec)
