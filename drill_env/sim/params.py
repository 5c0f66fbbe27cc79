"""Physical parameters of the Kamel 2025 drilling rig (Tables 1-2 of the paper).

Every quantity is SI.  Parameters are frozen dataclasses grouped by subsystem;
:class:`RigParams` composes them and derives the quantities the equations use
(effective masses and inertias, the drill pipe's stiffnesses from its length,
the drill-line stiffness for a line length, the nominal motor voltages for a
set-point, the critical depth of cut ``d*``).

Choices the paper leaves open (documented here, tested in ``tests/sim/test_params.py``):

* ``A_p`` and ``I_p`` are chosen so that the paper's formulas reproduce its own
  table: ``m_pipe = rho_b A_p L_p = 28 054.5 kg`` and ``k_ds = E_p A_p / L_p =
  701.4 kN/m`` give ``A_p = 3.50681e-3 m^2``; ``J_pipe = rho_b I_p L_p = 97.5
  kg m^2`` gives ``I_p = 1.21875e-5 m^4`` and ``K = G_p I_p / L_p = 937.2
  N m/rad`` gives ``G_p = 76.898 GPa`` (steel).  The printed
  ``I_p = 1.23e-5`` is the rounded value.
* The fluid (added) mass ``m_f`` and the string damping ``C_ds`` do not scale
  with the pipe length (the paper gives no law for them).
* The drum brake ``T_fr = mu_p F_brake R_dw`` is Coulomb friction, regularised
  as ``T_fr tanh(w_dw / w_brake)`` with ``w_brake = 1e-4 rad/s`` (a stuck drum
  creeps at most ~7.5 um/s of block travel), see :mod:`drill_env.sim.dynamics`.
* ``Absorber.rigid`` is the rig without absorber, the bit rigid on the BHA:
  :meth:`RigParams.rig4dof` (the Kamel values) and :meth:`RigParams.thesis` (the
  2016 thesis's Table 4, compared there with this model's parameters and
  equations).

Validation (:func:`check_fields`, with :func:`drill_env.sim.options.check_real`, the
package's one check of a real-valued option): every ``float`` field is a real number
(``int``, ``float`` or a numpy real scalar; not ``bool``, strings or complex numbers),
finite, positive or non-negative as its subsystem requires, and the fields the scenarios
vary lie in the physical ranges :data:`drill_env.sim.options.PARAM_RANGES` (the rock and
bit options of :data:`drill_env.sim.options.OPTIONS`: ``eps``, ``sigma``, ``k_c``,
``l_n``, ``L_p``); the absorber's lowest realisable fractions ``K_frac_min``,
``C_frac_min`` lie in (0, 1].  An :class:`~drill_env.sim.options.OptionError` (a
``ValueError``) names the field, its unit and its range in one line.

Examples
--------
>>> from drill_env.sim.params import RigParams
>>> p = RigParams()
>>> round(p.k_ds / 1e3, 1), round(p.K, 1), round(p.m_a)
(701.4, 937.2, 50142)
>>> round(p.v_cd_for(120 * 3.141592653589793 / 30), 1)   # V_CD at 120 rpm
542.9
>>> deeper = p.replace(L_p=2000.0)            # a deeper well is one argument away
>>> round(deeper.k_ds / 1e3, 1)
350.7
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields

import numpy as np

from .options import PARAM_RANGES, OptionError, check_real

G_ACCEL = 9.81  # m/s^2, the paper's value


def _field_units(cls) -> dict:
    """Units of a parameter dataclass's fields, from the ``#: ... [unit]`` comments."""
    import inspect
    import re

    try:
        src = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    return {m.group(1): m.group(2) for m in
            re.finditer(r"^\s*(\w+)\s*:\s*\w+\s*=.*#:.*\[([^\]]*)\]", src, re.M)}


_UNITS: dict = {}


def check_fields(obj, positive: tuple[str, ...], nonnegative: tuple[str, ...] = ()) -> None:
    """Check the fields of a parameter dataclass: every ``float`` field is a finite real
    number (not bool/str/complex), the ``positive`` ones > 0, the ``nonnegative`` ones
    >= 0, those of :data:`PARAM_RANGES` within their range; an :class:`OptionError`
    names the field with its unit and range."""
    cls = type(obj)
    name = cls.__name__
    units = _UNITS.get(cls)
    if units is None:
        units = _UNITS[cls] = _field_units(cls)
    for f in fields(obj):
        if f.type not in ("float", float):
            continue
        unit = units.get(f.name, "")
        unit = "" if unit == "-" else unit
        lo, hi, lo_open = None, None, False
        if f.name in positive:
            lo, lo_open = 0.0, True
        elif f.name in nonnegative:
            lo = 0.0
        if f.name in PARAM_RANGES:
            lo, hi = PARAM_RANGES[f.name]
            lo_open = False
        v = check_real(f"{name}.{f.name}", getattr(obj, f.name), lo, hi, unit,
                       lo_open=lo_open)
        object.__setattr__(obj, f.name, v)


def check_current_limit(obj, name: str) -> None:
    """A drive's current limit field: ``None`` (no limit) or a finite number > 0 [A]."""
    v = getattr(obj, name)
    if v is not None:
        object.__setattr__(obj, name, check_real(f"{type(obj).__name__}.{name}", v, 0.0, None,
                                                 "A", lo_open=True))


@dataclass(frozen=True)
class Drawworks:
    """Drawworks DC motor, gearbox, drum, brake and drill line (hoisting system)."""

    L_c: float = 0.005  #: armature inductance [H]
    R_m: float = 0.001  #: armature resistance [Ohm]
    K_m: float = 6.0  #: motor constant [V s] = [N m / A]
    n_dw: float = 14.3  #: gearbox ratio [-]
    J_dw: float = 930.0  #: drum inertia [kg m^2]
    J_ms: float = 23.0  #: motor shaft inertia [kg m^2]
    R_dw: float = 1.05  #: drum radius [m]
    N_lines: float = 14.0  #: number of lines between crown and travelling block [-]
    mu_p: float = 0.3  #: brake-pad friction coefficient [-]
    F_brake: float = 130e3  #: brake force [N]
    E_s: float = 200e9  #: drill-line Young's modulus [Pa]
    D_line: float = 0.025  #: drill-line diameter [m]
    L_o: float = 20.0  #: initial drill-line length crown-to-block [m]
    w_brake: float = 1e-4  #: brake friction regularisation speed [rad/s]
    I_max_dw: float | None = None  #: drive current limit [A] (None: none; :func:`drill_env.sim.dynamics.current_limit`)
    tau_i_dw: float = 0.01  #: drive current-loop time constant at the limit [s]

    def __post_init__(self):
        check_fields(self, ("L_c", "R_m", "K_m", "n_dw", "J_dw", "J_ms", "R_dw", "N_lines",
                            "E_s", "D_line", "L_o", "w_brake", "tau_i_dw"), ("mu_p", "F_brake"))
        check_current_limit(self, "I_max_dw")


@dataclass(frozen=True)
class DrillString:
    """Drill pipe, BHA and bit masses/inertias; pipe properties set its stiffness."""

    m_top: float = 20_000.0  #: suspension (top) mass [kg]
    m_bha: float = 30_159.3  #: BHA mass [kg]
    m_f: float = 10_631.0  #: fluid (added) mass [kg]
    m_bit: float = 120.0  #: bit mass [kg]
    rho_b: float = 8000.0  #: string material density [kg/m^3]
    A_p: float = 3.50681e-3  #: drill-pipe cross-section [m^2]
    E_p: float = 200e9  #: drill-pipe Young's modulus [Pa]
    I_p: float = 1.21875e-5  #: drill-pipe polar moment of area [m^4]
    G_p: float = 7.6898e10  #: drill-pipe shear modulus [Pa]
    L_p: float = 1000.0  #: drill-pipe length [m]
    L_b: float = 200.0  #: BHA length [m] (informative; the lumped model uses masses)
    C_ds: float = 18_753.0  #: axial string damping [N s/m]
    J_bha: float = 102.5  #: BHA inertia [kg m^2]
    C_v: float = 3.75  #: torsional damping of fluid around the BHA [N m s]

    def __post_init__(self):
        check_fields(self, ("m_top", "m_bha", "m_bit", "rho_b", "A_p", "E_p", "I_p", "G_p",
                            "L_p", "L_b", "J_bha"), ("m_f", "C_ds", "C_v"))


@dataclass(frozen=True)
class RotaryTable:
    """Rotary-table DC motor, gearbox and table."""

    L_i: float = 0.005  #: armature inductance [H]
    R_mo: float = 0.001  #: armature resistance [Ohm]
    K_mo: float = 6.0  #: motor constant [V s]
    n_o: float = 7.2  #: gearbox ratio [-]
    J_rt: float = 930.0  #: table inertia [kg m^2]
    J_m: float = 23.0  #: motor shaft inertia [kg m^2]
    C_rt: float = 0.0  #: gearbox torsional damping [N m s]
    I_max_rt: float | None = None  #: drive current limit [A] (None: none; :func:`drill_env.sim.dynamics.current_limit`)
    tau_i_rt: float = 0.01  #: drive current-loop time constant at the limit [s]

    def __post_init__(self):
        check_fields(self, ("L_i", "R_mo", "K_mo", "n_o", "J_rt", "J_m", "tau_i_rt"), ("C_rt",))
        check_current_limit(self, "I_max_rt")


@dataclass(frozen=True)
class Bit:
    """PDC bit geometry and wear."""

    n_blades: float = 3.0  #: number of blades [-]
    R_b: float = 0.22  #: bit radius [m]
    l_n: float = 1.2e-3  #: wear-flat length per blade [m]
    zeta: float = 0.8  #: inclination of the cutting force on the cutting face [-]
    gamma: float = 1.3  #: spatial orientation of the wear flats [-]
    mu: float = 0.3  #: wear-flat/rock friction coefficient [-]

    def __post_init__(self):
        check_fields(self, ("n_blades", "R_b", "l_n", "zeta", "gamma"), ("mu",))
        if self.n_blades != int(self.n_blades):
            raise ValueError(f"Bit.n_blades must be a whole number, got {self.n_blades!r}")


@dataclass(frozen=True)
class Rock:
    """Rock (formation) properties of the Detournay-Defourny law."""

    eps: float = 45e6  #: intrinsic specific energy [Pa]
    sigma: float = 45e6  #: normal contact stress [Pa]
    k_c: float = 37.5e6  #: linear contact stiffness in phase I [N/m]

    def __post_init__(self):
        check_fields(self, ("eps", "sigma", "k_c"))


@dataclass(frozen=True)
class Absorber:
    """MRE-F axial absorber range (Table 1): 100 % values; actions are fractions.

    ``rigid=True`` removes the absorber: the bit is rigidly fixed to the BHA (the
    4-DOF rig of Eliyathamby 2016 and Kamel & Yigit 2014, see
    :meth:`RigParams.rig4dof`).  BHA and bit then move as the one mass ``m_a +
    m_bit``, the absorber force is replaced by the constraint force, and the
    absorber inputs ``K_mr``, ``C_mr`` are accepted and ignored (see
    :mod:`drill_env.sim.dynamics`).
    """

    K_mr_max: float = 7.54e9  #: stiffness at 100 % [N/m]
    C_mr_max: float = 5.13e4  #: damping at 100 % [N s/m]
    K_frac_min: float = 1e-5  #: lowest realisable stiffness fraction (0.001 %)
    C_frac_min: float = 1e-2  #: lowest realisable damping fraction (1 %)
    rigid: bool = False  #: no absorber: bit rigid on the BHA (the 4-DOF rig)

    def __post_init__(self):
        check_fields(self, ("K_mr_max", "C_mr_max", "K_frac_min", "C_frac_min"))
        for name in ("K_frac_min", "C_frac_min"):
            check_real(f"Absorber.{name}", getattr(self, name), 0.0, 1.0, lo_open=True)
        if not isinstance(self.rigid, (bool, np.bool_)):
            raise ValueError(f"Absorber.rigid must be True or False, got {self.rigid!r}")


@dataclass(frozen=True)
class Friction:
    """Smoothing of the bit-rock contact law.

    ``f(v) = 1 / (1 + exp(-(kv v + bv)))`` engages the wear-flat contact force
    when the bit moves down; ``f_w(w) = tanh(kw w + bw)`` is the smoothed sign of
    the bit speed.  The defaults are the paper's (decoded) constants
    ``kv = 20**4 s/m, bv = 1.5, kw = 70**3 s/rad, bw = 2``; the integrator treats
    them implicitly (see :mod:`drill_env.sim.dynamics`).
    """

    kv: float = 20.0**4  #: [s/m]
    bv: float = 1.5  #: [-]
    kw: float = 70.0**3  #: [s/rad]
    bw: float = 2.0  #: [-]
    #: 1: a blade moving backward does not cut (see :mod:`drill_env.sim.bitrock`); 0: as printed
    gate_cutting: float = 1.0

    def __post_init__(self):
        check_fields(self, ("kv", "kw"))
        if self.gate_cutting not in (0.0, 1.0):
            raise ValueError(f"Friction.gate_cutting must be 0 or 1, got {self.gate_cutting!r}")


_GROUPS = ("drawworks", "string", "rotary", "bit", "rock", "absorber", "friction")


@dataclass(frozen=True)
class RigParams:
    """All parameters of the rig, with derived quantities.

    Use :meth:`replace` with any field name of any group, e.g.
    ``RigParams().replace(L_p=2500.0, eps=60e6, l_n=2e-3)``.
    """

    drawworks: Drawworks = field(default_factory=Drawworks)
    string: DrillString = field(default_factory=DrillString)
    rotary: RotaryTable = field(default_factory=RotaryTable)
    bit: Bit = field(default_factory=Bit)
    rock: Rock = field(default_factory=Rock)
    absorber: Absorber = field(default_factory=Absorber)
    friction: Friction = field(default_factory=Friction)
    g: float = G_ACCEL  #: gravity [m/s^2]

    def __post_init__(self):
        check_fields(self, ("g",))

    # -- construction -------------------------------------------------------------
    @classmethod
    def rig4dof(cls, **changes) -> "RigParams":
        """The 4-DOF rig without absorber: the Kamel rig with the bit rigid on the BHA.

        This is the rig of Eliyathamby's 2016 thesis (and of Kamel & Yigit 2014),
        as a configuration of the main model (``Absorber.rigid = True``): drawworks,
        drill line, top mass, BHA + bit as one mass ``m_a + m_bit``, rotary table
        and bit torsion (four mechanical degrees of freedom: ``x_top, x_a, th,
        th_rt``, plus the hoisting and motor states).  Every other parameter is the
        Kamel 2025 table's; keywords change any of them (as :meth:`replace`).  It
        reproduces the main model with a very stiff, damped absorber
        (``tests/envs/test_rig4dof.py``).  :meth:`thesis` is the thesis's own
        parameter set.
        """
        return cls().replace(rigid=True, **changes)

    @classmethod
    def thesis(cls, **changes) -> "RigParams":
        """The 4-DOF rig with the parameters of Eliyathamby's 2016 thesis (Eliyathamby 2016).

        The thesis ("Dynamic analysis of stick-slip and bit bounce in oilwell
        drillstring") models the Kamel rig without absorber; this is
        :meth:`rig4dof` with its Table 4.  Keywords change any parameter.

        **Parameters.**  Table 4 has the Kamel 2025 value for every quantity it
        lists: ``C_v`` 3.75 N m s, ``C_ds`` 18 753 N s/m, ``D_o`` 25 mm, ``E_s = E_p``
        200 GPa, ``F_brake`` 130 kN, ``g`` 9.81, ``J_DW`` 930, ``J_ms`` 23, ``J_rt`` 930,
        ``J_m`` 23, ``J_BHA`` 102.5, ``J_pipe`` 97.5, ``J`` 135 kg m^2, ``K_m = K_mo`` 6 V s,
        ``k_ds`` 701.4 kN/m, ``K`` 937.2 N m/rad, ``L_p`` 1000 m, ``L_b`` 200 m, ``L_o``
        20 m, ``L_c`` 0.005 H, ``m_Top`` 20 000, ``m_f`` 10 631, ``m_BHA`` 30 159.3,
        ``m_pipe`` 28 054.5, ``m_a`` 50 142 kg, ``n`` 3, ``n_DW`` 14.3, ``N`` 14, ``n_o``
        7.2, ``R_b`` 0.22 m, ``R_DW`` 1.05 m, ``R_m = R_mo`` 0.001 Ohm, ``gamma`` 1.3,
        ``eps`` 45 MPa, ``zeta`` 0.8, ``l_n`` 1.2 mm, ``mu`` 0.3, ``mu_p`` 0.3, ``rho_b``
        8000 kg/m^3, ``sigma`` 45 MPa (and the mud density ``rho_f`` 1500 kg/m^3,
        which the lumped model does not use: ``m_f`` is given).  The one
        difference is the wear-flat length: its eq. (23) has ``l = l_n`` for the
        whole bit where Kamel (and this model) have ``l = n l_n``; this set takes
        it as printed, ``l = 1.2 mm``, i.e. ``l_n = 0.4 mm`` per blade here
        (``WOB_f* = R_b sigma l`` = 11.9 kN instead of 35.6 kN, ``d*`` = 0.32 mm
        instead of 0.95 mm).  Should the ``n`` be a loss of the text extraction,
        :meth:`rig4dof` is the thesis rig.

        Not in the thesis (Kamel's value kept): ``k_c`` (named, but its law has no
        phase I), ``L_i`` (only ``L_c`` is listed), ``C_rt`` (named, not given), the
        bit mass (the thesis lumps the bit into ``m_a``; ``m_bit`` = 120 kg stays in
        the lump, 0.24 % more moving mass, since ``DrillString`` needs ``m_bit > 0``),
        the smoothing of ``f(v)``, ``f_w(w)`` (its law has none), the brake
        regularisation ``w_brake``, the absorber (unused), the feed ``V_d`` (not
        given) and the table speed (its figures say 120 and 180 "rad/s": read as
        rpm, since 120 rad/s would need ``V_CD`` = 5.2 kV).

        **Equations.**  Where the thesis's differ, the Kamel model's are used:

        * drill line: its ``F_hook = N K_s (x_top - x_DL / N)``, ``K_s = E_s A / L``,
          ``L = L_o + x_DL / N`` with ``x_DL' = theta_DW' R_DW / N`` (eqs. 4-9) lowers
          the block ``N`` times slower than its own drum speed ``W_dd = N V_d / R_DW``
          does; Kamel's ``F_hook = K_s (x_top - th_dw R_dw / N)``, ``K_s = N E_s A / L``
          is consistent with it;
        * drum: eq. (1) has ``T_fr`` on both sides (a typo): ``J_dw,eff w_dw' = T_L +
          n_dw K_m I - T_fr``, the brake as Coulomb friction;
        * motors: its ``I = V_c / R_m``, ``I_m = V_CD / R_m`` are stall currents (no
          back-EMF, 8 kA); the armature dynamics ``L_c I' = V_c - R_m I - K_m n_dw
          w_dw`` (and the table's) are kept.  Its ``V_c = K_m n_DW W_dd``, ``W_dd = N
          V_d / R_DW`` (eq. 12) is the formula used here for the drawworks voltage
          (8.01 V at 7 mm/s; Kamel's table prints 7.42 V);
        * torsion: eq. (16) and the matrix form (19) put ``+TOB`` on the bit (a sign
          slip: the rock would drive the bit); ``-TOB``.  Eq. (19) also drops ``g``
          from ``m_Top g - F_hook`` (eq. 13 has it);
        * bit-rock: its law is phase II only (``WOB_f = R_b sigma l``, ``TOB_f = gamma
          mu R_b WOB_f / 2``, no contact switch, no sign of the speed), with ``d = n
          d_n`` and no delay written; the Kamel-Yigit law of :mod:`drill_env.sim.bitrock`
          (phases I/II, smoothing, regenerative delay) is used;
        * start: its hanging state (eq. 5, ``X_Top = (m_a + m_Top) g / K_s``, ``X_a =
          X_Top + m_a g / k_ds``) is :func:`drill_env.sim.simulator.hanging_state` (bit in
          the lump); its runs start on bottom, the scenarios here the Kamel way
          (hanging, lowered by the ``tanh`` ramp).  It integrates by Runge-Kutta.

        **Its findings** (``tests/envs/test_rig4dof.py``): at 120 (rpm) the bit bounces
        on the formation at first, then sticks and slips; at 180 the vibration is
        reduced.  Both parameter sets do that at 7 mm/s (the thesis's magnitudes --
        a steady bit velocity of 0.4 mm/s, a depth of cut up to 35 mm -- fit
        neither its feed nor its parameters and are not compared).
        """
        return cls.rig4dof(l_n=1.2e-3 / 3.0).replace(**changes)

    def replace(self, **changes) -> "RigParams":
        """Return a copy with fields of any group replaced (validated)."""
        groups = {name: {} for name in _GROUPS}
        top = {}
        for key, val in changes.items():
            for gname in _GROUPS:
                if key in {f.name for f in fields(getattr(self, gname))}:
                    groups[gname][key] = val
                    break
            else:
                if key in ("g",) + _GROUPS:
                    top[key] = val
                else:
                    raise OptionError(f"unknown rig parameter {key!r}")
        for key, val in top.items():
            want = type(getattr(self, key))
            if key in _GROUPS and not isinstance(val, want):
                raise OptionError(f"{key} must be a {want.__name__}, got {type(val).__name__}")
        new = {g: dataclasses.replace(getattr(self, g), **kw) for g, kw in groups.items() if kw}
        return dataclasses.replace(self, **new, **top)

    def __getattr__(self, name):
        # flat read access to group fields: p.L_p, p.eps, ...
        if name.startswith("_") or name in _GROUPS:
            raise AttributeError(name)
        for gname in _GROUPS:
            grp = object.__getattribute__(self, gname)
            if name in grp.__dataclass_fields__:
                return getattr(grp, name)
        raise AttributeError(f"RigParams has no parameter {name!r}")

    # -- derived quantities -------------------------------------------------------
    @property
    def m_pipe(self) -> float:
        """Drill-pipe mass ``rho_b A_p L_p`` [kg]."""
        s = self.string
        return s.rho_b * s.A_p * s.L_p

    @property
    def J_pipe(self) -> float:
        """Drill-pipe inertia ``rho_b I_p L_p`` [kg m^2]."""
        s = self.string
        return s.rho_b * s.I_p * s.L_p

    @property
    def m_a(self) -> float:
        """Lumped BHA + pipe mass ``m_BHA + m_f + m_pipe/3`` [kg]."""
        return self.string.m_bha + self.string.m_f + self.m_pipe / 3.0

    @property
    def J(self) -> float:
        """Lumped bit/BHA inertia ``J_BHA + J_pipe/3`` [kg m^2]."""
        return self.string.J_bha + self.J_pipe / 3.0

    @property
    def k_ds(self) -> float:
        """Axial pipe stiffness ``E_p A_p / L_p`` [N/m]."""
        s = self.string
        return s.E_p * s.A_p / s.L_p

    @property
    def K(self) -> float:
        """Torsional pipe stiffness ``G_p I_p / L_p`` [N m/rad]."""
        s = self.string
        return s.G_p * s.I_p / s.L_p

    @property
    def A_line(self) -> float:
        """Drill-line cross-section [m^2]."""
        return math.pi * self.drawworks.D_line * self.drawworks.D_line / 4.0

    def k_line(self, L: float | None = None) -> float:
        """Drill-line stiffness ``N E_s A / L`` for line length ``L`` [N/m] (default ``L_o``)."""
        d = self.drawworks
        L = d.L_o if L is None else L
        if not L > 0:
            raise ValueError(f"drill-line length must be > 0, got {L!r}")
        return d.N_lines * d.E_s * self.A_line / L

    @property
    def J_dw_eff(self) -> float:
        """Drum + reflected motor inertia ``J_dw + n_dw^2 J_ms`` [kg m^2]."""
        d = self.drawworks
        return d.J_dw + d.n_dw * d.n_dw * d.J_ms

    @property
    def J_rt_eff(self) -> float:
        """Table + reflected motor inertia ``J_rt + n_o^2 J_m`` [kg m^2]."""
        r = self.rotary
        return r.J_rt + r.n_o * r.n_o * r.J_m

    @property
    def T_fr(self) -> float:
        """Kinetic brake torque ``mu_p F_brake R_dw`` [N m]."""
        d = self.drawworks
        return d.mu_p * d.F_brake * d.R_dw

    @property
    def wear_length(self) -> float:
        """Total wear-flat length ``l = n l_n`` [m]."""
        return self.bit.n_blades * self.bit.l_n

    @property
    def d_star(self) -> float:
        """Critical depth of cut ``R_b sigma l / k_c`` [m] (phase I -> II)."""
        return self.bit.R_b * self.rock.sigma * self.wear_length / self.rock.k_c

    @property
    def blade_angle(self) -> float:
        """Angular spacing of the blades ``2 pi / n`` [rad]."""
        return 2.0 * math.pi / self.bit.n_blades

    @property
    def total_weight(self) -> float:
        """Weight carried by the hook when hanging ``(m_top + m_a + m_bit) g`` [N]."""
        return (self.string.m_top + self.m_a + self.string.m_bit) * self.g

    def v_cd_for(self, wd: float) -> float:
        """Rotary-table voltage for table speed ``wd`` [rad/s]: ``K_mo n_o wd`` [V]."""
        return self.rotary.K_mo * self.rotary.n_o * wd

    def v_c_for(self, vd: float) -> float:
        """Drawworks voltage for top feed ``vd`` [m/s]: ``K_m n_dw N vd / R_dw`` [V]."""
        d = self.drawworks
        return d.K_m * d.n_dw * d.N_lines * vd / d.R_dw

    def k_mr(self, frac: float) -> float:
        """Absorber stiffness [N/m] for a fraction of its 100 % value."""
        return frac * self.absorber.K_mr_max

    def c_mr(self, frac: float) -> float:
        """Absorber damping [N s/m] for a fraction of its 100 % value."""
        return frac * self.absorber.C_mr_max

    def to_array(self) -> np.ndarray:
        """Pack into the flat float64 vector the numba kernels read (see ``P_*`` indices)."""
        a = np.empty(NP, dtype=np.float64)
        d, s, r, b, k, fr = (self.drawworks, self.string, self.rotary, self.bit, self.rock,
                             self.friction)
        a[P_LC], a[P_RM], a[P_KM], a[P_NDW] = d.L_c, d.R_m, d.K_m, d.n_dw
        a[P_JDW], a[P_RDW], a[P_NL], a[P_TFR] = self.J_dw_eff, d.R_dw, d.N_lines, self.T_fr
        a[P_ESA], a[P_LO], a[P_WBR] = d.N_lines * d.E_s * self.A_line, d.L_o, d.w_brake
        a[P_MTOP], a[P_MA], a[P_MBIT] = s.m_top, self.m_a, s.m_bit
        a[P_KDS], a[P_CDS], a[P_G] = self.k_ds, s.C_ds, self.g
        a[P_LI], a[P_RMO], a[P_KMO], a[P_NO] = r.L_i, r.R_mo, r.K_mo, r.n_o
        a[P_JRT], a[P_CRT] = self.J_rt_eff, r.C_rt
        a[P_J], a[P_CV], a[P_K] = self.J, s.C_v, self.K
        a[P_N], a[P_RB], a[P_WL], a[P_ZETA] = b.n_blades, b.R_b, self.wear_length, b.zeta
        a[P_GAMMA], a[P_MU] = b.gamma, b.mu
        a[P_EPS], a[P_SIGMA], a[P_KC] = k.eps, k.sigma, k.k_c
        a[P_KV], a[P_BV], a[P_KW], a[P_BW] = fr.kv, fr.bv, fr.kw, fr.bw
        a[P_GATE] = fr.gate_cutting
        a[P_RIGID] = 1.0 if self.absorber.rigid else 0.0
        a[P_IMDW] = math.inf if d.I_max_dw is None else d.I_max_dw
        a[P_TIDW] = d.tau_i_dw
        a[P_IMRT] = math.inf if r.I_max_rt is None else r.I_max_rt
        a[P_TIRT] = r.tau_i_rt
        return a


# Indices of the packed parameter vector (kept beside to_array, the only writer).
(P_LC, P_RM, P_KM, P_NDW, P_JDW, P_RDW, P_NL, P_TFR, P_ESA, P_LO, P_WBR,
 P_MTOP, P_MA, P_MBIT, P_KDS, P_CDS, P_G,
 P_LI, P_RMO, P_KMO, P_NO, P_JRT, P_CRT, P_J, P_CV, P_K,
 P_N, P_RB, P_WL, P_ZETA, P_GAMMA, P_MU, P_EPS, P_SIGMA, P_KC,
 P_KV, P_BV, P_KW, P_BW, P_GATE, P_RIGID,
 P_IMDW, P_TIDW, P_IMRT, P_TIRT) = range(45)
NP = 45
