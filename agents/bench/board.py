"""The leaderboard's data: per controller its cells, its suite and held-out statistics
of SI (BHA) (mean and IQM with bootstrap intervals), ranks that tie overlapping
intervals, the pooled rows of RL policies trained by one configuration with several
seeds, and the ROP rule.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from agents.bench.protocol import HELD_OUT_2_AGGREGATE, HELD_OUT_2_STATISTIC, held_out_2_names
from agents.bench.runs import aggregate
from agents.bench.stats import bootstrap_ci, overlap_ranks, paired_groups, point
from agents.controllers import registry

def _per_start(runs: list[dict]) -> dict:
    """controller -> scenario -> that cell's run rows, in start (seed) order."""
    out: dict = {}
    for r in runs:
        out.setdefault(r["controller"], {}).setdefault(r["scenario"], []).append(r)
    for rs in out.values():
        for v in rs.values():
            v.sort(key=lambda r: r["seed"])
    return out


def _stats(cells: dict, names: list[str], key: str = "si_bha", agg: str = "mean") -> dict:
    """Mean and IQM with their intervals over ``names`` x starts (stratified by
    scenario, the scenarios combined by ``agg``: arithmetic ``mean`` or geometric
    ``geo``); NaN when a scenario is missing or a value is not finite."""
    nan = {"mean": math.nan, "lo": math.nan, "hi": math.nan, "iqm": math.nan,
           "iqm_lo": math.nan, "iqm_hi": math.nan, "n": 0, "strata": []}
    if not names or any(n not in cells for n in names):
        return nan
    strata = [[r[key] for r in cells[n]] for n in names]
    if not all(math.isfinite(v) for s in strata for v in s):
        return dict(nan, n=sum(map(len, strata)), strata=strata)
    lo, hi = bootstrap_ci(strata, "mean", agg)
    qlo, qhi = bootstrap_ci(strata, "iqm", agg)
    return {"mean": point(strata, "mean", agg), "lo": lo, "hi": hi,
            "iqm": point(strata, "iqm", agg),
            "iqm_lo": qlo, "iqm_hi": qhi, "n": sum(map(len, strata)), "strata": strata}


def start_strata(cells: dict, names: list[str], key: str = "si_bha") -> list[np.ndarray] | None:
    """Per scenario of ``names`` the cell's values as a ``(members, starts)`` array (a
    pooled row: its seeds at each start; a single controller: one row), columns in start
    order: the strata of a paired comparison
    (:func:`agents.bench.stats.relative_difference_ci`).  None when a scenario is
    missing, a value is not finite or the members' starts differ."""
    out = []
    for n in names:
        by: dict[int, list[float]] = {}
        for r in cells.get(n, ()):
            by.setdefault(int(r.get("start", r["seed"])), []).append(float(r[key]))
        cols = [by[k] for k in sorted(by)]
        if not cols or len({len(c) for c in cols}) != 1:
            return None
        x = np.array(cols).T
        if not np.all(np.isfinite(x)):
            return None
        out.append(x)
    return out


def held_out_2_stats(cells: dict, names: list[str]) -> dict:
    """The second held-out set's statistics: IQM and mean over the starts, combined over
    the scenarios by :data:`HELD_OUT_2_AGGREGATE`, with their intervals (:func:`_stats`),
    and the paired strata (:func:`start_strata`, None when incomplete)."""
    return dict(_stats(cells, names, agg=HELD_OUT_2_AGGREGATE),
                by_start=start_strata(cells, names) if names else None)


def _sidecar(entry) -> dict:
    path = entry.kwargs.get("path") if entry is not None else None
    if not path:
        return {}
    try:
        meta = json.loads(Path(path).with_suffix(".json").read_text())
    except (OSError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def seed_group(entry) -> str | None:
    """The training configuration an RL policy is one seed of: its sidecar's
    ``seed_group`` if set, else the stem of its ``config`` file (what
    ``scripts/ship_policy.py`` records: policies trained by the same config file with
    different seeds share it), or None."""
    if entry is None or entry.kind != "rl":
        return None
    meta = _sidecar(entry)
    g = meta.get("seed_group")
    if not (isinstance(g, str) and g) and isinstance(meta.get("config"), str):
        g = Path(meta["config"]).stem
    return g if isinstance(g, str) and g else None


def pooled_rows(rows: list[dict], runs: list[dict], group_of=None
                ) -> tuple[list[dict], list[dict], dict]:
    """The seed groups of two or more policies (``group_of(controller name)``, default
    :func:`seed_group` of its registry entry) as one more controller each,
    ``<group> (N seeds)``, whose cells pool the members' runs (seeds x starts per
    scenario): ``(rows, runs, {pooled name: member names})`` to append."""
    if group_of is None:
        group_of = lambda c: seed_group(registry.REGISTRY.get(c))  # noqa: E731
    members: dict[str, list[str]] = {}
    for ctrl in dict.fromkeys(r["controller"] for r in rows):
        g = group_of(ctrl)
        if g is not None:
            members.setdefault(g, []).append(ctrl)
    new_rows, new_runs, groups = [], [], {}
    for g, ms in members.items():
        if len(ms) < 2:
            continue
        name = f"{g} ({len(ms)} seeds)"
        groups[name] = ms
        pooled = [dict(r, controller=name, start=r["seed"]) for m in ms for r in runs
                  if r["controller"] == m]
        # seeds x starts: a start index that stays unique within the pooled cell
        for k, r in enumerate(pooled):
            r["seed"] = k
        new_runs += pooled
        new_rows += aggregate(pooled)
    return new_rows, new_runs, groups


def training_seeds(entry) -> int | None:
    """How many training runs (seeds) stand behind an RL policy: the sidecar's
    ``training_seeds`` (a list) if it has one, else 1 (one run, its ``seed``); None for
    a classical controller."""
    if entry.kind != "rl":
        return None
    path = entry.kwargs.get("path")
    if path:
        side = Path(path).with_suffix(".json")
        try:
            meta = json.loads(side.read_text())
        except (OSError, ValueError):
            meta = {}
        seeds = meta.get("training_seeds")
        if isinstance(seeds, list) and seeds:
            return len(seeds)
    return 1


def leaderboard(rows: list[dict], scenarios: list[tuple], runs: list[dict] | None = None,
                group_of=None) -> dict:
    """The ranking: per controller its critical-scenario row (means over the starts),
    its cells' per-start values, and the suite and held-out statistics of SI (BHA)
    (:func:`_stats`: mean and IQM over scenarios x starts with 95 % bootstrap
    intervals).  Ranked by the suite mean, controllers whose suite intervals overlap
    sharing a rank (:func:`agents.bench.stats.overlap_ranks`); the held-out ranks likewise.
    RL policies that are seeds of one training configuration (``group_of``, see
    :func:`pooled_rows`) get a pooled row as well (seeds x starts), which the claims
    use."""
    runs = rows if runs is None else runs
    p_rows, p_runs, groups = pooled_rows(rows, runs, group_of)
    rows, runs = rows + p_rows, runs + p_runs
    in_group = {m: g for g, ms in groups.items() for m in ms}
    by = {}
    for r in rows:
        by.setdefault(r["controller"], {})[r["scenario"]] = r
    cells_all = _per_start(runs)
    suite = [n for n, _, held in scenarios if not held]
    h2 = held_out_2_names()
    held2 = [n for n, _, h in scenarios if h and n in h2]
    if len(held2) != len(h2):  # the second set counts as such only when complete
        held2 = []
    held = [n for n, _, h in scenarios if h and n not in held2]
    ranking = []
    for ctrl, rs in by.items():
        cells = cells_all.get(ctrl, {})
        first = next(iter(rs.values()))
        entry = registry.REGISTRY.get(ctrl)
        d = {"controller": ctrl, "kind": first["kind"], "obs": first["obs"],
             "crit": rs.get("critical"), "rows": rs, "cells": cells,
             "suite": _stats(cells, suite), "held": _stats(cells, held),
             "suite_si_bit": _stats(cells, suite, "si_bit")["mean"],
             "training_seeds": (len(groups[ctrl]) if ctrl in groups else
                                training_seeds(entry) if entry is not None else None),
             "members": groups.get(ctrl), "seed_of": in_group.get(ctrl),
             "oracle": bool(getattr(entry, "oracle", False))}
        d["suite_si_bha"], d["held_si_bha"] = d["suite"]["mean"], d["held"]["mean"]
        if held2:
            d["held2"] = held_out_2_stats(cells, held2)
        ranking.append(d)
    for part in ("suite", "held"):
        rk = overlap_ranks([(d[part]["mean"], d[part]["lo"], d[part]["hi"]) for d in ranking])
        for d, (r, tie) in zip(ranking, rk):
            d[f"{part}_rank"], d[f"{part}_tie"] = r, tie
    n_groups = 0
    if held2:
        gs = paired_groups([d["held2"]["by_start"] or [] for d in ranking],
                           HELD_OUT_2_STATISTIC, agg=HELD_OUT_2_AGGREGATE)
        for d, g in zip(ranking, gs):
            d["held2_group"] = g
            g["leader"] = ranking[g["leader"]]["controller"]
        n_groups = max(g["group"] for g in gs) if gs else 0
    ranking.sort(key=lambda d: (d["suite_rank"], d["suite"]["mean"]
                                if math.isfinite(d["suite"]["mean"]) else math.inf))
    out = {"ranking": ranking, "suite": suite, "held": held, "groups": groups}
    if held2:
        out.update(held2=held2, held2_groups=n_groups, held2_stat=HELD_OUT_2_STATISTIC,
                   held2_agg=HELD_OUT_2_AGGREGATE)
    return out


#: the ROP rule: an entry's mean rate of penetration over a part (suite, held-out) should
#: stay within this fraction of the feed set-point (drilling faster or slower than asked
#: is not the same task); the leaderboard shows the deviation and marks a breach
ROP_TOLERANCE = 0.05


def rop_deviation(d: dict, names: list[str]) -> float:
    """Mean over the scenarios ``names`` of ``ROP / V_d - 1`` (cell means), NaN if a
    cell is missing or not finite."""
    vals = []
    for n in names:
        r = d["rows"].get(n)
        if r is None:
            return math.nan
        v = r.get("rop_mm_s", math.nan) / r.get("vd_mm_s", math.nan) - 1.0
        if not math.isfinite(v):
            return math.nan
        vals.append(v)
    return float(np.mean(vals)) if vals else math.nan



def controller_rows(board: dict) -> list[dict]:
    """``controllers.csv``: one row per controller, the ranking's statistics."""
    out = []
    for d in board["ranking"]:
        r = {"controller": d["controller"], "kind": d["kind"], "obs": d["obs"],
             "training_seeds": "" if d["training_seeds"] is None else d["training_seeds"]}
        for part in ("suite", "held"):
            s = d[part]
            r.update({f"{part}_rank": d[f"{part}_rank"], f"{part}_tie": d[f"{part}_tie"],
                      f"{part}_n": s["n"], f"{part}_si_bha": s["mean"],
                      f"{part}_si_bha_lo": s["lo"], f"{part}_si_bha_hi": s["hi"],
                      f"{part}_si_bha_iqm": s["iqm"], f"{part}_si_bha_iqm_lo": s["iqm_lo"],
                      f"{part}_si_bha_iqm_hi": s["iqm_hi"]})
        r["suite_si_bit"] = d["suite_si_bit"]
        out.append(r)
    return out


CONTROLLER_COLUMNS = ("controller", "kind", "obs", "training_seeds", *(
    f"{p}_{k}" for p in ("suite", "held") for k in (
        "rank", "tie", "n", "si_bha", "si_bha_lo", "si_bha_hi", "si_bha_iqm", "si_bha_iqm_lo",
        "si_bha_iqm_hi")), "suite_si_bit")


def held_out_2_rows(board: dict) -> list[dict]:
    """The second held-out set per controller (``leaderboard.json``'s ``held_out_2``):
    its group and rank, the primary statistic and the mean with their intervals, and the
    paired relative difference to the group's best row with its p-value; empty without
    the set."""
    if not board.get("held2"):
        return []
    out = []
    for d in board["ranking"]:
        s, g = d["held2"], d["held2_group"]
        out.append({"controller": d["controller"], "statistic": board["held2_stat"],
                    "aggregate": board["held2_agg"],
                    "group": g["group"], "rank": g["rank"], "tie": g["tie"],
                    "leader": g["leader"], "vs_leader": g["value"], "vs_leader_lo": g["lo"],
                    "vs_leader_hi": g["hi"], "p": g["p"], "n": s["n"],
                    **{k: s[k] for k in ("iqm", "iqm_lo", "iqm_hi", "mean", "lo", "hi")}})
    return out
