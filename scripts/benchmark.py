#!/usr/bin/env python3
"""The benchmark: every controller over a scenario suite, ranked by smoothness.

Each run is one episode of ``DrillString-v0`` (:func:`agents.runner.run_episode`) of one
registered controller (:mod:`agents.registry`, in the observation mode the registry
gives it) at one scenario and seed, started from the scenario's cached steady state
(fully developed stick-slip where the rigid rig is unstable) and lasting
``--episode-s`` seconds.  The scenario is passed to the env as its constructor defaults,
so a controller's ``from_env`` tunes for it.  Runs are independent: a run builds its env
and controller from its own inputs only, so the numbers do not depend on ``--workers``
or on the order runs finish.

The scenario suite (:data:`SUITE`; the absorber starts rigid, 100 %/100 %, in each):

==============  =============================================================
``critical``    the paper's critical point: 120 rpm, 7 mm/s
``low_speed``   90 rpm, 5 mm/s (slower table and feed: deeper stick-slip)
``high_speed``  150 rpm, 7 mm/s
``high_feed``   120 rpm, 9 mm/s
``hard_rock``   120 rpm, 7 mm/s in harder rock: eps 60 MPa, sigma 60 MPa (45/45)
``worn_bit``    120 rpm, 7 mm/s with a worn bit: wear flat 2 mm per blade (1.2)
==============  =============================================================

The pre-registered held-out scenarios (:data:`agents.bench.HELD_OUT`, four points drawn
from the RL training box before the policies were trained) run too, ``held_out=True``
(``--no-held-out`` leaves them out; ``--quick`` leaves them out unless ``--held-out``).
``--quick`` runs ``critical`` and ``hard_rock`` for 10 s with cheap tunings (the
registry's ``quick_kwargs``, e.g. a 3 x 2 absorber grid).  ``--scenario`` adds held-out
scenarios (``held_out=True``), e.g. ``--scenario wd_rpm=90,vd_mm_s=5`` (unset keys: the
critical point's values).

Outputs (in ``--out DIR``, default ``results/``):

* ``leaderboard.csv`` -- one row per (controller, scenario): ``controller, kind,
  scenario, held_out, si_bha, si_bit, ssi, stick_fraction, off_bottom_fraction,
  rop_mm_s, energy_per_m_mj, mse_mpa, return, obs, seed, n_seeds, wall_s, terminated,
  status, error`` and the scenario's values (``wd_rpm, vd_mm_s, kmr_pct, cmr_pct,
  eps_mpa, sigma_mpa, kc_mn_m, ln_mm, lp_m``); metrics are the mean over the seeds
  (``seed`` lists them, ``wall_s`` is their sum, ``terminated`` is True if any
  terminated);
* ``runs.csv`` -- the same per (controller, scenario, seed);
* ``leaderboard.md`` -- the leaderboard as Markdown (also what ``--update-readme``
  writes);
* ``critical_traces.png`` -- bit speed and BHA/bit axial velocity of each controller
  on the critical scenario (seed 0).

The leaderboard is sorted by SI (BHA) on the critical scenario; it gives the critical
scenario's figures and the mean SI over the suite (held-out scenarios separately).

Examples (from the repository root)::

    python scripts/benchmark.py                                  # the full benchmark
    python scripts/benchmark.py --quick --out /tmp/bench        # CI
    python scripts/benchmark.py --controllers open_loop,pid --scenario wd_rpm=100,ln_mm=3
    python scripts/benchmark.py --update-readme README.md        # regenerate its leaderboard

RL policies are code (their files are pickles): only the policies of
``agents/policies`` (``$DRILL_ENV_POLICY_DIR``) whose files are listed with matching
SHA-256 in its ``MANIFEST`` are run (:mod:`agents.registry`); every other ``*.zip`` there,
or one with a bad sidecar, is refused with one line on stderr (the file and why) and
left out of the run, which goes on.  ``--allow-untrusted PATH`` runs the policy PATH
anyway, after printing the files it will unpickle and their SHA-256.

Exit status: 0 on success, 2 on a bad argument (before anything runs; a refused policy
named in ``--controllers``), 1 when a controller cannot be imported or a run raised
(with ``--keep-going`` the other runs finish and the failed ones are reported with
``status=error``).
"""

from __future__ import annotations

import os

# One BLAS thread, in this process and (inherited) in the workers, set before numpy is
# imported: a multithreaded BLAS changes the rounding of the model-based designs (LQR's
# Riccati solve) with the thread count, and the stick-slip dynamics amplify that into
# different episodes -- results would depend on the machine and on --workers.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import math
import shlex
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from agents import registry  # light: controllers are imported lazily
from agents.bench import (COLUMNS, CRITICAL, DEFAULT_EPISODE_S, METRICS, RUN_COLUMNS,  # noqa: F401
                          ENVS, HELD_OUT, SCENARIO_KEYS, SUITE, _fmt, positive_float, positive_int,
                          aggregate, parse_scenario, run_one, scenario_name, write_csv)

QUICK_SCENARIOS = ("critical", "hard_rock")
QUICK_EPISODE_S = 10.0

MARK_START, MARK_END = "<!-- leaderboard:start -->", "<!-- leaderboard:end -->"


# -- arguments ---------------------------------------------------------------------------
def _controller_list(text: str) -> list[str]:
    out = [s.strip() for s in text.split(",") if s.strip()]
    if not out:
        raise argparse.ArgumentTypeError("empty controller list")
    return out


def build_parser() -> argparse.ArgumentParser:
    suite = "; ".join(f"{k}: {d}" for k, (_, d) in SUITE.items())
    ap = argparse.ArgumentParser(
        prog="benchmark.py",
        description="Benchmark every controller over the scenario suite (" + suite + ") "
                    "and write the leaderboard (CSV, Markdown) and the critical scenario's "
                    "trace plots.",
        epilog="Registered controllers: " + ", ".join(
            f"{n} ({e.kind}, obs {e.obs})" for n, e in registry.REGISTRY.items()))
    ap.add_argument("--quick", action="store_true",
                    help=f"short run for CI: --episode-s {QUICK_EPISODE_S:g}, scenarios "
                         f"{', '.join(QUICK_SCENARIOS)}, cheap tunings (explicit "
                         "--episode-s still wins)")
    ap.add_argument("--out", type=Path, default=Path("results"), metavar="DIR",
                    help="output folder (default results/)")
    ap.add_argument("--controllers", type=_controller_list, metavar="A,B,...",
                    help="controllers to run, comma-separated (default: all registered)")
    ap.add_argument("--episode-s", type=positive_float, metavar="S",
                    help=f"episode length [s] (default {DEFAULT_EPISODE_S:g}, --quick "
                         f"{QUICK_EPISODE_S:g})")
    ap.add_argument("--seeds", type=positive_int, default=1, metavar="N",
                    help="seeds 0..N-1 per (controller, scenario); the mean is reported "
                         "(default 1)")
    ap.add_argument("--workers", type=positive_int, default=1, metavar="N",
                    help="worker processes over runs (default 1: in-process); results "
                         "do not depend on it")
    ap.add_argument("--scenario", type=parse_scenario, action="append", default=[],
                    metavar="KEY=VAL,...",
                    help="extra held-out scenario (repeatable); keys: "
                         + ", ".join(SCENARIO_KEYS) + "; unset keys take the critical "
                         "point's values (120 rpm, 7 mm/s, absorber 100 %%/100 %%, "
                         "default rock and bit)")
    ap.add_argument("--held-out", action=argparse.BooleanOptionalAction, default=None,
                    help="add the benchmark's pre-registered held-out scenarios "
                         "(agents.bench.HELD_OUT, before any --scenario; default: on, "
                         "off with --quick)")
    ap.add_argument("--env", default="DrillString-v0", choices=tuple(ENVS),
                    help="the rig configuration (default DrillString-v0; "
                         "DrillString-Rig4DOF-v0: the thesis's rigid-bit rig, with the "
                         "controllers that need no absorber by default)")
    ap.add_argument("--variants", action="store_true",
                    help="also run the literature's variant models (RGD, Besselink, Liu "
                         "8-DOF) with their controllers (open loop, top-drive impedance) "
                         "and add their table (variants.csv/.md)")
    ap.add_argument("--update-readme", type=Path, metavar="README",
                    help=f"replace the block between {MARK_START} and {MARK_END} in this "
                         "file with the generated leaderboard and the command (the markers "
                         "must exist)")
    ap.add_argument("--keep-going", action="store_true",
                    help="record a run that raises as status=error and go on (exit 1 at "
                         "the end) instead of stopping at the first failure")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--allow-untrusted", type=Path, action="append", default=[],
                    metavar="PATH",
                    help="also run the policy .zip PATH (repeatable) although it is not "
                         "listed with matching hashes in the policy directory's MANIFEST; "
                         "prints the files it will unpickle first. Policies are code: "
                         "only for files you trust")
    return ap


def check_markers(text: str) -> tuple[int, int]:
    """Positions (end of the start marker, start of the end marker); ``ValueError`` if
    the markers are missing, repeated or out of order."""
    ns, ne = text.count(MARK_START), text.count(MARK_END)
    if ns != 1 or ne != 1:
        raise ValueError(f"needs exactly one {MARK_START} and one {MARK_END} "
                         f"(found {ns} and {ne})")
    i, j = text.index(MARK_START) + len(MARK_START), text.index(MARK_END)
    if j < i:
        raise ValueError(f"{MARK_END} comes before {MARK_START}")
    return i, j


def _fail(msg: str):
    """A user error found after parsing: one line on stderr, exit status 2."""
    print(f"benchmark.py: error: {msg}", file=sys.stderr)
    raise SystemExit(2)


def parse_args(argv=None) -> argparse.Namespace:
    """Parse and validate everything (argparse error, exit 2, before anything runs).

    The RL policies are discovered here (:func:`agents.registry.discover_policies`):
    only those listed with matching SHA-256 in the policy directory's ``MANIFEST`` are
    registered; each refused one is reported on one line (file and reason) and left
    out, and naming it in ``--controllers`` is an error (exit 2).  ``--allow-untrusted
    PATH`` registers PATH anyway, after printing what it will unpickle."""
    ap = build_parser()
    a = ap.parse_args(argv)
    a.argv = list(sys.argv[1:] if argv is None else argv)
    if a.episode_s is None:
        a.episode_s = QUICK_EPISODE_S if a.quick else DEFAULT_EPISODE_S
    for p in a.allow_untrusted:
        if p.suffix != ".zip" or not p.is_file():
            _fail(f"--allow-untrusted {p}: no policy file (an SB3 model .zip)")
    try:
        registry.discover_policies(
            allow_untrusted=a.allow_untrusted,
            report=lambda line: print(f"benchmark.py: {line}", file=sys.stderr))
    except registry.PolicyRefused as exc:
        _fail(f"--allow-untrusted: {exc}")
    if a.controllers is None:
        a.controllers = list(ENVS[a.env] or registry.names())
    refused = [c for c in a.controllers if c not in registry.REGISTRY
               and c in registry.REFUSED]
    if refused:
        why = registry.REFUSED[refused[0]]
        _fail(f"controller {refused[0]!r} refused: {why}"
              + (" (--allow-untrusted PATH runs it anyway)"
                 if registry.MANIFEST_NAME in why else ""))
    unknown = [c for c in a.controllers if c not in registry.REGISTRY]
    if unknown:
        ap.error(f"unknown controller(s) {', '.join(unknown)}; registered: "
                 + ", ".join(registry.REGISTRY))
    if len(set(a.controllers)) != len(a.controllers):
        ap.error("a controller is listed twice in --controllers")
    names = QUICK_SCENARIOS if a.quick else tuple(SUITE)
    a.scenarios = [(n, dict(SUITE[n][0]), False) for n in names]
    taken = set(names)
    if a.held_out is None:
        a.held_out = not a.quick
    for opts in (list(HELD_OUT) if a.held_out else []) + a.scenario:
        full = dict(CRITICAL, **opts)
        base = name = scenario_name(opts)
        i = 2
        while name in taken:
            name, i = f"{base}_{i}", i + 1
        taken.add(name)
        a.scenarios.append((name, full, True))
    if a.update_readme is not None:
        p = a.update_readme
        if not p.is_file():
            ap.error(f"--update-readme: no file {p}")
        try:
            check_markers(p.read_text())
        except ValueError as exc:
            ap.error(f"--update-readme {p}: {exc}")
    return a


# -- runs --------------------------------------------------------------------------------
def _worker_init():
    import warnings

    warnings.filterwarnings("ignore", category=UserWarning, module="gymnasium")


def build_tasks(a: argparse.Namespace) -> list[dict]:
    tasks = []
    for name in a.controllers:
        e = registry.get(name)
        for scen, opts, held in a.scenarios:
            for seed in range(a.seeds):
                tasks.append({"entry": e, "scenario": scen, "options": opts,
                              "env_id": a.env,
                              "held_out": held, "seed": seed, "episode_s": a.episode_s,
                              "quick": a.quick, "record": scen == "critical" and seed == 0,
                              "keep_going": a.keep_going})
    return tasks


def run_all(tasks: list[dict], workers: int, progress: bool) -> list[dict]:
    """Run the tasks (in a process pool when ``workers > 1``); results in task order."""
    from tqdm.auto import tqdm

    bar = tqdm(total=len(tasks), unit="run", desc="benchmark", disable=not progress,
               file=sys.stderr)
    results: list[dict | None] = [None] * len(tasks)

    def done(i, r):
        results[i] = r
        row = r["row"]
        si = row.get("si_bha", math.nan)
        bar.set_postfix_str(f"{row['controller']} @ {row['scenario']}: SI {si:.3g}",
                            refresh=False)
        bar.update()

    try:
        workers = min(workers, len(tasks))
        if workers <= 1:
            _worker_init()
            for i, t in enumerate(tasks):
                done(i, run_one(t))
        else:
            import multiprocessing as mp

            with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                     initializer=_worker_init) as ex:
                futs = {ex.submit(run_one, t): i for i, t in enumerate(tasks)}
                try:
                    for f in as_completed(futs):
                        done(futs[f], f.result())
                except BaseException:
                    ex.shutdown(wait=False, cancel_futures=True)
                    raise
    finally:
        bar.close()
    return results  # type: ignore[return-value]


# -- outputs -----------------------------------------------------------------------------
def leaderboard(rows: list[dict], scenarios: list[tuple]) -> dict:
    """The ranking: per controller its critical-scenario row and SI means; sorted by
    SI (BHA) on the critical scenario (missing/NaN last)."""
    by = {}
    for r in rows:
        by.setdefault(r["controller"], {})[r["scenario"]] = r
    suite = [n for n, _, held in scenarios if not held]
    held = [n for n, _, h in scenarios if h]
    ranking = []
    for ctrl, rs in by.items():
        crit = rs.get("critical")
        def mean(names, key="si_bha"):
            v = [rs[n][key] for n in names if n in rs]
            return float(np.mean(v)) if v and all(math.isfinite(x) for x in v) else math.nan
        ranking.append({"controller": ctrl, "crit": crit, "rows": rs,
                        "suite_si_bha": mean(suite), "suite_si_bit": mean(suite, "si_bit"),
                        "held_si_bha": mean(held) if held else math.nan})
    key = lambda d: (d["crit"] is None or not math.isfinite(d["crit"]["si_bha"]),  # noqa: E731
                     d["crit"]["si_bha"] if d["crit"] is not None else 0.0)
    ranking.sort(key=key)
    return {"ranking": ranking, "suite": suite, "held": held}


def markdown(board: dict, a: argparse.Namespace) -> str:
    """The leaderboard as Markdown: the critical-scenario table (with suite means) and
    the SI (BHA) of every controller on every scenario."""
    r0 = board["ranking"]
    held = board["held"]
    ol = next((d for d in r0 if d["controller"] == "open_loop"), None)
    ol_si = ol["crit"]["si_bha"] if ol and ol["crit"] else math.nan
    head = ["#", "controller", "kind", "obs", "SI bha", "SI bit", "SSI", "stick %",
            "off-bottom %", "ROP mm/s", "energy MJ/m", "SI bha mean (suite)",
            "SI bit mean (suite)"]
    if held:
        head.append("SI bha mean (held-out)")
    rig = "" if a.env == "DrillString-v0" else f"{a.env}: "
    lines = [f"{rig}Critical scenario (120 rpm, 7 mm/s, absorber start 100 %/100 %), "
             f"{a.episode_s:g} s episodes, seed{'s' if a.seeds > 1 else ''} "
             f"{', '.join(str(s) for s in range(a.seeds))}"
             f"{' (mean)' if a.seeds > 1 else ''}; sorted by SI bha (lower is smoother). "
             f"Suite: {', '.join(board['suite'])}.", "",
             "| " + " | ".join(head) + " |",
             "|" + "|".join("---:" if i == 0 or i >= 4 else "---" for i in range(len(head)))
             + "|"]
    for i, d in enumerate(r0, 1):
        c = d["crit"] or {}
        name = d["controller"]
        if c.get("terminated"):
            name += " (terminated)"
        if c.get("status") == "error":
            name += " (error)"
        g = lambda k, s=".3f": _fmt(c.get(k, math.nan), s)  # noqa: E731
        cells = [str(i), name, c.get("kind", ""), c.get("obs", ""), g("si_bha", ".4f"),
                 g("si_bit", ".4f"), g("ssi"), _fmt(100 * c.get("stick_fraction", math.nan),
                                                    ".1f"),
                 _fmt(100 * c.get("off_bottom_fraction", math.nan), ".1f"), g("rop_mm_s", ".2f"),
                 g("energy_per_m_mj", ".2f"), _fmt(d["suite_si_bha"], ".4f"),
                 _fmt(d["suite_si_bit"], ".4f")]
        if held:
            cells.append(_fmt(d["held_si_bha"], ".4f"))
        lines.append("| " + " | ".join(cells) + " |")
    # per-scenario SI bha
    scen = [n for n, _, _ in a.scenarios]
    lines += ["", "SI bha per scenario" + (" (held-out scenarios marked *)" if held else "")
              + ":", "",
              "| controller | " + " | ".join(n + ("*" if n in held else "") for n in scen)
              + " |",
              "|---|" + "---:|" * len(scen)]
    for d in r0:
        cells = []
        for n in scen:
            r = d["rows"].get(n)
            s = _fmt(r["si_bha"], ".4f") if r else "–"
            if r and r.get("terminated"):
                s += " (t)"
            cells.append(s)
        lines.append(f"| {d['controller']} | " + " | ".join(cells) + " |")
    if math.isfinite(ol_si):
        lines += ["", verdict(board)]
    return "\n".join(lines) + "\n"


def verdict(board: dict) -> str:
    """Which controllers beat open loop on the critical scenario (SI bha), and the winner."""
    r0 = [d for d in board["ranking"] if d["crit"] is not None]
    ol = next((d for d in r0 if d["controller"] == "open_loop"), None)
    if ol is None:
        return "open_loop was not run: no comparison with open loop."
    ol_si = ol["crit"]["si_bha"]
    others = [d for d in r0 if d["controller"] != "open_loop"]
    better = [d for d in others if math.isfinite(d["crit"]["si_bha"])
              and d["crit"]["si_bha"] < ol_si]
    worse = [d for d in others if d not in better]
    fmt = lambda ds: ", ".join(f"{d['controller']} ({_fmt(d['crit']['si_bha'], '.4f')})"  # noqa: E731
                               for d in ds) or "none"
    s = (f"On the critical scenario open loop has SI bha {ol_si:.4f}. Beat open loop: "
         f"{fmt(better)}. Did not: {fmt(worse)}.")
    best = next((d for d in r0 if math.isfinite(d["crit"]["si_bha"])), None)
    if best is not None:
        s += f" Winner: {best['controller']} (SI bha {best['crit']['si_bha']:.4f})."
    return s


def text_table(board: dict, a: argparse.Namespace) -> str:
    """The leaderboard for the terminal (fixed width)."""
    held = board["held"]
    head = ["#", "controller", "kind", "obs", "SI_bha", "SI_bit", "SSI", "stick%", "offbot%",
            "ROP", "MJ/m", "SI_bha_mean"]
    if held:
        head.append("SI_bha_held")
    rows = []
    for i, d in enumerate(board["ranking"], 1):
        c = d["crit"] or {}
        name = d["controller"] + (" !" if c.get("status") in ("terminated", "error") else "")
        r = [str(i), name, c.get("kind", ""), c.get("obs", ""),
             _fmt(c.get("si_bha", math.nan), ".4f"), _fmt(c.get("si_bit", math.nan), ".4f"),
             _fmt(c.get("ssi", math.nan)), _fmt(100 * c.get("stick_fraction", math.nan), ".1f"),
             _fmt(100 * c.get("off_bottom_fraction", math.nan), ".1f"),
             _fmt(c.get("rop_mm_s", math.nan), ".2f"),
             _fmt(c.get("energy_per_m_mj", math.nan), ".2f"), _fmt(d["suite_si_bha"], ".4f")]
        if held:
            r.append(_fmt(d["held_si_bha"], ".4f"))
        rows.append(r)
    w = [max(len(h), *(len(r[j]) for r in rows)) if rows else len(h)
         for j, h in enumerate(head)]
    line = lambda cells: "  ".join(c.ljust(w[j]) if j in (1, 2, 3) else c.rjust(w[j])  # noqa: E731
                                   for j, c in enumerate(cells))
    out = [f"Leaderboard: critical scenario (120 rpm / 7 mm/s), {a.episode_s:g} s, "
           f"{a.seeds} seed(s); SI_bha_mean over the suite ({', '.join(board['suite'])})"
           + (f", SI_bha_held over {', '.join(held)}" if held else ""),
           line(head), line(["-" * x for x in w])]
    out += [line(r) for r in rows]
    return "\n".join(out)


def plot_traces(results: list[dict], order: list[str], path: Path) -> None:
    """Bit speed (with the table speed) and BHA/bit axial velocity of each controller on
    the critical scenario, one row per controller (leaderboard order), shared axes."""
    from matplotlib.figure import Figure

    from drill_env.simulator import RPM

    rec = {r["row"]["controller"]: r for r in results
           if r["row"]["scenario"] == "critical" and r["row"]["seed"] == 0 and r["traces"]}
    names = [n for n in order if n in rec]
    if not names:
        return
    n = len(names)
    fig = Figure(figsize=(13, 1.9 * n + 1.0), layout="constrained")
    axes = np.atleast_2d(fig.subplots(n, 2, sharex=True))
    # common y ranges (comparable rows) from the bit signals, robust to one wild trace
    # (the table speed may leave the range and is clipped by the axes)
    lims = []
    for keys, scale in ((("w",), 1.0 / RPM), (("v_a", "v_bit"), 1e3)):
        v = np.concatenate([rec[k]["traces"][key] * scale for k in names for key in keys])
        v = v[np.isfinite(v)]
        lo, hi = (np.percentile(v, [0.5, 99.5]) if v.size else (0.0, 1.0))
        lo, hi = min(lo, 0.0), max(hi, 1e-9)
        pad = 0.08 * (hi - lo)
        lims.append((lo - pad, hi + pad))
    set_style = dict(color="black", linestyle=(0, (4, 3)), linewidth=1.0, zorder=3)
    for i, name in enumerate(names):
        r = rec[name]
        tr, sp, row = r["traces"], r["setpoints"], r["row"]
        t = tr["t"]
        a, b = axes[i]
        a.plot(t, tr["w_rt"] / RPM, color="C0", linewidth=0.8, label=r"table $\omega_{rt}$")
        a.plot(t, tr["w"] / RPM, color="C1", linewidth=0.9, label=r"bit $\omega$")
        a.axhline(sp["wd"] / RPM, label=rf"$\omega_d$ = {sp['wd'] / RPM:g} rpm", **set_style)
        a.set_ylabel("speed [rpm]")
        a.set_title(f"{name}: SI bha {row['si_bha']:.3f}, stick {100 * row['stick_fraction']:.1f} %"
                    + (" (terminated)" if row["terminated"] else ""), loc="left", fontsize=10,
                    fontweight="bold")
        b.plot(t, tr["v_a"] * 1e3, color="C1", linewidth=0.8, label="BHA $v_a$")
        b.plot(t, tr["v_bit"] * 1e3, color="C0", linewidth=0.6, label="bit $v_{bit}$")
        b.axhline(sp["vd"] * 1e3, label=f"$V_d$ = {sp['vd'] * 1e3:g} mm/s", **set_style)
        b.set_ylabel("axial velocity [mm/s]")
        b.set_title(f"SI bit {row['si_bit']:.3f}, off bottom "
                    f"{100 * row['off_bottom_fraction']:.1f} %", loc="left", fontsize=10)
        for ax, lim in zip((a, b), lims):
            ax.grid(True, linewidth=0.4, alpha=0.6)
            ax.set_xlim(float(t[0]), float(t[-1]))
            ax.set_ylim(*lim)
            if i == 0:
                ax.legend(loc="upper right", ncol=3, fontsize=7, framealpha=0.85,
                          handlelength=1.5)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Critical scenario (120 rpm, 7 mm/s, absorber start 100 %/100 %): "
                 "bit speed and axial velocity per controller")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


RIG4DOF = "DrillString-Rig4DOF-v0"


def run_variants(out: Path, episode_s: float = DEFAULT_EPISODE_S) -> str:
    """The variant models' table: the rigid-bit rig (``DrillString-Rig4DOF-v0``, the
    main model's controllers that need no absorber, critical scenario, ``episode_s``)
    and every variant id of :mod:`agents.variants` with its controllers from its
    developed stick-slip start; writes ``variants.csv`` and ``variants.md`` and returns
    the Markdown (with its heading line)."""
    from agents.variants import CONTROLLERS, VARIANT_IDS, run_variant, variant_markdown

    rows = []
    for name in ENVS[RIG4DOF]:
        r = run_one({"entry": registry.get(name), "scenario": "critical",
                     "options": dict(CRITICAL), "env_id": RIG4DOF, "held_out": False,
                     "seed": 0, "episode_s": episode_s, "quick": False, "record": False,
                     "keep_going": False})["row"]
        rows.append(dict(r, env_id=RIG4DOF))
    rows += [run_variant(e, c) for e in VARIANT_IDS for c in CONTROLLERS]
    cols = ("env_id", "controller", "si_bha", "si_bit", "stick_fraction",
            "off_bottom_fraction", "steps", "terminated", "wall_s")
    write_csv(out / "variants.csv", rows, cols)
    md = (f"Variant models, seed 0: {RIG4DOF} at the critical scenario ({episode_s:g} s, "
          "from the steady start); the others with `agents/variants.py`'s controllers, "
          "each from its developed stick-slip start over its registered episode:\n\n"
          + variant_markdown(rows))
    (out / "variants.md").write_text(md)
    print(md)
    return md


def readme_block(md: str, a: argparse.Namespace) -> str:
    cmd = "python scripts/benchmark.py" + ("" if not a.argv else " " + shlex.join(a.argv))
    return (f"\n<!-- generated by scripts/benchmark.py; do not edit by hand -->\n"
            f"Generated with `{cmd}`:\n\n{md}")


def update_readme(path: Path, block: str) -> None:
    text = path.read_text()
    i, j = check_markers(text)
    path.write_text(text[:i] + block + text[j:])


# -- main --------------------------------------------------------------------------------
def check_controllers(a: argparse.Namespace) -> None:
    """Import every selected controller and check its observation mode, before running."""
    for name in a.controllers:
        e = registry.get(name)
        cls = registry.load_class(e)  # ControllerImportError names it
        modes = tuple(getattr(cls, "obs_modes", ("full", "surface")))
        if e.obs not in modes:
            raise registry.ControllerImportError(
                f"controller {name!r} ({e.target}) is registered to run in obs={e.obs!r} "
                f"but supports only {modes}")


def main(argv=None) -> int:
    a = parse_args(argv)
    try:
        check_controllers(a)
    except registry.ControllerImportError as exc:
        print(f"benchmark.py: error: {exc}", file=sys.stderr)
        return 1
    tasks = build_tasks(a)
    print(f"benchmark: {len(a.controllers)} controller(s) x {len(a.scenarios)} scenario(s) x "
          f"{a.seeds} seed(s) = {len(tasks)} runs of {a.episode_s:g} s, "
          f"{a.workers} worker(s)", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        results = run_all(tasks, a.workers, progress=not a.no_progress)
    except RuntimeError as exc:
        print(f"benchmark.py: error: {exc}", file=sys.stderr)
        return 1
    wall = time.perf_counter() - t0
    runs = [r["row"] for r in results]
    rows = aggregate(runs)
    board = leaderboard(rows, a.scenarios)
    out = a.out
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "leaderboard.csv", rows, COLUMNS)
    write_csv(out / "runs.csv", runs, RUN_COLUMNS)
    md = markdown(board, a)
    if a.variants:
        md += "\n" + run_variants(out, a.episode_s)
    (out / "leaderboard.md").write_text(md)
    plot_traces(results, [d["controller"] for d in board["ranking"]],
                out / "critical_traces.png")
    print(text_table(board, a))
    print()
    if a.update_readme is not None:
        update_readme(a.update_readme, readme_block(md, a))
        print(f"updated the leaderboard block of {a.update_readme}")
    print(f"wrote {out / 'leaderboard.csv'}, {out / 'runs.csv'}, {out / 'leaderboard.md'}, "
          f"{out / 'critical_traces.png'}; {len(tasks)} runs in {wall:.1f} s")
    print(verdict(board))
    errors = [r for r in runs if r["status"] == "error"]
    if errors:
        for r in errors:
            print(f"benchmark.py: error: {r['controller']} on {r['scenario']} seed "
                  f"{r['seed']}: {r['error']}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
