"""The benchmark's statistics: interquartile mean, stratified percentile-bootstrap
intervals (the starts resampled within each scenario), paired relative differences, ranks
that tie overlapping intervals, and distinguishable groups from Holm-adjusted paired
tests against each group's best row.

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


def _geo(x, axis=0):
    """Geometric mean along ``axis`` (NaN where a value is <= 0)."""
    x = np.asarray(x, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.exp(np.mean(np.log(np.where(x > 0, x, np.nan)), axis=axis))


#: how the strata's (scenarios') statistics are combined: their arithmetic mean, or their
#: geometric mean (each scenario weighted alike on a log scale, whatever its SI level)
_AGGS = {"mean": lambda x, axis=0: np.mean(x, axis=axis), "geo": _geo}


def _strata(strata) -> list[np.ndarray]:
    return [np.asarray(s, dtype=float).ravel() for s in strata]


def point(strata, stat: str = "mean", agg: str = "mean") -> float:
    """The statistic of stratified data: the mean (``agg = "geo"``: the geometric mean)
    over the strata (scenarios) of each stratum's ``stat`` (``"mean"`` or ``"iqm"``) over
    its values (starts)."""
    xs = _strata(strata)
    if not xs or any(x.size == 0 for x in xs):
        return math.nan
    return float(_AGGS[agg]([_STATS[stat](x) for x in xs]))


def bootstrap_ci(strata, stat: str = "mean", agg: str = "mean") -> tuple[float, float]:
    """95 % percentile bootstrap interval of :func:`point` (``stat`` over the starts of
    each stratum, combined over the strata by ``agg``), resampling the starts within each stratum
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
        return _AGGS[agg]([f(s, axis=axis) for s in samples], axis=0)

    res = stats.bootstrap(tuple(xs), statistic, n_resamples=N_RESAMPLES, vectorized=True,
                          axis=-1, confidence_level=CONFIDENCE, method="percentile",
                          rng=np.random.default_rng(BOOTSTRAP_SEED))
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    v = point(xs, stat, agg)  # percentile ends can miss the point by rounding when tight
    return min(lo, v), max(hi, v)


def _by_start(strata) -> list[np.ndarray]:
    """Each stratum as a ``(members, starts)`` array (a 1-D stratum: one member)."""
    out = []
    for x in strata:
        x = np.asarray(x, dtype=float)
        out.append(x.reshape(1, -1) if x.ndim <= 1 else x.reshape(x.shape[0], -1))
    return out


def _paired_bootstrap(xa: list[np.ndarray], xb: list[np.ndarray], stat: str,
                      agg: str = "mean"):
    """``scipy.stats.bootstrap`` of ``stat_b / stat_a - 1`` (the ``stat`` of each
    stratum's values, averaged over the strata), the start columns of ``a``'s and
    ``b``'s ``(members, K)`` strata resampled together; the result object."""
    from scipy import stats

    f = _STATS[stat]
    split = [a.shape[0] for a in xa]
    data = tuple(np.concatenate([a, b]) for a, b in zip(xa, xb))  # columns resampled

    def flat(s):  # (members, ..., K) -> (..., members * K)
        s = np.moveaxis(s, 0, -2)
        return s.reshape(s.shape[:-2] + (-1,))

    def one(s, n):  # a stratum's (members, B, K) resamples -> a's and b's (B,)
        if stat == "mean":  # every member has K values: the mean of the members' means
            m = s.mean(axis=-1)  # (the whole array at once: the rounding of a 1-D pair's)
            return m[:n].mean(axis=0), m[n:].mean(axis=0)
        return f(flat(s[:n]), axis=-1), f(flat(s[n:]), axis=-1)

    def statistic(*samples, axis=-1):
        m_a, m_b = _AGGS[agg]([one(s, n) for s, n in zip(samples, split)], axis=0)
        return m_b / m_a - 1.0

    return stats.bootstrap(data, statistic, n_resamples=N_RESAMPLES, vectorized=True,
                           axis=-1, confidence_level=CONFIDENCE, method="percentile",
                           rng=np.random.default_rng(BOOTSTRAP_SEED))


def _paired_point(xa: list[np.ndarray], xb: list[np.ndarray], stat: str,
                  agg: str = "mean") -> float:
    ma = point([a.ravel() for a in xa], stat, agg)
    mb = point([b.ravel() for b in xb], stat, agg)
    if not (math.isfinite(ma) and math.isfinite(mb)) or ma == 0.0:
        return math.nan
    return mb / ma - 1.0


def relative_difference_ci(a_strata, b_strata, stat: str = "mean", agg: str = "mean"
                           ) -> tuple[float, float, float]:
    """``stat(b) / stat(a) - 1`` (stratified as in :func:`point`) and its 95 % bootstrap
    interval, *paired*: start ``k`` of a scenario is the same start state for every
    controller (:func:`perturbed_start` does not depend on the controller), so the same
    start indices are drawn for ``a`` and ``b`` within each scenario.  A stratum is the
    starts (1-D) or a ``(members, starts)`` array (a pool of training seeds: its column
    ``k`` is its seeds at start ``k``; the statistic is taken over all its values).
    Strata of unequal numbers of starts fall back to independent resampling of ``a``
    and ``b`` (``stat = "mean"``).  ``agg = "geo"``: the strata combined by their
    geometric mean, so the value is the geometric mean over the scenarios of their
    ``stat`` ratios (every scenario weighted alike, whatever its level).  ``(value, lo,
    hi)``; NaN where undefined (see :func:`bootstrap_ci`)."""
    return _relative_difference(_by_start(a_strata), _by_start(b_strata), stat, agg)[:3]


def _relative_difference(xa: list[np.ndarray], xb: list[np.ndarray], stat: str,
                         agg: str = "mean"):
    """:func:`relative_difference_ci` of ``(members, K)`` strata and the bootstrap's
    result object (None where no bootstrap ran)."""
    if len(xa) != len(xb) or not xa:
        return math.nan, math.nan, math.nan, None
    v = _paired_point(xa, xb, stat, agg)
    if not math.isfinite(v):
        return math.nan, math.nan, math.nan, None
    if any(a.shape[1] < 2 or b.shape[1] < 2 for a, b in zip(xa, xb)):
        return v, math.nan, math.nan, None
    if all(np.all(a == a.ravel()[0]) and np.all(b == b.ravel()[0]) for a, b in zip(xa, xb)):
        return v, v, v, None
    if all(a.shape[1] == b.shape[1] for a, b in zip(xa, xb)):
        res = _paired_bootstrap(xa, xb, stat, agg)
    else:
        from scipy import stats

        if stat != "mean" or agg != "mean":
            raise ValueError("unpaired strata: only the mean's interval is defined")
        n = len(xa)
        data = tuple(a.ravel() for a in xa) + tuple(b.ravel() for b in xb)

        def statistic(*samples, axis=-1):
            m_a = np.mean([s.mean(axis=axis) for s in samples[:n]], axis=0)
            m_b = np.mean([s.mean(axis=axis) for s in samples[n:]], axis=0)
            return m_b / m_a - 1.0

        res = stats.bootstrap(data, statistic, n_resamples=N_RESAMPLES, vectorized=True,
                              axis=-1, confidence_level=CONFIDENCE, method="percentile",
                              rng=np.random.default_rng(BOOTSTRAP_SEED))
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return v, min(lo, v), max(hi, v), res


def paired_test(a_strata, b_strata, stat: str = "mean", agg: str = "mean"
                ) -> tuple[float, float, float, float]:
    """:func:`relative_difference_ci` (paired strata only) and the two-sided bootstrap
    p-value of "no difference": ``2 min(#{d* <= 0} + 1, #{d* >= 0} + 1) / (B + 1)``
    (capped at 1) over the ``B`` resampled differences ``d*``, the p-value whose 5 %
    level is the 95 % percentile interval excluding 0.  ``(value, lo, hi, p)``; ``p``
    NaN where the interval is, 1 for identical rows, ``0 < p`` always."""
    xa, xb = _by_start(a_strata), _by_start(b_strata)
    if len(xa) != len(xb) or not xa or any(a.shape[1] != b.shape[1] for a, b in zip(xa, xb)):
        raise ValueError("paired_test: the strata must have the same starts")
    v, lo, hi, res = _relative_difference(xa, xb, stat, agg)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return v, lo, hi, math.nan
    if all(np.array_equal(a, b) for a, b in zip(xa, xb)):
        return v, lo, hi, 1.0
    if res is None:  # every stratum constant: the resampled differences are all v
        return v, lo, hi, 1.0 if v == 0 else 2.0 / (N_RESAMPLES + 1)
    d = np.asarray(res.bootstrap_distribution)
    n = d.size
    p = 2.0 * min(np.count_nonzero(d <= 0) + 1, np.count_nonzero(d >= 0) + 1) / (n + 1)
    return v, lo, hi, float(min(1.0, p))


def holm(pvalues, alpha: float = 0.05) -> list[bool]:
    """Holm's step-down: which of the hypotheses with ``pvalues`` are rejected at
    family-wise level ``alpha`` (the ``i``-th smallest against ``alpha / (m - i)``, ``i``
    from 0, stopping at the first that is not; NaN is never rejected)."""
    p = [math.inf if not math.isfinite(x) else float(x) for x in pvalues]
    order = sorted(range(len(p)), key=lambda i: p[i])
    out = [False] * len(p)
    for j, i in enumerate(order):
        if p[i] > alpha / (len(p) - j):
            break
        out[i] = True
    return out


def paired_groups(rows: list, stat: str = "mean", alpha: float = 0.05,
                  agg: str = "mean") -> list[dict]:
    """Distinguishable groups of rows (lower is better), each row a list of strata with
    the same starts as every other's (:func:`relative_difference_ci`'s paired strata).
    The best remaining row (lowest :func:`point` of ``stat`` and ``agg``) leads a group;
    every other remaining row is tested against it (:func:`paired_test`), Holm-adjusted
    over those tests at ``alpha`` (:func:`holm`); the rows not rejected join the leader's
    group, the rejected ones go on to the next step.  Per row ``{"group", "rank", "tie", "leader",
    "value", "lo", "hi", "p"}``: the group number (1 = the best), the competition rank
    (1 + the number of rows in better groups, shared by the group; ``tie`` when shared),
    the leader's index and the relative difference to it with its interval and raw
    p-value.  A row with a NaN value gets a group of its own, after the others."""
    pts = [point([np.ravel(x) for x in r], stat, agg) if r else math.nan for r in rows]
    remaining = sorted((i for i in range(len(rows)) if math.isfinite(pts[i])),
                       key=lambda i: pts[i])
    out: list[dict] = [{} for _ in rows]
    group, rank = 0, 1
    while remaining:
        group += 1
        lead, others = remaining[0], remaining[1:]
        tests = {i: paired_test(rows[lead], rows[i], stat, agg) for i in others}
        rej = holm([tests[i][3] for i in others], alpha)
        members = [lead] + [i for i, r in zip(others, rej) if not r]
        out[lead] = {"group": group, "leader": lead, "value": 0.0, "lo": 0.0, "hi": 0.0,
                     "p": 1.0}
        for i in members[1:]:
            v, lo, hi, p = tests[i]
            out[i] = {"group": group, "leader": lead, "value": v, "lo": lo, "hi": hi, "p": p}
        for i in members:
            out[i].update(rank=rank, tie=len(members) > 1)
        rank += len(members)
        remaining = [i for i, r in zip(others, rej) if r]
    for i in range(len(rows)):
        if not out[i]:
            group += 1
            out[i] = {"group": group, "leader": i, "value": math.nan, "lo": math.nan,
                      "hi": math.nan, "p": math.nan, "rank": rank, "tie": False}
            rank += 1
    return out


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
