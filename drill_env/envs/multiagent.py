"""The main rig as a two-agent PettingZoo ``ParallelEnv``: decentralised control.

>>> from drill_env.envs.multiagent import DrillStringParallelEnv
>>> env = DrillStringParallelEnv(sensing="field")          # pettingzoo installed: ".[marl]"
>>> obs, infos = env.reset(seed=0)
>>> obs, rew, term, trunc, infos = env.step({"surface": [0, 0], "downhole": [0.5, 1]})

Two agents act on one :class:`~drill_env.envs.drill_string.DrillStringEnv` (``action_set="full"``) at
the same control instants:

==========  ================================  ===============================================
agent       actions ``Box(-1, 1, (2,))``      observation
==========  ================================  ===============================================
surface     ``V_CD``, ``V_c`` (the action     the env's observation under the ``sensing``
            table's rows 0, 1)                preset (:mod:`drill_env.task.sensing`: ``field`` =
                                              surface signals + MWD telemetry), less the
                                              absorber's held ``k_mr``, ``c_mr`` (commanded
                                              downhole, unknown at the surface)
downhole    ``K_mr``, ``C_mr`` (rows 2, 3)    the downhole-local signals at the control rate,
                                              no telemetry (:data:`drill_env.task.sensing.
                                              LOCAL_SPEC`: BHA acceleration and velocity,
                                              stroke and stroke rate across the absorber,
                                              WOB/TOB from the sub, bit speed, its own
                                              ``k_mr``, ``c_mr``, the programmed set-points;
                                              with ``noise_downhole`` under ``field``)
==========  ================================  ===============================================

* Reward: the env's (minus the smoothness-index integrand over the period), the same to
  both agents (a cooperative team).
* Episode end: both agents leave together (``agents`` becomes empty) on the env's
  termination or truncation (``episode_s``, default 60 s); a terminated step carries the
  reason in both infos (``termination``).
* Infos: per agent the physical signals its side measures, exact (like the env's
  ``info``): surface :data:`drill_env.task.sensing.SURFACE_SIGNALS` + ``input_v_cd``,
  ``input_v_c``; downhole :data:`drill_env.task.sensing.LOCAL_SIGNALS` + ``input_k_mr``,
  ``input_c_mr``; under ``field`` also that side's measurements
  (:data:`SURFACE_FIELD_INFO`: the noisy surface ``meas_*`` and the telemetered ``mwd_*``;
  :data:`DOWNHOLE_FIELD_INFO`: the tool's noisy ``tool_*``; see :mod:`drill_env.task.sensing`).
  The env's whole flat ``info`` (the truth, for evaluation) is
  :attr:`DrillStringParallelEnv.last_info`.
* Seeding: ``reset(seed=s)`` is the env's ``reset(seed=s)``, so an episode equals the
  single-agent env's with the same seed and the concatenated actions, bit for bit.
  ``reset(options=...)`` takes the env's reset options; other keys (PettingZoo's API test
  passes ``{"options": 1}``) are ignored with a warning.
* Arguments: ``sensing`` (default ``"field"``), ``render_mode`` (``"rgb_array"``), and
  every keyword of :class:`~drill_env.envs.drill_string.DrillStringEnv` but ``action_set``, ``obs`` and
  ``model`` (the main rig only).
"""

from __future__ import annotations

import functools

import numpy as np

import gymnasium as gym
from gymnasium import spaces

try:  # an optional dependency: pip install -e ".[marl]"
    from pettingzoo import ParallelEnv
except ImportError:  # pragma: no cover - exercised without pettingzoo
    ParallelEnv = object

from ..task.rig import RESET_OPTIONS
from .drill_string import DrillStringEnv
from ..task.sensing import FIELD_INFO_KEYS, LOCAL_NAMES, LOCAL_SIGNALS, SURFACE_SIGNALS

__all__ = ["DrillStringParallelEnv", "AGENTS", "parallel_env", "SURFACE_INFO", "DOWNHOLE_INFO",
           "SURFACE_FIELD_INFO", "DOWNHOLE_FIELD_INFO"]

AGENTS = ("surface", "downhole")
#: the channels (action-table rows) of each agent
CHANNELS = {"surface": (0, 1), "downhole": (2, 3)}
SURFACE_INFO = SURFACE_SIGNALS + ("input_v_cd", "input_v_c")
DOWNHOLE_INFO = LOCAL_SIGNALS + ("input_k_mr", "input_c_mr")
#: the ``field`` measurements of each side (added to its info under ``sensing="field"``)
SURFACE_FIELD_INFO = tuple(k for k in FIELD_INFO_KEYS if not k.startswith("tool_"))
DOWNHOLE_FIELD_INFO = tuple(k for k in FIELD_INFO_KEYS if k.startswith("tool_"))
_HIDDEN_AT_SURFACE = ("k_mr", "c_mr")


def split_info(info: dict, side: str) -> dict:
    """The part of a flat ``info`` the agent ``side`` sees (module docstring)."""
    keys, field = ((SURFACE_INFO, SURFACE_FIELD_INFO) if side == "surface"
                   else (DOWNHOLE_INFO, DOWNHOLE_FIELD_INFO))
    out = {k: info[k] for k in keys}
    if "mwd_age" in info:
        out.update((k, info[k]) for k in field)
    return out


class DrillStringParallelEnv(ParallelEnv):
    """Surface and downhole agents on the main rig (module docstring)."""

    metadata = {"name": "drill_string_v0", "render_modes": ["rgb_array"],
                "is_parallelizable": True}

    def __init__(self, render_mode: str | None = None, sensing="field", **kwargs):
        if ParallelEnv is object:
            raise ImportError("drill_env.envs.multiagent needs pettingzoo: pip install -e "
                              "\".[marl]\"")
        for k in ("action_set", "obs", "model"):
            if k in kwargs:
                raise TypeError(f"DrillStringParallelEnv: {k!r} is fixed (action_set='full', "
                                f"the observation by sensing, the main rig)")
        self.env = DrillStringEnv(render_mode=render_mode, action_set="full", sensing=sensing,
                                  **kwargs)
        self.render_mode = render_mode
        self.possible_agents = list(AGENTS)
        self.agents: list = []
        core = self.env.core
        names = core.obs_names
        self.surface_index = np.array([j for j, n in enumerate(names)
                                       if n not in _HIDDEN_AT_SURFACE], dtype=np.int64)
        self.surface_names = tuple(names[j] for j in self.surface_index)
        self.downhole_names = LOCAL_NAMES
        clip = float(core.observer.clip)
        self._obs_spaces = {
            "surface": spaces.Box(-clip, clip, (len(self.surface_index),), np.float32),
            "downhole": spaces.Box(-clip, clip, (len(LOCAL_NAMES),), np.float32)}
        self._act_spaces = {a: spaces.Box(-1.0, 1.0, (2,), np.float32) for a in AGENTS}
        self.last_info: dict = {}
        self._warned = False

    # -- spaces (the same objects every call) ---------------------------------------
    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return self._obs_spaces[agent]

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return self._act_spaces[agent]

    @property
    def control_dt(self) -> float:
        return self.env.control_dt

    @property
    def scenario(self):
        return self.env.scenario

    # -- API ------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        if options:
            extra = sorted(set(options) - set(RESET_OPTIONS), key=str)
            if extra:
                if not self._warned:
                    gym.logger.warn(f"DrillStringParallelEnv.reset ignores options {extra} "
                                    f"(known: {list(RESET_OPTIONS)})")
                    self._warned = True
                options = {k: v for k, v in options.items() if k in RESET_OPTIONS}
        obs, info = self.env.reset(seed=seed, options=options or None)
        self.agents = list(AGENTS)
        self.last_info = info
        return self._observations(obs), self._infos(info)

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("call reset() before step() (the episode is over)")
        a = np.zeros(4, dtype=np.float64)
        for agent in AGENTS:
            if agent not in actions:
                raise KeyError(f"no action for agent {agent!r}")
            a[list(CHANNELS[agent])] = self.env.core.actions.check(actions[agent], (2,))
        unknown = set(actions) - set(AGENTS)
        if unknown:
            raise KeyError(f"unknown agents {sorted(unknown, key=str)}; agents: {list(AGENTS)}")
        obs, reward, term, trunc, info = self.env.step(a)
        self.last_info = info
        observations = self._observations(obs)
        infos = self._infos(info)
        rewards = {ag: float(reward) for ag in AGENTS}
        terminations = {ag: bool(term) for ag in AGENTS}
        truncations = {ag: bool(trunc) for ag in AGENTS}
        if term:
            for ag in AGENTS:
                infos[ag]["termination"] = info["termination"]
        if term or trunc:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _observations(self, obs) -> dict:
        return {"surface": np.asarray(obs, dtype=np.float32)[self.surface_index],
                "downhole": self.env.core.local_obs()[0]}

    @staticmethod
    def _infos(info) -> dict:
        return {"surface": split_info(info, "surface"), "downhole": split_info(info, "downhole")}

    def render(self):
        return self.env.render()

    def close(self):
        self.env.close()

    def state(self) -> np.ndarray:
        """The global state for centralised critics: the env's ``full``-layout exact
        observation (every signal, no noise, no telemetry)."""
        core = self.env.core
        return core.observer(core.batch, core.batch.T)[0]


def parallel_env(**kwargs) -> DrillStringParallelEnv:
    """PettingZoo's conventional constructor name."""
    return DrillStringParallelEnv(**kwargs)
