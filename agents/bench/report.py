"""The leaderboard as text: the Markdown tables (ranking, critical scenario, SI per
scenario, best per observation mode), the claims computed from them, the verdict against
open loop, the terminal table and the README's top rows.

The functions take the board (:func:`agents.bench.board.leaderboard`) and the benchmark's
settings ``a`` (the parsed command line: ``env``, ``episode_s``, ``starts``,
``start_extra_s``, ``start_gap_mm``, ``scenarios``).
"""

from __future__ import annotations

import math


from agents.bench.board import ROP_TOLERANCE, rop_deviation
from agents.bench.protocol import HELD_OUT_2_SEED, START_SEED
from agents.bench.stats import BOOTSTRAP_SEED, N_RESAMPLES, _fmt, fmt_ci, relative_difference_ci

def _rop_cell(v: float) -> str:
    if not math.isfinite(v):
        return "–"
    mark = " ✗" if abs(v) > ROP_TOLERANCE else ""
    return f"{100 * v:+.1f} %{mark}".replace("-", "−")


def _rank(d: dict, part: str) -> str:
    if not math.isfinite(d[part]["mean"]):
        return "–"
    return ("=" if d[f"{part}_tie"] else "") + str(d[f"{part}_rank"])


def _ci(s: dict, spec: str = ".3f", key: str = "mean") -> str:
    lo, hi = ("lo", "hi") if key == "mean" else ("iqm_lo", "iqm_hi")
    return fmt_ci(s[key], s[lo], s[hi], spec)


def _pct(v: float, lo: float, hi: float) -> str:
    if not math.isfinite(v):
        return "–"
    s = f"{100 * v:+.0f} %"
    if math.isfinite(lo) and math.isfinite(hi):
        s += f" [{100 * lo:+.0f}, {100 * hi:+.0f}] %"
    return s.replace("-", "−")


def _protocol_line(board: dict, a) -> str:
    rig = "" if a.env == "DrillString-v0" else f"{a.env}: "
    held = board["held"]
    parts = []
    if a.start_gap_mm > 0:
        parts.append(f"the paper's 60 s start with the rock a further U[0, "
                     f"{a.start_gap_mm:g} mm] below the hanging bit, drawn by "
                     f"`default_rng([{START_SEED}, k, 1])`: its own touchdown and "
                     "developed motion")
    else:
        parts.append("the scenario's steady start")
    if a.start_extra_s > 0:
        parts.append(f"advanced a further U[0, {a.start_extra_s:g} s] under the nominal "
                     f"inputs, drawn by `default_rng([{START_SEED}, k])`")
    if a.start_extra_s > 0 or a.start_gap_mm > 0:
        starts = (f"K = {a.starts} seeded start{'s' if a.starts > 1 else ''} per cell (start "
                  f"k: {', '.join(parts)}; the same for every controller)")
    else:
        starts = (f"K = {a.starts} episode{'s' if a.starts > 1 else ''} per cell, all from "
                  "the plain steady start (--start-extra-s 0 --start-gap-mm 0)")
    return (f"{rig}{a.episode_s:g} s episodes, {starts}; SI with the BHA velocity "
            f"(lower is smoother), mean over scenarios x starts with 95 % bootstrap "
            f"intervals [lo, hi] (percentile, {N_RESAMPLES} resamples, seed "
            f"{BOOTSTRAP_SEED}, starts resampled within each scenario: the intervals "
            f"cover the start-to-start variation, not the choice of scenarios). Ranked by "
            f"the suite mean; controllers whose intervals overlap (directly or through a "
            f"chain) share a rank, marked =. Suite: {', '.join(board['suite'])}."
            + (f" Held-out: {len(held)} pre-registered scenarios (per-scenario table)."
               if held else ""))


def markdown(board: dict, a) -> str:
    """The leaderboard as Markdown: the ranking (suite and held-out statistics), the
    critical scenario's figures, SI (BHA) per scenario with intervals, and the claims
    computed from them (:func:`claims`)."""
    r0 = board["ranking"]
    held = board["held"]
    K = a.starts
    ns, nh = len(board["suite"]), len(held)
    head = ["rank", "controller", "kind", "obs", "training seeds",
            f"SI bha, suite ({ns} × {K})", f"SI bit, suite", "ROP − V_d, suite"]
    if held:
        head += ["rank, held-out", f"SI bha, held-out ({nh} × {K})"]
    head += [f"IQM SI bha, {'held-out' if held else 'suite'} (rl)"]
    lines = [_protocol_line(board, a), "",
             "| " + " | ".join(head) + " |",
             "|" + "|".join("---:" if i in (0, 4) or i >= 5 else "---"
                            for i in range(len(head))) + "|"]
    for d in r0:
        ts = d["training_seeds"]
        cells = [_rank(d, "suite"), d["controller"],
                 d["kind"] + (" (oracle)" if d.get("oracle") else ""), d["obs"],
                 "–" if ts is None else f"{ts} (protocol: ≥ 3)" if ts < 3 else str(ts),
                 _ci(d["suite"]), _fmt(d["suite_si_bit"], ".3f"),
                 _rop_cell(rop_deviation(d, board["suite"]))]
        if held:
            cells += [_rank(d, "held"), _ci(d["held"])]
        part = d["held"] if held else d["suite"]
        cells.append(_ci(part, key="iqm") if d["kind"] == "rl" else "–")
        lines.append("| " + " | ".join(cells) + " |")
    # the critical scenario (means over the starts)
    lines += ["", f"Critical scenario (120 rpm, 7 mm/s, absorber start 100 %/100 %), means "
              f"over the {K} start{'s' if K > 1 else ''}:", "",
              "| controller | SI bha | SI bit | SSI | stick % | off-bottom % | ROP mm/s | "
              "energy MJ/m |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for d in r0:
        c = d["crit"]
        if c is None:
            continue
        name = d["controller"]
        if c.get("terminated"):
            name += " (terminated)"
        if c.get("status") == "error":
            name += " (error)"
        lines.append("| " + " | ".join([
            name, fmt_ci(c["si_bha"], c.get("si_bha_lo", math.nan), c.get("si_bha_hi", math.nan)),
            _fmt(c["si_bit"]), _fmt(c["ssi"]), _fmt(100 * c["stick_fraction"], ".1f"),
            _fmt(100 * c["off_bottom_fraction"], ".1f"), _fmt(c["rop_mm_s"], ".2f"),
            _fmt(c["energy_per_m_mj"], ".2f")]) + " |")
    # per-scenario SI bha
    scen = [n for n, _, _ in a.scenarios]
    lines += ["", f"SI bha per scenario, mean [95 % interval] over the {K} start"
              f"{'s' if K > 1 else ''}" + (" (held-out scenarios marked *)" if held else "")
              + ":", "",
              "| controller | " + " | ".join(n + ("*" if n in held else "") for n in scen)
              + " |",
              "|---|" + "---:|" * len(scen)]
    for d in r0:
        cells = []
        for n in scen:
            r = d["rows"].get(n)
            s = fmt_ci(r["si_bha"], r.get("si_bha_lo", math.nan),
                       r.get("si_bha_hi", math.nan)) if r else "–"
            if r and r.get("terminated"):
                s += " (t)"
            cells.append(s)
        lines.append(f"| {d['controller']} | " + " | ".join(cells) + " |")
    lines += ["", f"ROP − V_d: the mean over the suite's scenarios of the rate of penetration "
              f"relative to the feed set-point; ✗ marks an entry outside the ROP rule "
              f"(±{100 * ROP_TOLERANCE:.0f} %), whose SI is then not for the same task."]
    lines += by_observation(board)
    lines += held_out_2(board, a)
    lines += ["", compute_line(board)]
    cl = claims(board)
    if cl:
        lines += ["", "Claims (computed by the benchmark from the tables above):", ""]
        lines += [f"- {c}" for c in cl]
    return "\n".join(lines) + "\n"


#: the start of :func:`compute_line` (machine-dependent: comparisons of pages skip it)
COMPUTE_PREFIX = "Compute per control step"


def compute_line(board: dict) -> str:
    """One Markdown line: per controller (pooled seed groups left out), the CPU time of
    its ``act`` per control step in ms, the mean over its cells (``act_ms`` of the runs:
    MPC's QP solve and observer, a policy's network, a classical law's arithmetic).  A
    figure of this run's machine and load, so it is reported, not ranked or compared."""
    cells = []
    for d in board["ranking"]:
        if d.get("members"):
            continue
        v = [r.get("act_ms", math.nan) for r in d["rows"].values()]
        v = [x for x in v if isinstance(x, float) and math.isfinite(x)]
        if v:
            cells.append(f"{d['controller']} {sum(v) / len(v):.3g}")
    return (f"{COMPUTE_PREFIX} (CPU ms of the controller's `act`, mean over its cells; "
            f"this run's machine, reported, not compared): " + ", ".join(cells) + ".")


OBS_LABELS = {"full": "full (exact state)", "surface": "surface (exact surface signals)",
              "field": "field (noisy surface, MWD telemetry, actuator dynamics)"}


def by_observation(board: dict) -> list[str]:
    """Markdown lines: per observation mode of the board, its best non-oracle classical
    controller and its best RL entry (pooled rows for seed groups), chosen by the
    held-out mean (the suite mean without a held-out set), with their suite and
    held-out means and intervals -- what each information structure costs."""
    r0 = board["ranking"]
    part = "held" if board["held"] else "suite"
    modes = list(dict.fromkeys(d["obs"] for d in r0))
    head = ["observation", "best classical", "suite", "held-out", "best RL", "suite",
            "held-out"]
    lines = ["", f"Best per observation mode (non-oracle classical; RL seed groups pooled; "
                 f"chosen by the {'held-out' if part == 'held' else 'suite'} mean):", "",
             "| " + " | ".join(head) + " |", "|---|---|---:|---:|---|---:|---:|"]
    for m in modes:
        cells = [OBS_LABELS.get(m, m)]
        for kind in ("classical", "rl"):
            ds = [d for d in r0 if d["obs"] == m and (d["kind"] == "rl") == (kind == "rl")
                  and not d.get("oracle") and not d.get("seed_of")]
            b = _best(ds, part)
            cells += (["–", "–", "–"] if b is None else
                      [f"`{b['controller']}`", _ci(b["suite"]),
                       _ci(b["held"]) if board["held"] else "–"])
        lines.append("| " + " | ".join(cells) + " |")
    return lines


#: the project's aim for the RL policies: this far below the best classical controller
#: on the held-out mean SI
AIM = 0.30


def _best(ds: list[dict], part: str):
    ok = [d for d in ds if math.isfinite(d[part]["mean"])]
    return min(ok, key=lambda d: d[part]["mean"]) if ok else None


def _compare(x: dict, y: dict, part: str, label: str) -> tuple[str, tuple]:
    """``x`` against ``y`` on ``part`` (``suite``/``held``): the means, the relative
    difference with its paired bootstrap interval, and whether the intervals separate."""
    sx, sy = x[part], y[part]
    rel = relative_difference_ci(sy["strata"], sx["strata"])
    v, lo, hi = rel
    word = "below" if v < 0 else "above"
    s = (f"{label}: `{x['controller']}` {_ci(sx)} vs `{y['controller']}` {_ci(sy)}; "
         f"`{x['controller']}` is {abs(100 * v):.0f} % {word} (relative difference "
         f"{_pct(v, lo, hi)}, paired bootstrap over the starts).")
    if math.isfinite(sx["hi"]) and math.isfinite(sy["lo"]):
        lower, upper = (x, y) if sx["mean"] <= sy["mean"] else (y, x)
        lo_s, up_s = lower[part], upper[part]
        sep = lo_s["hi"] < up_s["lo"]
        s += (f" The upper end of `{lower['controller']}`'s interval ({lo_s['hi']:.3f}) is "
              + ("below" if sep else "not below")
              + f" the lower end of `{upper['controller']}`'s ({up_s['lo']:.3f}): the "
              + ("intervals are separated." if sep else "intervals overlap."))
    return s, rel


def _lowest_count(board: dict, d: dict, names: list[str]) -> tuple[int, int]:
    r0 = board["ranking"]
    low = sep = 0
    for n in names:
        vals = [(e["rows"][n]["si_bha"], e) for e in r0 if n in e["rows"]
                and math.isfinite(e["rows"][n]["si_bha"])]
        if not vals or n not in d["rows"]:
            continue
        me = d["rows"][n]
        if min(v for v, _ in vals) == me["si_bha"]:
            low += 1
            hi = me.get("si_bha_hi", math.nan)
            others = [e["rows"][n].get("si_bha_lo", math.nan) for v, e in vals if e is not d]
            if math.isfinite(hi) and all(math.isfinite(o) and hi < o for o in others):
                sep += 1
    return low, sep


def claims(board: dict) -> list[str]:
    """The leaderboard's claims, computed: the best RL policy against the best
    classical controller on the held-out set and the suite (relative difference with its
    paired bootstrap interval, and whether the intervals separate), the aim, every other
    policy against the best classical with its observations, on how many scenarios the
    best of each kind is the lowest, the critical point's ROP and energy, and which
    controllers beat open loop there."""
    r0 = board["ranking"]
    # an RL configuration trained with several seeds is judged by its pooled row (seeds
    # x starts), not by its luckiest seed; its members are reported one by one below
    rl = [d for d in r0 if d["kind"] == "rl" and not d.get("seed_of")]
    # an oracle (tunes itself by simulating the scored scenario) is not a rig's
    # controller: the claims are made against the best non-oracle classical controller
    cl = [d for d in r0 if d["kind"] != "rl" and not d.get("oracle")]
    oracles = [d for d in r0 if d.get("oracle")]
    out = []
    if oracles:
        out.append("Oracles (tune themselves by simulating the scenario they are scored on; "
                   "shown as `classical (oracle)`, not compared below as a rig's controller): "
                   + ", ".join(f"`{d['controller']}`" for d in oracles) + ".")
    for d in r0:
        if d.get("members"):
            out.append(f"`{d['controller']}` pools the runs of the {len(d['members'])} "
                       f"training seeds " + ", ".join(f"`{m}`" for m in d["members"])
                       + " (seeds x starts per scenario); its members are ranked too, but "
                       "the RL claims use the pooled row.")
    parts = [("held", "Held-out set")] if board["held"] else []
    parts.append(("suite", "Suite"))
    best_rl = _best(rl, parts[0][0])
    best_cl = _best(cl, parts[0][0])
    if not rl:
        out.append("No RL policy was run: no RL-versus-classical claim.")
    for part, label in parts:
        x, y = _best(rl, part), _best(cl, part)
        if x is None or y is None:
            continue
        s, rel = _compare(x, y, part, f"{label}, best RL against best classical")
        out.append(s)
        if part == "held" and math.isfinite(rel[0]):
            v, lo, hi = rel
            if math.isfinite(hi) and hi <= -AIM:
                verdict_ = "met: the whole interval is at or below"
            elif v <= -AIM:
                verdict_ = ("met by the mean only, not by the whole interval (upper end "
                            + f"{100 * hi:+.0f} %); the interval is not entirely below"
                            .replace("-", "−"))
            else:
                verdict_ = "not met: the mean is above"
            out.append(f"Aim ({100 * AIM:.0f} % below the best classical controller on the "
                       f"held-out mean): {verdict_} −{100 * AIM:.0f} %.")
    main = parts[0][0]
    best_or = _best(oracles, main)
    if best_rl is not None and best_or is not None and math.isfinite(best_rl[main]["mean"]):
        out.append(_compare(best_rl, best_or, main, f"{parts[0][1]}, best RL against the "
                                                    "oracle")[0])
    for d in rl:
        if d is best_rl:
            continue
        y = _best(cl, main)
        if y is not None and math.isfinite(d[main]["mean"]):
            out.append(_compare(d, y, main, f"{parts[0][1]}, `{d['controller']}` against "
                                            "the best classical")[0])
    for d in rl:
        same = _best([c for c in cl if c["obs"] == d["obs"]], main)
        if same is not None and same is not best_cl and math.isfinite(d[main]["mean"]):
            out.append(_compare(d, same, main, f"{parts[0][1]}, `{d['controller']}` against "
                                               f"the best classical with {d['obs']} "
                                               "observations")[0])
    for d in (best_rl, best_cl):
        if d is None:
            continue
        parts_ = [(board["held"], "held-out")] if board["held"] else []
        parts_.append((board["suite"], "suite"))
        txt = []
        for names, what in parts_:
            low, sep = _lowest_count(board, d, names)
            txt.append(f"{low} of {len(names)} {what} scenarios (its interval below every "
                       f"other controller's on {sep})")
        out.append(f"`{d['controller']}` ({d['kind']}) has the lowest mean SI on "
                   + " and on ".join(txt) + ".")
    crit = [d for d in (best_rl, best_cl) if d is not None and d["crit"] is not None]
    if crit:
        out.append("At the critical point (feed set-point 7.0 mm/s): " + "; ".join(
            f"`{d['controller']}` drills at {_fmt(d['crit']['rop_mm_s'], '.2f')} mm/s with "
            f"{_fmt(d['crit']['energy_per_m_mj'], '.2f')} MJ/m" for d in crit)
            + " (means over the starts).")
    dev = [(d, rop_deviation(d, board["suite"])) for d in r0]
    bad = [f"`{d['controller']}` ({100 * v:+.1f} %)".replace("-", "−") for d, v in dev
           if math.isfinite(v) and abs(v) > ROP_TOLERANCE]
    out.append(f"ROP rule (suite-mean ROP within ±{100 * ROP_TOLERANCE:.0f} % of the feed "
               "set-point): " + ("kept by every entry." if not bad else
                                 "breached by " + ", ".join(bad) + "."))
    out += held_out_2_claims(board)
    out.append(verdict(board))
    return out


_STAT_NAMES = {"iqm": "IQM", "mean": "mean"}
_AGG_SHORT = {"mean": "", "geo": ", geometric over scenarios"}
_AGG_NAMES = {"mean": "their mean", "geo": "their geometric mean (every scenario weighted "
                                           "alike, whatever its SI level)"}


def _h2(d: dict, board: dict) -> str:
    s = d["held2"]
    key = board["held2_stat"]
    return _ci(s, key=key)


def held_out_2(board: dict, a) -> list[str]:
    """Markdown lines of the second held-out set (:data:`agents.bench.protocol.HELD_OUT_2`),
    when the run has it: every row's primary statistic with its interval, ranked by
    distinguishable groups (:func:`agents.bench.stats.paired_groups`), its relative
    difference to its group's best row with the paired interval and p-value, and the
    mean beside it."""
    if not board.get("held2"):
        return []
    stat = board["held2_stat"]
    name = _STAT_NAMES[stat]
    other = "mean" if stat == "iqm" else "iqm"
    n, K = len(board["held2"]), a.starts
    rows = sorted(board["ranking"], key=lambda d: (
        d["held2_group"]["group"], d["held2"][stat] if math.isfinite(d["held2"][stat])
        else math.inf))
    over = _AGG_NAMES[board["held2_agg"]]
    lines = ["", f"Held-out set 2: the {n} pre-registered scenarios of "
             f"`agents.bench.protocol.HELD_OUT_2` (a Latin hypercube of the training box, "
             f"seed {HELD_OUT_2_SEED}), K = {K} starts per cell. Primary statistic, fixed "
             f"before the set's full run: the {name} over the starts of each scenario (a "
             f"pooled row: over its seeds x starts), {over} over the scenarios. Ranks: the "
             f"best remaining row leads a group and every other remaining row is tested "
             f"against it (paired percentile bootstrap of the relative difference of that "
             f"statistic, the starts resampled together, {N_RESAMPLES} resamples, seed "
             f"{BOOTSTRAP_SEED}; "
             f"Holm-adjusted over the step's tests, family-wise 5 %); the rows not rejected "
             f"join the group, the step repeats on the rest. "
             f"**{board['held2_groups']} distinguishable group"
             f"{'s' if board['held2_groups'] != 1 else ''}** among {len(rows)} rows.", "",
             f"| rank | group | controller | kind | obs | {name} SI bha, held-out 2 ({n} × {K}"
             f"{_AGG_SHORT[board['held2_agg']]}) | vs the group's best (paired) | p | "
             f"{_STAT_NAMES[other]} SI bha, held-out 2 |",
             "|---:|---:|---|---|---|---:|---:|---:|---:|"]
    for d in rows:
        g = d["held2_group"]
        lead = g["leader"] == d["controller"]
        vs = ("best of its group" if lead else _pct(g["value"], g["lo"], g["hi"])
              + f" vs `{g['leader']}`")
        p = "–" if lead or not math.isfinite(g["p"]) else f"{g['p']:.2g}"
        rank = "–" if not math.isfinite(d["held2"][stat]) else \
            ("=" if g["tie"] else "") + str(g["rank"])
        lines.append("| " + " | ".join([
            rank, str(g["group"]), d["controller"],
            d["kind"] + (" (oracle)" if d.get("oracle") else ""), d["obs"], _h2(d, board),
            vs, p, _ci(d["held2"], key=other)]) + " |")
    return lines


def held_out_2_claims(board: dict) -> list[str]:
    """The claims on the second held-out set, on its primary statistic: the best RL entry
    (pooled rows for seed groups) against the best non-oracle classical controller, the
    aim, and every RL entry against the best classical controller with its observations,
    each with the paired relative difference (starts paired, seeds pooled) and whether
    its interval excludes 0."""
    if not board.get("held2"):
        return []
    stat = board["held2_stat"]
    name = _STAT_NAMES[stat]
    r0 = board["ranking"]

    def best(ds):
        ok = [d for d in ds if math.isfinite(d["held2"][stat])]
        return min(ok, key=lambda d: d["held2"][stat]) if ok else None

    def compare(x, y, label):
        a, b = y["held2"]["by_start"], x["held2"]["by_start"]
        v, lo, hi = (relative_difference_ci(a, b, stat, board["held2_agg"]) if a and b
                     else (math.nan, math.nan, math.nan))
        sep = math.isfinite(hi) and (hi < 0 or lo > 0)
        return (f"{label}: `{x['controller']}` {_h2(x, board)} vs `{y['controller']}` "
                f"{_h2(y, board)} ({name}{_AGG_SHORT[board['held2_agg']]}); relative "
                f"difference {_pct(v, lo, hi)} (paired by start, seeds pooled): "
                + ("the interval excludes 0." if sep else "the interval includes 0.")), \
            (v, lo, hi)

    rl = [d for d in r0 if d["kind"] == "rl" and not d.get("seed_of")]
    cl = [d for d in r0 if d["kind"] != "rl" and not d.get("oracle")]
    x, y = best(rl), best(cl)
    out = []
    if x is not None and y is not None:
        s, (v, lo, hi) = compare(x, y, "Held-out set 2, best RL against best classical")
        out.append(s)
        if math.isfinite(v):
            met = ("met: the whole interval is at or below" if math.isfinite(hi) and hi <= -AIM
                   else "not met: the interval is not entirely below")
            out.append(f"Aim on held-out set 2 ({100 * AIM:.0f} % below the best classical "
                       f"controller, {name}): {met} −{100 * AIM:.0f} %.")
    for d in rl:
        same = best([c for c in cl if c["obs"] == d["obs"]])
        if same is not None and (d is not x or same is not y):
            out.append(compare(d, same, f"Held-out set 2, `{d['controller']}` against the "
                                        f"best classical with {d['obs']} observations")[0])
    return out


def verdict(board: dict) -> str:
    """Which controllers beat open loop on the critical scenario (SI bha, mean over the
    starts; "clearly" when the intervals separate), and the winner there."""
    r0 = [d for d in board["ranking"] if d["crit"] is not None]
    ol = next((d for d in r0 if d["controller"] == "open_loop"), None)
    if ol is None:
        return "open_loop was not run: no comparison with open loop."
    oc = ol["crit"]
    ol_si = oc["si_bha"]
    others = [d for d in r0 if d["controller"] != "open_loop"]
    better = [d for d in others if math.isfinite(d["crit"]["si_bha"])
              and d["crit"]["si_bha"] < ol_si]
    worse = [d for d in others if d not in better]

    def clear(d):
        return d["crit"].get("si_bha_hi", math.nan) < oc.get("si_bha_lo", math.nan)

    fmt = lambda ds: ", ".join(  # noqa: E731
        f"{d['controller']} ({_fmt(d['crit']['si_bha'], '.3f')}"
        + (", clearly" if d in better and clear(d) else "") + ")"
        for d in sorted(ds, key=lambda d: d["crit"]["si_bha"]
                        if math.isfinite(d["crit"]["si_bha"]) else math.inf)) or "none"
    s = (f"On the critical scenario open loop has SI bha {ol_si:.3f} (mean over the starts). "
         f"Beat open loop: {fmt(better)}. Did not: {fmt(worse)}.")
    best = min((d for d in r0 if math.isfinite(d["crit"]["si_bha"])),
               key=lambda d: d["crit"]["si_bha"], default=None)
    if best is not None:
        s += f" Lowest there: {best['controller']} (SI bha {best['crit']['si_bha']:.3f})."
    return s


def text_table(board: dict, a) -> str:
    """The leaderboard for the terminal (fixed width)."""
    held = board["held"]
    head = ["rank", "controller", "kind", "obs", "SI_bha_suite [95% CI]"]
    if held:
        head += ["rank_held", "SI_bha_held [95% CI]"]
    h2 = board.get("held2")
    if h2:
        stat = board["held2_stat"]
        head += ["rank_h2", f"{stat.upper()}_bha_held2 [95% CI]"]
    head += ["SI_bha_crit", "stick%", "ROP", "MJ/m"]
    rows = []
    for d in board["ranking"]:
        c = d["crit"] or {}
        name = d["controller"] + (" !" if c.get("status") in ("terminated", "error") else "")
        r = [_rank(d, "suite"), name, d["kind"], d["obs"], _ci(d["suite"], ".4f")]
        if held:
            r += [_rank(d, "held"), _ci(d["held"], ".4f")]
        if h2:
            g = d["held2_group"]
            r += [("=" if g["tie"] else "") + str(g["rank"])
                  if math.isfinite(d["held2"][stat]) else "–", _ci(d["held2"], ".4f", stat)]
        r += [_fmt(c.get("si_bha", math.nan), ".4f"),
              _fmt(100 * c.get("stick_fraction", math.nan), ".1f"),
              _fmt(c.get("rop_mm_s", math.nan), ".2f"),
              _fmt(c.get("energy_per_m_mj", math.nan), ".2f")]
        rows.append(r)
    w = [max(len(h), *(len(r[j]) for r in rows)) if rows else len(h)
         for j, h in enumerate(head)]
    line = lambda cells: "  ".join(c.ljust(w[j]) if j in (1, 2, 3) else c.rjust(w[j])  # noqa: E731
                                   for j, c in enumerate(cells))
    out = [f"Leaderboard: {a.episode_s:g} s, {a.starts} start(s) per cell; SI_bha_suite over "
           f"{', '.join(board['suite'])}" + (f"; SI_bha_held over {len(held)} held-out "
                                             "scenarios" if held else "")
           + "; ranks: = marks a tie (overlapping intervals)"
           + (f"; rank_h2: held-out set 2 by its {board['held2_groups']} distinguishable "
              "groups (Holm-adjusted paired tests)" if h2 else ""),
           line(head), line(["-" * x for x in w])]
    out += [line(r) for r in rows]
    return "\n".join(out)


def top_rows(board: dict, n: int) -> list[str]:
    """Markdown table lines of the first ``n`` entries of the ranking: rank, controller,
    kind, observation mode, suite and (when run) held-out SI (BHA) with intervals."""
    held = bool(board["held"])
    head = ["rank", "controller", "kind", "obs", "SI bha, suite"]
    if held:
        head += ["rank, held-out", "SI bha, held-out"]
    lines = ["| " + " | ".join(head) + " |",
             "|---:|---|---|---|---:|" + ("---:|---:|" if held else "")]
    for d in board["ranking"][:n]:
        cells = [_rank(d, "suite"), d["controller"],
                 d["kind"] + (" (oracle)" if d.get("oracle") else ""), d["obs"],
                 _ci(d["suite"])]
        if held:
            cells += [_rank(d, "held"), _ci(d["held"])]
        lines.append("| " + " | ".join(cells) + " |")
    return lines
