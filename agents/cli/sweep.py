#!/usr/bin/env python3
"""Run a declarative sweep: a grid or random draws over scenario parameters, absorber
settings and controllers, one simulation per point, on this machine or a Ray cluster.

The spec (YAML or JSON; format in :mod:`agents.sweep`, examples in
``agents/sweep/specs/``)::

    kind: simulate                  # simulate | episode | linear | growth
    seed: 0
    fixed: {t_end: 40.0, window_start: 20.0}
    grid: {kmr_pct: [0.4, 10, 100], cmr_pct: [10, 50, 100]}

The results go to one CSV table (``--out``, default ``results/sweeps/<spec>.csv``),
a row appended as each point finishes, under a first line holding the spec, the seed
and the package version.  Running the same command again resumes: only the points
missing from the table run (``--restart`` starts afresh).

Examples (from the repository root)::

    python scripts/sweep.py agents/sweep/specs/absorber_quick.yml             # all cores
    python scripts/sweep.py agents/sweep/specs/absorber_quick.yml --workers 1
    python scripts/sweep.py SPEC.yml --backend ray                       # local Ray
    python scripts/sweep.py SPEC.yml --backend ray --address auto        # a cluster
    python scripts/sweep.py --kinds                                      # parameters

Exit status: 0 when every point ran (diverged simulations are results), 1 when a
point failed with an error (its row says which), 2 for a bad spec or options, or
when another sweep is writing the same table (one line; it holds ``TABLE.lock``:
this one does not wait), 128 + N after signal N (SIGTERM, SIGHUP: the workers are
killed, the finished points stay in the table).  Damaged rows of a resumed table
are reported, one line each, and their points run again.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy: the points run one thread each

import argparse  # noqa: E402
import math  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from agents.cli import common as _cli
from agents import sweep  # noqa: E402
from agents.sweep import kinds as sweep_kinds  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="sweep.py", description=__doc__.split("\n\n")[0],
                                 formatter_class=_cli.RawDescriptionHelpFormatter,
                                 epilog="Spec format: see agents/sweep/__init__.py; --kinds lists "
                                        "the parameters of every kind.")
    ap.add_argument("spec", nargs="?", type=Path,
                    help="the sweep spec, .yml or .json (no default: required unless --kinds)")
    ap.add_argument("--out", type=Path, metavar="CSV",
                    help="the results table (default results/sweeps/<spec name>.csv)")
    sweep.add_backend_args(ap)
    ap.add_argument("--dry-run", action="store_true",
                    help="validate the spec, print the points and stop")
    ap.add_argument("--kinds", action="store_true",
                    help="list the kinds of point and their parameters, and stop")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def print_kinds() -> None:
    for name in sweep.KINDS:
        k = sweep.kind(name)
        print(f"{name}: {k.description}")
        for pname, par in k.params.items():
            d = ("required" if par.default is sweep_kinds.REQUIRED else "default: the rig's"
                 if par.default is None else f"default {par.default!r}")
            print(f"  {pname:<16} {par.help} ({d})")
        print(f"  {'seed':<16} per-point seed (default: derived from the spec's seed)")
        print("  results: " + ", ".join([*k.metrics, *sweep_kinds.TAIL]))


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def summarize(spec: sweep.Spec, res: sweep.SweepResult) -> None:
    k = sweep.kind(spec.kind)
    varied = [*spec.grid, *spec.random]
    statuses: dict[str, int] = {}
    for r in res.rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    print("status: " + ", ".join(f"{n} {s}" for s, n in sorted(statuses.items())))
    ok = [r for r in res.rows if r["status"] == "ok" and r.get(k.primary) is not None
          and math.isfinite(r[k.primary])]
    for r in sorted(ok, key=lambda r: r[k.primary])[:3]:
        print(f"  {k.primary} {r[k.primary]:.4g} at point {r['point']}: "
              + ", ".join(f"{p}={_fmt(r[p])}" for p in varied))
    if "agree" in k.metrics:
        agree = [r for r in res.rows if r["status"] == "ok"]
        print(f"linear verdict = simulated verdict at {sum(r['agree'] for r in agree)} of "
              f"{len(agree)} point(s)" + "".join(
                  f"\n  disagree at point {r['point']}: " + ", ".join(
                      f"{p}={_fmt(r[p])}" for p in (*varied, "re_max_1_s", "growth_1_s"))
                  for r in agree if not r["agree"]))
    for r in res.rows:
        if r["status"] == "error":
            print(f"  point {r['point']} failed: {r['error']}")


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.kinds:
        print_kinds()
        return 0
    if a.spec is None:
        ap.error("the spec file is required (or --kinds)")
    try:
        spec = sweep.load_spec(a.spec)
    except sweep.SpecError as exc:
        ap.error(str(exc))
    backend = sweep.backend_from_args(ap, a)
    out = a.out or ROOT / "results" / "sweeps" / f"{spec.name}.csv"
    if not a.dry_run:
        _cli.check_outputs(ap, ("--out", out, "file", "resume"))
    points = spec.points()
    print(f"sweep {spec.name!r}: {len(points)} {spec.kind} point(s) "
          f"({' x '.join(f'{len(v)} {p}' for p, v in spec.grid.items()) or 'no grid'}"
          + (f", {spec.samples} random draw(s) of {', '.join(spec.random)}"
             if spec.random else "") + f"), seed {spec.seed}; table {out}", flush=True)
    if a.dry_run:
        for p in points:
            print(f"  {p.index:>4} {p.key} " + ", ".join(
                f"{n}={_fmt(p.params[n])}" for n in (*spec.grid, *spec.random, "seed")))
        return 0
    handlers = sweep.stop_on_signals()  # SIGTERM/SIGHUP: kill the workers, close the table
    try:
        with _cli.writing("--out", out):  # the table is written row by row
            res = sweep.run_sweep(spec, out, backend=backend, restart=a.restart,
                                  progress=not a.no_progress)
    except sweep.TableLocked as exc:
        print(f"sweep.py: {exc}", file=sys.stderr)
        return 2
    except sweep.SweepInterrupted as exc:
        backend.terminate()
        print(f"sweep.py: {exc}", file=sys.stderr)
        return 128 + exc.signum
    except sweep.SweepError as exc:
        ap.error(str(exc))
    except BaseException:  # Ctrl-C or a crash: do not wait for the running points
        backend.terminate()
        raise
    finally:
        backend.close()
        for sig, h in handlers.items():
            signal.signal(sig, h)
    rate = res.n_run / res.wall_s * 60 if res.n_run else 0.0
    if res.n_damaged:
        print(f"{res.n_damaged} damaged row(s) dropped from the table and run again")
    print(f"{res.n_run} point(s) run, {res.n_resumed} already in the table; "
          f"{res.wall_s:.1f} s on {res.backend}"
          + (f" ({res.workers} worker(s), {rate:.0f} points/min)" if res.n_run else ""))
    summarize(spec, res)
    print(f"wrote {out}")
    return 1 if any(r["status"] == "error" for r in res.rows) else 0


def entry() -> int:
    """The command line (``drill-env-sweep``, ``python scripts/sweep.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
