"""The power table of the benchmark's paired comparisons: from a benchmark's ``runs.csv``,
the between-start SD of the per-start paired log-ratios of SI (BHA) of each pair of
controllers, and the starts per cell (K) a held-out set of S scenarios needs to resolve a
relative difference at the target power (:mod:`agents.bench.power`).

    python scripts/power.py results/runs.csv                    # the claims' pairs
    python scripts/power.py results/runs.csv --part held --starts 8
    python scripts/power.py results/field/runs.csv --pair soft_torque_fixed:mpc_lqg

A pool of training seeds (``X``, ``X_s1``, ``X_s2``, ...) counts as one controller, its
seeds' mean at each start.  K is computed from the upper 80 % confidence limit of the SD
(a conservative plan) with the shifted-t power at the set's own degrees of freedom.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from agents.bench import power as pw
from agents.cli import common as _cli
from agents.cli.args import positive_float, positive_int


def _pair(text: str) -> tuple[str, str]:
    a, sep, b = text.partition(":")
    if not sep or not a.strip() or not b.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is not A:B (two controller names)")
    return a.strip(), b.strip()


def _probability(text: str) -> float:
    """argparse type: a number in (0, 1)."""
    v = positive_float(text)
    if not v < 1.0:
        raise argparse.ArgumentTypeError(f"must be in (0, 1), got {text}")
    return v


def _fractions(text: str) -> list[float]:
    out = [_probability(s.strip()) for s in text.split(",") if s.strip()]
    if not out:
        raise argparse.ArgumentTypeError("empty list of relative differences")
    return out


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.RawDescriptionHelpFormatter,
                                 prog="power.py", description=__doc__)
    ap.add_argument("runs", type=Path, help="a benchmark's runs.csv (scripts/benchmark.py --out)")
    ap.add_argument("--pair", type=_pair, action="append", default=[], metavar="A:B",
                    help="a comparison, b against a (repeatable; default: every RL pool "
                         "against the best non-oracle classical controller by the held-out "
                         "IQM, and that controller against the next best)")
    ap.add_argument("--part", choices=("all", "held", "suite"), default="all",
                    help="the scenarios the SD is estimated on (default all: suite and "
                         "held-out)")
    ap.add_argument("--n-scenarios", type=positive_int, default=12, metavar="S",
                    help="scenarios of the planned set (default 12)")
    ap.add_argument("--delta", type=_fractions, default=[0.05, 0.10, 0.20],
                    metavar="D,D,...",
                    help="relative differences to resolve, fractions in (0, 1) (default "
                         "0.05,0.1,0.2)")
    ap.add_argument("--power", type=_probability, default=0.8, metavar="P",
                    help="target power (default 0.8)")
    ap.add_argument("--alpha", type=_probability, default=0.05, metavar="A",
                    help="two-sided level (default 0.05)")
    ap.add_argument("--starts", type=positive_int, metavar="K",
                    help="also give the relative difference a set of S x K resolves (default: "
                         "none)")
    return ap


def _cell(v) -> str:
    if isinstance(v, float):
        return "–" if not math.isfinite(v) else f"{v:.3g}"
    return str(v)


def table(rows: list[dict], deltas, starts) -> str:
    """The K table as Markdown."""
    head = ["b vs a", "seeds", "scen. × K today", "rel. diff", "seed SD"]
    keys = ["pair", "seeds", "today", "rel", "seed_sd"]
    for stat in ("mean", "iqm"):
        head += [f"SD {stat} [80 % upper]"]
        keys += [f"sd_{stat}"]
        head += [f"K {stat} {100 * d:g} %" for d in deltas]
        keys += [f"K_{stat}_{d:g}" for d in deltas]
        if starts is not None:
            head.append(f"resolves at K={starts}, {stat}")
            keys.append(f"resolves_{stat}")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        r = dict(r, pair=f"`{r['b']}` vs `{r['a']}`", seeds=f"{r['b_seeds']}/{r['a_seeds']}",
                 today=f"{r['scenarios']} × {r['starts_today']}",
                 rel=f"{100 * r['rel_diff']:+.1f} %")
        for stat in ("mean", "iqm"):
            r[f"sd_{stat}"] = f"{r[f'sigma_{stat}']:.3f} [{r[f'sigma_{stat}_ucl']:.3f}]"
            if starts is not None:
                r[f"resolves_{stat}"] = f"{100 * r[f'resolves_{stat}']:.1f} %"
        lines.append("| " + " | ".join(_cell(r[k]) for k in keys) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if not a.runs.is_file():
        ap.error(f"runs: no file {a.runs}")
    try:
        runs = pw.read_runs(a.runs)
        pairs = a.pair or pw.default_pairs(runs)
        rows = pw.pair_table(runs, pairs, a.part, a.n_scenarios, a.delta, a.power, a.alpha,
                             a.starts)
    except (ValueError, KeyError) as exc:
        ap.error(str(exc))
    print(f"Power of the paired comparisons of {a.runs} ({a.part} scenarios): per-start "
          f"paired log-ratio SD (RMS over scenarios; [80 % upper limit]), seed SD = SD over "
          f"b's seeds of their mean log-ratio (K does not reduce it); K = starts per cell "
          f"for a set of {a.n_scenarios} scenarios to resolve b below a by D at "
          f"{100 * a.power:g} % power, two-sided {a.alpha:g} (from the upper limit, "
          "shifted t).\n")
    print(table(rows, a.delta, a.starts))
    return 0


def entry() -> int:
    """The command line (``drill-env-power``, ``python scripts/power.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
