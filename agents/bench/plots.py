"""The benchmark's figures: the critical scenario's traces per controller and each
controller's mean SI (BHA) with its interval, suite and held-out.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

def plot_traces(results: list[dict], order: list[str], path: Path) -> None:
    """Bit speed (with the table speed) and BHA/bit axial velocity of each controller on
    the critical scenario from start 0, one row per controller (leaderboard order), shared
    axes; the titles give start 0's own SI (the leaderboard's are means over the
    starts)."""
    from matplotlib.figure import Figure

    from drill_env.sim.simulator import RPM

    rec = {r["row"]["controller"]: r for r in results
           if r["row"]["scenario"] == "critical" and r["row"]["seed"] == 0 and r["traces"]}
    names = [n for n in order if n in rec]
    if not names:
        return
    n = len(names)
    fig = Figure(figsize=(13, 1.9 * n + 1.0), layout="constrained")
    axes = np.atleast_2d(fig.subplots(n, 2, sharex=True))
    # common y ranges (comparable rows) from the bit signals, robust to one wild trace
    # (the table speed may leave the range and is clipped by the axes)
    lims = []
    for keys, scale in ((("w",), 1.0 / RPM), (("v_a", "v_bit"), 1e3)):
        v = np.concatenate([rec[k]["traces"][key] * scale for k in names for key in keys])
        v = v[np.isfinite(v)]
        lo, hi = (np.percentile(v, [0.5, 99.5]) if v.size else (0.0, 1.0))
        lo, hi = min(lo, 0.0), max(hi, 1e-9)
        pad = 0.08 * (hi - lo)
        lims.append((lo - pad, hi + pad))
    set_style = dict(color="black", linestyle=(0, (4, 3)), linewidth=1.0, zorder=3)
    for i, name in enumerate(names):
        r = rec[name]
        tr, sp, row = r["traces"], r["setpoints"], r["row"]
        t = tr["t"]
        a, b = axes[i]
        a.plot(t, tr["w_rt"] / RPM, color="C0", linewidth=0.8, label=r"table $\omega_{rt}$")
        a.plot(t, tr["w"] / RPM, color="C1", linewidth=0.9, label=r"bit $\omega$")
        a.axhline(sp["wd"] / RPM, label=rf"$\omega_d$ = {sp['wd'] / RPM:g} rpm", **set_style)
        a.set_ylabel("speed [rpm]")
        a.set_title(f"{name}, start 0: SI bha {row['si_bha']:.3f}, stick {100 * row['stick_fraction']:.1f} %"
                    + (" (terminated)" if row["terminated"] else ""), loc="left", fontsize=10,
                    fontweight="bold")
        b.plot(t, tr["v_a"] * 1e3, color="C1", linewidth=0.8, label="BHA $v_a$")
        b.plot(t, tr["v_bit"] * 1e3, color="C0", linewidth=0.6, label="bit $v_{bit}$")
        b.axhline(sp["vd"] * 1e3, label=f"$V_d$ = {sp['vd'] * 1e3:g} mm/s", **set_style)
        b.set_ylabel("axial velocity [mm/s]")
        b.set_title(f"start 0: SI bit {row['si_bit']:.3f}, off bottom "
                    f"{100 * row['off_bottom_fraction']:.1f} %", loc="left", fontsize=10)
        for ax, lim in zip((a, b), lims):
            ax.grid(True, linewidth=0.4, alpha=0.6)
            ax.set_xlim(float(t[0]), float(t[-1]))
            ax.set_ylim(*lim)
            if i == 0:
                ax.legend(loc="upper right", ncol=3, fontsize=7, framealpha=0.85,
                          handlelength=1.5)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Critical scenario (120 rpm, 7 mm/s, absorber start 100 %/100 %), start 0: "
                 "bit speed and axial velocity per controller\n(the SI in each title is this "
                 "one start's, not the mean over the starts that the tables show)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def plot_intervals(board: dict, path: Path) -> None:
    """Each controller's mean SI (BHA) with its 95 % bootstrap interval over scenarios x
    starts, one panel for the suite and one for the held-out set (when run; the second
    held-out set on its primary statistic), controllers in leaderboard order (best at the
    top); RL entries in a second colour."""
    from matplotlib.figure import Figure

    ranking = board["ranking"]
    parts = [("suite", f"suite ({len(board['suite'])} scenarios)", "mean")]
    if board["held"]:
        parts.append(("held", f"held-out ({len(board['held'])} scenarios)", "mean"))
    if board.get("held2"):  # the second held-out set on its primary statistic
        parts.append(("held2", f"held-out set 2 ({len(board['held2'])} scenarios), "
                               f"{board['held2_stat'].upper()}"
                               + (", geometric" if board["held2_agg"] == "geo" else ""),
                      board["held2_stat"]))
    n = len(ranking)
    fig = Figure(figsize=(5.0 * len(parts) + 2.5, 0.38 * n + 1.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(parts), sharey=True))
    y = np.arange(n)[::-1]
    for ax, (part, label, key) in zip(axes, parts):
        kl, kh = ("lo", "hi") if key == "mean" else (f"{key}_lo", f"{key}_hi")
        for yi, d in zip(y, ranking):
            s = d[part]
            m = s[key]
            if not np.isfinite(m):
                continue
            lo = s[kl] if np.isfinite(s[kl]) else m
            hi = s[kh] if np.isfinite(s[kh]) else m
            color = "C1" if d["kind"] == "rl" else "C0"
            ax.errorbar([m], [yi], xerr=[[m - lo], [hi - m]], fmt="o", color=color,
                        markersize=4, capsize=3, linewidth=1.2)
        ax.set_title(f"SI bha, {label}", fontsize=10)
        ax.set_xlabel(f"SI (BHA velocity), {'mean' if key == 'mean' else key.upper()} "
                      "[95 % interval]; lower is smoother")
        ax.grid(True, axis="x", linewidth=0.4, alpha=0.6)
    axes[0].set_yticks(y, [d["controller"] + (" (oracle)" if d.get("oracle") else "")
                           for d in ranking], fontsize=8)
    axes[0].set_ylim(-0.7, n - 0.3)
    fig.suptitle("Benchmark: mean SI per controller (blue classical, orange RL)", fontsize=11)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
