"""Residual policies: a learned correction on top of a classical controller.

The action sent to the rig is the base controller's plus a scaled policy output,

.. math::  a = \\mathrm{clip}(a_\\mathrm{base} + s\\,a_\\mathrm{RL},\\ -1,\\ 1),
           \\qquad a_\\mathrm{RL} \\in [-1, 1]^n,\\ 0 < s \\le 2,

(residual reinforcement learning: Johannink et al., ICRA 2019; Silver et al.,
arXiv:1812.06298).  With ``a_RL = 0`` the rig runs the base controller exactly, so
training starts from the classical design and the policy learns what it misses --
here, for instance, scenario-dependent absorber settings and feed corrections on top
of SoftTorque + absorber (:class:`agents.controllers.composite.Composite`).

* :class:`RowView` -- what a :class:`~agents.controllers.base.Controller` reads of a scalar
  env (scenario, control period, action mapping), for one row of a native
  :class:`~drill_env.envs.vector.DrillStringVectorEnv`, so the *unchanged* classical
  controllers run inside vectorised training.
* :class:`ResidualVectorEnv` -- the native vector env whose actions are residuals:
  one base controller per row (rebuilt at every reset of the row, for the row's
  scenario), fed the row's observation and scalar ``info`` exactly as the scalar env
  gives them.  :class:`agents.rl.sb3.DrillVecEnv` wraps it like the plain native env.
* :class:`ResidualPolicy` -- the deployed controller: base controller + a saved SB3
  policy, through the same formula; the benchmark loads it from a policy sidecar
  (``"loader": "agents.rl.residual:ResidualPolicy"``).

The base controller runs in the row's observation mode (``obs="surface"``: the base
sees only surface signals, as the policy does).
"""

from __future__ import annotations

import numpy as np

from gymnasium.vector import VectorWrapper

from ..controllers.base import Controller

__all__ = ["RowView", "ResidualVectorEnv", "ResidualPolicy", "check_scale", "combine"]


def check_scale(scale) -> float:
    """The residual scale ``s`` as a float in ``(0, 2]`` (ValueError otherwise)."""
    try:
        s = float(scale)
    except (TypeError, ValueError):
        raise ValueError(f"residual scale must be a number in (0, 2], got {scale!r}") from None
    if not 0.0 < s <= 2.0:
        raise ValueError(f"residual scale must be in (0, 2], got {scale!r}")
    return s


def combine(base_action, residual, scale: float) -> np.ndarray:
    """``clip(base + scale * clip(residual, -1, 1), -1, 1)`` as float32 (one formula
    for training and deployment)."""
    r = np.clip(np.asarray(residual, dtype=np.float64), -1.0, 1.0)
    a = np.asarray(base_action, dtype=np.float64) + scale * r
    return np.clip(a, -1.0, 1.0).astype(np.float32)


class RowView:
    """Row ``i`` of a native vector env, seen as a scalar env by a controller.

    Provides what :class:`~agents.controllers.base.Controller` and the classical controllers
    read: ``unwrapped`` (itself), ``scenario``, ``action_set``, ``obs_set``,
    ``control_dt``, ``episode_s``, ``action_space``, ``observation_space``, ``actuator_rate``,
    :meth:`physical_to_action` and :meth:`action_to_physical`.  ``reset``/``step``
    are not available (the vector env steps all rows at once).
    """

    def __init__(self, venv, i: int):
        self._venv = venv
        self.i = int(i)
        core = venv.core
        self.action_set = core.actions.action_set
        self.obs_set = core.obs_set
        self.control_dt = float(venv.control_dt)
        self.episode_s = float(core.horizon) * self.control_dt
        self.action_space = venv.single_action_space
        self.observation_space = venv.single_observation_space

    @property
    def unwrapped(self):
        return self

    @property
    def actuator_rate(self) -> np.ndarray:
        """As :attr:`drill_env.envs.drill_string.CoreViews.actuator_rate` (every row's)."""
        return np.array(self._venv.core.actions.rate, dtype=float)

    @property
    def scenario(self):
        ep = self._venv.core.episodes[self.i]
        return None if ep is None else ep.scenario

    def physical_to_action(self, **inputs) -> np.ndarray:
        """As :meth:`drill_env.envs.drill_string.DrillStringEnv.physical_to_action`, for this row."""
        return self._venv.core.actions.to_action(rows=[self.i], **inputs)[0].astype(np.float32)

    def action_to_physical(self, action) -> dict:
        """The physical inputs ``action`` would command now for this row (no lag)."""
        from drill_env.task.rig import INPUT_NAMES

        am = self._venv.core.actions
        z = am.z_held[self.i:self.i + 1].copy()
        z[0, am.channels] = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return dict(zip(INPUT_NAMES, am._from_z(z, [self.i])[0].tolist()))


class ResidualVectorEnv(VectorWrapper):
    """A :class:`~drill_env.envs.vector.DrillStringVectorEnv` acting on residuals.

    Parameters
    ----------
    env : DrillStringVectorEnv
        The native vector env (its action space is kept: residuals in ``[-1, 1]``).
    base : str
        Registered controller name (:mod:`agents.controllers.registry`) of the base controller;
        its ``action_set`` must be the env's.
    base_kw : dict, optional
        Extra ``from_env`` keyword arguments of the base (e.g. a fixed absorber
        setting instead of a per-episode grid search).
    scale : float
        The residual scale ``s`` (see the module docstring).

    ``base_actions`` holds the base controllers' last actions ``(N, n)``.
    Autoreset (``NEXT_STEP``) and ``reset(options={"reset_mask": m})`` rebuild the
    base controllers of the rows that start a new episode.
    """

    def __init__(self, env, base: str, base_kw: dict | None = None, scale: float = 0.25):
        super().__init__(env)
        from ..controllers import registry

        self.base, self.base_kw = str(base), dict(base_kw or {})
        registry.get(self.base)  # unknown name: KeyError now, not at the first reset
        self.scale = check_scale(scale)
        n = self.num_envs
        self.views = [RowView(env, i) for i in range(n)]
        self.controllers: list = [None] * n
        self._obs = None
        self._pending = np.zeros(n, dtype=bool)
        self.base_actions = np.zeros((n,) + env.single_action_space.shape, dtype=np.float32)

    def _rebuild(self, rows) -> None:
        from ..controllers import registry

        for i in rows:
            c = registry.make(self.base, self.views[i], **self.base_kw)
            if c.action_set != self.views[i].action_set:
                raise ValueError(f"base {self.base!r} acts on {c.action_set!r}, the env on "
                                 f"{self.views[i].action_set!r}")
            c.reset(seed=None)
            self.controllers[i] = c

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        mask = (options or {}).get("reset_mask")
        rows = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask)
        self._rebuild(rows)
        self._obs = obs
        self._pending[rows] = False  # rows left out keep a pending native autoreset
        return obs, info

    def step(self, actions):
        core = self.env.core
        residual = np.asarray(actions, dtype=np.float64).reshape(self.base_actions.shape)
        if not np.all(np.isfinite(residual)):
            raise ValueError(f"action must be finite (no NaN or inf), got {actions!r}")
        table = core.info_table()
        for i, c in enumerate(self.controllers):
            if not self._pending[i]:
                self.base_actions[i] = c.act(self._obs[i], core.info_row(i, table))
        full = combine(self.base_actions, residual, self.scale)
        obs, reward, term, trunc, info = self.env.step(full)
        autoreset = np.flatnonzero(self._pending)
        if len(autoreset):  # the native env reset these rows in this step
            self._rebuild(autoreset)
        self._pending = term | trunc
        self._obs = obs
        return obs, reward, term, trunc, info


class ResidualPolicy(Controller):
    """A base controller plus a saved SB3 residual policy (``kind="rl"``).

    ``act`` returns :func:`combine` of the base's action and the policy's
    (deterministic by default).  The policy files are pickles: load only trusted
    files (:data:`agents.rl.sb3.TRUST_WARNING`).

    Parameters
    ----------
    env : gymnasium.Env
        The scalar ``DrillString`` env.
    path : str or Path
        The residual policy ``.zip`` (with its ``.vecnormalize.pkl``).
    base, base_kw, scale
        As for :class:`ResidualVectorEnv` (the values training used; the sidecar
        written by the training script carries them).
    **policy_kw
        Passed to :class:`agents.rl.sb3.SB3Policy` (``deterministic``, ``algo``,
        ``model``, ``normalizer``, ``vecnormalize``).
    """

    kind = "rl"
    name = "residual"
    obs_modes = ("full", "surface", "field")

    def __init__(self, env, obs_mode: str | None = None, path=None, base: str | None = None,
                 base_kw: dict | None = None, scale: float = 0.25, name: str | None = None,
                 **policy_kw):
        from ..controllers import registry
        from .sb3 import SB3Policy

        if base is None:
            raise TypeError("ResidualPolicy needs base= (the registered base controller)")
        self.policy = SB3Policy(env, obs_mode=obs_mode, path=path, name=name, **policy_kw)
        self.action_set = self.policy.action_set
        super().__init__(env, obs_mode=self.policy.obs_mode)
        self.name = self.policy.name
        self.base = registry.make(base, env, **dict(base_kw or {}))
        self.scale = check_scale(scale)

    @classmethod
    def from_env(cls, env, path=None, **kwargs) -> "ResidualPolicy":
        return cls(env, path=path, **kwargs)

    def reset(self, seed: int | None = None) -> None:
        self.base.reset(seed=seed)
        self.policy.reset(seed=seed)

    def act(self, obs, info):
        return combine(self.base.act(obs, info), self.policy.act(obs, info), self.scale)


# -- training glue (agents/rl/training.py) --------------------------------------------------
RESIDUAL_KEYS = ("base", "base_kw", "scale")


def residual_spec(spec) -> dict | None:
    """A config's ``residual`` block, validated: ``{"base": name, "base_kw": {...},
    "scale": s}`` (``None``/absent: no residual)."""
    if spec is None:
        return None
    if not isinstance(spec, dict) or "base" not in spec:
        raise ValueError(f"residual must be a mapping with a 'base' controller name, got "
                         f"{spec!r}")
    unknown = set(spec) - set(RESIDUAL_KEYS)
    if unknown:
        raise ValueError(f"residual: unknown keys {sorted(unknown)}; known: {RESIDUAL_KEYS}")
    from ..controllers import registry

    registry.get(spec["base"])
    return {"base": str(spec["base"]), "base_kw": dict(spec.get("base_kw") or {}),
            "scale": check_scale(spec.get("scale", 0.25))}


def training_vec_env(n_envs: int, env_kw: dict, residual: dict | None = None,
                     privileged: bool = False):
    """The SB3 training env: :class:`agents.rl.sb3.DrillVecEnv` over the native vector
    env, through :class:`ResidualVectorEnv` when ``residual`` is given; ``privileged``:
    the exact state appended for an asymmetric critic (:mod:`agents.rl.asymmetric`)."""
    from drill_env.envs.vector import DrillStringVectorEnv

    from .sb3 import DrillVecEnv

    if residual is None:
        return DrillVecEnv(n_envs, privileged=privileged, **env_kw)
    return DrillVecEnv(venv=ResidualVectorEnv(DrillStringVectorEnv(num_envs=n_envs, **env_kw),
                                              **residual), privileged=privileged)


def policy_controller(env, residual: dict | None = None, **policy_kw) -> Controller:
    """The controller running a policy in the scalar ``env``: an
    :class:`agents.rl.sb3.SB3Policy`, or a :class:`ResidualPolicy` on ``residual``'s base."""
    if residual is None:
        from .sb3 import SB3Policy

        return SB3Policy(env, **policy_kw)
    return ResidualPolicy(env, **residual, **policy_kw)


def sidecar_meta(residual: dict | None) -> dict:
    """The registry sidecar entries that make the benchmark load a residual policy
    with its base (``loader`` and ``kwargs``); empty without a residual."""
    if residual is None:
        return {}
    return {"loader": "agents.rl.residual:ResidualPolicy", "kwargs": dict(residual)}
