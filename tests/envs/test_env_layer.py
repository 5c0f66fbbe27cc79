"""The one environment layer over every model (issue 15): every registered id has a
native vector env equal to N scalar envs bit for bit, passes both checkers, renders,
has a flat ``info``; the episodes are those recorded before the redesign; the
``action_zero="start"`` mapping holds the episode-start inputs."""

import json

import numpy as np
import pytest

import gymnasium as gym
from gymnasium.vector import AutoresetMode

import drill_env  # noqa: F401  (registers the ids)
import env_hashes
from drill_env.envs.drill_string import DrillStringEnv
from drill_env.models import ENV_IDS as MODEL_IDS
from drill_env.envs.registration import ENV_IDS

ALL_IDS = list(ENV_IDS) + list(MODEL_IDS)
SHORT = {"DrillString-v0": {"episode_s": 1.0}}


def _kwargs(env_id):
    # short episodes so that autoresets happen within the test
    return {"episode_steps": 12} if env_id in MODEL_IDS else {"episode_s": 0.6}


def test_episodes_unchanged_by_the_redesign():
    """Hashes of every id's episodes (scalar, vector with autoreset, lag, randomised
    equilibrium starts, variants' developed start), recorded at 7682950 before the
    redesign (tests/env_hashes.py) and unchanged through it; re-recorded once, when the
    per-step paths moved from the C library's elementary functions to
    :mod:`drill_env._support.fixedmath` (every trajectory changed in the last bits, on purpose:
    the same bits on every machine since)."""
    want = json.loads(env_hashes.HASH_FILE.read_text())
    got = env_hashes.compute()
    assert got == want


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_every_id_has_a_native_vector_env_equal_to_scalar_envs(env_id):
    n, steps = 3, 30
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        **_kwargs(env_id))
    assert type(envs).__name__ == "DrillStringVectorEnv"
    assert envs.autoreset_mode == AutoresetMode.NEXT_STEP
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    rng = np.random.default_rng(7)
    acts = rng.uniform(-1, 1, (steps,) + envs.action_space.shape).astype(np.float32)
    vo, vinfo = envs.reset(seed=40)
    assert not any(isinstance(v, dict) for v in vinfo.values())  # flat info
    vec = [vo.copy()]
    done_seen = False
    for a in acts:
        o, r, te, tr, info = envs.step(a)
        assert not any(isinstance(v, dict) for v in info.values())
        vec.append((o.copy(), r.copy(), te.copy(), tr.copy(), info["si_bit"].copy()))
        done_seen |= bool(np.any(te | tr))
    assert done_seen  # the autoreset path ran
    # the same rows as scalar envs, with Gymnasium's next-step autoreset by hand
    for i in range(n):
        env = gym.make(env_id, **_kwargs(env_id)).unwrapped
        o, info = env.reset(seed=40 + i)
        np.testing.assert_array_equal(o, vec[0][i])
        pending = False
        for k, a in enumerate(acts):
            vo, vr, vte, vtr, vsi = vec[k + 1]
            if pending:
                o, info = env.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, info = env.step(a[i])
            pending = te or tr
            np.testing.assert_array_equal(o, vo[i])
            assert (r, te, tr) == (vr[i], vte[i], vtr[i])
            assert info["si_bit"] == vsi[i]


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_every_id_passes_both_checkers_and_renders(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common import env_checker as sb3_checker

    env = gym.make(env_id, render_mode="rgb_array", **_kwargs(env_id))
    check_env(env.unwrapped, skip_render_check=True)
    sb3_checker.check_env(env, warn=True)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0  # something is drawn
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point",
                        render_mode="rgb_array", **_kwargs(env_id))
    envs.reset(seed=0)
    frames = envs.render()
    assert len(frames) == 2 and frames[0].shape == frame.shape


def test_unknown_argument_and_model_are_named():
    with pytest.raises(TypeError, match="wd_rpm"):
        DrillStringEnv(model="rgd", wd_rpm=100.0)
    with pytest.raises(TypeError, match="episode_steps"):
        DrillStringEnv(episode_steps=10)
    with pytest.raises(ValueError, match="unknown model 'nope'"):
        DrillStringEnv(model="nope")
    with pytest.raises(TypeError, match="episode_steps"):
        gym.make_vec("DrillString-v0", num_envs=2, vectorization_mode="vector_entry_point",
                     episode_steps=3)


# -- action_zero ----------------------------------------------------------------------
def test_action_zero_start_holds_the_start_setting():
    env = DrillStringEnv(action_zero="start", kmr_pct=0.4, cmr_pct=50.0, episode_s=1.0)
    env.reset(seed=0)
    sc = env.scenario
    _, _, _, _, info = env.step(np.zeros(4, np.float32))
    assert info["input_v_cd"] == pytest.approx(sc.v_cd, rel=1e-12)
    assert info["input_v_c"] == pytest.approx(sc.v_c, rel=1e-12)
    assert info["input_k_mr"] == pytest.approx(0.004 * 7.54e9, rel=1e-12)
    assert info["input_c_mr"] == pytest.approx(0.5 * 5.13e4, rel=1e-12)
    # the ends of every range are still reached
    hi = env.action_to_physical(np.ones(4))
    lo = env.action_to_physical(-np.ones(4))
    assert hi["k_mr"] == pytest.approx(7.54e9) and lo["k_mr"] == pytest.approx(7.54e4)
    assert hi["c_mr"] == pytest.approx(5.13e4) and lo["c_mr"] == pytest.approx(5.13e2)
    assert hi["v_cd"] == pytest.approx(1.5 * sc.v_cd) and lo["v_cd"] == 0.0
    # the inverse: physical_to_action of the start setting is 0; round trips
    np.testing.assert_allclose(env.physical_to_action(), 0.0, atol=1e-12)
    a = env.physical_to_action(k_mr=0.01 * 7.54e9, c_mr=0.2 * 5.13e4)  # float32
    back = env.action_to_physical(a)
    assert back["k_mr"] == pytest.approx(0.01 * 7.54e9, rel=1e-6)
    assert back["c_mr"] == pytest.approx(0.2 * 5.13e4, rel=1e-6)


def test_action_zero_maps_are_the_same_inputs():
    """The same physical command through either map gives the same episode (to the
    float32 rounding of the actions)."""
    runs = []
    for zero in ("absolute", "start"):
        env = DrillStringEnv(action_zero=zero, kmr_pct=1.0, cmr_pct=30.0, episode_s=1.0)
        env.reset(seed=2)
        out = []
        for k in range(10):
            kmr = 7.54e9 * 10.0 ** (-2.0 - 0.1 * k)
            a = env.physical_to_action(k_mr=kmr, c_mr=5.13e4 * 0.3)
            o, r, *_ , info = env.step(a)
            out.append((info["input_k_mr"], info["w"], r))
        runs.append(np.array(out))
    np.testing.assert_allclose(runs[0][:, 0], runs[1][:, 0], rtol=1e-6)
    np.testing.assert_allclose(runs[0][:, 1:], runs[1][:, 1:], rtol=1e-4, atol=1e-6)


def test_action_zero_is_checked():
    with pytest.raises(ValueError, match="action_zero"):
        DrillStringEnv(action_zero="middle")


def test_autoreset_disabled_resets_only_through_the_mask():
    """AutoresetMode.DISABLED (TorchRL): no row resets by itself; reset_mask resets the
    ended ones, equal to a scalar env's reset with the same RNG stream."""
    envs = gym.make_vec("DrillString-RGD-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        episode_steps=3, autoreset_mode=AutoresetMode.DISABLED)
    assert envs.autoreset_mode == AutoresetMode.DISABLED == envs.metadata["autoreset_mode"]
    envs.reset(seed=1)
    a = np.zeros((2,) + envs.single_action_space.shape, np.float32)
    for _ in range(3):
        o, r, te, tr, info = envs.step(a)
    assert tr.all()
    o2, r2, te2, tr2, info2 = envs.step(a)  # no autoreset: the rows keep going
    assert tr2.all() and info2["t"][0] > info["t"][0] and (r2 != 0).all()
    o3, info3 = envs.reset(options={"reset_mask": np.array([True, False])})
    assert info3["t"][0] == 0.0 and list(info3["_t"]) == [True, False]
    np.testing.assert_array_equal(o3[1], o2[1])  # the other row untouched
    env = gym.make("DrillString-RGD-v0", episode_steps=3).unwrapped
    env.reset(seed=1)
    for _ in range(4):
        env.step(a[0])
    np.testing.assert_array_equal(env.reset()[0], o3[0])
    with pytest.raises(ValueError, match="autoreset_mode"):
        gym.make_vec("DrillString-v0", num_envs=2, vectorization_mode="vector_entry_point",
                     autoreset_mode="same-step")
