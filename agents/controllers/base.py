"""The controller interface every baseline and every policy implements.

A controller maps the environment's observation (and ``info``) to an action in the
env's normalised action space ``Box(-1, 1)``::

    obs, info = env.reset(seed=0)            # draws the episode's scenario
    ctrl = SomeController.from_env(env)      # designed for it (scenario, parameters)
    ctrl.reset(seed=0)
    while True:
        obs, r, term, trunc, info = env.step(ctrl.act(obs, info))
        ...

The flat ``info`` carries the simulator's raw physical signals by name, downhole truth
included.  A controller reads them only through :class:`Measurements`, which hides
the downhole ones when the controller runs in ``obs="surface"`` mode: a rig
measures at the surface what :data:`SURFACE_SIGNALS` lists.  In ``"field"`` mode (the
env's ``sensing="field"`` preset) it gives only what the field sensors deliver, by the
same names: on the ``surface`` side the noisy surface measurements and the downhole
values of the mud-pulse telemetry (late, quantised) with their age ``mwd_age``; on the
``downhole`` side (a controller in the tool at the absorber: :attr:`Controller.side`)
the tool's own noisy measurements (:data:`drill_env.task.sensing.FIELD_INFO_KEYS`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

#: what a rig measures at the surface (keys of the flat ``info``), SI units:
#: time, table speed, pipe torque at the table, table-motor torque and current,
#: hook load, drum speed, block position and velocity, drawworks current
SURFACE_SIGNALS = ("t", "w_rt", "surface_torque", "motor_torque", "I_m", "hook_load", "w_dw",
                   "x_top", "v_top", "I")
#: the observation modes of a controller (``"field"``: the ``field`` sensing preset)
OBS_MODES = ("full", "surface", "field")
#: where a controller sits: at the surface (drives) or downhole (the absorber's tool)
SIDES = ("surface", "downhole")


def episode_scenario(env, who: str):
    """The scenario of ``env``'s current episode (what a controller is designed for);
    before the env's first reset a ``RuntimeError`` that says what to do.  ``who``
    names the controller in the message."""
    sc = env.unwrapped.scenario
    if sc is None:
        raise RuntimeError(f"{who} is designed for the env's episode scenario (set-points, "
                           f"rock, absorber start), which env.reset() draws: call "
                           f"env.reset(seed=...) before {who}(env), or build it with "
                           f"{who}.from_env(env), which resets an env not reset yet "
                           f"(seed 0)")
    return sc


class Measurements:
    """Physical signals a controller may use (by their ``info`` names, SI).

    ``obs_mode="full"``: all of them; ``"surface"``: only :data:`SURFACE_SIGNALS`
    (others raise ``KeyError``); ``"field"``: what the ``field`` preset's sensors
    deliver (the env's ``info`` must come from ``sensing="field"``): with
    ``side="surface"`` :data:`SURFACE_SIGNALS` as measured (``meas_*``) plus the
    telemetered :data:`~drill_env.task.sensing.MWD_SIGNALS` (``mwd_*``) and ``mwd_age``
    [s]; with ``side="downhole"`` ``t`` and :data:`~drill_env.task.sensing.LOCAL_SIGNALS`
    as the tool measures them (``tool_*``)."""

    def __init__(self, obs_mode: str, side: str = "surface"):
        if obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {obs_mode!r}")
        if side not in SIDES:
            raise ValueError(f"side must be one of {SIDES}, got {side!r}")
        self.obs_mode, self.side = obs_mode, side
        if obs_mode == "field":
            from drill_env.task.sensing import LOCAL_SIGNALS, MWD_SIGNALS

            if side == "surface":
                self._map = ([(k, "meas_" + k) for k in SURFACE_SIGNALS[1:]]
                             + [(k, "mwd_" + k) for k in MWD_SIGNALS] + [("mwd_age", "mwd_age")])
            else:
                self._map = [(k, "tool_" + k) for k in LOCAL_SIGNALS[1:]]

    def __call__(self, info: dict) -> dict:
        if self.obs_mode == "full":
            return dict(info)
        if self.obs_mode == "surface":
            return {k: info[k] for k in SURFACE_SIGNALS}
        try:
            m = {"t": info["t"]}
            m.update((k, info[src]) for k, src in self._map)
        except KeyError as exc:
            raise KeyError(f"obs_mode 'field' needs the info of an env with "
                           f"sensing='field' (no {exc.args[0]!r})") from None
        return m


class Controller(ABC):
    """Base class: ``reset(seed)``, ``act(obs, info) -> action``, ``from_env(env)``.

    Attributes
    ----------
    name : str
        Short name for leaderboards.
    kind : {"classical", "rl"}
    action_set : {"full", "absorber", "surface"}
        The env action set the controller's actions are for.
    obs_modes : tuple of str
        Observation modes the controller supports (of :data:`OBS_MODES`).
    side : {"surface", "downhole"}
        Where the controller sits, which decides what ``"field"`` measurements it gets
        (:class:`Measurements`).
    """

    name = "controller"
    kind = "classical"
    action_set = "full"
    obs_modes = OBS_MODES
    side = "surface"

    def __init__(self, env, obs_mode: str = "full"):
        if obs_mode not in self.obs_modes:
            raise ValueError(f"{self.name} supports obs modes {self.obs_modes}, not {obs_mode!r}")
        u = env.unwrapped
        if getattr(u, "action_set", "full") != self.action_set:
            raise ValueError(f"{self.name} needs action_set={self.action_set!r}, the env has "
                             f"{getattr(u, 'action_set', None)!r}")
        self.env = u
        self.obs_mode = obs_mode
        self.measure = Measurements(obs_mode, self.side)
        self.control_dt = float(u.control_dt)

    @classmethod
    def from_env(cls, env, **kwargs) -> "Controller":
        """Build the controller for ``env`` (its scenario, parameters, control period);
        keyword arguments override the documented tuning."""
        return cls(env, **kwargs)

    def reset(self, seed: int | None = None) -> None:
        """Reset internal state (integrators, filters) at the start of an episode."""

    @abstractmethod
    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        """The action (float32, in the env's normalised action space) for this step."""

    # helpers -------------------------------------------------------------------------
    def action(self, **inputs) -> np.ndarray:
        """The normalised action commanding physical ``v_cd, v_c`` [V], ``k_mr`` [N/m],
        ``c_mr`` [N s/m] (omitted: held at the episode-start value), clipped to the box."""
        a = self.env.physical_to_action(**inputs)
        return np.clip(a, -1.0, 1.0).astype(np.float32)
