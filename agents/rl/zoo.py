"""RL Baselines3 Zoo glue: the env wrappers that express the project-only training keys
in a form ``rl_zoo3.train`` accepts.

The files in ``agents/hyperparams/`` are zoo hyperparameter files: the ``DrillString-v0``
mapping holds only keys the zoo's ``ExperimentManager`` knows (the algorithm's keyword
arguments, ``n_envs``, ``n_timesteps``, ``policy``, ``normalize``, ``policy_kwargs`` as
a Python expression, ``env_kwargs``, ``env_wrapper``), so::

    python -m rl_zoo3.train --algo ppo --env DrillString-v1 --gym-packages drill_env \\
        -conf agents/hyperparams/ppo.yml

trains with them unchanged (the zoo keys hyperparameters by env id: ``ppo.yml`` repeats
its ``DrillString-v0`` mapping as ``DrillString-v1``, the other files have the v0 id
only).  Two of the project's training options are wrappers here,
listed under ``env_wrapper`` (the zoo applies them to every scalar env, outside its
``Monitor``, in the order listed; :func:`agents.rl.train_config.load_config` reads the same
entries back (:data:`agents.rl.train_config.ZOO_WRAPPERS`) as the ``residual`` block and the
``reward_floor`` of ``scripts/train.py``, which applies them to the native vector env instead):

* :class:`ResidualWrapper` -- ``{agents.rl.zoo.ResidualWrapper: {base: NAME, base_kw:
  {...}, scale: S}}``: the policy's action is a residual on a classical controller's,
  ``a = clip(a_base + S a_RL, -1, 1)`` (:func:`agents.rl.residual.combine`), the base
  rebuilt at every reset for the episode's scenario, as
  :class:`agents.rl.residual.ResidualVectorEnv` does for each row.
* :class:`RewardFloorWrapper` -- ``{agents.rl.zoo.RewardFloorWrapper: {floor: F}}``: every
  step reward raised to at least ``F`` (< 0), as :func:`agents.rl.training.RewardFloor`.
  The zoo's ``Monitor`` sits inside it, so its logged returns are the env's.

The keys only ``scripts/train.py`` reads (its SI evaluation block ``eval`` and
``checkpoint_freq``) sit in the file's top-level ``project`` mapping, which the zoo
never reads (it takes only the env id's mapping); the zoo's own ``--eval-freq`` and
``--save-freq`` options play their part there.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

__all__ = ["ResidualWrapper", "RewardFloorWrapper"]


class ResidualWrapper(gym.Wrapper):
    """A scalar ``DrillString`` env whose actions are residuals on a base controller.

    Parameters
    ----------
    env : gymnasium.Env
        The scalar env (any wrappers around ``DrillStringEnv``); its action space is
        kept (residuals in ``[-1, 1]``).
    base : str
        Registered controller name (:mod:`agents.controllers.registry`) of the base controller.
    base_kw : dict, optional
        Extra ``from_env`` keyword arguments of the base.
    scale : float
        The residual scale ``s`` in ``(0, 2]``.

    ``base_action`` holds the base controller's last action.
    """

    def __init__(self, env, base: str, base_kw: dict | None = None, scale: float = 0.25):
        super().__init__(env)
        from ..controllers import registry
        from .residual import check_scale

        self.base, self.base_kw = str(base), dict(base_kw or {})
        registry.get(self.base)  # unknown name: KeyError now, not at the first reset
        self.scale = check_scale(scale)
        self.controller = None
        self._obs = self._info = None
        self.base_action = np.zeros(env.action_space.shape, dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        from ..controllers import registry

        obs, info = self.env.reset(seed=seed, options=options)
        c = registry.make(self.base, self.env, **self.base_kw)
        if c.action_set != self.env.unwrapped.action_set:
            raise ValueError(f"base {self.base!r} acts on {c.action_set!r}, the env on "
                             f"{self.env.unwrapped.action_set!r}")
        c.reset(seed=None)
        self.controller, self._obs, self._info = c, obs, info
        return obs, info

    def step(self, action):
        from .residual import combine

        if self.controller is None:
            raise RuntimeError("ResidualWrapper: call reset() before step()")
        residual = np.asarray(action, dtype=np.float64).reshape(self.base_action.shape)
        if not np.all(np.isfinite(residual)):
            raise ValueError(f"action must be finite (no NaN or inf), got {action!r}")
        self.base_action = np.asarray(self.controller.act(self._obs, self._info),
                                      dtype=np.float32).reshape(self.base_action.shape)
        obs, reward, term, trunc, info = self.env.step(
            combine(self.base_action, residual, self.scale))
        self._obs, self._info = obs, info
        return obs, reward, term, trunc, info


class RewardFloorWrapper(gym.RewardWrapper):
    """Every step reward raised to at least ``floor`` (a finite number < 0; training
    only: see :func:`agents.rl.training.RewardFloor` for why)."""

    def __init__(self, env, floor: float):
        super().__init__(env)
        from .training import reward_floor

        self.floor = reward_floor(floor)
        if self.floor is None:
            raise ValueError("RewardFloorWrapper needs floor= (a finite number < 0)")

    def reward(self, reward):
        return max(float(reward), self.floor)

