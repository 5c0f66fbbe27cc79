"""The ``-v1`` ids: seeded starts (the benchmark protocol's), episode length in the spec,
ids any client finds.

* ``reset(seed=0)`` and ``reset(seed=1)`` start differently on every ``-v1`` id, and each
  seed's start (and the steps after it) is the same bit for bit on a fresh env and in the
  native vector env;
* the draws are the protocol's: whole micrometres in [0, 1 mm], whole milliseconds in
  [0, 5 s], spread over the range; pinned by options, start ``k`` of the benchmark
  (:func:`agents.bench.protocol.perturbed_start`) is the env's start with those options,
  and zero pins the paper's deterministic start (``-v0``'s);
* ``spec.max_episode_steps`` is the episode the env runs, for the default and a
  shorter ``episode_s`` / ``episode_steps``, scalar and vector;
* Gymnasium's and SB3's checkers pass, SB3's ``evaluate_policy`` sees a spread;
* ``gym.make("drill_env:DrillString-v1")`` works in a fresh process without an import.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import drill_env  # noqa: F401  (registers the ids)
from drill_env.envs.registration import ENV_IDS_V1, SEEDED_START

from subproc_util import script_env  # tests/subproc_util.py

ROOT = Path(__file__).resolve().parents[2]
MAIN_V1 = tuple(ENV_IDS_V1)
VARIANT_V1 = tuple(k for k in ("DrillString-RGD-v1", "DrillString-Besselink-v1",
                               "DrillString-Liu8DOF-v1") if k in gym.registry)
ALL_V1 = MAIN_V1 + VARIANT_V1


def _rollout(env, seed, n=5, options=None):
    obs, info = env.reset(seed=seed, options=options)
    out = [obs.copy()]
    rng = np.random.default_rng(7)
    for _ in range(n):
        obs, r, te, tr, info = env.step(rng.uniform(-1, 1, env.action_space.shape)
                                        .astype(np.float32))
        out.append(np.append(obs, r))
    return np.concatenate(out)


@pytest.mark.parametrize("env_id", ALL_V1)
def test_seeds_give_different_reproducible_starts(env_id):
    env = gym.make(env_id)
    a0 = env.reset(seed=0)[0]
    a1 = env.reset(seed=1)[0]
    assert not np.array_equal(a0, a1)
    r0 = _rollout(env, 0)
    assert np.array_equal(r0[:a0.size], a0)
    assert np.array_equal(_rollout(gym.make(env_id), 0), r0)  # a fresh env, bit for bit


@pytest.mark.parametrize("env_id", ["DrillString-v1", "DrillString-Surface-v1"])
def test_vector_env_rows_equal_scalar_envs(env_id):
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=10)
    rng = np.random.default_rng(7)
    acts = [rng.uniform(-1, 1, envs.action_space.shape).astype(np.float32)
            for _ in range(4)]
    vec = [obs]
    for a in acts:
        vec.append(envs.step(a)[0])
    for i in range(2):
        env = gym.make(env_id)
        rows = [env.reset(seed=10 + i)[0]]
        for a in acts:
            rows.append(env.step(a[i])[0])
        assert np.array_equal(np.array(rows), np.array(vec)[:, i])
    assert not np.array_equal(vec[0][0], vec[0][1])


def test_draws_are_the_protocols_distribution():
    """Whole micrometres in [0, 1000], whole milliseconds in [0, 5000], spread over the
    range (resolve only: no simulation)."""
    core = gym.make("DrillString-v1").unwrapped.core
    rng = np.random.default_rng(0)
    eps = [core.resolve(None, rng) for _ in range(400)]
    gap_um = np.array([e.start_gap_m for e in eps]) * 1e6
    extra_ms = np.array([e.start_extra_s for e in eps]) * 1e3
    assert np.allclose(gap_um, np.round(gap_um), atol=1e-6)
    assert np.allclose(extra_ms, np.round(extra_ms), atol=1e-6)
    assert gap_um.min() >= 0 and gap_um.max() <= 1000
    assert extra_ms.min() >= 0 and extra_ms.max() <= 5000
    # uniform: each quarter of the range holds about a quarter of 400 draws
    for x, hi in ((gap_um, 1000), (extra_ms, 5000)):
        counts = np.histogram(x, bins=4, range=(0, hi))[0]
        assert counts.min() > 60, counts
    # -v0 draws nothing
    v0 = gym.make("DrillString-v0").unwrapped.core.resolve(None, np.random.default_rng(0))
    assert v0.start_gap_m == 0.0 and v0.start_extra_s == 0.0


def test_options_pin_the_paper_start_and_benchmark_starts():
    """``start_gap_mm = start_extra_s = 0`` is -v0's (the paper's) start; the options of
    benchmark start k give the start the benchmark builds for it."""
    from agents.bench.protocol import perturbed_start, start_extra_s, start_gap_m
    from agents.controllers.runner import _reset_from

    v1, v0 = gym.make("DrillString-v1"), gym.make("DrillString-v0")
    paper = {"start_gap_mm": 0, "start_extra_s": 0}
    assert np.array_equal(_rollout(v1, 3, options=paper), _rollout(v0, 3))
    for k in (0, 1):
        gap, extra = start_gap_m(k), start_extra_s(k)
        obs, _ = v1.reset(seed=99, options={"start_gap_mm": 1e3 * gap, "start_extra_s": extra})
        ep = v1.unwrapped.core.episodes[0]
        assert (ep.start_gap_m, ep.start_extra_s) == (gap, extra)
        bench, _ = _reset_from(v0, perturbed_start(extra, gap), k, None)
        assert np.array_equal(obs, bench)
        assert np.array_equal(v1.unwrapped.core.batch.Y, v0.unwrapped.core.batch.Y)


def test_seeded_start_options_are_checked():
    from drill_env.sim.params import OptionError

    env = gym.make("DrillString-v1")
    for opts in ({"start_gap_mm": -1}, {"start_gap_mm": 101}, {"start_extra_s": 61},
                 {"start_extra_s": float("nan")}, {"start_gap_mm": "1"}):
        with pytest.raises(ValueError, match=list(opts)[0]):
            env.reset(seed=0, options=opts)
    with pytest.raises(OptionError, match="start_gap_mm needs start='steady'"):
        env.reset(seed=0, options={"start": "equilibrium", "start_gap_mm": 0.5})
    with pytest.raises(ValueError, match="start_extra_s_max"):
        gym.make("DrillString-v1", start_extra_s_max=100)


def test_start_library_holds_the_gaps():
    """With ``randomize_points`` the rock gap is the library point's (its own stream),
    so the library's scenarios are exactly the steady starts resets load."""
    env = gym.make("DrillString-v1", randomize_points=4,
                   randomize={"wd_rpm": (100.0, 140.0)})
    core = env.unwrapped.core
    lib = core.library_scenarios()
    base = core._scenario(core.defaults).rock_gap
    rng = np.random.default_rng(1)
    seen = set()
    for _ in range(12):
        ep = core.resolve(None, rng)
        sc = lib[ep.point]
        assert sc.rock_gap - base == pytest.approx(ep.start_gap_m, abs=1e-15)
        assert sc.wd == ep.scenario.wd
        seen.add(ep.point)
    assert len(seen) > 1 and len({s.rock_gap for s in lib}) == 4


@pytest.mark.parametrize("env_id", MAIN_V1)
def test_spec_max_episode_steps_is_the_episode(env_id):
    assert gym.spec(env_id).max_episode_steps is None  # the env truncates by itself
    assert gym.make(env_id).spec.max_episode_steps == 1200
    env = gym.make(env_id, episode_s=1.0)
    assert env.spec.max_episode_steps == 20
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, np.float32)
    for t in range(1, 21):
        _, _, term, trunc, _ = env.step(a)
        assert not term and trunc == (t == 20)
    venv = gym.make_vec(env_id, num_envs=2, episode_s=1.0)
    assert venv.spec.max_episode_steps == 20
    shorter = gym.make(env_id, episode_s=1.0, max_episode_steps=5)
    assert shorter.spec.max_episode_steps == 5
    # -v0 as released: the registered TimeLimit
    assert gym.spec(env_id.replace("-v1", "-v0")).max_episode_steps == 1200


@pytest.mark.parametrize("env_id", VARIANT_V1)
def test_variant_spec_max_episode_steps(env_id):
    assert gym.make(env_id).spec.max_episode_steps == 600
    env = gym.make(env_id, episode_steps=7)
    assert env.spec.max_episode_steps == 7
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, np.float32)
    assert [env.step(a)[3] for _ in range(7)] == [False] * 6 + [True]


@pytest.mark.parametrize("env_id", ALL_V1)
def test_checkers_pass(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common import env_checker as sb3_checker

    env = gym.make(env_id)
    check_env(env.unwrapped)
    sb3_checker.check_env(env, warn=True)


def test_evaluate_policy_has_a_spread():
    """SB3's ``evaluate_policy`` over 5 episodes of a fixed action: the seeded starts
    give 5 different returns (-v0: one start, std 0)."""
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv

    class Hold:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((obs.shape[0], 4), np.float32), None

    stds = {}
    for env_id in ("DrillString-v1", "DrillString-v0"):
        venv = DummyVecEnv([lambda: gym.make(env_id, episode_s=2.0,
                                             max_episode_steps=40)])
        venv.seed(0)
        rets, _ = evaluate_policy(Hold(), venv, n_eval_episodes=5, return_episode_rewards=True)
        stds[env_id] = float(np.std(rets))
        assert len(set(rets)) == (5 if env_id.endswith("v1") else 1), rets
    assert stds["DrillString-v1"] > 0 and stds["DrillString-v0"] == 0.0


def test_make_without_import_in_a_fresh_process():
    code = ("import sys, gymnasium as gym\n"
            "assert 'drill_env' not in sys.modules\n"
            "env = gym.make('drill_env:DrillString-v1')\n"
            "obs, info = env.reset(seed=0)\n"
            "print(env.spec.id, env.spec.max_episode_steps, obs.shape, "
            "'drill_env' in sys.modules)\n")
    env = script_env()
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=600, cwd=ROOT / "tests")
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.split() == ["DrillString-v1", "1200", "(18,)", "True"]


def test_seeded_start_constants():
    assert SEEDED_START == {"start_gap_mm_max": 1.0, "start_extra_s_max": 5.0}
    from agents.bench.protocol import START_EXTRA_S, START_GAP_M

    # the benchmark protocol's ranges
    assert SEEDED_START["start_gap_mm_max"] == 1e3 * START_GAP_M
    assert SEEDED_START["start_extra_s_max"] == START_EXTRA_S


def test_controller_before_reset_says_how():
    """A controller is designed for the episode's scenario: ``from_env`` on an env not
    reset yet builds it (resetting the env); its constructor says what to call, in one
    line."""
    from agents.controllers.pid import PIDController
    from agents.controllers.softtorque import SoftTorque

    for cls in (PIDController, SoftTorque):
        env = gym.make("DrillString-v1")
        with pytest.raises(RuntimeError, match=rf"call env\.reset\(seed=\.\.\.\) before "
                                               rf"{cls.__name__}\(env\), or build it with "
                                               rf"{cls.__name__}\.from_env\(env\)") as exc:
            cls(env)
        assert "\n" not in str(exc.value)
        ctrl = cls.from_env(env)
        obs, info = env.reset(seed=3)
        assert ctrl.act(obs, info).shape == env.action_space.shape
