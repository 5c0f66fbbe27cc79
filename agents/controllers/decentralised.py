"""Decentralised composite control: a surface controller and a downhole absorber law, each
on its own side's signals only, runnable as the two agents of the PettingZoo env
(:class:`drill_env.envs.multiagent.DrillStringParallelEnv`) or as one controller of the
single-agent env, with identical results.

* **surface** -- :class:`~agents.controllers.softtorque.SoftTorque` on the table and drawworks voltages
  (action channels ``V_CD``, ``V_c``), reading the surface agent's info only
  (:data:`drill_env.envs.multiagent.SURFACE_INFO`: :data:`~agents.controllers.base.SURFACE_SIGNALS` and
  the held voltages).
* **downhole** -- an absorber law on ``K_mr``, ``C_mr``: one of
  :data:`agents.controllers.semiactive.LAWS` (skyhook, groundhook, on-off, clipped-optimal) or
  ``"fixed"`` (held at :class:`agents.controllers.semiactive.FixedTuning`, 0.2 % / 100 %), reading the
  downhole agent's info only (:data:`drill_env.envs.multiagent.DOWNHOLE_INFO`: the signals a
  tool at the absorber measures, :data:`drill_env.task.sensing.LOCAL_SIGNALS`).

In the single-agent env :meth:`Decentralised.act` splits the flat ``info`` into exactly
those two dicts (:meth:`Decentralised.split`, :func:`drill_env.envs.multiagent.split_info`)
before either part sees it, so neither can read the other side's signals there either.
Both parts read physical ``info`` signals through :class:`agents.controllers.base.Measurements`:
exact under ``full``/``surface`` (the surface part in mode ``"surface"``), and under the
``field`` preset (mode ``"field"``) only the field measurements: the surface part the
noisy surface signals and the telemetry, the downhole part the tool's noisy signals.

>>> from drill_env.envs.multiagent import DrillStringParallelEnv
>>> env = DrillStringParallelEnv(sensing="field", episode_s=1.0)
>>> obs, infos = env.reset(seed=0)
>>> ctrl = Decentralised(env, law="skyhook")
>>> ctrl.reset(seed=0)
>>> obs, rew, term, trunc, infos = env.step(ctrl.actions(obs, infos))
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .base import Controller, episode_scenario

__all__ = ["Decentralised"]


def _base_env(env):
    """The single-agent DrillStringEnv of ``env`` (itself, or a parallel env's ``env``)."""
    inner = getattr(env, "env", None)
    if inner is not None and hasattr(env, "possible_agents"):
        return inner
    return env


class Decentralised(Controller):
    """SoftTorque (surface agent) + an absorber law (downhole agent); module docstring.

    Parameters
    ----------
    env : DrillStringEnv or DrillStringParallelEnv
        Reset before building (the parts read the episode's set-points).
    law : str
        ``"fixed"`` or a key of :data:`agents.controllers.semiactive.LAWS`.
    surface_kw : dict, optional
        Keyword arguments of :class:`~agents.controllers.softtorque.SoftTorque`.
    **tuning
        Fields of the law's tuning dataclass.
    """

    name = "decentralised"
    action_set = "full"

    def __init__(self, env, obs_mode: str = "full", law: str = "fixed",
                 surface_kw: dict | None = None, **tuning):
        from .fixed import FixedAbsorber
        from .semiactive import LAWS, FixedTuning
        from .softtorque import SoftTorque

        base = _base_env(env)
        episode_scenario(base, "Decentralised")
        super().__init__(base, obs_mode)
        field = getattr(base.unwrapped, "obs_set", "full") == "field"
        self.surface = SoftTorque(base, obs_mode="field" if field else "surface",
                                  **dict(surface_kw or {}))
        if law == "fixed":
            kw = {**dataclasses.asdict(FixedTuning()), **tuning}
            self.downhole = FixedAbsorber(base, "field" if field else "full", **kw)
        elif law in LAWS:
            self.downhole = LAWS[law](base, "field" if field else "full", **tuning)
        else:
            raise ValueError(f"law must be 'fixed' or one of {sorted(LAWS)}, got {law!r}")
        self.law = law
        self.name = f"decentralised_{law}"

    def reset(self, seed: int | None = None) -> None:
        self.surface.reset(seed)
        self.downhole.reset(seed)

    # -- the two agents -------------------------------------------------------------
    def act_surface(self, obs, info: dict) -> np.ndarray:
        """``(V_CD, V_c)`` actions from the surface agent's observation and info."""
        return np.asarray(self.surface.act(obs, info), dtype=np.float32)[:2].copy()

    def act_downhole(self, obs, info: dict) -> np.ndarray:
        """``(K_mr, C_mr)`` actions from the downhole agent's observation and info."""
        return np.asarray(self.downhole.act(obs, info), dtype=np.float32)[2:].copy()

    def actions(self, observations: dict, infos: dict) -> dict:
        """The PettingZoo env's action dict."""
        return {"surface": self.act_surface(observations["surface"], infos["surface"]),
                "downhole": self.act_downhole(observations["downhole"], infos["downhole"])}

    # -- the single-agent env -------------------------------------------------------
    def split(self, info: dict) -> tuple[dict, dict]:
        """The surface and downhole agents' infos out of a flat ``info``."""
        from drill_env.envs.multiagent import split_info

        return split_info(info, "surface"), split_info(info, "downhole")

    def act(self, obs, info: dict) -> np.ndarray:
        info_s, info_d = self.split(info)
        core = self.env.core
        obs_d = core.local_obs()[0]
        return np.concatenate([self.act_surface(obs, info_s), self.act_downhole(obs_d, info_d)])

    @classmethod
    def from_env(cls, env, **kwargs) -> "Decentralised":
        kwargs.pop("quick", None)
        base = _base_env(env)
        if base.unwrapped.scenario is None:
            base.reset(seed=0)
        return cls(env, **kwargs)
