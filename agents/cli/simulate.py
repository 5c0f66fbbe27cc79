#!/usr/bin/env python3
"""Simulate the paper's scenario: lower the hanging string onto the rock, drill,
print the metrics over a window, optionally write them as JSON and plot Fig. 4.

Example (from the repository root, after ``pip install -e .``)::

    python scripts/simulate.py --plot results/fig4.png --json results/paper.json
    python scripts/simulate.py --kmr-pct 0.4 --cmr-pct 50 --t-end 200
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from agents.cli import common as _cli
from agents.cli import args as cli
from drill_env.sim.metrics import to_jsonable
from drill_env.sim.options import OptionError
from drill_env.sim.simulator import (DEFAULT_DT, DEFAULT_TOL, Scenario, SimulationDiverged,
                                     Simulator, check_dt, check_sampling, check_tol, summarize)

# unit of each metric for the printed table
UNITS = {
    "si_bha": "-", "si_bit": "-", "rms_w": "-", "rms_v_bha": "-", "rms_v_bit": "-",
    "ssi": "-", "stick_fraction": "-", "stick_period_s": "s", "max_bit_speed_ratio": "-",
    "min_bit_speed_ratio": "-", "off_bottom_fraction": "-", "rop_mm_s": "mm/s",
    "mse_mpa": "MPa", "energy_per_m_mj": "MJ/m", "osc_period_s": "s", "window_s": "s",
    "wall_s": "s", "sim_s": "s", "realtime_factor": "sim s / wall s",
    "steps_accepted": "", "steps_rejected": "", "steps_forced": "",
    "wd_rpm": "rpm", "vd_mm_s": "mm/s", "kmr_pct": "%", "cmr_pct": "%", "dt": "s",
    "tol": "-", "window_start": "s",
}


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        formatter_class=_cli.HelpFormatter,
        description="Simulate the paper's drilling scenario (hanging start, ramped feed) "
                    "and report the drilling metrics over [window-start, t-end].")
    ap.add_argument("--wd-rpm", type=float, default=120.0,
                    help="rotary-table speed set-point w_d [rpm] (default 120)")
    ap.add_argument("--vd-mm-s", type=float, default=7.0,
                    help="top feed set-point V_d [mm/s] (default 7)")
    ap.add_argument("--kmr-pct", type=float, default=100.0,
                    help="absorber stiffness K_mr, %% of its maximum, in (0, 100] (default 100)")
    ap.add_argument("--cmr-pct", type=float, default=100.0,
                    help="absorber damping C_mr, %% of its maximum, in (0, 100] (default 100)")
    ap.add_argument("--t-end", type=float, default=150.0,
                    help="simulated time [s] (default 150)")
    ap.add_argument("--window-start", type=float, default=60.0,
                    help="start of the metrics window [s] (default 60); it ends at t-end")
    ap.add_argument("--dt", type=float, default=DEFAULT_DT,
                    help=f"largest integrator step [s], in (0, 0.01] (default {DEFAULT_DT:g}); "
                         "the adaptive step goes below it")
    ap.add_argument("--tol", type=float, default=DEFAULT_TOL,
                    help=f"local error tolerance, in (0, 0.1] (default {DEFAULT_TOL:g})")
    ap.add_argument("--sample-dt", type=float, default=0.01,
                    help="recording interval [s] (default 0.01)")
    ap.add_argument("--json", metavar="PATH", type=Path,
                    help="write the metrics, run statistics and inputs as JSON (default: not "
                         "written)")
    ap.add_argument("--plot", metavar="PATH", type=Path,
                    help="save the Fig. 4 style figure (PNG, PDF, SVG... by suffix; default: no "
                         "figure)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def check_args(ap: argparse.ArgumentParser, a: argparse.Namespace) -> None:
    """Reject bad arguments with an argparse error (exit code 2), not a traceback."""
    cli.check_finite(ap, a, ("wd_rpm", "vd_mm_s", "kmr_pct", "cmr_pct", "t_end",
                             "window_start", "dt", "tol", "sample_dt"))
    cli.check_setpoints(ap, a)
    cli.check_pct(ap, "kmr_pct", [a.kmr_pct])
    cli.check_pct(ap, "cmr_pct", [a.cmr_pct])
    cli.check_window(ap, a)
    if not 0 < a.dt <= 0.01:
        ap.error(f"--dt must be in (0, 0.01] s, got {a.dt:g}")
    if not 0 < a.tol <= 0.1:
        ap.error(f"--tol must be in (0, 0.1], got {a.tol:g}")
    try:  # the library's bounds (drill_env.sim.simulator), before anything runs
        Scenario.paper(wd_rpm=a.wd_rpm, vd_mm_s=a.vd_mm_s, kmr_pct=a.kmr_pct, cmr_pct=a.cmr_pct)
        check_dt(a.dt)
        check_tol(a.tol)
        check_sampling(a.t_end, a.sample_dt, name="t_end")
    except OptionError as exc:
        ap.error(f"--{str(exc).replace('_', '-')}")
    _cli.check_outputs(ap, ("--json", a.json, "file"), ("--plot", a.plot, "figure"))


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, int):
        return f"{v:d}"
    return f"{v:.6g}"


def print_table(result: dict, file=sys.stdout) -> None:
    width = max(len(k) for k in result)
    for k, v in result.items():
        unit = UNITS.get(k, "")
        print(f"  {k:<{width}}  {_fmt(v):>12}  {unit}".rstrip(), file=file)


def _warm_up() -> None:
    """Load (or compile) the numba kernels so that wall_s times the run only."""
    sim = Simulator(Scenario.paper())
    sim.reset_hanging()
    sim.run(1e-3, sample_dt=1e-3)


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    check_args(ap, a)

    sc = Scenario.paper(wd_rpm=a.wd_rpm, vd_mm_s=a.vd_mm_s, kmr_pct=a.kmr_pct,
                        cmr_pct=a.cmr_pct)
    _warm_up()
    sim = Simulator(sc, dt=a.dt, tol=a.tol)
    sim.reset_hanging()
    t_wall = time.perf_counter()
    try:
        rec = sim.run(a.t_end, sample_dt=a.sample_dt, progress=not a.no_progress)
    except SimulationDiverged as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    wall = time.perf_counter() - t_wall
    acc, rej = sim.steps

    result = summarize(rec, sc, a.window_start)
    result.update(
        wall_s=wall, sim_s=a.t_end, realtime_factor=a.t_end / wall if wall > 0 else math.inf,
        steps_accepted=acc, steps_rejected=rej, steps_forced=sim.forced_steps,
        wd_rpm=a.wd_rpm, vd_mm_s=a.vd_mm_s, kmr_pct=a.kmr_pct, cmr_pct=a.cmr_pct,
        dt=a.dt, tol=a.tol, window_start=a.window_start)

    print(f"w_d = {a.wd_rpm:g} rpm, V_d = {a.vd_mm_s:g} mm/s, K_mr = {a.kmr_pct:g} %, "
          f"C_mr = {a.cmr_pct:g} %; metrics over [{a.window_start:g}, {a.t_end:g}] s")
    print_table(result)

    if a.json is not None:
        _cli.write_text("--json", a.json,
                        json.dumps(to_jsonable(result), allow_nan=False, indent=2) + "\n")
        print(f"wrote {a.json}")
    if a.plot is not None:
        from drill_env.analysis.plots import plot_fig4
        with _cli.writing("--plot", a.plot):
            plot_fig4(rec, sc, path=a.plot)
        print(f"wrote {a.plot}")
    return 0


def entry() -> int:
    """The command line (``drill-env-simulate``, ``python scripts/simulate.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
