"""The benchmark's protocol as data: the scenario suite, the pre-registered held-out
sets (:data:`HELD_OUT`, and :data:`HELD_OUT_2` with its starts and primary statistic),
the seeded starts and the ``--quick`` settings.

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
#: The box the held-out sets are drawn from: the randomisation box of
#: ``agents/hyperparams/ppo_residual_rock.yml`` (``randomize``), the training box of the
#: residual policies and of the semi-active laws' tuning (key order: the draw's order)
HELD_OUT_BOX: dict[str, tuple[float, float]] = {
    "wd_rpm": (80.0, 170.0), "vd_mm_s": (4.0, 10.0), "eps_mpa": (30.0, 90.0),
    "sigma_mpa": (30.0, 90.0), "ln_mm": (0.5, 2.6)}
#: decimal digits a drawn scenario's values are rounded to: 1 rpm, 0.1 mm/s, 1 MPa, 0.1 mm
HELD_OUT_DIGITS = {"wd_rpm": 0, "vd_mm_s": 1, "eps_mpa": 0, "sigma_mpa": 0, "ln_mm": 1}


def draw_latin_hypercube(n: int, seed: int, box: dict | None = None,
                         digits: dict | None = None) -> tuple[dict, ...]:
    """``n`` scenarios in ``box`` (default :data:`HELD_OUT_BOX`) as a Latin hypercube
    drawn by ``numpy.random.default_rng(seed)``: for each key in the box's order, the
    ``n`` strata ``[i/n, (i+1)/n)`` of its range in the order ``rng.permutation(n)``, a
    point uniform in each (``rng.uniform(size=n)``), rounded to :data:`HELD_OUT_DIGITS`.
    Every key's range is covered stratum by stratum (both ends of every range within
    ``1/n`` of a scenario: the box's corners are reachable by the pairing); nothing is
    rejected, hard or bistable regions included."""
    box = HELD_OUT_BOX if box is None else box
    digits = HELD_OUT_DIGITS if digits is None else digits
    rng = np.random.default_rng(seed)
    cols = {}
    for k, (lo, hi) in box.items():
        u = (rng.permutation(n) + rng.uniform(size=n)) / n
        cols[k] = [round(float(lo + x * (hi - lo)), digits[k]) for x in u]
    return tuple({k: cols[k][i] for k in box} for i in range(n))


#: seed of the second held-out set's draw (:data:`HELD_OUT_2`)
HELD_OUT_2_SEED = 20261225
#: The second pre-registered held-out set (``scripts/benchmark.py --held-out-set 2``): twelve
#: scenarios of :data:`HELD_OUT_BOX`, ``draw_latin_hypercube(12, HELD_OUT_2_SEED)``, committed
#: before any training or tuning run used that seed or saw these points.  None equals a
#: scenario of :data:`HELD_OUT`, of the semi-active laws' tuning
#: (``agents.controllers.semiactive.TUNING_SCENARIOS``) or of a shipped config's eval block;
#: ``agents.rl.train_config.eval_scenarios`` refuses them like :data:`HELD_OUT`.  Its protocol:
#: :data:`HELD_OUT_2_STARTS` starts per cell and the :data:`HELD_OUT_2_STATISTIC`.
HELD_OUT_2: tuple[dict, ...] = (
    {"wd_rpm": 85.0, "vd_mm_s": 4.4, "eps_mpa": 35.0, "sigma_mpa": 38.0, "ln_mm": 1.2},
    {"wd_rpm": 128.0, "vd_mm_s": 5.6, "eps_mpa": 65.0, "sigma_mpa": 30.0, "ln_mm": 0.6},
    {"wd_rpm": 88.0, "vd_mm_s": 6.5, "eps_mpa": 38.0, "sigma_mpa": 84.0, "ln_mm": 1.7},
    {"wd_rpm": 142.0, "vd_mm_s": 6.4, "eps_mpa": 89.0, "sigma_mpa": 61.0, "ln_mm": 1.0},
    {"wd_rpm": 110.0, "vd_mm_s": 9.3, "eps_mpa": 72.0, "sigma_mpa": 58.0, "ln_mm": 0.7},
    {"wd_rpm": 153.0, "vd_mm_s": 7.2, "eps_mpa": 58.0, "sigma_mpa": 85.0, "ln_mm": 2.3},
    {"wd_rpm": 105.0, "vd_mm_s": 8.5, "eps_mpa": 83.0, "sigma_mpa": 43.0, "ln_mm": 1.1},
    {"wd_rpm": 169.0, "vd_mm_s": 9.8, "eps_mpa": 65.0, "sigma_mpa": 78.0, "ln_mm": 1.5},
    {"wd_rpm": 157.0, "vd_mm_s": 4.8, "eps_mpa": 46.0, "sigma_mpa": 46.0, "ln_mm": 1.8},
    {"wd_rpm": 139.0, "vd_mm_s": 8.8, "eps_mpa": 42.0, "sigma_mpa": 71.0, "ln_mm": 2.5},
    {"wd_rpm": 101.0, "vd_mm_s": 5.4, "eps_mpa": 55.0, "sigma_mpa": 67.0, "ln_mm": 2.1},
    {"wd_rpm": 121.0, "vd_mm_s": 7.7, "eps_mpa": 79.0, "sigma_mpa": 52.0, "ln_mm": 2.2},
)
#: Starts per cell of a run with :data:`HELD_OUT_2` (the default ``--starts`` of
#: ``--held-out-set 2``/``both``), from ``scripts/power.py`` on the session-19 benchmark's
#: runs (K = 5 on 10 scenarios; main track 1,050 runs, field track 700), ``--part all`` and
#: ``--part held``: the planning SD is the upper 80 % limit of the between-start SD of the
#: per-start paired log-ratios, the power the shifted t at the set's own degrees of freedom.
#: Then 12 scenarios x 8 starts resolve a 5 % relative difference at 80 % power (two-sided
#: 0.05) with the IQM for every comparison of the claims (each RL pool against the two best
#: non-oracle classical controllers, MPC against MPC-LQG; full, surface and field): the
#: largest K asked is 8 (the surface pool against ``mpc_lqg``, old held-out set; the mean
#: there needs 16, its bistable cell), the field pool against ``mpc_lqg`` needs 4.  K = 8
#: also makes the IQM's trim (2 of 8 from each end) hold a tail of one start in twelve out
#: of a cell with probability 0.976 (``agents.bench.power.trim_failure``; K = 6: 0.917).
#: K does not reduce the seed-to-seed spread of a training configuration (SD of the seeds'
#: mean log-ratios 0.08-0.22 with 3 seeds), which then dominates a pool's comparison.  On
#: the set itself (the three-controller demonstration run, ``scripts/power.py --part held``)
#: the paired SDs are larger (IQM 0.11-0.20: its bit-bounce corner) and 12 x 8 resolves
#: 3.4-6.0 % at 80 % power.
HELD_OUT_2_STARTS = 8
#: The primary statistic of :data:`HELD_OUT_2`, fixed before it is run: per scenario the
#: interquartile mean over the starts (``agents.bench.stats.iqm``), averaged over the
#: scenarios; ranks, groups and claims on the set use it, the mean is shown beside it.
#: Why (the session-19 runs): the one outlying start of the old held-out set (start 4 of
#: ``wd119_vd9.6_eps81_sigma56_ln2.3``, bit bounce) is the same start for every controller
#: (21 of 21 on the main track, 13 of 14 on the field track), 2-40 times the cell's median,
#: so it is a property of the start, not of the controller; with the mean that one episode
#: sets the held-out figure (LQG 8.14, its IQM 1.02) and doubles the paired SD of the
#: surface pool's comparison (0.20 vs 0.095 with the IQM), while a controller that fails on
#: more than a quarter of the starts (Z-torque's hard-rock cell, 4 of 5) still shows in the
#: IQM.
HELD_OUT_2_STATISTIC = "iqm"
#: How :data:`HELD_OUT_2`'s scenarios are combined, fixed before its full run: the geometric
#: mean over the scenarios of each one's :data:`HELD_OUT_2_STATISTIC` (a relative difference
#: is then the geometric mean of the per-scenario ratios: every scenario weighted alike, the
#: equal-weight log-ratio that :data:`HELD_OUT_2_STARTS` was planned on).  Why not the
#: arithmetic mean: the set's Latin hypercube reaches the box's hard-rock, high-feed corner,
#: where every controller bounces the bit (three of the twelve scenarios at SI 2.5-23 under
#: SoftTorque + fixed absorber, MPC-LQG and a residual PPO seed, the others 0.2-0.9); with the
#: arithmetic mean those three carry 86 % of the weight and the paired interval of SoftTorque
#: + fixed absorber against MPC-LQG is [-9, +18] % (geometric: [-1, +8] %).  Decided after a
#: three-controller demonstration run (``--controllers soft_torque_fixed,mpc_lqg,
#: ppo_residual_rock_s1``) showed those levels; both aggregations order those three alike.
HELD_OUT_2_AGGREGATE = "geo"
#: the held-out sets by name (``--held-out-set``)
HELD_OUT_SETS: dict[str, tuple[dict, ...]] = {"1": HELD_OUT, "2": HELD_OUT_2}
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


def held_out_sets(which: str) -> tuple[str, ...]:
    """The set names of ``--held-out-set`` ``which`` (``1``, ``2`` or ``both``)."""
    if which == "both":
        return tuple(HELD_OUT_SETS)
    if which not in HELD_OUT_SETS:
        raise ValueError(f"held-out set {which!r}: one of {', '.join(HELD_OUT_SETS)}, both")
    return (which,)


def held_out_2_names() -> frozenset:
    """The scenario names (:func:`scenario_name`) of :data:`HELD_OUT_2`: a run's rows of
    the second set."""
    return frozenset(scenario_name(h) for h in HELD_OUT_2)


def benchmark_scenarios(quick: bool = False, held_out: bool = True,
                        extra: tuple = (), held_out_set: str = "1"
                        ) -> list[tuple[str, dict, bool]]:
    """The scenarios of a benchmark run, ``(name, reset options, held out)``: the suite
    (``quick``: :data:`QUICK_SCENARIOS`), then with ``held_out`` the pre-registered sets
    of ``held_out_set`` (``1``: :data:`HELD_OUT`, ``2``: :data:`HELD_OUT_2`, ``both``),
    then the ``extra`` ones (held out; unset keys: the critical point's), each named by
    :func:`scenario_name` (``_2``, ``_3``, ... against repeats)."""
    names = QUICK_SCENARIOS if quick else tuple(SUITE)
    out = [(n, dict(SUITE[n][0]), False) for n in names]
    taken = set(names)
    sets = [h for k in held_out_sets(held_out_set) for h in HELD_OUT_SETS[k]] if held_out else []
    for opts in sets + list(extra):
        base = name = scenario_name(opts)
        i = 2
        while name in taken:
            name, i = f"{base}_{i}", i + 1
        taken.add(name)
        out.append((name, dict(CRITICAL, **opts), True))
    return out
