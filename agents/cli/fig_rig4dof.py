#!/usr/bin/env python3
"""The 4-DOF rig without absorber against the main model with a stiff absorber.

At the paper's critical point (120 rpm, 7 mm/s, the Kamel start: the string hanging,
lowered onto the rock by the drawworks ramp) the script simulates the rig with the
bit rigid on the BHA (``RigParams.rig4dof()``, ``DrillString-Rig4DOF-v0``) and the
main model with the absorber at 100 % and at 10 000 % of its maxima (``K_mr`` and
``C_mr`` scaled together), and draws the plot of Eliyathamby's 2016 thesis (seed
003, Figs 6-8: bit bounce at the start, then stick-slip): bit speed and WOB over the
whole run and zoomed on the bit bounce and on a stick-slip cycle, the bit axial
velocity during the bounce, and the convergence of the absorber model to the rigid
rig over the bounce window (largest trace difference against ``K_mr``: ~1/K, down to
the integrator's tolerance at 100 000 %).  Later the traces part (the stick-slip
cycle amplifies any difference; its phase differs, its shape and statistics agree).

Example (from the repository root)::

    python scripts/fig_rig4dof.py                          # results/fig_rig4dof.png
    python scripts/fig_rig4dof.py --t-end 300 --json results/fig_rig4dof.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from agents.cli import common as _cli

from drill_env.sim.options import OPTIONS
from drill_env.sim.params import RigParams
from drill_env.sim.simulator import RPM, Scenario, Simulator, summarize

#: absorber maxima scale factors of the convergence panel (1 = the device's 100 %)
FACTORS = (1.0, 10.0, 100.0, 1000.0)
BOUNCE_S = 2.0  #: the bit-bounce window of the convergence panel [s]


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter,
                                 description="Rigid-bit 4-DOF rig vs the main model with a "
                                 "stiff absorber at the critical point (bit speed, WOB).")
    ap.add_argument("--out", type=Path, default=Path("results/fig_rig4dof.png"),
                    help="output figure (default results/fig_rig4dof.png)")
    ap.add_argument("--json", type=Path, default=None,
                    help="also write the metrics and the convergence errors as JSON "
                         "(default: not written)")
    ap.add_argument("--t-end", type=float, default=150.0, help="simulated time [s] (> 70)")
    ap.add_argument("--wd-rpm", type=float, default=120.0, help="table speed [rpm] (> 0)")
    ap.add_argument("--vd-mm-s", type=float, default=7.0, help="feed [mm/s] (> 0)")
    return ap


def stiff(factor: float) -> RigParams:
    """The main model with the absorber's 100 % values scaled by ``factor``."""
    p = RigParams()
    return p.replace(K_mr_max=p.K_mr_max * factor, C_mr_max=p.C_mr_max * factor)


def simulate(params: RigParams, t_end: float, wd_rpm: float, vd_mm_s: float):
    """The paper's start at the operating point, sampled every 10 ms."""
    sc = Scenario.paper(wd_rpm=wd_rpm, vd_mm_s=vd_mm_s, params=params)
    sim = Simulator(sc)
    sim.reset_hanging()
    return sc, sim.run(t_end, sample_dt=0.01)


def convergence(ref_bounce, wd_rpm, vd_mm_s) -> dict:
    """Largest difference to the rigid rig over the bounce window, per factor."""
    out = {"factor": list(FACTORS), "w_rad_s": [], "v_bit_m_s": [], "wob_n": []}
    for f in FACTORS:
        _, rec = simulate(stiff(f), BOUNCE_S, wd_rpm, vd_mm_s)
        for key, name in (("w_rad_s", "w"), ("v_bit_m_s", "v_bit"), ("wob_n", "wob")):
            out[key].append(float(np.max(np.abs(getattr(rec, name) - getattr(ref_bounce, name)))))
    return out


def plot(path: Path, runs: dict, conv: dict, t_end: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    style = {"rigid (4-DOF)": dict(color="k", lw=1.1),
             "absorber 100 %": dict(color="tab:orange", lw=0.8, ls="--"),
             "absorber 10 000 %": dict(color="tab:blue", lw=0.8, ls=":")}
    fig, ax = plt.subplots(3, 2, figsize=(12, 10.5))
    t_cyc = (max(t_end - 10.0, 0.0), t_end)
    for name, (sc, rec) in runs.items():
        st = style[name]
        ax[0, 0].plot(rec.t, rec.w / RPM, label=name, **st)
        ax[0, 1].plot(rec.t, rec.wob / 1e3, **st)
        cyc = (rec.t >= t_cyc[0]) & (rec.t <= t_cyc[1])
        ax[1, 0].plot(rec.t[cyc], rec.w[cyc] / RPM, **st)
        early = rec.t <= 3.0
        ax[1, 1].plot(rec.t[early], rec.wob[early] / 1e3, **st)
        ax[2, 0].plot(rec.t[early], rec.v_bit[early] * 1e3, **st)
    titles = ("bit speed", "weight on bit", "bit speed, the last 10 s (stick-slip; phases differ)",
              "WOB during the bit bounce", "bit axial velocity during the bit bounce")
    ylabels = ("w [rpm]", "WOB [kN]", "w [rpm]", "WOB [kN]", "v_bit [mm/s]")
    for a, title, yl in zip(ax.flat, titles, ylabels):
        a.set_title(title, fontsize=10)
        a.set_ylabel(yl)
        a.set_xlabel("t [s]")
        a.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8, loc="upper left")
    k_pct = 100.0 * np.asarray(conv["factor"])
    a = ax[2, 1]
    for key, lab in (("w_rad_s", "w [rad/s]"), ("v_bit_m_s", "v_bit [m/s]"), ("wob_n", "WOB [kN]")):
        vals = np.asarray(conv[key]) / (1e3 if key == "wob_n" else 1.0)
        a.loglog(k_pct, vals, "o-", label=lab)
    ref = np.asarray(conv["wob_n"][0]) / 1e3 * k_pct[0] / k_pct
    a.loglog(k_pct, ref, "k--", lw=0.8, label="1 / K_mr")
    a.set_title(f"largest difference to the rigid rig, 0-{BOUNCE_S:g} s", fontsize=10)
    a.set_xlabel("absorber K_mr, C_mr [% of the device's maxima]")
    a.grid(alpha=0.3, which="both")
    a.legend(fontsize=8)
    sc = next(iter(runs.values()))[0]
    fig.suptitle(f"4-DOF rig (bit rigid on the BHA) vs the main model with a stiff absorber: "
                 f"{sc.wd / RPM:g} rpm, {sc.vd * 1e3:g} mm/s, hanging start")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    for name in ("t_end", "wd_rpm", "vd_mm_s"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v > 0):
            ap.error(f"--{name.replace('_', '-')} must be a finite number > 0, got {v}")
    if args.t_end <= 70.0:
        ap.error(f"--t-end must exceed 70 s (metrics over 60 s to the end), got {args.t_end}")
    _cli.check_number(ap, "--t-end", args.t_end, 70.0, 86_400.0, "s")
    for flag, name in (("--wd-rpm", "wd_rpm"), ("--vd-mm-s", "vd_mm_s")):
        opt = OPTIONS[name]
        _cli.check_number(ap, flag, getattr(args, name), *opt.range, opt.unit)
    _cli.check_outputs(ap, ("--out", args.out, "figure"), ("--json", args.json, "file"))
    args.out.parent.mkdir(parents=True, exist_ok=True)  # fail before simulating
    cases = {"rigid (4-DOF)": RigParams.rig4dof(), "absorber 100 %": stiff(1.0),
             "absorber 10 000 %": stiff(100.0)}
    runs, metrics = {}, {}
    for name, params in cases.items():
        sc, rec = simulate(params, args.t_end, args.wd_rpm, args.vd_mm_s)
        runs[name] = (sc, rec)
        m = summarize(rec, sc, window_start=60.0)
        m["off_bottom_fraction_0_20s"] = summarize(rec, sc, 0.0, 20.0)["off_bottom_fraction"]
        metrics[name] = m
        print(f"{name:18s} SI {m['si_bha']:.4f}  stick {m['stick_fraction']:.4f}  period "
              f"{m['stick_period_s']:.3f} s  w {m['min_bit_speed_ratio']:.2f}-"
              f"{m['max_bit_speed_ratio']:.2f} w_d  off bottom (0-20 s) "
              f"{m['off_bottom_fraction_0_20s']:.3f}")
    bounce = runs["rigid (4-DOF)"][1].window(0.0, BOUNCE_S)
    conv = convergence(bounce, args.wd_rpm, args.vd_mm_s)
    for k, f in enumerate(conv["factor"]):
        print(f"absorber {100 * f:>8g} %: largest difference over 0-{BOUNCE_S:g} s: w "
              f"{conv['w_rad_s'][k]:.2e} rad/s, v_bit {conv['v_bit_m_s'][k]:.2e} m/s, WOB "
              f"{conv['wob_n'][k]:.3g} N")
    if args.json is not None:  # the numbers first: a failed figure does not lose them
        clean = {n: {k: (v if math.isfinite(v) else None) for k, v in m.items()}
                 for n, m in metrics.items()}
        _cli.write_text("--json", args.json,
                        json.dumps({"metrics": clean, "convergence": conv}, indent=2))
        print(f"wrote {args.json}")
    with _cli.writing("--out", args.out):
        plot(args.out, runs, conv, args.t_end)
    print(f"wrote {args.out}")
    return 0


def entry() -> int:
    """The command line (``drill-env-fig-rig4dof``, ``python scripts/fig_rig4dof.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
