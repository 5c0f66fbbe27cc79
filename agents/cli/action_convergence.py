#!/usr/bin/env python
"""Convergence under random actions: the absorber switched at every control step.

The validation set (``scripts/convergence.py``) holds the absorber fixed.  Exploration
does not: each control step of uniform random actions commands a new ``K_mr`` (0.001 to
100 %) and ``C_mr`` and new voltages.  Each change of ``K_mr`` moves the absorber's
equilibrium and sets the bit's mode on it ringing (up to 1.26 kHz, above
``dynamics.RES_HZ``: left to the error control), and the bit flies off the rock and lands
again.  Here seeded windows of such actions (``numpy.random.default_rng(1000 + seed)``)
run from the env's steady start (``DrillString-v0``, its default scenario) at each rung
of the convergence ladder and at a reference rung, and the env's own metrics of the
window so far (``info``: ``si_bit``, ``si_bha``, ``off_bottom_fraction``,
``stick_fraction``) at each checkpoint are compared, window by window, with the
reference.  The reference's largest step alone resolves the bit's mode on the stiffest
absorber (``REFERENCE``: 25 us, 0.2 rad of the 1.26 kHz mode), so it does not rest on
the error control that the ladder tests.

A window is compared with itself only while it is *predictable*: the reference runs
it again from a kicked start (the bit's rotary speed times ``1 + 1e-6 z``, ``z`` standard
normal from the seed), which shows how far a perturbation far above the last bit has
grown by each checkpoint.  While that spread is far below the tolerance, a window's
difference is the integrator's error, not chaos; past it, only statistics over windows
compare.

Errors are in units of the metric's tolerance (``convergence.TOL``: SI 1 %; the two
fractions 5 % of the value or ``convergence.STICK_ABS`` of the time, whichever is
larger), so a window passes at an error <= 1.  Prints, per rung and checkpoint, the
median, 90th percentile and largest error over the windows and how many fail, and writes
``actions.json`` and ``actions.md`` into ``--out``.

    python scripts/action_convergence.py                          # 48 windows of 40 steps (~1 min)
    python scripts/action_convergence.py --seeds 12 --steps 10    # quicker
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from agents.cli import common as _cli
from agents.cli import convergence

ENV_ID = "DrillString-v0"
METRICS = ("si_bit", "si_bha", "off_bottom_fraction", "stick_fraction")
#: relative tolerance of each metric (the validation set's); the fractions also pass
#: within ``convergence.STICK_ABS`` of the time
TOL = {"si_bit": convergence.TOL["si_bit"], "si_bha": convergence.TOL["si_bha"],
       "off_bottom_fraction": convergence.TOL["stick"],
       "stick_fraction": convergence.TOL["stick"]}
CHECKPOINTS = (5, 10, 20, 40, 80, 160)
KICK_REL = 1e-6  #: relative kick of the start's rotary speed of the bit
#: (dt, tol) of the reference: 0.2 rad per largest step at 1.26 kHz (K_mr 100 %)
REFERENCE = (2.5e-5, 1e-8)


def error(value: float, limit: float, metric: str) -> float:
    """``|value - limit|`` in units of the metric's tolerance (pass: <= 1)."""
    d = abs(value - limit)
    scale = TOL[metric] * abs(limit)
    if metric.endswith("fraction"):
        scale = max(scale, convergence.STICK_ABS)
    return d / scale if scale > 0 else (0.0 if d == 0 else float("inf"))


def run_window(seed: int, n_steps: int, dt: float, tol: float, kick: bool = False,
               checkpoints=CHECKPOINTS) -> dict:
    """One seeded window of ``n_steps`` uniform random actions at ``(dt, tol)``: the
    env's window metrics at each checkpoint (``None`` after an early episode end), the
    commanded ``K_mr`` of each step [fraction of its maximum] and the integrator's
    accepted + rejected steps."""
    import gymnasium as gym

    import drill_env  # noqa: F401  (registers the ids)
    from drill_env.sim import dynamics as dyn

    env = gym.make(ENV_ID, dt=dt, tol=tol, episode_s=n_steps * 0.05)
    env.reset(seed=seed)
    core = env.unwrapped.core
    if kick:
        z = np.random.default_rng(seed).standard_normal()
        core.batch.Y[0, dyn.W] *= 1.0 + KICK_REL * z
    rng = np.random.default_rng(1000 + seed)
    h0 = float(core.batch.HST[0, 1] + core.batch.HST[0, 2])
    k_max = env.unwrapped.scenario.params.K_mr_max
    out = {"seed": seed, "dt": dt, "tol": tol, "kick": kick, "metrics": {}, "k_frac": []}
    for k in range(1, n_steps + 1):
        a = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
        _, _, term, trunc, info = env.step(a)
        out["k_frac"].append(float(info["input_k_mr"]) / k_max)
        if k in checkpoints:
            out["metrics"][k] = {m: float(info[m]) for m in METRICS}
        if term and k < n_steps:
            break
    out["steps"] = float(core.batch.HST[0, 1] + core.batch.HST[0, 2]) - h0
    env.close()
    return out


def run_all(seeds: int, n_steps: int, rungs, workers: int = 1, journal: Path | None = None) -> dict:
    """Every window at every rung and, at the last rung (the reference), from the
    kicked start: ``{"rungs": [[window, ...] per rung], "kicked": [window, ...]}``; with
    ``journal`` each window is kept as it completes (:func:`convergence.journalled_map`)."""
    cps = tuple(c for c in CHECKPOINTS if c < n_steps) + (n_steps,)
    jobs = [(s, n_steps, dt, tol, False, cps) for dt, tol in rungs for s in range(seeds)]
    jobs += [(s, n_steps, *rungs[-1], True, cps) for s in range(seeds)]
    res = convergence.journalled_map(run_window, jobs, workers, journal, pool=workers > 1)
    return {"rungs": [res[i * seeds:(i + 1) * seeds] for i in range(len(rungs))],
            "kicked": res[len(rungs) * seeds:], "checkpoints": cps,
            "ladder": [list(r) for r in rungs]}


def errors(windows: list[dict], limits: list[dict], checkpoint: int, metric: str) -> np.ndarray:
    """Per window: the error of ``windows`` against ``limits`` at a checkpoint (windows
    that ended before it are left out)."""
    e = [error(w["metrics"][checkpoint][metric], lim["metrics"][checkpoint][metric], metric)
         for w, lim in zip(windows, limits)
         if checkpoint in w["metrics"] and checkpoint in lim["metrics"]]
    return np.array(e, dtype=float)


def table(run: dict) -> str:
    """Markdown: per compared rung and checkpoint, median / 90th percentile / largest
    error over the windows (tolerance units) and the windows that fail."""
    tight = run["rungs"][-1]
    rows = [(f"dt {dt:g}, tol {tol:g}", ws) for (dt, tol), ws
            in zip(run["ladder"][:-1], run["rungs"][:-1])]
    rows.append(("reference, kicked start", run["kicked"]))
    lines = ["| rung | steps (s) | integrator steps per control step | "
             + " | ".join(f"{m}: median / p90 / max (fail)" for m in METRICS) + " |",
             "|---|---:|---:|" + "---|" * len(METRICS)]
    for label, ws in rows:
        per_ctrl = np.mean([w["steps"] / max(len(w["k_frac"]), 1) for w in ws])
        for c in run["checkpoints"]:
            cells = []
            for m in METRICS:
                e = errors(ws, tight, c, m)
                cells.append(f"{np.median(e):.2g} / {np.percentile(e, 90):.2g} / "
                             f"{e.max():.2g} ({int((e > 1).sum())} of {e.size})")
            lines.append(f"| {label} | {c} ({0.05 * c:g}) | {per_ctrl:.0f} | "
                         + " | ".join(cells) + " |")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.RawDescriptionHelpFormatter,
                                 description=__doc__)
    ap.add_argument("--seeds", type=int, default=48, help="windows (seeds 0 .. N-1)")
    ap.add_argument("--steps", type=int, default=40,
                    help="control steps of 0.05 s per window")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="processes (default: the core count, %(default)s here)")
    ap.add_argument("--out", type=Path, default=Path("results/convergence"),
                    help="output folder")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    seeds = _cli.check_count(ap, "--seeds", a.seeds, 2, 10_000)
    steps = _cli.check_count(ap, "--steps", a.steps, 1, 100_000)
    workers = _cli.check_count(ap, "--workers", a.workers, 1, 1024)
    journal = a.out / "actions.journal.jsonl"  # the windows done so far (resumable)
    _cli.check_outputs(ap, ("--out", a.out, "dir"), ("--out", a.out / "actions.json", "file"),
                       ("--out", a.out / "actions.md", "file"), ("--out", journal, "file", "resume"))
    t0 = time.perf_counter()
    rungs = tuple(convergence.LADDER) + (REFERENCE,)
    run = run_all(seeds, steps, rungs, workers, journal)
    wall = time.perf_counter() - t0
    _cli.write_text("--out", a.out / "actions.json", json.dumps(run, indent=1, default=float))
    md = (f"{seeds} windows of {steps} uniform random actions against the reference "
          f"(dt {REFERENCE[0]:g}, tol {REFERENCE[1]:g}); errors "
          f"in units of each metric's tolerance\n\n" + table(run) + "\n")
    _cli.write_text("--out", a.out / "actions.md", md)
    journal.unlink(missing_ok=True)  # the whole run is in actions.json now
    print(md)
    print(f"{seeds} windows x {len(rungs) + 1} runs in {wall:.0f} s; tables in "
          f"{a.out}")
    return 0


def entry() -> int:
    """The command line (``drill-env-action-convergence``, ``python scripts/action_convergence.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
