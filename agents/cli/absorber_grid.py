#!/usr/bin/env python3
"""The paper's tuned fixed absorber: a grid search of the smoothness index (SI) over
the absorber stiffness K_mr x damping C_mr at one operating point (its Fig. 8).

Every grid point is one independent simulation of the paper's scenario -- the string
hanging, lowered onto the rock by the ramped drawworks, then drilling at the table
speed and feed set-point with the absorber held at (K_mr, C_mr) -- with the metrics
over ``[window-start, t-end]``.  The grid is a sweep of ``simulate`` points run by
the sweep engine (:mod:`agents.sweep`): in a process pool (one worker per core by
default) or on a Ray cluster (``--backend ray [--address ADDR]``); each point builds
its simulator from its inputs only, so the numbers do not depend on the backend, the
number of workers or the order the points finish.  The engine's table
``absorber_grid.sweep.csv`` is written as the points finish: running the same command
again after an interruption runs only the missing points (``--restart``: all again).

Outputs (in ``--out DIR``, default ``results/``):

* ``absorber_grid.sweep.csv`` -- the sweep engine's resumable table (the spec, the
  package version, every parameter and metric of every point);
* ``absorber_grid.csv``  -- one row per point: ``kmr_pct, cmr_pct, si_bha, si_bit,
  rms_w, rms_v_bha, rms_v_bit, ssi, stick_fraction, off_bottom_fraction, rop_mm_s,
  wall_s`` and ``status`` (``ok`` or ``diverged``; a diverged run has NaN metrics),
  ``diverged_at_s``, ``steps_accepted``, ``steps_rejected``;
* ``absorber_grid.json`` -- the settings, the grid (SI matrices, rows = K_mr,
  columns = C_mr, ``null`` where the run diverged), the best point of each SI kind and
  the points 100 %/100 % and 0.4 %/50 % (the paper's optimum);
* ``absorber_grid.png``  -- two heat maps: SI with the BHA axial velocity (the
  paper's Fig. 8) and SI with the bit axial velocity.

Examples (from the repository root)::

    python scripts/absorber_grid.py --out results             # the full 10 x 7 grid
    python scripts/absorber_grid.py --quick --out /tmp/grid   # 3 x 3, 40 s runs (CI)
    python scripts/absorber_grid.py --kmr-pct 0.1,0.4,1 --cmr-pct 25,50,75 --workers 2
    python scripts/absorber_grid.py --backend ray --address auto   # on a Ray cluster

The paper finds the lowest SI at K_mr = 0.4 %, C_mr = 50 % (alpha = 0.5).  Our model
takes the depth of cut from the bit position (the paper prints the BHA position, see
the documentation page docs/model.md), so the optimum need not fall on the same cell.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from agents.cli import common as _cli
from agents import sweep
from agents.sweep import backends as sweep_backends, kinds as sweep_kinds
from agents.cli import args as cli

DEFAULT_KMR_PCT = (0.001, 0.01, 0.1, 0.2, 0.4, 1.0, 2.0, 5.0, 10.0, 100.0)
DEFAULT_CMR_PCT = (1.0, 5.0, 10.0, 25.0, 50.0, 75.0, 100.0)
QUICK_KMR_PCT = (0.4, 10.0, 100.0)
QUICK_CMR_PCT = (10.0, 50.0, 100.0)
QUICK_T_END, QUICK_WINDOW_START = 40.0, 20.0
DEFAULT_T_END, DEFAULT_WINDOW_START = 150.0, 60.0
PAPER_OPTIMUM = (0.4, 50.0)  #: the paper's Fig. 8 optimum (K_mr %, C_mr %)
RIGID = (100.0, 100.0)  #: the absorber at its maximum (effectively rigid)

METRICS = ("si_bha", "si_bit", "rms_w", "rms_v_bha", "rms_v_bit", "ssi", "stick_fraction",
           "off_bottom_fraction", "rop_mm_s")
COLUMNS = ("kmr_pct", "cmr_pct", *METRICS, "wall_s", "status", "diverged_at_s",
           "steps_accepted", "steps_rejected")
SI_KINDS = {"si_bha": "SI with the BHA axial velocity (paper's Fig. 8)",
            "si_bit": "SI with the bit axial velocity"}


# -- arguments ---------------------------------------------------------------------------
def _pct_list(text: str) -> list[float]:
    """``"0.4, 1,2"`` -> ``[0.4, 1.0, 2.0]`` (each value finite and in (0, 100])."""
    out = []
    for item in text.replace(";", ",").split(","):
        item = item.strip()
        if not item:
            continue
        try:
            v = float(item)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {item!r}") from None
        if not math.isfinite(v) or not 0.0 < v <= 100.0:
            raise argparse.ArgumentTypeError(f"percentages must be in (0, 100], got {item}")
        out.append(v)
    if not out:
        raise argparse.ArgumentTypeError("empty list")
    return out


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        formatter_class=_cli.HelpFormatter,
        description="Grid search of the smoothness index over the absorber stiffness "
                    "K_mr x damping C_mr (the paper's Fig. 8): one simulation of the paper's "
                    "scenario (hanging start, ramped feed) per point, run in parallel.")
    ap.add_argument("--wd-rpm", type=float, default=120.0,
                    help="rotary-table speed set-point w_d [rpm] (default 120)")
    ap.add_argument("--vd-mm-s", type=float, default=7.0,
                    help="top feed set-point V_d [mm/s] (default 7)")
    ap.add_argument("--kmr-pct", type=_pct_list, metavar="LIST",
                    help="K_mr values, %% of the maximum, comma-separated, each in (0, 100] "
                         "(default " + ",".join(f"{v:g}" for v in DEFAULT_KMR_PCT) + ")")
    ap.add_argument("--cmr-pct", type=_pct_list, metavar="LIST",
                    help="C_mr values, %% of the maximum, comma-separated, each in (0, 100] "
                         "(default " + ",".join(f"{v:g}" for v in DEFAULT_CMR_PCT) + ")")
    ap.add_argument("--t-end", type=float,
                    help=f"simulated time per point [s] (default {DEFAULT_T_END:g}, "
                         f"--quick {QUICK_T_END:g})")
    ap.add_argument("--window-start", type=float,
                    help=f"start of the metrics window [s] (default {DEFAULT_WINDOW_START:g}, "
                         f"--quick {QUICK_WINDOW_START:g}); it ends at t-end")
    ap.add_argument("--alpha", type=float, default=0.5,
                    help="SI weight of the torsional term, in [0, 1] (default 0.5)")
    ap.add_argument("--workers", type=int, default=None,
                    help="worker processes of the local backend (default: os.cpu_count(); "
                         "1 runs in-process)")
    sweep.add_backend_args(ap, workers=False)  # --backend --address --restart
    ap.add_argument("--out", type=Path, default=Path("results"), metavar="DIR",
                    help="output folder (default results/)")
    ap.add_argument("--quick", action="store_true",
                    help=f"a 3 x 3 grid (K {','.join(f'{v:g}' for v in QUICK_KMR_PCT)} %%, "
                         f"C {','.join(f'{v:g}' for v in QUICK_CMR_PCT)} %%) with "
                         f"--t-end {QUICK_T_END:g} --window-start {QUICK_WINDOW_START:g} "
                         "(explicit options still win)")
    ap.add_argument("--sample-dt", type=float, default=0.01,
                    help="recording interval [s] the metrics are computed from (default 0.01)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def parse_args(argv=None) -> argparse.Namespace:
    """Parse, fill the (``--quick``-dependent) defaults, and reject bad values with an
    argparse error (exit code 2) before anything is simulated."""
    ap = build_parser()
    a = ap.parse_args(argv)
    sweep.backend_from_args(ap, a)  # a bad combination or no Ray: exit 2 now
    if a.kmr_pct is None:
        a.kmr_pct = list(QUICK_KMR_PCT if a.quick else DEFAULT_KMR_PCT)
    if a.cmr_pct is None:
        a.cmr_pct = list(QUICK_CMR_PCT if a.quick else DEFAULT_CMR_PCT)
    if a.t_end is None:
        a.t_end = QUICK_T_END if a.quick else DEFAULT_T_END
    if a.window_start is None:
        a.window_start = QUICK_WINDOW_START if a.quick else DEFAULT_WINDOW_START
    if a.workers is None:
        a.workers = os.cpu_count() or 1
    a.kmr_pct = sorted(set(a.kmr_pct))
    a.cmr_pct = sorted(set(a.cmr_pct))
    cli.check_finite(ap, a, ("wd_rpm", "vd_mm_s", "t_end", "window_start", "alpha",
                             "sample_dt"))
    cli.check_setpoints(ap, a)
    cli.check_window(ap, a)
    if not 0.0 <= a.alpha <= 1.0:
        ap.error(f"--alpha must be in [0, 1], got {a.alpha:g}")
    if not 1 <= a.workers <= sweep_backends.MAX_WORKERS:
        ap.error(f"--workers must be in [1, {sweep_backends.MAX_WORKERS}], got {a.workers}")
    _cli.check_outputs(ap, ("--out", a.out, "dir"),
                       *(("--out", a.out / f"absorber_grid{ext}", "file")
                         for ext in (".csv", ".json", ".png", ".sweep.csv")))
    try:
        grid_spec(a)  # the engine's checks of every point (e.g. K_mr >= 0.001 %)
    except sweep.SpecError as exc:
        ap.error(str(exc))
    return a


# -- the grid as a sweep -----------------------------------------------------------------
def grid_spec(a: argparse.Namespace) -> sweep.Spec:
    """The grid as a sweep of ``simulate`` points (K_mr x C_mr, C fastest)."""
    fixed = {"wd_rpm": a.wd_rpm, "vd_mm_s": a.vd_mm_s, "t_end": a.t_end,
             "window_start": a.window_start, "alpha": a.alpha, "sample_dt": a.sample_dt}
    return sweep.Spec.from_dict({"name": "absorber_grid", "kind": "simulate", "fixed": fixed,
                                 "grid": {"kmr_pct": list(a.kmr_pct),
                                          "cmr_pct": list(a.cmr_pct)}})


def _row(r: dict) -> dict:
    """A sweep row as a row of ``absorber_grid.csv``."""
    return {k: r[k] for k in COLUMNS}


def run_point(task: tuple) -> dict:
    """Simulate one (K_mr %, C_mr %) point from the hanging start; return its CSV row.

    ``task = (kmr_pct, cmr_pct, wd_rpm, vd_mm_s, t_end, window_start, alpha,
    sample_dt)``; a pure function of it (:func:`agents.sweep.kinds.run_simulate`: a fresh
    scenario and simulator, fixed step settings, no random numbers).
    """
    from drill_env.sim.simulator import DEFAULT_DT, DEFAULT_TOL

    names = ("kmr_pct", "cmr_pct", "wd_rpm", "vd_mm_s", "t_end", "window_start", "alpha",
             "sample_dt")
    p = dict(zip(names, task), dt=DEFAULT_DT, tol=DEFAULT_TOL,
             **{k: None for k in sweep_kinds.SCENARIO_KEYS if k not in names})
    return _row({**p, **sweep_kinds.run_simulate(p)})


def run_grid(a: argparse.Namespace) -> tuple[list[dict], float]:
    """All points through the sweep engine (resuming ``absorber_grid.sweep.csv`` in
    ``a.out`` unless ``a.restart``); rows sorted by (K, C) and the wall time [s]."""
    spec = grid_spec(a)
    table = a.out / "absorber_grid.sweep.csv"
    kw = dict(backend=a.backend, address=a.address, progress=not a.no_progress,
              workers=min(a.workers, len(spec)) if a.backend == "local" else None)
    # another grid in the same folder: start its table afresh
    res = sweep.run_sweep(spec, table, restart=a.restart, replace_other=True, **kw)
    if res.replaced:
        print(f"note: {res.replaced}; started it afresh", flush=True)
    if res.n_resumed:
        print(f"resumed {table}: {res.n_resumed} point(s) were done, {res.n_run} ran now",
              flush=True)
    rows = sorted((_row(r) for r in res.rows), key=lambda r: (r["kmr_pct"], r["cmr_pct"]))
    return rows, res.wall_s


# -- results -----------------------------------------------------------------------------
def best_point(rows: list[dict], kind: str) -> dict | None:
    """The row of lowest finite ``kind`` (ties: the first in (K, C) order)."""
    ok = [r for r in rows if r["status"] == "ok" and math.isfinite(r[kind])]
    return min(ok, key=lambda r: r[kind]) if ok else None


def find_point(rows: list[dict], kmr: float, cmr: float) -> dict | None:
    for r in rows:
        if math.isclose(r["kmr_pct"], kmr) and math.isclose(r["cmr_pct"], cmr):
            return r
    return None


def si_matrix(rows: list[dict], kmr: list, cmr: list, kind: str) -> np.ndarray:
    """``kind`` as a (len(kmr), len(cmr)) array, NaN where the run diverged."""
    m = np.full((len(kmr), len(cmr)), np.nan)
    for r in rows:
        m[kmr.index(r["kmr_pct"]), cmr.index(r["cmr_pct"])] = r[kind]
    return m


def write_csv(rows: list[dict], path: Path) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            # repr keeps every bit of a float, so two runs compare exactly
            w.writerow({k: (repr(float(r[k])) if isinstance(r[k], float) else r[k])
                        for k in COLUMNS})


def write_json(rows, a, wall, path: Path) -> dict:
    from drill_env.sim.metrics import to_jsonable
    from drill_env.sim.simulator import DEFAULT_DT, DEFAULT_TOL

    data = {
        "description": "grid search of the smoothness index over K_mr x C_mr "
                       "(paper's Fig. 8); si matrices: rows = kmr_pct, columns = cmr_pct, "
                       "null = diverged",
        "settings": {"wd_rpm": a.wd_rpm, "vd_mm_s": a.vd_mm_s, "t_end": a.t_end,
                     "window_start": a.window_start, "alpha": a.alpha,
                     "sample_dt": a.sample_dt, "dt": DEFAULT_DT, "tol": DEFAULT_TOL,
                     "start": "hanging (paper's ramped feed)", "quick": a.quick,
                     "workers": min(a.workers, len(rows)), "backend": a.backend},
        "grid": {"kmr_pct": a.kmr_pct, "cmr_pct": a.cmr_pct,
                 **{k: si_matrix(rows, a.kmr_pct, a.cmr_pct, k) for k in SI_KINDS}},
        "best": {k: best_point(rows, k) for k in SI_KINDS},
        "reference": {"paper_optimum_pct": list(PAPER_OPTIMUM),
                      "at_100_100": find_point(rows, *RIGID),
                      "at_0.4_50": find_point(rows, *PAPER_OPTIMUM)},
        "n_points": len(rows),
        "n_diverged": sum(r["status"] == "diverged" for r in rows),
        "diverged": [[r["kmr_pct"], r["cmr_pct"]] for r in rows if r["status"] == "diverged"],
        "wall_s_total": wall,
        "cpu_s_total": sum(r["wall_s"] for r in rows),
    }
    data = to_jsonable(data)
    with open(path, "w") as fh:
        json.dump(data, fh, indent=1, allow_nan=False)
        fh.write("\n")
    return data


def _log_index(values: list[float], v: float) -> float | None:
    """Position of ``v`` on the cell-index axis of ``values`` (log interpolation between
    neighbouring grid values), or None outside the grid's range."""
    lv = np.log10(np.asarray(values, dtype=float))
    x = math.log10(v)
    if not lv[0] <= x <= lv[-1]:
        return None
    return float(np.interp(x, lv, np.arange(lv.size)))


def _cell_text(v: float) -> str:
    if not math.isfinite(v):
        return "div."
    if abs(v) >= 10:
        return f"{v:.0f}"
    return f"{v:.2g}"


def plot_grid(rows, a, path: Path) -> None:
    """Two heat maps side by side: SI with the BHA velocity (Fig. 8) and with the bit
    velocity.  One equal cell per grid value (the grid is log-spaced, so this is a log
    axis sampled at the grid; the ticks give the % values), colour = SI on a log scale,
    each cell's value written in it, the best cell framed in red and the paper's optimum
    (0.4 %, 50 %) in dashed magenta (a cross if it falls between grid values)."""
    from matplotlib import colormaps
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    kmr, cmr = a.kmr_pct, a.cmr_pct
    nk, nc = len(kmr), len(cmr)
    fig = Figure(figsize=(max(10.0, 2 * (1.6 + 0.65 * nk)), max(4.5, 1.9 + 0.6 * nc)),
                 layout="constrained")
    axes = fig.subplots(1, 2)
    cmap = colormaps["viridis"].with_extremes(bad="0.75")  # grey: diverged
    for ax, (kind, label) in zip(axes, SI_KINDS.items()):
        m = si_matrix(rows, kmr, cmr, kind)  # (K, C)
        z = np.ma.masked_invalid(m.T)  # rows = C (y), columns = K (x)
        fin = m[np.isfinite(m) & (m > 0)]
        if fin.size and fin.max() > fin.min():
            norm = LogNorm(vmin=fin.min(), vmax=fin.max())
        else:
            v = float(fin[0]) if fin.size else 1.0
            norm = Normalize(vmin=0.5 * v, vmax=1.5 * v)
        pc = ax.pcolormesh(np.arange(nk + 1) - 0.5, np.arange(nc + 1) - 0.5, z, cmap=cmap,
                           norm=norm, edgecolors="white", linewidth=0.8)
        cb = fig.colorbar(pc, ax=ax, pad=0.01)
        cb.set_label(f"{kind} (log scale)" if isinstance(norm, LogNorm) else kind)
        ax.set_xlim(-0.5, nk - 0.5)
        ax.set_ylim(-0.5, nc - 0.5)
        ax.set_xticks(range(nk), [f"{v:g}" for v in kmr])
        ax.set_yticks(range(nc), [f"{v:g}" for v in cmr])
        ax.set_xlabel(r"$K_{mr}$ [% of max] (log-spaced grid)")
        ax.set_ylabel(r"$C_{mr}$ [% of max] (log-spaced grid)")
        ax.set_title(label, fontsize=11)
        for i in range(nk):
            for j in range(nc):
                v = m[i, j]
                col = "black"
                if math.isfinite(v):
                    r, g, b, _ = cmap(norm(v))
                    col = "black" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "white"
                ax.text(i, j, _cell_text(v), ha="center", va="center", fontsize=8, color=col)
        handles = []
        best = best_point(rows, kind)
        if best is not None:
            i, j = kmr.index(best["kmr_pct"]), cmr.index(best["cmr_pct"])
            ax.add_patch(_cell_rect(i, j, edgecolor="red", linewidth=2.5))
            handles.append(Patch(facecolor="none", edgecolor="red", linewidth=2.5,
                                 label=f"best: K {best['kmr_pct']:g} %, C {best['cmr_pct']:g} %"
                                       f", {kind} = {best[kind]:.3g}"))
        label_po = "paper's optimum: K 0.4 %, C 50 %"
        ref = find_point(rows, *PAPER_OPTIMUM)
        if ref is not None:  # a grid cell: a dashed frame inside it
            i, j = kmr.index(ref["kmr_pct"]), cmr.index(ref["cmr_pct"])
            ax.add_patch(_cell_rect(i, j, inset=0.1, edgecolor="magenta", linewidth=2.0,
                                    linestyle=(0, (3, 2))))
            handles.append(Patch(facecolor="none", edgecolor="magenta", linewidth=2.0,
                                 linestyle=(0, (3, 2)),
                                 label=f"{label_po}, {kind} = {ref[kind]:.3g}"))
        else:
            xi, yj = _log_index(kmr, PAPER_OPTIMUM[0]), _log_index(cmr, PAPER_OPTIMUM[1])
            if xi is not None and yj is not None:  # between grid values: a cross
                ax.plot(xi, yj, marker="x", markersize=12, markeredgecolor="magenta",
                        markeredgewidth=2.5, linestyle="none", zorder=5)
                handles.append(Line2D([], [], marker="x", markersize=9,
                                      markeredgecolor="magenta", markeredgewidth=2.5,
                                      linestyle="none", label=label_po + " (off the grid)"))
        if np.isnan(m).any():
            handles.append(Patch(facecolor="0.75", label="diverged"))
        ax.legend(handles=handles, loc="lower right", bbox_to_anchor=(1.0, 1.06), ncol=1,
                  fontsize=8, frameon=False, borderaxespad=0.0)
    fig.suptitle(rf"Smoothness index over the absorber setting (K_mr $\times$ C_mr)"
                 "\n"
                 rf"$\omega_d$ = {a.wd_rpm:g} rpm, "
                 rf"$V_d$ = {a.vd_mm_s:g} mm/s, $\alpha$ = {a.alpha:g}, hanging start, "
                 rf"metrics over {a.window_start:g}–{a.t_end:g} s")
    fig.savefig(path, dpi=110)


def _cell_rect(i, j, inset=0.0, **kw):
    """The frame of cell (i, j) on the index axes, ``inset`` inside its edges."""
    from matplotlib.patches import Rectangle

    return Rectangle((i - 0.5 + inset, j - 0.5 + inset), 1 - 2 * inset, 1 - 2 * inset,
                     fill=False, zorder=4, **kw)


def _fmt_point(r: dict | None) -> str:
    if r is None:
        return "n/a (not on the grid)"
    if r["status"] != "ok":
        return f"diverged at t = {r['diverged_at_s']:.4g} s"
    return (f"si_bha = {r['si_bha']:.4g}, si_bit = {r['si_bit']:.4g}, ssi = {r['ssi']:.3g}, "
            f"stick = {r['stick_fraction']:.3g}, off-bottom = {r['off_bottom_fraction']:.3g}, "
            f"ROP = {r['rop_mm_s']:.3g} mm/s")


def _where(a: argparse.Namespace, n: int) -> str:
    if a.backend == "ray":
        return "Ray" + (f" at {a.address}" if a.address else " (local instance)")
    return f"{min(a.workers, n)} worker(s)"


def main(argv=None) -> int:
    a = parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    n = len(a.kmr_pct) * len(a.cmr_pct)
    print(f"absorber grid: {len(a.kmr_pct)} K_mr x {len(a.cmr_pct)} C_mr = {n} points at "
          f"w_d = {a.wd_rpm:g} rpm, V_d = {a.vd_mm_s:g} mm/s, alpha = {a.alpha:g}; "
          f"{a.t_end:g} s from the hanging start, metrics over [{a.window_start:g}, "
          f"{a.t_end:g}] s; {_where(a, n)}", flush=True)
    rows, wall = run_grid(a)
    csv_path = a.out / "absorber_grid.csv"
    json_path = a.out / "absorber_grid.json"
    png_path = a.out / "absorber_grid.png"
    for path, write in ((csv_path, lambda p: write_csv(rows, p)),
                        (json_path, lambda p: write_json(rows, a, wall, p)),
                        (png_path, lambda p: plot_grid(rows, a, p))):
        with _cli.writing("--out", path):
            write(path)

    n_div = sum(r["status"] == "diverged" for r in rows)
    for kind, label in SI_KINDS.items():
        b = best_point(rows, kind)
        where = "n/a (every point diverged)" if b is None else \
            f"K_mr = {b['kmr_pct']:g} %, C_mr = {b['cmr_pct']:g} %: {_fmt_point(b)}"
        print(f"best {kind} ({label}): {where}")
    print(f"at 100 %/100 %: {_fmt_point(find_point(rows, *RIGID))}")
    print(f"at 0.4 %/50 % (paper's optimum): {_fmt_point(find_point(rows, *PAPER_OPTIMUM))}")
    if n_div:
        print(f"diverged: {n_div} point(s): " + ", ".join(
            f"({r['kmr_pct']:g} %, {r['cmr_pct']:g} %)" for r in rows
            if r["status"] == "diverged"))
    print(f"wall time {wall:.1f} s ({sum(r['wall_s'] for r in rows):.1f} s of simulation "
          f"on {_where(a, n)})")
    print(f"wrote {csv_path}, {json_path}, {png_path}")
    return 0


def entry() -> int:
    """The command line (``drill-env-absorber-grid``, ``python scripts/absorber_grid.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
