#!/usr/bin/env python3
"""The Liu et al. 2013 8-DOF model (``DrillString-Liu8DOF-v0``): bit speed and whirl
orbits at a low and a high drive speed, and stick-slip and whirl over the drive speed.

Each run starts on the stationary motion (:meth:`Liu8DOFModel.stationary`: the BHA
resting on the low side of the inclined hole) with the drill pipe (disk 1, in the
vertical casing) thrown against the casing wall, rolling backward -- the same
perturbation at every speed.  At a low drive speed (default 40 rpm) the bit falls into
stick-slip (the BHA's static wall friction) and the pipe leaves the wall; at a high one
(default 240 rpm) the bit turns smoothly and the pipe rolls round the casing in
backward whirl (the wall friction outruns the mud damping above ~80-110 rpm).  The
bottom row sweeps the drive speed: stick fraction of the bit and mean whirl rate of
the pipe (in units of the drive speed; rolling without slip is ``-R_tj / c_1``).

Example (from the repository root)::

    python scripts/fig_liu8dof.py                       # results/fig_liu8dof.png
    python scripts/fig_liu8dof.py --low-rpm 60 --high-rpm 300 --json results/liu8dof.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from agents.cli import common as _cli

from agents.cli.args import check_finite
from drill_env.models.base import ModelSimulator
from drill_env.models.liu8dof import VX1, VY1, X1, Y1, Liu8DOFModel, whirl_summary

RPM = math.pi / 30.0
SWEEP_RPM = (20, 40, 60, 90, 120, 150, 180, 220, 260, 300)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter,
                                 description="Liu 2013 8-DOF model: bit speed and whirl "
                                 "orbits at a low and a high drive speed, sweep over speed.")
    ap.add_argument("--out", type=Path, default=Path("results/fig_liu8dof.png"),
                    help="output figure (default results/fig_liu8dof.png)")
    ap.add_argument("--json", type=Path, default=None,
                    help="also write the metrics as JSON (default: not written)")
    ap.add_argument("--low-rpm", type=float, default=40.0, help="low drive speed [rpm] (> 0)")
    ap.add_argument("--high-rpm", type=float, default=240.0,
                    help="high drive speed [rpm] (> 0)")
    ap.add_argument("--duration", type=float, default=60.0,
                    help="simulated time per run [s] (>= 10); metrics over its second half")
    ap.add_argument("--no-sweep", action="store_true", help="skip the speed sweep row")
    return ap


def simulate(rpm: float, duration: float):
    """Run from the stationary motion with the pipe thrown rolling against the casing;
    returns the model, the recording (10 ms samples) and the metrics of the second half."""
    m = Liu8DOFModel(omega_0=rpm * RPM)
    P = m.params
    wd = m.setpoints()[0]
    st = m.stationary()
    st.y[[X1, Y1, VX1]] = [-(P.clearance_1 + 1e-3), 0.0, 0.0]
    st.y[VY1] = P.pipe.R_tj * wd
    sim = ModelSimulator(m)
    sim.reset(st)
    t0 = time.perf_counter()
    rec = sim.advance(duration, sample_dt=0.01)
    wall = time.perf_counter() - t0
    k = rec.t > duration / 2
    w = rec.w2[k] / wd
    pipe = whirl_summary(rec.t[k], rec.x1[k], rec.y1[k], P.clearance_1, rec.w1[k])
    bha = whirl_summary(rec.t[k], rec.x2[k], rec.y2[k], P.clearance_2, rec.w2[k])
    metrics = {"rpm": rpm, "stick_fraction": float(np.mean(w < 0.01)),
               "w_min_ratio": float(w.min()), "w_max_ratio": float(w.max()),
               "pipe_whirl": pipe["direction"], "pipe_whirl_rate_ratio": pipe["whirl_rate"] / wd,
               "pipe_contact_fraction": pipe["contact_fraction"],
               "bha_contact_fraction": bha["contact_fraction"],
               "bha_contact_events": bha["contact_events"], "realtime_factor": duration / wall,
               "steps": list(sim.steps)}
    return m, rec, metrics


def plot(path: Path, runs, sweep) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nrow = 3 if sweep else 2
    fig, ax = plt.subplots(nrow, 2, figsize=(12, 3.6 * nrow),
                           gridspec_kw={"width_ratios": [2.2, 1]})
    for r, (m, rec, met) in enumerate(runs):
        wd = m.setpoints()[0]
        a = ax[r, 0]
        a.plot(rec.t, rec.w2 / wd, lw=0.7, label="bit (disk 2)")
        a.plot(rec.t, rec.w1 / wd, lw=0.5, alpha=0.7, label="pipe (disk 1)")
        a.axhline(0.0, color="k", lw=0.5)
        a.set_xlabel("t [s]")
        a.set_ylabel(r"$\dot\varphi / \Omega_0$")
        a.set_title(f"{met['rpm']:g} rpm: stick {100 * met['stick_fraction']:.0f} %, "
                    f"pipe whirl {met['pipe_whirl']}")
        a.legend(loc="upper right", fontsize=8)
        b = ax[r, 1]
        k = rec.t > rec.t[-1] / 2
        P = m.params
        th = np.linspace(0, 2 * math.pi, 200)
        for c, name in ((P.clearance_1, "casing (disk 1)"), (P.clearance_2, "hole (disk 2)")):
            b.plot(100 * c * np.cos(th), 100 * c * np.sin(th), "k:", lw=0.7)
        b.plot(100 * rec.x1[k], 100 * rec.y1[k], lw=0.6, label="pipe (disk 1)")
        b.plot(100 * rec.x2[k], 100 * rec.y2[k], lw=1.2, label="BHA (disk 2)")
        b.set_aspect("equal")
        b.set_xlabel("x [cm] (low side +x)")
        b.set_ylabel("y [cm]")
        b.set_title("whirl orbits, second half", fontsize=9)
        b.legend(loc="lower left", fontsize=7)
    if sweep:
        rpm = [s["rpm"] for s in sweep]
        a = ax[2, 0]
        a.plot(rpm, [100 * s["stick_fraction"] for s in sweep], "o-")
        a.set_xlabel("drive speed [rpm]")
        a.set_ylabel("bit stick fraction [%]")
        a.set_title("stick-slip at low drive speed only")
        b = ax[2, 1]
        b.plot(rpm, [s["pipe_whirl_rate_ratio"] for s in sweep], "s-", color="C1")
        P = runs[0][0].params
        b.axhline(-P.pipe.R_tj / P.clearance_1, color="k", lw=0.5, ls="--")
        b.set_xlabel("drive speed [rpm]")
        b.set_ylabel("pipe whirl rate / drive speed")
        b.set_title("backward whirl (rolling: dashed)", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    check_finite(ap, a, ("low_rpm", "high_rpm", "duration"))
    _cli.check_range(ap, "", (a.low_rpm, a.high_rpm), 0.0, 1000.0, "rpm", lo_open=True,
                     names=("--low-rpm", "--high-rpm"))
    _cli.check_number(ap, "--duration", a.duration, 10.0, 3600.0, "s")
    _cli.check_outputs(ap, ("--out", a.out, "figure"), ("--json", a.json, "file"))
    runs = [simulate(rpm, a.duration) for rpm in (a.low_rpm, a.high_rpm)]
    sweep = None if a.no_sweep else [simulate(rpm, a.duration)[2] for rpm in SWEEP_RPM]
    for _, _, met in runs:
        print(json.dumps(met))
    if sweep:
        print(f"{'rpm':>5} {'stick':>6} {'pipe whirl':>11} {'rate/W0':>8} {'x real time':>11}")
        for s in sweep:
            print(f"{s['rpm']:5g} {s['stick_fraction']:6.3f} {s['pipe_whirl']:>11} "
                  f"{s['pipe_whirl_rate_ratio']:8.3f} {s['realtime_factor']:11.0f}")
    if a.json is not None:  # the numbers first: a failed figure does not lose them
        _cli.write_text("--json", a.json,
                        json.dumps({"runs": [r[2] for r in runs], "sweep": sweep}, indent=1))
        print(f"wrote {a.json}")
    with _cli.writing("--out", a.out):
        plot(a.out, runs, sweep)
    print(f"wrote {a.out}")
    return 0


def entry() -> int:
    """The command line (``drill-env-fig-liu8dof``, ``python scripts/fig_liu8dof.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
