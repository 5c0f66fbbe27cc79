"""One Gymnasium environment over any variant :class:`~drill_env.models.base.Model`.

Registered as ``DrillString-RGD-v0``, ``DrillString-Besselink-v0`` (and the other keys of
:data:`drill_env.models.ENV_IDS`) by :func:`drill_env.models.register_model_envs`.
"""

from __future__ import annotations

import math

import numpy as np

import gymnasium as gym
from gymnasium import spaces

from .. import dynamics as dyn
from ..core import MAX_HORIZON, ActionMap, SmoothnessReward
from ..params import OptionError, check_int, check_real
from ..pickling import OwnsArrays
from ..profile import DEFAULT_CELLS
from ..simulator import SimulationDiverged
from . import kernel
from .base import Model, ModelSimulator, ModelState

DEFAULT_EPISODE_STEPS = 600  #: control steps of an episode (the registered time limit)
START_MODES = ("stationary", "developed")
#: Bounds of the arguments (model time units): ``control_dt`` in [1e-3, 100],
#: ``settle`` in [0, 3600], ``episode_steps`` 1 .. 1e7, ``perturb`` in [0, 1]; ``h_max``,
#: ``tol``, ``n_cells`` as :class:`~drill_env.models.base.ModelSimulator`.
CONTROL_DT_MIN, CONTROL_DT_MAX = 1e-3, 100.0
SETTLE_MAX = 3600.0
INFO_KEYS = ("t", "si_bha", "si_bit", "stick", "off_bottom", "stick_fraction",
             "off_bottom_fraction", "wob", "tob", "doc")


class ModelEnv(OwnsArrays, gym.Env):
    """
    ## Description

    A variant drilling model of the literature (``model``: a key of
    :data:`drill_env.models.MODELS` or a :class:`~drill_env.models.base.Model`) as a
    control task: drill smoothly at the model's set-points ``(w_d, v_d)``, i.e.
    minimise its smoothness index.  The physics is the model's right-hand side on the
    shared kernel (:mod:`drill_env.models.kernel`: adaptive ROS34PW2, the angle-domain
    regenerative delay, :func:`drill_env.bitrock.bit_forces`); this class adds none of
    its own.  Times are in the model's unit (``model.time_unit``: ``t*`` for the
    dimensionless RGD/Besselink models).

    ## Action Space

    ``Box(-1, 1, (k,), float32)`` over the inputs ``action_inputs`` (default: the
    model's ``action_inputs``; names in ``env.unwrapped.action_names``); each action is
    held for one control period.  Out-of-range values are **clipped** to ``[-1, 1]``;
    NaN/inf (or a wrong shape) raise ``ValueError``.

    | `a` | physical input |
    |---|---|
    | `-1 <= a < 0` | `u_nom + a (u_nom - u_low)` (`a = -1`: the model's lower bound) |
    | `0 <= a <= 1` | `u_nom + a (u_high - u_nom)` (`a = +1`: the upper bound) |

    ``u_nom`` the model's nominal inputs (holding the stationary motion at the
    set-points), ``u_low, u_high`` its :meth:`~drill_env.models.base.Model.input_bounds`
    (RGD: top speed 0..2 ``omega_0``, hook weight on bit 0..2 ``W_0``; Besselink: top
    speed 0..2 ``omega_0``, top feed 0..2 ``v_0``).  Inputs not in the action set hold
    their nominal value.

    ## Observation Space

    ``Box(-obs_clip, obs_clip, (m,), float32)``: the model's
    :meth:`~drill_env.models.base.Model.observe` -- relative deviations from the
    stationary motion (subscript ``op``), 0 while drilling steadily -- clipped to
    ``[-obs_clip, obs_clip]`` (default 10); ``env.unwrapped.obs_names`` names them.  The
    default set (a model may extend it):

    | Num | Name | Normalisation |
    |---|---|---|
    | 0 | `bit_speed` | `w / w_op - 1` (-1: stuck) |
    | 1 | `bit_velocity` | `v_bit / v_op - 1` |
    | 2 | `wob` | `WOB / WOB_op - 1` |
    | 3 | `tob` | `TOB / TOB_op - 1` |
    | 4 | `doc` | `d / d_op - 1` (depth of cut) |
    | 5.. | `in_<input>` | `u / u_nom - 1` for every input (held over the last period) |

    ## Rewards

    Minus the control-period mean of the smoothness-index integrand,
    ``r = -(1/dt) int [alpha (1 - w/w_d)^2 + (1 - alpha)(1 - v/v_d)^2] dt``, from the
    kernel's exact accumulators (:class:`drill_env.core.SmoothnessReward`, the main
    env's); ``v`` the model's BHA velocity (``reward_velocity="bha"``) or bit velocity
    (``"bit"``; the same for RGD/Besselink).  An episode of ``N`` steps returns ``-N
    SI^2``.  On termination the failing step and the steps left to ``episode_steps`` are
    charged ``-charge_remaining`` each (default 1, a stopped rig), so failing is never
    cheaper than drilling badly.

    ## Starting State

    ``start="stationary"`` (default): the stationary motion with the bit speed kicked by
    ``perturb w_op U(-1, 1)`` (``perturb`` = 0.05, drawn from ``self.np_random``).
    ``"developed"``: the state after ``settle`` time units from a 50 % kick under the
    nominal inputs (simulated once per environment and settle time, then copied), advanced by a
    further ``U(0, 2 pi)`` time units (the torsional period of the dimensionless models)
    drawn from ``self.np_random``.  ``reset(options=...)`` accepts ``start``, ``perturb``,
    ``settle``.

    ## Episode End

    * Truncation after ``episode_steps`` control steps (default 600; the registered
      ``max_episode_steps`` is the same).
    * Termination on numerical divergence (kernel status not OK: NaN/inf, a state
      beyond the model's bounds, a blade sweep beyond half a spacing in one step, a
      singular implicit matrix), the reason in ``info["termination"]``.

    ## Info

    ``t``; ``si_bha``, ``si_bit`` (running SI of the episode); ``stick``, ``off_bottom``
    (now); ``stick_fraction``, ``off_bottom_fraction``; ``wob``, ``tob``, ``doc`` (now);
    ``signals`` (the record row: ``t``, every state, ``wob, tob, doc, phase``);
    ``inputs`` (held physical inputs); ``termination`` (only when terminated).

    ## Arguments

    ``model`` (key or Model), ``params`` (the model's params dataclass), ``control_dt``
    (default ``model.control_dt``), ``episode_steps``, ``action_inputs`` (names or
    indices), ``alpha`` (0.5), ``reward_velocity``, ``start``, ``perturb``, ``settle``
    (default ``model.settle_time``), ``charge_remaining``, ``obs_clip``, ``h_max``, ``tol``,
    ``n_cells``.  Deterministic: the same seed and actions give the same trajectory bit
    for bit.

    ## Version History

    * v0: Initial version.
    """

    metadata = {"render_modes": []}

    def __init__(self, model="rgd", params=None, control_dt: float | None = None,
                 episode_steps: int = DEFAULT_EPISODE_STEPS, action_inputs=None,
                 alpha: float = 0.5, reward_velocity: str = "bha", start: str = "stationary",
                 perturb: float = 0.05, settle: float | None = None,
                 charge_remaining: float = 1.0, obs_clip: float = 10.0,
                 h_max: float | None = None, tol: float | None = None,
                 n_cells: int = DEFAULT_CELLS, render_mode: str | None = None):
        if render_mode is not None:
            raise ValueError(f"render_mode must be None (no rendering), got {render_mode!r}")
        self.render_mode = None
        if isinstance(model, Model):
            if params is not None:
                raise ValueError("give params with a model key, not with a Model instance")
            self.model = model
        else:
            from . import make_model

            self.model = make_model(model, params)
        m = self.model
        self.control_dt = check_real("control_dt", m.control_dt if control_dt is None
                                     else control_dt, CONTROL_DT_MIN, CONTROL_DT_MAX,
                                     m.time_unit)
        self.episode_steps = check_int("episode_steps", episode_steps, 1, MAX_HORIZON, "steps")
        if action_inputs is None:
            action_inputs = m.action_inputs
        if not (isinstance(action_inputs, (list, tuple)) or (
                isinstance(action_inputs, np.ndarray) and action_inputs.ndim == 1
                and not np.ma.isMaskedArray(action_inputs))):
            raise OptionError(f"action_inputs must be a list of input names or indices of "
                              f"{m.input_names}, got {action_inputs!r}")
        idx = []
        for a in action_inputs:
            if isinstance(a, str):
                if a not in m.input_names:
                    raise OptionError(f"action_inputs: unknown input {a!r}; the model's: "
                                      f"{m.input_names}")
                a = m.input_names.index(a)
            if isinstance(a, (bool, np.bool_)) or not (isinstance(a, (int, np.integer))
                                                       and 0 <= a < len(m.input_names)):
                raise OptionError(f"action_inputs: {a!r} is not an input (name or index) of "
                                  f"{m.name}")
            idx.append(int(a))
        if not idx or len(set(idx)) != len(idx):
            raise ValueError(f"action_inputs must name distinct inputs, got {action_inputs!r}")
        self.channels = np.array(idx, dtype=np.int64)
        self.reward_fn = SmoothnessReward(alpha, reward_velocity, self.control_dt)
        self.default_start = self._option("start", start)
        self.default_perturb = self._option("perturb", perturb)
        self.default_settle = self._option("settle", m.settle_time if settle is None else settle)
        self.charge_remaining = check_real("charge_remaining", charge_remaining, 0.0, 1e6,
                                           "per step")
        self.obs_clip = check_real("obs_clip", obs_clip, 0.0, 1e6, lo_open=True)
        self.sim = ModelSimulator(m, h_max=h_max, tol=tol, n_cells=n_cells)
        self.u_nom = m.nominal_inputs()
        self.u_lo, self.u_hi = m.input_bounds()
        self.obs_names = tuple(s[0] for s in m.obs_spec)
        self.action_names = tuple(m.input_names[c] for c in self.channels)
        self.action_space = spaces.Box(-1.0, 1.0, (len(self.channels),), np.float32)
        self.observation_space = spaces.Box(-self.obs_clip, self.obs_clip,
                                            (len(self.obs_names),), np.float32)
        self._developed: dict = {}
        self._started = False
        self._u = self.u_nom.copy()
        self._acc = np.zeros((1, dyn.NACC))  # episode accumulators (rows: SmoothnessReward's)
        self._row = np.zeros(kernel.rec_width(m.n))
        self._steps = 0

    # -- options --------------------------------------------------------------------
    @staticmethod
    def _option(name: str, value):
        """A reset option (``start``, ``perturb``, ``settle``) validated."""
        if name == "start":
            if not isinstance(value, str) or value not in START_MODES:
                raise OptionError(f"start must be one of {START_MODES}, got {value!r}")
            return value
        if name == "perturb":
            return check_real(name, value, 0.0, 1.0, "of w_op")
        return check_real(name, value, 0.0, SETTLE_MAX, "model time units")

    # -- mapping --------------------------------------------------------------------
    def action_to_physical(self, action) -> np.ndarray:
        """The full input vector (physical) an action commands (clipped, checked)."""
        a = self._check_action(action)
        a = np.clip(a, -1.0, 1.0)
        u = self.u_nom.copy()
        nom = self.u_nom[self.channels]
        lo = self.u_lo[self.channels]
        hi = self.u_hi[self.channels]
        u[self.channels] = np.where(a < 0.0, nom + a * (nom - lo), nom + a * (hi - nom))
        return u

    def _check_action(self, action) -> np.ndarray:
        return ActionMap.check(action, (len(self.channels),))  # the main env's check

    # -- episodes -------------------------------------------------------------------
    def _developed_state(self, settle: float) -> ModelState:
        if settle not in self._developed:
            sim = ModelSimulator(self.model, self.sim.h_max, self.sim.tol, self.sim.n_cells)
            st = self.model.stationary(self.sim.n_cells)
            st.y[self.model.i_w] *= 1.5
            sim.reset(st)
            sim.advance(settle)
            state = sim.state
            state.t = 0.0
            while len(self._developed) >= 16:  # bounded: the oldest settle time dropped
                self._developed.pop(next(iter(self._developed)))
            self._developed[settle] = state
        return self._developed[settle].copy()

    def _observe(self) -> np.ndarray:
        st = self.sim._require()
        kernel.observe_row(self.model.rhs, st.y, st.t, st.u, st.profile, self.model.i_theta,
                           self.model.i_xbit, self.model.period, self.model.p, self._row)
        obs = self.model.observe(self._row, st.u)
        return np.clip(obs, -self.obs_clip, self.obs_clip).astype(np.float32)

    def _info(self) -> dict:
        acc = self._acc[0]
        T = acc[dyn.A_TIME]
        n = self.model.n
        row = self._row
        wd, _ = self.model.setpoints()
        si_b = self.reward_fn.si(self._acc, dyn.A_EVA2)[0]
        si_t = self.reward_fn.si(self._acc, dyn.A_EVB2)[0]
        info = {"t": float(row[kernel.REC_T]), "si_bha": float(si_b), "si_bit": float(si_t),
                "stick": bool(row[kernel.REC_Y0 + self.model.i_w] < dyn.STICK_THRESHOLD * wd),
                "off_bottom": bool(row[4 + n] == 0.0),
                "stick_fraction": float(acc[dyn.A_STICK] / T) if T > 0 else 0.0,
                "off_bottom_fraction": float(acc[dyn.A_OFF] / T) if T > 0 else 0.0,
                "wob": float(row[1 + n]), "tob": float(row[2 + n]), "doc": float(row[3 + n])}
        names = ("t",) + tuple(self.model.state_names) + ("wob", "tob", "doc", "phase")
        info["signals"] = dict(zip(names, row.tolist()))
        info["inputs"] = dict(zip(self.model.input_names, self.sim._require().u.tolist()))
        info.update(self.model.info(row[kernel.REC_Y0:kernel.REC_Y0 + n]))
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._own_arrays()  # unpickled from Ray's store: read-only arrays copied once
        super().reset(seed=seed)
        options = {} if options is None else options
        if not isinstance(options, dict):
            raise ValueError(f"options must be a dict, got {type(options).__name__}")
        unknown = set(options) - {"start", "perturb", "settle"}
        if unknown:
            raise OptionError(f"unknown reset option(s) {sorted(unknown, key=str)}; known: "
                              f"['start', 'perturb', 'settle']")
        start = self._option("start", options.get("start", self.default_start))
        perturb = self._option("perturb", options.get("perturb", self.default_perturb))
        settle = self._option("settle", options.get("settle", self.default_settle))
        m = self.model
        if start == "stationary":
            state = m.stationary(self.sim.n_cells)
            wd, _ = m.setpoints()
            state.y[m.i_w] += perturb * wd * float(self.np_random.uniform(-1.0, 1.0))
            self.sim.reset(state)
        else:
            self.sim.reset(self._developed_state(settle))
            extra = float(self.np_random.uniform(0.0, 2.0 * math.pi))
            self.sim.advance(extra)
            st = self.sim.state
            st.t = 0.0
            self.sim.reset(st)
        self.sim.set_inputs(self.u_nom)
        self._acc[0] = 0.0
        self._acc[0, dyn.A_WMAX] = self._acc[0, dyn.A_WOBMAX] = self._acc[0, dyn.A_TOBMAX] = -np.inf
        self._acc[0, dyn.A_WMIN] = np.inf
        self._steps = 0
        self._started = True
        obs = self._observe()
        return obs, self._info()

    def step(self, action):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        self._own_arrays()
        u = self.action_to_physical(action)
        before = self._acc.copy()
        reason = None
        try:
            self.sim.advance(self.control_dt, u, acc=self._acc[0])
        except SimulationDiverged as exc:
            reason = f"divergence: {exc.reason}"
            self.sim.reset(exc.state)
        self._steps += 1
        obs = self._observe()
        info = self._info()
        terminated = reason is not None
        if terminated:
            reward = -self.charge_remaining * (1 + max(self.episode_steps - self._steps, 0))
            info["termination"] = reason
            self._started = False
        else:
            reward = float(self.reward_fn(before, self._acc)[0])
        truncated = not terminated and self._steps >= self.episode_steps
        return obs, float(reward), terminated, truncated, info

    def render(self):
        gym.logger.warn("ModelEnv has no rendering")
        return None
