"""Residual policies: the base controller inside the vector env, the deployed
controller, and their agreement with the scalar env."""

import gymnasium as gym
import numpy as np
import pytest

import drill_env  # noqa: F401  (registers the ids)
from agents.controllers import registry
from agents.rl.residual import ResidualPolicy, ResidualVectorEnv, RowView, check_scale, combine
from agents.controllers.runner import run_episode
from drill_env.envs.vector import DrillStringVectorEnv

BASE = "soft_torque_absorber"
BASE_KW = {"absorber_kw": {"k_pct": 0.3, "c_pct": 25.0}}  # no per-episode grid search
RND = {"wd_rpm": (100.0, 140.0), "eps_mpa": (40.0, 60.0)}


def test_combine_and_scale():
    a = combine(np.array([0.5, -0.9, 0.0]), np.array([1.0, -3.0, 0.2]), 0.25)
    np.testing.assert_allclose(a, [0.75, -1.0, 0.05], rtol=1e-6)
    assert a.dtype == np.float32
    for bad in (0.0, -1.0, 2.5, float("nan"), "x"):
        with pytest.raises(ValueError, match="residual scale"):
            check_scale(bad)


def test_row_view_is_the_scalar_env_for_a_controller():
    venv = DrillStringVectorEnv(num_envs=3, episode_s=2.0, randomize=RND)
    venv.reset(seed=3)
    env = gym.make("DrillString-v0", episode_s=2.0, randomize=RND)
    env.reset(seed=4)  # row 1 of the vector env
    view = RowView(venv, 1)
    assert view.unwrapped is view and view.scenario.key() == env.unwrapped.scenario.key()
    assert (view.action_set, view.obs_set, view.control_dt, view.episode_s) == \
        ("full", "full", 0.05, 2.0)
    kw = dict(v_cd=500.0, k_mr=1e7)
    np.testing.assert_array_equal(view.physical_to_action(**kw),
                                  env.unwrapped.physical_to_action(**kw))
    a = np.array([0.1, -0.2, 0.3, -0.4], np.float32)
    assert view.action_to_physical(a) == env.unwrapped.action_to_physical(a)


@pytest.mark.parametrize("obs", ["full", "surface"])
def test_zero_residual_is_the_base_controller_in_scalar_envs(obs):
    """Rows of the residual vector env with a zero residual reproduce the base
    controller run by :func:`run_episode` in scalar envs, reward for reward, across
    the randomised scenarios and an autoreset."""
    n, steps = 3, 50
    venv = ResidualVectorEnv(DrillStringVectorEnv(num_envs=n, episode_s=2.0, obs=obs,
                                                  randomize=RND), BASE, BASE_KW, scale=0.5)
    venv.reset(seed=11)
    R = []
    for _ in range(steps):
        _, r, term, trunc, _ = venv.step(np.zeros((n, 4), np.float32))
        assert not term.any()
        R.append(r)
    R = np.array(R)  # 40 steps per episode, then an autoreset step and 9 more
    for i in range(n):
        env = gym.make("DrillString-v0", episode_s=2.0, obs=obs, randomize=RND)
        env.reset(seed=11 + i)
        res = run_episode(env, registry.make(BASE, env, **BASE_KW), seed=11 + i)
        assert res.steps == 40
        np.testing.assert_allclose(R[:40, i].sum(), res.ret, rtol=1e-12)
        assert R[40, i] == 0.0  # the autoreset step
    # the new episodes run the base too (a fresh controller for the new scenario)
    assert np.all(R[41:] < 0.0)


def test_mpc_lqg_runs_as_a_residual_base():
    """The MPC (it reads the actuator rate limits) runs as a base inside the vector env:
    a row's zero-residual episode is the scalar env's mpc_lqg episode, reward for reward,
    under the field preset (its rate limits and noise)."""
    kw = dict(episode_s=1.0, sensing="field", randomize=RND)
    venv = ResidualVectorEnv(DrillStringVectorEnv(num_envs=2, **kw), "mpc_lqg", scale=0.3)
    venv.reset(seed=5)
    np.testing.assert_array_equal(venv.views[1].actuator_rate,
                                  venv.env.core.actions.rate)
    R = np.array([venv.step(np.zeros((2, 4), np.float32))[1] for _ in range(20)])
    env = gym.make("DrillString-v0", **kw)
    env.reset(seed=6)
    assert np.all(np.isfinite(env.unwrapped.actuator_rate[:2]))
    res = run_episode(env, registry.make("mpc_lqg", env), seed=6)
    assert res.steps == 20
    np.testing.assert_allclose(R[:, 1].sum(), res.ret, rtol=1e-12)


def test_residual_moves_the_action_and_rejects_nan():
    venv = ResidualVectorEnv(DrillStringVectorEnv(num_envs=2, episode_s=1.0), BASE, BASE_KW,
                             scale=0.25)
    venv.reset(seed=0)
    venv.step(np.zeros((2, 4), np.float32))
    base = venv.base_actions.copy()
    res = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0]], np.float32)
    venv.step(res)
    U = venv.env.core.actions.z_held
    np.testing.assert_allclose(U[1, 2] - U[0, 2], -0.25, atol=1e-6)
    assert np.all(np.abs(venv.base_actions - base) < 0.5)
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.full((2, 4), np.nan, np.float32))
    with pytest.raises(KeyError, match="unknown controller"):
        ResidualVectorEnv(DrillStringVectorEnv(num_envs=1), "nope")


def test_residual_policy_runs_a_saved_model(tmp_path):
    """Train a few hundred steps of PPO on residuals, save it, load it as a
    :class:`ResidualPolicy` and check its actions are the base's plus the scaled
    deterministic policy output."""
    from stable_baselines3 import PPO

    from agents.rl.sb3 import DrillVecEnv, ObsNormalizer

    vec = DrillVecEnv(venv=ResidualVectorEnv(DrillStringVectorEnv(num_envs=2, episode_s=1.0),
                                             BASE, BASE_KW, scale=0.25))
    model = PPO("MlpPolicy", vec, n_steps=64, batch_size=64, n_epochs=1, seed=0,
                device="cpu")
    model.learn(128)
    path = tmp_path / "res.zip"
    model.save(str(path))
    env = gym.make("DrillString-v0", episode_s=1.0)
    obs, info = env.reset(seed=0)
    pol = ResidualPolicy.from_env(env, path=path, vecnormalize=False, base=BASE,
                                  base_kw=BASE_KW, scale=0.25)
    base = registry.make(BASE, env, **BASE_KW)
    pol.reset(seed=0)
    base.reset(seed=0)
    a = pol.act(obs, info)
    z = ObsNormalizer.identity()(obs)
    r, _ = model.predict(z, deterministic=True)
    np.testing.assert_allclose(a, combine(base.act(obs, info), r, 0.25), atol=1e-7)
    assert pol.kind == "rl" and pol.name == "res"
    res = run_episode(env, pol, seed=0)
    assert res.steps == 20 and np.isfinite(res.metrics["si_bha"])
