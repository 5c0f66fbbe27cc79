"""Declarative sweeps: many independent simulations -- a grid or random draws over
scenario parameters, absorber settings and controllers -- run in a local process pool
or on a Ray cluster, and written point by point to one resumable CSV table.

A sweep is a :class:`Spec` (a YAML/JSON file for ``scripts/sweep.py``, or a dict)::

    name: absorber_quick        # optional (default: the file's stem)
    kind: simulate              # what one point runs (see KINDS below)
    seed: 0                     # master seed: random draws and the per-point seeds
    fixed:                      # parameters shared by every point
      wd_rpm: 120
      t_end: 40.0
      window_start: 20.0
    grid:                       # the Cartesian product of these lists (last fastest)
      kmr_pct: [0.4, 10, 100]
      cmr_pct: [10, 50, 100]
    random:                     # optional: `samples` draws of these, times the grid
      vd_mm_s: {low: 5, high: 9}                 # uniform
      eps_mpa: {low: 30, high: 70, log: true}    # log-uniform
      controller: {choice: [pid, lqr]}           # one of a list
    samples: 4                  # required with `random`

Kinds (``python scripts/sweep.py --kinds`` lists every parameter with its default):

* ``simulate`` -- the paper's scenario from the hanging start (lowered onto the rock
  by the ramped drawworks) to ``t_end`` with the absorber held, metrics over
  ``[window_start, t_end]`` (``scripts/absorber_grid.py``, the paper's Fig. 8);
* ``episode`` -- one ``DrillString-v0`` episode of a registered ``controller``
  through :func:`agents.bench.run_one` (the benchmark's loop and metrics);
* ``linear`` -- the rightmost characteristic root of the linearised delay model at
  the scenario (:func:`drill_env.linear.stability_map` at one point;
  ``scripts/stability_map.py``);
* ``growth`` -- the linear verdict *and* the nonlinear check: the growth rate of a
  small perturbation of the steady drilling in the simulator (a fine step), and
  whether the two agree.

Every point is a pure function of its parameters (a fresh simulator, no shared
state), so the numbers do not depend on the backend, the number of workers or the
order the points finish in.  Each point gets a ``seed``: the spec's, if it sets
``seed`` among its parameters, else one derived from the master seed and the point's
index (:func:`numpy.random.SeedSequence`), so the same spec gives the same points,
seeds and results.

The table
---------
One CSV file: a first line ``# drill_env sweep {...}`` holding (as JSON) the spec,
the package version, a hash of the physics sources, the number of points and the
spec's hash, then the CSV header
and one row per finished point, appended and flushed as each point finishes
(``point, key, <every parameter>, <the kind's metrics>, wall_s, cpu_s, status,
error, row_sha``;
floats written with ``repr`` so they read back bit for bit; ``row_sha`` is the first
12 hex digits of SHA-256 over the row's other cells).  Running the same spec
on the same table again resumes: the points whose ``key`` is in the table are not
run again.  A damaged row (cut short, a value changed in place: the checksum does
not match) is reported (one line each, logger ``agents.sweep``) and dropped, and its
point runs again; a partly written last line from a killed run is dropped silently;
the table is then rewritten (atomically) with the good rows only.  A table from
another spec, package version, physics or table format is refused (``restart=True``
overwrites it).  :func:`read_table` reads one back (format 1 tables, without
checksums, too).

One writer per table: a sweep holds an exclusive ``fcntl.flock`` on the sidecar
``TABLE.lock`` (it holds the writer's pid) while it writes, and a second sweep on the
same table stops at once with :class:`TableLocked` (``scripts/sweep.py``: one line,
exit status 2) rather than wait.  The lock is advisory and local (it may not hold
across NFS clients); the kernel drops it when its holder dies, however.

Backends
--------
``"local"`` (default): a process pool (``spawn``) of ``workers`` processes (default
``os.cpu_count()``); ``workers=1`` runs the points in this process.  The workers
die with the sweep's process, even a SIGKILLed one (:func:`_worker_init`); an error,
Ctrl-C or SIGTERM/SIGHUP (:func:`stop_on_signals`) kills them at once when
:func:`run_sweep` made the backend (``LocalBackend.terminate`` otherwise).  ``"ray"``: one
Ray task per point (``num_cpus=1``) on the cluster at ``address`` (default: a Ray
instance already initialised in this process, else a new local one); needs the
optional extra, ``pip install -e .[ray]``.  Both run each point with one BLAS/OpenMP
thread.

>>> from agents.sweep import Spec
>>> spec = Spec.from_dict({"kind": "simulate", "fixed": {"t_end": 4.0, "window_start": 2.0},
...                        "grid": {"kmr_pct": [0.4, 100.0]}})
>>> [p.params["kmr_pct"] for p in spec.points()]
[0.4, 100.0]
>>> res = run_sweep(spec, "/tmp/ray_sweep/doc.csv", workers=1, restart=True,
...                 progress=False)  # doctest: +SKIP
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import logging
import math
import os
import signal
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import numpy as np

try:
    import fcntl
except ImportError:  # not POSIX: tables are not locked
    fcntl = None

from agents.bench import SCENARIO_KEYS  # the benchmark's scenario options, in order

__all__ = ["Spec", "Point", "Kind", "KINDS", "SpecError", "SweepError", "TableMismatch",
           "TableLocked", "SweepResult",
           "LocalBackend", "RayBackend", "make_backend", "add_backend_args",
           "backend_from_args", "run_sweep", "run_point",
           "read_table", "load_spec", "RAY_HINT", "THREAD_ENV"]

FORMAT = 2  #: version of the table layout (2: a checksum per row)
HEADER = "# drill_env sweep "
ROW_SUM = "row_sha"  #: the last column: a checksum of the row's other cells
RAY_HINT = "the ray backend needs Ray: pip install -e .[ray]"
#: one BLAS/OpenMP thread per point: the pool or the cluster already uses every core
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
SPEC_KEYS = ("name", "description", "kind", "seed", "fixed", "grid", "random", "samples")
#: every kind's last columns: the point's wall and CPU time [s] (its simulation, not
#: the process's start or warm-up), its status and error message
TAIL = {"wall_s": float, "cpu_s": float, "status": str, "error": str}
log = logging.getLogger("agents.sweep")


class SpecError(ValueError):
    """A sweep spec that cannot be run (unknown key, bad value or range...)."""


class SweepError(RuntimeError):
    """A sweep that cannot run (a table of another spec, no Ray, a dead pool...)."""


class TableMismatch(SweepError):
    """The table file holds the results of another spec, package version or physics."""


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
        from drill_env.params import RigParams

        _RIG.append(RigParams())
    return _RIG[0]


def _scenario_check(name: str):
    def check(v):
        if v is None:
            return None
        from drill_env.core import check_option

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
    from agents import registry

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
    from drill_env.core import SCENARIO_OPTIONS

    d = {"wd_rpm": 120.0, "vd_mm_s": 7.0, "kmr_pct": 100.0, "cmr_pct": 100.0}
    return {k: Param(d.get(k), _scenario_check(k), float, SCENARIO_OPTIONS[k][2])
            for k in SCENARIO_KEYS}


def scenario_of(p: dict):
    """The :class:`~drill_env.simulator.Scenario` of a point's scenario parameters
    (``None``: the rig's value), in the units of :data:`drill_env.core.SCENARIO_OPTIONS`."""
    from drill_env.core import SCENARIO_OPTIONS
    from drill_env.params import RigParams
    from drill_env.simulator import Scenario

    rig = {SCENARIO_OPTIONS[k][0]: p[k] * SCENARIO_OPTIONS[k][1] for k in SCENARIO_KEYS
           if p.get(k) is not None and SCENARIO_OPTIONS[k][0] is not None}
    return Scenario.paper(p["wd_rpm"], p["vd_mm_s"], p["kmr_pct"], p["cmr_pct"],
                          params=RigParams().replace(**rig) if rig else None)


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
    from drill_env.simulator import Scenario, Simulator

    sim = Simulator(Scenario.paper())
    sim.reset_hanging()
    sim.run(1e-3, sample_dt=1e-3)


def _warm_episode() -> None:
    """The simulator's kernels, the env's (compiled per process) and the imports."""
    from agents import registry

    _warm_simulator()
    env = registry.make_env("open_loop", episode_s=0.05)
    env.reset(seed=0)
    env.step(env.action_space.sample() * 0.0)
    env.close()


def _warm_linear() -> None:
    """The imports of the linear model (python-control, scipy)."""
    import drill_env.linear  # noqa: F401


SIM_METRICS = ("si_bha", "si_bit", "rms_w", "rms_v_bha", "rms_v_bit", "ssi",
               "stick_fraction", "stick_period_s", "off_bottom_fraction", "rop_mm_s",
               "mse_mpa", "energy_per_m_mj")


def run_simulate(p: dict) -> dict:
    """A ``simulate`` point: the paper's start from the hanging string to ``t_end``
    [s]; the metrics of :func:`drill_env.simulator.summarize` over
    ``[window_start, t_end]``, or NaN and ``status="diverged"`` (``diverged_at_s``)."""
    from drill_env.simulator import SimulationDiverged, Simulator, summarize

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
    from drill_env.simulator import DEFAULT_DT, DEFAULT_TOL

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
    """An ``episode`` point: :func:`agents.bench.run_one` of ``controller`` on the
    scenario, ``episode_s`` [s] from its cached steady start, env seed ``seed``."""
    from agents import bench, registry

    _controller(p["controller"])  # a worker process discovers the shipped policies
    opts = {k: p[k] for k in SCENARIO_KEYS if p[k] is not None}
    out = bench.run_one({"entry": registry.get(p["controller"]), "options": opts,
                         "scenario": bench.scenario_name(opts), "held_out": False,
                         "seed": p["seed"], "episode_s": p["episode_s"],
                         "quick": p["quick"], "record": False, "keep_going": True})
    row = out["row"]
    res = {m: float(row[m]) for m in EPISODE_METRICS}
    res.update(steps=int(row.get("steps", 0)), termination=row["termination"],
               status=row["status"], error=row["error"], wall_s=float(row["wall_s"]))
    return res


def _episode_kind() -> Kind:
    from agents import bench

    return Kind(
        "episode",
        {"controller": Param(REQUIRED, _controller, str,
                             "registered controller (agents.registry; RL policies too)"),
         **_scenario_params(),
         "episode_s": Param(bench.DEFAULT_EPISODE_S, _range(0.0, 86_400.0), float,
                            "episode length [s] from the cached steady start"),
         "quick": Param(False, _flag, bool, "the controller's cheaper --quick tuning")},
        {**{m: float for m in EPISODE_METRICS}, "steps": int, "termination": str},
        run_episode_point, "one env episode of a controller (the benchmark's loop)",
        "si_bha", warm=_warm_episode)


LINEAR_METRICS = {"re_max_1_s": float, "im_rad_s": float, "freq_hz": float,
                  "linear_stable": bool, "verified": bool}


def _linear(p: dict) -> dict:
    from drill_env.linear import stability_map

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
    from drill_env import dynamics as dyn
    from drill_env.simulator import SimulationDiverged, Simulator, operating_point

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


# -- the spec ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Point:
    """One point of a sweep: its index, its key (a hash of the kind and the resolved
    parameters) and the parameters (every one of the kind's, ``seed`` included)."""

    index: int
    key: str
    params: dict


def _point_key(kind_name: str, params: dict) -> str:
    text = json.dumps({"kind": kind_name, **params}, sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def _derived_seed(seed: int, index: int) -> int:
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


def _plain(v):
    """YAML/numpy values as plain JSON-able Python values."""
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    return v


@dataclass(frozen=True)
class Spec:
    """A validated sweep (see the module docstring for the format).

    Build one with :meth:`from_dict` (or :func:`load_spec` for a file); the
    constructor does not validate.
    """

    kind: str
    fixed: dict = field(default_factory=dict)
    grid: dict = field(default_factory=dict)
    random: dict = field(default_factory=dict)
    samples: int = 1
    seed: int = 0
    name: str = "sweep"
    description: str = ""

    @classmethod
    def from_dict(cls, d: dict, name: str | None = None) -> "Spec":
        """Validate ``d`` (unknown keys, types, ranges of every point); raise
        :class:`SpecError` with a message naming the offending key or value."""
        if not isinstance(d, dict):
            raise SpecError(f"a sweep spec is a mapping of {', '.join(SPEC_KEYS)}; got "
                            f"{type(d).__name__}")
        d = _plain(d)
        unknown = [k for k in d if k not in SPEC_KEYS]
        if unknown:
            raise SpecError(f"unknown spec key(s) {', '.join(map(repr, unknown))}; "
                            f"known: {', '.join(SPEC_KEYS)}")
        if "kind" not in d:
            raise SpecError(f"the spec needs 'kind' (one of {', '.join(KINDS)})")
        k = kind(d["kind"])
        sections = {}
        for sec in ("fixed", "grid", "random"):
            v = d.get(sec) or {}
            if not isinstance(v, dict):
                raise SpecError(f"'{sec}' must be a mapping of parameter names")
            for pname in v:
                if pname != "seed" and pname not in k.params:
                    raise SpecError(f"{sec}: unknown parameter {pname!r} for kind "
                                    f"{k.name!r}; known: seed, {', '.join(k.params)}")
            sections[sec] = dict(v)
        seen = {}
        for sec, v in sections.items():
            for pname in v:
                if pname in seen:
                    raise SpecError(f"parameter {pname!r} is in both '{seen[pname]}' and "
                                    f"'{sec}'")
                seen[pname] = sec
        for pname, values in sections["grid"].items():
            if not isinstance(values, list) or not values:
                raise SpecError(f"grid: {pname!r} must be a non-empty list of values")
            if len({json.dumps(x, sort_keys=True) for x in values}) != len(values):
                raise SpecError(f"grid: {pname!r} lists a value twice: {values}")
        for pname, dist in sections["random"].items():
            _check_dist(pname, dist)
        samples = d.get("samples", 1 if not sections["random"] else None)
        if samples is None:
            raise SpecError("'random' needs 'samples' (the number of draws)")
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise SpecError(f"'samples' must be an integer >= 1, got {samples!r}")
        if samples > MAX_POINTS:
            raise SpecError(f"'samples' must be in [1, {MAX_POINTS}], got {samples}")
        if samples != 1 and not sections["random"]:
            raise SpecError("'samples' goes with 'random' (grid points are not repeated; "
                            "put a 'seed' list in the grid to repeat them)")
        seed = d.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise SpecError(f"'seed' must be an integer >= 0, got {seed!r}")
        for key in ("name", "description"):
            if key in d and not isinstance(d[key], str):
                raise SpecError(f"{key!r} must be a string")
        spec = cls(k.name, sections["fixed"], sections["grid"], sections["random"],
                   int(samples), int(seed), str(d.get("name") or name or "sweep"),
                   str(d.get("description", "")))
        if len(spec) > MAX_POINTS:  # before validating (or running) any of them
            raise SpecError(f"the spec has {len(spec)} points (samples x grid); at most "
                            f"{MAX_POINTS}")
        spec.points()  # every point's values checked before anything runs
        return spec

    def to_dict(self) -> dict:
        return {"name": self.name, "description": self.description, "kind": self.kind,
                "seed": self.seed, "fixed": self.fixed, "grid": self.grid,
                "random": self.random, "samples": self.samples}

    @property
    def hash(self) -> str:
        """A hash of everything that determines the points and their order (not the
        name, the description or the order of the ``fixed`` values)."""
        d = {"kind": self.kind, "seed": self.seed, "samples": self.samples,
             "fixed": sorted(self.fixed.items()), "grid": list(self.grid.items()),
             "random": [(k, sorted(v.items())) for k, v in self.random.items()]}
        return hashlib.sha1(json.dumps(d).encode()).hexdigest()[:16]

    def __len__(self) -> int:
        return self.samples * math.prod(len(v) for v in self.grid.values())

    def points(self) -> list[Point]:
        """Every point, in a fixed order (the grid's product, last axis fastest, times
        the random draws), each validated; :class:`SpecError` names a bad one."""
        k = kind(self.kind)
        rng = np.random.default_rng(self.seed)
        draws = {p: _draw(rng, dist, self.samples) for p, dist in self.random.items()}
        axes = list(self.grid)
        out, keys = [], set()
        combos = itertools.product(*(self.grid[a] for a in axes))
        for i, (combo, s) in enumerate(itertools.product(combos, range(self.samples))):
            raw = {**self.fixed, **dict(zip(axes, combo)),
                   **{p: v[s] for p, v in draws.items()}}
            params = {}
            for pname, par in k.params.items():
                v = raw.get(pname, par.default)
                if v is REQUIRED:
                    raise SpecError(f"kind {k.name!r} needs the parameter {pname!r} "
                                    f"(in 'fixed', 'grid' or 'random')")
                try:
                    params[pname] = par.check(v) if v is not None else None
                except ValueError as exc:
                    msg = str(exc) if str(exc).startswith(pname) else f"{pname} {exc}"
                    raise SpecError(f"point {i} ({_describe(raw)}): {msg}") from None
            try:
                params["seed"] = (_integer(0)(raw["seed"]) if "seed" in raw
                                  else _derived_seed(self.seed, i))
                k.checks(params)
            except ValueError as exc:
                raise SpecError(f"point {i} ({_describe(raw)}): {exc}") from None
            key = _point_key(k.name, params)
            if key in keys:
                raise SpecError(f"point {i} ({_describe(raw)}) repeats an earlier point")
            keys.add(key)
            out.append(Point(i, key, params))
        return out


def _describe(raw: dict) -> str:
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in raw.items()) or "defaults"


def _check_dist(pname: str, dist) -> None:
    if not isinstance(dist, dict):
        raise SpecError(f"random: {pname!r} must be {{low: .., high: .., log: bool}} or "
                        f"{{choice: [..]}}, got {dist!r}")
    if "choice" in dist:
        if set(dist) != {"choice"} or not isinstance(dist["choice"], list) \
                or not dist["choice"]:
            raise SpecError(f"random: {pname!r}: 'choice' takes a non-empty list and no "
                            "other key")
        return
    extra = set(dist) - {"low", "high", "log"}
    if extra or not {"low", "high"} <= set(dist):
        raise SpecError(f"random: {pname!r} needs 'low' and 'high' (and optionally 'log'), "
                        f"got keys {sorted(dist)}")
    try:
        lo, hi = _as_float(dist["low"]), _as_float(dist["high"])
    except ValueError as exc:
        raise SpecError(f"random: {pname!r}: low/high {exc}") from None
    if not lo < hi:
        raise SpecError(f"random: {pname!r}: low ({lo:g}) must be below high ({hi:g})")
    if not isinstance(dist.get("log", False), bool):
        raise SpecError(f"random: {pname!r}: 'log' must be true or false")
    if dist.get("log") and lo <= 0:
        raise SpecError(f"random: {pname!r}: a log-uniform range needs low > 0, got {lo:g}")


def _draw(rng: np.random.Generator, dist: dict, n: int) -> list:
    if "choice" in dist:
        return [dist["choice"][i] for i in rng.integers(len(dist["choice"]), size=n)]
    lo, hi = float(dist["low"]), float(dist["high"])
    if dist.get("log"):
        return [float(v) for v in np.exp(rng.uniform(math.log(lo), math.log(hi), n))]
    return [float(v) for v in rng.uniform(lo, hi, n)]


MAX_WORKERS = 256  #: local worker processes of one sweep
MAX_POINTS = 100_000  #: points of one spec (samples x grid), checked before any runs
MAX_DOC_BYTES = 1_000_000  #: size of a spec or config file read by read_document
MAX_DOC_DEPTH = 32  #: nesting depth of its mappings and lists


def _too_deep(doc, limit: int) -> bool:
    stack = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, (dict, list)):
            if depth > limit:
                return True
            items = node.values() if isinstance(node, dict) else node
            stack.extend((v, depth + 1) for v in items)
    return False


def read_document(path, what: str = "spec", error=None, max_bytes: int = MAX_DOC_BYTES,
                  max_depth: int = MAX_DOC_DEPTH):
    """The parsed content of a YAML (or ``.json``) file, read safely: at most
    ``max_bytes`` bytes (read no further), UTF-8, YAML without anchors or aliases (no
    "billion laughs" expansion), at most ``max_depth`` levels of nesting.  Any problem
    raises ``error`` (an exception class, default :class:`SpecError`) with a one-line
    message naming the file.  Shared by sweep specs, training configs and Tune search
    spaces."""
    error = error or SpecError
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"cannot read the {what} {path}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise error(f"{path}: the {what} is larger than {max_bytes} bytes")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: the {what} is not UTF-8 text (byte {exc.start})") from None
    if path.suffix.lower() == ".json":
        try:
            doc = json.loads(text)
        except RecursionError:
            raise error(f"{path}: the {what} nests deeper than {max_depth} levels") from None
        except json.JSONDecodeError as exc:
            raise error(f"{path}: not valid JSON: {exc}") from None
    else:
        try:
            import yaml
        except ImportError:
            raise error(f"{path}: YAML files need PyYAML (pip install pyyaml), or "
                        "write it as .json") from None
        try:
            doc = yaml.load(text, Loader=_strict_loader(max_depth))  # noqa: S506 (safe)
        except yaml.YAMLError as exc:
            raise error(f"{path}: not valid YAML: {' '.join(str(exc).split())}") from None
        except RecursionError:
            raise error(f"{path}: the {what} nests deeper than {max_depth} levels") from None
    if _too_deep(doc, max_depth):
        raise error(f"{path}: the {what} nests deeper than {max_depth} levels")
    return doc


_LOADERS: dict = {}


def _strict_loader(max_depth: int):
    """A ``yaml.SafeLoader`` that refuses anchors and aliases and deep nesting."""
    if max_depth in _LOADERS:
        return _LOADERS[max_depth]
    import yaml
    from yaml.composer import ComposerError

    class StrictLoader(yaml.SafeLoader):
        _depth = 0

        def compose_node(self, parent, index):
            ev = self.peek_event()
            if isinstance(ev, yaml.AliasEvent) or getattr(ev, "anchor", None) is not None:
                raise ComposerError(None, None, "anchors and aliases (&, *) are not allowed",
                                    ev.start_mark)
            self._depth += 1
            try:
                if self._depth > max_depth:
                    raise ComposerError(None, None, f"nesting deeper than {max_depth} levels",
                                        ev.start_mark)
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1

    _LOADERS[max_depth] = StrictLoader
    return StrictLoader


def load_spec(path) -> Spec:
    """Read (:func:`read_document`: size, encoding, no YAML aliases, nesting) and
    validate a spec file (``.yml``/``.yaml`` needs PyYAML; ``.json``)."""
    path = Path(path)
    doc = read_document(path, "spec")
    try:
        return Spec.from_dict(doc, name=path.stem)
    except SpecError as exc:
        raise SpecError(f"{path}: {exc}") from None
    except RecursionError:
        raise SpecError(f"{path}: the spec nests too deeply") from None


# -- the table -----------------------------------------------------------------------------
def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


def _parse(text: str, typ: type):
    if text == "" and typ is not str:
        return None
    if typ is bool:
        return text == "True"
    return typ(text)


def _physics() -> str:
    """The hash of the physics sources the steady-start cache also keys on."""
    from drill_env import simulator

    return simulator.physics_hash()


def _meta(spec: Spec) -> dict:
    import drill_env

    return {"format": FORMAT, "package": "drill-env", "version": drill_env.__version__,
            "physics": _physics(), "spec_hash": spec.hash, "n_points": len(spec),
            "seed": spec.seed,
            "spec": spec.to_dict(), "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def _row_sum(cells: list[str]) -> str:
    """The row checksum: the first 12 hex digits of SHA-256 over the other cells."""
    return hashlib.sha256(json.dumps(cells, ensure_ascii=False).encode()).hexdigest()[:12]


@dataclass
class _Scan:
    """What :func:`_scan` found in a table file."""

    meta: dict
    header: list  #: the column names of the file (``row_sha`` last from format 2)
    rows: list  #: typed rows of the good records, first per key, in point order
    records: list  #: the good records (cell lists), first per key, in file order
    damaged: list  #: ``(line, point or None, reason)`` of each damaged record
    duplicates: int  #: good records of a key already seen (dropped)
    partial: bool  #: the file ends in a partly written line (a killed writer)


def _scan(path: Path) -> _Scan:
    """Parse a table: the header's JSON, then every record checked (number of cells,
    the row checksum, each cell's type); a damaged record is listed, never raised."""
    with open(path, newline="") as f:
        text = f.read()
    if not text.startswith(HEADER):
        raise SweepError(f"{path} is not a sweep table (no '{HEADER.strip()}' line)")
    first, _, body = text.partition("\n")
    meta = json.loads(first[len(HEADER):])
    partial = not body.endswith("\n") and body != ""
    if partial:
        body = body[:body.rfind("\n") + 1]
    cols = kind(meta["spec"]["kind"]).columns
    fmt = meta.get("format", 1)
    header = list(cols) + ([ROW_SUM] if fmt >= 2 else [])
    reader = csv.reader(io.StringIO(body, newline=""))
    found = next(reader, None)
    if found is None:
        raise SweepError(f"{path} has no column header")
    if fmt >= 2 and found != header:
        raise SweepError(f"{path}: unexpected columns (a table of another layout)")
    if fmt < 2:  # format 1: the columns by name, no checksums
        header = found
    rows, records, damaged, seen, dupes = [], [], [], set(), 0
    while True:
        line = reader.line_num + 1
        try:
            cells = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            damaged.append((line, None, f"unreadable: {exc}"))
            continue
        point = cells[0] if cells and cells[0].isdigit() else None
        if len(cells) != len(header):
            damaged.append((line, point, f"{len(cells)} cells, expected {len(header)}"))
            continue
        if fmt >= 2 and _row_sum(cells[:-1]) != cells[-1]:
            damaged.append((line, point, "checksum mismatch"))
            continue
        r = dict(zip(header, cells))
        try:
            row = {c: _parse(r[c], t) for c, t in cols.items() if c in r}
        except (TypeError, ValueError) as exc:
            damaged.append((line, point, f"bad value: {exc}"))
            continue
        if row["key"] in seen:
            dupes += 1
            continue
        seen.add(row["key"])
        rows.append(row)
        records.append(cells)
    rows.sort(key=lambda r: r["point"])
    return _Scan(meta, header, rows, records, damaged, dupes, partial)


def _report(path: Path, scan: _Scan, action: str) -> None:
    for line, point, reason in scan.damaged:
        log.warning(f"{path}: line {line}: damaged row"
                    f"{f' (point {point})' if point is not None else ''}: {reason}; {action}")


def read_table(path) -> tuple[dict, list[dict]]:
    """``(meta, rows)`` of a sweep table: the header's JSON and the finished points
    (typed: floats, ints, bools; ``None`` for an empty cell), in point order.  A partly
    written last line (a running or killed writer) is ignored; a damaged row (wrong
    number of cells, a checksum that does not match, a value that does not parse) is
    left out and reported (one line each, logger ``agents.sweep``); of rows with the
    same key the first is kept.  Reads the tables of format 1 (no checksums) too."""
    path = Path(path)
    scan = _scan(path)
    _report(path, scan, "left out")
    return scan.meta, scan.rows


class TableLocked(SweepError):
    """Another sweep is writing the table (its lock file is held)."""


def _lock_path(path: Path) -> Path:
    return path.with_name(path.name + ".lock")


def _acquire(path: Path):
    """An exclusive advisory lock (``fcntl.flock``) on the sidecar ``TABLE.lock``:
    the open file descriptor, or :class:`TableLocked` at once if another process holds
    it.  The kernel releases it when the holder exits, however it dies; the lock file
    stays (it holds the last writer's pid).  ``None`` where ``fcntl`` is missing."""
    if fcntl is None:
        return None
    lock = _lock_path(path)
    lock.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
        os.close(fd)
        raise TableLocked(f"{path} is being written by another sweep (pid "
                          f"{holder or '?'}, lock {lock.name}); wait for it to finish or "
                          "use another output") from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd


def _release(fd) -> None:
    if fd is not None:
        try:
            fcntl.flock(fd, fcntl.LOCK_UN)
        finally:
            os.close(fd)


class _Table:
    """The sweep's CSV file: opened for a fresh start or a resume, one row appended
    (and flushed) per finished point, each with its checksum (``row_sha``).  The
    writer holds the table's lock (:func:`_acquire`) from opening to :meth:`close`."""

    def __init__(self, path: Path, spec: Spec, restart: bool):
        self.path, self.spec = path, spec
        self.columns = list(kind(spec.kind).columns)
        self.done: list[dict] = []
        self.n_damaged = 0
        self.fh = None
        self._lock = _acquire(path)
        try:
            if path.exists() and path.stat().st_size and not restart:
                self._resume()
            else:
                path.parent.mkdir(parents=True, exist_ok=True)
                with open(path, "w", newline="") as f:
                    f.write(HEADER + json.dumps(_meta(spec)) + "\n")
                    csv.writer(f).writerow(self.columns + [ROW_SUM])
            self.fh = open(path, "a", newline="")
            self.writer = csv.writer(self.fh)
        except BaseException:
            _release(self._lock)
            raise

    def _resume(self) -> None:
        try:
            scan = _scan(self.path)
        except (SweepError, ValueError, KeyError, csv.Error) as exc:
            raise SweepError(f"{self.path}: cannot resume from this file ({exc}); "
                             "use another output or restart it (--restart)") from None
        meta = scan.meta
        import drill_env

        hint = "use another output or restart it (--restart)"
        if meta.get("spec_hash") != self.spec.hash:
            raise TableMismatch(f"{self.path} holds the results of another spec "
                                f"({meta.get('spec', {}).get('name')!r}, hash "
                                f"{meta.get('spec_hash')}, this one {self.spec.hash}); {hint}")
        if meta.get("version") != drill_env.__version__:
            raise TableMismatch(f"{self.path} was written by drill-env {meta.get('version')}"
                                f", this is {drill_env.__version__}; {hint}")
        if meta.get("physics") != _physics():
            raise TableMismatch(f"{self.path} was computed with other physics sources (hash "
                                f"{meta.get('physics')}, now {_physics()}); {hint}")
        if meta.get("format", 1) != FORMAT:
            raise TableMismatch(f"{self.path} is in table format {meta.get('format', 1)} (no "
                                f"row checksums), this is format {FORMAT}; {hint}")
        _report(self.path, scan, "dropped, its point runs again")
        self.n_damaged = len(scan.damaged)
        if scan.damaged or scan.duplicates or scan.partial:
            # keep the good rows only (atomically): the table reads as if never damaged
            with open(self.path, newline="") as f:
                first = f.readline()
            tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
            with open(tmp, "w", newline="") as f:
                f.write(first)
                w = csv.writer(f)
                w.writerow(scan.header)
                w.writerows(scan.records)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        self.done = scan.rows

    def append(self, row: dict) -> None:
        cells = [_cell(row.get(c)) for c in self.columns]
        self.writer.writerow(cells + [_row_sum(cells)])
        self.fh.flush()

    def close(self) -> None:
        try:
            if self.fh is not None:
                self.fh.close()
        finally:
            _release(self._lock)
            self._lock = None


# -- backends ------------------------------------------------------------------------------
class LocalBackend:
    """A process pool (``spawn``) of ``workers`` processes; ``workers=1`` runs the
    points in this process.

    Parameters
    ----------
    workers : int, optional
        Default ``os.cpu_count()``.
    """

    name = "local"

    def __init__(self, workers: int | None = None):
        self.workers = int(workers or os.cpu_count() or 1)
        if self.workers < 1:
            raise SweepError(f"workers must be >= 1, got {self.workers}")
        self._pool = None

    def start(self) -> None:
        if self.workers > 1 and self._pool is None:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            for var, val in THREAD_ENV.items():  # inherited by the spawned workers
                os.environ.setdefault(var, val)
            self._pool = ProcessPoolExecutor(self.workers,
                                             mp_context=mp.get_context("spawn"),
                                             initializer=_worker_init,
                                             initargs=(os.getpid(),))

    def imap(self, tasks: list[tuple]) -> Iterator[tuple]:
        """The results of ``tasks`` (see :func:`_run_task`) as they finish."""
        self.start()
        if self._pool is None:
            yield from map(_run_task, tasks)
            return
        from concurrent.futures import as_completed
        from concurrent.futures.process import BrokenProcessPool

        futures = [self._pool.submit(_run_task, t) for t in tasks]
        try:
            for fut in as_completed(futures):
                try:
                    yield fut.result()
                except BrokenProcessPool:
                    raise SweepError("a worker process died (out of memory? killed?); the "
                                     "finished points are in the table: run the sweep "
                                     "again to resume") from None
        finally:
            for fut in futures:
                fut.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def terminate(self) -> None:
        """Stop now: kill the workers (their running points are lost; the finished
        ones are in the table) and drop the pool."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())
        for p in procs:
            try:
                p.kill()
            except (OSError, ValueError, AttributeError):
                pass
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            try:
                p.join(5)
            except (OSError, ValueError, AssertionError, AttributeError):
                pass


#: Linux prctl(2) option: the signal a process gets when its parent dies
PR_SET_PDEATHSIG = 1


def _worker_init(parent: int) -> None:
    """The initializer of each local pool worker: die with the sweep's process.

    On Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (ctypes): the kernel kills the
    worker as soon as its parent dies (even by SIGKILL).  Everywhere a daemon thread
    also checks every second that the parent is still the sweep's process (the
    parent pid changes when it dies) and ends the worker otherwise.  (Linux sends
    the death signal when the *thread* that started the worker ends: the pool
    starts its workers from the thread submitting the points, the main thread in
    ``scripts/sweep.py``.)"""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before the prctl
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), name="sweep-parent-watch",
                     daemon=True).start()


def _watch_parent(parent: int, every_s: float = 1.0) -> None:
    while True:
        time.sleep(every_s)
        if os.getppid() != parent:
            os._exit(1)


class SweepInterrupted(SweepError):
    """The sweep's process got SIGTERM or SIGHUP (see :func:`stop_on_signals`)."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"stopped by {signal.Signals(signum).name}; the finished points "
                         "are in the table: run the sweep again to resume")


def stop_on_signals(signals=("SIGTERM", "SIGHUP")) -> dict:
    """Make SIGTERM and SIGHUP raise :class:`SweepInterrupted` in the main thread, so
    that :func:`run_sweep` tears its pool down (workers killed) and the table is
    closed before the process exits (``scripts/sweep.py`` does this).  Returns the
    previous handlers (``{signal: handler}``, for :func:`signal.signal`)."""
    def handler(signum, frame):
        raise SweepInterrupted(signum)

    old = {}
    for name in signals:
        sig = getattr(signal, name, None)
        if sig is not None:
            old[sig] = signal.signal(sig, handler)
    return old


def import_ray():
    """``import ray``, or :class:`SweepError` naming the extra to install."""
    try:
        import ray
    except ImportError:
        raise SweepError(RAY_HINT) from None
    return ray


def init_ray(address: str | None = None, num_cpus: int | None = None, **kwargs):
    """``ray.init`` without the dashboard: join the cluster at ``address`` (or at
    ``RAY_ADDRESS``), else start a local instance of ``num_cpus`` CPUs (default: all).

    A local instance runs its workers at the driver's priority.  Ray's default
    ``worker_niceness`` of 15 leaves them what the other processes of the machine do
    not take: beside one busy process on 2 cores, a worker's ``import drill_env`` took
    49 s instead of 1.8 s.  ``kwargs`` go to ``ray.init``.  Returns the ``ray`` module.
    """
    ray = import_ray()
    if address is None and not os.environ.get("RAY_ADDRESS"):
        kwargs["num_cpus"] = num_cpus
        kwargs.setdefault("_system_config", {"worker_niceness": 0})
    ray.init(address=address, include_dashboard=False, **kwargs)
    return ray


class RayBackend:
    """One Ray task per point (``num_cpus=1``, one BLAS thread).

    Parameters
    ----------
    address : str, optional
        The cluster (``ray.init(address=...)``: ``"auto"``, ``"ray://host:10001"``,
        ``"host:6379"``).  Default: the Ray instance this process has already
        initialised, else a new local one.  The workers import ``drill_env`` and
        ``agents``: install the same checkout on every node (``pip install -e .``).
    """

    name = "ray"

    def __init__(self, address: str | None = None):
        self.ray = import_ray()
        self.address = address
        self._owned = False
        self._fn = None

    @property
    def workers(self) -> int:
        return int(self.ray.cluster_resources().get("CPU", 1)) if self._fn else 0

    def start(self) -> None:
        if self._fn is not None:
            return
        ray = self.ray
        if not ray.is_initialized():
            init_ray(self.address, log_to_driver=False, configure_logging=False)
            self._owned = True
        self._fn = ray.remote(num_cpus=1, max_retries=1,
                              runtime_env={"env_vars": dict(THREAD_ENV)})(_run_task)

    def imap(self, tasks: list[tuple]) -> Iterator[tuple]:
        self.start()
        pending = [self._fn.remote(t) for t in tasks]
        try:
            while pending:
                done, pending = self.ray.wait(pending, num_returns=1)
                yield self.ray.get(done[0])
        finally:
            for ref in pending:
                self.ray.cancel(ref)

    def close(self) -> None:
        if self._owned:
            self.ray.shutdown()
            self._owned = False
        self._fn = None

    def terminate(self) -> None:
        """Stop now (the pending tasks are cancelled by :meth:`imap`)."""
        self.close()


def make_backend(backend: str = "local", workers: int | None = None,
                 address: str | None = None):
    """``"local"`` -> :class:`LocalBackend`, ``"ray"`` -> :class:`RayBackend`."""
    if backend == "local":
        if address is not None:
            raise SweepError("--address goes with the ray backend")
        return LocalBackend(workers)
    if backend == "ray":
        if workers is not None:
            raise SweepError("the ray backend uses the cluster's CPUs; --workers is for "
                             "the local backend")
        return RayBackend(address)
    raise SweepError(f"unknown backend {backend!r}; known: local, ray")


def add_backend_args(ap, workers: bool = True) -> None:
    """The command-line options of the backends: ``--workers N`` (local, optional),
    ``--backend local|ray``, ``--address ADDR`` and ``--restart``; see
    :func:`backend_from_args`."""
    if workers:
        from agents.bench import positive_int

        ap.add_argument("--workers", type=positive_int, metavar="N",
                        help="local backend: worker processes (default: the cores; 1 runs "
                             "in this process)")
    ap.add_argument("--backend", choices=("local", "ray"), default="local",
                    help="local: a process pool on this machine (default); ray: one Ray "
                         "task per point (pip install -e .[ray])")
    ap.add_argument("--address", metavar="ADDR",
                    help="ray backend: the cluster (e.g. auto, ray://HOST:10001); default a "
                         "local Ray instance")
    ap.add_argument("--restart", action="store_true",
                    help="run every point again instead of resuming from the table")


def backend_from_args(ap, a):
    """The backend of the :func:`add_backend_args` options (an argparse error, exit
    status 2, for a bad combination or a missing Ray); at most ``MAX_WORKERS`` local
    workers."""
    w = getattr(a, "workers", None)
    if w is not None and w > MAX_WORKERS:
        ap.error(f"--workers must be in [1, {MAX_WORKERS}], got {w}")
    try:
        return make_backend(a.backend, getattr(a, "workers", None), a.address)
    except SweepError as exc:
        ap.error(str(exc))


# -- running ---------------------------------------------------------------------------------
@dataclass
class SweepResult:
    """A finished (or stopped) sweep: every row of the table, in point order."""

    rows: list[dict]
    n_points: int
    n_run: int  #: points run by this call
    n_resumed: int  #: points found finished in the table
    wall_s: float  #: this call's wall time (startup included)
    backend: str
    workers: int
    table: Path
    replaced: str | None = None  #: why a table of another spec was overwritten
    n_damaged: int = 0  #: damaged rows found in the table (dropped, their points re-run)

    @property
    def complete(self) -> bool:
        return len(self.rows) == self.n_points


def run_sweep(spec: Spec | dict, table, backend="local", workers: int | None = None,
              address: str | None = None, restart: bool = False, progress: bool = True,
              replace_other: bool = False, stop_after: int | None = None) -> SweepResult:
    """Run the points of ``spec`` missing from the table file ``table``.

    Parameters
    ----------
    spec : Spec or dict
    table : path
        The CSV table (created, or resumed if it holds rows of this spec).
    backend : "local", "ray" or a backend object (:class:`LocalBackend`,
        :class:`RayBackend`; left open for reuse)
    workers, address : optional
        Of the local (process count) and Ray (cluster address) backends.
    restart : bool
        Overwrite the table instead of resuming.
    replace_other : bool
        Overwrite a table of another spec or package version (noted in
        ``SweepResult.replaced``) instead of raising :class:`TableMismatch`.
    progress : bool
        A progress bar (tqdm, on stderr).
    stop_after : int, optional
        Stop after this many new points (a test hook: an interrupted sweep).
    """
    spec = spec if isinstance(spec, Spec) else Spec.from_dict(spec)
    t_start = time.perf_counter()
    table = Path(table)
    points = spec.points()
    k = kind(spec.kind)
    own = isinstance(backend, str)
    be = make_backend(backend, workers, address) if own else backend
    replaced = None
    try:
        tab = _Table(table, spec, restart)
    except TableMismatch as exc:
        if not replace_other:
            raise
        replaced = str(exc)
        tab = _Table(table, spec, True)
    keys = {p.key for p in points}
    rows = [r for r in tab.done if r["key"] in keys]
    done = {r["key"] for r in rows}
    todo = [p for p in points if p.key not in done]
    if stop_after is not None:
        todo = todo[:stop_after]
    from tqdm.auto import tqdm

    bar = tqdm(total=len(points), initial=len(rows), unit="point", desc=spec.name,
               disable=not progress, file=sys.stderr)
    by_index = {p.index: p for p in points}
    n_workers = 0
    aborted = True
    try:
        if todo:
            tasks = [(p.index, p.key, spec.kind, p.params) for p in todo]
            for index, key, res in be.imap(tasks):
                n_workers = n_workers or be.workers
                row = {"point": index, "key": key, **by_index[index].params, **res}
                tab.append(row)
                rows.append(row)
                bar.set_postfix_str(_postfix(k, row), refresh=False)
                bar.update()
        aborted = False
    finally:
        bar.close()
        tab.close()
        if own:
            be.terminate() if aborted else be.close()  # an error or a signal: stop now
    rows.sort(key=lambda r: r["point"])
    return SweepResult(rows, len(points), len(todo), len(done),
                       time.perf_counter() - t_start, be.name, n_workers, table, replaced,
                       tab.n_damaged)


def _postfix(k: Kind, row: dict) -> str:
    v = row.get(k.primary)
    if row["status"] != "ok" or v is None:
        return f"point {row['point']}: {row['status']}"
    return f"point {row['point']}: {k.primary} {v:.3g}"
