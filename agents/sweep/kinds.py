"""What one point of a sweep runs: the kinds of point (``simulate``, ``episode``,
``linear``, ``growth``; see :mod:`agents.sweep`), each with its parameters and their
checks, its result columns and its function, and :func:`run_point`, which runs one
point in this process (the unit of every backend).

Every point is a pure function of its parameters: a fresh simulator or env, no shared
state, so its numbers do not depend on where or in which order it runs.
"""

from __future__ import annotations

import math
import sys
import time
import traceback
from dataclasses import dataclass
from typing import Any, Callable, Iterable

import numpy as np

from agents.bench.protocol import SCENARIO_KEYS  # the benchmark's scenario options, in order

#: every kind's last columns: the point's wall and CPU time [s] (its simulation, not
#: the process's start or warm-up), its status and error message
TAIL = {"wall_s": float, "cpu_s": float, "status": str, "error": str}


class SpecError(ValueError):
    """A sweep spec that cannot be run (unknown key, bad value or range...)."""


class SweepError(RuntimeError):
    """A sweep that cannot run (a table of another spec, no Ray, a dead pool...)."""

# -- parameters ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Param:
    """One parameter of a kind: its default (``None``: the rig's own value;
    :data:`REQUIRED`: no default), a check returning the normalised value (raising
    ``ValueError`` with a message), its column type and a description."""

    default: Any
    check: Callable[[Any], Any]
    type: type
    help: str


REQUIRED = object()  #: the default of a parameter every spec must set


def _as_float(v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ValueError(f"must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"must be finite, got {v!r}")
    return v


def _range(lo: float | None = None, hi: float | None = None, lo_open: bool = True):
    """A check: a finite number in ``(lo, hi]`` (``[lo, hi]`` with ``lo_open=False``)."""
    def check(v):
        v = _as_float(v)
        if lo is not None and (v <= lo if lo_open else v < lo) or hi is not None and v > hi:
            left = "(" if lo_open else "["
            raise ValueError(f"must be in {left}{'-inf' if lo is None else f'{lo:g}'}, "
                             f"{'inf' if hi is None else f'{hi:g}'}], got {v:g}")
        return v
    return check


_RIG = []


def _rig():
    """The default rig (frozen: built once per process, for the option checks)."""
    if not _RIG:
        from drill_env.sim.params import RigParams

        _RIG.append(RigParams())
    return _RIG[0]


def _scenario_check(name: str):
    def check(v):
        if v is None:
            return None
        from drill_env.sim.options import check_option

        return check_option(name, _as_float(v), _rig())
    return check


def _integer(lo: int):
    def check(v):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise ValueError(f"must be an integer, got {v!r}")
        if v < lo:
            raise ValueError(f"must be >= {lo}, got {v}")
        return int(v)
    return check


def _flag(v) -> bool:
    if not isinstance(v, (bool, np.bool_)):
        raise ValueError(f"must be true or false, got {v!r}")
    return bool(v)


def _controller(v) -> str:
    from agents.controllers import registry

    if not isinstance(v, str):
        raise ValueError(f"must be a controller name, got {v!r}")
    if v not in registry.REGISTRY:
        registry.discover_policies()
    if v not in registry.REGISTRY:
        raise ValueError(f"unknown controller {v!r}; registered: "
                         + ", ".join(registry.REGISTRY))
    return v


def _scenario_params() -> dict[str, Param]:
    """The scenario options: the paper's critical point, the rig's rock and bit."""
    from drill_env.sim.options import SCENARIO_OPTIONS

    d = {"wd_rpm": 120.0, "vd_mm_s": 7.0, "kmr_pct": 100.0, "cmr_pct": 100.0}
    return {k: Param(d.get(k), _scenario_check(k), float, SCENARIO_OPTIONS[k].help)
            for k in SCENARIO_KEYS}


def scenario_of(p: dict):
    """The :class:`~drill_env.sim.simulator.Scenario` of a point's scenario parameters
    (``None``: the rig's value), in the units of :data:`drill_env.sim.options.SCENARIO_OPTIONS`."""
    from drill_env.sim.options import scenario_fields
    from drill_env.sim.params import RigParams
    from drill_env.sim.simulator import Scenario

    return Scenario(**scenario_fields({k: p[k] for k in SCENARIO_KEYS if p.get(k) is not None},
                                      RigParams()))


# -- the kinds of point --------------------------------------------------------------------
@dataclass(frozen=True)
class Kind:
    """What one point runs: its parameters, its result columns and the function."""

    name: str
    params: dict[str, Param]
    metrics: dict[str, type]
    run: Callable[[dict], dict]
    description: str
    primary: str  #: the metric the summary ranks by (lower is better)
    checks: Callable[[dict], None] = lambda p: None  #: cross-parameter checks
    warm: Callable[[], None] = lambda: None  #: once per process, before the first point

    @property
    def columns(self) -> dict[str, type]:
        return {"point": int, "key": str, "seed": int, **{k: v.type for k, v in
                                                          self.params.items()},
                **self.metrics, **TAIL}


def _warm_simulator() -> None:
    """Load (or compile) the numba kernels, so that a point's ``wall_s`` times its own
    simulation only.  Nothing here touches the physics of a point."""
    from drill_env.sim.simulator import Scenario, Simulator

    sim = Simulator(Scenario.paper())
    sim.reset_hanging()
    sim.run(1e-3, sample_dt=1e-3)


def _warm_episode() -> None:
    """The simulator's kernels, the env's (compiled per process) and the imports."""
    from agents.controllers import registry

    _warm_simulator()
    env = registry.make_env("open_loop", episode_s=0.05)
    env.reset(seed=0)
    env.step(env.action_space.sample() * 0.0)
    env.close()


def _warm_linear() -> None:
    """The imports of the linear model (python-control, scipy)."""
    import drill_env.analysis.linear  # noqa: F401


SIM_METRICS = ("si_bha", "si_bit", "rms_w", "rms_v_bha", "rms_v_bit", "ssi",
               "stick_fraction", "stick_period_s", "off_bottom_fraction", "rop_mm_s",
               "mse_mpa", "energy_per_m_mj")


def run_simulate(p: dict) -> dict:
    """A ``simulate`` point: the paper's start from the hanging string to ``t_end``
    [s]; the metrics of :func:`drill_env.sim.simulator.summarize` over
    ``[window_start, t_end]``, or NaN and ``status="diverged"`` (``diverged_at_s``)."""
    from drill_env.sim.simulator import SimulationDiverged, Simulator, summarize

    sc = scenario_of(p)
    sim = Simulator(sc, dt=p["dt"], tol=p["tol"])
    sim.reset_hanging()
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        rec = sim.run(p["t_end"], sample_dt=p["sample_dt"])
    except SimulationDiverged as exc:
        row = {m: math.nan for m in SIM_METRICS}
        row.update(status="diverged", diverged_at_s=float(exc.t))
    else:
        s = summarize(rec, sc, p["window_start"], alpha=p["alpha"])
        row = {m: float(s[m]) for m in SIM_METRICS}
        row.update(status="ok", diverged_at_s=math.nan)
    row["wall_s"], row["cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
    row["steps_accepted"], row["steps_rejected"] = (int(n) for n in sim.steps)
    return row


def _check_window(p: dict) -> None:
    if p["t_end"] <= p["window_start"]:
        raise ValueError(f"t_end ({p['t_end']:g}) must be greater than window_start "
                         f"({p['window_start']:g})")
    if p["sample_dt"] > (p["t_end"] - p["window_start"]) / 2:
        raise ValueError(f"sample_dt ({p['sample_dt']:g}) must leave at least two samples "
                         "in the window")


def _step_params(dt: float | None = None, tol: float | None = None) -> dict[str, Param]:
    from drill_env.sim.simulator import DEFAULT_DT, DEFAULT_TOL

    return {"dt": Param(dt or DEFAULT_DT, _range(0.0, 0.01), float,
                        "largest integrator step [s]"),
            "tol": Param(tol or DEFAULT_TOL, _range(1e-12, 0.1, lo_open=False), float,
                         "local error tolerance")}


def _simulate_kind() -> Kind:
    return Kind(
        "simulate",
        {**_scenario_params(),
         "t_end": Param(150.0, _range(0.0, 86_400.0), float, "simulated time [s]"),
         "window_start": Param(60.0, _range(0.0, lo_open=False), float,
                               "start of the metrics window [s]"),
         "alpha": Param(0.5, _range(0.0, 1.0, lo_open=False), float,
                        "SI weight of the torsional term"),
         "sample_dt": Param(0.01, _range(1e-5, 1.0, lo_open=False), float,
                            "recording interval [s]"),
         **_step_params()},
        {**{m: float for m in SIM_METRICS}, "diverged_at_s": float, "steps_accepted": int,
         "steps_rejected": int},
        run_simulate, "the paper's scenario from the hanging start (absorber held)",
        "si_bha", _check_window, _warm_simulator)


EPISODE_METRICS = ("si_bha", "si_bit", "ssi", "stick_fraction", "off_bottom_fraction",
                   "rop_mm_s", "energy_per_m_mj", "mse_mpa", "return")


def run_episode_point(p: dict) -> dict:
    """An ``episode`` point: :func:`agents.bench.runs.run_one` of ``controller`` on the
    scenario, ``episode_s`` [s] from its cached steady start, env seed ``seed``."""
    from agents.bench import protocol
    from agents.bench import runs
    from agents.controllers import registry

    _controller(p["controller"])  # a worker process discovers the shipped policies
    opts = {k: p[k] for k in SCENARIO_KEYS if p[k] is not None}
    out = runs.run_one({"entry": registry.get(p["controller"]), "options": opts,
                         "scenario": protocol.scenario_name(opts), "held_out": False,
                         "seed": p["seed"], "episode_s": p["episode_s"],
                         "quick": p["quick"], "record": False, "keep_going": True})
    row = out["row"]
    res = {m: float(row[m]) for m in EPISODE_METRICS}
    res.update(steps=int(row.get("steps", 0)), termination=row["termination"],
               status=row["status"], error=row["error"], wall_s=float(row["wall_s"]))
    return res


def _episode_kind() -> Kind:
    from agents.bench import protocol
    from agents.bench import runs

    return Kind(
        "episode",
        {"controller": Param(REQUIRED, _controller, str,
                             "registered controller (agents.controllers.registry; RL policies too)"),
         **_scenario_params(),
         "episode_s": Param(protocol.DEFAULT_EPISODE_S, _range(0.0, 86_400.0), float,
                            "episode length [s] from the cached steady start"),
         "quick": Param(False, _flag, bool, "the controller's cheaper --quick tuning")},
        {**{m: float for m in EPISODE_METRICS}, "steps": int, "termination": str},
        run_episode_point, "one env episode of a controller (the benchmark's loop)",
        "si_bha", warm=_warm_episode)


LINEAR_METRICS = {"re_max_1_s": float, "im_rad_s": float, "freq_hz": float,
                  "linear_stable": bool, "verified": bool}


def _linear(p: dict) -> dict:
    from drill_env.analysis.linear import stability_map

    sc = scenario_of(p)
    re, im, ok = stability_map([p["wd_rpm"]], [p["vd_mm_s"]], p["kmr_pct"], p["cmr_pct"],
                               params=sc.params, verify=p["verify"], return_all=True,
                               n_cheb=p["n_cheb"])
    re, im = float(re[0, 0]), float(im[0, 0])
    return {"re_max_1_s": re, "im_rad_s": im, "freq_hz": abs(im) / (2 * math.pi),
            "linear_stable": bool(re < 0), "verified": bool(ok[0, 0]),
            "status": "ok" if math.isfinite(re) else "off_bottom"}


def run_linear(p: dict) -> dict:
    """A ``linear`` point: ``max Re s`` [1/s] of the characteristic roots (the
    structural root excluded), the root's ``Im s`` [rad/s] and frequency [Hz];
    ``status="off_bottom"`` (NaN) where the steady motion leaves the rock."""
    return _linear(p)


def _linear_params() -> dict[str, Param]:
    return {**_scenario_params(),
            "n_cheb": Param(96, _integer(8), int, "Chebyshev order of the collocation"),
            "verify": Param(False, _flag, bool,
                            "argument-principle check of the root count (slower)")}


def _linear_kind() -> Kind:
    return Kind("linear", _linear_params(), LINEAR_METRICS, run_linear,
                "rightmost root of the linearised delay model", "re_max_1_s",
                warm=_warm_linear)


def growth_rate(t: np.ndarray, signals: Iterable[np.ndarray], window_s: Iterable[float],
                t0: float = 0.3, saturation: float = 0.05) -> float:
    """Growth rate [1/s] of a small oscillation: for each (normalised) signal, the
    half peak-to-peak about its linear trend over consecutive windows of
    ``window_s`` [s] from ``t0``, and the slope of its logarithm over the windows
    before it saturates (``> saturation``; after the first third of them, once the
    faster modes have died out, when there are nine or more); the largest over the
    signals.  ``inf`` for a signal saturated within three windows."""
    best = -math.inf
    for sig, win in zip(signals, window_s):
        starts = np.arange(t0, t[-1] - win + 1e-9, win)
        amp = np.empty(starts.size)
        for i, a in enumerate(starts):
            sel = (t >= a) & (t < a + win)
            trend = np.polyval(np.polyfit(t[sel] - a, sig[sel], 1), t[sel] - a)
            amp[i] = np.ptp(sig[sel] - trend) / 2
        above = np.flatnonzero(amp > saturation)
        n = int(above[0]) if above.size else amp.size
        if n < 3:
            rate = math.inf if above.size else -math.inf
        else:
            k = n // 3 if n >= 9 else 0
            rate = float(np.polyfit(starts[k:n] + win / 2, np.log(amp[k:n]), 1)[0])
        best = max(best, rate)
    return best


def run_growth(p: dict) -> dict:
    """A ``growth`` point: the linear verdict (as ``linear``) and the nonlinear one:
    the bit speed (+1e-3 rad/s) and velocity (+1e-5 m/s) kicked off the steady
    drilling equilibrium, simulated for ``sim_s`` [s] at a fine step, and the growth
    rate [1/s] of the oscillation (:func:`growth_rate` of the bit speed, the
    bit-BHA relative velocity and the BHA velocity, normalised by the steady
    values).  ``sim_stable``: growth below ``growth_tol_1_s``; ``agree``: the two
    verdicts match."""
    from drill_env.sim import dynamics as dyn
    from drill_env.sim.simulator import SimulationDiverged, Simulator, operating_point

    row = _linear(p)
    if row["status"] != "ok":
        return {**row, "growth_1_s": math.nan, "sim_stable": False, "agree": False}
    sc = scenario_of(p)
    op = operating_point(sc)
    sim = Simulator(sc, dt=p["dt"], tol=p["tol"])
    sim.reset_equilibrium()
    st = sim.state
    st.y[dyn.W] += 1e-3
    st.y[dyn.V_BIT] += 1e-5
    sim.reset(st)
    try:
        rec = sim.advance(p["sim_s"], None, sample_dt=1e-3)
    except SimulationDiverged:
        g = math.inf
    else:
        g = growth_rate(rec.t, (rec.w / op.w, (rec.v_bit - rec.v_a) / op.v, rec.v_a / op.v),
                        (2.5, 0.5, 0.5))
    stable = bool(g < p["growth_tol_1_s"])
    return {**row, "growth_1_s": float(g), "sim_stable": stable,
            "agree": stable == row["linear_stable"]}


def _growth_kind() -> Kind:
    return Kind(
        "growth",
        {**_linear_params(),
         "sim_s": Param(12.0, _range(3.0, 3600.0), float,
                        "simulated time after the kick [s]"),
         "growth_tol_1_s": Param(0.05, _range(0.0), float,
                                 "growth rate below which the simulation counts as stable "
                                 "[1/s]"),
         **_step_params(5e-5, 1e-7)},
        {**LINEAR_METRICS, "growth_1_s": float, "sim_stable": bool, "agree": bool},
        run_growth, "linear verdict vs the simulated growth of a small perturbation",
        "re_max_1_s", warm=_warm_simulator)


_KIND_FACTORIES = {"simulate": _simulate_kind, "episode": _episode_kind,
                   "linear": _linear_kind, "growth": _growth_kind}
_KINDS: dict[str, Kind] = {}
KINDS = tuple(_KIND_FACTORIES)  #: the kind names


def kind(name: str) -> Kind:
    """The :class:`Kind` called ``name`` (built on first use)."""
    if name not in _KIND_FACTORIES:
        raise SpecError(f"unknown kind {name!r}; known: {', '.join(KINDS)}")
    if name not in _KINDS:
        _KINDS[name] = _KIND_FACTORIES[name]()
    return _KINDS[name]


_WARMED: set = set()  #: the warm-up functions run in this process


def run_point(kind_name: str, params: dict) -> dict:
    """Run one point in this process; the kind's result columns (``status`` ``"error"``
    and the message in ``error`` if the point raised).  Warms the process once per
    kind first (outside the point's ``wall_s``)."""
    k = kind(kind_name)
    if k.warm not in _WARMED:
        k.warm()
        _WARMED.add(k.warm)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        out = dict(k.run(params))
    except Exception as exc:  # a point's failure is a row, not the sweep's end
        out = {m: (math.nan if t is float else None) for m, t in k.metrics.items()}
        out.update(status="error", error=f"{type(exc).__name__}: {exc}")
        traceback.print_exc(file=sys.stderr)
    out.setdefault("status", "ok")
    out.setdefault("error", "")
    out.setdefault("wall_s", time.perf_counter() - t0)
    out.setdefault("cpu_s", time.process_time() - c0)
    return out


def _run_task(task: tuple) -> tuple:
    """``(point, key, kind, params)`` -> ``(point, key, result)`` (the pools' unit)."""
    point, key, kind_name, params = task
    return point, key, run_point(kind_name, params)

