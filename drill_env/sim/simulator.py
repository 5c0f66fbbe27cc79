"""The simulator API: scenarios, saved states, advancing under inputs, recording.

Examples
--------
>>> from drill_env.sim.simulator import Inputs, Scenario, Simulator
>>> sc = Scenario.paper(wd_rpm=120, vd_mm_s=7, kmr_pct=100, cmr_pct=100)
>>> sim = Simulator(sc)
>>> sim.reset_hanging()
>>> rec = sim.run(5.0, sample_dt=0.01)       # the paper's start: lower the string
>>> float(rec.t[-1])
5.0
>>> state = sim.state                         # continuous state + profile, restorable
>>> rec2 = sim.advance(1.0, Inputs(sc.v_cd, sc.v_c, sc.k_mr, sc.c_mr), sample_dt=0.1)
>>> sim.reset(state)                          # back to t = 5 s exactly
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import dynamics as dyn
from . import multirate as mr
from .._support import fixedmath as fm
from . import metrics
from .options import (RPM, OptionError, bounds_table, check_int, check_option,
                      check_real, check_scenario, scenario_fields)
from .params import RigParams
from .bottomhole import DEFAULT_CELLS, new_profile

DEFAULT_DT = 2e-3  #: default largest integrator step [s] (the step adapts below it)
DEFAULT_TOL = dyn.DEFAULT_TOL  #: default local error tolerance (see drill_env.sim.dynamics)
PAUSE_S = 1.0  #: simulated seconds between the kernel's returns to Python in advance()
CACHE_VERSION = "1"


def physics_hash() -> str:
    """Hash of the physics sources, so cached steady starts die with a code change."""
    h = hashlib.sha1(CACHE_VERSION.encode())
    here = Path(__file__).resolve().parent
    for name in ("params.py", "bitrock.py", "bottomhole.py", "dynamics.py", "simulator.py"):
        try:
            h.update((here / name).read_bytes())
        except OSError:
            pass
    return h.hexdigest()[:10]


class SimulationDiverged(FloatingPointError):
    """The integration left the physical domain (NaN/inf, runaway speed...)."""

    def __init__(self, reason: str, t: float, state: "SimState"):
        super().__init__(f"simulation diverged at t = {t:.6g} s: {reason}")
        self.reason = reason
        self.t = t
        self.state = state


#: Bounds of the simulator's arguments (checked up front, so no call runs unbounded work;
#: tabled in :class:`Simulator`); the scenario's are in :data:`drill_env.sim.options.OPTIONS`.
DT_MAX = 0.01
TOL_RANGE = (1e-12, 0.1)
N_CELLS_RANGE = (16, 100_000)
DURATION_MAX_S = 86_400.0
SAMPLE_DT_MIN = 1e-5
MAX_SAMPLES = 2_000_000  #: recorded rows of one advance() (~0.6 GB)


def check_dt(dt) -> float:
    """The largest integrator step [s], in (0, :data:`DT_MAX`]."""
    return check_real("dt", dt, 0.0, DT_MAX, "s", lo_open=True)


def check_tol(tol) -> float:
    """The local error tolerance, in :data:`TOL_RANGE`."""
    return check_real("tol", tol, *TOL_RANGE)


#: integration methods: the single-rate ROS34PW2 (the default and the reference) and the
#: multirate scheme of :mod:`drill_env.sim.multirate`
METHODS = ("ros34pw2", "multirate")


def check_method(method) -> str:
    """The integration method, one of :data:`METHODS`."""
    if not isinstance(method, str) or method not in METHODS:
        raise OptionError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    return method


def check_cells(n_cells) -> int:
    """Profile cells over one blade spacing, in :data:`N_CELLS_RANGE`."""
    return check_int("n_cells", n_cells, *N_CELLS_RANGE)


def check_sampling(duration, sample_dt, limit: float = DURATION_MAX_S,
                   name: str = "duration") -> tuple[float, float]:
    """``(duration, sample_dt)`` checked: ``0 <= duration <= limit``, ``sample_dt`` (None:
    0, no samples) in [:data:`SAMPLE_DT_MIN`, max(duration, 1)] and at most
    :data:`MAX_SAMPLES` samples."""
    duration = check_real(name, duration, 0.0, limit, "s")
    if sample_dt is None:
        return duration, 0.0
    sdt = check_real("sample_dt", sample_dt, SAMPLE_DT_MIN, max(duration, 1.0), "s")
    if duration / sdt > MAX_SAMPLES:
        raise OptionError(f"sample_dt must leave at most {MAX_SAMPLES} samples in the "
                          f"{duration:g} s {name}: in [{duration / MAX_SAMPLES:g}, "
                          f"{max(duration, 1.0):g}] s, got {sample_dt!r}")
    return duration, sdt


@dataclass(frozen=True)
class Inputs:
    """Actuator inputs held over an interval: voltages [V], absorber K [N/m], C [N s/m]."""

    v_cd: float
    v_c: float
    k_mr: float
    c_mr: float

    def __post_init__(self):
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, check_real(f"Inputs.{f.name}", getattr(self, f.name)))
        if self.k_mr < 0 or self.c_mr < 0:
            raise ValueError(f"absorber coefficients must be >= 0, got K_mr={self.k_mr}, "
                             f"C_mr={self.c_mr}")

    def as_array(self) -> np.ndarray:
        return np.array([self.v_cd, self.v_c, self.k_mr, self.c_mr])


@dataclass(frozen=True)
class Scenario:
    """An operating point: table speed ``wd`` [rad/s], top feed ``vd`` [m/s], the
    absorber setting as fractions of its 100 % values, and the rig parameters.

    Ranges (checked at construction by :func:`drill_env.sim.options.check_scenario`
    against :data:`drill_env.sim.options.OPTIONS`, in SI; the values are real numbers,
    not bools or strings): the paper-unit options below, ``k_frac``, ``c_frac`` from
    ``Absorber.K_frac_min``, ``C_frac_min`` to 1::

        {bounds}
    """

    wd: float = 120 * RPM
    vd: float = 7e-3
    k_frac: float = 1.0
    c_frac: float = 1.0
    params: RigParams = field(default_factory=RigParams)
    rock_gap: float = 0.0  #: initial distance bit-to-rock when hanging [m]

    __post_init__ = check_scenario

    @classmethod
    def paper(cls, wd_rpm: float = 120.0, vd_mm_s: float = 7.0, kmr_pct: float = 100.0,
              cmr_pct: float = 100.0, params: RigParams | None = None, **param_changes):
        """The paper's units: rpm, mm/s, percent; extra keywords change rig parameters.
        Ranges in the class docstring (``kmr_pct``, ``cmr_pct`` within the device range
        of ``params.absorber``)."""
        if params is not None and not isinstance(params, RigParams):
            raise OptionError(f"params must be a RigParams, got {type(params).__name__}")
        p = params or RigParams()
        if param_changes:
            p = p.replace(**param_changes)
        return cls(**scenario_fields({"wd_rpm": wd_rpm, "vd_mm_s": vd_mm_s, "kmr_pct": kmr_pct,
                                      "cmr_pct": cmr_pct}, p))

    def replace(self, **changes) -> "Scenario":
        return dataclasses.replace(self, **changes)

    @property
    def v_cd(self) -> float:
        """Nominal rotary-table voltage [V]."""
        return self.params.v_cd_for(self.wd)

    @property
    def v_c(self) -> float:
        """Nominal drawworks voltage [V]."""
        return self.params.v_c_for(self.vd)

    @property
    def k_mr(self) -> float:
        return self.params.k_mr(self.k_frac)

    @property
    def c_mr(self) -> float:
        return self.params.c_mr(self.c_frac)

    @property
    def nominal_inputs(self) -> Inputs:
        return Inputs(self.v_cd, self.v_c, self.k_mr, self.c_mr)

    def key(self) -> str:
        """A stable hash of everything that determines the physics."""
        h = hashlib.sha1()
        h.update(self.params.to_array().tobytes())
        h.update(np.array([self.wd, self.vd, self.k_frac, self.c_frac, self.rock_gap]).tobytes())
        return h.hexdigest()[:16]


if Scenario.__doc__:  # the bounds generated from the option table (None under python -OO)
    Scenario.__doc__ = Scenario.__doc__.replace("{bounds}", bounds_table(
        ("wd_rpm", "vd_mm_s", "kmr_pct", "cmr_pct", "rock_gap")).replace("\n", "\n        "))


@dataclass
class SimState:
    """A restorable simulator state: time, continuous state, profile, drive."""

    t: float
    y: np.ndarray
    profile: np.ndarray
    meta: np.ndarray
    drive: np.ndarray

    def copy(self) -> "SimState":
        return SimState(self.t, self.y.copy(), self.profile.copy(), self.meta.copy(),
                        self.drive.copy())

    def to_npz(self, path) -> None:
        np.savez(path, t=self.t, y=self.y, profile=self.profile, meta=self.meta,
                 drive=self.drive)

    @classmethod
    def from_npz(cls, path) -> "SimState":
        with np.load(path) as z:
            return cls(float(z["t"]), z["y"].copy(), z["profile"].copy(), z["meta"].copy(),
                       z["drive"].copy())


class Recording:
    """Observables sampled during a run; each name of ``OBS_NAMES`` is an array
    attribute (``rec.t, rec.w, rec.wob ...``), plus ``rec.acc``: exact integrals
    over every integrator step (see ``drill_env.sim.dynamics.ACC_NAMES``).

    A recording of :meth:`Simulator.advance` also holds ``rec.steps`` (one row per
    sample, columns ``ACC_NAMES``): the step integrals from ``rec.t_start`` to each
    sample and the step extremes since the previous sample, from which
    :func:`summarize` takes its window metrics."""

    names = dyn.OBS_NAMES

    def __init__(self, data: np.ndarray, acc: dict | None = None,
                 steps: np.ndarray | None = None, t_start: float | None = None):
        self.data = np.asarray(data, dtype=np.float64).reshape(-1, dyn.NOBS)
        self.acc = dict(acc or {})
        self.steps = None
        if steps is not None:
            self.steps = np.asarray(steps, dtype=np.float64).reshape(-1, dyn.NACC)
            if self.steps.shape[0] != self.data.shape[0]:
                raise ValueError("steps must have one row per sample")
        self.t_start = t_start

    def __getattr__(self, name):
        try:
            i = dyn.OBS_NAMES.index(name)
        except ValueError:
            raise AttributeError(name) from None
        return self.data[:, i]

    def __len__(self):
        return self.data.shape[0]

    @property
    def off_bottom(self) -> np.ndarray:
        return self.data[:, dyn.O_PHASE] == 0

    def window(self, t0=None, t1=None) -> "Recording":
        mask = metrics.window_mask(self.t, t0, t1)
        return Recording(self.data[mask])

    def as_dict(self) -> dict:
        return {n: self.data[:, i] for i, n in enumerate(dyn.OBS_NAMES)}

    @classmethod
    def concat(cls, recs) -> "Recording":
        """One recording of consecutive ones (their step integrals chained)."""
        recs = list(recs)
        acc = {}
        steps = []
        chained = all(r.steps is not None for r in recs) and bool(recs)
        for r in recs:
            if chained:
                s = r.steps.copy()
                s[:, :dyn.A_WMAX] += [acc.get(k, 0.0) for k in dyn.ACC_NAMES[:dyn.A_WMAX]]
                steps.append(s)
            for k, v in r.acc.items():
                if k == "w_min":
                    acc[k] = min(acc.get(k, math.inf), v)
                elif k.endswith("_max"):
                    acc[k] = max(acc.get(k, -math.inf), v)
                else:
                    acc[k] = acc.get(k, 0.0) + v
        data = np.concatenate([r.data for r in recs]) if recs else np.empty((0, dyn.NOBS))
        return cls(data, acc, np.concatenate(steps) if chained else None,
                   recs[0].t_start if recs else None)


def hanging_state(sc: Scenario) -> tuple[np.ndarray, float]:
    """The static hanging equilibrium with the bit spinning off bottom.

    The drum is at rest (``th_dw = 0``) with the motor carrying the static line
    torque (``I_0 = -F_hook R_dw / (N K_m n_dw)``, holding voltage
    ``V_hold = R_m I_0``), so the regularised brake is unloaded and the state is an
    exact fixed point.  The table and bit turn at the speed the nominal voltage
    gives against the fluid damping (``w = V_CD / (K_mo n_o + R_mo (C_v + C_rt) /
    (K_mo n_o))``), the pipe twisted by ``C_v w / K``.  With the bit rigid on the
    BHA (``Absorber.rigid``) ``x_bit = x_a``.  Returns ``(y, V_hold)``.
    """
    p = sc.params
    y = np.zeros(dyn.NX)
    W_tot = p.total_weight
    x_top = W_tot / p.k_line()
    x_a = x_top + (p.m_a + p.m_bit) * p.g / p.k_ds
    x_bit = x_a if p.absorber.rigid else x_a + p.m_bit * p.g / sc.k_mr
    RN = p.R_dw / p.N_lines
    I0 = -W_tot * RN / (p.K_m * p.n_dw)
    kmo = p.K_mo * p.n_o
    w = sc.v_cd / (kmo + p.R_mo * (p.C_v + p.C_rt) / kmo)
    y[dyn.I_DW] = I0
    y[dyn.X_TOP], y[dyn.X_A], y[dyn.X_BIT] = x_top, x_a, x_bit
    y[dyn.W] = y[dyn.W_RT] = w
    y[dyn.TH_RT] = p.C_v * w / p.K
    y[dyn.I_RT] = (p.C_v + p.C_rt) * w / kmo
    return y, p.R_m * I0


def check_rigid_state(y: np.ndarray, params: RigParams) -> None:
    """With the bit rigid on the BHA (``Absorber.rigid``) the state must move bit
    and BHA together: raise ``ValueError`` unless ``v_bit = v_a`` (to 1e-9 m/s;
    rounding leaves ~1e-16).  A state of the absorber model does not qualify (the
    rigid kernel would keep its relative velocity forever)."""
    if params.absorber.rigid and not abs(y[dyn.V_BIT] - y[dyn.V_A]) <= 1e-9:
        raise ValueError(f"the bit is rigid on the BHA (Absorber.rigid) but the state has "
                         f"v_bit - v_a = {y[dyn.V_BIT] - y[dyn.V_A]:.3g} m/s; start from "
                         f"hanging_state/equilibrium_state/steady_start of this scenario")


@dataclass(frozen=True)
class OperatingPoint:
    """The analytic steady-drilling solution (phase II) of a scenario.

    All masses move down at the feed ``v`` [m/s] the drawworks gives at its
    nominal voltage (slightly above ``vd``: the motor current that balances the
    brake drops ``R_m I`` across the armature), the bit turns at ``w`` [rad/s],
    the depth of cut is ``d = 2 pi v / w`` [m]; forces follow the bit-rock law.
    """

    w: float  #: bit and table speed [rad/s]
    v: float  #: axial speed of every mass [m/s]
    doc: float  #: depth of cut per revolution [m]
    wob: float  #: weight on bit [N]
    tob: float  #: torque on bit [N m]
    hook_load: float  #: [N]
    surface_torque: float  #: pipe torque at the table K (th_rt - th) [N m]
    I: float  #: drawworks current [A]
    I_m: float  #: table motor current [A]
    phase: int  #: 1 or 2


def operating_point(sc: Scenario) -> OperatingPoint:
    """Solve the steady drilling equilibrium of ``sc`` (fixed-point iteration)."""
    from .bitrock import bit_forces_py

    p = sc.params
    pa = p.to_array()
    RN = p.R_dw / p.N_lines
    Kn = p.K_m * p.n_dw
    kmo = p.K_mo * p.n_o
    v, w = sc.vd, sc.wd
    for _ in range(100):
        d = 2.0 * math.pi * v / w
        bf = bit_forces_py(d, v, w, pa)
        hook = p.total_weight - bf["wob"]
        w_dw = v / RN
        I = (p.T_fr * fm.tanh(w_dw / p.w_brake) - hook * RN) / Kn
        v_new = (sc.v_c - p.R_m * I) / Kn * RN
        I_m = ((p.C_v + p.C_rt) * w + bf["tob"]) / kmo
        w_new = (sc.v_cd - p.R_mo * I_m) / kmo
        if abs(v_new - v) < 1e-15 and abs(w_new - w) < 1e-13:
            break
        v, w = v_new, w_new
    d = 2.0 * math.pi * v / w
    bf = bit_forces_py(d, v, w, pa)
    return OperatingPoint(w=w, v=v, doc=d, wob=bf["wob"], tob=bf["tob"],
                          hook_load=p.total_weight - bf["wob"],
                          surface_torque=p.C_v * w + bf["tob"], I=I, I_m=I_m,
                          phase=bf["phase"])


def equilibrium_state(sc: Scenario, n_cells: int = DEFAULT_CELLS) -> SimState:
    """A state on the steady-drilling motion of :func:`operating_point`.

    The drum is at ``th_dw = 0`` (line length ``L_o``), the bit at angle one cell
    width, and the profile is the helix the previous blade left,
    ``S = x_bit - v (P - a) / w`` at angle ``a`` ahead of the blade (the cell just
    behind the blade is the pending write of the current pass).  Drive: nominal
    inputs held.  At a stable operating point the motion stays there; at an
    unstable one (stick-slip) small numerical perturbations grow.  With the bit
    rigid on the BHA (``Absorber.rigid``) ``x_bit = x_a``.
    """
    n_cells = check_cells(n_cells)
    op = operating_point(sc)
    p = sc.params
    y = np.zeros(dyn.NX)
    hook = op.hook_load
    y[dyn.X_TOP] = hook / p.k_line()
    y[dyn.X_A] = y[dyn.X_TOP] + (hook - p.m_top * p.g) / p.k_ds
    y[dyn.X_BIT] = (y[dyn.X_A] if p.absorber.rigid
                    else y[dyn.X_A] + (p.m_bit * p.g - op.wob) / sc.k_mr)
    for i in (dyn.V_TOP, dyn.V_A, dyn.V_BIT):
        y[i] = op.v
    y[dyn.I_DW] = op.I
    y[dyn.W_DW] = op.v * p.N_lines / p.R_dw
    period = p.blade_angle
    dphi = period / n_cells
    th = dphi
    y[dyn.TH] = th
    y[dyn.W] = y[dyn.W_RT] = op.w
    y[dyn.TH_RT] = th + op.surface_torque / p.K
    y[dyn.I_RT] = op.I_m
    a = (np.arange(n_cells) + 0.5) * dphi - th
    prof = y[dyn.X_BIT] - op.v * (period - a) / op.w
    meta = np.array([0.0, y[dyn.X_BIT] - op.v * (0.5 * dphi) / op.w])
    drive = np.zeros(dyn.NU)
    drive[:4] = sc.nominal_inputs.as_array()
    return SimState(0.0, y, prof, meta, drive)


class Simulator:
    """Integrates the rig model (see :mod:`drill_env.sim.dynamics`) for one scenario.

    Parameters
    ----------
    scenario : Scenario
        Operating point, absorber setting and rig parameters.
    dt : float
        Largest integrator step [s] (default :data:`DEFAULT_DT`); the adaptive
        controller takes smaller steps where the error estimate asks for them.
    tol : float
        Local error tolerance of the step controller (default :data:`DEFAULT_TOL`).
    n_cells : int
        Cells of the bottom-hole profile over one blade spacing.
    method : str
        ``"ros34pw2"`` (default: :func:`drill_env.sim.dynamics.advance`, the reference) or
        ``"multirate"`` (:func:`drill_env.sim.multirate.advance_mr`: the bit's block
        sub-stepped inside the slow chain's steps; :attr:`steps` counts the macro steps,
        :attr:`fast_steps` the sub-steps).

    Bounds, checked up front (:class:`drill_env.sim.options.OptionError` names the argument,
    its unit and range; the scenario's own ranges are in :class:`Scenario`):

    =============  ===================================  =====================================
    argument       range                                where
    =============  ===================================  =====================================
    ``dt``         (0, 0.01] s                          ``Simulator``, ``steady_start``
    ``tol``        [1e-12, 0.1]                         ``Simulator``, ``steady_start``
    ``n_cells``    16 .. 100 000                        profile cells (also
                                                        ``equilibrium_state``)
    ``settle``     0 .. 3600 s                          ``steady_start``
    ``duration``   0 .. 86 400 s                        :meth:`advance` (returns to Python
                                                        every simulated second: Ctrl-C)
    ``sample_dt``  1e-5 s .. max(duration, 1 s),        :meth:`advance`
                   at most 2 000 000 samples
    =============  ===================================  =====================================
    """

    def __init__(self, scenario: Scenario | None = None, dt: float = DEFAULT_DT,
                 tol: float = DEFAULT_TOL, n_cells: int = DEFAULT_CELLS,
                 method: str = "ros34pw2"):
        if scenario is not None and not isinstance(scenario, Scenario):
            raise OptionError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        self.scenario = scenario or Scenario()
        self.dt = check_dt(dt)
        self.tol = check_tol(tol)
        self.n_cells = check_cells(n_cells)
        self.method = check_method(method)
        self.p = self.scenario.params.to_array()
        self._state: SimState | None = None
        self._hstate = np.zeros(mr.NHST_MR if self.method == "multirate" else dyn.NHST)
        self._kernel = mr.advance_mr if self.method == "multirate" else dyn.advance

    # -- state ------------------------------------------------------------------
    def reset_hanging(self) -> None:
        """Hanging equilibrium at t = 0, flat rock ``rock_gap`` below the bit, and the
        paper's drive: nominal ``V_CD`` and the drawworks ramp ``V_hold -> V_c``
        as ``tanh(b_o t)``, ``b_o = 5 1/s``."""
        sc = self.scenario
        y, v_hold = hanging_state(sc)
        prof, meta = new_profile(self.n_cells, y[dyn.X_BIT] + sc.rock_gap)
        drive = np.zeros(dyn.NU)
        drive[:4] = sc.nominal_inputs.as_array()
        drive[dyn.U_RAMP_ON], drive[dyn.U_RAMP_T0], drive[dyn.U_RAMP_B] = 1.0, 0.0, 5.0
        drive[dyn.U_VHOLD] = v_hold
        self._state = SimState(0.0, y, prof, meta, drive)
        self._hstate[:] = 0.0

    def reset_equilibrium(self) -> None:
        """Start on the analytic steady-drilling motion (:func:`equilibrium_state`)."""
        self.reset(equilibrium_state(self.scenario, self.n_cells))

    def reset(self, state: SimState) -> None:
        """Restore a saved state (copied)."""
        if state.profile.shape[0] != self.n_cells:
            raise ValueError(f"state has {state.profile.shape[0]} profile cells, simulator "
                             f"{self.n_cells}")
        if state.y.shape != (dyn.NX,) or not np.all(np.isfinite(state.y)):
            raise ValueError("state.y must be 14 finite values")
        check_rigid_state(state.y, self.scenario.params)
        self._state = state.copy()
        self._hstate[:] = 0.0

    @property
    def steps(self) -> tuple[int, int]:
        """Accepted and rejected integrator steps since the last reset."""
        return int(self._hstate[1]), int(self._hstate[2])

    @property
    def fast_steps(self) -> tuple[int, int]:
        """Accepted and rejected sub-steps of the fast block since the last reset (the
        multirate method; ``(0, 0)`` for the single-rate one)."""
        if self.method != "multirate":
            return 0, 0
        return int(self._hstate[5]), int(self._hstate[6])

    @property
    def forced_steps(self) -> int:
        """Steps accepted at the smallest step although the error estimate was above
        tolerance (see :func:`drill_env.sim.dynamics.advance`; the multirate method's
        macro steps and fast sub-steps together)."""
        if self.method == "multirate":
            return int(self._hstate[3] + self._hstate[7])
        return int(self._hstate[3])

    @property
    def state(self) -> SimState:
        """A copy of the current state."""
        return self._require().copy()

    @property
    def t(self) -> float:
        return self._require().t

    def _require(self) -> SimState:
        if self._state is None:
            raise RuntimeError("call reset_hanging() or reset(state) first")
        return self._state

    # -- integration --------------------------------------------------------------
    def set_inputs(self, inputs: Inputs) -> None:
        """Hold ``inputs`` from now on (ends the start-up ramp)."""
        st = self._require()
        if not isinstance(inputs, Inputs):
            inputs = Inputs(*inputs)
        dyn.apply_inputs(st.drive, st.y, inputs.v_cd, inputs.v_c, inputs.k_mr, inputs.c_mr)

    @staticmethod
    def _duration(name: str, value: float) -> float:
        return check_real(name, value, 0.0, DURATION_MAX_S, "s")

    def advance(self, duration: float, inputs: Inputs | None = None,
                sample_dt: float | None = None, schedule=None, progress: bool = False
                ) -> Recording:
        """Integrate for ``duration`` [s].

        Parameters
        ----------
        inputs : Inputs, optional
            Held over the whole interval (ends the start-up ramp).  ``None`` keeps
            the current drive (e.g. the paper's ramp after :meth:`reset_hanging`).
        sample_dt : float, optional
            Record the observables every ``sample_dt`` [s], from the steps' cubic
            Hermite interpolants: the steps, and so the trajectory and every metric
            of :func:`summarize` but the periods, do not depend on ``sample_dt``.
        schedule : sequence of (t_offset [s], Inputs), optional
            Piecewise-constant inputs: each entry holds from ``t_offset`` after the
            start until the next entry (the first offset must be 0).
        progress : bool
            Show a progress bar (tqdm) over simulated time.

        Raises
        ------
        SimulationDiverged
            When the state leaves the physical domain; the simulator keeps the
            last good state.
        """
        duration, _ = check_sampling(duration, sample_dt)
        if schedule is not None:
            if inputs is not None:
                raise ValueError("give inputs or schedule, not both")
            sched = sorted(((self._duration("schedule offset", o),
                             i if isinstance(i, Inputs) else Inputs(*i))
                            for o, i in schedule), key=lambda e: e[0])
            if not sched or sched[0][0] != 0.0:
                raise ValueError("schedule must start at offset 0")
            ends = [o for o, _ in sched[1:]] + [duration]
            recs = []
            for (o, inp), e in zip(sched, ends):
                if e > o:
                    recs.append(self.advance(e - o, inp, sample_dt, progress=progress))
            return Recording.concat(recs)
        st = self._require()
        if inputs is not None:
            self.set_inputs(inputs)
        duration, sdt = check_sampling(duration, sample_dt)
        t_start, t_stop = st.t, st.t + duration
        # the kernel returns to Python about every simulated second (a pause after a
        # step, not a step cut short, so the trajectory does not depend on it): for the
        # progress bar, and so that Ctrl-C is seen
        bar = None
        if progress:
            from tqdm.auto import tqdm
            # the counts rounded (a float total adds up to 24.010187000000002)
            bar = tqdm(total=round(duration, 6), unit="sim s", leave=False,
                       bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} {unit} "
                                  "[{elapsed}<{remaining}, {rate_fmt}]")
        rows = []
        acc = np.zeros(dyn.NACC)
        acc[dyn.A_WMAX] = acc[dyn.A_WOBMAX] = acc[dyn.A_TOBMAX] = -np.inf
        acc[dyn.A_WMIN] = np.inf
        sc = self.scenario
        width = dyn.NOBS + dyn.NACC
        try:
            while st.t < t_stop - 1e-12 * max(1.0, t_stop):
                t_pause = min(st.t + PAUSE_S, t_stop)
                # the samples up to the pause and in the step that passes it (<= dt)
                nrec = (int(math.floor((min(t_pause + self.dt, t_stop) - st.t) / sdt + 1e-9)) + 2
                        if sdt > 0 else 1)
                rec = np.empty((nrec, width))
                t_before = st.t
                status, t, nrow = self._kernel(
                    st.y, st.profile, st.meta, st.t, t_stop, self.dt, self.tol, self._hstate,
                    st.drive, self.p, sc.wd, sc.vd, sdt, t_start, rec, acc, t_pause)
                st.t = t
                rows.append(rec[:nrow])
                if bar is not None:
                    bar.update(min(round(t - t_before, 6), bar.total - bar.n))
                if status != dyn.OK:
                    raise SimulationDiverged(dyn.STATUS_TEXT[status], t, st.copy())
        finally:
            if bar is not None:
                bar.close()
        data = np.concatenate(rows) if rows else np.empty((0, width))
        return Recording(data[:, :dyn.NOBS], dict(zip(dyn.ACC_NAMES, acc.tolist())),
                         steps=data[:, dyn.NOBS:], t_start=t_start)

    def run(self, t_end: float, sample_dt: float | None = 0.01, progress: bool = False
            ) -> Recording:
        """Advance under the current drive until ``t = t_end`` [s]."""
        return self.advance(t_end - self.t, None, sample_dt, progress=progress)


# -- steady drilling start ------------------------------------------------------------
_PHYSICS_HASH = physics_hash()
_MEMO: "OrderedDict[str, SimState]" = OrderedDict()
MEMO_SIZE = 256  #: steady starts kept in memory (least recently used dropped)
_MEMO_LOCK = threading.Lock()


def cache_dir() -> Path:
    """Where steady starts are cached on disk: ``$DRILL_ENV_CACHE`` or
    ``~/.cache/drill_env`` (see :mod:`drill_env.sim.cache`)."""
    from . import cache

    return cache.cache_dir()


def _state_shapes(n_cells: int) -> dict:
    """The arrays of a cached :class:`SimState` and their shapes (checked on load)."""
    return {"t": (), "y": (dyn.NX,), "profile": (n_cells,), "meta": (2,), "drive": (dyn.NU,)}


def steady_start(scenario: Scenario, settle: float = 60.0, dt: float = DEFAULT_DT,
                 tol: float = DEFAULT_TOL, n_cells: int = DEFAULT_CELLS,
                 use_disk: bool = True) -> SimState:
    """The state after the paper's lowering and phase-I transient at ``scenario``.

    Simulates the paper's start (hanging, ramped feed) for ``settle`` seconds once,
    then serves copies from memory and from ``cache_dir()`` (an ``.npz`` per
    scenario key, dt, tol, cells, settle time and a hash of the code that shapes it,
    checked on load, recomputed if damaged or stale, bounded in size: see
    :mod:`drill_env.sim.cache`).  ``settle`` is at most 3600 s, ``dt``, ``tol`` and
    ``n_cells`` as for :class:`Simulator`.  The returned state's time is reset
    to 0 and its drive holds the nominal inputs (ramp finished).
    """
    from . import cache

    key, settle, dt, tol, n_cells = _steady_key(scenario, settle, dt, tol, n_cells)
    with _MEMO_LOCK:
        hit = _MEMO.get(key)
        if hit is not None:
            _MEMO.move_to_end(key)
    if hit is not None:
        return hit.copy()
    state = None
    if use_disk:
        z = cache.load(key, _state_shapes(n_cells))
        if z is not None:
            state = SimState(float(z["t"]), z["y"], z["profile"], z["meta"], z["drive"])
    if state is None:
        sim = Simulator(scenario, dt=dt, tol=tol, n_cells=n_cells)
        sim.reset_hanging()
        sim.run(settle, sample_dt=None)
        sim.set_inputs(scenario.nominal_inputs)
        state = sim.state
        state.t = 0.0
        if use_disk:
            cache.store(key, {"t": state.t, "y": state.y, "profile": state.profile,
                              "meta": state.meta, "drive": state.drive})
    with _MEMO_LOCK:
        _MEMO[key] = state.copy()
        while len(_MEMO) > MEMO_SIZE:
            _MEMO.popitem(last=False)
    return state


def _steady_key(scenario, settle, dt, tol, n_cells) -> tuple:
    """The cache key of a steady start and its checked settings."""
    from . import cache

    if not isinstance(scenario, Scenario):
        raise OptionError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    settle = check_option("settle_s", settle, label="settle")
    dt, tol, n_cells = check_dt(dt), check_tol(tol), check_cells(n_cells)
    key = f"steady-{cache.code_tag()}-{scenario.key()}-{dt:.3e}-{tol:.2e}-{n_cells}-{settle:g}"
    return key, settle, dt, tol, n_cells


def _steady_cached(scenario, n_cells) -> bool:
    """Whether the default steady start of ``scenario`` is in memory or on disk."""
    from . import cache

    key, *_ = _steady_key(scenario, 60.0, DEFAULT_DT, DEFAULT_TOL, n_cells)
    with _MEMO_LOCK:
        if key in _MEMO:
            return True
    return cache.load(key, _state_shapes(n_cells)) is not None


def _prefill_one(scenario, n_cells) -> None:
    steady_start(scenario, n_cells=n_cells)


def prefill_steady_starts(scenarios, workers: int | None = None,
                          n_cells: int = DEFAULT_CELLS) -> int:
    """Compute the default steady starts (:func:`steady_start`) of ``scenarios`` that
    the cache does not hold yet, in ``workers`` processes (default: the core count),
    and load them into this process; returns how many were computed.

    The workers store them in the disk cache, from which this process and any other
    (a training's vector env, its evaluation, the next run) then load them.  Without
    a usable disk cache this process computes them itself.  A start is the same
    whichever process computes it (the kernel's arithmetic is fixed:
    :mod:`drill_env._support.fixedmath`)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    n_cells = check_cells(n_cells)
    missing = [sc for sc in scenarios if not _steady_cached(sc, n_cells)]
    workers = (os.cpu_count() or 1) if workers is None else check_int("workers", workers, 1,
                                                                         1024)
    if workers > 1 and len(missing) > 1:
        with ProcessPoolExecutor(min(workers, len(missing)),
                                 mp_context=mp.get_context("spawn")) as ex:
            list(ex.map(_prefill_one, missing, [n_cells] * len(missing), chunksize=1))
    for sc in missing:
        steady_start(sc, n_cells=n_cells)
    return len(missing)


def summarize(rec: Recording, scenario: Scenario, window_start: float = 60.0,
              window_end: float | None = None, alpha: float = 0.5) -> dict:
    """The metrics of :func:`drill_env.sim.metrics.summary` over a recording window.

    For a recording of :meth:`Simulator.advance` (which carries ``rec.steps``) the
    integral metrics -- ``si_bha``, ``si_bit``, ``rms_w``, ``rms_v_bha``, ``rms_v_bit``,
    ``stick_fraction``, ``off_bottom_fraction``, ``mse_mpa``, ``energy_per_m_mj`` and
    ``window_s`` -- come from the integrator's step integrals between the window's
    ends, and the speed extremes from the steps; the window's ends are taken at the
    nearest samples (exact for ends on the sample grid).  The sampled series then
    gives only ``ssi``, the periods and the positions for ``rop_mm_s``, so these
    metrics do not depend on ``sample_dt`` (to rounding).  Other recordings (e.g.
    :meth:`Recording.window`, scipy's reference) are summarised from the samples.
    """
    out = metrics.summary(rec.t, rec.w, rec.v_a, rec.v_bit, rec.x_bit, rec.wob, rec.tob,
                          rec.off_bottom, scenario.wd, scenario.vd, scenario.params.R_b,
                          alpha=alpha, t0=window_start, t1=window_end)
    if rec.steps is None or rec.t_start is None or len(rec) == 0:
        return out
    t = rec.t
    i0 = -1  # the window starts at the recording's start (integrals 0) or a sample
    if window_start is not None and window_start > rec.t_start:
        i0 = int(np.argmin(np.abs(t - window_start)))
    i1 = len(t) - 1
    if window_end is not None:
        i1 = int(np.argmin(np.abs(t - window_end)))
    if i1 <= i0:
        return out
    s = rec.steps
    d = s[i1, :dyn.A_WMAX] - (s[i0, :dyn.A_WMAX] if i0 >= 0 else 0.0)
    T = d[dyn.A_TIME]
    if not T > 0.0:
        return out
    a = alpha
    mean = d / T
    out["si_bha"] = math.sqrt(max(a * mean[dyn.A_EW2] + (1 - a) * mean[dyn.A_EVA2], 0.0))
    out["si_bit"] = math.sqrt(max(a * mean[dyn.A_EW2] + (1 - a) * mean[dyn.A_EVB2], 0.0))
    out["rms_w"] = math.sqrt(max(mean[dyn.A_EW2], 0.0))
    out["rms_v_bha"] = math.sqrt(max(mean[dyn.A_EVA2], 0.0))
    out["rms_v_bit"] = math.sqrt(max(mean[dyn.A_EVB2], 0.0))
    out["stick_fraction"] = float(mean[dyn.A_STICK])
    out["off_bottom_fraction"] = float(mean[dyn.A_OFF])
    seg = s[i0 + 1:i1 + 1]
    w_max, w_min = seg[:, dyn.A_WMAX].max(), seg[:, dyn.A_WMIN].min()
    if math.isfinite(w_max) and math.isfinite(w_min):  # else no step ended in the window
        out["max_bit_speed_ratio"] = float(w_max / scenario.wd)
        out["min_bit_speed_ratio"] = float(w_min / scenario.wd)
    x0 = rec.x_bit[i0] if i0 >= 0 else None
    if x0 is not None:
        dx = float(rec.x_bit[i1] - x0)
        work = d[dyn.A_WTOB] + d[dyn.A_WWOB]
        r = scenario.params.R_b
        out["rop_mm_s"] = dx / T * 1e3
        out["mse_mpa"] = (work / (math.pi * r * r * dx) / 1e6) if dx > 0 else math.inf
        out["energy_per_m_mj"] = (work / dx / 1e6) if dx > 0 else math.inf
    out["window_s"] = float(T)
    return out
