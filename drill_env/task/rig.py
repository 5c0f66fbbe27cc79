"""The shared core of :class:`~drill_env.envs.drill_string.DrillStringEnv` and
:class:`~drill_env.envs.vector.DrillStringVectorEnv`.

Both environments are thin shells around one :class:`DrillCore` (``N = 1`` for the
scalar env, ``N = num_envs`` for the vector env), so there is exactly one piece of
code per idea and a vector env reproduces ``N`` scalar envs bit for bit:

:class:`RigBatch`
    The state of ``N`` independent rigs as row-stacked arrays, advanced by *one*
    call of :func:`drill_env.sim.dynamics.advance_batch` (each row runs exactly the
    scalar integrator code path).
:class:`ActionMap`
    Normalised actions in ``[-1, 1]`` to physical inputs ``(V_CD, V_c, K_mr,
    C_mr)`` for an action set, with clipping, a NaN/inf check and an optional
    actuator lag / rate limit.
:class:`Observer`
    Physical signals to the normalised float32 observation vector.
:class:`SmoothnessReward`
    Minus the control-period mean of the smoothness-index integrand, from the
    kernel's exact accumulators.
:class:`Termination`
    Numerical divergence and the drill-pipe twist-off limit.
:class:`DrillCore`
    The episode logic over the parts: option resolution, resets of selected rows
    (steady start or equilibrium start), the control step, the ``info`` signals.

The control step (:meth:`DrillCore.step`) is one compiled call,
:func:`drill_env.task.stepkernel.step_rows`: action map, inputs, integrator, reward,
termination test, the episode's bookkeeping, observation and the numbers of ``info``
row by row; the parts' own methods run the same row functions.  The
rest is numpy on 1-D/2-D arrays, the logarithms and powers by
:mod:`drill_env._support.fixedmath`, so a row's numbers do not depend on how many rows are
stepped with it.
"""

from __future__ import annotations

import math
import dataclasses
from dataclasses import dataclass

import numba as nb
import numpy as np

from ..sim import dynamics as dyn
from ..sim.dynamics import apply_inputs
from .._support import fixedmath as fm
from . import stepkernel as sk
from ..sim.options import (SCENARIO_OPTIONS, OptionError, _short, check_array, check_int,
                           check_option, check_real, scenario_fields)
from ..sim.params import RigParams
from ..sim.bottomhole import DEFAULT_CELLS
from .sensing import ClippedBox, SensingLayer, resolve_sensing, row_views
from ..sim.simulator import (DEFAULT_DT, DEFAULT_TOL, PAUSE_S, RPM, Scenario, SimState,
                             Simulator, check_cells, check_dt, check_tol, equilibrium_state,
                             operating_point,
                             steady_start)

__all__ = ["RigBatch", "ActionMap", "Observer", "SmoothnessReward", "Termination", "DrillCore",
           "TWIST_OFF_TORQUE", "ACTION_SETS", "OBS_SETS", "OBS_SPEC", "INPUT_NAMES",
           "RESET_OPTIONS", "INFO_KEYS", "INPUT_INFO_KEYS", "PAPER_WD",
           "PAPER_VD", "piecewise_action", "piecewise_inverse", "ACTION_ZERO", "START_OPTIONS",
           "seeded_start"]

PAPER_WD = 120.0 * RPM  #: the paper's table-speed set-point [rad/s] (observation reference)
PAPER_VD = 7e-3  #: the paper's feed set-point [m/s] (observation reference)

#: Twist-off limit [N m] of the pipe torque at the surface (see :class:`Termination`).
#: The lumped pipe's own section, A_p = 3.50681e-3 m^2 and polar I_p = 1.21875e-5 m^4,
#: is that of a 5 in x 4.276 in (127.0 mm x 108.6 mm) tube, i.e. API 5 in 19.5 lb/ft
#: drill pipe.  Its torsional yield (API RP 7G, new pipe, von Mises shear yield
#: 0.577 Y_m) is T = 0.577 Y_m I_p / (D/2); for the lowest grade, E-75
#: (Y_m = 75 ksi = 517.1 MPa): 0.577 * 517.1e6 * 1.21875e-5 / 0.0635 = 57.3 kN m
#: (RP 7G tabulates 41 200 ft lbf = 55.9 kN m for the same pipe).
TWIST_OFF_TORQUE = 57.3e3

#: physical input channels, in the order of ``Inputs`` and the kernel's drive vector
INPUT_NAMES = ("v_cd", "v_c", "k_mr", "c_mr")
#: the channels each action set controls (the others hold their episode start value)
ACTION_SETS = {"full": (0, 1, 2, 3), "absorber": (2, 3), "surface": (0, 1)}

# -- observation specification ------------------------------------------------------
#: (name, group, description) of every observation entry, in order; ``obs="full"``
#: uses all of them, ``obs="surface"`` all but the ``downhole`` group.
OBS_SPEC = (
    ("table_speed", "surface", "w_rt / w_op - 1"),
    ("surface_torque", "surface", "K (th_rt - th) / T_op - 1 (pipe torque at the table)"),
    ("motor_current", "surface", "I_m / I_m,op - 1 (rotary-table motor current)"),
    ("hook_load", "surface", "(F_hook - F_hook,op) / WOB_op"),
    ("drum_speed", "surface", "w_dw / w_dw,op - 1"),
    ("block_position", "surface", "(x_top - x_top,0 - v_op t) / (v_op * 10 s)"),
    ("bit_speed", "downhole", "w / w_op - 1"),
    ("bit_velocity", "downhole", "v_bit / v_op - 1"),
    ("bha_velocity", "downhole", "v_a / v_op - 1"),
    ("wob", "downhole", "WOB / WOB_op - 1"),
    ("tob", "downhole", "TOB / TOB_op - 1"),
    ("doc", "downhole", "d / d_op - 1 (depth of cut)"),
    ("v_cd", "actuator", "V_CD / V_CD,nom - 1 (held table voltage)"),
    ("v_c", "actuator", "V_c / V_c,nom - 1 (held drawworks voltage)"),
    ("k_mr", "actuator", "K_mr on its log scale, -1 = 0.001 %, +1 = 100 %"),
    ("c_mr", "actuator", "C_mr on its log scale, -1 = 1 %, +1 = 100 %"),
    ("wd", "setpoint", "w_d / (120 rpm) - 1"),
    ("vd", "setpoint", "V_d / (7 mm/s) - 1"),
)
OBS_NAMES_ALL = tuple(s[0] for s in OBS_SPEC)
assert len(OBS_SPEC) == sk.N_OBS_RAW  # the raw signals drill_env.task.stepkernel.obs_row fills
OBS_SETS = {"full": tuple(range(len(OBS_SPEC))),
            "surface": tuple(i for i, s in enumerate(OBS_SPEC) if s[1] != "downhole")}
_BLOCK_SCALE_S = 10.0  # block-position error unit: seconds of feed
_FULL_INDEX = np.array(OBS_SETS["full"], dtype=np.int64)

# -- reset options ------------------------------------------------------------------
#: the reset's options: the scenario options (:data:`drill_env.sim.options.SCENARIO_OPTIONS`,
#: checked by :func:`drill_env.sim.options.check_option`) and the start's
#: the seeded start's options (:func:`seeded_start`): name -> (largest value, unit,
#: resolution); reset options pin a value, the constructor's ``<name>_max`` arguments
#: set the range ``[0, max]`` a reset draws it from (whole resolution steps, uniformly)
START_OPTIONS = {"start_gap_mm": (100.0, "mm", 1e-3), "start_extra_s": (60.0, "s", 1e-3)}
RESET_OPTIONS = tuple(SCENARIO_OPTIONS) + ("randomize", "start", "settle_s") + tuple(START_OPTIONS)
START_MODES = ("steady", "equilibrium")
#: seed of the start library (``randomize_points``): point ``j`` of a box draws its
#: values from ``default_rng([POINTS_SEED, j])``, the same in every process and for
#: every library size (a library of M points is the first M of any larger one)
POINTS_SEED = 20261217
#: largest ``randomize_points``
MAX_POINTS = 1_000_000

#: the scalar entries of ``info`` (see :meth:`DrillCore.info_table`), in order
INFO_KEYS = ("t", "si_bha", "si_bit", "ssi", "stick", "off_bottom", "stick_fraction",
             "off_bottom_fraction", "wob", "tob", "doc", "rop")
INFO_BOOL_KEYS = ("stick", "off_bottom")
#: the ``info`` keys of the held physical inputs (V, V, N/m, N s/m)
INPUT_INFO_KEYS = tuple("input_" + k for k in INPUT_NAMES)
#: the numbers of a row's flat ``info`` in order (:func:`drill_env.task.stepkernel.info_flat_row`):
#: :data:`INFO_KEYS`, the physical signals, the held inputs; a key listed twice (``t``,
#: ``wob``, ``tob``, ``doc``: the same values) keeps its first place and its last value
INFO_FLAT_KEYS = INFO_KEYS + tuple(dyn.OBS_NAMES) + INPUT_INFO_KEYS
assert len(INFO_KEYS) == sk.N_INFO


def check_reset_options(options, known) -> dict:
    """``options`` of a reset (``None``: none) as a dict whose keys are all in ``known``;
    a one-line ``OptionError``/``ValueError`` otherwise (every core's reset)."""
    options = {} if options is None else options
    if not isinstance(options, dict):
        raise ValueError(f"options must be a dict, got {type(options).__name__}")
    unknown = set(options) - set(known)
    if unknown:
        raise OptionError(f"unknown reset option(s) {sorted(unknown, key=str)}; known: "
                          f"{list(known)}")
    return options


#: Bounds of the environment's arguments (also tabled in the DrillStringEnv docstring).
CONTROL_DT_RANGE = (1e-3, 10.0)  #: control period [s]
MAX_ENVS = 4096  #: rigs of one vector env
MAX_HORIZON = 10_000_000  #: control steps of an episode


_NHST = getattr(dyn, "NHST", 3)  # step-controller state slots
_NUH = getattr(dyn, "NUH", 4)  # drive slots the right-hand side reads


# The kernels of this module are not cached on disk: numba's cache is keyed on this
# file only and would not see a change of dynamics.apply_inputs (a callee) or of the
# dynamics column constants they read.  They compile in ~0.3 s per process.
@nb.njit(cache=False)
def _apply_inputs_batch(DRIVE, Y, U, mask):
    for i in range(DRIVE.shape[0]):
        if mask[i]:
            apply_inputs(DRIVE[i], Y[i], U[i, 0], U[i, 1], U[i, 2], U[i, 3])


# =====================================================================================
def check_threads(num_threads) -> int | None:
    """``num_threads`` for :class:`RigBatch`: ``None`` (numba's current thread count) or a
    whole number from 1 to ``NUMBA_NUM_THREADS`` (numba's pool size, fixed at start)."""
    if num_threads is None:
        return None
    return check_int("num_threads", num_threads, 1, nb.config.NUMBA_NUM_THREADS)


def run_rows(serial, parallel, n: int, threads: int | None, *args):
    """Call the row kernel ``parallel(*args)`` (a ``prange`` over the rows) or its serial
    twin: ``serial`` for one row or ``threads == 1`` (no parallel region, so no numba
    worker spins beside other work), ``parallel`` on numba's current thread count for
    ``threads is None``, and on ``threads`` of them otherwise (numba's setting restored
    after the call).  The rows are independent, so every choice gives the same bits."""
    if n == 1 or threads == 1:
        return serial(*args)
    if threads is None:
        return parallel(*args)
    prev = nb.get_num_threads()
    nb.set_num_threads(threads)
    try:
        return parallel(*args)
    finally:
        nb.set_num_threads(prev)


class RigBatch:
    """``N`` rigs as row-stacked kernel arrays, advanced together.

    Attributes (row ``i`` is rig ``i``): ``Y (N, 14)`` state, ``PROF (N, n_cells)``
    and ``META (N, 2)`` bottom-hole profile, ``T (N,)`` time [s], ``HST (N, 3)``
    step-controller state, ``DRIVE (N, NU)`` held inputs, ``P (N, NP)`` packed rig
    parameters, ``WD, VD (N,)`` set-points (``T``, ``T_END``, ``WD``, ``VD`` are the
    rows of ``TV (4, N)``), ``ACC (N, NACC)`` accumulators (since
    the row's last :meth:`load`/:meth:`rebase`), ``STATUS (N,)`` kernel status,
    ``OBS (N, NOBS)`` observables at the current state (``dynamics.OBS_NAMES``).
    ``threads``: how many of numba's threads a call spreads the rows over
    (:func:`run_rows`; ``None``, the default, numba's current count; 1 the serial kernels).
    """

    T, T_END, WD, VD = row_views("TV", "``(N,)`` time [s]", "``(N,)`` end of the current "
                                 "advance [s]", "``(N,)`` table-speed set-point [rad/s]",
                                 "``(N,)`` feed set-point [m/s]")
    #: numba threads of a call (:func:`run_rows`); the class default serves pickles
    #: made before the attribute existed
    threads: int | None = None

    def __init__(self, n: int, n_cells: int = DEFAULT_CELLS, dt: float = DEFAULT_DT,
                 tol: float = DEFAULT_TOL):
        n = check_int("num_envs", n, 1, MAX_ENVS)
        self.n, self.n_cells = n, check_cells(n_cells)
        self.dt, self.tol = check_dt(dt), check_tol(tol)
        self.Y = np.zeros((n, dyn.NX))
        self.PROF = np.zeros((n, self.n_cells))
        self.META = np.zeros((n, 2))
        self.TV = np.ones((4, n))  # rows: T, T_END, WD, VD
        self.TV[:2] = 0.0
        self.HST = np.zeros((n, _NHST))
        self.DRIVE = np.zeros((n, dyn.NU))
        self.P = np.zeros((n, RigParams().to_array().shape[0]))
        self.ACC = np.zeros((n, dyn.NACC))
        self.STATUS = np.zeros(n, dtype=np.int64)
        self.OBS = np.zeros((n, dyn.NOBS))
        self._all = np.ones(n, dtype=np.bool_)
        for i in range(n):
            self._clear_acc(i)

    def _clear_acc(self, i: int) -> None:
        a = self.ACC[i]
        a[:] = 0.0
        a[dyn.A_WMAX] = a[dyn.A_WOBMAX] = a[dyn.A_TOBMAX] = -np.inf
        a[dyn.A_WMIN] = np.inf

    def load(self, i: int, state: SimState, scenario: Scenario) -> None:
        """Put ``state`` of ``scenario`` into row ``i`` (copied); clears the row's
        accumulators, step-controller state and status, and observes it."""
        if state.profile.shape[0] != self.n_cells:
            raise ValueError(f"state has {state.profile.shape[0]} profile cells, the batch "
                             f"{self.n_cells}")
        if state.drive.shape != (dyn.NU,):
            raise ValueError(f"state.drive has {state.drive.shape[0]} slots, the kernel "
                             f"{dyn.NU}: a stale steady-start cache entry from an older drive "
                             f"layout? (clear drill_env.sim.simulator.cache_dir())")
        self.Y[i] = state.y
        self.PROF[i] = state.profile
        self.META[i] = state.meta
        self.DRIVE[i] = state.drive
        self.T[i] = state.t
        self.P[i] = scenario.params.to_array()
        self.WD[i] = scenario.wd
        self.VD[i] = scenario.vd
        self.STATUS[i] = dyn.OK
        self.rebase(i, t=state.t)

    def rebase(self, i: int, t: float = 0.0) -> None:
        """Start row ``i``'s clock at ``t`` and clear its accumulators and step control."""
        self.T[i] = t
        self.HST[i] = 0.0
        self._clear_acc(i)
        self.observe(i)

    def observe(self, i: int) -> None:
        """Recompute ``OBS[i]`` at the current state of row ``i``."""
        u = self.DRIVE[i, :_NUH].copy()
        u[1] = dyn.drawworks_voltage(self.DRIVE[i], self.T[i])
        dyn.observe(self.Y[i], u, self.PROF[i], 2.0 * math.pi / self.P[i, dyn.P_N], self.P[i],
                    self.OBS[i], self.T[i])

    def set_inputs(self, U: np.ndarray, rows=None) -> None:
        """Hold inputs ``U (N, 4)`` = (V_CD, V_c, K_mr, C_mr) from now on (ends any ramp)
        through :func:`drill_env.sim.dynamics.apply_inputs` (which re-anchors the
        semi-active absorber spring); with ``rows`` (bool mask) only those rows."""
        mask = self._all if rows is None else np.asarray(rows, dtype=np.bool_)
        _apply_inputs_batch(self.DRIVE, self.Y, np.ascontiguousarray(U, dtype=np.float64), mask)

    def advance(self, duration) -> np.ndarray:
        """Integrate every row by ``duration`` [s] (scalar, or ``(N,)`` with 0 for rows to
        leave alone) in one :func:`~drill_env.sim.dynamics.advance_batch` call; rows with a
        non-zero status are skipped.  Returns ``STATUS``."""
        np.add(self.T, duration, out=self.T_END)
        # several rigs: spread over numba's threads (independent rows, same bits)
        run_rows(dyn.advance_batch, dyn.advance_batch_parallel, self.Y.shape[0], self.threads,
                 self.Y, self.PROF, self.META, self.T, self.T_END, self.dt, self.tol, self.HST,
                 self.DRIVE, self.P, self.WD, self.VD, self.ACC, self.STATUS, self.OBS)
        return self.STATUS

    def settle(self, duration: np.ndarray) -> np.ndarray:
        """Integrate the rows with ``duration[i] > 0`` [s] by that long, in chunks of
        about :data:`~drill_env.sim.simulator.PAUSE_S` of simulated time per kernel call
        (Ctrl-C is seen between them; the chunks take exactly the steps of one
        :meth:`advance`), then observe them.  Returns ``STATUS``."""
        duration = np.asarray(duration, dtype=np.float64)
        np.add(self.T, duration, out=self.T_END)
        rec = np.empty((1, dyn.NOBS))
        for i in np.flatnonzero(duration > 0):
            # the scalar kernel of advance_batch's rows (compiled and cached once), paused
            # after the first step past each second: the same steps as one call
            t_end = float(self.T_END[i])
            eps = 1e-12 * max(1.0, abs(t_end))
            while self.STATUS[i] == dyn.OK and t_end - self.T[i] > eps:
                status, t, _ = dyn.advance(
                    self.Y[i], self.PROF[i], self.META[i], float(self.T[i]), t_end, self.dt,
                    self.tol, self.HST[i], self.DRIVE[i], self.P[i], float(self.WD[i]),
                    float(self.VD[i]), 0.0, 0.0, rec, self.ACC[i], float(self.T[i]) + PAUSE_S)
                self.T[i] = t
                self.STATUS[i] = status
            self.observe(int(i))
        return self.STATUS


# =====================================================================================
def piecewise_action(a: np.ndarray, mid: np.ndarray, lo, hi) -> np.ndarray:
    """The value ``a`` in ``[-1, 1]`` commands on a range ``[lo, hi]`` with ``a = 0`` at
    ``mid``: ``mid + a (mid - lo)`` for ``a < 0``, ``mid + a (hi - mid)`` for ``a >= 0``
    (elementwise IEEE arithmetic, broadcast).  The variant models' action map (around
    their nominal inputs) and the main rig's ``action_zero="start"`` map (around the
    episode-start inputs, in its normalised coordinates) are this one function
    (:func:`drill_env.task.stepkernel.piecewise_row`)."""
    arrs = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (a, mid, lo, hi)))
    flat = [np.ascontiguousarray(x).reshape(-1) for x in arrs]
    out = np.empty(arrs[0].shape)
    sk.piecewise_flat(*flat, out.reshape(-1))
    return out


def piecewise_inverse(x: np.ndarray, mid: np.ndarray, lo, hi) -> np.ndarray:
    """The (unclipped) ``a`` of :func:`piecewise_action` that commands ``x`` (0 where the
    side of the range it falls on is empty; :func:`drill_env.task.stepkernel.piecewise_inverse_row`,
    broadcast)."""
    arrs = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (x, mid, lo, hi)))
    flat = [np.ascontiguousarray(v).reshape(-1) for v in arrs]
    out = np.empty(arrs[0].shape)
    sk.piecewise_inverse_flat(*flat, out.reshape(-1))
    return out


ACTION_ZERO = ("absolute", "start")


class ActionMap:
    """Normalised actions ``a`` in ``[-1, 1]`` to the physical inputs of each row.

    Every input channel ``c`` has a normalised coordinate ``z_c`` in ``[-1, 1]``:

    ====  ======  =============================================================
    c     input   physical value for ``z``
    ====  ======  =============================================================
    0     V_CD    ``V_CD,nom (1 + z)`` for ``z < 0``, ``V_CD,nom (1 + z/2)`` for
                  ``z >= 0``: 0 .. 1.5 x nominal, nominal at ``z = 0``
    1     V_c     ``V_c,nom (1 + z)``: 0 .. 2 x nominal, nominal at ``z = 0``
    2     K_mr    ``K_max 10^(5 (z - 1) / 2)``: 0.001 % .. 100 % (log scale;
                  ``z = 0`` is 0.316 %), ``K_max = 7.54e9 N/m``
    3     C_mr    ``C_max 10^(z - 1)``: 1 % .. 100 % (log scale; ``z = 0`` is
                  10 %), ``C_max = 5.13e4 N s/m``
    ====  ======  =============================================================

    (the log-scale ends are the device range ``Absorber.K_frac_min``/``C_frac_min``;
    the nominal voltages are the scenario's, for its set-points).  An action set
    controls a subset of the channels, in this order; the others hold the value
    they had at the episode start (nominal voltages, the start absorber setting).

    * ``zero="absolute"`` (default): the action of a channel is its ``z``.
      ``zero="start"``: action 0 holds the episode-start input of every channel and
      ``-1``/``+1`` reach the ends of its range,
      ``z = piecewise_action(a, z_start, -1, 1)`` (:func:`piecewise_action`), so an
      agent that starts near 0 keeps the scenario's start setting (e.g. a rigid
      absorber) instead of commanding ``K_mr`` 0.316 %, ``C_mr`` 10 %.
    * Out-of-range actions are clipped to ``[-1, 1]`` (no error, no warning);
      NaN or inf raises ``ValueError``, as does a wrong shape.
    * Actuator realism, default OFF: per channel a first-order lag of time
      constant ``tau`` [s] and a rate limit ``rate`` [normalised units per second]
      act on ``z``.  The command ``a_k`` is held over the control period
      ``dt``; the lag state is updated exactly at the control instants,
      ``z_{k+1} = lam z_k + (1 - lam) a_k``, ``lam = exp(-dt / tau)``, the
      increment is then clipped to ``+-rate dt``, and the input held during the
      period is the exact period-mean of the continuous lag response,
      ``z_k + c (z_{k+1} - z_k)`` with ``c = 1/(1 - lam) - tau/dt`` (``c = 1``
      without lag).  In ``z`` coordinates the lag is linear in the voltages and
      acts on ``log K_mr`` and ``log C_mr`` (the MR field sets the log-coefficient
      more naturally than the coefficient).
    """

    lam, mean_c, step_max = row_views(
        "lag_table", "``(4,)`` lag factor per control period",
        "``(4,)`` period-mean weight of the lag response",
        "``(4,)`` largest change of ``z`` per period")
    v_cd_nom, v_c_nom, k_max, c_max, k_dec, c_dec = row_views(
        "scale_table", "``(N,)`` nominal table voltage [V]",
        "``(N,)`` nominal drawworks voltage [V]", "``(N,)`` largest absorber stiffness [N/m]",
        "``(N,)`` largest absorber damping [N s/m]", "``(N,)`` decades of the K_mr log scale",
        "``(N,)`` decades of the C_mr log scale")
    z, z_start, z_held, U_held = row_views(
        "input_table", "``(N, 4)`` lag state / held normalised inputs",
        "``(N, 4)`` normalised inputs at the episode start",
        "``(N, 4)`` normalised inputs held this period",
        "``(N, 4)`` physical inputs held (from z_held)")

    def __init__(self, n: int, action_set: str = "full", dt: float = 0.05, tau=0.0,
                 rate=None, zero: str = "absolute"):
        if not isinstance(action_set, str) or action_set not in ACTION_SETS:
            raise ValueError(f"action_set must be one of {sorted(ACTION_SETS)}, got "
                             f"{action_set!r}")
        if not isinstance(zero, str) or zero not in ACTION_ZERO:
            raise ValueError(f"action_zero must be one of {ACTION_ZERO}, got {zero!r}")
        self.zero = zero
        self.n = int(n)
        self.action_set = action_set
        self.channels = np.array(ACTION_SETS[action_set])
        self.dim = len(self.channels)
        self.names = tuple(INPUT_NAMES[c] for c in self.channels)
        self.dt = float(dt)
        tau = self._per_channel("actuator_tau", 0.0 if tau is None else tau)
        if np.any(tau < 0):
            raise ValueError(f"actuator_tau must be >= 0 s, got {tau}")
        rate = self._per_channel("actuator_rate", np.inf if rate is None else rate,
                                 allow_inf=True)
        if np.any(rate <= 0):
            raise ValueError(f"actuator_rate must be > 0 (units/s), got {rate}")
        self.tau, self.rate = tau, rate
        with np.errstate(divide="ignore", over="ignore"):
            one_minus_lam = np.array([-fm.expm1(-self.dt / t) if t > 0 else 1.0
                                      for t in tau.tolist()])
            lam = 1.0 - one_minus_lam
            mean_c = np.where(tau > 0, 1.0 / one_minus_lam - tau / self.dt, 1.0)
        self.lagged = bool(np.any(tau > 0) or np.any(np.isfinite(rate)))
        self.lag_table = np.stack([lam, mean_c, rate * self.dt])  # lam, mean_c, step_max
        # per-row scales (set by reset_row): v_cd_nom, v_c_nom, k_max, c_max, k_dec, c_dec
        self.scale_table = np.ones((6, self.n))
        self.scale_table[4] = 5.0  # decades of the K log scale
        self.scale_table[5] = 2.0
        self.input_table = np.zeros((4, self.n, 4))  # z, z_start, z_held, U_held

    def _per_channel(self, name, value, allow_inf=False) -> np.ndarray:
        """A number or 4 numbers (one per channel), each real and finite (``allow_inf``:
        inf too), ``tau`` in [0, 3600] s, ``rate`` > 0."""
        items = [value] if np.ndim(value) == 0 else list(np.asarray(value, dtype=object).ravel())
        if np.ndim(value) not in (0, 1) or len(items) not in (1, 4):
            raise OptionError(f"{name} must be a number or 4 numbers (V_CD, V_c, K_mr, C_mr), "
                              f"got {_short(value)}")
        out = []
        for v in items:
            if allow_inf and isinstance(v, (float, np.floating)) and v == math.inf:
                out.append(math.inf)
            elif name == "actuator_tau":
                out.append(check_real(name, v, 0.0, 3600.0, "s"))
            else:
                out.append(check_real(name, v, 0.0, 1e9, "units/s", lo_open=True))
        return np.array(out * 4 if len(out) == 1 else out, dtype=np.float64)

    # -- per-row setup --------------------------------------------------------------
    def reset_row(self, i: int, scenario: Scenario) -> None:
        """Scales of row ``i`` from ``scenario``; the held inputs start at its nominal
        voltages and absorber setting."""
        p = scenario.params
        self.v_cd_nom[i] = scenario.v_cd
        self.v_c_nom[i] = scenario.v_c
        self.k_max[i] = p.absorber.K_mr_max
        self.c_max[i] = p.absorber.C_mr_max
        self.k_dec[i] = -fm.log10(p.absorber.K_frac_min)
        self.c_dec[i] = -fm.log10(p.absorber.C_frac_min)
        phys = np.array([[scenario.v_cd, scenario.v_c, scenario.k_mr, scenario.c_mr]])
        z = self._to_z(phys, np.array([i]))[0]
        self.z[i] = self.z_start[i] = self.z_held[i] = np.clip(z, -1.0, 1.0)
        self.U_held[i] = self._from_z(self.z_held[i:i + 1], [i])[0]

    # -- mapping --------------------------------------------------------------------
    def _scales(self, rows=None) -> tuple:
        """The six per-row scales of the map, of ``rows`` (default all)."""
        scales = (self.v_cd_nom, self.v_c_nom, self.k_max, self.c_max, self.k_dec, self.c_dec)
        return scales if rows is None else tuple(a[rows] for a in scales)

    def _to_z(self, U: np.ndarray, rows) -> np.ndarray:
        """``z`` of the physical inputs ``U (len(rows), 4)`` of ``rows``
        (:func:`drill_env.task.stepkernel.to_z_row`)."""
        z = np.empty((U.shape[0], 4))
        sk.to_z_rows(np.ascontiguousarray(U, dtype=np.float64), *self._scales(rows), z)
        return z

    def _from_z(self, z: np.ndarray, rows=None) -> np.ndarray:
        """The physical inputs of ``z (len(rows), 4)`` of ``rows`` (default: all rows)
        (:func:`drill_env.task.stepkernel.from_z_row`)."""
        U = np.empty((z.shape[0], 4))
        sk.from_z_rows(np.ascontiguousarray(z, dtype=np.float64), *self._scales(rows), U)
        return U

    def to_action(self, rows=None, **physical) -> np.ndarray:
        """The (unclipped) action that commands the given physical inputs (keywords
        ``v_cd, v_c, k_mr, c_mr`` in V, V, N/m, N s/m, numbers or one per row; omitted
        channels: the start value), for ``rows`` (default all).  Shape ``(len(rows),
        dim)`` (:func:`drill_env.task.stepkernel.to_action_rows`)."""
        idx = np.arange(self.n) if rows is None else np.arange(self.n)[np.atleast_1d(rows)]
        unknown = set(physical) - set(INPUT_NAMES)
        if unknown:
            raise ValueError(f"unknown inputs {sorted(unknown)}; known: {INPUT_NAMES}")
        U_set = np.zeros((idx.shape[0], 4))
        given = np.zeros(4, dtype=np.bool_)
        for c, name in enumerate(INPUT_NAMES):
            if name in physical:
                U_set[:, c] = physical[name]
                given[c] = True
        out = np.empty((idx.shape[0], self.dim))
        sk.to_action_rows(idx, self.z_start, U_set, given, self.channels, self.zero == "start",
                          *self._scales(), out)
        return out

    def command(self, actions: np.ndarray) -> np.ndarray:
        """The commanded normalised inputs ``z`` of the action channels for clipped
        ``actions (N, dim)`` (see ``zero``)."""
        out = np.empty((actions.shape[0], self.dim))
        sk.command_rows(np.ascontiguousarray(actions, dtype=np.float64), self.channels,
                        self.z_start, self.zero == "start", out)
        return out

    @staticmethod
    def check(actions, shape) -> np.ndarray:
        """``actions`` as a float64 array of ``shape``: real numbers (integer or float
        dtype; not bool, complex, strings, objects or a masked array), finite;
        :class:`~drill_env.sim.params.OptionError` naming ``action`` otherwise."""
        if (type(actions) is np.ndarray and actions.dtype.kind == "f"
                and actions.shape == shape):  # a policy's action: check_array's quick path
            a = actions.astype(np.float64)
            if sk.all_finite(a.reshape(-1)):
                return a
        return check_array("action", actions, shape,
                           f"a real-valued array of shape {shape} in [-1, 1]")

    def apply(self, actions: np.ndarray, rows=None) -> np.ndarray:
        """Clip ``actions (N, dim)``, update the held inputs of ``rows`` (default all;
        a bool mask) and return the physical inputs ``U (N, 4)`` of all rows
        (:func:`drill_env.task.stepkernel.apply_row`, the fused step's arithmetic)."""
        active = (np.ones(self.n, dtype=np.bool_) if rows is None
                  else np.asarray(rows, dtype=np.bool_))
        sk.apply_rows(active, np.ascontiguousarray(actions, dtype=np.float64), *self.kernel_args())
        return self.U_held

    def packed_args(self) -> tuple:
        """The map's arrays in the order :func:`drill_env.task.stepkernel.step_rows` takes
        them after ``actions, active``: the stacked tables of :meth:`kernel_args`."""
        return (self.channels, self.zero == "start", self.lagged, self.lag_table,
                self.input_table, self.scale_table)

    def kernel_args(self) -> tuple:
        """The map's arrays in the order :func:`drill_env.task.stepkernel.apply_row` takes
        them after ``actions``."""
        return (self.channels, self.zero == "start", self.lagged, self.lam, self.mean_c,
                self.step_max, self.z, self.z_start, self.z_held, self.U_held, self.v_cd_nom,
                self.v_c_nom, self.k_max, self.c_max, self.k_dec, self.c_dec)


# =====================================================================================
class Observer(ClippedBox):
    """Physical signals of each row to the normalised observation (float32).

    The normalisation is fixed per episode from the scenario's analytic steady
    drilling solution (:func:`drill_env.sim.simulator.operating_point`, subscript
    ``op``): entry ``(x - c) / s`` with the centre ``c`` and scale ``s`` of
    :data:`OBS_SPEC`; e.g. ``bit_speed = w / w_op - 1`` is 0 in steady drilling
    and -1 when the bit sticks.  Every entry is clipped to ``[-clip, clip]``
    (default 10: ten times the operating value), which bounds the space.
    """

    center, scale = row_views("norm", "``(N, 18)`` centre of each raw entry",
                              "``(N, 18)`` scale of each raw entry")
    _J_BLOCK = 5
    _J_K, _J_C = 14, 15
    _J_WD, _J_VD = 16, 17

    def __init__(self, n: int, obs: str = "full", clip: float = 10.0):
        if not isinstance(obs, str) or obs not in OBS_SETS:
            raise ValueError(f"obs must be one of {sorted(OBS_SETS)}, got {obs!r}")
        self.n = int(n)
        self.obs_set = obs
        self.index = np.array(OBS_SETS[obs], dtype=np.int64)
        self.names = tuple(OBS_NAMES_ALL[j] for j in self.index)
        self.groups = tuple(OBS_SPEC[j][1] for j in self.index)
        self.downhole_mask = np.array([g == "downhole" for g in self.groups])
        self.clip = check_real("obs_clip", clip, 0.0, 1e6, lo_open=True)
        self.dim = len(self.index)
        m = len(OBS_SPEC)
        self.norm = np.zeros((2, self.n, m))  # centre, scale
        self.norm[1] = 1.0
        self.v_op = np.ones(self.n)
        self.i_op = np.ones(self.n)  # |drawworks current| at the operating point [A]


    def reset_row(self, i: int, scenario: Scenario, op, x_top0: float, k_dec: float,
                  c_dec: float) -> None:
        p = scenario.params
        w_dw_op = op.v * p.N_lines / p.R_dw
        c = self.center[i]
        s = self.scale[i]
        ratio = {0: op.w, 1: op.surface_torque, 2: op.I_m, 4: w_dw_op, 6: op.w, 7: op.v, 8: op.v,
                 9: op.wob, 10: op.tob, 11: op.doc, 12: scenario.v_cd, 13: scenario.v_c,
                 16: PAPER_WD, 17: PAPER_VD}
        for j, v in ratio.items():
            c[j] = s[j] = v
        c[3], s[3] = op.hook_load, op.wob
        c[self._J_BLOCK], s[self._J_BLOCK] = x_top0, op.v * _BLOCK_SCALE_S
        # log10 K in [log10 K_max - k_dec, log10 K_max] -> [-1, 1]
        c[self._J_K] = fm.log10(p.absorber.K_mr_max) - 0.5 * k_dec
        s[self._J_K] = 0.5 * k_dec
        c[self._J_C] = fm.log10(p.absorber.C_mr_max) - 0.5 * c_dec
        s[self._J_C] = 0.5 * c_dec
        self.v_op[i] = op.v
        self.i_op[i] = abs(op.I) if op.I != 0.0 else 1.0

    def __call__(self, batch: RigBatch, t_episode: np.ndarray) -> np.ndarray:
        """The ``(N, dim)`` float32 observations of all rows
        (:func:`drill_env.task.stepkernel.obs_row`)."""
        out = np.empty((self.n, self.dim), dtype=np.float32)
        sk.obs_rows(batch.OBS, batch.WD, batch.VD, t_episode, self.v_op, self.center,
                    self.scale, self.index, self.clip, out)
        return out


# =====================================================================================
class SmoothnessReward:
    """Minus the control-period mean of the smoothness-index integrand.

    ``r_k = -(alpha I_w + (1 - alpha) I_v) / control_dt`` with
    ``I_w = int (1 - w/w_d)^2 dt`` and ``I_v = int (1 - v/V_d)^2 dt`` over the
    control period, taken from the kernel's exact trapezoid accumulators over every
    integrator step (``dynamics.A_EW2`` and ``A_EVA2``/``A_EVB2``); ``v`` is the BHA
    velocity ``v_a`` (``velocity="bha"``, the paper's SI) or the bit velocity
    (``"bit"``).  Summed over an episode of ``N`` control steps (``T = N
    control_dt``) the return is exactly ``-N SI^2`` with ``SI`` over ``[0, T]``,
    i.e. ``SI = sqrt(-return / N)``.
    """

    def __init__(self, alpha: float = 0.5, velocity: str = "bha", control_dt: float = 0.05):
        self.alpha = check_real("alpha", alpha, 0.0, 1.0)
        if not isinstance(velocity, str) or velocity not in ("bha", "bit"):
            raise ValueError(f"reward_velocity must be 'bha' or 'bit', got {velocity!r}")
        self.velocity = velocity
        self.col_v = dyn.A_EVA2 if velocity == "bha" else dyn.A_EVB2
        self.control_dt = float(control_dt)

    def __call__(self, acc_before: np.ndarray, acc_after: np.ndarray) -> np.ndarray:
        """The rewards ``(N,)`` of the period between the accumulators ``acc_before``
        and ``acc_after`` (:func:`drill_env.task.stepkernel.reward_row`)."""
        out = np.empty(acc_before.shape[0])
        sk.reward_rows(np.ascontiguousarray(acc_before), np.ascontiguousarray(acc_after),
                       self.col_v, self.alpha, self.control_dt, out)
        return out

    def si(self, acc: np.ndarray, col_v: int | None = None) -> np.ndarray:
        """Running SI of each row since its episode start (0 at ``t = 0``)."""
        col_v = self.col_v if col_v is None else col_v
        T = acc[:, dyn.A_TIME]
        num = self.alpha * acc[:, dyn.A_EW2] + (1.0 - self.alpha) * acc[:, col_v]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(T > 0, np.sqrt(np.maximum(num, 0.0) / np.where(T > 0, T, 1.0)), 0.0)


# =====================================================================================
class Termination:
    """A real failure ends the episode (``terminated``); the time limit does not.

    * numerical divergence: the kernel status is not OK (NaN/inf, a speed beyond
      2000 rad/s or an axial velocity beyond 50 m/s, a blade sweep beyond half a
      spacing in one step, a singular implicit matrix); the reason is
      ``dynamics.STATUS_TEXT``;
    * twist-off: ``|K (th_rt - th)|``, the pipe torque at the surface (the largest
      torque in the lumped pipe), beyond ``twist_off_torque`` [N m] at a control
      instant (default :data:`TWIST_OFF_TORQUE` = 57.3 kN m, the torsional yield of
      the API 5 in 19.5 lb/ft grade E-75 pipe whose section the model's pipe has;
      the steady drilling torque is 5.4 kN m).  ``None`` or ``inf`` disables it.
    """

    def __init__(self, twist_off_torque: float | None = TWIST_OFF_TORQUE):
        if twist_off_torque is None or (isinstance(twist_off_torque, (float, np.floating))
                                        and twist_off_torque == math.inf):
            self.twist_off_torque = math.inf
        else:
            self.twist_off_torque = check_real("twist_off_torque", twist_off_torque, 0.0, 1e9,
                                               "N m (or None: off)", lo_open=True)

    def __call__(self, batch: RigBatch) -> tuple[np.ndarray, list]:
        """``(terminated (N,) bool, reasons)``: reasons[i] is None or a string."""
        term = np.empty(batch.n, dtype=np.bool_)
        sk.terminated_rows(batch.STATUS, batch.OBS, self.twist_off_torque, term)
        return term, self.reasons(batch, term)

    def reasons(self, batch: RigBatch, term: np.ndarray) -> list:
        """The reason of each row flagged in ``term`` (None for the others): the kernel
        status if it is not OK, else the twist-off torque."""
        reasons = [None] * batch.n
        if not term.any():
            return reasons
        for i in np.flatnonzero(term):
            if batch.STATUS[i] != dyn.OK:
                reasons[i] = f"divergence: {dyn.STATUS_TEXT[int(batch.STATUS[i])]}"
            else:
                reasons[i] = (f"twist-off: surface pipe torque "
                              f"{batch.OBS[i, dyn.O_STQ] / 1e3:.1f} kN m beyond "
                              f"{self.twist_off_torque / 1e3:.1f} kN m")
        return reasons


# =====================================================================================
def seeded_start(scenario: Scenario, gap_m: float = 0.0, extra_s: float = 0.0,
                 n_cells: int = DEFAULT_CELLS, state: SimState | None = None) -> SimState:
    """The steady start of ``scenario`` perturbed as the benchmark protocol's start:
    the paper's 60 s start (:func:`~drill_env.sim.simulator.steady_start`, cached) with
    the rock ``gap_m`` [m] further below the hanging bit, then advanced ``extra_s`` [s]
    under the nominal inputs at the simulator's default step settings, the clock
    reset to 0 (``gap_m = extra_s = 0``: the steady start itself).  Without a gap,
    ``state`` (if given) replaces the steady start as the state advanced."""
    if gap_m > 0.0:
        state = steady_start(dataclasses.replace(scenario, rock_gap=scenario.rock_gap + gap_m),
                             n_cells=n_cells)
    elif state is None:
        state = steady_start(scenario, n_cells=n_cells)
    if extra_s > 0.0:
        sim = Simulator(scenario, n_cells=n_cells)
        sim.reset(state)
        sim.advance(extra_s, scenario.nominal_inputs)
        state = sim.state
        state.t = 0.0
    return state


def _draw_steps(rng: np.random.Generator, steps: int) -> int:
    """A whole number of resolution steps drawn uniformly from ``[0, steps]``."""
    return int(rng.integers(0, steps + 1)) if steps > 0 else 0


def _draw_box(rnd: dict, rng: np.random.Generator) -> dict:
    """One draw of the checked box ``rnd`` from ``rng``: sorted-name order, uniform or
    log-uniform (``kind == "log"``)."""
    out = {}
    for k in sorted(rnd):
        lo, hi, kind = rnd[k]
        if kind == "log":
            out[k] = float(fm.exp(rng.uniform(fm.log(lo), fm.log(hi))))
        else:
            out[k] = float(rng.uniform(lo, hi))
    return out


@dataclass(frozen=True)
class Episode:
    """What one reset resolved to: the scenario, the start mode and the option values."""

    scenario: Scenario
    start: str
    settle_s: float
    values: dict
    sensing_seed: int | None = None  #: seed of the field preset's noise (drill_env.task.sensing)
    point: int | None = None  #: the start-library point drawn (``randomize_points``)
    start_gap_m: float = 0.0  #: extra rock gap of the hanging start [m] (:func:`seeded_start`)
    start_extra_s: float = 0.0  #: extra time under the nominal inputs [s]


class DrillCore:
    """The task over a :class:`RigBatch` of ``n`` rigs: reset rows, step all.

    Parameters are those of :class:`drill_env.envs.drill_string.DrillStringEnv` (which documents
    them); :meth:`resolve` turns reset options into an :class:`Episode`,
    :meth:`reset_rows` starts episodes, :meth:`step` advances every active row by
    one control period and returns ``(obs, reward, terminated, reasons)``,
    :meth:`info_row`/:meth:`info_arrays` the ``info`` signals.
    """

    th0, x_bit0 = row_views("start_table", "``(N,)`` bit angle at the episode start [rad]",
                            "``(N,)`` bit position at the episode start [m]")

    def __init__(self, n: int, action_set: str = "full", obs: str = "full",
                 control_dt: float = 0.05, alpha: float = 0.5, reward_velocity: str = "bha",
                 defaults: dict | None = None, randomize: dict | None = None,
                 start: str = "steady", settle_s: float = 5.0,
                 params: RigParams | None = None, actuator_tau=None, actuator_rate=None,
                 twist_off_torque: float | None = TWIST_OFF_TORQUE, charge_remaining: float = 1.0,
                 obs_clip: float = 10.0, dt: float = DEFAULT_DT, tol: float = DEFAULT_TOL,
                 n_cells: int = DEFAULT_CELLS, history: int = 0, horizon: int = 1200,
                 action_zero: str = "absolute", sensing=None, randomize_points=None,
                 start_gap_mm_max: float = 0.0, start_extra_s_max: float = 0.0):
        self.n = check_int("num_envs", n, 1, MAX_ENVS)
        self.control_dt = check_real("control_dt", control_dt, *CONTROL_DT_RANGE, "s")
        if params is not None and not isinstance(params, RigParams):
            raise OptionError(f"params must be a RigParams, got {type(params).__name__}")
        self.params = params or RigParams()
        self.batch = RigBatch(self.n, n_cells=n_cells, dt=dt, tol=tol)
        # the information structure (drill_env.task.sensing): the observer's set, the field
        # preset's actuator defaults (explicit actuator_tau/actuator_rate win)
        sname, sspec, obs = resolve_sensing(sensing, obs)
        if sspec is not None:
            self.params = sspec.limit_params(self.params)
            actuator_tau = sspec.actuator_tau if actuator_tau is None else actuator_tau
            actuator_rate = sspec.actuator_rate if actuator_rate is None else actuator_rate
        self.actions = ActionMap(self.n, action_set, self.control_dt, actuator_tau,
                                 actuator_rate, action_zero)
        self.observer = Observer(self.n, obs, obs_clip)
        self.sensing = SensingLayer(self.n, sname, sspec, self.observer, self.control_dt,
                                    self.batch)
        self.sensing_preset = sname
        self.reward_fn = SmoothnessReward(alpha, reward_velocity, self.control_dt)
        self.termination = Termination(twist_off_torque)
        self.charge_remaining = check_real("charge_remaining", charge_remaining, 0.0, 1e6,
                                           "per step")
        base = {"wd_rpm": 120.0, "vd_mm_s": 7.0, "kmr_pct": 100.0, "cmr_pct": 100.0}
        for k, v in (defaults or {}).items():
            if v is not None:
                base[k] = v
        self.defaults = self._check_values(base, "argument")
        self.default_randomize = self._check_randomize({} if randomize is None else randomize)
        self.randomize_points = (None if randomize_points is None else
                                 check_int("randomize_points", randomize_points, 1, MAX_POINTS))
        self.default_start = self._check_start(start)
        #: the seeded start's draws: whole resolution steps in [0, steps] per option
        self.start_steps = {k: self._start_steps(k + "_max", v) for k, v in
                            (("start_gap_mm", start_gap_mm_max),
                             ("start_extra_s", start_extra_s_max))}
        self.default_settle = check_option("settle_s", settle_s)
        # per-row episode bookkeeping
        self.episodes: list[Episode | None] = [None] * self.n
        self.steps = np.zeros(self.n, dtype=np.int64)
        # steps charged on termination count up to this
        self.horizon = check_int("episode horizon (episode_s / control_dt)", horizon, 1,
                                 MAX_HORIZON, "steps")
        self.done = np.zeros(self.n, dtype=bool)
        self.start_table = np.zeros((2, self.n))  # th0, x_bit0
        self.history = check_int("history (history_s / control_dt)", history, 0, 1_000_000,
                                 "steps")
        if self.history > 0:
            self.hist = np.full((self.n, self.history, 7), np.nan)
            self.hist_pos = np.zeros(self.n, dtype=np.int64)
        self._info_flat = np.zeros((self.n, len(INFO_FLAT_KEYS)))  # the last step's info
        self._args = None  # step_rows' arguments (made at the first step)

    # -- spaces ---------------------------------------------------------------------
    @property
    def obs_names(self) -> tuple:
        return self.sensing.names

    @property
    def obs_low(self) -> np.ndarray:
        return self.sensing.low

    @property
    def obs_high(self) -> np.ndarray:
        return self.sensing.high

    signal_names = dyn.OBS_NAMES  #: the physical signals in ``info`` (SI)

    @property
    def downhole_mask(self) -> np.ndarray:
        return self.sensing.downhole_mask.copy()

    @property
    def obs_groups(self) -> tuple:
        return self.sensing.groups

    def local_obs(self) -> np.ndarray:
        """The downhole-local observations ``(N, len(drill_env.task.sensing.LOCAL_SPEC))``
        float32 (what a tool at the absorber measures now, no telemetry)."""
        return self.sensing.local_obs()

    # -- options --------------------------------------------------------------------
    def _check_values(self, values: dict, what: str) -> dict:
        out = {}
        for k, v in values.items():
            if k not in SCENARIO_OPTIONS:
                raise OptionError(f"unknown scenario {what} {k!r}; known: "
                                 f"{sorted(SCENARIO_OPTIONS)}")
            out[k] = check_option(k, v, self.params)
        return out

    def _check_randomize(self, rnd) -> dict:
        if not isinstance(rnd, dict):
            raise ValueError(f"randomize must be a dict {{name: (lo, hi)}}, got {rnd!r}")
        out = {}
        for k, rng in rnd.items():
            if k not in SCENARIO_OPTIONS:
                raise ValueError(f"cannot randomize {k!r}; known: {sorted(SCENARIO_OPTIONS)}")
            try:
                spec = tuple(rng)
            except TypeError:
                raise ValueError(f"randomize[{k!r}] must be (lo, hi) or (lo, hi, 'log'), "
                                 f"got {rng!r}") from None
            if len(spec) not in (2, 3) or (len(spec) == 3 and (not isinstance(spec[2], str)
                                                             or spec[2] not in ("log", "lin"))):
                raise ValueError(f"randomize[{k!r}] must be (lo, hi) or (lo, hi, 'log'), "
                                 f"got {rng!r}")
            try:
                lo = check_option(k, spec[0], self.params)
                hi = check_option(k, spec[1], self.params)
            except OptionError as exc:
                raise OptionError(f"randomize[{k!r}]: {exc}") from None
            if lo > hi:
                raise ValueError(f"randomize[{k!r}]: lo {lo} > hi {hi}")
            out[k] = (lo, hi, spec[2] if len(spec) == 3 else "lin")
        return out

    @staticmethod
    def _check_start(start) -> str:
        if not isinstance(start, str) or start not in START_MODES:
            raise ValueError(f"start must be one of {START_MODES}, got {start!r}")
        return start

    @staticmethod
    def _start_steps(name: str, value) -> int:
        """A seeded-start option value (``name``, or its ``_max`` argument) checked
        against :data:`START_OPTIONS`, in whole resolution steps."""
        hi, unit, res = START_OPTIONS[name.removesuffix("_max")]
        return int(round(check_real(name, value, 0.0, hi, unit) / res))

    def _draw_start(self, options: dict, start: str, point, rng) -> tuple[float, float]:
        """The seeded start's ``(gap [m], extra [s])`` of a reset: drawn from ``rng``
        (the gap from start-library point ``point``'s own stream when there is one),
        then pinned by explicit options; the gap applies to the steady start only."""
        gap_um = (_draw_steps(rng, self.start_steps["start_gap_mm"]) if point is None
                  else self._point_gap_um(point))
        extra_ms = _draw_steps(rng, self.start_steps["start_extra_s"])
        if "start_gap_mm" in options:
            gap_um = self._start_steps("start_gap_mm", options["start_gap_mm"])
            if gap_um > 0 and start != "steady":
                raise OptionError("start_gap_mm needs start='steady' (the equilibrium start "
                                  "does not hang the bit)")
        if "start_extra_s" in options:
            extra_ms = self._start_steps("start_extra_s", options["start_extra_s"])
        return (gap_um * 1e-6 if start == "steady" else 0.0), extra_ms / 1000.0

    def resolve(self, options: dict | None, rng: np.random.Generator) -> Episode:
        """Validate ``options`` and draw the randomised values from ``rng``.

        Explicit values in ``options`` win over ``randomize`` ranges (from the
        options or the constructor); ranges are drawn in sorted-name order,
        uniformly (or log-uniformly for ``(lo, hi, "log")``).  With
        ``randomize_points`` = M, ``rng`` draws instead one of M fixed points of the
        box (:meth:`point_values`), whose steady starts therefore repeat and come
        from the cache (the start library).
        """
        options = check_reset_options(options, RESET_OPTIONS)
        explicit = self._check_values({k: v for k, v in options.items()
                                       if k in SCENARIO_OPTIONS}, "option")
        rnd = (self._check_randomize(options["randomize"]) if "randomize" in options
               else self.default_randomize)
        start = self._check_start(options.get("start", self.default_start))
        settle = check_option("settle_s", options.get("settle_s", self.default_settle))
        point = None
        if self._library(rnd):
            point = int(rng.integers(self.randomize_points))
            drawn = self.point_values(point, rnd)
        else:
            drawn = _draw_box(rnd, rng)
        values = dict(self.defaults, **drawn)
        values.update(explicit)
        sensing_seed = self.sensing.draw_seed(rng)
        gap, extra = self._draw_start(options, start, point, rng)
        return Episode(self._scenario(values), start, settle, values, sensing_seed, point,
                       gap, extra)

    def _point_gap_um(self, j: int) -> int:
        """The seeded rock gap [um] of start-library point ``j``: drawn from
        ``default_rng([POINTS_SEED, j, 1])`` (a stream of its own, so the point's box
        values keep their draws)."""
        return _draw_steps(np.random.default_rng([POINTS_SEED, int(j), 1]),
                           self.start_steps["start_gap_mm"])

    def _library(self, rnd: dict) -> bool:
        """Whether resets draw start-library points: ``randomize_points`` set and a box
        or a seeded rock gap to draw."""
        return self.randomize_points is not None and bool(
            rnd or self.start_steps["start_gap_mm"])

    @staticmethod
    def point_values(j: int, rnd: dict) -> dict:
        """The randomised values of start-library point ``j`` of the checked box
        ``rnd``: the draw of :meth:`resolve` from ``default_rng([POINTS_SEED, j])``."""
        return _draw_box(rnd, np.random.default_rng([POINTS_SEED, int(j)]))

    def library_scenarios(self, randomize: dict | None = None) -> list[Scenario]:
        """The scenarios of the ``randomize_points`` start-library points of the box
        (default: the constructor's ``randomize``), in point order; ``[]`` without a
        library or a box.  Their steady starts are what a prefill computes
        (:func:`drill_env.sim.simulator.prefill_steady_starts`)."""
        rnd = (self.default_randomize if randomize is None
               else self._check_randomize(randomize))
        if not self._library(rnd):
            return []
        out = []
        for j in range(self.randomize_points):
            sc = self._scenario(dict(self.defaults, **self.point_values(j, rnd)))
            if self.default_start == "steady" and self.start_steps["start_gap_mm"]:
                # the point's seeded rock gap: the steady start a reset loads
                sc = dataclasses.replace(sc, rock_gap=sc.rock_gap + 1e-6 * self._point_gap_um(j))
            out.append(sc)
        return out

    def _scenario(self, values: dict) -> Scenario:
        return Scenario(**scenario_fields(values, self.params))

    # -- episodes -------------------------------------------------------------------
    def reset_rows(self, rows, episodes: list[Episode]) -> None:
        """Start an episode in each row of ``rows`` (indices) with ``episodes``.

        ``start="steady"``: the cached state after the paper's 60 s start
        (:func:`~drill_env.sim.simulator.steady_start`), computed at the simulator's
        default step settings (converged on the validation set, see
        ``scripts/convergence.py``) whatever the env's own ``dt``/``tol``, so a
        start's error does not depend on them, perturbed by the episode's seeded
        start (:func:`seeded_start`); ``"equilibrium"``: the analytic
        steady-drilling state, settled ``settle_s`` plus the seeded extra time [s]
        under the nominal inputs (all such rows in one kernel call).  Then the clock
        is set to 0.
        """
        b = self.batch
        settle = np.zeros(self.n)
        for i, ep in zip(rows, episodes):
            sc = ep.scenario
            if ep.start == "steady":
                state = seeded_start(sc, ep.start_gap_m, ep.start_extra_s, b.n_cells)
            else:
                state = equilibrium_state(sc, b.n_cells)
                settle[i] = ep.settle_s + ep.start_extra_s
            b.load(i, state, sc)
            self.episodes[i] = ep
        if np.any(settle > 0):
            b.settle(settle)
            bad = [i for i in rows if b.STATUS[i] != dyn.OK]
            if bad:
                i = bad[0]
                raise RuntimeError(f"the equilibrium start diverged while settling "
                                   f"({dyn.STATUS_TEXT[int(b.STATUS[i])]}) at "
                                   f"{self.episodes[i].values}")
        for i in rows:
            if settle[i] > 0:
                b.rebase(i, 0.0)
            sc = self.episodes[i].scenario
            op = operating_point(sc)
            self.actions.reset_row(i, sc)
            self.observer.reset_row(i, sc, op, b.Y[i, dyn.X_TOP], self.actions.k_dec[i],
                                    self.actions.c_dec[i])
            self.steps[i] = 0
            self.done[i] = False
            self.th0[i] = b.Y[i, dyn.TH]
            self.x_bit0[i] = b.Y[i, dyn.X_BIT]
            if self.history > 0:
                self.hist[i] = np.nan
                self.hist_pos[i] = 0
                self._record(np.array([i]))
        sn = self.sensing
        sn.reset_rows(rows, [self.episodes[i].sensing_seed for i in rows],
                      self.observer(b, b.T) if sn.field else None, b)

    def observe(self) -> np.ndarray:
        if self.sensing.field:
            return self.sensing.last.copy()
        return self.observer(self.batch, self.batch.T)

    def exact_observation(self) -> np.ndarray:
        """Every row's ``sensing="full"`` observation now, exact, whatever this core's
        sensing: ``(N, len(OBS_SPEC))`` float32, the entries of :data:`OBS_SPEC`
        normalised and clipped as the :class:`Observer` does.  Privileged information:
        for a training critic (:mod:`agents.rl.asymmetric`), never for a controller."""
        o, b = self.observer, self.batch
        out = np.empty((self.n, len(OBS_SPEC)), dtype=np.float32)
        sk.obs_rows(b.OBS, b.WD, b.VD, b.T, o.v_op, o.center, o.scale, _FULL_INDEX, o.clip,
                    out)
        return out

    def _step_args(self) -> tuple:
        """The arrays and numbers :func:`drill_env.task.stepkernel.step_rows` takes after
        ``actions, active`` and before its outputs (made once: the parts' arrays are
        updated in place, their settings fixed at construction)."""
        b, ob, sn = self.batch, self.observer, self.sensing
        return (*self.actions.packed_args(), b.Y, b.PROF, b.META, b.TV, b.dt, b.tol, b.HST,
                b.DRIVE, b.P, b.ACC, b.STATUS, b.OBS, self.control_dt, self.reward_fn.col_v,
                self.reward_fn.alpha, self.termination.twist_off_torque, self.steps,
                self.done, self.horizon, self.charge_remaining, ob.v_op, ob.norm, ob.index,
                ob.clip, self.start_table, sn.va, sn.k)

    def step(self, actions: np.ndarray, active=None):
        """One control period for every row (or the rows of bool mask ``active``).

        Returns ``(obs (N, dim) float32, reward (N,), terminated (N,), reasons)``;
        rows not active keep their state, reward 0 and ``terminated`` False.  One
        compiled call (:func:`drill_env.task.stepkernel.step_rows`) does the action map,
        inputs, integrator, reward, termination, the episode's bookkeeping, the
        observation and the numbers of every row's ``info`` (:meth:`step_info`).
        """
        b = self.batch
        n = self.n
        mask = b._all if active is None else np.asarray(active, dtype=np.bool_)
        reward = np.empty(n)
        term = np.empty(n, dtype=np.bool_)
        obs = np.empty((n, self.observer.dim), dtype=np.float32)
        if self._args is None:
            self._args = self._step_args()
        n_term = run_rows(sk.step_rows, sk.step_rows_parallel, n, b.threads,
                          np.ascontiguousarray(actions, dtype=np.float64), mask, *self._args,
                          reward, term, obs, self._info_flat)
        reasons = self.termination.reasons(b, term) if n_term else [None] * n
        if self.history > 0:
            self._record(np.flatnonzero(active) if active is not None else np.arange(n))
        sn = self.sensing
        if sn.field:
            sn.step(obs, b, active)
            return sn.last.copy(), reward, term, reasons
        return obs, reward, term, reasons

    # -- info -----------------------------------------------------------------------
    def info_table(self) -> np.ndarray:
        """The scalar ``info`` signals of every row, ``(N, len(INFO_KEYS))`` float64
        (booleans as 0/1); see :data:`INFO_KEYS` and the DrillStringEnv docs."""
        b = self.batch
        out = np.empty((self.n, len(INFO_KEYS)))
        sk.info_rows(b.ACC, b.OBS, b.Y, b.T, b.WD, self.th0, self.x_bit0,
                     self.reward_fn.alpha, out)
        return out

    def _info_dict(self, i: int, values: list) -> dict:
        """Row ``i``'s flat ``info`` from its numbers ``values`` (:data:`INFO_FLAT_KEYS`)."""
        info = dict(zip(INFO_FLAT_KEYS, values))
        for k in INFO_BOOL_KEYS:
            info[k] = info[k] > 0.5
        if self.sensing.field:
            info.update((k, float(v[0])) for k, v in self.sensing.field_info([i]).items())
        return info

    def info_row(self, i: int, table: np.ndarray | None = None) -> dict:
        """Row ``i``'s flat ``info`` dict with Python scalars (the scalar env's info):
        :data:`INFO_KEYS`, every physical signal of :data:`drill_env.sim.dynamics.OBS_NAMES`
        (``t``, ``wob``, ``tob``, ``doc`` are the same values in both) and
        ``input_<name>`` for the inputs held over the last period (``table``: the rows'
        :meth:`info_table`, else computed now)."""
        b = self.batch
        if table is None:
            flat = np.empty(len(INFO_FLAT_KEYS))
            sk.info_flat_row(i, b.ACC, b.OBS, b.Y, b.T, b.WD, self.th0, self.x_bit0,
                             self.reward_fn.alpha, self.actions.U_held, flat)
            values = flat.tolist()
        else:
            values = table[i].tolist() + b.OBS[i].tolist() + self.actions.U_held[i].tolist()
        return self._info_dict(i, values)

    def step_info(self, i: int) -> dict:
        """Row ``i``'s :meth:`info_row` as the last :meth:`step` left it, from the numbers
        that step computed (the environments' ``info`` right after a step)."""
        return self._info_dict(i, self._info_flat[i].tolist())

    def info_arrays(self, table: np.ndarray | None = None) -> dict:
        """The flat ``info`` of all rows as ``(N,)`` arrays (no masks), the same
        values as :meth:`info_row`."""
        table = self.info_table() if table is None else table
        info = {k: table[:, j] for j, k in enumerate(INFO_KEYS)}
        for k in INFO_BOOL_KEYS:
            info[k] = info[k] > 0.5
        O = self.batch.OBS.copy()
        info.update((name, O[:, k]) for k, name in enumerate(dyn.OBS_NAMES))
        U = self.actions.U_held.copy()
        info.update((name, U[:, c]) for c, name in enumerate(INPUT_INFO_KEYS))
        info.update(self.sensing.field_info())
        return info

    # -- actions --------------------------------------------------------------------
    def action_to_physical(self, action) -> dict:
        """The physical inputs an action would command now in row 0 (no lag)."""
        am = self.actions
        a = am.check(action, (am.dim,))[None, :]
        z = am.z_held.copy()
        z[0, am.channels] = am.command(a)[0]
        return dict(zip(INPUT_NAMES, am._from_z(z)[0].tolist()))

    # -- rendering ------------------------------------------------------------------
    def setpoints(self, i: int) -> tuple[float, float]:
        """Row ``i``'s set-points ``(w_d, V_d)`` [rad/s, m/s]."""
        return float(self.batch.WD[i]), float(self.batch.VD[i])

    def title(self, i: int, label: str = "") -> str:
        """A frame title with row ``i``'s *commanded* inputs: set-points, the held
        ``V_CD``, ``V_c`` [V] and ``K_mr``, ``C_mr`` in % of their maxima (the
        ``input_*`` entries of ``info``), and ``t``; ``label`` (e.g. ``"env 3"``)
        first.  Before the first reset only ``label`` and ``t``."""
        from ..envs.render import fmt_number as f

        b, am = self.batch, self.actions
        parts = [label] if label else []
        if self.episodes[i] is not None:
            U = am.U_held[i]
            parts.append(f"{f(float(b.WD[i]) / RPM)} rpm, {f(float(b.VD[i]) * 1e3)} mm/s")
            parts.append(f"V_CD {f(U[0])} V, V_c {f(U[1])} V, "
                         f"K_mr {f(100.0 * U[2] / am.k_max[i])} %, "
                         f"C_mr {f(100.0 * U[3] / am.c_max[i])} %")
        parts.append(f"t = {float(b.T[i]):.2f} s")
        return "  |  ".join(parts)

    # -- render history ---------------------------------------------------------------
    _HIST_COLS = (dyn.O_T, dyn.O_W, dyn.O_WRT, dyn.O_VBIT, dyn.O_VA, dyn.O_WOB, dyn.O_TOB)

    def _record(self, rows) -> None:
        if len(rows) == 0:
            return
        k = self.hist_pos[rows] % self.history
        self.hist[rows, k] = self.batch.OBS[np.ix_(rows, self._HIST_COLS)]
        self.hist_pos[rows] += 1

    def history_of(self, i: int) -> np.ndarray:
        """Row ``i``'s recorded history ``(m, 7)``: t, w, w_rt, v_bit, v_a, WOB, TOB,
        oldest first."""
        n = int(min(self.hist_pos[i], self.history))
        start = int(self.hist_pos[i]) - n
        idx = np.arange(start, start + n) % self.history
        return self.hist[i, idx]
