"""The offline-RL datasets (agents.rl.datasets, scripts/datasets.py): written by the
command, loaded with ``minari.load_dataset``, their card complete, and replayed from
the recovered env to the recorded rewards bit for bit."""

from __future__ import annotations

import json

import numpy as np
import pytest

minari = pytest.importorskip("minari", reason="minari not installed (pip install -e '.[offline]')")
pytest.importorskip("pyarrow", reason="pyarrow (Minari's Arrow storage) not installed")

from agents.cli import datasets as cli  # noqa: E402
from agents.rl import datasets as ds  # noqa: E402
from drill_env.sim.simulator import physics_hash  # noqa: E402

#: one classical controller and the shipped residual policy (through the registry's
#: manifest check); 2 episodes of 5 s each
CONTROLLERS = ["soft_torque_fixed", "ppo_residual_rock"]
SEED = 3


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    pytest.importorskip("stable_baselines3")
    out = tmp_path_factory.mktemp("minari")
    rc = cli.main(["--out", str(out), "--controllers", *CONTROLLERS, "--episodes", "2",
                   "--seed", str(SEED), "--episode-s", "5", "--check"])
    assert rc == 0
    return out


@pytest.fixture
def load(root, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return lambda name: minari.load_dataset(ds.dataset_id(name))


@pytest.mark.parametrize("name", CONTROLLERS)
def test_dataset_loads_with_its_card(load, name):
    data = load(name)
    assert data.total_episodes == 2 and data.total_steps == 2 * 100
    meta = data.storage.metadata
    assert meta["controller"] == name and meta["seeds"] == [SEED, SEED + 1]
    assert meta["physics_hash"] == physics_hash() and meta["episode_s"] == 5.0
    assert meta["controller_kind"] == ("rl" if name.startswith("ppo") else "classical")
    if name == "ppo_residual_rock":  # the verified policy's files and hashes are named
        kw = json.loads(meta["controller_kwargs"])
        assert kw["path"] == "agents/policies/ppo_residual_rock.zip" and len(kw["sha256"]) == 64
    spec = data.spec.env_spec
    assert spec.id == ds.ENV_ID
    box = {k: list(v) for k, v in ds.training_box().items()}
    assert spec.kwargs["randomize"] == box == json.loads(meta["training_box"])
    seeds = [m["seed"] for m in data.storage.get_episode_metadata(data.episode_indices)]
    assert seeds == [SEED, SEED + 1]
    eps = list(data.iterate_episodes())
    for ep in eps:
        assert ep.observations.shape == (101, 18) and ep.actions.shape == (100, 4)
        assert data.spec.action_space.contains(ep.actions[0])
        assert np.all(np.isfinite(ep.rewards)) and ep.truncations[-1]
    # the seed draws the scenario: the two episodes start from different observations
    assert not np.array_equal(eps[0].observations[0], eps[1].observations[0])


@pytest.mark.parametrize("name", CONTROLLERS)
def test_replay_gives_the_recorded_rewards_bit_for_bit(load, name):
    data = load(name)
    env = data.recover_environment()
    for seed, ep in zip((SEED, SEED + 1), data.iterate_episodes()):
        obs, _ = env.reset(seed=seed)
        assert np.array_equal(obs, ep.observations[0])
        rewards = []
        for a in ep.actions:
            obs, r, term, trunc, _ = env.step(a)
            rewards.append(r)
        assert np.array_equal(np.array(rewards), ep.rewards)
        assert np.array_equal(obs, ep.observations[-1]) and trunc
    env.close()
    checks = ds.replay(data)
    assert [c.max_abs_diff for c in checks] == [0.0, 0.0]


def test_a_wrong_action_changes_the_replay(load):
    """The replay check can fail: another controller's actions on these seeds give other
    rewards."""
    a, b = load(CONTROLLERS[0]), load(CONTROLLERS[1])
    env = a.recover_environment()
    env.reset(seed=SEED)
    got = np.array([env.step(x)[1] for x in next(b.iterate_episodes()).actions])
    assert not np.array_equal(got, next(a.iterate_episodes()).rewards)


def test_unknown_controller_is_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--out", str(tmp_path), "--controllers", "no_such_controller"])
    assert exc.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]  # argparse's usage, then the error
    assert last.startswith("datasets.py: error: --controllers: unknown controller "
                           "'no_such_controller'")
