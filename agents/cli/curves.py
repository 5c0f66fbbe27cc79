#!/usr/bin/env python
"""Learning curves across training seeds: IQM of the eval-block SI with 95 % intervals.

Each ``--runs NAME=DIR[,DIR...]`` is one configuration trained from several seeds
(``scripts/train.py`` output folders, each with its ``eval.csv``: one row per evaluation,
``env_steps`` and ``si_<scenario>`` of the deterministic policy on the config's eval
block).  At every evaluation step that all of a group's runs reached, the curve is the
interquartile mean over runs x eval scenarios, stratified by scenario (the mean over the
scenarios of each scenario's IQM over the runs), with the 95 % percentile-bootstrap
interval that resamples the runs within each scenario -- the aggregate and the interval
of rliable (Agarwal et al. 2021, "Deep RL at the edge of the statistical precipice"),
computed by :mod:`agents.bench.stats` so that the figures are reproducible (rliable 1.2's
own import fails with pandas 3: its ``arch`` dependency).

Writes ``curves.csv`` (``group, env_steps, n_runs, iqm, lo, hi, mean``) and
``curves.png`` into ``--out``, and prints each group's final point::

    python scripts/curves.py --out results/curves \\
        --runs "symmetric=runs/field_s0,runs/field_s1,runs/field_s2" \\
        --runs "asymmetric=runs/asym_s0,runs/asym_s1,runs/asym_s2"
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

from agents.cli import common as _cli

COLUMNS = ("group", "env_steps", "n_runs", "iqm", "lo", "hi", "mean")


def group_arg(text: str) -> tuple[str, list[Path]]:
    """``NAME=DIR[,DIR...]`` -> ``(NAME, [DIR, ...])``; each DIR must hold an
    ``eval.csv``."""
    name, sep, dirs = text.partition("=")
    if not sep or not name.strip() or not dirs.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=DIR[,DIR...], got {text!r}")
    paths = [Path(d.strip()) for d in dirs.split(",") if d.strip()]
    for p in paths:
        if not (p / "eval.csv").is_file():
            raise argparse.ArgumentTypeError(f"{p}: no eval.csv (a scripts/train.py output "
                                             f"folder?)")
    return name.strip(), paths


def read_eval(path: Path) -> dict[int, dict[str, float]]:
    """``env_steps -> {scenario: SI}`` of one run's ``eval.csv``."""
    out = {}
    with open(path / "eval.csv", newline="") as f:
        for row in csv.DictReader(f):
            try:
                steps = int(float(row["env_steps"]))
                si = {k[3:]: float(v) for k, v in row.items() if k.startswith("si_") and v}
            except (KeyError, ValueError) as exc:
                raise ValueError(f"{path / 'eval.csv'}: malformed row ({exc})") from None
            out[steps] = si
    if not out:
        raise ValueError(f"{path / 'eval.csv'}: no evaluations")
    return out


def curve(runs: list[dict[int, dict[str, float]]]) -> list[dict]:
    """The group's points (see the module docstring) at the evaluation steps common to
    all runs, the scenarios those of the first run's first row."""
    from agents.bench.stats import bootstrap_ci, point

    steps = sorted(set.intersection(*(set(r) for r in runs)))
    out = []
    for s in steps:
        scen = sorted(runs[0][s])
        strata = [[r[s].get(k, math.nan) for r in runs] for k in scen]
        lo, hi = bootstrap_ci(strata, "iqm")
        out.append({"env_steps": s, "n_runs": len(runs), "iqm": point(strata, "iqm"),
                    "lo": lo, "hi": hi, "mean": point(strata, "mean")})
    return out


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter,
                                 description=__doc__.split("\n\n")[0],
                                 epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    ap.add_argument("--runs", type=group_arg, action="append", required=True,
                    metavar="NAME=DIR[,DIR...]",
                    help="one configuration's seeds (repeatable; no default: required)")
    ap.add_argument("--out", type=Path, default=Path("results/curves"),
                    help="output folder (default: %(default)s)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    _cli.check_outputs(ap, ("--out", a.out, "dir"))
    rows = []
    for name, dirs in a.runs:
        pts = curve([read_eval(d) for d in dirs])
        rows += [{"group": name, **p} for p in pts]
        last = pts[-1] if pts else None
        print(f"{name}: {len(dirs)} runs, {len(pts)} common evaluations"
              + (f"; at {last['env_steps']} env steps IQM SI {last['iqm']:.3f} "
                 f"[{last['lo']:.3f}, {last['hi']:.3f}]" if last else ""))
    a.out.mkdir(parents=True, exist_ok=True)
    with _cli.RowWriter("--out", a.out / "curves.csv", COLUMNS) as w:
        for r in rows:
            w.write(r)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for name, _ in a.runs:
        pts = [r for r in rows if r["group"] == name]
        x = [r["env_steps"] for r in pts]
        ax.plot(x, [r["iqm"] for r in pts], marker="o", label=f"{name} ({pts[0]['n_runs']} "
                f"seeds)" if pts else name)
        ax.fill_between(x, [r["lo"] for r in pts], [r["hi"] for r in pts], alpha=0.2)
    ax.set_xlabel("env steps")
    ax.set_ylabel("eval-block SI (BHA), IQM over seeds x scenarios")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with _cli.writing("--out", a.out / "curves.png"):
        fig.savefig(a.out / "curves.png", dpi=120)
    print(f"wrote {a.out / 'curves.csv'} and {a.out / 'curves.png'}")
    return 0


def entry() -> int:
    """The command line (``drill-env-curves``, ``python scripts/curves.py``): its exit
    status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
