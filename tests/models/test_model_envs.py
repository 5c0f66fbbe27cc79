"""The variant models in the one environment layer (DrillStringEnv(model=...)): registration,
both environment checkers, determinism, action mapping, reward, episode end."""

import numpy as np
import pytest

import gymnasium as gym
import drill_env  # noqa: F401  (registers the ids)
from drill_env.models import ENV_IDS
from drill_env.envs.drill_string import DrillStringEnv
from drill_env.models.task import DEFAULT_EPISODE_STEPS

IDS = ["DrillString-RGD-v0", "DrillString-Besselink-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_registered_and_passes_both_checkers(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common import env_checker as sb3_checker

    assert env_id in gym.registry and ENV_IDS[env_id] in ("rgd", "besselink")
    assert gym.spec(env_id).max_episode_steps == DEFAULT_EPISODE_STEPS
    env = gym.make(env_id)
    check_env(env.unwrapped)
    sb3_checker.check_env(env, warn=True)
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space and obs.dtype == np.float32
    assert len(env.unwrapped.obs_names) == obs.shape[0]


@pytest.mark.parametrize("env_id", IDS)
def test_deterministic_bit_for_bit(env_id):
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1.2, 1.2, (25, 2)).astype(np.float32)
    runs = []
    for _ in range(2):
        env = gym.make(env_id)
        out = [env.reset(seed=11)[0]]
        for a in actions:
            o, r, te, tr, info = env.step(a)
            out += [o, np.array([r, te, tr, info["si_bha"]])]
        runs.append(out)
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)
    env = gym.make(env_id)
    o1, _ = env.reset(seed=5)
    o2, _ = env.reset(seed=6)
    o3, _ = env.reset(seed=5)
    assert not np.array_equal(o1, o2) and np.array_equal(o1, o3)


def test_actions_clipped_mapped_and_checked():
    env = DrillStringEnv(model="rgd")
    env.reset(seed=0)
    nom = env.u_nom

    def phys(a):  # the dict by input name, as an array in the model's input order
        d = env.action_to_physical(a)
        assert tuple(d) == env.model.input_names
        return np.array(list(d.values()))

    np.testing.assert_array_equal(phys([0.0, 0.0]), nom)
    hi = phys([1.0, 1.0])
    assert hi[0] == pytest.approx(2 * nom[0]) and hi[2] == pytest.approx(2 * nom[2])
    lo = phys([-1.0, -1.0])
    assert lo[0] == 0.0 and lo[2] == 0.0 and lo[1] == nom[1]  # v_top not controlled
    np.testing.assert_array_equal(phys([5.0, -7.0]), phys([1.0, -1.0]))
    for bad in ([np.nan, 0.0], [0.0, np.inf]):
        with pytest.raises(ValueError, match="finite"):
            env.step(bad)
    with pytest.raises(ValueError, match="shape"):
        env.step([0.0, 0.0, 0.0])
    assert env.action_names == ("w_top", "w_hook")
    b = DrillStringEnv(model="besselink", action_inputs=("v_top",))
    assert b.action_space.shape == (1,) and b.action_names == ("v_top",)
    with pytest.raises(ValueError, match="unknown input"):
        DrillStringEnv(model="besselink", action_inputs=("nope",))


def test_return_is_minus_n_si_squared_and_truncation():
    env = DrillStringEnv(model="besselink", episode_steps=8)
    env.reset(seed=1)
    total, n = 0.0, 0
    while True:
        _, r, te, tr, info = env.step(np.zeros(2, np.float32))
        total += r
        n += 1
        assert not te
        if tr:
            break
    assert n == 8
    assert total == pytest.approx(-n * info["si_bha"] ** 2, rel=1e-9)
    assert info["t"] == pytest.approx(8 * env.control_dt)


def test_stationary_start_without_perturbation_drills_smoothly():
    env = DrillStringEnv(model="rgd", perturb=0.0)
    obs, _ = env.reset(seed=0)
    assert np.max(np.abs(obs)) < 1e-6
    _, r, _, _, info = env.step(np.zeros(2))
    assert r == pytest.approx(0.0, abs=1e-12) and not info["stick"]


def test_divergence_terminates_with_the_reason():
    env = DrillStringEnv(model="rgd")
    env.reset(seed=0)
    env.sim._bound[3] = 1.0  # a bit-speed bound below the operating speed
    _, r, te, tr, info = env.step(np.zeros(2))
    assert te and not tr
    assert info["termination"].startswith("divergence: state beyond physical bounds")
    assert r == -float(DEFAULT_EPISODE_STEPS)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))


def test_developed_start_and_options():
    env = DrillStringEnv(model="rgd", settle=30.0)
    o1, i1 = env.reset(seed=2, options={"start": "developed"})
    o2, _ = env.reset(seed=2, options={"start": "developed"})
    np.testing.assert_array_equal(o1, o2)
    assert i1["t"] == 0.0
    for bad in ({"start": "nope"}, {"perturb": 2.0}, {"settle": -1.0}, {"wd_rpm": 1.0}):
        with pytest.raises(ValueError):
            env.reset(options=bad)
    with pytest.raises(ValueError):
        DrillStringEnv(model="rgd", control_dt=0.0)
    with pytest.raises(ValueError):
        DrillStringEnv(model="rgd", episode_steps=0)
    with pytest.raises(ValueError, match="unknown model"):
        DrillStringEnv(model="nope")


def _load_script(name):
    import importlib

    return importlib.import_module(f"agents.cli.{name}")


@pytest.mark.parametrize("name, argv, bad", [
    ("fig_rgd", ["--t-end", "300"], ["--t-end", "10"]),
    ("fig_besselink", ["--n-grid", "10", "--no-check"], ["--n-grid", "2"])])
def test_figure_scripts_run(tmp_path, name, argv, bad):
    mod = _load_script(name)
    out = tmp_path / f"{name}.png"
    assert mod.main(["--out", str(out)] + argv) == 0
    assert out.stat().st_size > 10_000
    with pytest.raises(SystemExit):
        mod.main(bad)


def test_besselink_figure_check_classifies_both_sides():
    mod = _load_script("fig_besselink")
    assert mod.simulate_check(0.5, 0.1, 3.0) and not mod.simulate_check(0.5, 10.0, 0.5)
