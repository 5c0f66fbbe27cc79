#!/usr/bin/env python3
"""Stability maps of steady drilling from the linearised delay model.

Two maps of the rightmost characteristic root's real part ``max Re s`` [1/s]
(:func:`drill_env.analysis.linear.rightmost_roots`: pseudospectral collocation of the
regenerative delay, Newton-refined), each with its zero contour (the linear
stability boundary) and, below, the frequency of that root (which mode goes
unstable: torsional ~0.4 Hz, axial BHA-on-rock ~3-5 Hz, bit chatter 40-1300 Hz):

* over the operating point ``(w_d, V_d)`` at a fixed absorber (default rigid,
  100 %/100 %);
* over the absorber ``(K_mr, C_mr)`` (log axes) at a fixed operating point (default
  the paper's 120 rpm, 7 mm/s).

Every map point is a ``linear`` point of the sweep engine (:mod:`agents.sweep`), run
in a process pool (``--workers``, default one per core) or on a Ray cluster
(``--backend ray [--address ADDR]``), and kept in a resumable table beside the figure
(``<out>_op.sweep.csv``, ``<out>_absorber.sweep.csv``): the same command after an
interruption runs only the missing points.  ``--check-sim`` also runs the
stability-vs-simulation check at every point of both maps (``growth`` points: the
simulated growth of a small kick of the steady drilling against the linear verdict;
tables ``<out>_op_check.sweep.csv`` ...), prints where the two disagree and marks
those points on the maps.

Example (from the repository root)::

    python scripts/stability_map.py --out results/stability_map.png
    python scripts/stability_map.py --n-wd 60 --n-vd 40 --n-k 60 --n-c 40 --verify
    python scripts/stability_map.py --n-wd 8 --n-vd 6 --n-k 8 --n-c 6 --check-sim
"""

from __future__ import annotations

import os

# the eigenproblems are small (~110 x 110): BLAS threads only add overhead
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from agents.cli import common as _cli

MAX_GRID = 1000  #: points per axis of a map


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter,
                                 description="Plot linear stability maps (rightmost "
                                 "characteristic root) over (w_d, V_d) and (K_mr, C_mr).")
    ap.add_argument("--out", type=Path, default=Path("results/stability_map.png"),
                    help="output figure (default results/stability_map.png)")
    ap.add_argument("--json", type=Path, default=None,
                    help="also write the grids and maps as JSON (default: not written)")
    ap.add_argument("--wd-range", type=float, nargs=2, default=(30.0, 250.0),
                    metavar=("LO", "HI"), help="table speed range [rpm] (default 30 250)")
    ap.add_argument("--vd-range", type=float, nargs=2, default=(1.0, 15.0),
                    metavar=("LO", "HI"), help="feed range [mm/s] (default 1 15)")
    ap.add_argument("--n-wd", type=int, default=56, help="speed grid points (default 56)")
    ap.add_argument("--n-vd", type=int, default=36, help="feed grid points (default 36)")
    ap.add_argument("--kmr-pct", type=float, default=100.0,
                    help="absorber stiffness of the operating-point map [%%] (default 100)")
    ap.add_argument("--cmr-pct", type=float, default=100.0,
                    help="absorber damping of the operating-point map [%%] (default 100)")
    ap.add_argument("--k-range", type=float, nargs=2, default=(1e-3, 100.0),
                    metavar=("LO", "HI"), help="K_mr range [%%] (log; default 0.001 100)")
    ap.add_argument("--c-range", type=float, nargs=2, default=(1.0, 100.0),
                    metavar=("LO", "HI"), help="C_mr range [%%] (log; default 1 100)")
    ap.add_argument("--n-k", type=int, default=51, help="K_mr grid points (default 51)")
    ap.add_argument("--n-c", type=int, default=41, help="C_mr grid points (default 41)")
    ap.add_argument("--wd-rpm", type=float, default=120.0,
                    help="table speed of the absorber map [rpm] (default 120)")
    ap.add_argument("--vd-mm-s", type=float, default=7.0,
                    help="feed of the absorber map [mm/s] (default 7)")
    ap.add_argument("--n-cheb", type=int, default=96,
                    help="Chebyshev order of the collocation (default 96)")
    ap.add_argument("--verify", action="store_true",
                    help="argument-principle check of every grid point (slower)")
    ap.add_argument("--check-sim", action="store_true",
                    help="also simulate a small kick at every grid point and compare the "
                         "growth with the linear verdict (~0.5 s per point)")
    from agents import sweep

    sweep.add_backend_args(ap)  # --workers --backend --address --restart
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    return ap


def map_specs(args, wd, vd, kg, cg, kind: str = "linear") -> dict:
    """The two maps as sweeps of ``kind`` points (``linear`` or ``growth``): over the
    operating point at the fixed absorber, and over the absorber at the fixed
    operating point (second axis fastest)."""
    from agents import sweep

    common = {"n_cheb": args.n_cheb, "verify": args.verify}
    op = {"kmr_pct": args.kmr_pct, "cmr_pct": args.cmr_pct, **common}
    ab = {"wd_rpm": args.wd_rpm, "vd_mm_s": args.vd_mm_s, **common}
    tag = "" if kind == "linear" else "_check"
    return {name: sweep.Spec.from_dict({"name": f"stability_{name}{tag}", "kind": kind,
                                        "fixed": fixed, "grid": grid})
            for name, fixed, grid in (
                ("op", op, {"wd_rpm": wd.tolist(), "vd_mm_s": vd.tolist()}),
                ("absorber", ab, {"kmr_pct": kg.tolist(), "cmr_pct": cg.tolist()}))}


def run_maps(args, specs: dict, columns, backend) -> dict:
    """Run each spec through the sweep engine on ``backend`` (its table beside
    ``args.out``); the ``columns`` of each as arrays of the grid's shape, and the wall
    time [s]."""
    from agents import sweep

    out = {}
    for name, spec in specs.items():
        table = args.out.with_name(f"{args.out.stem}_{spec.name[len('stability_'):]}"
                                   ".sweep.csv")
        res = sweep.run_sweep(spec, table, backend=backend, restart=args.restart,
                              replace_other=True, progress=not args.no_progress)
        if res.replaced:
            print(f"note: {res.replaced}; started it afresh")
        shape = tuple(len(v) for v in spec.grid.values())
        out[name] = {c: np.array([np.nan if r[c] is None else r[c] for r in res.rows]
                                 ).reshape(shape) for c in columns}
        out[name]["wall_s"] = res.wall_s
    return out


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    for name in ("n_wd", "n_vd", "n_k", "n_c"):  # bounded grids (the spec caps the product)
        if not 2 <= getattr(args, name) <= MAX_GRID:
            ap.error(f"--{name.replace('_', '-')} must be in [2, {MAX_GRID}], got "
                     f"{getattr(args, name)}")
    from drill_env.sim.options import OPTIONS

    WD_RPM_RANGE, VD_MM_S_RANGE = OPTIONS["wd_rpm"].range, OPTIONS["vd_mm_s"].range

    args.wd_range = _cli.check_range(ap, "--wd-range", args.wd_range, *WD_RPM_RANGE, "rpm")
    args.vd_range = _cli.check_range(ap, "--vd-range", args.vd_range, *VD_MM_S_RANGE, "mm/s")
    args.k_range = _cli.check_range(ap, "--k-range", args.k_range, 0, 100, "%", lo_open=True)
    args.c_range = _cli.check_range(ap, "--c-range", args.c_range, 0, 100, "%", lo_open=True)
    _cli.check_outputs(ap, ("--out", args.out, "figure"), ("--json", args.json, "file"))
    from agents import sweep

    backend = sweep.backend_from_args(build_parser(), args)  # exit 2: a bad combination
    try:
        wd = np.linspace(*args.wd_range, args.n_wd)
        vd = np.linspace(*args.vd_range, args.n_vd)
        kg = np.geomspace(*args.k_range, args.n_k)
        cg = np.geomspace(*args.c_range, args.n_c)
        specs = map_specs(args, wd, vd, kg, cg)
        checks = map_specs(args, wd, vd, kg, cg, "growth") if args.check_sim else {}
    except (sweep.SpecError, sweep.SweepError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm

    try:  # one pool (or Ray connection) for every map
        maps = run_maps(args, specs, ("re_max_1_s", "im_rad_s", "verified"), backend)
        sim = run_maps(args, checks, ("agree", "growth_1_s", "re_max_1_s"), backend)
    finally:
        backend.close()
    re1, im1, ok1 = (maps["op"][c] for c in ("re_max_1_s", "im_rad_s", "verified"))
    re2, im2, ok2 = (maps["absorber"][c] for c in ("re_max_1_s", "im_rad_s", "verified"))
    print(f"operating-point map {wd.size}x{vd.size}: {maps['op']['wall_s']:.1f} s; "
          f"absorber map {kg.size}x{cg.size}: {maps['absorber']['wall_s']:.1f} s")
    for label, re, ok in (("operating-point", re1, ok1), ("absorber", re2, ok2)):
        fin = np.isfinite(re)
        print(f"  {label}: {np.sum(re[fin] > 0)} of {fin.sum()} points unstable, "
              f"max Re s in [{np.nanmin(re):.3g}, {np.nanmax(re):.3g}] 1/s"
              + (f", {np.sum(ok < 0.5)} failed the argument-principle check"
                 if args.verify else ""))
    disagree = {}
    for name, m in sim.items():
        fin = np.isfinite(m["re_max_1_s"])
        bad = fin & (m["agree"] < 0.5)
        disagree[name] = bad
        print(f"  simulation check, {name} map: the simulated growth agrees with the "
              f"linear verdict at {int(np.sum(fin & ~bad))} of {int(fin.sum())} points "
              f"({m['wall_s']:.1f} s)")

    fig, axes = plt.subplots(2, 2, figsize=(13, 9.5), constrained_layout=True)

    def panel(ax, X, Y, Z, title, xlabel, ylabel, logxy=False, mark=None):
        zmax = np.nanmax(np.abs(Z))
        vmax = max(float(np.nanmax(Z)), 1e-6)
        vmin = min(float(np.nanmin(Z)), -1e-6)
        norm = TwoSlopeNorm(vcenter=0.0, vmin=vmin, vmax=vmax)
        pc = ax.pcolormesh(X, Y, Z.T, shading="nearest", cmap="RdBu_r", norm=norm)
        if np.nanmin(Z) < 0 < np.nanmax(Z):
            cs = ax.contour(X, Y, Z.T, levels=[0.0], colors="k", linewidths=1.8)
            ax.clabel(cs, fmt={0.0: "Re s = 0"}, fontsize=8)
        fig.colorbar(pc, ax=ax, label="max Re s  [1/s]  (> 0 unstable)")
        if logxy:
            ax.set_xscale("log")
            ax.set_yscale("log")
        if mark is not None:
            ax.plot(*mark, "k*", ms=12, mfc="yellow", label="paper's point")
            ax.legend(loc="lower right", fontsize=8)
        ax.set(title=title, xlabel=xlabel, ylabel=ylabel)
        return zmax

    def fpanel(ax, X, Y, IM, RE, title, xlabel, ylabel, logxy=False):
        f = np.abs(IM) / (2 * np.pi)
        f = np.where(f < 1e-3, 1e-3, f)
        from matplotlib.colors import LogNorm
        pc = ax.pcolormesh(X, Y, f.T, shading="nearest", cmap="viridis",
                           norm=LogNorm(vmin=max(np.nanmin(f), 0.05), vmax=np.nanmax(f)))
        if np.nanmin(RE) < 0 < np.nanmax(RE):
            ax.contour(X, Y, RE.T, levels=[0.0], colors="w", linewidths=1.5)
        fig.colorbar(pc, ax=ax, label="frequency of the rightmost root  [Hz]")
        if logxy:
            ax.set_xscale("log")
            ax.set_yscale("log")
        ax.set(title=title, xlabel=xlabel, ylabel=ylabel)

    abs_lbl = f"absorber K {args.kmr_pct:g} %, C {args.cmr_pct:g} %"
    op_lbl = f"{args.wd_rpm:g} rpm, {args.vd_mm_s:g} mm/s"
    mark1 = (120.0, 7.0) if (args.wd_range[0] <= 120 <= args.wd_range[1]
                             and args.vd_range[0] <= 7 <= args.vd_range[1]) else None
    mark2 = (0.4, 50.0)
    panel(axes[0, 0], wd, vd, re1, f"rightmost root over the operating point ({abs_lbl})",
          "table speed w_d [rpm]", "feed V_d [mm/s]", mark=mark1)
    panel(axes[0, 1], kg, cg, re2, f"rightmost root over the absorber ({op_lbl})",
          "K_mr [% of 7.54e9 N/m]", "C_mr [% of 5.13e4 N s/m]", logxy=True, mark=None)
    axes[0, 1].plot(*mark2, "ks", ms=8, mfc="none", label="paper's optimum 0.4 %/50 %")
    axes[0, 1].legend(loc="lower left", fontsize=8)
    fpanel(axes[1, 0], wd, vd, im1, re1, "which mode: frequency of the rightmost root",
           "table speed w_d [rpm]", "feed V_d [mm/s]")
    fpanel(axes[1, 1], kg, cg, im2, re2, "which mode: frequency of the rightmost root",
           "K_mr [%]", "C_mr [%]", logxy=True)
    for name, ax, X, Y in (("op", axes[0, 0], wd, vd), ("absorber", axes[0, 1], kg, cg)):
        if name in disagree and disagree[name].any():
            i, j = np.nonzero(disagree[name])
            ax.plot(X[i], Y[j], "kx", ms=8, mew=2, linestyle="none",
                    label="simulation disagrees")
            ax.legend(loc="lower right", fontsize=8)
    fig.suptitle("Linear stability of steady drilling (regenerative delay, "
                 "pseudospectral roots)")
    with _cli.writing("--out", args.out):
        args.out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    if args.json is not None:
        def clean(a):
            return [[None if not np.isfinite(v) else float(v) for v in row] for row in a]
        data = {"wd_rpm": wd.tolist(), "vd_mm_s": vd.tolist(), "kmr_pct_op": args.kmr_pct,
                "cmr_pct_op": args.cmr_pct, "re_op": clean(re1), "im_op": clean(im1),
                "kmr_pct": kg.tolist(), "cmr_pct": cg.tolist(), "wd_rpm_abs": args.wd_rpm,
                "vd_mm_s_abs": args.vd_mm_s, "re_abs": clean(re2), "im_abs": clean(im2)}
        _cli.write_text("--json", args.json, json.dumps(data))
        print(f"wrote {args.json}")
    return 0


def entry() -> int:
    """The command line (``drill-env-stability-map``, ``python scripts/stability_map.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
