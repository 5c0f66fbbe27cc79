"""The benchmark's protocol as data: the scenario suite, the pre-registered held-out
set, the seeded starts and the ``--quick`` settings.

A leaf module (numpy only, the env's option check imported lazily): controllers
(:mod:`agents.controllers.semiactive`), training and evaluation import it without pulling
in the registry or the runner.

**Seeded starts**: a stick-slip episode is chaotic, so one episode per (controller,
scenario) is not a reproducible number.  Each cell is the mean over ``K`` seeded starts
(:data:`DEFAULT_STARTS`), every start an independent developed state: start ``k`` is the
paper's 60 s start with the rock a further :func:`start_gap_m` ``(k)`` below the hanging
bit (integer micrometres uniform in ``[0, START_GAP_M]``, seed ``[START_SEED, k, 1]``: its
own touchdown and developed motion), advanced under the nominal inputs a further
:func:`start_extra_s` ``(k)`` seconds (integer milliseconds uniform in ``[0,
START_EXTRA_S]``, seed ``[START_SEED, k]``: a seeded phase), :func:`perturbed_start`.  The
draws do not depend on the controller, so comparisons are paired.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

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
        from drill_env.task.rig import seeded_start

        return seeded_start(scenario, gap_m, extra_s, n_cells=state.profile.shape[0],
                            state=state)

    return make




#: ``--quick``: its scenarios, episode length [s] and starts per cell
QUICK_SCENARIOS = ("critical", "hard_rock")
QUICK_EPISODE_S = 10.0
QUICK_STARTS = 2


def benchmark_scenarios(quick: bool = False, held_out: bool = True,
                        extra: tuple = ()) -> list[tuple[str, dict, bool]]:
    """The scenarios of a benchmark run, ``(name, reset options, held out)``: the suite
    (``quick``: :data:`QUICK_SCENARIOS`), then with ``held_out`` the pre-registered
    :data:`HELD_OUT` set, then the ``extra`` ones (held out; unset keys: the critical
    point's), each named by :func:`scenario_name` (``_2``, ``_3``, ... against repeats)."""
    names = QUICK_SCENARIOS if quick else tuple(SUITE)
    out = [(n, dict(SUITE[n][0]), False) for n in names]
    taken = set(names)
    for opts in (list(HELD_OUT) if held_out else []) + list(extra):
        base = name = scenario_name(opts)
        i = 2
        while name in taken:
            name, i = f"{base}_{i}", i + 1
        taken.add(name)
        out.append((name, dict(CRITICAL, **opts), True))
    return out
