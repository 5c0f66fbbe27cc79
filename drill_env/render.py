"""Strip-chart rendering of the recent history of a rig (headless-safe).

:class:`StripChart` draws with a private :class:`matplotlib.figure.Figure` on a
``FigureCanvasAgg`` (no pyplot state, works without a display) and returns an RGB
``uint8`` array; :class:`HumanViewer` shows those frames in a pyplot window.
"""

from __future__ import annotations

import math

import numpy as np

RPM = math.pi / 30.0


class StripChart:
    """Three stacked panels over the recent history of one rig:

    1. bit speed ``w`` and table speed ``w_rt`` [rpm], with the set-point;
    2. BHA and bit axial velocities ``v_a``, ``v_bit`` [mm/s], with the set-point;
    3. WOB [kN] and TOB [kN m] (second axis).

    Parameters
    ----------
    width, height : int
        Frame size in pixels.
    """

    def __init__(self, width: int = 640, height: int = 480, dpi: int = 80):
        self.width, self.height, self.dpi = int(width), int(height), int(dpi)
        self._fig = None

    def _build(self):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(self.width / self.dpi, self.height / self.dpi), dpi=self.dpi)
        FigureCanvasAgg(fig)
        axs = fig.subplots(3, 1, sharex=True)
        self._fig, self._axs = fig, axs
        self._twin = axs[2].twinx()
        fig.subplots_adjust(left=0.11, right=0.89, top=0.94, bottom=0.09, hspace=0.12)

    def draw(self, hist: np.ndarray, wd: float, vd: float, title: str = "") -> np.ndarray:
        """Render ``hist`` (rows of t, w, w_rt, v_bit, v_a, WOB, TOB in SI) at set-points
        ``wd`` [rad/s], ``vd`` [m/s]; returns an ``(height, width, 3)`` uint8 array."""
        if self._fig is None:
            self._build()
        fig, axs, twin = self._fig, self._axs, self._twin
        for ax in (*axs, twin):
            ax.cla()
        hist = np.asarray(hist, dtype=float).reshape(-1, 7)
        t = hist[:, 0]
        axs[0].plot(t, hist[:, 1] / RPM, color="C0", lw=1.2, label="bit")
        axs[0].plot(t, hist[:, 2] / RPM, color="C1", lw=1.0, label="table")
        axs[0].axhline(wd / RPM, color="0.5", lw=0.8, ls="--")
        axs[0].set_ylabel("speed [rpm]")
        axs[0].legend(loc="upper left", fontsize=8, ncol=2)
        axs[1].plot(t, hist[:, 4] * 1e3, color="C2", lw=1.2, label="BHA")
        axs[1].plot(t, hist[:, 3] * 1e3, color="C3", lw=0.8, alpha=0.8, label="bit")
        axs[1].axhline(vd * 1e3, color="0.5", lw=0.8, ls="--")
        axs[1].set_ylabel("axial [mm/s]")
        axs[1].legend(loc="upper left", fontsize=8, ncol=2)
        axs[2].plot(t, hist[:, 5] / 1e3, color="C0", lw=1.2, label="WOB")
        axs[2].set_ylabel("WOB [kN]", color="C0")
        twin.plot(t, hist[:, 6] / 1e3, color="C3", lw=1.0, alpha=0.8, label="TOB")
        twin.yaxis.tick_right()
        twin.yaxis.set_label_position("right")
        twin.set_ylabel("TOB [kN m]", color="C3")
        axs[2].set_xlabel("t [s]")
        if t.size > 1 and t[-1] > t[0]:
            axs[2].set_xlim(t[0], t[-1])
        for ax in axs:
            ax.grid(True, lw=0.3)
        fig.suptitle(title, fontsize=10)
        canvas = fig.canvas
        canvas.draw()
        frame = np.asarray(canvas.buffer_rgba())[..., :3]
        return np.ascontiguousarray(frame, dtype=np.uint8)

    def close(self) -> None:
        self._fig = None

    def __getstate__(self):
        state = self.__dict__.copy()
        for k in ("_fig", "_axs", "_twin"):
            state.pop(k, None)
        state["_fig"] = None
        return state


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
    """Shows frames in a pyplot window (``render_mode="human"``).

    With a non-interactive matplotlib backend (no display, e.g. ``Agg``) nothing is
    shown and no warning is raised: the frames are only kept in ``last_frame``.
    """

    def __init__(self, fps: float = 20.0):
        self.fps = float(fps)
        self._fig = None
        self._im = None
        self.last_frame = None

    def show(self, frame: np.ndarray) -> None:
        self.last_frame = frame
        if not _interactive_backend():
            return
        import matplotlib.pyplot as plt

        if self._fig is None or not plt.fignum_exists(self._fig.number):
            size = (frame.shape[1] / 80, frame.shape[0] / 80)
            self._fig = plt.figure("DrillString", figsize=size)
            ax = self._fig.add_axes((0, 0, 1, 1))
            ax.axis("off")
            self._im = ax.imshow(frame)
            plt.show(block=False)
        else:
            self._im.set_data(frame)
        self._fig.canvas.draw_idle()
        plt.pause(1.0 / self.fps)

    def close(self) -> None:
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
        self._fig = None
        self._im = None

    def __getstate__(self):
        return {"fps": self.fps, "_fig": None, "_im": None, "last_frame": None}
