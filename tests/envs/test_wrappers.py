"""Tests of the observation wrappers (MWD telemetry, sensor noise)."""

import pickle
import warnings

import numpy as np
import pytest

import gymnasium as gym

import drill_env  # noqa: F401
from drill_env.envs.wrappers import MWDTelemetry, SensorNoise

KW = dict(action_set="absorber", start="equilibrium", settle_s=0.2, kmr_pct=0.4)


def _run(env, actions, seed=0):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, *_ = env.step(a)
        out.append(obs)
    return np.array(out)


def _actions(n, dim=2, seed=0):
    return np.random.default_rng(seed).uniform(-1, 1, (n, dim)).astype(np.float32)


def test_mwd_delay_and_update_semantics():
    acts = _actions(60)
    base = _run(gym.make("DrillString-v0", **KW), acts)
    env = MWDTelemetry(gym.make("DrillString-v0", **KW), delay_s=0.5, update_s=0.2)
    assert env.delay_steps == 10 and env.update_steps == 4
    got = _run(env, acts)
    mask = env.unwrapped.downhole_mask
    assert mask.sum() == 6
    # surface, actuator and set-point entries pass through
    assert np.array_equal(got[:, ~mask], base[:, ~mask])
    for k in range(len(got)):
        if k < 10:
            expect = base[0, mask]  # nothing has arrived yet: the reset values
        else:
            expect = base[((k - 10) // 4) * 4, mask]  # latest sample that has arrived
        assert np.array_equal(got[k, mask], expect), k
    # the telemetry really lags: downhole entries differ from the live ones
    assert not np.array_equal(got[:, mask], base[:, mask])


def test_mwd_identity_and_surface_obs():
    acts = _actions(20)
    base = _run(gym.make("DrillString-v0", **KW), acts)
    ident = MWDTelemetry(gym.make("DrillString-v0", **KW), delay_s=0.0, update_s=0.05)
    assert np.array_equal(_run(ident, acts), base)
    surf_base = _run(gym.make("DrillString-v0", obs="surface", **KW), acts)
    surf = MWDTelemetry(gym.make("DrillString-v0", obs="surface", **KW))
    assert np.array_equal(_run(surf, acts), surf_base)  # no downhole entries to delay


def test_mwd_defaults_and_validation():
    env = MWDTelemetry(gym.make("DrillString-v0"))
    assert env.delay_s == pytest.approx(5.0) and env.update_s == pytest.approx(2.0)
    with pytest.raises(ValueError):
        MWDTelemetry(gym.make("DrillString-v0"), delay_s=-1.0)
    with pytest.raises(ValueError):
        MWDTelemetry(gym.make("DrillString-v0"), update_s=0.0)
    with pytest.raises(TypeError):
        MWDTelemetry(gym.make("Pendulum-v1"))


def test_mwd_reset_clears_the_queue():
    env = MWDTelemetry(gym.make("DrillString-v0", **KW), delay_s=0.3, update_s=0.1)
    a = _actions(12)
    r1 = _run(env, a, seed=1)
    r2 = _run(env, a, seed=1)
    assert np.array_equal(r1, r2)


def test_noise_reproducible_and_only_on_measured_entries():
    acts = _actions(200)
    base = _run(gym.make("DrillString-v0", **KW), acts)
    env = SensorNoise(gym.make("DrillString-v0", **KW), std=0.02, seed=3)
    n1 = _run(env, acts, seed=5)
    n2 = _run(env, acts, seed=5)
    assert np.array_equal(n1, n2)  # reset(seed) re-seeds the noise
    assert not np.array_equal(_run(env, acts, seed=6), n1)
    groups = env.unwrapped.obs_groups
    measured = np.array([g in ("surface", "downhole") for g in groups])
    assert np.array_equal(n1[:, ~measured], base[:, ~measured])
    d = (n1 - base)[:, measured].astype(np.float64)
    assert abs(d.mean()) < 0.003 and d.std() == pytest.approx(0.02, rel=0.1)
    assert n1.dtype == np.float32 and all(o in env.observation_space for o in n1)


def test_noise_per_entry_std_and_untouched_reward_info():
    base_env = gym.make("DrillString-v0", **KW)
    n = base_env.observation_space.shape[0]
    std = np.zeros(n)
    std[0] = 0.5
    env = SensorNoise(gym.make("DrillString-v0", **KW), std=std, seed=0)
    o1, i1 = env.reset(seed=0)
    o0, i0 = base_env.reset(seed=0)
    assert o1[0] != o0[0] and np.array_equal(o1[1:], o0[1:])
    assert i1 == i0
    a = np.zeros(2, np.float32)
    s1, s0 = env.step(a), base_env.step(a)
    assert s1[1:4] == s0[1:4] and s1[4] == s0[4]
    with pytest.raises(ValueError):
        SensorNoise(base_env, std=np.ones(3))
    with pytest.raises(ValueError):
        SensorNoise(base_env, std=-0.1)


def test_wrapped_env_pickles_and_passes_sb3_checker():
    env = MWDTelemetry(SensorNoise(gym.make("DrillString-v0", **KW), std=0.01, seed=0),
                       delay_s=0.2, update_s=0.1)
    env.reset(seed=0)
    for a in _actions(5):
        env.step(a)
    clone = pickle.loads(pickle.dumps(env))
    for a in _actions(8, seed=1):
        s, c = env.step(a), clone.step(a)
        assert np.array_equal(s[0], c[0]) and s[1] == c[1]
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        sb3.check_env(env)
    assert not [r for r in rec if "space" in str(r.message).lower()]


def test_wrappers_in_sync_vector_env():
    envs = gym.make_vec("DrillString-v0", num_envs=2, vectorization_mode="sync",
                        wrappers=[lambda e: MWDTelemetry(e, delay_s=0.2, update_s=0.1)], **KW)
    obs, _ = envs.reset(seed=0)
    for a in np.zeros((6, 2, 2), np.float32):
        obs, *_ = envs.step(a)
    assert obs.shape == (2, 18) and np.all(np.isfinite(obs))
