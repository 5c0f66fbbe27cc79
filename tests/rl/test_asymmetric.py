"""Asymmetric actor-critic (:mod:`agents.rl.asymmetric`): the critic's privileged input is
the exact state, the actor's output never depends on it, and a trained policy deploys on
the measured observation alone."""

from __future__ import annotations

import csv
import importlib
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("sb3_contrib")
yaml = pytest.importorskip("yaml")
import torch  # noqa: E402

from agents.rl.asymmetric import ActorMask, AsymmetricLstmPolicy, AsymmetricMlpPolicy  # noqa: E402
from agents.rl.sb3 import DrillVecEnv, SB3Policy  # noqa: E402
from agents.rl.train_config import ConfigError, check_config  # noqa: E402

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[2]
HYPER = ROOT / "agents" / "hyperparams"
VKW = dict(episode_s=1.0, start="equilibrium", settle_s=1.0,
           randomize={"wd_rpm": (100.0, 140.0), "ln_mm": (0.8, 1.6)})


def _run(v: DrillVecEnv, steps: int, seed: int = 3):
    """Observations and terminal observations of ``steps`` seeded random steps."""
    rng = np.random.default_rng(seed)
    v.seed(7)
    out, term = [v.reset()], []
    for _ in range(steps):
        a = rng.uniform(-1, 1, (v.num_envs,) + v.action_space.shape).astype(np.float32)
        obs, _, done, infos = v.step(a)
        out.append(obs)
        term += [infos[i]["terminal_observation"] for i in np.flatnonzero(done)]
    return np.array(out), np.array(term)


def test_privileged_obs_is_the_measured_then_the_exact_state_also_at_episode_ends():
    """A ``surface`` env with the exact state appended: its first entries are the plain
    ``surface`` env's, the rest the ``full`` env's, bit for bit, through autoresets
    (terminal observations included; the surface and full presets share the physics)."""
    steps = 30  # 1 s episodes at 50 ms: one autoreset per row
    priv, tp = _run(DrillVecEnv(2, privileged=True, obs="surface", **VKW), steps)
    surf, ts = _run(DrillVecEnv(2, obs="surface", **VKW), steps)
    full, tf = _run(DrillVecEnv(2, obs="full", **VKW), steps)
    n = surf.shape[-1]
    assert priv.shape[-1] == n + full.shape[-1] and len(tp) == len(tf) >= 2
    assert np.array_equal(priv[..., :n], surf) and np.array_equal(priv[..., n:], full)
    assert np.array_equal(tp[:, :n], ts) and np.array_equal(tp[:, n:], tf)


def test_field_privileged_part_is_exact_while_the_measured_part_is_noisy():
    v = DrillVecEnv(2, privileged=True, sensing="field", **VKW)
    obs, _ = _run(v, 5)
    n = v.actor_dims
    exact = obs[..., n:]
    core = v.venv.unwrapped.core
    assert np.array_equal(exact[-1], core.exact_observation())
    # the field preset's surface torque (noisy) differs from the exact one
    names = v.obs_names
    j = names.index("surface_torque")
    assert not np.array_equal(obs[..., j], exact[..., j])
    assert np.all(np.abs(obs[..., j] - exact[..., j]) < 0.2)


def _policy(cls, n_obs=8, actor_dims=5, **kw):
    from gymnasium import spaces
    from stable_baselines3.common.utils import ConstantSchedule

    obs = spaces.Box(-10, 10, (n_obs,), dtype=np.float32)
    act = spaces.Box(-1, 1, (2,), dtype=np.float32)
    return cls(obs, act, ConstantSchedule(1e-3), actor_dims=actor_dims, **kw)


@pytest.mark.parametrize("cls", [AsymmetricLstmPolicy, AsymmetricMlpPolicy])
def test_actor_ignores_the_privileged_entries_and_the_critic_reads_them(cls):
    kw = dict(net_arch=[16], lstm_hidden_size=8) if cls is AsymmetricLstmPolicy else \
        dict(net_arch=[16])
    p = _policy(cls, **kw)
    torch.manual_seed(0)
    x = torch.randn(4, 8)
    y = x.clone()
    y[:, 5:] += 3.0 * torch.randn(4, 3)
    z = x.clone()
    z[:, 0] += 1.0
    if cls is AsymmetricLstmPolicy:
        st = tuple(torch.zeros(1, 4, 8) for _ in range(2))
        start = torch.zeros(4)
        mean = lambda o: p.get_distribution(o, st, start)[0].distribution.mean  # noqa: E731
        value = lambda o: p.predict_values(o, st, start)  # noqa: E731
    else:
        mean = lambda o: p.get_distribution(o).distribution.mean  # noqa: E731
        value = p.predict_values
    with torch.no_grad():
        assert torch.equal(mean(x), mean(y))  # exactly: the entries are multiplied by 0
        assert not torch.equal(mean(x), mean(z))  # the measured entries do matter
        assert not torch.allclose(value(x), value(y))  # the critic reads the exact state
    # the actor's parameters get no gradient from the privileged entries' values
    assert isinstance(p.pi_features_extractor, ActorMask)
    assert p.pi_features_extractor is not p.vf_features_extractor
    with pytest.raises(ValueError, match="actor_dims"):
        _policy(cls, actor_dims=8, **kw)


def test_config_refuses_privileged_for_an_off_policy_algorithm():
    from agents.rl.train_config import load_config, resolve_config

    cfg = resolve_config(load_config(HYPER / "sac.yml"))
    cfg["privileged"] = True
    with pytest.raises(ConfigError, match="recurrent_ppo"):
        check_config(cfg, "sac")
    cfg["privileged"] = "yes"
    with pytest.raises(ConfigError, match="privileged must be true or false"):
        check_config(cfg, "sac")


def test_trained_asymmetric_policy_deploys_on_the_field_observation(tmp_path):
    """``train.py`` with ``privileged: true``: the saved recurrent policy is asymmetric,
    acts in a plain ``sensing="field"`` env through ``SB3Policy`` (zeros where the
    critic's exact state was) and gives the same actions as the model on
    ``[measured, anything]``."""
    train = importlib.import_module("agents.cli.train")
    doc = yaml.safe_load((HYPER / "recurrent_ppo_residual_field_asym.yml").read_text())
    doc["DrillString-v0"].update(n_steps=64, batch_size=64, n_epochs=1,
                                 policy_kwargs="dict(net_arch=[16], lstm_hidden_size=16)")
    doc["project"]["eval"] = dict(doc["project"]["eval"], scenarios=["critical"])
    cfg = tmp_path / "asym.yml"
    cfg.write_text(yaml.safe_dump(doc))
    out = tmp_path / "run"
    assert train.main(["--algo", "recurrent_ppo", "--config", str(cfg), "--timesteps", "256",
                       "--seed", "1", "--out", str(out), "--eval-freq", "256",
                       "--n-envs", "2", "--episode-s", "1", "--no-progress"]) == 0
    assert len(list(csv.DictReader(open(out / "eval.csv")))) >= 2
    import gymnasium as gym

    import drill_env  # noqa: F401

    env = gym.make("DrillString-v0", sensing="field", episode_s=1.0)
    obs, info = env.reset(seed=0)
    pol = SB3Policy.from_file(out / "recurrent_ppo.zip", env)
    assert type(pol.model.policy).__name__ == "AsymmetricLstmPolicy"
    n = pol.model.policy.actor_dims
    assert n == env.observation_space.shape[0] < pol.model.observation_space.shape[0]
    a = pol.act(obs, info)
    z = pol.normalizer(np.concatenate([obs, np.full(pol._pad, 5.0, np.float32)]))
    b, _ = pol.model.predict(z, state=None, episode_start=np.array([True]),
                             deterministic=True)
    assert np.array_equal(a, np.clip(b.reshape(-1), -1, 1))
    env.close()
