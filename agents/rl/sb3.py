"""Stable-Baselines3 glue: the SB3 ``VecEnv`` adapter over the native vector env, and
the controller that runs a saved SB3 policy.

* :class:`DrillVecEnv` -- SB3's :class:`~stable_baselines3.common.vec_env.VecEnv` over
  :class:`drill_env.envs.vector.DrillStringVectorEnv` (one batched kernel call per
  step; not ``AsyncVectorEnv``, which is slower on 2 cores).  The native env uses
  Gymnasium 1.x ``NEXT_STEP`` autoreset; SB3 expects the reset *inside* the step that
  ends an episode.  The adapter converts: after a step in which rows ended it resets
  exactly those rows at once (``options={"reset_mask": mask}``, drawing the new
  episode from the row's own RNG and the constructor's scenario defaults and
  ``randomize`` -- what the native autoreset would draw), returns their new first
  observation, and puts the last observation in ``infos[i]["terminal_observation"]``
  and ``infos[i]["TimeLimit.truncated"]`` (truncated and not terminated).  Otherwise
  the observations, rewards and flags are the native env's, bit for bit.
* :class:`SB3Policy` -- a :class:`~agents.controllers.base.Controller` (``kind="rl"``) that acts
  with a saved SB3 model (``model.save``) and its ``VecNormalize`` statistics,
  deterministically by default.  Built with :meth:`SB3Policy.from_file` or, as the
  registry does, ``SB3Policy.from_env(env, path=...)``.

.. warning::
   SB3 ``.zip`` model files and ``VecNormalize`` ``.pkl`` files contain Python
   pickles: loading one can run arbitrary code.  Load only files from a trusted
   source (ones you trained, or the policies shipped in this repository).  Nothing
   here loads a file other than the path it is given.  Given an expected SHA-256
   (``sha256=``, ``vecnormalize_sha256=``; the registry pins the hashes of the policy
   manifest, see :mod:`agents.controllers.registry`), the file is read once, hashed, and only
   those bytes are unpickled -- a mismatch raises :class:`~agents.controllers.registry.PolicyRefused`
   before anything is unpickled.

File layout written by ``scripts/train.py`` for a policy ``NAME``: ``NAME.zip`` (the
model), ``NAME.vecnormalize.pkl`` (the statistics, :func:`vecnormalize_path`) and
``NAME.json`` (the registry sidecar: ``obs``, ``action_set``, ``description``, plus
``algo`` and the training metadata); ``scripts/ship_policy.py`` copies a trained policy
into ``agents/policies/`` and records the files' SHA-256 in its ``MANIFEST``, without
which :func:`agents.controllers.registry.discover_policies` refuses it.
"""

from __future__ import annotations

import hashlib
import io
import json
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from stable_baselines3.common.vec_env import VecEnv

from drill_env.envs.vector import DrillStringVectorEnv

from ..controllers.base import Controller

__all__ = ["DrillVecEnv", "SB3Policy", "ObsNormalizer", "TRUST_WARNING", "ALGOS",
           "vecnormalize_path", "algo_of", "load_model"]

TRUST_WARNING = ("SB3 model files (.zip) and VecNormalize statistics (.pkl) are Python "
                 "pickles: loading one can execute arbitrary code. Load only files from "
                 "a trusted source.")

#: per-row ``info`` keys the adapter passes on (Python scalars)
INFO_KEYS = ("t", "si_bha", "si_bit", "ssi", "stick_fraction", "off_bottom_fraction", "rop")


def _algos() -> dict:
    from stable_baselines3 import A2C, DDPG, PPO, SAC, TD3

    out = {"ppo": PPO, "sac": SAC, "td3": TD3, "a2c": A2C, "ddpg": DDPG}
    try:
        from sb3_contrib import RecurrentPPO
    except ImportError:
        pass
    else:
        out["recurrent_ppo"] = RecurrentPPO
    return out


#: algorithms :func:`load_model` knows (``recurrent_ppo`` needs ``sb3-contrib``)
ALGOS = ("ppo", "sac", "td3", "a2c", "ddpg", "recurrent_ppo")


# -- the VecEnv adapter ------------------------------------------------------------------
class DrillVecEnv(VecEnv):
    """SB3 ``VecEnv`` over :class:`~drill_env.envs.vector.DrillStringVectorEnv`.

    Parameters
    ----------
    num_envs : int
    max_episode_steps : int, optional
        Truncation (default ``episode_s / control_dt``).
    **env_kwargs
        Every keyword argument of :class:`~drill_env.envs.drill_string.DrillStringEnv` (scenario
        defaults, ``randomize``, ``start``, ``settle_s``, ``obs``, ``action_set``, ...).
    venv : DrillStringVectorEnv, optional
        Wrap an existing native env instead of building one.
    privileged : bool
        Append every row's exact ``sensing="full"`` observation
        (:meth:`drill_env.task.rig.DrillCore.exact_observation`) to the measured one:
        the training input of an asymmetric critic (:mod:`agents.rl.asymmetric`); the
        measured entries come first, ``actor_dims`` of them.  Default False.

    ``seed(s)`` (SB3's) makes the next :meth:`reset` seed row ``i`` with ``s + i``
    (the native env's convention), :meth:`seed_rows` with given seeds (the training
    runs' independent streams, :func:`agents.rl.training.training_row_seeds`);
    ``set_options(d)`` passes ``d`` to the next reset (one dict for all rows: the
    native env applies the same options to every row).
    """

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None,
                 venv: DrillStringVectorEnv | None = None, privileged: bool = False,
                 **env_kwargs):
        if venv is None:
            venv = DrillStringVectorEnv(num_envs=num_envs,
                                        max_episode_steps=max_episode_steps, **env_kwargs)
        elif env_kwargs or max_episode_steps is not None:
            raise TypeError("pass either venv or the env arguments, not both")
        self.venv = venv
        self._actions = None
        space = venv.single_observation_space
        self.actor_dims = int(np.prod(space.shape))
        self.privileged = bool(privileged)
        if self.privileged:
            from gymnasium import spaces

            from drill_env.task.rig import OBS_SPEC

            from .asymmetric import privileged_space

            clip = float(self._core.observer.clip)
            space = privileged_space(space, spaces.Box(-clip, clip, (len(OBS_SPEC),),
                                                       dtype=np.float32))
        super().__init__(venv.num_envs, space, venv.single_action_space)

    @property
    def _core(self):
        return self.venv.unwrapped.core

    def _with_exact(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` (copied), with the exact state appended if ``privileged``."""
        if not self.privileged:
            return obs.copy()
        return np.concatenate([obs, self._core.exact_observation()], axis=1)

    # the native env's introspection
    @property
    def obs_names(self) -> tuple:
        return self.venv.obs_names

    @property
    def action_names(self) -> tuple:
        return self.venv.action_names

    @property
    def control_dt(self) -> float:
        return float(self.venv.control_dt)

    def _row_infos(self, info: dict, rows=None) -> list[dict]:
        n = self.num_envs
        out = [{} for _ in range(n)]
        for i in (range(n) if rows is None else rows):
            d = {k: float(info[k][i]) for k in INFO_KEYS if k in info}
            if "_termination" in info and info["_termination"][i]:
                d["termination"] = str(info["termination"][i])
            out[i] = d
        return out

    def seed_rows(self, seeds) -> None:
        """Seed row ``i`` of the next :meth:`reset` with ``seeds[i]`` (``num_envs``
        whole numbers >= 0)."""
        seeds = list(seeds)
        if len(seeds) != self.num_envs or not all(
                isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0
                for s in seeds):
            raise ValueError(f"seed_rows needs {self.num_envs} whole numbers >= 0, got "
                             f"{seeds!r}")
        self._seeds = [int(s) for s in seeds]

    def reset(self) -> np.ndarray:
        opts = self._options
        if any(o != opts[0] for o in opts):
            raise ValueError("DrillVecEnv: the native env applies one options dict to "
                             "every row; set_options() with a single dict")
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        obs, info = self.venv.reset(seed=seeds, options=dict(opts[0]) or None)
        self.reset_infos = self._row_infos(info)
        self._reset_seeds()
        self._reset_options()
        return self._with_exact(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(
            self.num_envs, -1)

    def step_wait(self):
        obs, reward, term, trunc, info = self.venv.step(self._actions)
        self._actions = None
        obs = self._with_exact(obs)
        dones = term | trunc
        infos = self._row_infos(info)
        if dones.any():
            rows = np.flatnonzero(dones)
            for i in rows:
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
            new_obs, new_info = self.venv.reset(options={"reset_mask": dones.copy()})
            obs[rows] = self._with_exact(new_obs)[rows]
            for i, ri in zip(range(self.num_envs), self._row_infos(new_info, rows)):
                if dones[i]:
                    self.reset_infos[i] = ri
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    # SB3's attribute plumbing: every row is the same native object
    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        v = getattr(self.venv, attr_name)
        return [v for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        raise NotImplementedError("DrillVecEnv: the rows share one batched native env; "
                                  "call venv.<method> directly")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self):
        return list(self.venv.render() or [])


# -- policies ----------------------------------------------------------------------------
def vecnormalize_path(model_path) -> Path:
    """Where ``scripts/train.py`` saves the ``VecNormalize`` statistics of
    ``model_path``: ``NAME.vecnormalize.pkl`` next to ``NAME.zip``."""
    p = Path(model_path)
    return p.with_name(p.stem + ".vecnormalize.pkl") if p.suffix == ".zip" \
        else p.with_name(p.name + ".vecnormalize.pkl")


def algo_of(model_path) -> str:
    """The SB3 algorithm of a saved model, without unpickling anything: the sidecar
    ``NAME.json``'s ``algo`` if present, else told from the zip's JSON ``data`` (the
    policy class's module, and the algorithm's own hyperparameter names)."""
    p = Path(model_path)
    side = p.with_suffix(".json")
    if side.is_file():
        try:
            algo = json.loads(side.read_text()).get("algo")
        except (ValueError, AttributeError):  # a malformed sidecar: tell from the zip
            algo = None
        if algo in ALGOS:
            return algo
    with zipfile.ZipFile(p) as zf:
        data = json.loads(zf.read("data"))
    mod = str(data.get("policy_class", {}).get("__module__", ""))
    if mod.startswith("sb3_contrib.common.recurrent."):
        return "recurrent_ppo"
    for a in ALGOS:
        if mod.startswith(f"stable_baselines3.{a}."):
            return a
    keys = set(data)
    if "policy_delay" in keys:
        return "td3"
    if "target_entropy" in keys:
        return "sac"
    if "n_epochs" in keys and "clip_range" in keys:
        return "ppo"
    if "n_steps" in keys and "gae_lambda" in keys:
        return "a2c"
    raise ValueError(f"{model_path}: cannot tell the SB3 algorithm (policy module "
                     f"{mod!r}); pass algo=")


def _verified_bytes(path: Path, sha256: str | None) -> bytes:
    """The bytes of ``path``; with ``sha256``, refused unless they hash to it."""
    data = path.read_bytes()
    if sha256 is not None:
        h = hashlib.sha256(data).hexdigest()
        if h != str(sha256).lower():
            from ..controllers.registry import PolicyRefused

            raise PolicyRefused(f"{path}: SHA-256 {h[:16]}... is not the verified "
                                f"{str(sha256)[:16]}... (file changed?); not unpickled")
    return data


def load_model(path, algo: str | None = None, sha256: str | None = None):
    """Load the SB3 model at ``path`` (CPU).  The file is a pickle: trusted sources
    only (:data:`TRUST_WARNING`).  ``sha256``: the expected hash; the bytes that are
    loaded are those that were checked (:class:`~agents.controllers.registry.PolicyRefused` on a
    mismatch, before anything is unpickled)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no model file {path}")
    data = _verified_bytes(path, sha256)
    algo = algo or algo_of(path)
    algos = _algos()
    if algo not in algos:
        raise ImportError(f"{path}: algorithm {algo!r} is not available"
                          + (" (pip install sb3-contrib)" if algo == "recurrent_ppo" else ""))
    return algos[algo].load(io.BytesIO(data), device="cpu")


class ObsNormalizer:
    """The observation transform of a ``VecNormalize`` (``norm_obs``):
    ``clip((obs - mean) / sqrt(var + eps), -clip_obs, clip_obs)``, float32."""

    def __init__(self, mean=None, var=None, clip_obs: float = 10.0, epsilon: float = 1e-8,
                 norm_obs: bool = True):
        self.norm_obs = bool(norm_obs) and mean is not None
        self.mean = None if mean is None else np.array(mean, dtype=np.float64)
        self.var = None if var is None else np.array(var, dtype=np.float64)
        self.clip_obs, self.epsilon = float(clip_obs), float(epsilon)

    @classmethod
    def from_vecnormalize(cls, vn) -> "ObsNormalizer":
        """A snapshot (copy) of a ``VecNormalize`` object's observation statistics."""
        return cls(vn.obs_rms.mean, vn.obs_rms.var, vn.clip_obs, vn.epsilon, vn.norm_obs)

    @classmethod
    def load(cls, path, sha256: str | None = None) -> "ObsNormalizer":
        """From a ``VecNormalize.save`` file (a pickle: trusted sources only);
        ``sha256``: its expected hash, checked on the bytes before unpickling them."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no VecNormalize statistics file {path}")
        data = _verified_bytes(path, sha256)
        vn = pickle.loads(data)  # noqa: S301 -- documented: trusted files only
        return cls.from_vecnormalize(vn)

    @classmethod
    def identity(cls) -> "ObsNormalizer":
        return cls(norm_obs=False)

    def __call__(self, obs) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        if not self.norm_obs:
            return obs.astype(np.float32)
        z = (obs - self.mean) / np.sqrt(self.var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)


class SB3Policy(Controller):
    """A saved Stable-Baselines3 policy as a controller (``kind="rl"``).

    ``act`` normalises the observation with the saved ``VecNormalize`` statistics
    and returns ``model.predict(obs, deterministic=True)`` (float32, in the env's
    action box).  A recurrent policy (sb3-contrib ``RecurrentPPO``) carries its LSTM
    state from step to step; :meth:`reset` clears it (run it with ``reset`` at every
    episode start, as :func:`agents.controllers.runner.run_episode` does).  ``name`` is the model file's stem; ``action_set`` and the
    observation size come from the model and must match the env.

    Loading is explicit: only ``path`` (and ``vecnormalize``, default
    :func:`vecnormalize_path` of ``path``) are read.  **Both are pickles -- load only
    files from a trusted source** (:data:`TRUST_WARNING`).

    Parameters
    ----------
    env : gymnasium.Env
        The scalar ``DrillString`` env the policy will act in.
    path : str or Path
        The model ``.zip``.
    vecnormalize : str, Path, False or None
        The statistics file; ``None``: the default path, which must exist;
        ``False``: raw observations (a model trained without ``VecNormalize``).
    deterministic : bool
        Deterministic actions (default True).
    algo : str, optional
        ``ppo``, ``sac``, ``td3``, ... (default: read from the zip).
    model, normalizer : optional
        An in-memory model and :class:`ObsNormalizer` instead of files (used by the
        training script's evaluation callback); then ``path`` only names it.
    sha256, vecnormalize_sha256 : str, optional
        Expected SHA-256 of ``path`` and of the statistics file: checked on the bytes
        that are unpickled (:class:`~agents.controllers.registry.PolicyRefused` on a mismatch).
        The registry passes the hashes it verified against the policy manifest.
    """

    kind = "rl"
    name = "sb3"
    obs_modes = ("full", "surface", "field")

    def __init__(self, env, obs_mode: str | None = None, path=None, vecnormalize=None,
                 deterministic: bool = True, algo: str | None = None, model=None,
                 normalizer: ObsNormalizer | None = None, name: str | None = None,
                 sha256: str | None = None, vecnormalize_sha256: str | None = None):
        u = env.unwrapped
        if model is None:
            if path is None:
                raise TypeError("SB3Policy needs path= (the model .zip) or model=")
            model = load_model(path, algo, sha256=sha256)
        if normalizer is None:
            if vecnormalize is False:
                normalizer = ObsNormalizer.identity()
            else:
                if vecnormalize is None:
                    if path is None:
                        raise TypeError("SB3Policy(model=...) needs normalizer= or "
                                        "vecnormalize=")
                    vecnormalize = vecnormalize_path(path)
                normalizer = ObsNormalizer.load(vecnormalize, sha256=vecnormalize_sha256)
        self.model, self.normalizer = model, normalizer
        self.recurrent = hasattr(model.policy, "lstm_actor")
        self._state, self._start = None, True
        self.deterministic = bool(deterministic)
        self.name = name or (Path(path).stem if path is not None else "sb3")
        # the env's action set (the registry builds the env from the sidecar's); the
        # shape check below catches a model made for another action set's size
        self.action_set = getattr(u, "action_set", "full")
        if obs_mode is None:
            obs_mode = getattr(u, "obs_set", "full")
        super().__init__(env, obs_mode=obs_mode)
        # an asymmetric policy (agents.rl.asymmetric): the actor reads the first
        # actor_dims entries, the critic's privileged rest is fed zeros (never read)
        self.actor_dims = getattr(model.policy, "actor_dims", None)
        n_model = int(np.prod(model.observation_space.shape))
        self._pad = 0 if self.actor_dims is None else n_model - int(self.actor_dims)
        if self._pad and tuple(u.observation_space.shape) != (int(self.actor_dims),):
            raise ValueError(f"{self.name}: the policy's actor observes "
                             f"{self.actor_dims} entries, the env gives "
                             f"{u.observation_space.shape} (obs mode?)")
        elif not self._pad and tuple(model.observation_space.shape) != tuple(
                u.observation_space.shape):
            raise ValueError(f"{self.name}: the model observes {model.observation_space.shape}"
                             f", the env gives {u.observation_space.shape} (obs mode?)")
        if tuple(model.action_space.shape) != tuple(u.action_space.shape):
            raise ValueError(f"{self.name}: the model acts in {model.action_space.shape}, "
                             f"the env's action space is {u.action_space.shape}")

    @classmethod
    def from_env(cls, env, path=None, **kwargs) -> "SB3Policy":
        return cls(env, path=path, **kwargs)

    @classmethod
    def from_file(cls, path, env, vecnormalize=None, **kwargs) -> "SB3Policy":
        """Load the model ``path`` (and its statistics) for ``env``.  Pickles: trusted
        files only."""
        return cls(env, path=path, vecnormalize=vecnormalize, **kwargs)

    def reset(self, seed: int | None = None) -> None:
        self._state, self._start = None, True  # the LSTM state of a recurrent policy

    def act(self, obs, info=None) -> np.ndarray:
        if self._pad:
            obs = np.concatenate([np.asarray(obs, dtype=np.float32).reshape(-1),
                                  np.zeros(self._pad, dtype=np.float32)])
        z = self.normalizer(obs)
        if self.recurrent:
            a, self._state = self.model.predict(z, state=self._state,
                                                episode_start=np.array([self._start]),
                                                deterministic=self.deterministic)
            self._start = False
        else:
            a, _ = self.model.predict(z, deterministic=self.deterministic)
        return np.clip(np.asarray(a, dtype=np.float32).reshape(-1), -1.0, 1.0)


def write_sidecar(model_path, obs: str, action_set: str, algo: str, **meta) -> Path:
    """Write the registry sidecar ``NAME.json`` next to ``NAME.zip``."""
    p = Path(model_path)
    side = p.with_suffix(".json")
    d = {"obs": obs, "action_set": action_set, "loader": "agents.rl.sb3:SB3Policy",
         "description": meta.pop("description", f"{algo.upper()} policy {p.stem}"),
         "algo": algo, **meta}
    side.write_text(json.dumps(d, indent=2, default=str) + "\n")
    return side
