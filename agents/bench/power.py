"""The power of the benchmark's paired comparisons, from a benchmark's runs: how many
seeded starts ``K`` per cell a held-out set of ``S`` scenarios needs to resolve a given
relative difference between two controllers.

**Model.**  For controllers ``a`` and ``b`` on scenario ``s`` the per-start paired
difference is ``d_sk = log SI_b(s, k) - log SI_a(s, k)``: start ``k`` is the same state
for both (:func:`agents.bench.protocol.perturbed_start`), and a pool of training seeds
enters with its seeds' mean SI at start ``k`` (:func:`pools`).  Within a scenario the
``d_sk`` vary from start to start with standard deviation ``sigma_s``; the set's
estimate of the log-ratio is the mean over its ``S`` scenarios of each scenario's
statistic over its ``K`` starts, so its standard error is ``sigma / sqrt(S K)`` with
``sigma`` the root mean square of the ``sigma_s`` (:func:`planning_sigma`): every
scenario weighted alike on a log scale, as the geometric aggregation over scenarios
(``agents.bench.stats`` ``agg="geo"``, :data:`agents.bench.protocol.HELD_OUT_2_AGGREGATE`)
weighs them; an arithmetic mean over scenarios of very different SI levels resolves less.  For the
mean over starts ``sigma_s`` is the sample SD of the ``d_sk``; for the interquartile
mean it is the Tukey--McLaughlin SD of a trimmed mean (:func:`trimmed_sd`).  A
two-sided level-``alpha`` test of "no difference" against a true ratio ``1 + delta``
has power ``Phi(D / se - z) + Phi(-D / se - z)``, ``D = |log(1 + delta)|``,
``z = z_{1 - alpha/2}`` (:func:`power`).

What ``K`` buys: the benchmark's intervals cover the start-to-start variation (the
scenarios are a fixed, pre-registered set), and so does this power.  ``K`` does not
reduce the seed-to-seed variation of a training configuration (more training seeds do):
:func:`pair_table` reports the SD over a pool's seeds of their log-ratios beside it.
"""

from __future__ import annotations

import math
import re
from statistics import NormalDist

import numpy as np

#: the IQM's trimming proportion on each side (``agents.bench.stats.iqm``: floor(n / 4))
TRIM = 0.25
#: the smallest K the tables give: a bootstrap interval needs two starts
MIN_STARTS = 2
_SEED_SUFFIX = re.compile(r"^(?P<base>.+)_s(?P<n>\d+)$")


def _z(p: float) -> float:
    return NormalDist().inv_cdf(p)


def kept(starts: int, stat: str = "mean") -> int:
    """How many of ``starts`` values the statistic averages: all for the mean, ``n - 2
    floor(n / 4)`` for the IQM."""
    if stat not in ("mean", "iqm"):
        raise ValueError(f"stat must be 'mean' or 'iqm', got {stat!r}")
    return starts - 2 * (starts // 4 if stat == "iqm" else 0)


def power(delta: float, sigma: float, n_scenarios: int, starts: int,
          alpha: float = 0.05, df: int | None = None) -> float:
    """The power of the two-sided level-``alpha`` paired test of a set of
    ``n_scenarios`` scenarios x ``starts`` starts against a true relative difference
    ``delta`` (ratio ``1 + delta``; ``-0.1``: ``b`` 10 % below ``a``), the per-start
    paired log-ratios having SD ``sigma``: the normal approximation, or with ``df`` the
    shifted-t one (``sigma`` estimated with ``df`` degrees of freedom)."""
    if not (delta > -1.0 and sigma >= 0.0 and n_scenarios >= 1 and starts >= 1
            and 0.0 < alpha < 1.0 and (df is None or df >= 1)):
        raise ValueError(f"power: need delta > -1, sigma >= 0, n_scenarios >= 1, starts >= 1, "
                         f"0 < alpha < 1, df >= 1; got {delta}, {sigma}, {n_scenarios}, "
                         f"{starts}, {alpha}, {df}")
    d = abs(math.log1p(delta))
    if sigma == 0.0:
        return 1.0 if d > 0 else alpha
    x = d / (sigma / math.sqrt(n_scenarios * starts))
    if df is None:
        nd = NormalDist()
        z = nd.inv_cdf(1.0 - alpha / 2.0)
        return nd.cdf(x - z) + nd.cdf(-x - z)
    from scipy.stats import t

    q = float(t.ppf(1.0 - alpha / 2.0, df))
    return float(t.cdf(x - q, df) + t.cdf(-x - q, df))


def set_df(n_scenarios: int, starts: int, stat: str = "mean") -> int:
    """Degrees of freedom of a set's SD estimate: ``S (h - 1)``, ``h`` = :func:`kept`."""
    return n_scenarios * (kept(starts, stat) - 1)


def required_starts(delta: float, sigma: float, n_scenarios: int, target: float = 0.8,
                    alpha: float = 0.05, stat: str | None = None,
                    k_max: int = 100_000) -> int:
    """The smallest ``K >= MIN_STARTS`` whose :func:`power` reaches ``target`` (with
    ``stat``: the shifted-t power at the set's own :func:`set_df`; a trimmed statistic
    keeps fewer starts, so its t is wider); a ``ValueError`` if ``k_max`` starts do not
    (``delta = 0``: never)."""
    if not 0.0 < target < 1.0:
        raise ValueError(f"target power must be in (0, 1), got {target}")
    k = MIN_STARTS
    d = abs(math.log1p(delta))
    if d > 0 and sigma > 0:  # start at the one-tail normal closed form
        n = ((_z(1.0 - alpha / 2.0) + _z(target)) * sigma / d) ** 2
        k = max(MIN_STARTS, math.ceil(n / n_scenarios) - 1)

    def pw(k):
        if stat is None:
            return power(delta, sigma, n_scenarios, k, alpha)
        df = set_df(n_scenarios, k, stat)
        return power(delta, sigma, n_scenarios, k, alpha, df) if df >= 1 else 0.0

    while pw(k) < target:
        k += 1
        if k > k_max:
            raise ValueError(f"more than {k_max} starts needed for delta {delta}")
    return k


def detectable(sigma: float, n_scenarios: int, starts: int, target: float = 0.8,
               alpha: float = 0.05) -> float:
    """The relative decrease ``b`` below ``a`` (a positive fraction) that the set resolves
    with power ``target`` (one-tail closed form: ``1 - exp(-(z_{1-alpha/2} + z_target)
    se)``)."""
    se = sigma / math.sqrt(n_scenarios * starts)
    return -math.expm1(-(_z(1.0 - alpha / 2.0) + _z(target)) * se)


def trim_failure(starts: int, rate: float) -> float:
    """The probability that more than ``floor(K / 4)`` of a cell's ``K`` starts land in a
    rare regime of probability ``rate`` per start (binomial): the chance that the IQM's
    trim does not hold such a tail out of a cell."""
    from scipy.stats import binom

    return float(binom.sf(starts // 4, starts, rate))


def trimmed_sd(x, prop: float = TRIM) -> float:
    """The Tukey--McLaughlin standard deviation of the ``prop``-trimmed mean of ``x``
    (``g = floor(prop n)`` values cut from each end, as :func:`agents.bench.stats.iqm`):
    ``s_w n / h``, ``s_w`` the SD of ``x`` winsorised at ``g``, ``h = n - 2 g``, so that
    the trimmed mean's standard error is ``trimmed_sd / sqrt(n)``; the plain sample SD
    when ``g = 0``.  NaN for fewer than two values."""
    x = np.sort(np.asarray(x, dtype=float).ravel())
    n = x.size
    if n < 2:
        return math.nan
    g = int(math.floor(prop * n + 1e-9))
    h = n - 2 * g
    if g:
        x = np.clip(x, x[g], x[n - g - 1])
    return float(np.std(x, ddof=1) * n / h)


def pools(names) -> dict[str, list[str]]:
    """Controller name -> its members: ``X`` with ``X_s1``, ``X_s2``, ... (the shipped
    policies' seed names) when ``X`` is among ``names``; every other name alone."""
    names = list(dict.fromkeys(names))
    out: dict[str, list[str]] = {n: [n] for n in names}
    for n in names:
        m = _SEED_SUFFIX.match(n)
        if m and m["base"] in out:
            out[m["base"]].append(n)
            del out[n]
    return out


def per_start(runs: list[dict], members: list[str], scenario: str) -> np.ndarray:
    """SI (BHA) of ``members`` (a pool's seeds) on ``scenario``: shape ``(len(members),
    K)``, columns in start (seed) order; a ``ValueError`` if the members' starts differ."""
    rows = []
    for m in members:
        rs = sorted((r for r in runs if r["controller"] == m and r["scenario"] == scenario),
                    key=lambda r: int(r["seed"]))
        rows.append(([int(r["seed"]) for r in rs], [float(r["si_bha"]) for r in rs]))
    if not rows or not rows[0][0] or any(s != rows[0][0] for s, _ in rows):
        raise ValueError(f"{', '.join(members)} on {scenario!r}: no runs, or not the same "
                         "starts")
    return np.array([v for _, v in rows])


def log_ratios(runs: list[dict], a: list[str], b: list[str], scenario: str) -> np.ndarray:
    """The per-start paired ``log SI_b - log SI_a`` on ``scenario`` (pools: their seeds'
    mean SI at each start)."""
    xa, xb = per_start(runs, a, scenario), per_start(runs, b, scenario)
    if xa.shape[1] != xb.shape[1]:
        raise ValueError(f"{scenario!r}: {a[0]} has {xa.shape[1]} starts, {b[0]} "
                         f"{xb.shape[1]}")
    return np.log(xb.mean(axis=0)) - np.log(xa.mean(axis=0))


def planning_sigma(diffs: list[np.ndarray], stat: str = "mean") -> tuple[float, int]:
    """The pooled per-start SD over scenarios (RMS of each scenario's SD: the sample SD
    for ``stat = "mean"``, :func:`trimmed_sd` for ``"iqm"``) and its degrees of freedom
    (``sum(h_s - 1)``, ``h_s`` the starts a scenario's statistic keeps)."""
    if stat not in ("mean", "iqm"):
        raise ValueError(f"stat must be 'mean' or 'iqm', got {stat!r}")
    sds, df = [], 0
    for d in diffs:
        sds.append(trimmed_sd(d) if stat == "iqm" else float(np.std(d, ddof=1)))
        df += kept(len(d), stat) - 1
    return float(math.sqrt(np.mean(np.square(sds)))), df


def sigma_upper(sigma: float, df: int, level: float = 0.8) -> float:
    """One-sided upper ``level`` confidence limit of an SD estimated with ``df`` degrees
    of freedom (``sigma sqrt(df / chi2_{1-level}(df))``): the conservative planning SD."""
    from scipy.stats import chi2

    return float(sigma * math.sqrt(df / chi2.ppf(1.0 - level, df))) if df > 0 else math.nan


def _scenarios(runs: list[dict], part: str) -> list[str]:
    want = {"held": (True,), "suite": (False,), "all": (True, False)}[part]
    return list(dict.fromkeys(r["scenario"] for r in runs if bool(r["held_out"]) in want))


def cell_iqm_means(runs: list[dict], members: list[str], scenarios: list[str]) -> float:
    """The mean over ``scenarios`` of the IQM over a pool's seeds x starts (the
    leaderboard's IQM row)."""
    from agents.bench.stats import iqm

    return float(np.mean([iqm(per_start(runs, members, s).ravel()) for s in scenarios]))


def default_pairs(runs: list[dict], part: str = "held") -> list[tuple[str, str]]:
    """The comparisons the benchmark's claims make: every RL pool (or single policy)
    against each of the two best non-oracle classical controllers by the ``part``'s IQM
    (:func:`cell_iqm_means`), and the best classical controller against the next best."""
    from agents.controllers import registry

    scen = _scenarios(runs, part) or _scenarios(runs, "all")
    groups = pools(r["controller"] for r in runs)
    kind = {r["controller"]: r["kind"] for r in runs}

    def oracle(n):
        return bool(getattr(registry.REGISTRY.get(n), "oracle", False))

    score = {g: cell_iqm_means(runs, ms, scen) for g, ms in groups.items()}
    cl = sorted((g for g in groups if kind[g] != "rl" and not oracle(g)), key=score.get)
    rl = sorted((g for g in groups if kind[g] == "rl"), key=score.get)
    out = [(c, g) for g in rl for c in cl[:2]]
    if len(cl) > 1:
        out.append((cl[0], cl[1]))
    return out


def pair_table(runs: list[dict], pairs: list[tuple[str, str]], part: str = "all",
               n_scenarios: int = 12, deltas=(0.05, 0.10, 0.20), target: float = 0.8,
               alpha: float = 0.05, starts: int | None = None) -> list[dict]:
    """Per pair ``(a, b)`` (pools expanded, :func:`pools`): the scenarios of ``part``
    (``held``, ``suite``, ``all``) the SD is estimated on, the observed mean log-ratio
    and its relative difference, the pooled per-start SD for the mean and for the IQM
    with its upper 80 % limit, the SD over the pools' seeds of their mean log-ratios,
    and for each statistic and each ``delta`` the ``K`` a set of ``n_scenarios`` needs
    (from the upper limit: a conservative K) and, with ``starts``, the decrease it
    resolves at that K."""
    groups = pools(r["controller"] for r in runs)
    scen = _scenarios(runs, part)
    if not scen:
        raise ValueError(f"no {part!r} scenarios in the runs")
    out = []
    for a, b in pairs:
        for n in (a, b):
            if n not in groups:
                raise ValueError(f"controller {n!r} is not in the runs (pools: "
                                 + ", ".join(groups) + ")")
        ma, mb = groups[a], groups[b]
        diffs = [log_ratios(runs, ma, mb, s) for s in scen]
        row = {"a": a, "b": b, "a_seeds": len(ma), "b_seeds": len(mb), "part": part,
               "scenarios": len(scen), "starts_today": len(diffs[0]),
               "log_ratio": float(np.mean([d.mean() for d in diffs]))}
        row["rel_diff"] = math.expm1(row["log_ratio"])
        seeds = [float(np.mean([log_ratios(runs, ma, [x], s).mean() for s in scen]))
                 for x in mb]
        row["seed_sd"] = float(np.std(seeds, ddof=1)) if len(seeds) > 1 else math.nan
        for stat in ("mean", "iqm"):
            sig, df = planning_sigma(diffs, stat)
            up = sigma_upper(sig, df)
            row[f"sigma_{stat}"], row[f"sigma_{stat}_ucl"], row[f"df_{stat}"] = sig, up, df
            plan = up if math.isfinite(up) else sig
            for dl in deltas:
                row[f"K_{stat}_{dl:g}"] = required_starts(-dl, plan, n_scenarios, target, alpha,
                                                          stat)
            if starts is not None:
                row[f"resolves_{stat}"] = detectable(plan, n_scenarios, starts, target, alpha)
        out.append(row)
    return out


def read_runs(path) -> list[dict]:
    """A benchmark's ``runs.csv`` as dicts (``si_bha`` float, ``seed`` int, ``held_out``
    bool); the rows whose status is not ``ok`` are left out."""
    import csv

    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            missing = {"controller", "kind", "scenario", "held_out", "si_bha", "seed"} - set(r)
            if missing:
                raise ValueError(f"{path}: not a benchmark runs.csv (no column "
                                 f"{sorted(missing)[0]!r})")
            if r.get("status", "ok") != "ok":
                continue
            rows.append(dict(r, si_bha=float(r["si_bha"]), seed=int(r["seed"]),
                             held_out=r["held_out"] in ("True", "true", "1")))
    return rows
