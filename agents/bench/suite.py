"""The benchmark's scenarios, episode runs and result tables, shared by
``scripts/benchmark.py``, ``scripts/train.py`` (held-out evaluation) and
``scripts/evaluate.py``: every controller and policy is scored by the same code.

**Statistical protocol** (the benchmark's): a stick-slip episode is chaotic, so one
episode per (controller, scenario) is not a reproducible number.  Each cell is the mean
over ``K`` seeded *starts* (:data:`DEFAULT_STARTS`), and every start is an independent
developed state, not a phase of one: start ``k`` is the paper's 60 s start (hanging,
ramped feed) with the rock a further :func:`start_gap_m` ``(k)`` below the bit -- an
integer number of micrometres drawn uniformly from ``[0, START_GAP_M]`` (1 mm, about
0.1 s of feed) by ``numpy.random.default_rng([START_SEED, k, 1])`` -- so each start's
touchdown and 60 s of developing stick-slip and bit bounce are its own trajectory
(cached like the plain steady start); that state is then advanced under the nominal
inputs for a further :func:`start_extra_s` ``(k)`` seconds, an integer number of
milliseconds drawn uniformly from ``[0, START_EXTRA_S]`` (5 s, two stick-slip periods of
the slowest suite scenario) by ``numpy.random.default_rng([START_SEED, k])``, a seeded
phase where the developed motion is periodic (:func:`perturbed_start`).  Why both: a
phase along one developed trajectory covers the cycle but not the basin -- where the
long-lived regime a scenario settles into (the rock profile's waviness, bit bounce or
not) depends on the start's last bits, K phases of one state share its regime, and a
machine whose last bits differ lands outside the interval; independent touchdowns
sample the regimes as another machine's last bits would.  The perturbation does not
depend on the controller, so start ``k`` of a scenario is the same state for every
controller (paired comparisons).  Intervals are 95 % percentile bootstraps
(:func:`bootstrap_ci`, ``scipy.stats.bootstrap``, :data:`N_RESAMPLES` resamples, a
fixed seed :data:`BOOTSTRAP_SEED`) stratified by scenario: the starts are resampled
within each scenario, the scenarios are fixed, so an interval covers the
start-to-start (chaotic) variation, not the choice of scenarios.
"""

from __future__ import annotations

import argparse
import csv
import math
import time
import traceback
from pathlib import Path

import numpy as np

from agents.controllers import registry

SCENARIO_KEYS = ("wd_rpm", "vd_mm_s", "kmr_pct", "cmr_pct", "eps_mpa", "sigma_mpa",
                 "kc_mn_m", "ln_mm", "lp_m")
CRITICAL = {"wd_rpm": 120.0, "vd_mm_s": 7.0, "kmr_pct": 100.0, "cmr_pct": 100.0}

#: name -> (reset options, description); the first is the critical scenario
SUITE: dict[str, tuple[dict, str]] = {
    "critical": (dict(CRITICAL), "paper's critical point, 120 rpm / 7 mm/s"),
    "low_speed": (dict(CRITICAL, wd_rpm=90.0, vd_mm_s=5.0), "90 rpm / 5 mm/s"),
    "high_speed": (dict(CRITICAL, wd_rpm=150.0), "150 rpm / 7 mm/s"),
    "high_feed": (dict(CRITICAL, vd_mm_s=9.0), "120 rpm / 9 mm/s"),
    "hard_rock": (dict(CRITICAL, eps_mpa=60.0, sigma_mpa=60.0),
                  "harder rock, eps 60 MPa / sigma 60 MPa"),
    "worn_bit": (dict(CRITICAL, ln_mm=2.0), "worn bit, wear flat 2 mm"),
}
#: The benchmark's pre-registered held-out scenarios (run by ``scripts/benchmark.py``
#: unless ``--no-held-out``), for scoring trained policies against the classical controllers.  Drawn
#: uniformly from the randomisation box of ``agents/hyperparams/ppo_residual_rock.yml``
#: (wd 80-170 rpm, vd 4-10 mm/s, eps and sigma 30-90 MPa, wear flat 0.5-2.6 mm) with
#: ``numpy.random.default_rng(20261214)``, rounded (1 rpm, 0.1 mm/s, 1 MPa, 0.1 mm), and
#: committed before that training run started.  Training never samples them exactly, and
#: no training run may use them in its eval block (checkpoint selection):
#: ``agents.rl.training.eval_scenarios`` refuses them.  Unset keys: the critical point's.
HELD_OUT: tuple[dict, ...] = (
    {"wd_rpm": 133.0, "vd_mm_s": 9.4, "eps_mpa": 57.0, "sigma_mpa": 42.0, "ln_mm": 1.7},
    {"wd_rpm": 119.0, "vd_mm_s": 8.4, "eps_mpa": 46.0, "sigma_mpa": 33.0, "ln_mm": 1.9},
    {"wd_rpm": 93.0, "vd_mm_s": 5.5, "eps_mpa": 36.0, "sigma_mpa": 80.0, "ln_mm": 1.2},
    {"wd_rpm": 119.0, "vd_mm_s": 9.6, "eps_mpa": 81.0, "sigma_mpa": 56.0, "ln_mm": 2.3},
)
DEFAULT_EPISODE_S = 60.0
#: env id -> the controllers that make sense on it by default (None: every registered
#: one).  The rigid-bit rig has no absorber: absorber controllers and the policies
#: trained with it are left out (``--controllers`` may still name them).
ENVS: dict[str, tuple | None] = {
    "DrillString-v0": None,
    "DrillString-Rig4DOF-v0": ("open_loop", "pid", "soft_torque", "z_torque", "lqr", "lqg"),
}

#: starts per (controller, scenario) cell (``scripts/benchmark.py --starts``)
DEFAULT_STARTS = 5
#: the seeded extra settle of a start is drawn uniformly from [0, START_EXTRA_S] [s]
START_EXTRA_S = 5.0
#: the seeded extra rock gap of a start's hanging start is drawn uniformly from
#: [0, START_GAP_M] [m] (:func:`start_gap_m`)
START_GAP_M = 1e-3
#: entropy of the start draws: start k's extra time uses
#: ``numpy.random.default_rng([START_SEED, k])``, its rock gap ``([START_SEED, k, 1])``
START_SEED = 20260501
#: bootstrap resamples and the seed of every interval (the tables are reproducible)
N_RESAMPLES = 9999
BOOTSTRAP_SEED = 12345
CONFIDENCE = 0.95

METRICS = ("si_bha", "si_bit", "ssi", "stick_fraction", "off_bottom_fraction", "rop_mm_s",
           "energy_per_m_mj", "mse_mpa", "return")
#: per-cell interval columns of ``leaderboard.csv`` (SI bha over the starts)
CI_COLUMNS = ("si_bha_lo", "si_bha_hi", "si_bha_iqm", "si_bha_iqm_lo", "si_bha_iqm_hi")
COLUMNS = ("controller", "kind", "scenario", "held_out", *METRICS, *CI_COLUMNS, "obs",
           "seed", "n_seeds", "start_extra_s", "start_gap_m", "wall_s", "terminated", "status",
           "error", *SCENARIO_KEYS)
RUN_COLUMNS = ("controller", "kind", "scenario", "held_out", *METRICS, "obs", "seed",
               "start_extra_s", "start_gap_m", "steps", "wall_s", "terminated", "termination",
               "status", "error", *SCENARIO_KEYS)
_SHORT = {"wd_rpm": "wd", "vd_mm_s": "vd", "kmr_pct": "kmr", "cmr_pct": "cmr",
          "eps_mpa": "eps", "sigma_mpa": "sigma", "kc_mn_m": "kc", "ln_mm": "ln",
          "lp_m": "lp"}


def parse_scenario(text: str) -> dict:
    """``"wd_rpm=90,vd_mm_s=5"`` -> ``{"wd_rpm": 90.0, "vd_mm_s": 5.0}``, validated:
    known keys only, once each, finite numbers, speeds/feeds and rock/bit values > 0,
    percentages in (0, 100] (and in the absorber's range)."""
    out: dict[str, float] = {}
    items = [s.strip() for s in text.split(",") if s.strip()]
    if not items:
        raise argparse.ArgumentTypeError("empty scenario; expected KEY=VAL,... with keys "
                                         + ", ".join(SCENARIO_KEYS))
    for item in items:
        key, sep, val = item.partition("=")
        key, val = key.strip(), val.strip()
        if not sep or not key:
            raise argparse.ArgumentTypeError(f"{item!r} is not KEY=VAL (keys: "
                                             + ", ".join(SCENARIO_KEYS) + ")")
        if key not in SCENARIO_KEYS:
            raise argparse.ArgumentTypeError(f"unknown scenario key {key!r}; known: "
                                             + ", ".join(SCENARIO_KEYS))
        if key in out:
            raise argparse.ArgumentTypeError(f"scenario key {key!r} given twice")
        try:
            v = float(val)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{key}: not a number: {val!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{key}: must be finite, got {val!r}")
        if key.endswith("_pct"):
            if not 0.0 < v <= 100.0:
                raise argparse.ArgumentTypeError(f"{key}: a percentage must be in (0, 100], "
                                                 f"got {val}")
        elif not v > 0.0:
            what = {"wd_rpm": "table speed", "vd_mm_s": "feed"}.get(key, "value")
            raise argparse.ArgumentTypeError(f"{key}: the {what} must be > 0, got {val}")
        out[key] = v
    # the env's own checks (absorber range K >= 0.001 %, C >= 1 %, ...)
    from drill_env.sim.options import check_option
    from drill_env.sim.params import RigParams

    for k, v in out.items():
        try:
            check_option(k, v, RigParams())
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return out


def scenario_name(opts: dict) -> str:
    """A short name for a held-out scenario: ``wd90_vd5``."""
    return "_".join(f"{_SHORT[k]}{opts[k]:g}" for k in SCENARIO_KEYS if k in opts)


def positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return v


def _scenario_values(env) -> dict:
    """All scenario values of the env's current episode (rock and bit from the params)."""
    from drill_env.sim.options import SCENARIO_OPTIONS

    u = env.unwrapped
    ep = u.core.episodes[0]
    p = u.scenario.params
    out = {}
    for k in SCENARIO_KEYS:
        if k in ep.values:
            out[k] = float(ep.values[k])
        else:
            opt = SCENARIO_OPTIONS[k]
            out[k] = float(opt.from_si(getattr(p, opt.param)))
    return out


def worker_init():
    """A benchmark worker process's initialiser (importable, so that a pool spawned from
    a script loaded under another name can use it)."""
    import warnings

    warnings.filterwarnings("ignore", category=UserWarning, module="gymnasium")


def start_extra_s(start: int, extra_max_s: float = START_EXTRA_S) -> float:
    """The seeded extra settle [s] of start ``start`` (deterministic): an integer number
    of milliseconds drawn uniformly from ``[0, round(1000 extra_max_s)]`` by
    ``numpy.random.default_rng([START_SEED, start])``; 0 when ``extra_max_s`` is 0."""
    n = int(round(1000.0 * float(extra_max_s)))
    if n <= 0:
        return 0.0
    return int(np.random.default_rng([START_SEED, int(start)]).integers(0, n + 1)) / 1000.0


def start_gap_m(start: int, gap_max_m: float = START_GAP_M) -> float:
    """The seeded extra rock gap [m] of start ``start``'s hanging start (deterministic):
    an integer number of micrometres drawn uniformly from ``[0, round(1e6 gap_max_m)]``
    by ``numpy.random.default_rng([START_SEED, start, 1])`` (a stream of its own, so
    :func:`start_extra_s` keeps its draws); 0 when ``gap_max_m`` is 0."""
    n = int(round(1e6 * float(gap_max_m)))
    if n <= 0:
        return 0.0
    return int(np.random.default_rng([START_SEED, int(start), 1]).integers(0, n + 1)) * 1e-6


def perturbed_start(extra_s: float, gap_m: float = 0.0):
    """The start of a perturbed episode, for :func:`agents.controllers.runner.run_episode`'s
    ``start``.  With ``gap_m > 0`` the episode starts from the steady start of the
    env's scenario with the rock ``gap_m`` [m] further below the hanging bit
    (:func:`drill_env.sim.simulator.steady_start` of ``Scenario.rock_gap + gap_m``: the
    paper's 60 s start, its own touchdown and developed motion, cached); with
    ``gap_m = 0`` from the env's own start state (the scenario's cached steady start).
    That state is advanced ``extra_s`` seconds under the scenario's nominal inputs
    (those the steady start holds) at the simulator's default step settings (those
    the steady starts are computed at) and the clock reset to 0; ``extra_s = gap_m =
    0`` is the env's start itself."""
    extra_s, gap_m = float(extra_s), float(gap_m)

    def make(scenario, state):
        if extra_s <= 0.0 and gap_m <= 0.0:
            return state
        import dataclasses

        from drill_env.sim.simulator import Simulator, steady_start

        n_cells = state.profile.shape[0]
        if gap_m > 0.0:
            state = steady_start(dataclasses.replace(
                scenario, rock_gap=scenario.rock_gap + gap_m), n_cells=n_cells)
        if extra_s <= 0.0:
            return state
        sim = Simulator(scenario, n_cells=n_cells)
        sim.reset(state)
        sim.advance(extra_s, scenario.nominal_inputs)
        new = sim.state
        new.t = 0.0
        return new

    return make


def run_one(task: dict) -> dict:
    """One (controller, scenario, seed) episode; returns the run row (and traces).

    ``task``: ``entry`` (:class:`agents.controllers.registry.Entry`), ``scenario``, ``options``,
    ``held_out``, ``seed``, ``episode_s``, ``quick``, ``record``, ``keep_going`` and
    optionally ``env_id`` (a key of :data:`ENVS`; default ``DrillString-v0``) and
    ``start_extra_s`` and ``start_gap_m`` (the benchmark protocol's seeded start,
    :func:`perturbed_start`; absent or 0: the plain steady start).  The controller is
    built (``from_env``, with any tuning) on the env's plain reset, so its design does
    not depend on the start.
    """
    extra = float(task.get("start_extra_s") or 0.0)
    gap = float(task.get("start_gap_m") or 0.0)
    t = dict(task, seeds=[int(task["seed"])], start_extras=[extra], start_gaps=[gap],
             record_seed=int(task["seed"]) if task.get("record") else None)
    return run_cell(t)[0]


def run_cell(task: dict) -> list[dict]:
    """All starts of one (controller, scenario) cell, one result per start (as
    :func:`run_one`'s), in order.  ``task`` as :func:`run_one`'s with ``seeds`` (the
    starts), ``start_extras`` and ``start_gaps`` (their :func:`start_extra_s` and
    :func:`start_gap_m`; ``start_gaps`` absent: 0) instead of ``seed``,
    ``start_extra_s`` and ``start_gap_m``, and ``record_seed`` (the start whose traces
    are kept, or None).
    The env and the controller are built once (the controller's design, e.g. a grid
    tuning, is made on the env's plain reset and does not depend on the start); each
    start is then an episode of its own (``env.reset`` from the start's state and
    ``controller.reset``), the same numbers as a fresh env and controller per start.
    ``wall_s`` is the episode's time; the first start's also counts the building."""
    e: registry.Entry = task["entry"]
    seeds = [int(s) for s in task["seeds"]]
    extras = [float(x or 0.0) for x in task["start_extras"]]
    gaps = [float(x or 0.0) for x in task.get("start_gaps") or [0.0] * len(seeds)]
    from agents.controllers.runner import run_episode

    def fail(seed, exc):
        if not task["keep_going"]:
            raise RuntimeError(f"{e.name} on scenario {task['scenario']!r} (seed "
                               f"{seed}) failed:\n{traceback.format_exc()}") from exc

    t0 = time.perf_counter()
    env = ctrl = None
    built = None
    try:
        env = registry.make_env(e, episode_s=task["episode_s"],
                                env_id=task.get("env_id", "DrillString-v0"), **task["options"])
        env.reset(seed=seeds[0])  # the controller's from_env sees the scenario
        ctrl = registry.make(e, env, quick=task["quick"])
    except Exception as exc:
        fail(seeds[0], exc)
        built = exc
    out = []
    for seed, extra, gap in zip(seeds, extras, gaps):
        row = {"controller": e.name, "kind": e.kind, "scenario": task["scenario"],
               "held_out": bool(task["held_out"]), "obs": e.obs, "seed": seed,
               "start_extra_s": extra, "start_gap_m": gap,
               "status": "ok", "error": "", "termination": "", "terminated": False}
        row.update({k: task["options"].get(k, math.nan) for k in SCENARIO_KEYS})
        traces, setpoints = {}, {}
        try:
            if built is not None:
                raise built
            res = run_episode(env, ctrl, seed=seed, record=seed == task.get("record_seed"),
                              start=(perturbed_start(extra, gap) if extra > 0.0 or gap > 0.0
                                     else None))
            row.update({k: float(res.metrics.get(k, math.nan)) for k in METRICS})
            row["steps"] = int(res.steps)
            row["terminated"] = bool(res.metrics.get("terminated", False))
            row["termination"] = res.termination or ""
            if row["terminated"]:
                row["status"] = "terminated"
            row.update(_scenario_values(env))
            sc = env.unwrapped.scenario
            setpoints = {"wd": float(sc.wd), "vd": float(sc.vd)}
            traces = res.traces
        except Exception as exc:
            if built is None:
                fail(seed, exc)
            row.update({k: math.nan for k in METRICS})
            row.update(status="error", error=f"{type(exc).__name__}: {exc}", steps=0)
        t1 = time.perf_counter()
        row["wall_s"] = t1 - t0
        t0 = t1
        out.append({"row": row, "traces": traces, "setpoints": setpoints})
    if env is not None:
        env.close()
    files = repo_files()
    for r in out:
        r["files"] = files
    return out


_ROOT = Path(__file__).resolve().parents[2]


def repo_files() -> list[str]:
    """The repository's source files (``drill_env/``, ``agents/``, relative paths) this
    process has imported: what a run's numbers depend on (the benchmark's provenance)."""
    out = set()
    for m in list(__import__("sys").modules.values()):
        f = getattr(m, "__file__", None)
        if not f:
            continue
        try:
            rel = Path(f).resolve().relative_to(_ROOT)
        except ValueError:
            continue
        if rel.parts[0] in ("drill_env", "agents") and rel.suffix == ".py":
            out.add(rel.as_posix())
    return sorted(out)


def aggregate(runs: list[dict]) -> list[dict]:
    """One row per (controller, scenario): metric means over the seeds, in run order."""
    groups: dict[tuple, list[dict]] = {}
    for r in runs:
        groups.setdefault((r["controller"], r["scenario"]), []).append(r)
    out = []
    for rows in groups.values():
        first = rows[0]
        agg = {k: first[k] for k in ("controller", "kind", "scenario", "held_out", "obs",
                                    *SCENARIO_KEYS)}
        for k in METRICS:  # an errored run has NaN metrics, and so has the mean
            agg[k] = float(np.mean([r[k] for r in rows]))
        si = [r["si_bha"] for r in rows]
        agg["si_bha_lo"], agg["si_bha_hi"] = bootstrap_ci([si])
        agg["si_bha_iqm"] = iqm(si)
        agg["si_bha_iqm_lo"], agg["si_bha_iqm_hi"] = bootstrap_ci([si], "iqm")
        agg["seed"] = ";".join(str(r["seed"]) for r in rows)
        agg["n_seeds"] = len(rows)
        agg["start_extra_s"] = ";".join(f"{r.get('start_extra_s', 0.0):g}" for r in rows)
        agg["start_gap_m"] = ";".join(f"{r.get('start_gap_m', 0.0):g}" for r in rows)
        agg["wall_s"] = float(sum(r["wall_s"] for r in rows))
        agg["terminated"] = any(r["terminated"] for r in rows)
        st = [r["status"] for r in rows]
        agg["status"] = "error" if "error" in st else ("terminated" if "terminated" in st
                                                       else "ok")
        agg["error"] = "; ".join(r["error"] for r in rows if r["error"])
        out.append(agg)
    return out


# -- statistics ---------------------------------------------------------------------------
def iqm(values) -> float:
    """Interquartile mean (rliable's IQM): the mean of the values left after dropping
    ``floor(n / 4)`` of the lowest and of the highest (``scipy.stats.trim_mean(x,
    0.25)``); NaN if any value is NaN or there is none."""
    return float(_iqm(np.asarray(values, dtype=float), axis=-1))


def _iqm(x: np.ndarray, axis: int = -1) -> np.ndarray:
    x = np.sort(np.moveaxis(np.asarray(x, dtype=float), axis, -1), axis=-1)
    n = x.shape[-1]
    if n == 0:
        return np.full(x.shape[:-1], np.nan)
    g = n // 4
    return x[..., g:n - g].mean(axis=-1)


_STATS = {"mean": lambda x, axis=-1: np.mean(x, axis=axis), "iqm": _iqm}


def _strata(strata) -> list[np.ndarray]:
    return [np.asarray(s, dtype=float).ravel() for s in strata]


def point(strata, stat: str = "mean") -> float:
    """The statistic of stratified data: the mean over the strata (scenarios) of each
    stratum's ``stat`` (``"mean"`` or ``"iqm"``) over its values (starts)."""
    xs = _strata(strata)
    if not xs or any(x.size == 0 for x in xs):
        return math.nan
    return float(np.mean([_STATS[stat](x) for x in xs]))


def bootstrap_ci(strata, stat: str = "mean") -> tuple[float, float]:
    """95 % percentile bootstrap interval of :func:`point` (``stat`` over the starts of
    each stratum, averaged over the strata), resampling the starts within each stratum
    (``scipy.stats.bootstrap`` with one sample per stratum, :data:`N_RESAMPLES`, seed
    :data:`BOOTSTRAP_SEED`).  Degenerate cases: all values equal -> ``(v, v)``; a NaN
    value, an empty stratum or a stratum of one value (``K = 1``: no start-to-start
    information) -> ``(nan, nan)``."""
    xs = _strata(strata)
    if not xs or any(x.size < 2 for x in xs) or any(not np.all(np.isfinite(x)) for x in xs):
        return math.nan, math.nan
    allv = np.concatenate(xs)
    if np.all(allv == allv[0]):
        v = point(xs, stat)
        return v, v
    from scipy import stats

    f = _STATS[stat]

    def statistic(*samples, axis=-1):
        return np.mean([f(s, axis=axis) for s in samples], axis=0)

    res = stats.bootstrap(tuple(xs), statistic, n_resamples=N_RESAMPLES, vectorized=True,
                          axis=-1, confidence_level=CONFIDENCE, method="percentile",
                          rng=np.random.default_rng(BOOTSTRAP_SEED))
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    v = point(xs, stat)  # percentile ends can miss the point by rounding when tight
    return min(lo, v), max(hi, v)


def relative_difference_ci(a_strata, b_strata) -> tuple[float, float, float]:
    """``mean(b) / mean(a) - 1`` (stratified means as in :func:`point`) and its 95 %
    bootstrap interval, *paired*: start ``k`` of a scenario is the same start state for
    every controller (:func:`perturbed_start` does not depend on the controller), so
    the same start indices are drawn for ``a`` and ``b`` within each scenario.
    Strata of unequal lengths fall back to independent resampling of ``a`` and ``b``.
    ``(value, lo, hi)``; NaN where undefined (see :func:`bootstrap_ci`)."""
    xa, xb = _strata(a_strata), _strata(b_strata)
    if len(xa) != len(xb) or not xa:
        return math.nan, math.nan, math.nan
    ma, mb = point(xa), point(xb)
    if not (math.isfinite(ma) and math.isfinite(mb)) or ma == 0.0:
        return math.nan, math.nan, math.nan
    v = mb / ma - 1.0
    if any(a.size < 2 or b.size < 2 for a, b in zip(xa, xb)):
        return v, math.nan, math.nan
    from scipy import stats

    paired = all(a.size == b.size for a, b in zip(xa, xb))
    if paired:
        data = tuple(np.stack([a, b]) for a, b in zip(xa, xb))  # (2, K): columns resampled

        def statistic(*samples, axis=-1):
            m = np.mean([s.mean(axis=axis) for s in samples], axis=0)  # (2, B)
            return m[1] / m[0] - 1.0
    else:
        n = len(xa)
        data = tuple(xa) + tuple(xb)

        def statistic(*samples, axis=-1):
            m_a = np.mean([s.mean(axis=axis) for s in samples[:n]], axis=0)
            m_b = np.mean([s.mean(axis=axis) for s in samples[n:]], axis=0)
            return m_b / m_a - 1.0
    if all(np.all(d == d.ravel()[0]) for d in data):
        return v, v, v
    res = stats.bootstrap(data, statistic, n_resamples=N_RESAMPLES, vectorized=True,
                          axis=-1, confidence_level=CONFIDENCE, method="percentile",
                          rng=np.random.default_rng(BOOTSTRAP_SEED))
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return v, min(lo, v), max(hi, v)


def overlap_ranks(items: list[tuple[float, float, float]]) -> list[tuple[int, bool]]:
    """Ranks of ``(value, lo, hi)`` items, lower is better: items whose intervals
    overlap, directly or through a chain of overlapping intervals, form one group and
    share its rank (competition ranking: 1 + the number of items in better groups);
    the flag is True for a shared (tied) rank.  A missing interval (NaN) counts as the
    point; a NaN value ranks last, alone."""
    n = len(items)
    iv = []
    for v, lo, hi in items:
        if not math.isfinite(v):
            iv.append(None)
        else:
            iv.append((lo if math.isfinite(lo) else v, hi if math.isfinite(hi) else v))
    parent = list(range(n))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if iv[i] is not None and iv[j] is not None and \
                    iv[i][0] <= iv[j][1] and iv[j][0] <= iv[i][1]:
                parent[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    order = sorted(groups.values(), key=lambda g: min(
        (items[i][0] for i in g if iv[i] is not None), default=math.inf))
    out: list[tuple[int, bool]] = [(0, False)] * n
    rank = 1
    for g in order:
        for i in g:
            out[i] = (rank, len(g) > 1)
        rank += len(g)
    return out


def fmt_ci(v: float, lo: float, hi: float, spec: str = ".3f") -> str:
    """``0.326 [0.301, 0.352]``; the point alone when the interval is undefined."""
    if not (isinstance(v, (int, float)) and math.isfinite(v)):
        return "–"
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return format(v, spec)
    return f"{format(v, spec)} [{format(lo, spec)}, {format(hi, spec)}]"


def _csv_value(v):
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return v


def write_csv(path: Path, rows: list[dict], columns) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: _csv_value(r.get(k, "")) for k in columns})


def _fmt(v, spec=".3f"):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return format(v, spec)
