"""The strip-chart renderer (drill_env.envs.render): constant frames, commanded inputs in
the title, WOB and TOB on their own axes, headless human mode."""

import warnings

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from drill_env.envs.drill_string import DrillStringEnv  # noqa: E402
from drill_env.envs.render import HumanViewer, StripChart  # noqa: E402


@pytest.fixture(scope="module")
def env():
    e = DrillStringEnv(render_mode="rgb_array", start="equilibrium", settle_s=0.5)
    e.reset(seed=0)
    yield e
    e.close()


def test_frames_keep_shape_and_dtype_and_reuse_the_figure(env):
    first = env.render()
    assert first.dtype == np.uint8 and first.shape == (480, 640, 3)
    chart = env._chart
    fig = chart._fig
    rng = np.random.default_rng(0)
    for _ in range(8):
        env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        frame = env.render()
        assert frame.shape == first.shape and frame.dtype == np.uint8
        assert frame.flags["C_CONTIGUOUS"]
    assert chart._fig is fig  # one figure, reused
    assert chart.redraws < 9  # the background is not redrawn on every frame
    # a blitted frame equals a full redraw of the same data at the same limits
    hist = env.core.history_of(0)
    args = (hist, float(env.core.batch.WD[0]), float(env.core.batch.VD[0]), chart.last_title)
    blit = chart.draw(*args)
    n = chart.redraws
    chart._bg = None  # force the full redraw
    full = chart.draw(*args)
    assert chart.redraws == n + 1
    assert np.mean(np.any(blit != full, axis=-1)) < 1e-3


def test_wob_and_tob_are_on_different_axes():
    chart = StripChart()
    t = np.linspace(0, 5, 101)
    hist = np.c_[t, 12.5 + 0 * t, 12.6 + 0 * t, 7e-3 + 0 * t, 7e-3 + 0 * t,
                 6e4 + 1e3 * np.sin(t), 5e3 + 1e2 * np.cos(t)]
    chart.draw(hist, 12.566, 7e-3, "x")
    owner = {}
    for k, lines in enumerate(chart._lines):
        for ln, col, _ in lines:
            owner[ln.get_label()] = (k, ln.axes)
    assert owner["WOB"][1] is not owner["TOB"][1]
    ax_w, ax_t = owner["WOB"][1], owner["TOB"][1]
    assert "WOB" in ax_w.get_ylabel() and "TOB" in ax_t.get_ylabel()
    # each on its own scale: the data fill their panel
    lo, hi = ax_w.get_ylim()
    assert lo <= 59.0 and hi >= 61.0 and hi - lo < 10
    lo, hi = ax_t.get_ylim()
    assert lo <= 4.9 and hi >= 5.1 and hi - lo < 1.0


def test_title_shows_the_commanded_inputs(env):
    env.reset(seed=1)  # start setting 100 % / 100 %
    title0 = env.core.title(0)
    assert "K_mr 100 %" in title0 and "C_mr 100 %" in title0
    # the zero action commands K_mr 0.316 %, C_mr 10 % (log scales) at nominal voltages
    env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    title = env.core.title(0, label="env 0")
    assert "K_mr 0.316 %" in title and "C_mr 10 %" in title and title.startswith("env 0")
    vcd = env.core.actions.U_held[0, 0]
    assert f"V_CD {vcd:.3g} V" in title
    # the chart draws what it is given
    chart = StripChart()
    chart.draw(env.core.history_of(0), 12.566, 7e-3, title)
    assert chart.last_title == title and chart._title.get_text() == title
    # the env itself hands the commanded inputs to the chart
    env.render()
    assert "K_mr 0.316 %" in env._chart.last_title and "C_mr 10 %" in env._chart.last_title


def test_human_viewer_is_headless_safe(monkeypatch):
    import matplotlib

    monkeypatch.setattr(matplotlib, "get_backend", lambda: "agg")
    v = HumanViewer(20)
    frame = np.zeros((48, 64, 3), np.uint8)
    with pytest.warns(RuntimeWarning, match="not shown"):
        v.show(frame)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # one warning, not one per frame
        v.show(frame)
    assert v.last_frame is frame
    v.close()


def test_chart_pickles_without_its_figure(env):
    import pickle

    env.render()
    clone = pickle.loads(pickle.dumps(env._chart))
    assert clone._fig is None
    frame = clone.draw(env.core.history_of(0), 12.566, 7e-3, "t")
    assert frame.shape == (480, 640, 3)
