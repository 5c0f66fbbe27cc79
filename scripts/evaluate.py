#!/usr/bin/env python3
"""Evaluate a saved Stable-Baselines3 policy on the benchmark's scenarios.

The policy runs, deterministically, through the benchmark's own run
(:func:`bench.run_one`, i.e. :func:`agents.runner.run_episode` on ``DrillString-v0``
started from each scenario's cached steady state) and the same metrics as the
benchmark are printed per scenario (mean over ``--episodes`` seeds 0..N-1), plus the
mean SI over the suite and over the held-out ones (``--scenario KEY=VAL,...``, and
``--held-out``: the benchmark's pre-registered set :data:`agents.bench.HELD_OUT`).

SECURITY: SB3 model files (``.zip``) and VecNormalize statistics (``.pkl``) are Python
pickles -- loading one can execute arbitrary code.  This script loads only MODEL and
the statistics file (``--vecnormalize``, default ``NAME.vecnormalize.pkl`` next to
``NAME.zip``); it reads the JSON sidecar ``NAME.json`` (``obs``, ``action_set``, and
for a residual policy its ``loader`` -- one of :data:`LOADERS` only -- and base
controller ``kwargs``) if present.  Load only files from a trusted source.

Examples::

    python scripts/evaluate.py runs/ppo_seed0/best.zip
    python scripts/evaluate.py agents/policies/ppo_residual_rock.zip --held-out
    python scripts/evaluate.py agents/policies/ppo_residual_rock.zip --scenario critical \\
        --scenario wd_rpm=100,ln_mm=3 --episodes 3 --csv /tmp/eval.csv
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from agents import bench  # noqa: E402  (light: the registry, lazily)
from agents import registry  # noqa: E402

TRUST = ("SB3 model files (.zip) and VecNormalize statistics (.pkl) are Python pickles: "
         "loading one can execute arbitrary code. Load only files from a trusted source.")


#: the policy loaders a sidecar may name (nothing else is imported on its say-so)
LOADERS = ("agents.sb3:SB3Policy", "agents.residual:ResidualPolicy")


def _scenario(text: str):
    """A suite name, or ``key=val,...`` (a held-out scenario, as ``--scenario`` of the
    benchmark)."""
    if "=" not in text:
        if text not in bench.SUITE:
            raise argparse.ArgumentTypeError(
                f"unknown scenario {text!r}; suite: {', '.join(bench.SUITE)}, or "
                "KEY=VAL,...")
        return (text, dict(bench.SUITE[text][0]), False)
    return _held_out(bench.parse_scenario(text))


def _held_out(opts: dict):
    """``(name, full reset options, True)`` of a held-out scenario (unset keys: the
    critical point's)."""
    return (bench.scenario_name(opts), dict(bench.CRITICAL, **opts), True)


def build_parser():
    ap = argparse.ArgumentParser(
        prog="evaluate.py",
        description="Run a saved SB3 policy through the benchmark's episode loop and "
                    "metrics. " + TRUST,
        epilog="Scenario suite: " + "; ".join(f"{k}: {d}" for k, (_, d) in
                                               bench.SUITE.items()))
    ap.add_argument("model", type=Path, metavar="MODEL",
                    help="the SB3 model .zip to load (a pickle: trusted files only)")
    ap.add_argument("--vecnormalize", type=Path, metavar="PATH",
                    help="its VecNormalize statistics (a pickle: trusted files only; "
                         "default NAME.vecnormalize.pkl next to MODEL)")
    ap.add_argument("--no-vecnormalize", action="store_true",
                    help="the model was trained without VecNormalize: raw observations")
    ap.add_argument("--held-out", action="store_true",
                    help="the benchmark's pre-registered held-out scenarios "
                         "(agents.bench.HELD_OUT), after the suite or the --scenario ones")
    ap.add_argument("--scenario", type=_scenario, action="append", default=[],
                    metavar="NAME|KEY=VAL,...",
                    help="scenario (repeatable): a suite name or a held-out KEY=VAL,... "
                         "(keys: " + ", ".join(bench.SCENARIO_KEYS) + "; unset: the "
                         "critical point's); default: the whole suite")
    ap.add_argument("--episodes", type=bench.positive_int, default=1, metavar="N",
                    help="seeds 0..N-1 per scenario (default 1)")
    ap.add_argument("--episode-s", type=bench.positive_float,
                    default=bench.DEFAULT_EPISODE_S, metavar="S",
                    help=f"episode length [s] (default {bench.DEFAULT_EPISODE_S:g}, "
                         "the benchmark's)")
    ap.add_argument("--obs", choices=("full", "surface"),
                    help="observation mode (default: the sidecar NAME.json's, else full)")
    ap.add_argument("--action-set", choices=("full", "absorber", "surface"),
                    help="action set (default: the sidecar's, else full)")
    ap.add_argument("--csv", type=Path, metavar="PATH", help="also write the rows as CSV")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    model = a.model
    if not model.is_file():
        ap.error(f"no model file {model}")
    if a.vecnormalize is not None and a.no_vecnormalize:
        ap.error("--vecnormalize and --no-vecnormalize exclude each other")
    from agents.sb3 import vecnormalize_path

    vn = False if a.no_vecnormalize else (a.vecnormalize or vecnormalize_path(model))
    if vn is not False and not Path(vn).is_file():
        ap.error(f"no VecNormalize statistics {vn} (pass --vecnormalize PATH, or "
                 "--no-vecnormalize for a model trained without it)")
    meta = {}
    side = model.with_suffix(".json")
    if side.is_file():
        meta = json.loads(side.read_text())
    obs = a.obs or meta.get("obs", "full")
    action_set = a.action_set or meta.get("action_set", "full")
    scenarios = a.scenario or [(n, dict(o), False) for n, (o, _) in bench.SUITE.items()]
    if a.held_out:
        scenarios += [_held_out(h) for h in bench.HELD_OUT]
    names = [s[0] for s in scenarios]
    if len(set(names)) != len(names):
        ap.error("a scenario is given twice")

    print(f"WARNING: {TRUST}", flush=True)
    print(f"loading model {model}" + (f" and statistics {vn}" if vn is not False else
                                      " (no VecNormalize statistics)"), flush=True)
    import torch

    torch.set_num_threads(1)
    name = model.stem
    # the sidecar's loader and kwargs: a residual policy runs with its base controller
    if meta.get("loader", registry.POLICY_LOADER) not in LOADERS:
        ap.error(f"{side}: loader {meta['loader']!r} is not one of {', '.join(LOADERS)}")
    entry = registry.Entry(name, meta.get("loader", registry.POLICY_LOADER), obs=obs,
                           kind="rl", action_set=action_set,
                           kwargs={**dict(meta.get("kwargs") or {}), "path": str(model),
                                   "vecnormalize": vn},
                           description=f"RL policy {model.name}")
    runs = []
    for scen, opts, held in scenarios:
        for seed in range(a.episodes):
            r = bench.run_one({"entry": entry, "scenario": scen, "options": opts,
                                   "held_out": held, "seed": seed,
                                   "episode_s": a.episode_s, "quick": False,
                                   "record": False, "keep_going": False})
            runs.append(r["row"])
    rows = bench.aggregate(runs)
    head = ["scenario", "held", *bench.METRICS, "terminated"]
    table = [[r["scenario"], "yes" if r["held_out"] else "",
              *(bench._fmt(r[k], ".4f") for k in bench.METRICS),
              str(r["terminated"])] for r in rows]
    w = [max(len(h), *(len(t[j]) for t in table)) for j, h in enumerate(head)]
    print(f"\n{name} ({meta.get('algo', 'sb3')}, obs {obs}, actions {action_set}): "
          f"{a.episode_s:g} s episodes, {a.episodes} seed(s), deterministic")
    print("  ".join(h.ljust(w[j]) for j, h in enumerate(head)))
    print("  ".join("-" * x for x in w))
    for t in table:
        print("  ".join(c.ljust(w[j]) for j, c in enumerate(t)))
    suite = [r["si_bha"] for r in rows if not r["held_out"]]
    held = [r["si_bha"] for r in rows if r["held_out"]]
    if suite:
        print(f"mean SI (BHA) over the suite scenarios: {np.mean(suite):.4f}")
    if held:
        print(f"mean SI (BHA) over the held-out scenarios: {np.mean(held):.4f}")
    if a.csv:
        cols = [c for c in bench.COLUMNS]
        bench.write_csv(a.csv, rows, cols)
        print(f"wrote {a.csv}")
    return 1 if any(not math.isfinite(r["si_bha"]) for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
