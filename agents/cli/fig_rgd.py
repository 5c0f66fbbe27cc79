#!/usr/bin/env python3
"""The RGD model's key plot (Germay et al., Fig. 3): response to an angular perturbation.

The stationary solution of the Richard-Germay-Detournay model
(:mod:`drill_env.models.rgd`, default parameters) has two weakly unstable roots near
``+-i`` (the torsional pendulum), all others stable.  The figure shows the bit speed
for three starts: unperturbed (it stays on the stationary solution), a small angular
perturbation (a slow quasi-periodic transient that eventually converges to the
stick-slip limit cycle) and a large one (the limit cycle at once), and, beside them, the
rightmost characteristic roots (the paper's ``P(s)``) with the growth rate measured on
the small-perturbation transient.

Example (from the repository root)::

    python scripts/fig_rgd.py --out results/fig_rgd.png
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import warnings

import numpy as np

from agents.cli import common as _cli


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter,
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/fig_rgd.png", help="figure path (PNG)")
    ap.add_argument("--t-end", type=float, default=12000.0,
                    help="simulated time [t*] (default 12000: the small transient's end)")
    ap.add_argument("--small", type=float, default=1e-3,
                    help="small perturbation of the bit speed, fraction of omega_0")
    ap.add_argument("--large", type=float, default=-1.0,
                    help="large perturbation, fraction of omega_0 (-1: the bit stopped)")
    ap.add_argument("--beta", type=float, default=None,
                    help="bit geometry number beta (default: the model's, 0.31)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    for name in ("t_end", "small", "large"):
        if not math.isfinite(getattr(a, name)):
            ap.error(f"--{name.replace('_', '-')} must be finite")
    _cli.check_number(ap, "--t-end", a.t_end, 100.0, 1e6, "t*")
    if a.beta is not None:
        _cli.check_number(ap, "--beta", a.beta, 0.0, 100.0, lo_open=True)
    _cli.check_outputs(ap, ("--out", a.out, "figure"))
    if not -1.0 <= a.small <= 1.0 or not -1.0 <= a.large <= 1.0:
        ap.error("--small and --large must lie in [-1, 1]")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from drill_env.analysis.linear import rightmost_roots
    from drill_env.models.base import ModelSimulator, growth_rate, mean_period
    from drill_env.models.rgd import RGDModel, seed_coefficients, seed_P

    model = RGDModel() if a.beta is None else RGDModel(beta=a.beta)
    w0 = model.setpoints()[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        roots = rightmost_roots(model.linear_model(), k=6).roots
    c = seed_coefficients(model)
    res = max(abs(seed_P(s, **c)) / abs(seed_P(s + 0.01 * (1 + abs(s)), **c)) for s in roots)
    runs = {}
    for label, kick in (("unperturbed", 0.0), (f"small perturbation ({a.small:g} w0)", a.small),
                        (f"large perturbation ({a.large:g} w0)", a.large)):
        sim = ModelSimulator(model)
        st = model.stationary()
        st.y[3] *= 1.0 + kick
        sim.reset(st)
        runs[label] = sim.advance(a.t_end, sample_dt=0.1)
    small = runs[list(runs)[1]]
    big = np.abs(small.w - w0) > 0.05 * w0  # the end of the linear (small) regime
    t_lin = small.t[big][0] if big.any() else a.t_end
    try:
        sigma, omega = growth_rate(small.t[small.t <= t_lin], small.w[small.t <= t_lin] - w0,
                                   50.0)
    except ValueError:  # the "small" kick left the linear regime at once
        sigma = omega = math.nan
    large = runs[list(runs)[2]]
    period = mean_period(large.t, large.w, w0, 0.5 * a.t_end)

    fig = plt.figure(figsize=(12, 7.5))
    gs = fig.add_gridspec(3, 3)
    for k, (label, rec) in enumerate(runs.items()):
        ax = fig.add_subplot(gs[k, :2])
        ax.plot(rec.t, rec.w / w0, lw=0.4, color=("k", "C0", "C3")[k])
        ax.set_ylabel("w / w0")
        ax.set_ylim(-0.1, 2.2)
        ax.set_title(label, fontsize=10, loc="left")
        if k == 2:
            ax.set_xlabel("t / t*")
    ax = fig.add_subplot(gs[:, 2])
    ax.axvline(0.0, color="0.6", lw=0.8)
    ax.plot(roots.real, roots.imag, "o", color="C0", label="roots of P(s)")
    ax.plot(roots.real, -roots.imag, "o", color="C0")
    ax.plot([sigma], [omega], "x", color="C3", ms=10, label="simulated (small kick)")
    ax.set_xlabel("Re s [1/t*]")
    ax.set_ylabel("Im s [1/t*]")
    ax.set_xscale("symlog", linthresh=1e-3)
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title(f"rightmost roots: {roots[0].real:+.2e} {roots[0].imag:+.4f}i", fontsize=9)
    fig.suptitle(f"RGD model (Germay et al., Fig. 3): response to an angular perturbation "
                 f"(beta = {model.params.beta:g}, psi = {model.params.psi:g})", fontsize=11)
    fig.tight_layout()
    import os

    with _cli.writing("--out", a.out):
        os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
        fig.savefig(a.out, dpi=120)
    print(f"rightmost root {roots[0]:.6g} (|P| relative residual {res:.1e}); simulated small-"
          f"kick growth {sigma:.6g} at {omega:.6g} rad/t* up to t = {t_lin:.0f} t*; stick-slip "
          f"period {period:.4f} t*, peak w/w0 {large.w[large.t > 0.5 * a.t_end].max() / w0:.3f}")
    print(f"wrote {a.out}")
    return 0


def entry() -> int:
    """The command line (``drill-env-fig-rgd``, ``python scripts/fig_rgd.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
