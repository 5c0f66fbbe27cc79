"""The start library (``randomize_points``): training scenarios drawn from M fixed,
seeded points of the randomize box, so their steady starts repeat and come from the
cache, and the prefill that computes them on all cores before training."""

import math

import numpy as np
import pytest

import drill_env  # noqa: F401
from drill_env.sim import simulator
from drill_env.task.rig import POINTS_SEED
from drill_env.envs.drill_string import DrillStringEnv, make_core
from drill_env.sim.options import OptionError
from drill_env.envs.vector import DrillStringVectorEnv

BOX = {"wd_rpm": (80.0, 170.0), "vd_mm_s": (4.0, 10.0), "eps_mpa": (30.0, 90.0, "log")}


def _core(**kw):
    return make_core(1, None, dict(kw), "test")


def test_continuous_draws_are_unchanged():
    """Without a library a reset draws the box from the env's rng in sorted-name
    order, exactly as before the library existed."""
    core = _core(randomize=BOX)
    ep = core.resolve(None, np.random.default_rng(7))
    rng = np.random.default_rng(7)
    eps = math.exp(rng.uniform(math.log(30.0), math.log(90.0)))
    vd = rng.uniform(4.0, 10.0)
    wd = rng.uniform(80.0, 170.0)
    assert (ep.values["eps_mpa"], ep.values["vd_mm_s"], ep.values["wd_rpm"]) == (eps, vd, wd)
    assert ep.point is None


def test_points_are_seeded_and_independent_of_the_library_size():
    small, big = _core(randomize=BOX, randomize_points=5), _core(randomize=BOX,
                                                                  randomize_points=500)
    rnd = small.default_randomize
    for j in range(5):
        a = small.point_values(j, rnd)
        assert a == big.point_values(j, rnd)
        rng = np.random.default_rng([POINTS_SEED, j])
        assert a["eps_mpa"] == math.exp(rng.uniform(math.log(30.0), math.log(90.0)))
    # every reset is one of the M points, the point recorded with the episode
    rng = np.random.default_rng(3)
    seen = set()
    for _ in range(40):
        ep = small.resolve(None, rng)
        assert ep.values == dict(small.defaults, **small.point_values(ep.point, rnd))
        seen.add(ep.point)
    assert seen == set(range(5))
    # explicit options still win over the drawn point
    ep = small.resolve({"wd_rpm": 100.0}, rng)
    assert ep.values["wd_rpm"] == 100.0 and ep.point is not None


def test_library_covers_the_box():
    """The library's points are a sample of the box's distribution: each marginal
    passes a Kolmogorov-Smirnov test against its uniform (log-uniform) law at 1 %."""
    m = 400
    core = _core(randomize=BOX, randomize_points=m)
    pts = [core.point_values(j, core.default_randomize) for j in range(m)]
    crit = 1.63 / math.sqrt(m)  # KS critical value, alpha = 0.01
    for k, (lo, hi, *kind) in BOX.items():
        x = np.sort([p[k] for p in pts])
        if kind == ["log"]:
            u = (np.log(x) - math.log(lo)) / (math.log(hi) - math.log(lo))
        else:
            u = (x - lo) / (hi - lo)
        i = np.arange(1, m + 1)
        d = max(np.max(i / m - u), np.max(u - (i - 1) / m))
        assert d < crit, (k, d)
    assert len(core.library_scenarios()) == m


@pytest.mark.parametrize("bad", [0, -1, 1.5, "8", True, math.nan, 2_000_000])
def test_bad_randomize_points_is_refused(bad):
    with pytest.raises(OptionError, match="randomize_points"):
        DrillStringEnv(randomize=BOX, randomize_points=bad)


def test_env_starts_from_the_points_steady_start():
    """A reset of a library env is the steady start of its point's scenario (nothing
    else changes), and the vector env's rows draw points as the scalar env does."""
    box = {"wd_rpm": (118.0, 122.0)}
    env = DrillStringEnv(randomize=box, randomize_points=3)
    env.reset(seed=11)
    ep = env.core.episodes[0]
    want = simulator.steady_start(ep.scenario)
    np.testing.assert_array_equal(env.core.batch.Y[0], want.y)
    assert simulator._steady_cached(ep.scenario, env.core.batch.n_cells)
    venv = DrillStringVectorEnv(num_envs=4, randomize=box, randomize_points=3)
    venv.reset(seed=11)
    assert {e.point for e in venv.core.episodes} <= {0, 1, 2}
    assert all(e.values["wd_rpm"] == env.core.point_values(e.point, venv.core.default_randomize)[
        "wd_rpm"] for e in venv.core.episodes)


def test_prefill_computes_what_is_missing_once(tmp_path, monkeypatch):
    """The prefill computes the library's starts in worker processes, stores them for
    every later reset, and computes nothing the second time."""
    from agents.rl.training import prefill_start_library

    monkeypatch.setenv("DRILL_ENV_CACHE", str(tmp_path))
    kw = dict(randomize={"wd_rpm": (119.0, 121.0)}, randomize_points=2)
    assert prefill_start_library(kw, workers=2) == 2
    assert prefill_start_library(kw, workers=2) == 0
    for sc in _core(**kw).library_scenarios():
        assert simulator._steady_cached(sc, _core(**kw).batch.n_cells)
    assert prefill_start_library(dict(kw, start="equilibrium")) == 0
    assert prefill_start_library({"randomize": {"wd_rpm": (119.0, 121.0)}}) == 0


def test_train_option_sets_the_library():
    from agents.rl.training import resolve_config

    cfg = resolve_config({"env_kwargs": {"randomize": BOX}}, randomize_points=64)
    assert cfg["env_kwargs"]["randomize_points"] == 64
    assert "randomize_points" not in resolve_config({"env_kwargs": {}})["env_kwargs"]
