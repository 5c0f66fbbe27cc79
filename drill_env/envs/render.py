"""Strip-chart rendering of the recent history of a rig (headless-safe, fast).

:class:`StripChart` draws with a private :class:`matplotlib.figure.Figure` on a
``FigureCanvasAgg`` (no pyplot state, works without a display) and returns an RGB
``uint8`` array; :class:`HumanViewer` shows those frames in a live pyplot window.

Speed: the figure, its axes, lines and texts are built once and reused.  The time
axis is relative to the newest sample (``t - t_now``, fixed span), so the axes,
ticks, labels and grid (the *background*) only change when a panel's y-range has
to change; the background is then drawn once (``canvas.draw()``) and cached
(``copy_from_bbox``).  Every other frame restores it (``restore_region``), draws
only the data lines and the title over it (``draw_artist``) and copies the Agg
buffer (``buffer_rgba``) to numpy, with no PNG encoding: a few ms per frame against
~0.3 s for a full redraw with ``cla()`` (``scripts/bench_render.py``).  The y-ranges
grow at once when the data leave them and shrink with hysteresis, so during a
steady or periodic (stick-slip) episode the background is rarely redrawn.

The title shows the *commanded* inputs when the caller passes them
(:meth:`drill_env.task.rig.DrillCore.title` builds such a title from a
:class:`~drill_env.task.rig.EnvCore` row: set-points, the held ``V_CD``, ``V_c`` and the
absorber setting ``K_mr``, ``C_mr`` in % of their maxima, and ``t``).
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

RPM = math.pi / 30.0

#: panels: (ylabel, [(hist column, scale, colour, lw, label)], set-point index or None)
#: the set-point index 0 is ``wd`` [rad/s] shown in rpm, 1 is ``vd`` [m/s] in mm/s
_PANELS = (
    ("speed [rpm]", ((1, 1.0 / RPM, "C0", 1.2, "bit"), (2, 1.0 / RPM, "C1", 1.0, "table")), 0),
    ("axial [mm/s]", ((4, 1e3, "C2", 1.2, "BHA"), (3, 1e3, "C3", 0.8, "bit")), 1),
    ("WOB [kN]", ((5, 1e-3, "C4", 1.2, "WOB"),), None),
    ("TOB [kN m]", ((6, 1e-3, "C5", 1.2, "TOB"),), None),
)


def _nice_ceil(x: float) -> float:
    """The smallest of 1, 2, 2.5, 5 x 10^k that is >= ``x`` (``x > 0``)."""
    e = 10.0 ** math.floor(math.log10(x))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * e >= x * (1 - 1e-12):
            return m * e
    return 10.0 * e


def fmt_number(x: float) -> str:
    return f"{x:.3g}"


class StripChart:
    """Four stacked panels over the recent history of one rig, time relative to now:

    1. bit speed ``w`` and table speed ``w_rt`` [rpm], with the set-point (dashed);
    2. BHA and bit axial velocities ``v_a``, ``v_bit`` [mm/s], with the set-point;
    3. WOB [kN];
    4. TOB [kN m] (own axes and scale: WOB and TOB never share a y-axis).

    One figure and its artists are reused over all frames (see the module docstring);
    every frame has the same shape ``(height, width, 3)`` and dtype ``uint8``.

    Parameters
    ----------
    width, height : int
        Frame size in pixels.
    dpi : int
        Figure resolution (sets the font size relative to the frame).
    span : float
        Shown time span [s] (the env's ``history_s``, 10 s); a longer history widens it.
    """

    def __init__(self, width: int = 640, height: int = 480, dpi: int = 80,
                 span: float = 10.0):
        self.width, self.height, self.dpi = int(width), int(height), int(dpi)
        self.span = float(span)
        self._fig = None
        self.last_title = ""
        self.redraws = 0  # background (full) redraws so far, for tests / benchmarks

    # -- construction ---------------------------------------------------------------
    def _build(self):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(self.width / self.dpi, self.height / self.dpi), dpi=self.dpi)
        FigureCanvasAgg(fig)
        axs = fig.subplots(len(_PANELS), 1, sharex=True)
        fig.subplots_adjust(left=0.10, right=0.885, top=0.93, bottom=0.09, hspace=0.14)
        self._lines, self._setpoints = [], []
        for ax, (ylabel, series, sp) in zip(axs, _PANELS):
            lines = []
            for col, scale, colour, lw, label in series:
                (ln,) = ax.plot([], [], color=colour, lw=lw, label=label, animated=True)
                lines.append((ln, col, scale))
            self._lines.append(lines)
            if sp is not None:
                (spl,) = ax.plot([], [], color="0.45", lw=0.8, ls="--", animated=True)
            else:
                spl = None
            self._setpoints.append(spl)
            ax.set_ylabel(ylabel, color=series[0][2] if len(series) == 1 else "black",
                          fontsize=9)
            ax.tick_params(labelsize=8)
            ax.grid(True, lw=0.3)
            if len(series) > 1:  # in the right margin: static, never under a line
                ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.02), fontsize=7,
                          handlelength=1.0, handletextpad=0.4, borderaxespad=0.3,
                          frameon=False)
        axs[-1].set_xlabel("t - t_now [s]", fontsize=9)
        self._title = fig.text(0.5, 0.985, "", ha="center", va="top", fontsize=9,
                               animated=True)
        self._fig, self._axs = fig, axs
        self._ylim = [None] * len(_PANELS)
        self._span = None
        self._bg = None

    # -- limits ---------------------------------------------------------------------
    @staticmethod
    def _want_ylim(cur, lo: float, hi: float):
        """New y-limits for data in ``[lo, hi]`` or ``None`` to keep ``cur``: grow (with
        a 25 % margin of the range, rounded out to a tick step) as soon as the data
        leave ``cur``, shrink only when the data use less than a quarter of it."""
        if not (math.isfinite(lo) and math.isfinite(hi)):
            return None if cur is not None else (-1.0, 1.0)
        rng = hi - lo
        floor = max(1e-6, 0.02 * max(abs(lo), abs(hi)), 1e-3)
        rng = max(rng, floor)
        if cur is not None:
            a, b = cur
            inside = lo >= a and hi <= b
            if inside and rng >= (b - a) / 4.0:
                return None
        pad = 0.25 * rng
        step = _nice_ceil(rng / 4.0)
        a = math.floor((lo - pad) / step) * step
        b = math.ceil((hi + pad) / step) * step
        if b <= a:
            b = a + step
        return (a, b)

    def _update_limits(self, trel: np.ndarray, hist: np.ndarray, sps) -> bool:
        changed = False
        span = float(trel[0] * -1.0) if trel.size else 0.0
        want_span = max(self.span, _nice_ceil(max(span, 1e-3)))
        if self._span is None or want_span > self._span:
            self._span = want_span
            self._axs[-1].set_xlim(-self._span, 0.0)
            changed = True
        for k, (lines, sp) in enumerate(zip(self._lines, sps)):
            vals = [hist[:, col] * scale for _, col, scale in lines]
            if sp is not None:
                vals.append(np.array([sp]))
            allv = np.concatenate(vals) if vals else np.empty(0)
            allv = allv[np.isfinite(allv)]
            lo, hi = (float(allv.min()), float(allv.max())) if allv.size else (math.nan,
                                                                                math.nan)
            new = self._want_ylim(self._ylim[k], lo, hi)
            if new is not None:
                self._ylim[k] = new
                self._axs[k].set_ylim(*new)
                changed = True
        return changed

    # -- drawing --------------------------------------------------------------------
    def draw(self, hist: np.ndarray, wd: float, vd: float, title: str = "") -> np.ndarray:
        """Render ``hist`` (rows of t, w, w_rt, v_bit, v_a, WOB, TOB in SI) at set-points
        ``wd`` [rad/s], ``vd`` [m/s] with ``title``; returns an ``(height, width, 3)``
        uint8 array (a new array each call)."""
        if self._fig is None:
            self._build()
        hist = np.asarray(hist, dtype=float).reshape(-1, 7)
        t = hist[:, 0]
        trel = t - t[-1] if t.size else t
        sps = []
        for _, _, sp in _PANELS:
            sps.append(None if sp is None else (wd / RPM if sp == 0 else vd * 1e3))
        for lines, spl, sp in zip(self._lines, self._setpoints, sps):
            for ln, col, scale in lines:
                ln.set_data(trel, hist[:, col] * scale)
            if spl is not None:
                spl.set_data(([-1e9, 1e9], [sp, sp]) if math.isfinite(sp) else ([], []))
        canvas = self._fig.canvas
        if self._update_limits(trel, hist, sps) or self._bg is None:
            canvas.draw()  # the background: animated artists are left out
            self._bg = canvas.copy_from_bbox(self._fig.bbox)
            self.redraws += 1
        else:
            canvas.restore_region(self._bg)
        for ax, lines, spl in zip(self._axs, self._lines, self._setpoints):
            if spl is not None:
                ax.draw_artist(spl)
            for ln, _, _ in lines:
                ax.draw_artist(ln)
        self._title.set_text(title)
        self._fig.draw_artist(self._title)
        self.last_title = title
        frame = np.asarray(canvas.buffer_rgba())[..., :3]
        return np.ascontiguousarray(frame, dtype=np.uint8)

    def close(self) -> None:
        self._fig = None
        self._bg = None

    def __getstate__(self):
        state = {k: v for k, v in self.__dict__.items()
                 if k in ("width", "height", "dpi", "span", "last_title", "redraws")}
        state["_fig"] = None
        state["_bg"] = None
        return state


# =====================================================================================
def _interactive_backend() -> bool:
    import matplotlib

    backend = matplotlib.get_backend().lower()
    try:
        from matplotlib.backends import BackendFilter, backend_registry

        non = {b.lower() for b in backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE)}
    except ImportError:  # matplotlib < 3.9
        from matplotlib import rcsetup

        non = {b.lower() for b in rcsetup.non_interactive_bk}
    return backend not in non and "inline" not in backend


class HumanViewer:
    """Shows frames in a live pyplot window (``render_mode="human"``).

    The window opens on the first frame when matplotlib has an interactive backend
    (with a display, matplotlib picks one, e.g. TkAgg; ``MPLBACKEND`` overrides);
    frames are paced to ``fps`` (the time already spent since the previous frame
    counts).  Headless (a non-interactive backend such as ``Agg``), or when the
    window cannot be opened, one warning is issued and the frames are only kept in
    ``last_frame``: nothing crashes.  Closing the window stops the display (again
    with one warning) but not the episode.
    """

    def __init__(self, fps: float = 20.0):
        self.fps = float(fps)
        self._fig = None
        self._im = None
        self._disabled = False
        self._opened = False
        self._t_last = None
        self.last_frame = None

    def _disable(self, why: str) -> None:
        self._disabled = True
        warnings.warn(f"render_mode='human': {why}; frames are not shown (kept in "
                      f"last_frame)", RuntimeWarning, stacklevel=3)

    def show(self, frame: np.ndarray) -> None:
        self.last_frame = frame
        if self._disabled:
            return
        try:
            interactive = _interactive_backend()
        except Exception as exc:  # noqa: BLE001 (a broken backend must not end a run)
            self._disable(f"no usable matplotlib backend ({exc})")
            return
        if not interactive:
            import matplotlib

            self._disable(f"matplotlib backend {matplotlib.get_backend()!r} is not "
                          f"interactive (no display?)")
            return
        try:
            self._show(frame)
        except Exception as exc:  # noqa: BLE001 (e.g. TclError: no display)
            self._fig = self._im = None
            self._disable(f"cannot show a window ({type(exc).__name__}: {exc})")

    def _show(self, frame: np.ndarray) -> None:
        import matplotlib.pyplot as plt

        if self._fig is None or not plt.fignum_exists(self._fig.number):
            if self._opened:  # the user closed the window
                self._fig = self._im = None
                self._disable("the window was closed")
                return
            size = (frame.shape[1] / 80, frame.shape[0] / 80)
            self._fig = plt.figure("DrillString", figsize=size)
            ax = self._fig.add_axes((0, 0, 1, 1))
            ax.axis("off")
            self._im = ax.imshow(frame, interpolation="nearest")
            self._opened = True
            plt.show(block=False)
        else:
            self._im.set_data(frame)
        self._fig.canvas.draw_idle()
        now = time.perf_counter()
        wait = 1.0 / self.fps - (now - self._t_last) if self._t_last is not None else 0.0
        plt.pause(max(wait, 1e-3))  # runs the GUI event loop (and paces to fps)
        self._t_last = time.perf_counter()

    def close(self) -> None:
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
        self._fig = None
        self._im = None

    def __getstate__(self):
        return {"fps": self.fps, "_fig": None, "_im": None, "_disabled": False,
                "_opened": False, "_t_last": None, "last_frame": None}
