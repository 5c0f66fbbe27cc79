"""Convergence of the simulator's metrics on the validation set, on a ladder of (dt, tol).

For each validation point (the 6x4 absorber grid ``K_mr x C_mr`` at 120 rpm / 7 mm/s,
the paper's rigid absorber at 90 rpm / 5 mm/s, and 90/5, 180/7, 60/4 at ``K_mr``
0.4 %) the paper's start (hanging, ramped feed) is simulated to 150 s at every rung
of the ladder, and the metrics are taken from the integrator's exact step integrals
(``Recording.acc``, independent of the sampling) over the start-up ``[0, 20] s`` and
the window ``[60, 150] s``:

* ``si_bit``, ``si_bha`` -- smoothness index with the bit or the BHA velocity,
* ``stick`` -- fraction of time with ``w < 1 % w_d``,
* ``peak`` -- largest bit speed over ``w_d`` (the extremes of the steps).

The **tight limit** of a metric is its value at the tightest rung.  Beside the ladder,
the second-tightest rung and the default rung run again from perturbed starts (the rock
``PERTURB_NM`` nanometres below the hanging bit), which shows whether the metric
depends on its start at all.  A point is *converged* when the two tightest rungs and
their perturbed starts agree within a third of the metric's tolerance (SI 1 %, stick
5 % of the value or 0.2 % of the time, peak 2 %); then every rung's error is its
distance to the tight limit.  Otherwise the point is *chaotic* (a nanometre at the
start moves it) or needs a tighter ladder, and it is reported with the spread
``[min, max]`` of the tight rungs (the last three) and their perturbed starts; a rung
passes when it lies inside that spread widened by the tolerance.  The default rung is
judged there like with like, by the **median of its own four starts** (the unperturbed
one and the same perturbed ones): one chaotic trajectory against a spread would be a
tight threshold on one chaotic trajectory.  Where the point converged, the default
passes only if **each** of its four starts is within the tolerance of the limit (its
error is the worst of the four): a limit that no nanometre at the start moves must not
move the default either.  (A looser error weight for the stuck bit's speed passed on
its unperturbed start alone, while two of its four starts at 90 rpm / 5 mm/s rigid
visited the other cycle: peak 2.58 and 2.70 against 2.36 w_d.)  (At 0.4 %/100 % the
unperturbed start, the bit exactly on the rock, gives a start-up SI_bit of 1.77-2.08 on
the four rungs, and 1-3 nm of gap 2.31-2.65, at the default rung and at (5e-4, 1e-7)
alike.)

Beside our integrator, scipy's Radau and BDF (``drill_env.sim.reference``: the same
right-hand side, an independent integrator and delay) run a short window
(``--ref-window`` s from the tight run's state at 60 s) at a few points, with their
work (wall time) and their distance to our tight run over the same window.

Writes ``convergence.json`` (every run), ``convergence.md`` (the tables) and
``convergence.png`` (work-precision: median and worst relative error of the SI over
the converged points against total wall time, per rung) into ``--out``.

    python scripts/convergence.py                        # the whole set (~10 min, 2 cores)
    python scripts/convergence.py --quick                # 4 points, 3 rungs (CI-sized)
    python scripts/convergence.py --points 0.4/100 90/5  # a subset (names of the table)
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from agents.cli import common as _cli
from agents.cli import docblocks
from drill_env.sim import dynamics as dyn
from drill_env.sim.simulator import (DEFAULT_DT, DEFAULT_TOL, METHODS, Scenario, Simulator,
                                     SimulationDiverged)

#: the validation set: name -> (wd [rpm], vd [mm/s], K_mr [%], C_mr [%])
GRID_K = (100.0, 10.0, 1.0, 0.4, 0.1, 0.01)
GRID_C = (100.0, 50.0, 10.0, 1.0)
POINTS = {f"{k:g}/{c:g}": (120.0, 7.0, k, c) for k in GRID_K for c in GRID_C}
POINTS.update({"90/5 rigid": (90.0, 5.0, 100.0, 100.0),
               "90/5 K0.4": (90.0, 5.0, 0.4, 100.0),
               "180/7 K0.4": (180.0, 7.0, 0.4, 100.0),
               "60/4 K0.4": (60.0, 4.0, 0.4, 100.0)})
QUICK_POINTS = ("100/100", "0.4/100", "0.4/50", "90/5 rigid")
#: (dt [s], tol), loosest first; the first rung is the simulator's default
LADDER = ((DEFAULT_DT, DEFAULT_TOL), (1e-3, DEFAULT_TOL / 10), (5e-4, DEFAULT_TOL / 100),
          (2.5e-4, DEFAULT_TOL / 1000))
QUICK_LADDER = LADDER[:3]
#: perturbed starts at the second-tightest rung: the rock this far below the bit [nm]
PERTURB_NM = (1.0, 2.0, 3.0)
WINDOWS = {"start-up": (0.0, 20.0), "window": (60.0, 150.0)}
METRICS = ("si_bit", "si_bha", "stick", "peak")
#: relative tolerance of each metric; stick also passes within STICK_ABS of the time
TOL = {"si_bit": 0.01, "si_bha": 0.01, "stick": 0.05, "peak": 0.02}
STICK_ABS = 0.002


def acc_metrics(acc: dict, wd: float, alpha: float = 0.5) -> dict:
    """The metrics of one window from the exact step integrals of a recording."""
    T = acc["time"]
    return {"si_bit": math.sqrt(max(alpha * acc["int_ew2"] + (1 - alpha) * acc["int_evbit2"],
                                    0.0) / T),
            "si_bha": math.sqrt(max(alpha * acc["int_ew2"] + (1 - alpha) * acc["int_eva2"],
                                    0.0) / T),
            "stick": acc["stick_time"] / T,
            "peak": acc["w_max"] / wd}


def run_point(name: str, dt: float, tol: float, gap_nm: float = 0.0,
              method: str = "ros34pw2") -> dict:
    """One point at one rung: metrics of both windows, steps, wall time; ``gap_nm``
    starts the bit that many nanometres above the rock (a perturbation of the start);
    ``method`` the simulator's integration method (``Simulator(method=)``)."""
    wd, vd, k, c = POINTS[name]
    sc = Scenario.paper(wd_rpm=wd, vd_mm_s=vd, kmr_pct=k, cmr_pct=c).replace(
        rock_gap=gap_nm * 1e-9)
    sim = Simulator(sc, dt=dt, tol=tol, method=method)
    sim.reset_hanging()
    out = {"point": name, "dt": dt, "tol": tol, "gap_nm": gap_nm}
    if method != "ros34pw2":
        out["method"] = method
    t0 = time.perf_counter()
    try:
        rec_s = sim.run(WINDOWS["start-up"][1], sample_dt=None)
        sim.run(WINDOWS["window"][0], sample_dt=None)
        rec_w = sim.run(WINDOWS["window"][1], sample_dt=None)
    except SimulationDiverged as exc:
        out.update(error=str(exc), wall_s=time.perf_counter() - t0)
        return out
    out["wall_s"] = time.perf_counter() - t0
    out["start-up"] = acc_metrics(rec_s.acc, sc.wd)
    out["window"] = acc_metrics(rec_w.acc, sc.wd)
    acc_, rej = sim.steps
    out.update(accepted=acc_, rejected=rej, forced=sim.forced_steps)
    if method != "ros34pw2":
        out["fast_accepted"], out["fast_rejected"] = sim.fast_steps
    return out


def _close(a: float, b: float, metric: str, frac: float = 1.0) -> bool:
    tol = TOL[metric] * frac
    if metric == "stick" and abs(a - b) <= STICK_ABS * frac:
        return True
    return abs(a - b) <= tol * max(abs(b), 1e-12)


# -- results kept as they complete ------------------------------------------------------
def _encode(o):
    """``o`` as plain JSON, losslessly: tuples and dicts with non-string keys tagged."""
    if isinstance(o, dict):
        if all(isinstance(k, str) for k in o):
            return {k: _encode(v) for k, v in o.items()}
        return {"__map__": [[_encode(k), _encode(v)] for k, v in o.items()]}
    if isinstance(o, tuple):
        return {"__tuple__": [_encode(v) for v in o]}
    if isinstance(o, list):
        return [_encode(v) for v in o]
    return o.item() if hasattr(o, "item") and not isinstance(o, (str, bytes)) else o


def _decode(o):
    """The inverse of :func:`_encode`."""
    if isinstance(o, dict):
        if set(o) == {"__map__"}:
            return {_decode(k): _decode(v) for k, v in o["__map__"]}
        if set(o) == {"__tuple__"}:
            return tuple(_decode(v) for v in o["__tuple__"])
        return {k: _decode(v) for k, v in o.items()}
    if isinstance(o, list):
        return [_decode(v) for v in o]
    return o


def journalled_map(fn, jobs: list[tuple], workers: int, journal: Path | None = None,
                   pool: bool = True) -> list:
    """``[fn(*job) for job in jobs]``, on a pool of ``workers`` processes (``pool``) or in
    this process.  With ``journal`` (a JSON-lines file, named ``--out`` in errors) each
    result is appended as soon as it completes, and a run of the same jobs on the same
    code (:func:`drill_env._support.kernel_cache.source_hash`) reuses the results the
    file holds: an interrupted run keeps its work and the next one resumes it."""
    from drill_env._support.kernel_cache import source_hash

    code = source_hash()
    keys = [json.dumps(_encode(tuple(j))) for j in jobs]
    wanted, done = set(keys), {}
    if journal is not None and journal.is_file():
        for line in journal.read_text().splitlines():
            try:
                rec = json.loads(line)
            except ValueError:
                continue  # a line cut short by a crash
            if isinstance(rec, dict) and rec.get("code") == code and rec.get("job") in wanted:
                done[rec["job"]] = _decode(rec["result"])
        if done:
            print(f"{journal}: {len(done)} of {len(jobs)} results kept from an earlier run",
                  file=sys.stderr)
    out = [done.get(k) for k in keys]
    todo = [i for i, k in enumerate(keys) if k not in done]
    with _cli.writing("--out", journal) if journal is not None else contextlib.nullcontext():
        fh = open(journal, "a") if journal is not None else None
        try:
            def keep(i, r):
                out[i] = r
                if fh is not None:
                    fh.write(json.dumps({"code": code, "job": keys[i], "result": _encode(r)},
                                        default=float) + "\n")
                    fh.flush()

            if pool and todo:
                with ProcessPoolExecutor(workers) as ex:
                    futures = {ex.submit(fn, *jobs[i]): i for i in todo}
                    for f in as_completed(futures):
                        keep(futures[f], f.result())
            else:
                for i in todo:
                    keep(i, fn(*jobs[i]))
        finally:
            if fh is not None:
                fh.close()
    return out


def judge(runs: list[dict], perturbed: list[dict] = (),
          perturbed_default: list[dict] = ()) -> dict:
    """Per window and metric of one point (``runs`` loosest rung first, ``perturbed``
    the perturbed starts at the second-tightest rung, ``perturbed_default`` those at
    the default rung): the tight limit or spread and, per rung, the relative error and
    whether it passes (the default rung of a chaotic metric by its starts' median)."""
    ok_runs = [r for r in runs if "error" not in r]
    pert = [r for r in perturbed if "error" not in r]
    pdef = [r for r in perturbed_default if "error" not in r]
    verdict = {}
    if len(ok_runs) < 2:
        return {"error": "fewer than two rungs ran"}
    for wname in WINDOWS:
        verdict[wname] = {}
        for mname in METRICS:
            vals = [r[wname][mname] for r in ok_runs]
            pvals = [r[wname][mname] for r in pert]
            tight = (vals[-3:] if len(vals) >= 3 else vals[-2:]) + pvals
            converged = all(_close(v, vals[-1], mname, 1.0 / 3.0) for v in [vals[-2]] + pvals)
            lo, hi = min(tight), max(tight)
            rungs = []
            for i, (r, v) in enumerate(zip(ok_runs, vals)):
                family = None
                if i == 0 and not converged and pdef and r is runs[0]:
                    # the default, like with like: the median of its own starts
                    family = sorted([v] + [q[wname][mname] for q in pdef])
                    v = float(statistics.median(family))
                if converged:
                    # (stick: relative to the stick tolerance where the limit is ~0)
                    ref = max(abs(vals[-1]), STICK_ABS if mname == "stick" else 1e-12)
                    err = abs(v - vals[-1]) / ref
                    passed = _close(v, vals[-1], mname)
                    if i == 0 and pdef and r is runs[0]:
                        # a converged limit does not depend on the start, so neither
                        # may the default: each of its four starts, the worst printed
                        family = sorted([v] + [q[wname][mname] for q in pdef])
                        err = max(abs(x - vals[-1]) for x in family) / ref
                        passed = all(_close(x, vals[-1], mname) for x in family)
                else:
                    err = float("nan")
                    pad = TOL[mname] * max(abs(lo), abs(hi))
                    if mname == "stick":
                        pad = max(pad, STICK_ABS)
                    passed = lo - pad <= v <= hi + pad
                rung = {"dt": r["dt"], "tol": r["tol"], "value": v, "rel_err": err,
                        "pass": bool(passed)}
                if family is not None:
                    rung["starts"] = family
                rungs.append(rung)
            verdict[wname][mname] = {"converged": bool(converged), "limit": vals[-1],
                                     "spread": [lo, hi], "rungs": rungs}
    return verdict


def reference_runs(points, window: float, dt_tight: float, tol_tight: float) -> list[dict]:
    """scipy Radau and BDF against our tight run over ``[60, 60 + window]`` s."""
    from drill_env.sim.reference import solve_radau

    rows = []
    for name in points:
        wd, vd, k, c = POINTS[name]
        sc = Scenario.paper(wd_rpm=wd, vd_mm_s=vd, kmr_pct=k, cmr_pct=c)
        sim = Simulator(sc, dt=dt_tight, tol=tol_tight)
        sim.reset_hanging()
        sim.run(60.0, sample_dt=None)
        state = sim.state
        ours = sim.run(60.0 + window, sample_dt=1e-3)
        m_ours = acc_metrics(ours.acc, sc.wd)
        for method, rtol in (("Radau", 1e-6), ("BDF", 1e-6)):
            t0 = time.perf_counter()
            try:
                rec = solve_radau(sc, state, window, sample_dt=1e-3, rtol=rtol,
                                  atol_scale=rtol, max_step=dt_tight * 4, method=method)
            except RuntimeError as exc:
                rows.append({"point": name, "method": method, "error": str(exc)})
                continue
            wall = time.perf_counter() - t0
            si = _sampled_si(rec, sc)
            rows.append({"point": name, "method": method, "rtol": rtol, "wall_s": wall,
                         "steps": rec.acc["steps"], "si_bha": si,
                         "si_bha_ours_tight": m_ours["si_bha"],
                         "rel_diff": abs(si - m_ours["si_bha"]) / m_ours["si_bha"]})
    return rows


def _sampled_si(rec, sc) -> float:
    from drill_env.sim.metrics import smoothness_index
    return smoothness_index(rec.t, rec.w, rec.v_a, sc.wd, sc.vd)


def markdown(results: dict, ladder, ref_rows) -> str:
    lines = ["| point | window | metric | tight limit (spread) | converged | "
             + " | ".join(f"dt {dt:g}, tol {tol:g}" for dt, tol in ladder) + " |",
             "|---|---|---|---|---|" + "---:|" * len(ladder)]
    for name, v in results.items():
        if "error" in v:
            lines.append(f"| {name} | | | {v['error']} | | " + " | " * len(ladder))
            continue
        for wname in WINDOWS:
            for mname in METRICS:
                e = v[wname][mname]
                lim = (f"{e['limit']:.4g}" if e["converged"]
                       else f"[{e['spread'][0]:.4g}, {e['spread'][1]:.4g}]")
                cells = []
                for r in e["rungs"]:
                    mark = "" if r["pass"] else " ✗"
                    rel = "" if math.isnan(r["rel_err"]) else f" ({100 * r['rel_err']:.1f} %)"
                    cells.append(f"{r['value']:.4g}{rel}{mark}")
                cells += [""] * (len(ladder) - len(cells))
                lines.append(f"| {name} | {wname} | {mname} | {lim} | "
                             f"{'yes' if e['converged'] else 'no'} | " + " | ".join(cells) + " |")
    if ref_rows:
        lines += ["", "| point | solver | wall [s] | steps | SI_BHA | ours (tight) | rel. diff |",
                  "|---|---|---:|---:|---:|---:|---:|"]
        for r in ref_rows:
            if "error" in r:
                lines.append(f"| {r['point']} | {r['method']} | {r['error']} | | | | |")
                continue
            lines.append(f"| {r['point']} | {r['method']} rtol {r['rtol']:g} | "
                         f"{r['wall_s']:.2f} | {r['steps']:.0f} | {r['si_bha']:.4f} | "
                         f"{r['si_bha_ours_tight']:.4f} | {100 * r['rel_diff']:.2f} % |")
    return "\n".join(lines) + "\n"


#: the README block's rows: the issue's hard points and the paper's two settings
README_POINTS = ("100/100", "0.4/50", "0.4/100", "0.1/100", "90/5 rigid", "60/4 K0.4")
BLOCK = "convergence"


def _cell(e: dict, digits: int = 4) -> str:
    """A metric at the default rung with its error to the tight limit, or the spread."""
    r = e["rungs"][0]
    v = f"{r['value']:.{digits}g}"
    if e["converged"]:
        return f"{v} ({100 * r['rel_err']:.1f} %){'' if r['pass'] else ' ✗'}"
    lo, hi = e["spread"]
    return f"{v} in [{lo:.{digits}g}, {hi:.{digits}g}]{'' if r['pass'] else ' ✗'}"


def readme_block(results: dict, ladder, counts: str) -> str:
    """The README's summary: the default rung at the hard points (error to the tight
    limit in %, or the tight rungs' spread where the ladder does not converge)."""
    lines = ["", "<!-- generated by scripts/convergence.py --update-readme; do not edit -->",
             f"Default `dt {ladder[0][0]:g}, tol {ladder[0][1]:g}` against the ladder "
             + ", ".join(f"({dt:g}, {tol:g})" for dt, tol in ladder[1:])
             + f". {counts}", "",
             "| point | window | SI_bit | SI_BHA | stick | peak w / w_d |",
             "|---|---|---|---|---|---|"]
    for name in README_POINTS:
        v = results.get(name)
        if v is None or "error" in v:
            continue
        for wname in WINDOWS:
            lines.append(f"| {name} | {wname} | " + " | ".join(
                _cell(v[wname][m]) for m in METRICS) + " |")
    return "\n".join(lines) + "\n"


def plot(results: dict, runs: dict, ladder, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(6, 4))
    for mname, style in (("si_bha", "o-"), ("si_bit", "s--")):
        walls, med, worst = [], [], []
        for i, _ in enumerate(ladder[:-1]):
            errs, wall = [], 0.0
            for name, v in results.items():
                rr = runs[name]
                if "error" in v or i >= len(rr) or "error" in rr[i]:
                    continue
                wall += rr[i]["wall_s"]
                for wname in WINDOWS:
                    e = v[wname][mname]
                    if e["converged"]:
                        errs.append(max(e["rungs"][i]["rel_err"], 1e-6))
            if errs:
                walls.append(wall)
                med.append(float(np.median(errs)))
                worst.append(max(errs))
        ax.loglog(walls, med, style, label=f"{mname} median")
        ax.loglog(walls, worst, style, alpha=0.4, label=f"{mname} worst")
    ax.axhline(0.01, color="k", lw=0.5)
    ax.set_xlabel("wall time over the converged points [s]")
    ax.set_ylabel("relative error to the tight limit")
    ax.set_title("work-precision, ROS34PW2 ladder (loosest rung right)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter,
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results/convergence"),
                    help="output folder (default results/convergence)")
    ap.add_argument("--quick", action="store_true",
                    help=f"points {', '.join(QUICK_POINTS)} on the first 3 rungs")
    ap.add_argument("--points", nargs="+", default=None, metavar="NAME",
                    help="a subset of the validation set (default: all 28)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="processes (default: the core count, %(default)s here)")
    ap.add_argument("--ref-window", type=float, default=2.0,
                    help="seconds of the scipy Radau/BDF comparison (default 2; 0: none)")
    ap.add_argument("--update-readme", type=Path, default=None, metavar="README",
                    help="replace the convergence block of this README (full set only; default: no "
                         "file is changed)")
    ap.add_argument("--from-json", type=Path, default=None, metavar="JSON",
                    help="judge and write the tables of a previous run's convergence.json "
                         "instead of running (with --update-readme: its README block; "
                         "default: run)")
    ap.add_argument("--method", choices=METHODS, default="ros34pw2",
                    help="integration method of the default rung and its perturbed starts "
                         "(the tighter rungs stay ros34pw2, the reference; default "
                         "%(default)s)")
    ap.add_argument("--reference", type=Path, default=None, metavar="JSON",
                    help="take the tighter rungs and their perturbed starts from this "
                         "convergence.json of a ros34pw2 run on the same ladder and run "
                         "only the default rung (default: run every rung)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    names = list(a.points or (QUICK_POINTS if a.quick else POINTS))
    unknown = [n for n in names if n not in POINTS]
    if unknown:
        ap.error(f"--points: unknown {unknown}; known: {list(POINTS)}")
    if a.workers < 1:
        ap.error("--workers must be >= 1")
    if not (0.0 <= a.ref_window <= 60.0):
        ap.error("--ref-window must be in [0, 60] s")
    if a.update_readme is not None:
        if a.quick or a.points:
            ap.error("--update-readme needs the whole validation set (no --quick/--points)")
        if a.method != "ros34pw2" or a.reference is not None:
            ap.error("--update-readme writes the default method's block (no --method/--reference)")
        try:
            docblocks.read_block(a.update_readme.read_text(), BLOCK)
        except (OSError, ValueError) as exc:
            ap.error(f"--update-readme {a.update_readme}: {exc}")
    journal = a.out / "convergence.journal.jsonl"  # the points done so far (resumable)
    _cli.check_outputs(ap, ("--out", a.out, "dir"), ("--update-readme", a.update_readme, "file"),
                       *(("--out", a.out / f"convergence.{ext}", "file")
                         for ext in ("json", "md", "png")), ("--out", journal, "file", "resume"))
    ladder = QUICK_LADDER if a.quick else LADDER
    t0 = time.perf_counter()
    if a.from_json is not None:
        try:
            prev = json.loads(a.from_json.read_text())
            ladder = tuple(tuple(r) for r in prev["ladder"])
            runs, perturbed, ref_rows = prev["runs"], prev["perturbed"], prev["reference"]
            perturbed_default = prev.get("perturbed_default", {})
            names = list(runs)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            ap.error(f"--from-json {a.from_json}: not a convergence.json ({exc})")
        if a.update_readme is not None and set(names) != set(POINTS):
            ap.error("--update-readme needs the whole validation set")
        wall = prev.get("wall_s", float("nan"))
    else:
        ref = None
        if a.reference is not None:
            try:
                ref = json.loads(a.reference.read_text())
                if [tuple(r) for r in ref["ladder"]] != [tuple(r) for r in ladder]:
                    raise ValueError("another ladder")
                missing = [n for n in names if n not in ref["runs"]]
                if missing:
                    raise ValueError(f"no runs of {missing}")
            except (OSError, ValueError, KeyError, TypeError) as exc:
                ap.error(f"--reference {a.reference}: not a convergence.json of this ladder "
                         f"({exc})")
        extra = () if a.method == "ros34pw2" else (a.method,)
        jobs = [(n, *ladder[0], 0.0, *extra) for n in names]
        if ref is None:
            jobs += [(n, dt, tol, 0.0) for n in names for dt, tol in ladder[1:]]
            jobs += [(n, *ladder[-2], g) for n in names for g in PERTURB_NM]
        jobs += [(n, *ladder[0], g, *extra) for n in names for g in PERTURB_NM]
        out = journalled_map(run_point, jobs, a.workers, journal)
        if ref is not None:
            out += [r for n in names for r in ref["runs"][n][1:] + ref["perturbed"][n]]
        runs = {n: sorted((r for r in out if r["point"] == n and r["gap_nm"] == 0.0),
                          key=lambda r: -r["dt"]) for n in names}
        perturbed, perturbed_default = (
            {n: [r for r in out if r["point"] == n and r["gap_nm"] != 0.0
                 and (r["dt"], r["tol"]) == tuple(rung)] for n in names}
            for rung in (ladder[-2], ladder[0]))
        ref_rows = []
        if a.ref_window > 0:
            ref_names = [n for n in ("100/100", "0.4/50") if n in names]
            ref_rows = reference_runs(ref_names, a.ref_window, *ladder[-1])
        wall = time.perf_counter() - t0
    results = {n: judge(runs[n], perturbed[n], perturbed_default.get(n, ()))
               for n in names}
    _cli.write_text("--out", a.out / "convergence.json", json.dumps(
        {"ladder": ladder, "runs": runs, "perturbed": perturbed,
         "perturbed_default": perturbed_default, "verdicts": results,
         "perturb_nm": PERTURB_NM, "reference": ref_rows,
         "wall_s": wall, "default": [dyn.DEFAULT_TOL], "method": a.method}, indent=1, default=float))
    md = markdown(results, ladder, ref_rows)
    _cli.write_text("--out", a.out / "convergence.md", md)
    with _cli.writing("--out", a.out / "convergence.png"):
        plot(results, runs, ladder, a.out / "convergence.png")
    journal.unlink(missing_ok=True)  # the whole run is in convergence.json now
    n_fail = sum(1 for v in results.values() if "error" not in v
                 for w in WINDOWS for m in METRICS if not v[w][m]["rungs"][0]["pass"])
    n_conv = sum(1 for v in results.values() if "error" not in v
                 for w in WINDOWS for m in METRICS if v[w][m]["converged"])
    n_all = sum(1 for v in results.values() if "error" not in v) * len(WINDOWS) * len(METRICS)
    counts = (f"{n_conv} of {n_all} (point, window, metric) converge on the ladder; the "
              f"default passes {n_all - n_fail} of {n_all} (SI within 1 %, stick 5 %, peak "
              f"2 % of the tight limit at each of its four starts; a chaotic one: the "
              f"median of its four starts inside the spread of the tight rungs and their "
              f"perturbed starts)")
    print(md)
    print(f"{len(names)} points x {len(ladder)} rungs in {wall:.0f} s; {counts}; "
          f"tables in {a.out}")
    if a.update_readme is not None:
        docblocks.update_file(a.update_readme, BLOCK, readme_block(results, ladder, counts))
        print(f"updated the {BLOCK} block of {a.update_readme}")
    return 0


def entry() -> int:
    """The command line (``drill-env-convergence``, ``python scripts/convergence.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
