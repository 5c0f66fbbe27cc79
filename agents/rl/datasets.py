"""Offline-RL datasets: Minari datasets of controller episodes on ``DrillString-v1``.

One dataset per controller (a classical baseline of :mod:`agents.controllers.registry`
or a shipped policy, which the registry loads only through the manifest check), with
the id ``drill_env/DrillString-v1/<controller>-v0``.  Its episodes start from seeded
starts, ``reset(seed=s)`` for each listed seed: the env is built with the training
box's ``randomize`` ranges (:data:`BOX_CONFIG`, the box the shipped residual PPO was
trained on), so the seed draws the scenario (table speed, feed, rock, cutter wear)
as well as the start.  Each step records the observation, the action in the env's
action space (``Box(-1, 1, (4,))`` for the full action set), the reward and the
termination / truncation flags; ``info`` is not stored.

The dataset's metadata (the card) names the env spec (Minari's ``env_spec``, from which
``dataset.recover_environment()`` rebuilds the env), the controller and its registry
keyword arguments, the seeds, the episode length, the training box, the project
version, the git commit and the physics hash
(:func:`drill_env.sim.simulator.physics_hash`): :func:`card`.

Replaying a dataset (:func:`replay`) resets the recovered env with each episode's
seed and steps the recorded actions; the rewards are the recorded ones bit for bit,
because the env is deterministic given the seed and the actions are stored as the
``float32`` values the env received.

Minari (the ``offline`` extra) is imported only by the functions that need it.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: the env every dataset is recorded on (seeded starts: ``reset(seed)`` draws the start)
ENV_ID = "DrillString-v1"
#: the Minari namespace of the datasets (``<NAMESPACE>/<controller>-v<version>``)
NAMESPACE = "drill_env/" + ENV_ID
#: the controllers recorded by default: the classical baselines (open loop, SoftTorque on
#: the fixed absorber, LQR, and the linear MPC with full state and with the LQG observer on
#: the surface signals) and one shipped policy per information track (full state; surface
#: and field signals, both residuals on ``mpc_lqg``), each in its own observation mode
DEFAULT_CONTROLLERS = ("open_loop", "soft_torque_fixed", "lqr", "mpc", "mpc_lqg",
                       "ppo_residual_rock", "recurrent_ppo_residual_rock_mpc",
                       "recurrent_ppo_residual_field_mpc")
#: the training config whose ``randomize`` box the episodes' scenarios are drawn from
BOX_CONFIG = Path(__file__).resolve().parents[1] / "hyperparams" / "ppo_residual_rock.yml"
#: the metadata keys :func:`card` adds to Minari's own
CARD_KEYS = ("controller", "controller_kind", "controller_kwargs", "seeds", "episode_s",
             "training_box", "box_config", "drill_env_version", "git_commit", "git_dirty",
             "physics_hash")


def training_box(config=BOX_CONFIG) -> dict:
    """The ``randomize`` box of a training config (``{name: (lo, hi)}``)."""
    from .train_config import env_kwargs, load_config

    box = env_kwargs(load_config(config)).get("randomize")
    if not box:
        raise ValueError(f"{config}: the config has no randomize box")
    return box


def dataset_id(controller: str, version: int = 0) -> str:
    """The Minari id of ``controller``'s dataset."""
    return f"{NAMESPACE}/{controller}-v{int(version)}"


def make_env(controller: str, episode_s: float, box: dict):
    """The ``DrillString-v1`` env ``controller`` runs in (its observation mode and action
    set, :func:`agents.controllers.registry.make_env`), the scenario drawn from
    ``box`` at each reset."""
    from ..controllers import registry

    return registry.make_env(controller, episode_s=episode_s, env_id=ENV_ID,
                             randomize={k: tuple(v) for k, v in box.items()})


def ensure_registered(names) -> None:
    """Register the shipped policies (:func:`agents.controllers.registry.discover_policies`,
    the manifest check) when one of ``names`` is not registered yet; an unknown name is
    a ``KeyError`` naming the registered ones."""
    from ..controllers import registry

    if any(n not in registry.REGISTRY for n in names):
        registry.discover_policies()
    for n in names:
        registry.get(n)


@dataclass
class Episode:
    """One recorded episode: ``observations`` has one row more than the other arrays
    (the reset observation first)."""

    seed: int
    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    wall_s: float

    def buffer(self, index: int):
        """The episode as a Minari ``EpisodeBuffer`` with id ``index``."""
        from minari.data_collector import EpisodeBuffer

        return EpisodeBuffer(id=index, seed=self.seed, observations=self.observations,
                             actions=self.actions, rewards=self.rewards,
                             terminations=self.terminations, truncations=self.truncations)


def record_episode(env, controller: str, seed: int) -> Episode:
    """Run ``controller`` for one episode of ``env`` from ``reset(seed=seed)``.

    The controller is built for the episode's scenario after the reset
    (:func:`agents.controllers.registry.make`, as the residual wrapper does), then
    ``reset(seed)``; each step's action is the ``float32`` array the env receives."""
    from ..controllers import registry

    t0 = time.perf_counter()
    obs, info = env.reset(seed=int(seed))
    ctrl = registry.make(controller, env)
    ctrl.reset(seed=int(seed))
    observations, actions, rewards, terms, truncs = [obs], [], [], [], []
    while True:
        action = np.asarray(ctrl.act(obs, info), dtype=np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        actions.append(action)
        rewards.append(float(reward))
        terms.append(bool(terminated))
        truncs.append(bool(truncated))
        if terminated or truncated:
            break
    return Episode(seed=int(seed), observations=np.asarray(observations),
                   actions=np.asarray(actions, dtype=np.float32),
                   rewards=np.asarray(rewards, dtype=np.float64),
                   terminations=np.asarray(terms), truncations=np.asarray(truncs),
                   wall_s=time.perf_counter() - t0)


def card(controller: str, seeds, episode_s: float, box: dict, config=BOX_CONFIG) -> dict:
    """The metadata :func:`build_dataset` adds to a dataset (:data:`CARD_KEYS`); the
    mappings as JSON text (any Minari storage keeps them)."""
    import drill_env
    import drill_env.sim.simulator
    from ..bench.provenance import ROOT, commit_state
    from ..controllers import registry

    e = registry.get(controller)
    kwargs = dict(e.kwargs)
    if "path" in kwargs:  # a policy's files: relative to the repository when inside it
        p = Path(kwargs["path"]).resolve()
        kwargs["path"] = str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(p)
    commit, dirty = commit_state()
    cfg = Path(config).resolve()
    return {"controller": e.name, "controller_kind": e.kind,
            "controller_kwargs": json.dumps(kwargs, sort_keys=True, default=str),
            "seeds": [int(s) for s in seeds], "episode_s": float(episode_s),
            "training_box": json.dumps({k: list(v) for k, v in box.items()}),
            "box_config": str(cfg.relative_to(ROOT)) if cfg.is_relative_to(ROOT) else str(cfg),
            "drill_env_version": drill_env.__version__,
            "git_commit": commit or "unknown",
            "git_dirty": "unknown" if dirty is None else str(dirty).lower(),
            "physics_hash": drill_env.sim.simulator.physics_hash()}


@contextmanager
def datasets_path(out):
    """Minari's dataset root set to ``out`` (``MINARI_DATASETS_PATH``) inside the block."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(Path(out).resolve())
    try:
        yield
    finally:
        if old is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def description(meta: dict) -> str:
    """The card's one-paragraph description (Minari's ``description``)."""
    return (f"{len(meta['seeds'])} episodes of {meta['controller']} ({meta['controller_kind']}) "
            f"on {ENV_ID}, {meta['episode_s']:g} s each, reset(seed) for the seeds "
            f"{meta['seeds'][0]}..{meta['seeds'][-1]} drawing the start and the scenario from "
            f"the training box {meta['training_box']} ({meta['box_config']}); drill_env "
            f"{meta['drill_env_version']}, commit {meta['git_commit'][:10]}, physics hash "
            f"{meta['physics_hash']}.")


def build_dataset(controller: str, out, seeds, episode_s: float = 20.0, box: dict | None = None,
                  version: int = 0, progress=None):
    """Record ``controller``'s episodes (one per seed) and write them as the Minari
    dataset :func:`dataset_id` under the folder ``out`` (an existing dataset of that id
    is replaced).  ``progress(episode)`` is called after each episode.  Returns the
    loaded ``MinariDataset``."""
    import minari

    box = training_box() if box is None else box
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds: at least one episode seed is needed")
    env = make_env(controller, episode_s, box)
    episodes = []
    try:
        for s in seeds:
            episodes.append(record_episode(env, controller, s))
            if progress is not None:
                progress(episodes[-1])
    finally:
        env.close()
    meta = card(controller, seeds, episode_s, box)
    did = dataset_id(controller, version)
    with datasets_path(out):
        if did in minari.list_local_datasets():
            minari.delete_dataset(did)
        with warnings.catch_warnings():
            # the project has no public URL or contact address: the card's git commit and
            # version stand in for Minari's code_permalink and author_email
            warnings.filterwarnings("ignore", message=r"`(code_permalink|author_email)` is set",
                                    category=UserWarning)
            ds = minari.create_dataset_from_buffers(
                did, [ep.buffer(i) for i, ep in enumerate(episodes)], env=env, eval_env=env.spec,
                algorithm_name=controller, author="drill_env", data_format="arrow",
                description=description(meta),
                requirements=[f"drill_env=={meta['drill_env_version']}"])
        ds.storage.update_metadata(meta)
        return minari.load_dataset(did)


@dataclass
class ReplayCheck:
    """One replayed episode: its seed, steps, the recorded and replayed returns and the
    largest absolute reward difference (0.0: bit for bit)."""

    seed: int
    steps: int
    recorded_return: float
    replayed_return: float
    max_abs_diff: float


def replay(dataset) -> list[ReplayCheck]:
    """Replay every episode of ``dataset``: the env recovered from its spec, reset with
    the episode's recorded seed, the recorded actions stepped."""
    env = dataset.recover_environment()
    seeds = [m["seed"] for m in dataset.storage.get_episode_metadata(dataset.episode_indices)]
    out = []
    try:
        for seed, ep in zip(seeds, dataset.iterate_episodes()):
            env.reset(seed=int(seed))
            got = np.array([env.step(a)[1] for a in ep.actions], dtype=np.float64)
            rec = np.asarray(ep.rewards, dtype=np.float64)
            diff = float(np.max(np.abs(got - rec))) if len(got) == len(rec) else float("inf")
            out.append(ReplayCheck(int(seed), len(rec), float(rec.sum()), float(got.sum()),
                                   diff))
    finally:
        env.close()
    return out
