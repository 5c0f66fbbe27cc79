"""Information structures of the main rig as named presets: ``sensing="full" | "surface" |
"field"`` (an argument of :class:`~drill_env.envs.drill_string.DrillStringEnv` and of the native vector
env, implemented here over the ``N`` rows of a :class:`~drill_env.task.rig.DrillCore`).

===========  ===========================================================================
preset       what the controller observes (and how the actuators respond)
===========  ===========================================================================
``full``     every entry of :data:`drill_env.task.rig.OBS_SPEC`, exact, at the control rate
             (the default; today's ``obs="full"``, bit for bit)
``surface``  the entries a rig measures or knows at the surface, exact (today's
             ``obs="surface"``, bit for bit)
``field``    the surface entries at the control rate with sensor noise; the downhole
             entries only through mud-pulse MWD telemetry (sampled once per frame with
             sensor noise, quantised, late, frames lost at random: the last frame that
             arrived is held); one extra entry ``mwd_age``; actuator dynamics on
             (:class:`FieldSensing`)
===========  ===========================================================================

The ``field`` defaults (:class:`FieldSensing`; every field can be changed by passing
``sensing=FieldSensing(...)`` or ``FieldSensing().replace(...)``):

=====================  ==========  ===================================================
field                  default     source / derivation
=====================  ==========  ===================================================
``update_s``           6.0 s       one telemetry frame of the six downhole channels:
                                   6 x 8 bit + 12 bit sync/parity = 60 bit at 10
                                   bit/s.  Conventional mud-pulse telemetry carries
                                   1 .. 12 bit/s depending on depth, mud and pulser
                                   (industry glossaries, e.g. the SLB Oilfield
                                   Glossary "mud pulse telemetry", oilauthority.com
                                   "data rate"); 10 bit/s is a modern pulser at this
                                   well's 1 km depth
``delay_s``            7.0 s       a value sampled at the frame start is decoded at
                                   the surface after the frame (6 s) plus the pressure
                                   wave's travel up 1 km of mud (~0.8 s at 1200-1500
                                   m/s, the speed of sound in drilling mud) plus
                                   decoding (~0.2 s)
``bits``               8           bits per channel (the frame above); encoded range
``lo``, ``hi``         -1, 3       in observation units (0 .. 4 x the operating value:
                                   stick-slip swings the bit speed 0 .. 2 x): a step
                                   of 4/255 = 1.6 % of the operating value
``dropout``            0.05        probability that a frame fails to decode (pump
                                   noise, desurger, pulser faults); an assumption of
                                   this benchmark, no published rate is used
``noise_surface``      0.01        std of the surface measurements in observation
                                   units (1 % of the operating value: rig-floor
                                   sensors -- deadline-anchor hook load, drive torque
                                   and current, encoders -- are specified at about
                                   1-2 % of full scale; an assumption at the better end)
``noise_downhole``     0.02        std of the downhole sensors (strain-gauge WOB/TOB
                                   sub, magnetometer, accelerometer) per sample, 2 %
                                   of the operating value (assumption)
``actuator_tau``       (0, 0,      first-order lag [s] of ``V_CD, V_c, K_mr, C_mr``:
                       0.03,       the MR fluid itself responds in about a millisecond,
                       0.03)       a large MR device's field in tens of ms (coil
                                   inductance and eddy currents; Yang, Spencer, Carlson
                                   & Sain 2002, "Large-scale MR fluid dampers: modeling
                                   and dynamic performance considerations", Eng.
                                   Struct. 24, 309-323, measured tens of ms with a
                                   current-feedback driver); 30 ms here.  The motors'
                                   own current dynamics are in the model (armature
                                   inductance), so their voltages have no extra lag
``actuator_rate``      (2, 2,      rate limit [normalised units/s] of the same
                       inf, inf)   channels: the drive voltages cross their whole
                                   range (2 units) in no less than 1 s -- the
                                   acceleration ramp of a rig's SCR/VFD drive, which
                                   protects the motor and the gearbox (assumption
                                   within the 0.5-5 s ramps drives are set to); the
                                   absorber is limited by its lag only
``current_limit``      (1500,      armature current limit [A] of the table and the
                       1500)       drawworks drive (in the physics:
                                   :func:`drill_env.sim.dynamics.current_limit`, current
                                   loop ``tau_i`` 10 ms; a limit the env's ``params``
                                   set wins; ``None``: no limit).  The model's
                                   motors (``K = 6 V s``, 750 V at ~1200 rpm) are the
                                   1000 hp class of drilling DC motors (GE 752
                                   family): ~1000 A at rated power (746 kW / 750 V);
                                   DC motors must carry 150 % of rated current for
                                   1 min (NEMA MG 1's momentary overload), where
                                   drilling SCR drives set their limit: 1.5 kA, so
                                   the table torque is bounded by 6 x 7.2 x 1500 =
                                   64.8 kN m (the table draws ~125 A when drilling
                                   and peaks of ~1.1-1.6 kA under stick-slip
                                   control).  Four-quadrant drives (the limit is
                                   symmetric) -- an assumption
=====================  ==========  ===================================================

Observation of ``field``: the 18 entries of ``obs="full"`` (same names, order and
normalisation) plus ``mwd_age`` (group ``telemetry``): the age of the downhole values
shown, ``(t - t_sample) / 10 s``.  Surface entries (group ``surface``) carry
``noise_surface``, drawn every control step; the downhole entries (group ``downhole``)
are the telemetry: at the control steps ``k = 0, U, 2U, ...`` (``U = update_s /
control_dt``, counted from the reset) the tool samples them with ``noise_downhole``,
quantises each to ``bits`` bits on ``[lo, hi]`` and draws whether the frame will be
lost; frame ``j`` arrives at step ``j U + D`` (``D = delay_s / control_dt``) and, unless
lost, replaces the held values.  Until the first frame arrives the observation shows
frame 0 (the reading at the reset, as though the last frame before the episode had
just come in).  Actuator and set-point entries are exact (the controller knows what it
commanded).  Every value is clipped to ``[-obs_clip, obs_clip]``.  Both times are
rounded to whole control periods (``update_s`` at least one).

Randomness: row ``i``'s noise and dropouts come from its own generators, seeded at each
reset by a 63-bit integer drawn from the row's episode RNG (the env's ``np_random``, a
vector row's own RNG) after the ``randomize`` draws, so ``reset(seed=s)`` gives the same
episode bit for bit in a scalar env and in row ``i`` of a vector env reset with ``s - i``
(``full`` and ``surface`` draw nothing: their RNG streams are unchanged).

``info`` keeps the physical truth (as with :mod:`drill_env.envs.wrappers`; the reward and the
metrics use it).  Under ``field`` it also carries what the rig's sensors deliver, in SI
(:data:`FIELD_INFO_KEYS`, :meth:`SensingLayer.field_info`), for controllers that work on
physical signals (``agents.controllers.base.Measurements`` in mode ``"field"`` reads only these):

======================  ==============================================================
keys                    value
======================  ==============================================================
``meas_<k>``, ``k`` in  the surface measurement: ``w_rt``, ``surface_torque``, ``I_m``,
``SURFACE_SIGNALS``     ``hook_load``, ``w_dw``, ``x_top`` are the noisy observation
(but ``t``)             entries in SI (``centre + scale * entry``, so exactly what the
                        observation shows); ``motor_torque = K_mo n_o I_m`` from the
                        measured current (a drive computes its torque so); ``v_top``
                        and the drawworks current ``I`` with the same relative noise
                        (std ``noise_surface`` x ``v_op``, x ``|I_op|``) from a fourth
                        per-row generator
``mwd_<k>``, ``k`` in   the downhole values the telemetry last delivered (quantised,
:data:`MWD_SIGNALS`     late, held over lost frames) in SI; ``mwd_age`` their age [s]
``tool_<k>``, ``k`` in  what the tool at the absorber measures now, with the
:data:`LOCAL_SIGNALS`   ``noise_downhole`` of :meth:`SensingLayer.local_obs` (the same
(but ``t``)             draws): ``v_a``, ``v_bit = v_a - stroke rate``, ``wob``,
                        ``tob``, ``w``; the stroke ``x_a - x_bit`` (``x_bit`` is given
                        exact as the reference: only the difference is measured);
                        ``k_mr``, ``c_mr`` exact (the tool's own command, as applied)
======================  ==============================================================

Downhole-local signals (:data:`LOCAL_SPEC`, every preset): what a tool at the absorber
measures at the control rate without telemetry -- the input of a downhole absorber
controller (the ``downhole`` agent of :mod:`drill_env.envs.multiagent`):
:meth:`SensingLayer.local_obs` (normalised, with ``noise_downhole`` under ``field``,
drawn from a third per-row generator every step) and :func:`local_signals` (physical,
exact, from ``info``).

Per-step cost: numpy elementwise arithmetic over the rows plus one ``standard_normal``
call per row and generator (no BLAS).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..sim import dynamics as dyn
from .._support.fixedmath import log10_each
from ..sim.options import OptionError, check_int, check_real

__all__ = ["SENSING_PRESETS", "FieldSensing", "SensingLayer", "LOCAL_SPEC", "LOCAL_NAMES",
           "LOCAL_SIGNALS", "SURFACE_SIGNALS", "MWD_SIGNALS", "FIELD_INFO_KEYS", "local_signals",
           "check_sensing", "resolve_sensing", "AGE_SCALE_S", "Telemetry", "check_telemetry_times"]

def row_views(base: str, *docs: str) -> tuple:
    """Read-only attributes, the ``k``-th ``getattr(self, base)[k]`` with the docstring
    ``docs[k]``: views, written in place (per-row arrays stacked in one ``base`` array
    are one argument of a compiled call; pickles and copies keep only ``base``)."""
    def view(k):
        return property(lambda self: getattr(self, base)[k], doc=docs[k])
    return tuple(view(k) for k in range(len(docs)))


class ClippedBox:
    """``low``/``high`` of an observation of ``dim`` entries clipped to ``+-clip``."""

    @property
    def low(self) -> np.ndarray:
        return np.full(self.dim, -self.clip, dtype=np.float32)

    @property
    def high(self) -> np.ndarray:
        return np.full(self.dim, self.clip, dtype=np.float32)


SENSING_PRESETS = ("full", "surface", "field")
AGE_SCALE_S = 10.0  #: unit of the ``mwd_age`` entry [s]

#: the downhole-local observation (name, description); see :meth:`SensingLayer.local_obs`
LOCAL_SPEC = (
    ("bha_accel", "BHA axial acceleration, period mean (v_a(t_k) - v_a(t_k-1)) / dt, in g"),
    ("bha_velocity", "v_a / v_op - 1 (the tool's accelerometer, integrated)"),
    ("stroke", "(x_a - x_bit) / 1 cm (relative displacement across the absorber)"),
    ("stroke_rate", "(v_a - v_bit) / v_op (relative velocity across the absorber)"),
    ("wob", "WOB / WOB_op - 1 (strain-gauge sub)"),
    ("tob", "TOB / TOB_op - 1 (strain-gauge sub)"),
    ("bit_speed", "w / w_op - 1 (magnetometer)"),
    ("k_mr", "K_mr held, on the action's log scale (the tool's own command)"),
    ("c_mr", "C_mr held, on the action's log scale"),
    ("wd", "w_d / (120 rpm) - 1 (programmed)"),
    ("vd", "V_d / (7 mm/s) - 1 (programmed)"),
)
LOCAL_NAMES = tuple(s[0] for s in LOCAL_SPEC)
_LOCAL_MEASURED = 7  # the first 7 entries are measured (noisy under field)
#: what a rig measures at the surface (keys of the flat ``info``, SI): the same tuple as
#: ``agents.controllers.base.SURFACE_SIGNALS`` (tested)
SURFACE_SIGNALS = ("t", "w_rt", "surface_torque", "motor_torque", "I_m", "hook_load", "w_dw",
                   "x_top", "v_top", "I")
#: the physical signals (keys of the flat ``info``) a downhole tool at the absorber reads
LOCAL_SIGNALS = ("t", "v_a", "x_a", "x_bit", "v_bit", "wob", "tob", "w", "k_mr", "c_mr")
#: the downhole signals the MWD telemetry carries (keys of the flat ``info``), in the order
#: of the observation's downhole entries (bit_speed .. doc)
MWD_SIGNALS = ("w", "v_bit", "v_a", "wob", "tob", "doc")
#: the ``info`` keys the ``field`` preset adds (module docstring)
FIELD_INFO_KEYS = (tuple("meas_" + k for k in SURFACE_SIGNALS[1:])
                   + tuple("mwd_" + k for k in MWD_SIGNALS) + ("mwd_age",)
                   + tuple("tool_" + k for k in LOCAL_SIGNALS[1:]))
_G = 9.80665
_STROKE_UNIT = 0.01  # m


def local_signals(info: dict) -> dict:
    """The downhole-local physical signals of a flat ``info`` (:data:`LOCAL_SIGNALS`)."""
    return {k: info[k] for k in LOCAL_SIGNALS}


def check_telemetry_times(update_s, delay_s, prefix: str = "") -> tuple[float, float]:
    """``(update_s, delay_s)`` of a telemetry checked: the sample interval in (0, 3600] s,
    the latency in [0, 3600] s (a one-line :class:`~drill_env.sim.options.OptionError`
    naming ``prefix + "update_s"`` or ``prefix + "delay_s"``)."""
    return (check_real(prefix + "update_s", update_s, 0.0, 3600.0, "s", lo_open=True),
            check_real(prefix + "delay_s", delay_s, 0.0, 3600.0, "s"))


class Telemetry:
    """Mud-pulse MWD frames of ``m`` downhole values over ``n`` rows.

    At the control steps ``k = 0, U, 2U, ...`` of a row (counted from its reset) a
    frame is sampled; frame ``j`` arrives at step ``j U + D`` and, unless lost, replaces
    the held values (:attr:`held`, sampled at step :attr:`held_k`).  Frame 0 is held
    from the reset on.  ``U = max(1, round(update_s / control_dt))``, ``D =
    round(delay_s / control_dt)`` (the times rounded to whole control periods:
    :attr:`update_s`, :attr:`delay_s`); the frames in flight live in a ring of ``D // U
    + 2`` slots.  Used by the ``field`` preset (with noise, quantisation and lost frames)
    and by :class:`drill_env.envs.wrappers.MWDTelemetry` (exact values, none lost).
    """

    def __init__(self, n: int, m: int, update_s: float, delay_s: float, control_dt: float):
        self.U = max(1, int(round(update_s / control_dt)))
        self.D = int(round(delay_s / control_dt))
        self.update_s, self.delay_s = self.U * control_dt, self.D * control_dt
        self.R = self.D // self.U + 2  # frames in flight (ring buffer)
        self.frames = np.zeros((n, self.R, m))
        self.lost = np.zeros((n, self.R), dtype=bool)
        self.held = np.zeros((n, m))
        self.held_k = np.zeros(n, dtype=np.int64)

    def sampling(self, k: np.ndarray) -> np.ndarray:
        """Whether a frame is sampled at steps ``k`` (bool array)."""
        return (k % self.U) == 0

    def update(self, rows: np.ndarray, k: np.ndarray, sample: np.ndarray, values: np.ndarray,
               lost) -> None:
        """Step ``k`` of ``rows``: store the frames ``values`` (one per row where
        ``sample``, :meth:`sampling`; lost where ``lost``), then deliver the frames that
        arrive now."""
        U, D, R = self.U, self.D, self.R
        srows = rows[sample]
        if len(srows):
            slot = (k[sample] // U) % R
            self.frames[srows, slot] = values
            self.lost[srows, slot] = lost
            first = k[sample] == 0
            if first.any():  # frame 0 is shown from the reset on
                f = srows[first]
                self.held[f] = values[first]
                self.held_k[f] = 0
        # the frames arriving now (frame j at step j U + D), unless lost
        arrive = (k >= D) & ((k - D) % U == 0) & (k > 0)
        if arrive.any():
            j = (k[arrive] - D) // U
            arows = rows[arrive]
            slot = j % R
            ok = ~self.lost[arows, slot]
            self.held[arows[ok]] = self.frames[arows[ok], slot[ok]]
            self.held_k[arows[ok]] = j[ok] * U


@dataclass(frozen=True)
class FieldSensing:
    """The ``field`` preset's parameters (module docstring: defaults and sources)."""

    update_s: float = 6.0
    delay_s: float = 7.0
    bits: int = 8
    lo: float = -1.0
    hi: float = 3.0
    dropout: float = 0.05
    noise_surface: float = 0.01
    noise_downhole: float = 0.02
    actuator_tau: tuple = (0.0, 0.0, 0.03, 0.03)
    actuator_rate: tuple = (2.0, 2.0, math.inf, math.inf)
    current_limit: tuple = (1500.0, 1500.0)

    def replace(self, **changes) -> "FieldSensing":
        return dataclasses.replace(self, **changes)

    def checked(self) -> "FieldSensing":
        """Validated copy (a one-line :class:`~drill_env.sim.options.OptionError` names a bad
        field)."""
        lo = check_real("sensing.lo", self.lo, -1e6, 1e6)
        hi = check_real("sensing.hi", self.hi, -1e6, 1e6)
        if not hi > lo:
            raise OptionError(f"sensing.hi ({hi}) must exceed sensing.lo ({lo})")
        update_s, delay_s = check_telemetry_times(self.update_s, self.delay_s, "sensing.")
        return FieldSensing(
            update_s=update_s, delay_s=delay_s,
            bits=check_int("sensing.bits", self.bits, 1, 32),
            lo=lo, hi=hi,
            dropout=check_real("sensing.dropout", self.dropout, 0.0, 1.0, hi_open=True),
            noise_surface=check_real("sensing.noise_surface", self.noise_surface, 0.0, 1e3),
            noise_downhole=check_real("sensing.noise_downhole", self.noise_downhole, 0.0, 1e3),
            actuator_tau=self.actuator_tau, actuator_rate=self.actuator_rate,
            current_limit=self._checked_limits())

    def _checked_limits(self) -> tuple:
        lim = self.current_limit
        if not isinstance(lim, (tuple, list)) or len(lim) != 2:
            raise OptionError(f"sensing.current_limit must be a pair (table, drawworks) of "
                              f"currents [A] or None, got {lim!r}")
        return tuple(None if v is None else
                     check_real(f"sensing.current_limit[{i}]", v, 0.0, None, "A", lo_open=True)
                     for i, v in enumerate(lim))

    def limit_params(self, params):
        """``params`` (a :class:`~drill_env.sim.params.RigParams`) with the preset's drive
        current limits where ``params`` sets none (a limit ``params`` sets wins)."""
        table, drawworks = self.current_limit
        changes = {}
        if params.rotary.I_max_rt is None and table is not None:
            changes["I_max_rt"] = table
        if params.drawworks.I_max_dw is None and drawworks is not None:
            changes["I_max_dw"] = drawworks
        return params.replace(**changes) if changes else params


def check_sensing(sensing):
    """``(name, FieldSensing or None)`` for a ``sensing`` argument: a preset name or a
    :class:`FieldSensing` (a custom ``field``)."""
    if isinstance(sensing, FieldSensing):
        return "field", sensing.checked()
    if not isinstance(sensing, str) or sensing not in SENSING_PRESETS:
        raise OptionError(f"sensing must be one of {SENSING_PRESETS} or a FieldSensing, got "
                          f"{sensing!r}")
    return sensing, (FieldSensing() if sensing == "field" else None)


def resolve_sensing(sensing, obs):
    """``(preset name, FieldSensing or None, the observer's set)`` for the environment's
    ``sensing`` and ``obs`` arguments.  ``sensing=None`` is ``obs`` (default ``"full"``):
    ``obs="surface"`` alone is the ``surface`` preset, as before presets existed; with a
    preset, ``obs`` may be omitted or must agree (``field`` has its own layout)."""
    if sensing is None:
        obs = "full" if obs is None else obs
        if not isinstance(obs, str) or obs not in ("full", "surface"):
            raise OptionError(f"obs must be one of ['full', 'surface'], got {obs!r}")
        return obs, None, obs
    name, spec = check_sensing(sensing)
    want = "surface" if name == "surface" else "full"
    if obs is not None and (name == "field" or obs != want):
        raise OptionError(f"obs={obs!r} contradicts sensing={name!r}: omit obs (the preset "
                          f"sets the observation{'' if name == 'field' else ': ' + repr(want)})")
    return name, spec, want


def _seed_rng(seed: int, stream: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), stream])))


class SensingLayer(ClippedBox):
    """The preset over ``N`` rows: the observation the controller gets and the
    downhole-local signals (module docstring).

    ``base`` is the core's :class:`~drill_env.task.rig.Observer` (``obs="full"`` under
    ``field``).  The core calls :meth:`reset_rows` after a reset of rows and
    :meth:`step` after every control step of the ``field`` preset with the observer's
    exact observation (the step count and the ``v_a`` history are the step kernel's);
    :meth:`observe` returns the preset's (``full``/``surface``: the exact one)."""

    va_before, va_last = row_views("va", "``(N,)`` v_a at the control instant before the "
                                   "last [m/s]", "``(N,)`` v_a at the last control instant [m/s]")

    def __init__(self, n: int, name: str, spec: FieldSensing | None, base, control_dt: float,
                 batch=None):
        self.n = int(n)
        self.batch = batch
        self.name = name
        self.spec = spec
        self.base = base
        self.dt = float(control_dt)
        self.field = spec is not None
        names, groups = base.names, base.groups
        self.clip = float(base.clip)
        if self.field:
            names = names + ("mwd_age",)
            groups = groups + ("telemetry",)
            g = np.array(base.groups)
            self.surf = np.flatnonzero(g == "surface")
            self.down = np.flatnonzero(g == "downhole")
            self.mwd = Telemetry(self.n, len(self.down), spec.update_s, spec.delay_s, self.dt)
            self.U, self.D = self.mwd.U, self.mwd.D  # steps per frame, steps of latency
            self.update_s, self.delay_s = self.mwd.update_s, self.mwd.delay_s
            self.q = (spec.hi - spec.lo) / (2.0 ** spec.bits - 1.0)
            self.last = np.zeros((self.n, len(names)), dtype=np.float32)
        self.names, self.groups = names, groups
        self.downhole_mask = np.array([gr == "downhole" for gr in groups])
        self.dim = len(names)
        self.k = np.zeros(self.n, dtype=np.int64)
        self.rngs: list = [None] * self.n
        self.local_rngs: list = [None] * self.n
        self.meas_rngs: list = [None] * self.n  # field: v_top and I noise (stream 3)
        self.z_meas = np.zeros((self.n, 2))
        self.va = np.zeros((2, self.n))  # v_a at the last two control instants
        self.z_local = np.zeros((self.n, _LOCAL_MEASURED))  # field: this period's noise


    # -- seeds ----------------------------------------------------------------------
    def draw_seed(self, rng: np.random.Generator):
        """The episode's sensing seed from the row's episode RNG (None: no draw)."""
        return int(rng.integers(0, 2 ** 63 - 1)) if self.field else None

    # -- the core's hooks -------------------------------------------------------------
    def reset_rows(self, rows, seeds, clean: np.ndarray, batch) -> None:
        rows = np.asarray(rows, dtype=np.int64)
        for i, s in zip(rows.tolist(), seeds):
            if self.field:
                self.rngs[i] = _seed_rng(s, 1)
                self.local_rngs[i] = _seed_rng(s, 2)
                self.meas_rngs[i] = _seed_rng(s, 3)
        self.k[rows] = 0
        self.batch = batch
        self.va_before[rows] = self.va_last[rows] = batch.OBS[rows, dyn.O_VA]
        if self.field:
            self._draw_local(rows)
            self._sense(clean, rows)

    def step(self, clean: np.ndarray, batch, active=None) -> None:
        """The ``field`` preset's step of the active rows (``active``: bool mask, None:
        all), after the core's compiled step advanced their step count :attr:`k` and
        the ``v_a`` history (:func:`drill_env.task.stepkernel.step_rows`): this period's
        noise and the observation of ``clean``."""
        self.batch = batch
        rows = np.arange(self.n) if active is None else np.flatnonzero(active)
        self._draw_local(rows)
        self._sense(clean, rows)

    def observe(self, clean: np.ndarray) -> np.ndarray:
        return self.last.copy() if self.field else clean

    def local_obs(self) -> np.ndarray:
        """The ``(N, len(LOCAL_SPEC))`` float32 downhole-local observations now (computed
        on demand; the field noise of the period was drawn at the step)."""
        return self._local(self.batch, np.arange(self.n))

    # -- internals ------------------------------------------------------------------
    def _sense(self, clean: np.ndarray, rows: np.ndarray) -> None:
        sp = self.spec
        ns, nd = len(self.surf), len(self.down)
        if len(rows) == 0:
            return
        mwd = self.mwd
        k = self.k[rows]
        sample = mwd.sampling(k)
        z_s = np.empty((len(rows), ns))
        z_d = np.zeros((len(rows), nd))
        u = np.ones(len(rows))
        for r, i in enumerate(rows.tolist()):
            g = self.rngs[i]
            z_s[r] = g.standard_normal(ns)
            if sample[r]:
                z_d[r] = g.standard_normal(nd)
                u[r] = g.random()
        x = clean[rows].astype(np.float64)
        out = x.copy()
        out[:, self.surf] = np.clip(x[:, self.surf] + sp.noise_surface * z_s,
                                    -self.clip, self.clip)
        # the frames sampled now: noisy, quantised on [lo, hi], lost with prob. dropout
        d = x[sample][:, self.down] + sp.noise_downhole * z_d[sample]
        d = sp.lo + np.round((np.clip(d, sp.lo, sp.hi) - sp.lo) / self.q) * self.q
        mwd.update(rows, k, sample, d, u[sample] < sp.dropout)
        out[:, self.down] = np.clip(mwd.held[rows], -self.clip, self.clip)
        age = (k - mwd.held_k[rows]) * self.dt / AGE_SCALE_S
        self.last[rows, :-1] = out.astype(np.float32)
        self.last[rows, -1] = np.clip(age, -self.clip, self.clip).astype(np.float32)

    def _draw_local(self, rows: np.ndarray) -> None:
        if self.spec.noise_downhole > 0:
            for i in rows.tolist():
                self.z_local[i] = self.local_rngs[i].standard_normal(_LOCAL_MEASURED)
        if self.spec.noise_surface > 0:
            for i in rows.tolist():
                self.z_meas[i] = self.meas_rngs[i].standard_normal(2)

    def field_info(self, rows=None) -> dict:
        """The ``field`` measurements in SI (module docstring), ``{key: (len(rows),)
        float64}`` for the keys of :data:`FIELD_INFO_KEYS` (``rows``: default all);
        ``{}`` under ``full``/``surface``.  Computed from the state the last step left:
        the same draws as the observation and :meth:`local_obs`."""
        if not self.field:
            return {}
        rows = np.arange(self.n) if rows is None else np.asarray(rows, dtype=np.int64)
        b, ob, sp = self.batch, self.base, self.spec
        O, P = b.OBS[rows], b.P[rows]
        c, s = ob.center[rows], ob.scale[rows]
        z = self.last[rows].astype(np.float64)  # the observation shown (noisy surface)
        phys = c + s * z[:, :c.shape[1]]
        out = {}
        i_m = phys[:, 2]
        surface = {"w_rt": phys[:, 0], "surface_torque": phys[:, 1],
                   "motor_torque": P[:, dyn.P_KMO] * P[:, dyn.P_NO] * i_m, "I_m": i_m,
                   "hook_load": phys[:, 3], "w_dw": phys[:, 4],
                   "x_top": phys[:, 5] + ob.v_op[rows] * b.T[rows],
                   "v_top": O[:, dyn.O_VTOP] + sp.noise_surface * ob.v_op[rows] * self.z_meas[rows, 0],
                   "I": O[:, dyn.O_I] + sp.noise_surface * ob.i_op[rows] * self.z_meas[rows, 1]}
        out.update(("meas_" + k, surface[k]) for k in SURFACE_SIGNALS[1:])
        held = c[:, self.down] + s[:, self.down] * self.mwd.held[rows]
        out.update(("mwd_" + k, held[:, j]) for j, k in enumerate(MWD_SIGNALS))
        out["mwd_age"] = (self.k[rows] - self.mwd.held_k[rows]) * self.dt
        zl = sp.noise_downhole * self.z_local[rows] if sp.noise_downhole > 0 else \
            np.zeros((len(rows), _LOCAL_MEASURED))
        v_a = O[:, dyn.O_VA] + zl[:, 1] * s[:, 8]
        stroke = O[:, dyn.O_XA] - O[:, dyn.O_XBIT] + zl[:, 2] * _STROKE_UNIT
        rate = O[:, dyn.O_VA] - O[:, dyn.O_VBIT] + zl[:, 3] * s[:, 8]
        tool = {"v_a": v_a, "x_a": O[:, dyn.O_XBIT] + stroke, "x_bit": O[:, dyn.O_XBIT],
                "v_bit": v_a - rate, "wob": O[:, dyn.O_WOB] + zl[:, 4] * s[:, 9],
                "tob": O[:, dyn.O_TOB] + zl[:, 5] * s[:, 10],
                "w": O[:, dyn.O_W] + zl[:, 6] * s[:, 6],
                "k_mr": O[:, dyn.O_KMR], "c_mr": O[:, dyn.O_CMR]}
        out.update(("tool_" + k, tool[k]) for k in LOCAL_SIGNALS[1:])
        return out

    def _local(self, batch, rows: np.ndarray) -> np.ndarray:
        ob = self.base
        O = batch.OBS[rows]
        c, s = ob.center[rows], ob.scale[rows]
        raw = np.empty((len(rows), len(LOCAL_SPEC)))
        raw[:, 0] = (self.va_last[rows] - self.va_before[rows]) / self.dt / _G
        raw[:, 1] = (O[:, dyn.O_VA] - c[:, 8]) / s[:, 8]
        raw[:, 2] = (O[:, dyn.O_XA] - O[:, dyn.O_XBIT]) / _STROKE_UNIT
        raw[:, 3] = (O[:, dyn.O_VA] - O[:, dyn.O_VBIT]) / s[:, 8]
        raw[:, 4] = (O[:, dyn.O_WOB] - c[:, 9]) / s[:, 9]
        raw[:, 5] = (O[:, dyn.O_TOB] - c[:, 10]) / s[:, 10]
        raw[:, 6] = (O[:, dyn.O_W] - c[:, 6]) / s[:, 6]
        # the held inputs and set-points, exact, normalised as the observer's entries
        raw[:, 7] = (log10_each(O[:, dyn.O_KMR]) - c[:, 14]) / s[:, 14]
        raw[:, 8] = (log10_each(O[:, dyn.O_CMR]) - c[:, 15]) / s[:, 15]
        raw[:, 9] = (batch.WD[rows] - c[:, 16]) / s[:, 16]
        raw[:, 10] = (batch.VD[rows] - c[:, 17]) / s[:, 17]
        if self.field and self.spec.noise_downhole > 0:
            raw[:, :_LOCAL_MEASURED] += self.spec.noise_downhole * self.z_local[rows]
        return np.clip(raw, -self.clip, self.clip).astype(np.float32)

