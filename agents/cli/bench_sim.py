"""Benchmark the simulator: simulated seconds per wall second on one core.

For the paper's 150 s scenario (hanging start, 120 rpm, 7 mm/s) at the absorber
settings 100 %/100 % and 0.4 %/50 %, at the default (converged) integrator
settings, after a warm-up that excludes numba's compilation.  Beside it, in the
same run, scipy's Radau (``drill_env.sim.reference.solve_radau``: the same
right-hand side, an independent integrator and delay) on the same window, and
the peak memory.

    python scripts/bench_sim.py                 # full: Radau over the whole 150 s
    python scripts/bench_sim.py --radau-window 10   # Radau over 60-70 s only (faster)

Then, for each case, where the integrator's work goes over the window ``[60, t_end]``:
the accepted and rejected steps split by the bit's speed at the step's start (stuck
below 1 % of the set-point, 1-30 %, 30-150 %, above), against the share of the time the
bit spends there.  (The kernel pauses after every step, which does not change the
steps: it returns after a step, never cutting one short.)  From the same split over the
whole run, :func:`stuck_ceiling` bounds what a switched stick phase (the stuck bit
integrated without the regularised friction, issue 32 item 3) could save: the attempts
(accepted + rejected) taken while the bit is stuck, over the window and over the run.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
import tracemalloc
from pathlib import Path

from agents.cli import common as _cli
import numpy as np

from drill_env.sim import dynamics as dyn
from drill_env.sim.reference import solve_radau
from drill_env.sim.simulator import DEFAULT_DT, DEFAULT_TOL, Scenario, Simulator, summarize


T_END_MAX = 3600.0  #: simulated seconds per case
RADAU_WINDOW_MAX = 150.0  #: seconds of scipy Radau per case (~1000x slower)
RADAU_RTOL_MIN = 1e-10


def run_ours(sc, t_end):
    sim = Simulator(sc)
    sim.reset_hanging()
    t0 = time.perf_counter()
    rec = sim.run(t_end, sample_dt=0.01)
    wall = time.perf_counter() - t0
    return sim, rec, wall


#: bands of the bit's speed w / w_d for :func:`steps_by_phase` (lower edges)
PHASES = (("stuck (< 1 %)", 0.0), ("1-30 %", 0.01), ("30-150 %", 0.3), ("> 150 %", 1.5))


def steps_by_phase(sim, t_end: float) -> list[dict]:
    """The integrator's steps from ``sim``'s state to ``t_end`` split by the bit's speed
    (``w / w_d``, :data:`PHASES`) at each step's start: the shares of the time, of the
    accepted and of the rejected steps, and the mean accepted step [s].  The simulator
    is left where it was: the steps run on a copy of its state, one kernel call each."""
    st = sim.state
    sc = sim.scenario
    hst = np.zeros(dyn.NHST)
    acc = np.zeros(dyn.NACC)
    rec = np.empty((1, dyn.NOBS))
    edges = np.array([edge for _, edge in PHASES[1:]])
    tot = np.zeros((len(PHASES), 3))  # per phase: time, accepted, rejected
    t = st.t
    while t < t_end - 1e-9:
        k = int(np.searchsorted(edges, st.y[dyn.W] / sc.wd, side="right"))
        a0, r0 = hst[1], hst[2]
        status, t_new, _ = dyn.advance(st.y, st.profile, st.meta, t, t_end, sim.dt, sim.tol,
                                       hst, st.drive, sim.p, sc.wd, sc.vd, 0.0, 0.0, rec, acc,
                                       t + 1e-12)
        if status != dyn.OK:
            raise RuntimeError(f"the phase split diverged at t = {t:.3f} s")
        tot[k] += (t_new - t, hst[1] - a0, hst[2] - r0)
        t = t_new
    share = tot / np.maximum(tot.sum(axis=0), 1e-300)
    return [{"phase": name, "time": share[k, 0], "accepted": share[k, 1],
             "rejected": share[k, 2], "mean_step_s": tot[k, 0] / max(tot[k, 1], 1.0),
             "n_accepted": int(tot[k, 1]), "n_rejected": int(tot[k, 2])}
            for k, (name, _) in enumerate(PHASES)]


def stuck_ceiling(*splits: list[dict]) -> tuple[float, float]:
    """The share of the integrator's attempts (accepted + rejected) that start with the bit
    stuck (the first band of :data:`PHASES`) over the :func:`steps_by_phase` splits
    given (consecutive windows of one run), and the ceiling ``1 / (1 - share)``: how
    many times fewer attempts there would be if every stuck step were free."""
    stuck = sum(q[0]["n_accepted"] + q[0]["n_rejected"] for q in splits)
    total = sum(b["n_accepted"] + b["n_rejected"] for q in splits for b in q)
    share = stuck / total if total else 0.0
    return share, 1.0 / (1.0 - share) if share < 1.0 else float("inf")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter,
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=150.0,
                    help=f"simulated seconds per case, in [1, {T_END_MAX:g}] (default 150)")
    ap.add_argument("--radau-window", type=float, default=None,
                    help=f"Radau over [60, 60 + W] s from the same state, W in (0, "
                         f"{RADAU_WINDOW_MAX:g}] (default: the whole run, then --t-end "
                         f"<= {RADAU_WINDOW_MAX:g})")
    ap.add_argument("--radau-rtol", type=float, default=1e-6,
                    help=f"Radau's rtol, in [{RADAU_RTOL_MIN:g}, 1e-2] (default 1e-6)")
    ap.add_argument("--no-radau", action="store_true",
                    help="skip the scipy Radau reference (only the simulator is timed)")
    ap.add_argument("--no-phases", action="store_true",
                    help="skip the split of the steps by the bit's speed")
    ap.add_argument("--json", type=Path, default=None,
                    help="also write the rows and the peak RSS as JSON (default: not written)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    # bounds up front: Radau is ~1000x slower than the simulator, so its window and
    # tolerance bound the run (rtol 0 never finished)
    _cli.check_number(ap, "--t-end", args.t_end, 1.0, T_END_MAX, "s")
    if args.radau_window is not None:
        _cli.check_number(ap, "--radau-window", args.radau_window, 0.0, RADAU_WINDOW_MAX, "s",
                          lo_open=True)
    elif not args.no_radau and args.t_end > RADAU_WINDOW_MAX:
        ap.error(f"--t-end {args.t_end:g} s with Radau over the whole run: at most "
                 f"{RADAU_WINDOW_MAX:g} s (or give --radau-window / --no-radau)")
    _cli.check_number(ap, "--radau-rtol", args.radau_rtol, RADAU_RTOL_MIN, 1e-2)
    _cli.check_outputs(ap, ("--json", args.json, "file"))

    cases = [(100.0, 100.0), (0.4, 50.0)]
    # warm-up: compile the kernels (cached on disk afterwards)
    warm = Simulator(Scenario.paper())
    warm.reset_hanging()
    warm.run(0.5, sample_dt=0.01)
    rows = []
    print(f"drill_env simulator benchmark: paper scenario 120 rpm / 7 mm/s, {args.t_end:g} s, "
          f"max step {DEFAULT_DT:g} s, tol {DEFAULT_TOL:g} (adaptive ROS34PW2)")
    for kp, cp in cases:
        sc = Scenario.paper(kmr_pct=kp, cmr_pct=cp)
        sim, rec, wall = run_ours(sc, args.t_end)
        tracemalloc.start()  # a second, untimed run for the Python-side peak
        run_ours(sc, args.t_end)
        _, py_peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        s = summarize(rec, sc, window_start=min(60.0, args.t_end / 2))
        acc, rej = sim.steps
        row = {"case": f"{kp:g}%/{cp:g}%", "sim_s": args.t_end, "wall_s": wall,
               "realtime_factor": args.t_end / wall, "steps_accepted": acc,
               "steps_rejected": rej, "steps_forced": sim.forced_steps,
               "us_per_step": wall / (acc + rej) * 1e6, "py_peak_mb": py_peak / 2**20,
               "si_bha": s["si_bha"], "si_bit": s["si_bit"]}
        if not args.no_phases and args.t_end > 60.0:
            at60 = Simulator(sc)
            at60.reset_hanging()
            start_up = steps_by_phase(at60, 60.0)
            at60.run(60.0, sample_dt=None)
            row["phases"] = steps_by_phase(at60, args.t_end)
            row["stuck_share_window"], row["stuck_ceiling_window"] = stuck_ceiling(
                row["phases"])
            row["stuck_share_run"], row["stuck_ceiling_run"] = stuck_ceiling(
                start_up, row["phases"])
        if not args.no_radau:
            if args.radau_window is None:
                t_a, dur = 0.0, args.t_end
                start = Simulator(sc)
                start.reset_hanging()
                st = start.state
            else:
                t_a, dur = 60.0, args.radau_window
                start = Simulator(sc)
                start.reset_hanging()
                start.run(t_a, sample_dt=None)
                st = start.state
            ours = Simulator(sc)
            ours.reset(st)
            t0 = time.perf_counter()
            ours.advance(dur, sample_dt=0.01)
            wall_ours = time.perf_counter() - t0
            t0 = time.perf_counter()
            ref = solve_radau(sc, st, dur, None, sample_dt=0.01, rtol=args.radau_rtol,
                              atol_scale=args.radau_rtol)
            wall_ref = time.perf_counter() - t0
            row.update({"radau_window_s": [t_a, t_a + dur], "radau_wall_s": wall_ref,
                        "ours_same_window_wall_s": wall_ours,
                        "speedup_vs_radau": wall_ref / wall_ours,
                        "radau_steps": int(ref.acc["steps"]), "radau_nfev": int(ref.acc["nfev"])})
        rows.append(row)
    peak_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"\n{'case':>10} {'x real time':>12} {'wall s':>8} {'steps':>10} {'us/step':>8} "
          f"{'Radau x':>9} {'si_bha':>8} {'si_bit':>8}")
    for r in rows:
        rx = f"{r['speedup_vs_radau']:9.0f}" if "speedup_vs_radau" in r else f"{'-':>9}"
        print(f"{r['case']:>10} {r['realtime_factor']:12.0f} {r['wall_s']:8.2f} "
              f"{r['steps_accepted']:10d} {r['us_per_step']:8.2f} {rx} {r['si_bha']:8.4f} "
              f"{r['si_bit']:8.4f}")
    for r in rows:
        if "speedup_vs_radau" in r:
            print(f"  {r['case']}: Radau (rtol {args.radau_rtol:g}) over {r['radau_window_s']} s took "
                  f"{r['radau_wall_s']:.1f} s wall ({r['radau_steps']} steps, {r['radau_nfev']} RHS "
                  f"calls); drill_env {r['ours_same_window_wall_s']:.3f} s on the same window")
    for r in rows:
        if "phases" in r:
            print(f"  {r['case']}: steps over [60, {args.t_end:g}] s by the bit's speed w / w_d "
                  f"at the step's start (shares of the window)")
            print(f"    {'phase':>14} {'time':>6} {'accepted':>9} {'rejected':>9} "
                  f"{'mean step ms':>13}")
            for q in r["phases"]:
                print(f"    {q['phase']:>14} {q['time']:6.1%} {q['accepted']:9.1%} "
                      f"{q['rejected']:9.1%} {q['mean_step_s'] * 1e3:13.3f}")
            print(f"    a switched stick phase saves at most the stuck attempts: "
                  f"{r['stuck_share_window']:.1%} of the window's ({r['stuck_ceiling_window']:.2f} x "
                  f"fewer), {r['stuck_share_run']:.1%} of the run's over [0, {args.t_end:g}] s "
                  f"({r['stuck_ceiling_run']:.2f} x)")
    print(f"peak resident memory of this process: {peak_rss:.0f} MiB "
          f"(Python-side peak during a run: {max(r['py_peak_mb'] for r in rows):.1f} MiB)")
    if args.json:
        _cli.write_text("--json", args.json,
                        json.dumps({"rows": rows, "peak_rss_mib": peak_rss}, indent=2))
    return 0


def entry() -> int:
    """The command line (``drill-env-bench-sim``, ``python scripts/bench_sim.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
