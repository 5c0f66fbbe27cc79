"""The option table and the checks: every bounded option of the package is checked here.

:data:`OPTIONS` is the one table of the scenario and reset options (name, range, unit,
the factor to SI and what the option sets); :func:`check_option` is the one check of a
value of it, read by :meth:`drill_env.sim.simulator.Scenario.paper`, by the checks of
:class:`~drill_env.sim.simulator.Scenario`'s fields (:func:`check_scenario`) and by the
environment's reset (:class:`drill_env.task.rig.DrillCore`); :func:`bounds_table`
renders the table for the documentation.  :func:`check_real`, :func:`check_int` and
:func:`check_array` check every other real-valued argument; an :class:`OptionError` (a
``ValueError``) names the option, its unit and its range in one line.

Examples
--------
>>> from drill_env.sim.options import OPTIONS, check_option
>>> OPTIONS["wd_rpm"].range, OPTIONS["wd_rpm"].unit
((10.0, 400.0), 'rpm')
>>> check_option("wd_rpm", 500)
Traceback (most recent call last):
...
drill_env.sim.options.OptionError: wd_rpm must be in [10, 400] rpm, got 500
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass

import numpy as np

__all__ = ["OptionError", "check_real", "check_int", "check_array", "range_text", "Option",
           "OPTIONS", "SCENARIO_OPTIONS", "PARAM_RANGES", "RPM", "check_option",
           "scenario_fields", "check_scenario", "bounds_table"]

RPM = math.pi / 30.0  #: rad/s per rpm


class OptionError(ValueError):
    """An invalid option, argument or parameter value.  The message is one line naming
    the option, its unit and its valid range (``check_real``, ``check_int``)."""



def _short(value) -> str:
    r = repr(value).replace("\n", " ")
    return r if len(r) <= 60 else r[:57] + "..."


def _num(x: float) -> str:
    return "inf" if x == math.inf else ("-inf" if x == -math.inf else f"{x:g}")


def range_text(lo=None, hi=None, unit: str = "", lo_open: bool = False,
               hi_open: bool = False) -> str:
    """``"in [lo, hi] unit"`` (open ends as parentheses; ``None``: unbounded)."""
    lo = -math.inf if lo is None else lo
    hi = math.inf if hi is None else hi
    text = (f"in {'(' if lo_open or lo == -math.inf else '['}{_num(lo)}, {_num(hi)}"
            f"{')' if hi_open or hi == math.inf else ']'}")
    return f"{text} {unit}" if unit else text


def _real(name: str, value, what) -> float:
    """``value`` as a float if it is a real number (int, float, numpy real scalar or
    0-d array; not bool, str, complex, masked); ``OptionError`` naming ``name``
    (``what``: the range text, or a callable making it)."""
    if type(value) is float or (type(value) is int and -2**1023 < value < 2**1023):
        v = float(value)  # the common case, fast
        if math.isfinite(v):
            return v
    what = what() if callable(what) else what
    if isinstance(value, np.ndarray) and value.ndim == 0 and not np.ma.isMaskedArray(value):
        value = value[()]
    if (isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.integer,
                                                                       np.floating))
            or value is np.ma.masked):
        raise OptionError(f"{name} must be a real number {what}, got {_short(value)} "
                          f"({type(value).__name__})")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise OptionError(f"{name} must be a real number {what}, got {_short(value)}") from None
    if not math.isfinite(v):
        raise OptionError(f"{name} must be a finite number {what}, got {_short(value)}")
    return v


def check_real(name: str, value, lo=None, hi=None, unit: str = "", *, lo_open: bool = False,
               hi_open: bool = False) -> float:
    """The one check of a real-valued option: ``value`` as a finite float within
    ``[lo, hi]`` (``lo_open``/``hi_open``: excluded; ``None``: unbounded), else an
    :class:`OptionError` (a ``ValueError``) naming ``name``, its ``unit`` and range in one
    line.  Accepts ``int``, ``float`` and numpy real scalars; rejects ``bool``,
    strings, complex numbers, masked values, NaN and inf."""
    def what():
        return range_text(lo, hi, unit, lo_open, hi_open)

    v = _real(name, value, what)
    if ((lo is not None and (v < lo or (lo_open and v == lo)))
            or (hi is not None and (v > hi or (hi_open and v == hi)))):
        raise OptionError(f"{name} must be {what()}, got {_short(value)}")
    return v


def check_int(name: str, value, lo=None, hi=None, unit: str = "") -> int:
    """:func:`check_real` for a whole number (an ``int``, a numpy integer or an integral
    float); returns an ``int``."""
    def what():
        return range_text(lo, hi, unit)

    v = _real(name, value, what)
    if v != int(v) or (lo is not None and v < lo) or (hi is not None and v > hi):
        raise OptionError(f"{name} must be a whole number {what()}, got {_short(value)}")
    return int(v)


def check_array(name: str, value, shape=None, what: str = "") -> np.ndarray:
    """``value`` as a float64 array (of ``shape`` if given): real numbers of an integer
    or float dtype (not bool, complex, strings, objects, a masked array), all finite;
    :class:`OptionError` naming ``name`` otherwise (``what``: the expected value)."""
    if (type(value) is np.ndarray and value.dtype.kind == "f"
            and (shape is None or value.shape == tuple(shape))):
        # the common case (an action from a policy), without the general path's
        # conversions and warning filters: the same checks, the same result
        a = value.astype(np.float64)
        if np.isfinite(a).all():
            return a
    what = what or (f"a real-valued array of shape {shape}" if shape is not None
                    else "real numbers")
    if np.ma.isMaskedArray(value):
        raise OptionError(f"{name} must be {what}, got a masked array")
    try:
        with warnings.catch_warnings():  # masked elements of a list: NaN, refused below
            warnings.simplefilter("ignore")
            raw = np.asarray(value)
    except (TypeError, ValueError):
        raise OptionError(f"{name} must be {what}, got {_short(value)}") from None
    if raw.dtype.kind not in "iuf":
        raise OptionError(f"{name} must be {what}, got dtype {raw.dtype} ({_short(value)})")
    a = raw.astype(np.float64)
    if shape is not None and a.shape != tuple(shape):
        raise OptionError(f"{name} must have shape {tuple(shape)}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise OptionError(f"{name} must be finite (no NaN or inf), got {_short(value)}")
    return a


# -- the option table ---------------------------------------------------------------
@dataclass(frozen=True)
class Option:
    """One option: ``name`` in ``unit``, valid in ``[lo, hi]``, what it sets.

    ``lo`` may name a field of :class:`~drill_env.sim.params.Absorber` (a device
    option's lowest realisable fraction: the range is ``100 * that .. hi`` of the rig
    at hand).  The option sets the :class:`~drill_env.sim.simulator.Scenario` field
    ``field`` or the :class:`~drill_env.sim.params.RigParams` field ``param`` (None:
    neither, e.g. a reset's ``settle_s``) to ``value * si / per`` in SI units
    ``si_unit`` (``per``: 100 for percentages, a division so the values are the
    paper's ``pct / 100`` to the bit)."""

    name: str
    unit: str
    lo: float | str
    hi: float
    what: str
    field: str | None = None
    param: str | None = None
    si: float = 1.0
    per: float = 1.0
    si_unit: str = ""

    @property
    def range(self) -> tuple:
        """``(lo, hi)`` in the option's unit (a device option's ``lo``: the field name)."""
        return (self.lo, self.hi)

    @property
    def help(self) -> str:
        """``"what [unit]"``, a one-line description."""
        return f"{self.what} [{self.unit}]"

    def to_si(self, value: float) -> float:
        """``value`` [unit] in SI (``value * si / per``)."""
        return value * self.si / self.per

    def from_si(self, value: float) -> float:
        """An SI ``value`` in the option's unit (``value * per / si``)."""
        return value * self.per / self.si


#: Physical ranges [SI] of the rig parameters the scenarios vary
#: (:func:`drill_env.sim.params.check_fields` checks the fields against them).
PARAM_RANGES = {"eps": (1e6, 1e9), "sigma": (1e6, 1e9), "k_c": (1e5, 1e10),
                "l_n": (1e-5, 2e-2), "L_p": (10.0, 1e4)}
ROCK_GAP_MAX = 10.0  #: largest initial bit-to-rock distance of a hanging start [m]
SETTLE_MAX_S = 3600.0  #: longest settling time [s]


def _param(name: str, param: str, si: float, unit: str, what: str) -> Option:
    lo, hi = PARAM_RANGES[param]
    return Option(name, unit, lo / si, hi / si, what, param=param, si=si)


#: The scenario and reset options, by name (the reset's scenario options are
#: :data:`SCENARIO_OPTIONS`; ``rock_gap`` is a :class:`~drill_env.sim.simulator.Scenario`
#: field only, ``settle_s`` a reset option only).
OPTIONS = {o.name: o for o in (
    Option("wd_rpm", "rpm", 10.0, 400.0, "table-speed set-point", field="wd", si=RPM,
           si_unit="rad/s"),
    Option("vd_mm_s", "mm/s", 0.5, 30.0, "feed set-point", field="vd", si=1e-3,
           si_unit="m/s"),
    Option("kmr_pct", "%", "K_frac_min", 100.0,
           "absorber stiffness at the start (100 % = 7.54e9 N/m)", field="k_frac", per=100.0),
    Option("cmr_pct", "%", "C_frac_min", 100.0,
           "absorber damping at the start (100 % = 5.13e4 N s/m)", field="c_frac", per=100.0),
    _param("eps_mpa", "eps", 1e6, "MPa", "rock intrinsic specific energy"),
    _param("sigma_mpa", "sigma", 1e6, "MPa", "rock contact stress"),
    _param("kc_mn_m", "k_c", 1e6, "MN/m", "rock contact stiffness"),
    _param("ln_mm", "l_n", 1e-3, "mm", "bit wear-flat length per blade"),
    _param("lp_m", "L_p", 1.0, "m", "drill-pipe length"),
    Option("rock_gap", "m", 0.0, ROCK_GAP_MAX, "initial bit-to-rock distance when hanging",
           field="rock_gap", si_unit="m"),
    Option("settle_s", "s", 0.0, SETTLE_MAX_S, "settling time of an equilibrium start"),
)}
#: the options a reset sets the scenario with (paper units), in order
SCENARIO_OPTIONS = {k: o for k, o in OPTIONS.items()
                    if o.param is not None or o.field in ("wd", "vd", "k_frac", "c_frac")}
_TIGHT = 1.0 + 1e-12  # rounding of the unit conversions (the Scenario's SI ranges)


def check_option(name: str, value, params=None, *, label: str | None = None) -> float:
    """``value`` of option ``name`` (:data:`OPTIONS`) as a float within its range, else an
    :class:`OptionError` naming ``label`` (default ``name``), the unit and the range.

    A device option's range is that of ``params.absorber`` (``params``: a
    :class:`~drill_env.sim.params.RigParams`, default the paper's rig); a value below its
    lowest fraction by rounding only is raised to it."""
    opt = OPTIONS.get(name) if isinstance(name, str) else None
    if opt is None:
        raise OptionError(f"unknown option {name!r}; known: {sorted(OPTIONS)}")
    label = name if label is None else label
    if not isinstance(opt.lo, str):
        return check_real(label, value, opt.lo, opt.hi, opt.unit)
    if params is None:
        from .params import RigParams

        params = RigParams()
    lo = 100.0 * getattr(params.absorber, opt.lo)
    # the device minimum, to rounding (shown as lo: 6 significant digits)
    return max(check_real(label, value, lo * (1 - 1e-12), opt.hi, opt.unit), lo)


def scenario_fields(values: dict, params) -> dict:
    """The :class:`~drill_env.sim.simulator.Scenario` keywords (SI) of scenario option
    ``values`` (paper units, each checked by :func:`check_option`) over the rig
    ``params``: ``wd, vd, k_frac, c_frac`` and ``params`` with the rig options applied."""
    out, changes = {}, {}
    for k, v in values.items():
        opt = SCENARIO_OPTIONS.get(k)
        if opt is None:
            raise OptionError(f"unknown scenario option {k!r}; known: {sorted(SCENARIO_OPTIONS)}")
        if opt.param is not None:
            changes[opt.param] = opt.to_si(check_option(k, v))
    if changes:
        params = params.replace(**changes)
    for k, v in values.items():
        opt = SCENARIO_OPTIONS[k]
        if opt.field is not None:
            out[opt.field] = opt.to_si(check_option(k, v, params))
    out["params"] = params
    return out


def check_scenario(sc) -> None:
    """Check (and set as floats) the fields of the frozen Scenario ``sc`` against the
    table's ranges in SI (an :class:`OptionError` naming ``Scenario.<field>``); its
    ``__post_init__``."""
    from .params import RigParams

    if not isinstance(sc.params, RigParams):
        raise OptionError(f"Scenario.params must be a RigParams, got "
                          f"{type(sc.params).__name__}")
    a = sc.params.absorber
    for opt in _FIELD_OPTIONS:
        if isinstance(opt.lo, str):
            lo, hi = getattr(a, opt.lo) / _TIGHT, opt.to_si(opt.hi)
        elif opt.si == 1.0 and opt.per == 1.0:
            lo, hi = opt.lo, opt.hi
        else:
            lo, hi = opt.to_si(opt.lo) / _TIGHT, opt.to_si(opt.hi) * _TIGHT
        name = opt.field
        object.__setattr__(sc, name, check_real(f"Scenario.{name}", getattr(sc, name), lo, hi,
                                                opt.si_unit))


_FIELD_OPTIONS = tuple(o for o in OPTIONS.values() if o.field is not None)


def _text(x) -> str:
    if isinstance(x, str):
        return f"`100 {x}`"
    return f"{x:,g}".replace(",", " ") if abs(x) >= 1e4 else f"{x:g}"


def bounds_table(names=None, *, header: bool = True, what: bool = True) -> str:
    """Markdown rows ``| option | range | unit | what |`` of the options ``names``
    (default: every option of :data:`OPTIONS`), generated from the table (``header``:
    with the header rows; ``what``: with the description column)."""
    from .params import RigParams

    a = RigParams().absorber
    rows = (["| option | range | unit | what |", "|---|---|---|---|"] if what else
            ["| option | range | unit |", "|---|---|---|"]) if header else []
    for k in (OPTIONS if names is None else names):
        o = OPTIONS[k]
        rng = f"{_text(o.lo)} .. {_text(o.hi)}"
        if isinstance(o.lo, str):
            rng += (f" (the device range of `RigParams.absorber`; the paper's rig: "
                    f"{_text(100.0 * getattr(a, o.lo))} .. {_text(o.hi)})")
        rows.append(f"| `{o.name}` | {rng} | {o.unit} |" + (f" {o.what} |" if what else ""))
    return "\n".join(rows)
