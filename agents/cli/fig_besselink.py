#!/usr/bin/env python3
"""The Besselink model's key plots (Besselink et al. 2011): the axial stability chart (its Fig. 3)
checked by simulation, and the axial stick-slip limit cycle (its Fig. 4).

* Two charts over ``(kappa_bar^2, tau_bar_n)`` (log axes, ``1e-2 .. 1e2``) for ``xi_bar =
  0`` and ``0.5``: gray where the paper's Eq. 21, ``s^2 + xi_bar s + kappa_bar^2 + (1 -
  e^{-s tau_bar_n}) = 0``, has no root right of the imaginary axis
  (:func:`drill_env.models.besselink.axial_chart`).  On each, markers at points where the
  model (:mod:`drill_env.models.besselink`, rotation held) was simulated from a 1 %
  velocity kick: filled where the kick grew, open where it decayed.
* The limit cycle at the paper's example (``xi_bar = kappa_bar^2 = 0.1``, ``tau_bar_n =
  10.75``): the bit velocity and the depth of cut over stretched time, its period
  against the delay.

Example (from the repository root)::

    python scripts/fig_besselink.py --out results/fig_besselink.png
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np

from agents.cli import common as _cli

# chart points checked by simulation: (kappa_bar^2, tau_bar_n)
CHECKS = ((0.1, 0.1), (0.1, 0.5), (0.1, 3.0), (0.1, 20.0), (10.0, 0.5), (10.0, 2.0),
          (10.0, 20.0), (1.0, 1.0), (1.0, 5.0), (100.0, 3.0))


def simulate_check(xi_bar, kappa2_bar, tau_bar, n_delays=12.0):
    """Grew (True) or decayed (False): the simulated velocity deviation's amplitude over
    the last quarter against the first (after one delay) of ``n_delays`` delays."""
    from drill_env.models.base import ModelSimulator
    from drill_env.models.besselink import BesselinkModel

    stretch = math.sqrt(3 * 200.0)
    w0 = stretch * 2 * math.pi / (3 * tau_bar)
    d0 = 2 * math.pi * 3.09 / 4.77
    m = BesselinkModel(xi_bar=xi_bar, kappa2_bar=kappa2_bar, w0=w0, v0=d0 * w0 / (2 * math.pi),
                       torsion=False)
    v0 = m.setpoints()[1]
    # at least a few periods of the slowest oscillation (~2 pi stretched)
    t_end = max(n_delays * tau_bar, 60.0) / stretch
    sim = ModelSimulator(m, tol=1e-7, h_max=min(0.01, 0.05 * tau_bar / stretch))
    st = m.stationary()
    st.y[1] *= 1.01
    sim.reset(st)
    rec = sim.advance(t_end, sample_dt=t_end / 4000)
    dv = np.abs(rec.v_bit - v0)
    q = len(dv) // 4
    t1 = tau_bar / stretch
    first = dv[(rec.t > t1) & (rec.t < t1 + 0.25 * (t_end - t1))].max()
    return bool(dv[-q:].max() > first)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter,
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/fig_besselink.png", help="figure path (PNG)")
    ap.add_argument("--n-grid", type=int, default=80, help="chart points per axis")
    ap.add_argument("--no-check", action="store_true", help="skip the simulated markers")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if not 8 <= a.n_grid <= 400:
        ap.error("--n-grid must lie in [8, 400]")
    _cli.check_outputs(ap, ("--out", a.out, "figure"))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from drill_env.models.base import ModelSimulator, mean_period
    from drill_env.models.besselink import (BesselinkModel, axial_chart, axial_roots,
                                            axial_unstable_count)

    k2 = np.geomspace(1e-2, 1e2, a.n_grid)
    tb = np.geomspace(1e-2, 1e2, a.n_grid)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8))
    disagree = 0
    for ax, xi in zip(axes[:2], (0.0, 0.5)):
        chart = axial_chart(k2, tb, xi)
        ax.contourf(k2, tb, (chart == 0).astype(float), levels=[0.5, 1.5], colors=["0.75"])
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("kappa_bar^2")
        ax.set_ylabel("tau_bar_n")
        ax.set_title(f"axial stability, xi_bar = {xi:g} (gray: stable)", fontsize=10)
        if not a.no_check:
            for kk, tt in CHECKS:
                grew = simulate_check(xi, kk, tt)
                unstable = axial_unstable_count(xi, kk, tt) > 0
                disagree += grew != unstable
                ax.plot(kk, tt, "o", ms=8, mec="C3" if grew != unstable else "k",
                        mfc="k" if grew else "none", mew=1.5)
                print(f"xi_bar {xi:g} kappa_bar^2 {kk:g} tau_bar {tt:g}: Eq. 21 "
                      f"{'unstable' if unstable else 'stable'} (root "
                      f"{axial_roots(xi, kk, tt, k=1)[0]:.4g}), simulation "
                      f"{'grew' if grew else 'decayed'}")
    m = BesselinkModel(torsion=False)
    stretch = m.params.stretch
    tau = m.params.tau_bar()
    sim = ModelSimulator(m)
    st = m.stationary()
    st.y[1] *= 1.01
    sim.reset(st)
    rec = sim.advance(40.0, sample_dt=1e-3)
    v0 = m.setpoints()[1]
    period = mean_period(rec.t, rec.v_bit, v0, 20.0) * stretch
    sel = rec.t >= 40.0 - 4 * period / stretch
    s = (rec.t[sel] - rec.t[sel][0]) * stretch
    ax = axes[2]
    ax.plot(s, rec.v_bit[sel] / v0, lw=1, label="dU/dt / V0 (bit velocity)")
    d0 = m.operating_forces()[0]
    ax.plot(s, rec.doc[sel] / d0, lw=1, label="d / d0 (depth of cut)")
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.set_xlabel("stretched time s = sqrt(n psi) t / t*")
    ax.set_title(f"axial stick-slip: period {period:.2f} = {period / tau:.3f} x delay "
                 f"{tau:.2f}", fontsize=10)
    ax.legend(fontsize=8)
    fig.suptitle("Besselink, van de Wouw & Nijmeijer 2011: axial stability chart "
                 "(markers: simulation, filled = grew) and the axial limit cycle", fontsize=11)
    fig.tight_layout()
    with _cli.writing("--out", a.out):
        os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
        fig.savefig(a.out, dpi=120)
    stick = np.mean(np.abs(rec.v_bit[rec.t > 20]) < 0.01 * v0)
    print(f"limit cycle: period {period:.4f} (stretched) = {period / tau:.4f} x tau_bar_n "
          f"{tau:.4f}; stick fraction {stick:.3f}; chart/simulation disagreements: {disagree}")
    print(f"wrote {a.out}")
    return 0


def entry() -> int:
    """The command line (``drill-env-fig-besselink``, ``python scripts/fig_besselink.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
