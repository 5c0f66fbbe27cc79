#!/usr/bin/env python3
"""Evaluate a saved Stable-Baselines3 policy on the benchmark's scenarios.

The policy runs, deterministically, through the benchmark's own run
(:func:`agents.bench.runs.run_one`, i.e. :func:`agents.controllers.runner.run_episode` on ``DrillString-v0``
started, as the benchmark's start k, from the steady state of each scenario with the
rock a seeded :func:`agents.bench.protocol.start_gap_m` (k) further below the hanging bit,
advanced a seeded extra :func:`agents.bench.protocol.start_extra_s` (k)) and the same metrics as the
benchmark are printed per scenario (mean over ``--episodes`` starts 0..N-1), plus the
mean SI over the suite and over the held-out ones (``--scenario KEY=VAL,...``, and
``--held-out``: the benchmark's pre-registered set :data:`agents.bench.protocol.HELD_OUT`;
``--held-out-set 2`` or ``both``: its second set :data:`agents.bench.protocol.HELD_OUT_2`).
The mean over a held-out set here is a plain mean over the scenarios and starts asked
for; the benchmark's ranking of set 2 uses its pre-registered primary statistic.

SECURITY: SB3 model files (``.zip``) and VecNormalize statistics (``.pkl``) are Python
pickles -- loading one can execute arbitrary code.  This script loads MODEL and its
statistics file (``--vecnormalize``, default ``NAME.vecnormalize.pkl`` next to
``NAME.zip``) only if they are trusted: inside the policy directory
(``agents/policies``, or ``$DRILL_ENV_POLICY_DIR``) and listed with their SHA-256 in its
``MANIFEST``, as is the sidecar ``NAME.json`` (see :mod:`agents.controllers.registry`);
a policy directory outside the repository is trusted only if named
(``--trust-policy-dir DIR`` or ``$DRILL_ENV_TRUST_POLICY_DIR``).  Anything
else is refused (exit status 2, one line naming the file and why) unless you vouch for
it with ``--allow-untrusted MODEL`` (MODEL may then be omitted): the script prints the
files it will unpickle, with their SHA-256, before loading them.  The sidecar (``obs``,
``action_set``, a ``loader`` from :data:`agents.controllers.registry.POLICY_LOADERS` -- the same
whitelist as the benchmark's -- and the base controller ``kwargs`` of a residual
policy) is validated before anything is imported, trusted or not.

Examples::

    python scripts/evaluate.py --allow-untrusted runs/ppo_seed0/best.zip   # your own run
    python scripts/evaluate.py agents/policies/ppo_residual_rock.zip --held-out
    python scripts/evaluate.py agents/policies/ppo_residual_rock.zip --held-out-set 2
    python scripts/evaluate.py agents/policies/ppo_residual_rock.zip --scenario critical \\
        --scenario wd_rpm=100,ln_mm=3 --episodes 3 --csv /tmp/eval.csv
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import contextlib
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]

from agents.cli import common as _cli
from agents.bench import protocol  # noqa: E402  (light: the registry, lazily)
from agents.bench import runs as bench_runs
from agents.bench import stats
from agents.cli import args
from agents.controllers import registry  # noqa: E402

TRUST = ("SB3 model files (.zip) and VecNormalize statistics (.pkl) are Python pickles: "
         "loading one can execute arbitrary code. Load only files from a trusted source.")


#: the policy loaders a sidecar may name (nothing else is imported on its say-so): the
#: registry's whitelist, shared with the benchmark
LOADERS = registry.POLICY_LOADERS


def _scenario(text: str):
    """A suite name, or ``key=val,...`` (a held-out scenario, as ``--scenario`` of the
    benchmark)."""
    if "=" not in text:
        if text not in protocol.SUITE:
            raise argparse.ArgumentTypeError(
                f"unknown scenario {text!r}; suite: {', '.join(protocol.SUITE)}, or "
                "KEY=VAL,...")
        return (text, dict(protocol.SUITE[text][0]), False)
    return _held_out(protocol.parse_scenario(text))


def _held_out(opts: dict):
    """``(name, full reset options, True)`` of a held-out scenario (unset keys: the
    critical point's)."""
    return (protocol.scenario_name(opts), dict(protocol.CRITICAL, **opts), True)


def build_parser():
    ap = argparse.ArgumentParser(
        formatter_class=_cli.HelpFormatter,
        prog="evaluate.py",
        description="Run a saved SB3 policy through the benchmark's episode loop and "
                    "metrics. " + TRUST,
        epilog="Scenario suite: " + "; ".join(f"{k}: {d}" for k, (_, d) in
                                               protocol.SUITE.items()))
    ap.add_argument("model", type=Path, nargs="?", metavar="MODEL",
                    help="the SB3 model .zip to load (a pickle: only a policy listed in "
                         "the policy directory's MANIFEST, or the --allow-untrusted one; "
                         "default: the --allow-untrusted PATH)")
    ap.add_argument("--allow-untrusted", type=Path, metavar="PATH",
                    help="load the model PATH (= MODEL, which may then be omitted) and "
                         "its statistics without the manifest check, after printing what "
                         "will be unpickled: only for files you trust (your own runs; "
                         "default: none, the manifest is checked)")
    ap.add_argument("--trust-policy-dir", type=Path, metavar="DIR",
                    help="verify MODEL against DIR/MANIFEST, a policy folder outside the "
                         "repository that you vouch for (its MANIFEST is otherwise not "
                         "trusted; default: the policy directory, trusted only inside the "
                         "repository or if named in $" + registry.TRUST_DIR_ENV + ")")
    ap.add_argument("--vecnormalize", type=Path, metavar="PATH",
                    help="its VecNormalize statistics (a pickle: trusted files only; "
                         "default NAME.vecnormalize.pkl next to MODEL)")
    ap.add_argument("--no-vecnormalize", action="store_true",
                    help="the model was trained without VecNormalize: raw observations")
    ap.add_argument("--held-out", action="store_true",
                    help="the benchmark's pre-registered held-out scenarios "
                         "(agents.bench.protocol.HELD_OUT), after the suite or the --scenario ones")
    ap.add_argument("--held-out-set", choices=("1", "2", "both"), default=None,
                    help="which pre-registered held-out set: 1 (HELD_OUT), 2 (HELD_OUT_2, "
                         "12 scenarios) or both (default 1; naming one turns --held-out on)")
    ap.add_argument("--scenario", type=_scenario, action="append", default=[],
                    metavar="NAME|KEY=VAL,...",
                    help="scenario (repeatable): a suite name or a held-out KEY=VAL,... "
                         "(keys: " + ", ".join(protocol.SCENARIO_KEYS) + "; unset: the "
                         "critical point's); default: the whole suite")
    ap.add_argument("--episodes", type=args.positive_int, default=1, metavar="N",
                    help="starts 0..N-1 per scenario: the benchmark's seeded starts "
                         "(agents.bench.protocol.start_gap_m, start_extra_s; default 1)")
    ap.add_argument("--episode-s", type=args.positive_float,
                    default=protocol.DEFAULT_EPISODE_S, metavar="S",
                    help=f"episode length [s] (default {protocol.DEFAULT_EPISODE_S:g}, "
                         "the benchmark's)")
    ap.add_argument("--obs", choices=("full", "surface"),
                    help="observation mode (default: the sidecar NAME.json's, else full)")
    ap.add_argument("--action-set", choices=("full", "absorber", "surface"),
                    help="action set (default: the sidecar's, else full)")
    ap.add_argument("--csv", type=Path, metavar="PATH",
                    help="also write the rows as CSV (default: not written)")
    return ap


def _fail(msg: str) -> int:
    """A user error: one line on stderr; the exit status 2."""
    print(f"evaluate.py: error: {msg}", file=sys.stderr)
    return 2


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    _cli.check_outputs(ap, ("--csv", a.csv, "file"))
    model = a.model
    if model is None:
        if a.allow_untrusted is None:
            return _fail("give MODEL (or --allow-untrusted MODEL)")
        model = a.allow_untrusted
    if not model.is_file():
        return _fail(f"no model file {model}")
    untrusted = a.allow_untrusted is not None
    if untrusted and a.allow_untrusted.resolve() != model.resolve():
        return _fail(f"--allow-untrusted {a.allow_untrusted} is not MODEL {model}")
    if a.vecnormalize is not None and a.no_vecnormalize:
        return _fail("--vecnormalize and --no-vecnormalize exclude each other")
    from agents.rl.sb3 import vecnormalize_path

    if a.trust_policy_dir is not None:
        if not a.trust_policy_dir.is_dir():
            return _fail(f"--trust-policy-dir {a.trust_policy_dir}: not a folder")
        registry.trust_policy_dir(a.trust_policy_dir)
    manifest_dir = a.trust_policy_dir or registry.policy_dir()
    explicit_vn = False if a.no_vecnormalize else a.vecnormalize  # None: the sidecar's
    try:
        side = registry.read_sidecar(model.with_suffix(".json"))
        vn = explicit_vn if explicit_vn is not None else \
            side.get("kwargs", {}).get("vecnormalize", vecnormalize_path(model))
        if vn is not False and not Path(vn).is_file():
            return _fail(f"no VecNormalize statistics {vn} (pass --vecnormalize PATH, or "
                         "--no-vecnormalize for a model trained without it)")
        pf = registry.inspect_policy(model, trusted=not untrusted, vecnormalize=explicit_vn,
                                     directory=manifest_dir)
    except registry.PolicyRefused as exc:
        manifest = registry.MANIFEST_NAME in str(exc)  # not listed / mismatch / outside
        hint = f" (to run it anyway: --allow-untrusted {model})" if manifest and not \
            untrusted else ""
        return _fail(f"refused {exc}{hint}")
    meta = pf.meta
    vn = pf.vecnormalize or False
    obs = a.obs or meta.get("obs", "full")
    action_set = a.action_set or meta.get("action_set", "full")
    scenarios = a.scenario or [(n, dict(o), False) for n, (o, _) in protocol.SUITE.items()]
    if a.held_out or a.held_out_set:
        for name in protocol.held_out_sets(a.held_out_set or "1"):
            scenarios += [_held_out(h) for h in protocol.HELD_OUT_SETS[name]]
    names = [s[0] for s in scenarios]
    if len(set(names)) != len(names):
        return _fail("a scenario is given twice")

    if untrusted:
        print(f"WARNING: {TRUST}", flush=True)
        print(f"--allow-untrusted: will unpickle {pf.unpickles()}", flush=True)
    else:
        print(f"loading model {model}" + (f" and statistics {vn}" if vn is not False else
                                          " (no VecNormalize statistics)")
              + f", verified against {manifest_dir / registry.MANIFEST_NAME}",
              flush=True)
    import torch

    torch.set_num_threads(1)
    name = model.stem
    # the sidecar's loader (whitelisted) and kwargs, the files and their hashes pinned:
    # a residual policy runs with its base controller
    kw = pf.register_kwargs()
    loader = kw.pop("loader")
    for k in ("obs", "action_set", "description"):
        kw.pop(k)
    entry = registry.Entry(name, loader, obs=obs, kind="rl", action_set=action_set,
                           kwargs={**kw, "path": str(pf.zip)},
                           description=f"RL policy {model.name}")
    rows = []
    # --csv: a scenario's row is written as soon as its episodes are done
    with (_cli.RowWriter("--csv", a.csv, bench_runs.COLUMNS, bench_runs.csv_value) if a.csv
          else contextlib.nullcontext()) as csv_out:
        for scen, opts, held in scenarios:
            runs = []
            for seed in range(a.episodes):
                try:
                    r = bench_runs.run_one({"entry": entry, "scenario": scen, "options": opts,
                                       "held_out": held, "seed": seed,
                                       "start_extra_s": protocol.start_extra_s(seed),
                                       "start_gap_m": protocol.start_gap_m(seed),
                                       "episode_s": a.episode_s, "quick": False,
                                       "record": False, "keep_going": False})
                except RuntimeError as exc:  # "... failed:\n<traceback>": first, last line
                    lines = [x for x in str(exc).splitlines() if x.strip()]
                    print(f"evaluate.py: error: {lines[0]} {lines[-1].strip()}",
                          file=sys.stderr)
                    return 1
                runs.append(r["row"])
            row, = bench_runs.aggregate(runs)
            rows.append(row)
            if csv_out is not None:
                csv_out.write(row)
    head = ["scenario", "held", *bench_runs.METRICS, "terminated"]
    table = [[r["scenario"], "yes" if r["held_out"] else "",
              *(stats._fmt(r[k], ".4f") for k in bench_runs.METRICS),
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
        print(f"wrote {a.csv}")
    return 1 if any(not math.isfinite(r["si_bha"]) for r in rows) else 0


def entry() -> int:
    """The command line (``drill-env-evaluate``, ``python scripts/evaluate.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
