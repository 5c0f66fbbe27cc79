"""Figures in the manner of the paper (headless: no pyplot, no display needed).

Examples
--------
>>> from drill_env.sim.simulator import Scenario, Simulator
>>> from drill_env.analysis.plots import plot_fig4
>>> sc = Scenario.paper()
>>> sim = Simulator(sc)
>>> sim.reset_hanging()
>>> rec = sim.run(20.0, sample_dt=0.01)
>>> fig = plot_fig4(rec, sc, path="results/fig4.png")   # doctest: +SKIP
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from ..sim.simulator import RPM, Recording, Scenario

__all__ = ["plot_fig4"]

_SET_STYLE = dict(color="black", linestyle=(0, (4, 3)), linewidth=1.0, zorder=3)


def _setpoint(ax, value, label):
    ax.axhline(value, label=label, **_SET_STYLE)


def plot_fig4(rec: Recording, scenario: Scenario, path=None, window=None, title=None
              ) -> Figure:
    """Six time-series panels (3 x 2) like the paper's Fig. 4.

    Panels: (a) bit and BHA axial velocity [mm/s] with the feed set-point ``V_d``;
    (b) rotary-table and bit speed [rpm] with ``w_d``; (c) WOB [kN];
    (d) TOB and surface torque [kN m]; (e) depth of cut [mm] with ``d*``;
    (f) top-mass velocity and drum line speed ``w_dw R_dw / N`` [mm/s] with ``V_d``.

    Parameters
    ----------
    rec : Recording
        Sampled run (see :meth:`drill_env.sim.simulator.Simulator.run`).
    scenario : Scenario
        Gives the set-points and rig parameters.
    path : str or Path, optional
        Save the figure there (parent folders created, 120 dpi; format from the
        suffix).
    window : (t0, t1), optional
        Plot only ``t0 <= t <= t1`` [s] (either may be ``None``).
    title : str, optional
        Figure title; default names the operating point.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if window is not None:
        t0, t1 = window
        rec = rec.window(t0, t1)
    if len(rec) < 2:
        raise ValueError("need at least two samples to plot")
    p = scenario.params
    t = rec.t
    vd_mm = scenario.vd * 1e3
    wd_rpm = scenario.wd / RPM
    line_speed = rec.w_dw * p.R_dw / p.N_lines  # block (line) speed [m/s], + down

    fig = Figure(figsize=(12, 9), layout="constrained")
    axes = fig.subplots(3, 2, sharex=True)
    (a, b), (c, d), (e, f) = axes

    a.plot(t, rec.v_a * 1e3, label="BHA $v_a$", linewidth=0.8, color="C1")
    a.plot(t, rec.v_bit * 1e3, label="bit $v_{bit}$", linewidth=0.6, color="C0")
    _setpoint(a, vd_mm, f"$V_d$ = {vd_mm:g} mm/s")
    a.set_ylabel("axial velocity [mm/s]")
    a.set_title("(a) axial velocity", loc="left", fontsize=10, fontweight="bold")

    b.plot(t, rec.w / RPM, label=r"bit $\omega$", linewidth=0.8, color="C1")
    b.plot(t, rec.w_rt / RPM, label=r"rotary table $\omega_{rt}$", linewidth=1.0, color="C0")
    _setpoint(b, wd_rpm, rf"$\omega_d$ = {wd_rpm:g} rpm")
    b.set_ylabel("angular speed [rpm]")
    b.set_title("(b) angular speed", loc="left", fontsize=10, fontweight="bold")

    c.plot(t, rec.wob / 1e3, label="WOB", linewidth=0.8, color="C2")
    c.set_ylabel("WOB [kN]")
    c.set_title("(c) weight on bit", loc="left", fontsize=10, fontweight="bold")

    d.plot(t, rec.tob / 1e3, label="TOB", linewidth=0.8, color="C3")
    d.plot(t, rec.surface_torque / 1e3, label=r"surface $K(\theta_{rt}-\theta)$",
           linewidth=0.8, color="C4")
    d.set_ylabel("torque [kN·m]")
    d.set_title("(d) torque", loc="left", fontsize=10, fontweight="bold")

    e.plot(t, rec.doc * 1e3, label="$d$ (all blades)", linewidth=0.8, color="C5")
    _setpoint(e, p.d_star * 1e3, f"$d^*$ = {p.d_star * 1e3:.3g} mm")
    e.set_ylabel("depth of cut [mm]")
    e.set_title("(e) depth of cut", loc="left", fontsize=10, fontweight="bold")

    f.plot(t, rec.v_top * 1e3, label="top mass $v_{top}$", linewidth=0.8, color="C6")
    f.plot(t, line_speed * 1e3, label=r"drum line $\omega_{dw} R_{dw}/N$", linewidth=0.8,
           color="C7")
    _setpoint(f, vd_mm, f"$V_d$ = {vd_mm:g} mm/s")
    f.set_ylabel("velocity [mm/s]")
    f.set_title("(f) hoisting", loc="left", fontsize=10, fontweight="bold")

    for ax in axes.flat:
        ax.grid(True, linewidth=0.4, alpha=0.6)
        # legend above the panel, right of its title, so it hides no data
        ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=3, fontsize=8,
                  frameon=False, borderaxespad=0.2, handlelength=1.5, columnspacing=1.0)
        ax.set_xlim(float(t[0]), float(t[-1]))
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")

    if title is None:
        title = (rf"$\omega_d$ = {wd_rpm:g} rpm, $V_d$ = {vd_mm:g} mm/s, "
                 rf"$K_{{mr}}$ = {scenario.k_frac * 100:g} %, "
                 rf"$C_{{mr}}$ = {scenario.c_frac * 100:g} %")
    fig.suptitle(title)

    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=120)
    return fig
