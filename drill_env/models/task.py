"""The control task over ``N`` rows of a variant :class:`~drill_env.models.base.Model`.

:class:`ModelCore` is the variants' side of the environment contract that
:class:`drill_env.envs.drill_string.DrillStringEnv` and :class:`drill_env.envs.vector.DrillStringVectorEnv`
compose (the main rig's side is :class:`drill_env.task.rig.DrillCore`; the contract is
documented in :mod:`drill_env.envs.drill_string`).  It knows nothing of Gymnasium.

Each row is one :class:`~drill_env.models.base.ModelSimulator` on the shared kernel;
a step advances the active rows one after the other (the same operations as a single
row, so ``N`` rows equal ``N`` single-row cores bit for bit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..sim import dynamics as dyn
from ..task.rig import (MAX_ENVS, MAX_HORIZON, ActionMap, SmoothnessReward, check_reset_options,
                        piecewise_action)
from ..sim.options import OptionError, check_int, check_real
from ..sim.bottomhole import DEFAULT_CELLS
from ..sim.simulator import SimulationDiverged
from . import kernel
from .base import Model, ModelSimulator, ModelState, _fresh_acc

DEFAULT_EPISODE_STEPS = 600  #: control steps of an episode (the registered time limit)
START_MODES = ("stationary", "developed")
#: Bounds of the arguments (model time units): ``control_dt`` in [1e-3, 100],
#: ``settle`` in [0, 3600], ``episode_steps`` 1 .. 1e7, ``perturb`` in [0, 1]; ``h_max``,
#: ``tol``, ``n_cells`` as :class:`~drill_env.models.base.ModelSimulator`.
CONTROL_DT_MIN, CONTROL_DT_MAX = 1e-3, 100.0
SETTLE_MAX = 3600.0
RESET_OPTIONS = ("start", "perturb", "settle")
#: the scalar entries of ``info`` (booleans as Python bools), before the signals
INFO_KEYS = ("t", "si_bha", "si_bit", "stick", "off_bottom", "stick_fraction",
             "off_bottom_fraction", "wob", "tob", "doc")
DEVELOPED_CACHE = 16  #: developed start states kept per core (oldest dropped)


@dataclass(frozen=True)
class ModelEpisode:
    """What one reset resolved to: start mode, its parameter and the draw."""

    start: str
    perturb: float
    settle: float
    draw: float  # the bit-speed kick in [-1, 1] (stationary) or the extra time (developed)


def check_option(name: str, value):
    """A reset option (``start``, ``perturb``, ``settle``) validated."""
    if name == "start":
        if not isinstance(value, str) or value not in START_MODES:
            raise OptionError(f"start must be one of {START_MODES}, got {value!r}")
        return value
    if name == "perturb":
        return check_real(name, value, 0.0, 1.0, "of w_op")
    return check_real(name, value, 0.0, SETTLE_MAX, "model time units")


def _action_channels(m: Model, action_inputs) -> np.ndarray:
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
    return np.array(idx, dtype=np.int64)


class _ModelActions:
    """The action side of the contract for a variant model: ``dim``, ``names``,
    ``channels``, :meth:`check` (the main rig's :meth:`ActionMap.check`), and the
    held physical inputs ``U_held`` ``(N, n_inputs)``."""

    check = staticmethod(ActionMap.check)

    def __init__(self, model: Model, n: int, channels: np.ndarray):
        self.channels = channels
        self.dim = len(channels)
        self.names = tuple(model.input_names[c] for c in channels)
        self.u_nom = model.nominal_inputs()
        self.u_lo, self.u_hi = model.input_bounds()
        self.U_held = np.tile(self.u_nom, (n, 1))

    def to_physical(self, a: np.ndarray) -> np.ndarray:
        """The full input vector an action ``a`` (``(dim,)``, clipped) commands: the
        piecewise-linear map of :func:`drill_env.task.rig.piecewise_action` around the
        nominal inputs (``a = 0``: nominal, ``-1``/``+1``: the model's bounds)."""
        c = self.channels
        u = self.u_nom.copy()
        u[c] = piecewise_action(np.clip(a, -1.0, 1.0), self.u_nom[c], self.u_lo[c],
                                self.u_hi[c])
        return u


class ModelCore:
    """``n`` rows of a variant model as a control task (see the module docstring).

    Parameters are the environment's keyword arguments for a variant model (documented
    in :class:`drill_env.envs.drill_string.DrillStringEnv`'s *Variant models* section): ``model`` (a
    key of :data:`drill_env.models.MODELS` or a :class:`Model`), ``params``,
    ``control_dt``, ``episode_steps``, ``action_inputs``, ``alpha``, ``reward_velocity``,
    ``start``, ``perturb``, ``settle``, ``charge_remaining``, ``obs_clip``, ``h_max``,
    ``tol``, ``n_cells``; ``history_s`` (model time units of render history kept, 0:
    none).
    """

    def __init__(self, n: int, model="rgd", params=None, control_dt: float | None = None,
                 episode_steps: int = DEFAULT_EPISODE_STEPS, action_inputs=None,
                 alpha: float = 0.5, reward_velocity: str = "bha", start: str = "stationary",
                 perturb: float = 0.05, settle: float | None = None,
                 charge_remaining: float = 1.0, obs_clip: float = 10.0,
                 h_max: float | None = None, tol: float | None = None,
                 n_cells: int = DEFAULT_CELLS, history_s: float = 0.0):
        self.n = check_int("num_envs", n, 1, MAX_ENVS)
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
        self.horizon = check_int("episode_steps", episode_steps, 1, MAX_HORIZON, "steps")
        self.actions = _ModelActions(m, self.n, _action_channels(m, action_inputs))
        self.reward_fn = SmoothnessReward(alpha, reward_velocity, self.control_dt)
        self.default_start = check_option("start", start)
        self.default_perturb = check_option("perturb", perturb)
        self.default_settle = check_option("settle", m.settle_time if settle is None
                                           else settle)
        self.charge_remaining = check_real("charge_remaining", charge_remaining, 0.0, 1e6,
                                           "per step")
        self.obs_clip = check_real("obs_clip", obs_clip, 0.0, 1e6, lo_open=True)
        self.sims = [ModelSimulator(m, h_max=h_max, tol=tol, n_cells=n_cells)
                     for _ in range(self.n)]
        self.obs_names = tuple(s[0] for s in m.obs_spec)
        self.obs_groups = tuple("model" for _ in self.obs_names)
        self.downhole_mask = np.zeros(len(self.obs_names), dtype=bool)
        self.obs_low = np.full(len(self.obs_names), -self.obs_clip, dtype=np.float32)
        self.obs_high = -self.obs_low
        self.signal_names = ("t",) + tuple(m.state_names) + ("wob", "tob", "doc", "phase")
        self._developed: dict = {}
        self.episodes: list[ModelEpisode | None] = [None] * self.n
        self.steps = np.zeros(self.n, dtype=np.int64)
        self.ACC = np.tile(_fresh_acc(), (self.n, 1))
        self.rows = np.zeros((self.n, kernel.rec_width(m.n)))
        history_s = check_real("history_s", history_s, 0.0, 1e6, m.time_unit)
        self.history = int(round(history_s / self.control_dt)) + 1 if history_s > 0 else 0
        if self.history > 0:
            self.hist = np.full((self.n, self.history, 7), np.nan)
            self.hist_pos = np.zeros(self.n, dtype=np.int64)

    # -- views ---------------------------------------------------------------------------
    @property
    def sim(self) -> ModelSimulator:
        """Row 0's simulator."""
        return self.sims[0]

    @property
    def channels(self) -> np.ndarray:
        """Indices of the model inputs the actions command."""
        return self.actions.channels

    @property
    def episode_steps(self) -> int:
        return self.horizon

    @property
    def u_nom(self) -> np.ndarray:
        return self.actions.u_nom

    # -- contract: options and episodes --------------------------------------------------
    def resolve(self, options: dict | None, rng: np.random.Generator) -> ModelEpisode:
        """Validate reset ``options`` and draw the start's random number from ``rng``."""
        options = check_reset_options(options, RESET_OPTIONS)
        start = check_option("start", options.get("start", self.default_start))
        perturb = check_option("perturb", options.get("perturb", self.default_perturb))
        settle = check_option("settle", options.get("settle", self.default_settle))
        if start == "stationary":
            draw = float(rng.uniform(-1.0, 1.0))
        else:
            draw = float(rng.uniform(0.0, 2.0 * math.pi))
        return ModelEpisode(start, perturb, settle, draw)

    def _developed_state(self, settle: float) -> ModelState:
        if settle not in self._developed:
            s0 = self.sims[0]
            sim = ModelSimulator(self.model, s0.h_max, s0.tol, s0.n_cells)
            st = self.model.stationary(s0.n_cells)
            st.y[self.model.i_w] *= 1.5
            sim.reset(st)
            sim.advance(settle)
            state = sim.state
            state.t = 0.0
            while len(self._developed) >= DEVELOPED_CACHE:
                self._developed.pop(next(iter(self._developed)))
            self._developed[settle] = state
        return self._developed[settle].copy()

    def reset_rows(self, rows, episodes: list[ModelEpisode]) -> None:
        """Start ``episodes`` in ``rows``: the stationary motion with the bit speed kicked
        by ``perturb w_op draw``, or the developed state advanced ``draw`` time units."""
        m = self.model
        for i, ep in zip(rows, episodes):
            sim = self.sims[i]
            if ep.start == "stationary":
                state = m.stationary(sim.n_cells)
                wd, _ = m.setpoints()
                state.y[m.i_w] += ep.perturb * wd * ep.draw
                sim.reset(state)
            else:
                sim.reset(self._developed_state(ep.settle))
                sim.advance(ep.draw)
                st = sim.state
                st.t = 0.0
                sim.reset(st)
            sim.set_inputs(self.actions.u_nom)
            self.actions.U_held[i] = self.actions.u_nom
            self.ACC[i] = _fresh_acc()
            self.steps[i] = 0
            self.episodes[i] = ep
            self._observe_row(i)
            if self.history > 0:
                self.hist[i] = np.nan
                self.hist_pos[i] = 0
                self._record([i])

    # -- contract: step, observation -----------------------------------------------------
    def _observe_row(self, i: int) -> None:
        st = self.sims[i]._require()
        m = self.model
        kernel.observe_row(m.rhs, st.y, st.t, st.u, st.profile, m.i_theta, m.i_xbit,
                           m.period, m.p, self.rows[i])

    def observe(self) -> np.ndarray:
        """The ``(N, m)`` float32 observations (the model's :meth:`Model.observe`,
        clipped to ``obs_clip``)."""
        out = np.zeros((self.n, len(self.obs_names)), dtype=np.float32)
        for i, sim in enumerate(self.sims):
            if self.episodes[i] is not None:
                obs = self.model.observe(self.rows[i], sim._require().u)
                out[i] = np.clip(obs, -self.obs_clip, self.obs_clip).astype(np.float32)
        return out

    def step(self, actions: np.ndarray, active=None):
        """One control period for every row (or the rows of bool mask ``active``):
        ``(obs, reward, terminated, reasons)`` as :meth:`drill_env.task.rig.DrillCore.step`.
        On divergence the row terminates and its failing step and the steps left to
        ``episode_steps`` are charged ``-charge_remaining`` each."""
        n = self.n
        reward = np.zeros(n)
        term = np.zeros(n, dtype=bool)
        reasons = [None] * n
        for i in range(n):
            if active is not None and not active[i]:
                continue
            u = self.actions.to_physical(actions[i])
            self.actions.U_held[i] = u
            before = self.ACC[i:i + 1].copy()
            try:
                self.sims[i].advance(self.control_dt, u, acc=self.ACC[i])
            except SimulationDiverged as exc:
                reasons[i] = f"divergence: {exc.reason}"
                self.sims[i].reset(exc.state)
            self.steps[i] += 1
            self._observe_row(i)
            if reasons[i] is not None:
                term[i] = True
                reward[i] = -self.charge_remaining * (1 + max(self.horizon - self.steps[i], 0))
            else:
                reward[i] = self.reward_fn(before, self.ACC[i:i + 1])[0]
        if self.history > 0:
            self._record([i for i in range(n) if active is None or active[i]])
        return self.observe(), reward, term, reasons

    # -- contract: info ------------------------------------------------------------------
    def info_row(self, i: int) -> dict:
        """Row ``i``'s flat ``info`` (Python scalars): :data:`INFO_KEYS`, the signals
        (``t``, every state, ``wob``, ``tob``, ``doc``, ``phase``), ``input_<name>``
        for every held input, and the model's own :meth:`Model.info` entries."""
        m = self.model
        acc = self.ACC[i:i + 1]
        T = float(acc[0, dyn.A_TIME])
        row = self.rows[i]
        n = m.n
        wd, _ = m.setpoints()
        info = {"t": float(row[kernel.REC_T]),
                "si_bha": float(self.reward_fn.si(acc, dyn.A_EVA2)[0]),
                "si_bit": float(self.reward_fn.si(acc, dyn.A_EVB2)[0]),
                "stick": bool(row[kernel.REC_Y0 + m.i_w] < dyn.STICK_THRESHOLD * wd),
                "off_bottom": bool(row[4 + n] == 0.0),
                "stick_fraction": float(acc[0, dyn.A_STICK] / T) if T > 0 else 0.0,
                "off_bottom_fraction": float(acc[0, dyn.A_OFF] / T) if T > 0 else 0.0,
                "wob": float(row[1 + n]), "tob": float(row[2 + n]), "doc": float(row[3 + n])}
        info.update(zip(self.signal_names, row.tolist()))
        info.update(("input_" + k, v) for k, v in zip(m.input_names,
                                                      self.actions.U_held[i].tolist()))
        info.update(m.info(row[kernel.REC_Y0:kernel.REC_Y0 + n]))
        return info

    def info_arrays(self) -> dict:
        """The flat ``info`` of all rows as ``(N,)`` arrays (the values of
        :meth:`info_row`)."""
        rows = [self.info_row(i) for i in range(self.n)]
        return {k: np.array([r[k] for r in rows]) for k in rows[0]}

    # -- contract: actions ---------------------------------------------------------------
    def action_to_physical(self, action) -> dict:
        """The physical inputs an action commands, by input name."""
        a = self.actions.check(action, (self.actions.dim,))
        return dict(zip(self.model.input_names, self.actions.to_physical(a).tolist()))

    # -- contract: rendering ---------------------------------------------------------------
    def _record(self, rows) -> None:
        m = self.model
        for i in rows:
            r = self.rows[i]
            u = self.sims[i]._require().u
            k = self.hist_pos[i] % self.history
            w_top = u[0] if m.input_names[0].startswith(("w_", "omega")) else np.nan
            self.hist[i, k] = (r[kernel.REC_T], r[kernel.REC_Y0 + m.i_w], w_top,
                               r[kernel.REC_Y0 + m.i_v], np.nan, r[1 + m.n], r[2 + m.n])
            self.hist_pos[i] += 1

    def history_of(self, i: int) -> np.ndarray:
        """Row ``i``'s render history ``(m, 7)``: t, w, w_top (the first input when it
        is a speed, else NaN), v_bit, NaN (no separate BHA), WOB, TOB; oldest first."""
        k = int(min(self.hist_pos[i], self.history))
        idx = np.arange(int(self.hist_pos[i]) - k, int(self.hist_pos[i])) % self.history
        return self.hist[i, idx]

    def setpoints(self, i: int) -> tuple[float, float]:
        return self.model.setpoints()

    def title(self, i: int, label: str = "") -> str:
        """A frame title: model, held inputs, time."""
        parts = [label] if label else []
        parts.append(self.model.name)
        if self.episodes[i] is not None:
            U = self.actions.U_held[i]
            parts.append(", ".join(f"{k} {v:.4g}" for k, v in zip(self.model.input_names, U)))
        parts.append(f"t = {float(self.rows[i, kernel.REC_T]):.2f} {self.model.time_unit}")
        return "  |  ".join(parts)
