"""The variant-model contract: a :class:`Model`, its :class:`ModelSimulator`, recordings.

A *variant model* is another drilling model of the literature (the seeds of issue 6)
run on the main rig's machinery: the bit-rock law :func:`drill_env.sim.bitrock.bit_forces`,
the angle-domain bottom-hole profile :mod:`drill_env.sim.bottomhole` (the regenerative,
state-dependent delay), the ROS34PW2 integrator (:func:`drill_env.models.kernel.advance`,
built from the same step pieces as :func:`drill_env.sim.dynamics.advance`) and one generic
Gymnasium environment (:class:`drill_env.envs.drill_string.DrillStringEnv` over :class:`drill_env.models.task.ModelCore`).  A model contributes only its
equations and its parameters.

The contract (what a model module provides)
-------------------------------------------
1. **Right-hand side**, a numba function::

       @nb.njit(cache=True)
       def rhs(y, t, u, S, Sp, p, f, jac, frc, want_jac) -> float

   ``y`` the state ``(n,)``, ``t`` the time, ``u`` the held inputs (float64 array),
   ``S``/``Sp`` the profile height and slope ``dS/dtheta`` under the bit (from
   :func:`drill_env.sim.bottomhole.read_surface` at ``y[i_theta]``), ``p`` the model's packed
   parameters.  Writes ``dy/dt`` into ``f``; if ``want_jac``, the **dense** ``n x n``
   Jacobian ``df/dy`` into ``jac`` (every entry: the kernel does not clear it); the bit
   forces into ``frc`` (length ``bitrock.NF``, the slots of ``bit_forces``: ``frc[F_WOB]``,
   ``frc[F_TOB]``, ``frc[F_PHASE]`` are read by the kernel).  Returns the depth of cut
   ``d = n_blades (x_bit - S)`` (in the model's length unit).  The bit angle must be
   unwrapped (it is swept into the profile) and turn by less than a quarter blade
   spacing per step.
2. **Integrand**, a numba function ``integrand(y, u, frc, p, out)`` writing the
   :data:`~drill_env.models.kernel.NG` = 8 slots integrated (trapezoid, exactly over
   every step) into the accumulators of ``dynamics.ACC_NAMES``: ``out[0] = (1 -
   w/w_d)^2``, ``out[1] = (1 - v/v_d)^2`` for the model's "BHA" axial velocity,
   ``out[2] = (1 - v_bit/v_d)^2``, ``out[3] = TOB w``, ``out[4] = WOB v_bit``,
   ``out[5] = 1`` while stuck (``w < STICK_THRESHOLD w_d``), ``out[6] = 1`` while off
   bottom (``frc[F_PHASE] == 0``), and ``out[7] = w`` (the bit speed, whose extrema
   ``w_max``/``w_min`` are kept; ``wob_max``/``tob_max`` come from ``frc``).  The set-points
   ``w_d``, ``v_d`` are part of ``p`` (the model puts them there).
3. **A** :class:`Model` **subclass** declaring (class attributes): ``name``,
   ``state_names``, ``input_names`` (+ ``input_units``), ``i_theta`` and ``i_xbit``
   (bit angle and bit axial position, for the profile), ``i_w`` and ``i_v`` (bit speed
   and bit axial velocity, for observations), ``rhs`` and ``integrand``
   (``staticmethod``-wrapped numba functions), ``params_class`` (a frozen dataclass with
   ``to_array()`` and validation in ``__post_init__``), ``time_unit``, and
   implementing :meth:`Model.n_blades`, :meth:`Model.setpoints`,
   :meth:`Model.nominal_inputs`, :meth:`Model.input_bounds`, :meth:`Model.stationary`
   (the state on the steady drilling motion), :meth:`Model.err_scale` (and optionally
   :meth:`Model.err_rel`, :meth:`Model.bounds`, :meth:`Model.sym_vectors`,
   :meth:`Model.signals`, :meth:`Model.observe`/:attr:`Model.obs_spec`).
4. Registration: a key in :data:`drill_env.models.MODELS` (``"module:Class"``) and,
   for a Gymnasium id, an entry of :data:`drill_env.models.ENV_IDS`.

Everything else -- simulation with exact sample times, recordings, accumulators,
divergence (:class:`drill_env.sim.simulator.SimulationDiverged` with the kernel status
text), the linearisation about the stationary motion (:meth:`Model.linear_model`, a
:class:`drill_env.analysis.linear.LinearModel` for its root machinery) and the environment -- is
shared.  Units: each model states its own (SI, or a documented dimensionless scaling;
``time_unit`` names the time unit).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..sim import dynamics as dyn
from ..sim.bitrock import NF
from .._support.pickling import OwnsArrays
from ..sim.bottomhole import DEFAULT_CELLS, read_surface
from ..sim.options import OptionError, check_array
from ..sim.simulator import SimulationDiverged, check_cells, check_real, check_sampling, check_tol
from . import kernel

PAUSE = 1.0  #: model time units between the kernel's returns to Python in advance()
H_MAX_MAX = 1.0  #: largest allowed ``h_max`` (model time units)
DURATION_MAX = 1e6  #: longest :meth:`ModelSimulator.advance` (model time units)

__all__ = ["Model", "ModelState", "ModelRecording", "ModelSimulator", "SimulationDiverged",
           "helix_profile"]


@dataclass
class ModelState:
    """A restorable state of a variant model: time, continuous state, bottom-hole
    profile (cells + pending slot) and the held inputs."""

    t: float
    y: np.ndarray
    profile: np.ndarray
    meta: np.ndarray
    u: np.ndarray

    def copy(self) -> "ModelState":
        return ModelState(float(self.t), self.y.copy(), self.profile.copy(), self.meta.copy(),
                          self.u.copy())


def helix_profile(n_cells: int, period: float, x_bit: float, v: float, w: float):
    """The bit angle, profile and pending slot of a steady motion (axial velocity ``v``,
    rotation speed ``w`` > 0): the blade one cell past the origin, the surface ahead of
    it at angle ``a`` the helix ``x_bit - v (period - a) / w`` that the previous blade
    cut, the cell just behind the blade pending.  Returns ``(theta, prof, meta)``."""
    dphi = period / n_cells
    theta = dphi
    ahead = (np.arange(n_cells) + 0.5) * dphi - theta
    prof = x_bit - v * (period - ahead) / w
    meta = np.array([0.0, x_bit - v * 0.5 * dphi / w])
    return theta, prof, meta


class ModelRecording:
    """Rows recorded by the kernel: ``t``, the states (by name), ``wob``, ``tob``, ``doc``,
    ``phase`` as array attributes; ``acc`` the accumulators (``dynamics.ACC_NAMES``)."""

    def __init__(self, model: "Model", data: np.ndarray, acc: dict | None = None):
        self.model = model
        self.names = ("t",) + tuple(model.state_names) + ("wob", "tob", "doc", "phase")
        self.data = np.asarray(data, dtype=np.float64).reshape(-1, len(self.names))
        self.acc = dict(acc or {})

    def __getattr__(self, name):
        if name in ("model", "names", "data", "acc"):
            raise AttributeError(name)
        try:
            i = self.names.index(name)
        except ValueError:
            raise AttributeError(name) from None
        return self.data[:, i]

    def __len__(self) -> int:
        return self.data.shape[0]

    def signals(self) -> dict:
        """The model's physical signals (:meth:`Model.signals`)."""
        return self.model.signals(self)


def _fresh_acc() -> np.ndarray:
    acc = np.zeros(dyn.NACC)
    acc[dyn.A_WMAX] = acc[dyn.A_WOBMAX] = acc[dyn.A_TOBMAX] = -np.inf
    acc[dyn.A_WMIN] = np.inf
    return acc


class Model:
    """Base class of a variant model (see the module docstring for the contract).

    Parameters
    ----------
    params : params_class, optional
        The model's parameters (default: ``params_class()``).
    **changes
        Fields of ``params_class`` to replace (validated by the dataclass).
    """

    name: str = "model"
    params_class: type = None  # type: ignore[assignment]
    state_names: tuple = ()
    state_units: tuple = ()
    input_names: tuple = ()
    input_units: tuple = ()
    i_theta: int = -1
    i_xbit: int = -1
    i_w: int = -1
    i_v: int = -1
    time_unit: str = "s"
    #: default largest step and tolerance of the integrator (model time units)
    default_h_max: float = 1e-2
    default_tol: float = 1e-4
    #: the environment's defaults: control period, settling time of the "developed"
    #: start (model time units), controlled inputs (indices; None: all)
    control_dt: float = 0.05
    settle_time: float = 0.0
    action_inputs: tuple | None = None
    rhs = None
    integrand = None

    def __init__(self, params=None, **changes):
        if self.params_class is None or self.rhs is None or self.integrand is None:
            raise TypeError(f"{type(self).__name__} does not define params_class, rhs and "
                            f"integrand")
        if params is None:
            params = self.params_class()
        elif not isinstance(params, self.params_class):
            raise ValueError(f"params must be a {self.params_class.__name__}, got "
                             f"{type(params).__name__}")
        if changes:
            names = {f.name for f in dataclasses.fields(params)}
            unknown = set(changes) - names
            if unknown:
                raise ValueError(f"unknown {self.params_class.__name__} field(s) "
                                 f"{sorted(unknown)}; known: {sorted(names)}")
            params = dataclasses.replace(params, **changes)
        self.params = params
        if self.action_inputs is None:
            self.action_inputs = tuple(range(len(self.input_names)))
        self.p = np.ascontiguousarray(params.to_array(), dtype=np.float64)
        n = len(self.state_names)
        for name in ("i_theta", "i_xbit", "i_w", "i_v"):
            i = getattr(self, name)
            if not 0 <= i < n:
                raise TypeError(f"{type(self).__name__}.{name} = {i} is not a state index")

    # -- what a model implements ------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of continuous states."""
        return len(self.state_names)

    @property
    def n_blades(self) -> int:
        raise NotImplementedError

    @property
    def period(self) -> float:
        """Blade spacing ``2 pi / n_blades`` [rad]: the profile's angular period."""
        return 2.0 * math.pi / self.n_blades

    def setpoints(self) -> tuple[float, float]:
        """The set-points ``(w_d, v_d)`` of the smoothness index (bit speed, feed)."""
        raise NotImplementedError

    def nominal_inputs(self) -> np.ndarray:
        """The inputs that hold the stationary motion at the set-points."""
        raise NotImplementedError

    def input_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Physical ``(low, high)`` of each input (the action range of the env)."""
        raise NotImplementedError

    def stationary(self, n_cells: int = DEFAULT_CELLS) -> ModelState:
        """The state on the stationary (steady drilling) motion at ``t = 0``."""
        raise NotImplementedError

    def err_scale(self) -> np.ndarray:
        """Absolute error scale of each state (typical magnitude of a variation)."""
        raise NotImplementedError

    def err_rel(self) -> np.ndarray:
        """Error scale relative to ``|y|`` (default 0: positions and angles grow)."""
        return np.zeros(self.n)

    def bounds(self) -> np.ndarray:
        """``|y_i|`` beyond which the state has diverged (default: none)."""
        return np.full(self.n, np.inf)

    def sym_vectors(self) -> np.ndarray:
        """Null vectors of the linearisation (structural zero roots), ``(n, m)``."""
        return np.zeros((self.n, 0))

    def signals(self, rec: ModelRecording) -> dict:
        """Named physical signals of a recording (default: the states and bit forces)."""
        return {name: getattr(rec, name) for name in rec.names}

    def info(self, y: np.ndarray) -> dict:
        """Model-specific entries of the env's ``info`` for the state ``y`` (Python
        scalars; default none)."""
        return {}

    # -- observations (the env's; a model may override both) ---------------------------
    @property
    def obs_spec(self) -> tuple:
        """``(name, description)`` of each observation entry (see :meth:`observe`)."""
        spec = [("bit_speed", "w / w_op - 1"), ("bit_velocity", "v_bit / v_op - 1"),
                ("wob", "WOB / WOB_op - 1"), ("tob", "TOB / TOB_op - 1"),
                ("doc", "d / d_op - 1 (depth of cut)")]
        spec += [(f"in_{nm}", f"{nm} / {nm}_nom - 1 (held input)") for nm in self.input_names]
        return tuple(spec)

    def _op_row(self) -> np.ndarray:
        if getattr(self, "_op_cache", None) is None:
            st = self.stationary(64)
            row = np.empty(kernel.rec_width(self.n))
            kernel.observe_row(self.rhs, st.y, 0.0, st.u, st.profile, self.i_theta,
                               self.i_xbit, self.period, self.p, row)
            self._op_cache = row
        return self._op_cache

    def observe(self, row: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The (unclipped) observation of a record row ``row`` under inputs ``u``:
        deviations from the stationary motion (subscript ``op``) relative to it."""
        op = self._op_row()
        n = self.n
        cols = (kernel.REC_Y0 + self.i_w, kernel.REC_Y0 + self.i_v, 1 + n, 2 + n, 3 + n)
        out = [row[c] / _nz(op[c]) - 1.0 for c in cols]
        nom = self.nominal_inputs()
        out += [u[k] / _nz(nom[k]) - 1.0 for k in range(len(self.input_names))]
        return np.array(out)

    # -- shared -----------------------------------------------------------------------
    def check_inputs(self, u) -> np.ndarray:
        """``u`` as a float64 array of the inputs, finite and within :meth:`input_bounds`
        (``ValueError`` otherwise)."""
        k = len(self.input_names)
        a = check_array("inputs", u, None, f"{k} real numbers {self.input_names}").reshape(-1)
        if a.shape != (k,):
            raise OptionError(f"inputs must be {k} real numbers {self.input_names}, got "
                              f"{a.shape[0]}")
        lo, hi = self.input_bounds()
        bad = (a < lo - 1e-12 * np.abs(lo)) | (a > hi + 1e-12 * np.abs(hi))
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise ValueError(f"input {self.input_names[k]} = {a[k]!r} outside "
                             f"[{lo[k]:g}, {hi[k]:g}]")
        return a

    def linear_model(self, n_cells: int = DEFAULT_CELLS, eps: float = 1e-6):
        """The linearisation about the stationary motion as a
        :class:`drill_env.analysis.linear.LinearModel` (for ``rightmost_roots``/``count_roots``).

        ``A0`` is the model's Jacobian at :meth:`stationary` with the surface slope of
        the helix (``Sp = v/w``: the surface under the bit frozen), the delayed part is
        the rank-one ``A1 = b1 c^T`` with ``b1 = df/dS`` (central difference, step
        ``eps`` times the depth of cut) and ``c^T x = x_bit - (v/w) theta`` (the helix
        the previous blade cut, first order in the state-dependent delay), delay
        ``tau = period / w``; ``B = df/du`` (central differences), outputs the states.
        The structural roots are :meth:`sym_vectors`.
        """
        from ..analysis.linear import LinearModel

        st = self.stationary(n_cells)
        n = self.n
        y, u, p = st.y, st.u, self.p
        S, Sp = read_surface(st.profile, y[self.i_theta], self.period)
        f = np.empty(n)
        jac = np.zeros((n, n))
        frc = np.empty(NF)
        d = self.rhs(y, 0.0, u, S, Sp, p, f, jac, frc, True)
        A0 = jac.copy()
        dS = eps * max(abs(d), 1e-12)
        fp, fm = np.empty(n), np.empty(n)
        self.rhs(y, 0.0, u, S + dS, Sp, p, fp, jac, frc, False)
        self.rhs(y, 0.0, u, S - dS, Sp, p, fm, jac, frc, False)
        b1 = (fp - fm) / (2.0 * dS)
        v, w = y[self.i_v], y[self.i_w]
        c = np.zeros(n)
        c[self.i_xbit] = 1.0
        c[self.i_theta] = -v / w
        m = len(u)
        B = np.zeros((n, m))
        for k in range(m):
            du = eps * max(abs(u[k]), 1.0)
            up, um = u.copy(), u.copy()
            up[k] += du
            um[k] -= du
            self.rhs(y, 0.0, up, S, Sp, p, fp, jac, frc, False)
            self.rhs(y, 0.0, um, S, Sp, p, fm, jac, frc, False)
            B[:, k] = (fp - fm) / (2.0 * du)
        # the stationary motion's own drift (positions and angles at constant speed)
        drift = np.zeros(n)
        for i in self.position_states():
            drift[i] = f[i]
        return LinearModel(scenario=None, op=st, tau=self.period / w, A0=A0,
                           A1=np.outer(b1, c), B=B, C=np.eye(n), C1=np.zeros((n, n)),
                           D=np.zeros((n, m)), b1=b1, c=c, cd=np.zeros(n), y_eq=y.copy(),
                           u_eq=u.copy(), sym_vectors=self.sym_vectors(),
                           residual=f - drift, kmr_law="n/a", freeze_line=False,
                           state_names=tuple(self.state_names),
                           input_names=tuple(self.input_names),
                           output_names=tuple(self.state_names))

    def position_states(self) -> tuple:
        """Indices of the states that drift on the stationary motion (positions and
        angles); default: ``i_xbit`` and ``i_theta``."""
        return (self.i_xbit, self.i_theta)


def _nz(x: float) -> float:
    return x if x != 0.0 else 1.0


class ModelSimulator(OwnsArrays):
    """Integrates a :class:`Model` (the generic kernel), with exact sample times.

    Parameters
    ----------
    model : Model
    h_max : float, optional
        Largest integrator step (model time units; default ``model.default_h_max``).
    tol : float, optional
        Local error tolerance (default ``model.default_tol``), in (0, 0.1].
    n_cells : int
        Cells of the bottom-hole profile over one blade spacing.

    Bounds (checked up front; :class:`drill_env.sim.options.OptionError` names the argument):

    =============  ====================================  =====================
    argument       range                                 unit
    =============  ====================================  =====================
    ``h_max``      (0, 1]                                model time units
    ``tol``        [1e-12, 0.1]                          -
    ``n_cells``    16 .. 100 000                         -
    ``duration``   0 .. 1e6 (:meth:`advance`; the kernel returns to Python every
                   :data:`PAUSE` time units, so Ctrl-C works)
    ``sample_dt``  1e-5 .. max(duration, 1), at most ``MAX_SAMPLES`` rows
    =============  ====================================  =====================
    """

    def __init__(self, model: Model, h_max: float | None = None, tol: float | None = None,
                 n_cells: int = DEFAULT_CELLS):
        if not isinstance(model, Model):
            raise ValueError(f"model must be a Model, got {type(model).__name__}")
        self.model = model
        self.h_max = check_real("h_max", model.default_h_max if h_max is None else h_max, 0.0,
                                H_MAX_MAX, model.time_unit, lo_open=True)
        self.tol = check_tol(model.default_tol if tol is None else tol)
        self.n_cells = check_cells(n_cells)
        self._err_scale = np.ascontiguousarray(model.err_scale(), dtype=np.float64)
        self._err_rel = np.ascontiguousarray(model.err_rel(), dtype=np.float64)
        self._bound = np.ascontiguousarray(model.bounds(), dtype=np.float64)
        for name, arr in (("err_scale", self._err_scale), ("err_rel", self._err_rel),
                          ("bounds", self._bound)):
            if arr.shape != (model.n,):
                raise TypeError(f"{type(model).__name__}.{name}() must have {model.n} "
                                f"entries, got {arr.shape}")
        if not np.all(self._err_scale > 0):
            raise TypeError(f"{type(model).__name__}.err_scale() must be > 0")
        self._state: ModelState | None = None
        self._hstate = np.zeros(kernel.NHST)

    # -- state ------------------------------------------------------------------------
    def reset(self, state: ModelState) -> None:
        """Restore ``state`` (copied); clears the step controller."""
        self._own_arrays()  # unpickled from Ray's store: read-only arrays copied once
        if state.y.shape != (self.model.n,):
            raise ValueError(f"state has {state.y.shape} states, the model {self.model.n}")
        if not np.all(np.isfinite(state.y)):
            raise ValueError("state.y must be finite")
        if state.profile.shape != (self.n_cells,):
            raise ValueError(f"state has {state.profile.shape[0]} profile cells, the "
                             f"simulator {self.n_cells}")
        self._state = state.copy()
        self._state.u = self.model.check_inputs(state.u)
        self._hstate[:] = 0.0

    def reset_stationary(self) -> None:
        """Start on the model's stationary motion (:meth:`Model.stationary`)."""
        self.reset(self.model.stationary(self.n_cells))

    def _require(self) -> ModelState:
        if self._state is None:
            raise RuntimeError("call reset() or reset_stationary() first")
        return self._state

    @property
    def state(self) -> ModelState:
        """A copy of the current state."""
        return self._require().copy()

    @property
    def t(self) -> float:
        return self._require().t

    @property
    def steps(self) -> tuple[int, int]:
        """Accepted and rejected steps since the last reset."""
        return int(self._hstate[1]), int(self._hstate[2])

    @property
    def forced_steps(self) -> int:
        return int(self._hstate[3])

    def set_inputs(self, u) -> None:
        """Hold inputs ``u`` (validated by :meth:`Model.check_inputs`) from now on."""
        st = self._require()
        st.u = self.model.check_inputs(u)

    # -- integration --------------------------------------------------------------------
    def advance(self, duration: float, inputs=None, sample_dt: float | None = None,
                acc: np.ndarray | None = None) -> ModelRecording:
        """Integrate for ``duration`` (model time units) under held ``inputs`` (``None``:
        keep the current ones), recording every ``sample_dt`` (landing on each sample
        time exactly).  The accumulators of the interval are the recording's ``acc``;
        with ``acc`` (an array of ``dynamics.NACC``) they are added to it instead (in
        place).  Raises :class:`SimulationDiverged` (the simulator keeps the last good
        state)."""
        self._own_arrays()
        st = self._require()
        duration, sdt = check_sampling(duration, sample_dt, DURATION_MAX)
        if inputs is not None:
            self.set_inputs(inputs)
        m = self.model
        nrec = int(math.floor(duration / sdt + 1e-9)) + 1 if sdt > 0 else 1
        rec = np.empty((nrec, kernel.rec_width(m.n)))
        if acc is None:
            acc = _fresh_acc()
        elif acc.shape != (dyn.NACC,) or acc.dtype != np.float64:
            raise ValueError(f"acc must be a float64 array of {dyn.NACC}, got {acc.shape}")
        # the kernel returns to Python every PAUSE time units (after a step, not a step cut
        # short: the same steps as one call), so that Ctrl-C is seen
        t_origin, t_end, nrow = st.t, st.t + duration, 0
        eps_t = 1e-12 * max(1.0, abs(t_end))
        while True:
            status, t, k = kernel.advance(
                m.rhs, m.integrand, st.y, st.profile, st.meta, st.t, t_end, self.h_max,
                self.tol, self._hstate, st.u, m.p, m.i_theta, m.i_xbit, m.period,
                self._err_scale, self._err_rel, self._bound, sdt, t_origin, rec[nrow:], acc,
                st.t + PAUSE)
            st.t = t
            nrow += k
            if status != kernel.OK or not t_end - t > eps_t:
                break
        out = ModelRecording(m, rec[:nrow], dict(zip(dyn.ACC_NAMES, acc.tolist())))
        if status != kernel.OK:
            raise SimulationDiverged(kernel.STATUS_TEXT[status], t, st.copy())
        return out

    def run(self, t_end: float, sample_dt: float | None = None) -> ModelRecording:
        """Advance under the held inputs until ``t = t_end``."""
        return self.advance(t_end - self.t, None, sample_dt)


# -- signal analysis shared by the validations (tests, figure scripts) -------------------
def growth_rate(t: np.ndarray, x: np.ndarray, t0: float = 0.0) -> tuple[float, float]:
    """Exponential growth rate and angular frequency of an oscillation ``x(t)`` about 0
    over ``t >= t0``: a least-squares line through ``log`` of its local maxima, and
    ``2 pi`` over their mean spacing.  Returns ``(sigma, omega)`` (1/time units)."""
    t, x = np.asarray(t, float), np.asarray(x, float)
    i = np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]) & (t[1:-1] >= t0)
                       & (x[1:-1] > 0)) + 1
    if i.size < 3:
        raise ValueError(f"growth_rate: {i.size} maxima after t0 = {t0}: too short a record")
    sigma = float(np.polyfit(t[i], np.log(x[i]), 1)[0])
    return sigma, float(2.0 * math.pi / np.mean(np.diff(t[i])))


def mean_period(t: np.ndarray, x: np.ndarray, level: float, t0: float = 0.0) -> float:
    """Mean time between upward crossings of ``level`` by ``x(t)`` over ``t >= t0``
    (crossing times linearly interpolated)."""
    t, x = np.asarray(t, float), np.asarray(x, float)
    k = np.flatnonzero((x[:-1] < level) & (x[1:] >= level) & (t[:-1] >= t0))
    if k.size < 2:
        raise ValueError(f"mean_period: {k.size} crossings of {level} after t0 = {t0}")
    tc = t[k] + (level - x[k]) * (t[k + 1] - t[k]) / (x[k + 1] - x[k])
    return float(np.mean(np.diff(tc)))
