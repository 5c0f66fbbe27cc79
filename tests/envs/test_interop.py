"""The clients RL users already run (issue 15): RL Baselines3 Zoo and TorchRL.

* The hyperparameter files of ``agents/hyperparams/`` are RL Zoo files: ``scripts/train.py``
  reads each one as it read the former layout (``tests/data/hyperparams_parsed.json``:
  :func:`agents.rl.training.load_config` of every file before the move), the zoo's
  ``ExperimentManager`` builds from each one the model and env ``train.py`` would build,
  and ``python -m rl_zoo3.train`` trains 2,048 steps of ``ppo.yml`` unchanged.
* :class:`agents.rl.zoo.ResidualWrapper` (the zoo's form of a ``residual`` block) acts
  exactly as :class:`agents.rl.residual.ResidualVectorEnv` (train.py's) on one row.
* TorchRL: ``check_env_specs`` on ``GymEnv(id)``, ``GymEnv(id, num_envs=2)`` and
  ``GymWrapper(<native vector env>)`` (made with ``autoreset_mode=DISABLED``, the mode
  TorchRL wants: see :data:`DISABLED`) for every registered id, and a TorchRL rollout
  across episode ends; ``make_vec(id, vectorization_mode="vector_entry_point")`` for
  every id.  (Gymnasium's and SB3's ``check_env`` of every id are in tests/envs/test_drill_string.py,
  tests/models/test_model_envs.py and tests/models/test_liu8dof.py.)

The zoo and TorchRL parts skip (with the reason) without ``rl_zoo3``/``torchrl``: they
are the ``interop`` extra, ``pip install -e ".[test,interop]"``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

import gymnasium as gym

import drill_env  # noqa: F401  (registers the ids)
from agents.rl import train_config, training
from drill_env.models import ENV_IDS as MODEL_IDS
from drill_env.envs.registration import ENV_IDS as RIG_IDS

from subproc_util import script_env  # tests/subproc_util.py

ROOT = Path(__file__).resolve().parents[2]
HYPER = ROOT / "agents" / "hyperparams"
FILES = sorted(HYPER.glob("*.yml"))
ALL_IDS = list(RIG_IDS) + list(MODEL_IDS)
V1_ID = "DrillString-v1"

HAVE_ZOO = importlib.util.find_spec("rl_zoo3") is not None
HAVE_TORCHRL = importlib.util.find_spec("torchrl") is not None
needs_zoo = pytest.mark.skipif(not HAVE_ZOO, reason="rl_zoo3 is not installed "
                               "(the interop extra: pip install -e '.[test,interop]')")
needs_torchrl = pytest.mark.skipif(not HAVE_TORCHRL, reason="torchrl is not installed "
                                   "(the interop extra: pip install -e '.[test,interop]')")


@pytest.fixture(autouse=True, scope="module")
def _restore_gymnasium_time_limit():
    """Importing rl_zoo3 replaces Gymnasium's ``TimeLimit`` process-wide (its
    ``gym_patches`` add ``info["TimeLimit.truncated"]``); put Gymnasium's back after this
    module, so that the other test modules see the plain Gymnasium they test against."""
    import gymnasium.envs.registration as reg
    import gymnasium.wrappers as wrappers
    import gymnasium.wrappers.common as common

    mods = (wrappers, common, reg)
    saved = [(m, m.__dict__["TimeLimit"]) if "TimeLimit" in m.__dict__ else (m, None)
             for m in mods]
    yield
    for m, v in saved:
        if v is None:
            m.__dict__.pop("TimeLimit", None)
        else:
            m.TimeLimit = v


#: the zoo's name of the algorithm of a file (its stem's prefix)
ZOO_ALGO = {"ppo": "ppo", "recurrent_ppo": "ppo_lstm", "sac": "sac", "td3": "td3"}


def _algo(path: Path) -> str:
    """train.py's ``--algo`` of a hyperparameter file (its stem's prefix)."""
    return next(a for a in sorted(ZOO_ALGO, key=len, reverse=True)
                if path.stem == a or path.stem.startswith(a + "_"))


# -- the file layout: train.py reads every file as before ---------------------------------
@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_every_file_reads_as_the_former_layout(path):
    """load_config of the zoo layout == load_config of the former flat layout (recorded
    before the move), and the former layout still reads the same; the file is exactly
    to_file_layout of its config (one layout, no stray keys)."""
    before = json.loads((ROOT / "tests" / "data" / "hyperparams_parsed.json").read_text())
    cfg = training.load_config(path)
    assert cfg == before[path.name]
    assert training.from_file_layout({training.ENV_ID: before[path.name]}) == cfg
    doc = yaml.safe_load(path.read_text())
    # the zoo's DrillString-v1 hyperparameters (ppo.yml: the README's zoo command) are
    # the v0 ones, repeated under the other id
    if V1_ID in doc:
        assert doc.pop(V1_ID) == doc[training.ENV_ID]
    assert training.to_file_layout(cfg) == doc
    # nothing the zoo would pass to the algorithm that it does not take
    zoo = doc[training.ENV_ID]
    assert not set(zoo) & {"randomize", "eval", "checkpoint_freq", "residual", "reward_floor"}
    assert set(doc) <= {training.ENV_ID, training.PROJECT_SECTION}


def test_layout_errors_name_the_key():
    ok = {"policy": "MlpPolicy", "env_kwargs": {"randomize": {"wd_rpm": [90, 150]}}}
    assert training.from_file_layout({training.ENV_ID: ok})["randomize"] == {"wd_rpm": [90, 150]}
    cases = [
        ({training.ENV_ID: dict(ok, randomize={"wd_rpm": [1, 2]})}, "randomize given twice"),
        ({training.ENV_ID: dict(ok, eval={}), training.PROJECT_SECTION: {"eval": {}}},
         "eval given twice"),
        ({training.ENV_ID: ok, training.PROJECT_SECTION: {"n_envs": 2}}, "unknown project"),
        ({training.ENV_ID: ok, training.PROJECT_SECTION: [1]}, "project must be a mapping"),
        ({training.ENV_ID: dict(ok, env_wrapper="gymnasium.wrappers.ClipAction")},
         "applies only"),
        ({training.ENV_ID: dict(ok, env_wrapper=[{"agents.rl.zoo.RewardFloorWrapper": {}}])},
         "takes floor"),
        ({training.ENV_ID: dict(ok, env_wrapper=[{"agents.rl.zoo.ResidualWrapper": 3}])},
         "must be a mapping"),
        ({training.ENV_ID: dict(ok, policy_kwargs="__import__('os').getcwd()")},
         "policy_kwargs"),
        ({training.ENV_ID: {"n_envs": 2}}, "policy is required"),
    ]
    for doc, msg in cases:
        with pytest.raises(training.ConfigError, match=msg):
            training.from_file_layout(doc)


def test_policy_kwargs_expressions_are_read_not_evaluated():
    parse = training.parse_policy_kwargs
    assert parse("dict(net_arch=dict(pi=[64], vf=[32, 32]), activation_fn=nn.ReLU, "
                 "log_std_init=-2, ortho_init=False, x=None)") == {
        "net_arch": {"pi": [64], "vf": [32, 32]}, "activation_fn": "relu",
        "log_std_init": -2, "ortho_init": False, "x": None}
    assert parse("{'net_arch': [8], 'activation_fn': th.nn.Tanh}") == {
        "net_arch": [8], "activation_fn": "tanh"}
    for bad in ("__import__('os').system('true')", "dict(a=open('x'))", "dict(**x)",
                "dict(a=nn.Sigmoid)", "[1, 2]", "dict(a=1 + 2)", "dict(", "lambda: 0",
                "dict(a=nn.Tanh())", "dict(" * 500 + ")" * 500):
        with pytest.raises(ValueError):
            parse(bad)
    for pk in ({"net_arch": [64, 64], "activation_fn": "tanh", "log_std_init": -1.0},
               {"net_arch": {"pi": [8], "vf": [8]}, "lstm_hidden_size": 64, "t": (1,)}):
        assert parse(training.policy_kwargs_text(pk)) == pk


# -- RL Zoo --------------------------------------------------------------------------------
def _wrappers(env) -> dict:
    out = {}
    while hasattr(env, "env"):
        out[type(env).__name__] = env
        env = env.env
    return out


@needs_zoo
@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_zoo_builds_what_train_py_builds(path, tmp_path):
    """The zoo's ExperimentManager on the unchanged file: the algorithm, its
    hyperparameters, the policy, VecNormalize, the env's constructor arguments and the
    residual / reward-floor wrappers are train.py's."""
    from rl_zoo3.exp_manager import ExperimentManager

    algo = _algo(path)
    if algo == "recurrent_ppo" and importlib.util.find_spec("sb3_contrib") is None:
        pytest.skip("sb3-contrib is not installed")
    cfg = training.resolve_config(training.load_config(path))
    training.check_config(cfg, algo)
    exp = ExperimentManager(argparse.Namespace(), ZOO_ALGO[algo], training.ENV_ID,
                            str(tmp_path), config=str(path), eval_freq=-1, n_timesteps=1,
                            device="cpu", verbose=0, seed=0)
    model, _ = exp.setup_experiment()
    try:
        assert type(model) is train_config._algo_class(algo)
        assert exp.n_envs == cfg["n_envs"] == model.n_envs
        assert exp.env_kwargs == dict(cfg["env_kwargs"], randomize=cfg["randomize"])
        kw = training.algo_kwargs(cfg, algo, int(np.prod(model.action_space.shape)))
        pk = kw.pop("policy_kwargs")
        assert {k: model.policy_kwargs[k] for k in pk} == pk  # activation: the class
        assert set(model.policy_kwargs) - set(pk) <= {"use_sde"}  # SAC/TD3 add it
        for key in ("learning_rate", "clip_range"):
            if key in kw:
                mine = kw.pop(key)
                theirs = model.lr_schedule if key == "learning_rate" else model.clip_range
                for p in (1.0, 0.5, 0.1):
                    want = mine(p) if callable(mine) else mine
                    assert theirs(p) == pytest.approx(want, rel=1e-12), (key, p)
        noise = kw.pop("action_noise", None)
        if noise is not None:
            assert type(model.action_noise) is type(noise)
            assert np.array_equal(model.action_noise._sigma, noise._sigma)
        for key, v in kw.items():
            got = getattr(model, key)
            if key == "train_freq":
                got = got.frequency
            assert got == v, key
        venv = model.get_env()
        norm = cfg["normalize"]
        assert venv.norm_obs == norm["norm_obs"] and venv.norm_reward == norm["norm_reward"]
        assert venv.gamma == norm.get("gamma", 0.99)
        chain = _wrappers(venv.venv.envs[0])
        res = chain.get("ResidualWrapper")
        if cfg.get("residual"):
            r = cfg["residual"]
            assert (res.base, res.base_kw, res.scale) == (r["base"], r.get("base_kw", {}),
                                                           r["scale"])
        else:
            assert res is None
        floor = chain.get("RewardFloorWrapper")
        assert (floor.floor if floor else None) == cfg.get("reward_floor")
    finally:
        model.get_env().close()


@needs_zoo
@pytest.mark.parametrize("env_id", [training.ENV_ID, V1_ID])
def test_zoo_trains_ppo_yml_and_the_model_loads(env_id, tmp_path):
    """``python -m rl_zoo3.train --env ID --gym-packages drill_env -conf
    agents/hyperparams/ppo.yml`` unchanged (ID: DrillString-v0 and the README's
    DrillString-v1), 2,048 env steps (one rollout of its 8 rigs x 256 steps), its own
    evaluation off; then the saved model and VecNormalize statistics load and act on the
    zoo's saved env arguments."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    env = script_env(NUMBA_NUM_THREADS=1, OMP_NUM_THREADS=1)
    logs = tmp_path / "logs"
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", env_id,
           "--gym-packages", "drill_env", "-conf", str(HYPER / "ppo.yml"), "-f", str(logs),
           "--n-timesteps", "2048", "--eval-freq", "-1", "--seed", "0", "--device", "cpu",
           "--num-threads", "1"]
    run = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert "total_timesteps | 2048" in run.stdout
    out = logs / "ppo" / f"{env_id}_1"
    assert "ppo.yml" in (out / env_id / "command.txt").read_text()
    cfg = training.load_config(HYPER / "ppo.yml")
    venv = VecNormalize.load(str(out / env_id / "vecnormalize.pkl"), DummyVecEnv(
        [lambda: gym.make(env_id, **training.env_kwargs(cfg))]))
    venv.training, venv.norm_reward = False, False
    model = PPO.load(str(out / f"{env_id}.zip"), env=venv, device="cpu")
    assert model.num_timesteps == 2048 and model.n_steps == cfg["n_steps"]
    obs = venv.reset()
    for _ in range(3):
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, done, info = venv.step(action)
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
    venv.close()


def test_residual_wrapper_equals_the_residual_vector_env():
    """One rig: agents.rl.zoo.ResidualWrapper on the scalar env (the zoo's form) gives the
    observations, rewards and base actions of agents.rl.residual.ResidualVectorEnv (train.py's)
    bit for bit, across an autoreset."""
    from agents.rl.residual import ResidualVectorEnv
    from agents.rl.zoo import ResidualWrapper
    from drill_env.envs.vector import DrillStringVectorEnv

    cfg = training.load_config(HYPER / "ppo_residual.yml")
    res = cfg["residual"]
    kw = {"episode_s": 0.5, "start": "steady"}
    scalar = ResidualWrapper(gym.make(training.ENV_ID, **kw), **res)
    vec = ResidualVectorEnv(DrillStringVectorEnv(num_envs=1, **kw), **res)
    o1, _ = scalar.reset(seed=5)
    o2, _ = vec.reset(seed=5)
    assert np.array_equal(o1, o2[0])
    rng = np.random.default_rng(0)
    ended = False
    for k in range(14):  # 10 steps per episode: one autoreset
        a = rng.uniform(-1, 1, 4).astype(np.float32)
        if ended:  # the vector env's NEXT_STEP autoreset step; the scalar env resets
            o1, _ = scalar.reset()
            o2, *_ = vec.step(a[None])
            assert np.array_equal(o1, o2[0])
            ended = False
            continue
        o1, r1, te1, tr1, _ = scalar.step(a)
        o2, r2, te2, tr2, _ = vec.step(a[None])
        assert np.array_equal(o1, o2[0]) and r1 == r2[0], k
        assert np.array_equal(scalar.base_action, vec.base_actions[0]), k
        assert (te1, tr1) == (te2[0], tr2[0])
        ended = te1 or tr1
    assert k == 13


def test_reward_floor_wrapper_raises_only_the_low_rewards():
    from agents.rl.zoo import RewardFloorWrapper

    env = RewardFloorWrapper(gym.make(training.ENV_ID, episode_s=0.5, wd_rpm=60.0,
                                      vd_mm_s=9.0), floor=-0.05)
    raw = gym.make(training.ENV_ID, episode_s=0.5, wd_rpm=60.0, vd_mm_s=9.0)
    env.reset(seed=3), raw.reset(seed=3)
    for _ in range(5):
        a = np.zeros(4, dtype=np.float32)
        r = env.step(a)[1]
        r0 = raw.step(a)[1]
        assert r == max(r0, -0.05)
    for bad in (0.0, 1.0, float("nan")):
        with pytest.raises(ValueError, match="reward_floor"):
            RewardFloorWrapper(raw, floor=bad)


# -- Gymnasium vector entry points, TorchRL ----------------------------------------------
@pytest.mark.parametrize("env_id", ALL_IDS)
def test_every_id_has_a_native_vector_env(env_id):
    venv = gym.make_vec(env_id, 2, vectorization_mode="vector_entry_point")
    try:
        assert isinstance(venv.autoreset_mode, gym.vector.AutoresetMode)
        obs, info = venv.reset(seed=0)
        assert obs.shape == (2,) + venv.single_observation_space.shape
        obs, rew, term, trunc, info = venv.step(venv.action_space.sample())
        assert obs in venv.observation_space and rew.shape == (2,)
    finally:
        venv.close()


@needs_torchrl
@pytest.mark.parametrize("env_id", ALL_IDS)
def test_torchrl_gym_env(env_id):
    from torchrl.envs import GymEnv
    from torchrl.envs.utils import check_env_specs

    env = GymEnv(env_id)
    try:
        check_env_specs(env, seed=0)
    finally:
        env.close()


@needs_torchrl
@pytest.mark.parametrize("env_id", ALL_IDS)
def test_torchrl_gym_env_num_envs(env_id):
    """``GymEnv(id, num_envs=2)``: TorchRL builds a Gymnasium ``AsyncVectorEnv`` in
    spawned workers, which import only gymnasium: the ``drill_env:`` prefix (Gymnasium's
    ``module:id``) makes them import the package that registers the id, as a script's
    top-level ``import drill_env`` would."""
    from torchrl.envs import GymEnv
    from torchrl.envs.utils import check_env_specs

    env = GymEnv(f"drill_env:{env_id}", num_envs=2)
    try:
        assert tuple(env.batch_size) == (2,)
        check_env_specs(env, seed=0)
    finally:
        env.close()


#: TorchRL's GymWrapper takes a Gymnasium vector env only in the autoreset modes
#: SAME_STEP or DISABLED (preferred: TorchRL then resets the done rows itself, through
#: ``reset(options={"reset_mask": mask})``, which the native env takes); Gymnasium's
#: default NEXT_STEP is refused ("The auto-reset mode must be one of SAME_STEP or
#: DISABLED"), so the native env is made with ``autoreset_mode=DISABLED``
DISABLED = gym.vector.AutoresetMode.DISABLED


@needs_torchrl
@pytest.mark.parametrize("env_id", ALL_IDS)
def test_torchrl_gym_wrapper_on_the_native_vector_env(env_id):
    from torchrl.envs import GymWrapper
    from torchrl.envs.utils import check_env_specs

    venv = gym.make_vec(env_id, 2, vectorization_mode="vector_entry_point",
                        autoreset_mode=DISABLED)
    assert venv.autoreset_mode == DISABLED
    env = GymWrapper(venv)
    try:
        assert tuple(env.batch_size) == (2,)
        check_env_specs(env, seed=0)
    finally:
        env.close()


@needs_torchrl
def test_torchrl_rollout_resets_the_native_rows_that_end():
    """A TorchRL rollout over two episode ends (5-step episodes, 12 steps): the done
    rows are reset through ``reset_mask`` and start again from the steady start."""
    import torch
    from torchrl.envs import GymWrapper

    env = GymWrapper(gym.make_vec("DrillString-v0", 2, vectorization_mode="vector_entry_point",
                                  autoreset_mode=DISABLED, episode_s=0.25))
    try:
        td = env.rollout(12, break_when_any_done=False)
    finally:
        env.close()
    assert tuple(td.batch_size) == (2, 12)
    done = td["next", "done"].squeeze(-1)
    assert done[:, [4, 9]].all() and done.sum() == 4
    obs = td["observation"]
    assert torch.equal(obs[:, 5], obs[:, 0]) and torch.equal(obs[:, 10], obs[:, 0])
    assert not torch.equal(obs[:, 4], obs[:, 0])
