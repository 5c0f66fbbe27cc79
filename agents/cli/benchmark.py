#!/usr/bin/env python3
"""The benchmark: every controller over a scenario suite, ranked by smoothness.

Each run is one episode of ``DrillString-v0`` (:func:`agents.controllers.runner.run_episode`) of one
registered controller (:mod:`agents.controllers.registry`, in the observation mode the registry
gives it) at one scenario and start, lasting ``--episode-s`` seconds.  The scenario is
passed to the env as its constructor defaults, so a controller's ``from_env`` tunes for
it (on the env's plain reset: the design does not depend on the start).  Runs are
independent: a run builds its env and controller from its own inputs only, so the
numbers do not depend on ``--workers`` or on the order runs finish.

Statistical protocol.  A stick-slip episode is chaotic: one episode per cell is a number
another machine does not reproduce.  So every (controller, scenario) cell is the mean
over ``K`` seeded starts (``--starts K``, default 5; ``--quick`` 2; ``--seeds`` is the old
name of the same option), each an independent developed state: start ``k`` is the
paper's 60 s start with the rock a further ``agents.bench.suite.start_gap_m(k)`` below the
hanging bit (integer micrometres drawn uniformly from ``[0, --start-gap-mm]``, default
1 mm, by ``numpy.random.default_rng([20260501, k, 1])``: its own touchdown and 60 s of
developing motion, cached like the plain steady start), advanced under the nominal
inputs for a further ``agents.bench.suite.start_extra_s(k)`` seconds (integer milliseconds
drawn uniformly from ``[0, --start-extra-s]``, default 5 s, two stick-slip periods of
the slowest suite scenario, by ``numpy.random.default_rng([20260501, k])``: a seeded
phase where the motion is periodic).  Phases of one steady start alone would share its
long-lived regime (which the last bits of the start decide in some scenarios), so the
interval would cover the phase but not the basin (:func:`agents.bench.suite.perturbed_start`;
nothing in ``drill_env`` changes: the env's reset loads that state instead of the plain
steady start, ``agents.controllers.runner.run_episode(start=...)``).  The draws do not depend on
the controller, so start ``k`` is the same state for every controller and comparisons
are paired.  ``--start-extra-s 0 --start-gap-mm 0`` runs every start from the plain
steady start (with ``--starts 1``: the old single-episode benchmark).  Intervals are 95 % percentile
bootstraps (``scipy.stats.bootstrap``, 9999 resamples, a fixed seed, so the tables are
reproducible), the starts resampled within each scenario: per cell, per controller
over the suite (scenarios x starts) and over the held-out set, and for the relative
differences of the claims (paired).  Controllers whose intervals overlap (directly or
through a chain) share a rank, marked ``=``.  RL rows also give the interquartile mean
(IQM, rliable's robust statistic: the mean of each scenario's middle half of the starts,
averaged over the scenarios) with its interval, and how many training seeds stand
behind the policy (the protocol asks for >= 3; the shipped policies have 1).

The scenario suite (:data:`SUITE`; the absorber starts rigid, 100 %/100 %, in each):

==============  =============================================================
``critical``    the paper's critical point: 120 rpm, 7 mm/s
``low_speed``   90 rpm, 5 mm/s (slower table and feed: deeper stick-slip)
``high_speed``  150 rpm, 7 mm/s
``high_feed``   120 rpm, 9 mm/s
``hard_rock``   120 rpm, 7 mm/s in harder rock: eps 60 MPa, sigma 60 MPa (45/45)
``worn_bit``    120 rpm, 7 mm/s with a worn bit: wear flat 2 mm per blade (1.2)
==============  =============================================================

The pre-registered held-out scenarios (:data:`agents.bench.suite.HELD_OUT`, four points drawn
from the RL training box before the policies were trained) run too, ``held_out=True``
(``--no-held-out`` leaves them out; ``--quick`` leaves them out unless ``--held-out``).
``--quick`` runs ``critical`` and ``hard_rock`` for 10 s with cheap tunings (the
registry's ``quick_kwargs``, e.g. a 3 x 2 absorber grid).  ``--scenario`` adds held-out
scenarios (``held_out=True``), e.g. ``--scenario wd_rpm=90,vd_mm_s=5`` (unset keys: the
critical point's values).

Tracks (``--track``).  ``main`` (the default) runs every controller in its registered
observation mode (``full`` or ``surface``: exact signals).  ``field`` runs the same
protocol under the env's ``sensing="field"`` preset (:mod:`drill_env.task.sensing`: noisy
surface signals, the downhole ones through mud-pulse telemetry, actuator dynamics), every
controller in observation mode ``"field"`` (the physical-signal controllers then read
only the field sensors, :class:`agents.controllers.base.Measurements`); by default the non-oracle
classical controllers whose class has a ``field`` mode and the policies trained under
the preset (:func:`track_controllers`).  Each track has its own README block
(:data:`MARKERS`).  Both tables add the best non-oracle classical controller and the best
RL entry per observation mode (:func:`by_observation`).

Outputs (in ``--out DIR``, default ``results/``):

* ``leaderboard.csv`` -- one row per (controller, scenario): ``controller, kind,
  scenario, held_out, si_bha, si_bit, ssi, stick_fraction, off_bottom_fraction,
  rop_mm_s, energy_per_m_mj, mse_mpa, return``, the interval of SI (BHA) over the
  starts ``si_bha_lo, si_bha_hi`` and its IQM ``si_bha_iqm, si_bha_iqm_lo,
  si_bha_iqm_hi``, ``obs, seed, n_seeds, start_extra_s, wall_s, terminated, status,
  error`` and the scenario's values (``wd_rpm, vd_mm_s, kmr_pct, cmr_pct, eps_mpa,
  sigma_mpa, kc_mn_m, ln_mm, lp_m``); metrics are the mean over the starts (``seed``
  and ``start_extra_s`` list them, ``wall_s`` is their sum, ``terminated`` is True if
  any terminated);
* ``runs.csv`` -- the same per (controller, scenario, start);
* ``controllers.csv`` -- one row per controller: suite and held-out rank (``_tie``),
  number of values, mean SI (BHA) with its interval, IQM with its interval, the suite
  SI (bit), ``training_seeds`` (RL);
* ``leaderboard.json`` -- the controllers, the cells, the claims and the provenance;
* ``provenance.json`` -- the command, K, the git commit and dirty state, the physics
  hashes (``drill_env.sim.simulator.physics_hash``, the steady-start cache's code hash),
  the package versions (numpy, scipy, numba, gymnasium, stable-baselines3, torch,
  control), the CPU model and its avx2/fma/avx512f flags, the SHA-256 of every input
  file and the wall time;
* ``leaderboard.md`` -- the leaderboard as Markdown: the ranking, the critical
  scenario, SI (BHA) per scenario, and the claims computed from them (best RL against
  best classical with the paired-bootstrap interval of the relative difference, ...);
  ``--update-readme`` writes it with the command, a one-line provenance summary and a
  metadata comment (SHA-256 of the block and of its input files) that
  ``tests/test_readme_generated.py`` checks;
* ``critical_traces.png`` -- bit speed and BHA/bit axial velocity of each controller
  on the critical scenario (start 0).

Examples (from the repository root)::

    python scripts/benchmark.py                                  # the full benchmark
    python scripts/benchmark.py --quick --out /tmp/bench        # CI
    python scripts/benchmark.py --controllers open_loop,pid --scenario wd_rpm=100,ln_mm=3
    python scripts/benchmark.py --update-readme README.md --no-progress --variants  # the README's block
    python scripts/benchmark.py --track field --update-readme README.md --no-progress  # the field block

RL policies are code (their files are pickles): only the policies of
``agents/policies`` (``$DRILL_ENV_POLICY_DIR``) whose files are listed with matching
SHA-256 in its ``MANIFEST`` are run (:mod:`agents.controllers.registry`); every other ``*.zip`` there,
or one with a bad sidecar, is refused with one line on stderr (the file and why) and
left out of the run, which goes on.  ``--allow-untrusted PATH`` runs the policy PATH
anyway, after printing the files it will unpickle and their SHA-256.

Exit status: 0 on success, 2 on a bad argument (before anything runs; a refused policy
named in ``--controllers``), 1 when a controller cannot be imported or a run raised
(with ``--keep-going`` the other runs finish and the failed ones are reported with
``status=error``).
"""

from __future__ import annotations

import os

# One BLAS thread, in this process and (inherited) in the workers, set before numpy is
# imported: a multithreaded BLAS changes the rounding of the model-based designs (LQR's
# Riccati solve) with the thread count, and the stick-slip dynamics amplify that into
# different episodes -- results would depend on the machine and on --workers.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import math
import shlex
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]

from agents.cli import common as _cli
from agents.controllers import registry  # light: controllers are imported lazily
from agents.bench.suite import (COLUMNS, CRITICAL, DEFAULT_EPISODE_S, METRICS, RUN_COLUMNS, ENVS,
                                HELD_OUT, SCENARIO_KEYS, SUITE, _fmt, positive_float,
                                positive_int, aggregate, parse_scenario, run_one, scenario_name,
                                write_csv)
from agents.bench.suite import (BOOTSTRAP_SEED, CONFIDENCE, DEFAULT_STARTS, N_RESAMPLES,
                                START_EXTRA_S, START_GAP_M, START_SEED, bootstrap_ci, fmt_ci,
                                overlap_ranks, point, relative_difference_ci, run_cell,
                                start_extra_s, start_gap_m)

QUICK_SCENARIOS = ("critical", "hard_rock")
QUICK_EPISODE_S = 10.0
QUICK_STARTS = 2

MARK_START, MARK_END = "<!-- leaderboard:start -->", "<!-- leaderboard:end -->"
#: the benchmark's tracks: what the controllers observe (module docstring, "Tracks")
TRACKS = ("main", "field")
#: each track's README block markers
MARKERS = {"main": (MARK_START, MARK_END),
           "field": ("<!-- leaderboard-field:start -->", "<!-- leaderboard-field:end -->")}


def track_controllers(track: str) -> list[str]:
    """The registered controllers a track runs by default: ``main`` every entry but the
    field policies (its entries observe ``full`` or ``surface``); ``field`` the
    non-oracle classical controllers whose class supports the ``field`` observation
    mode (run with it) and the policies trained under the ``field`` preset."""
    out = []
    for n, e in registry.REGISTRY.items():
        if track == "main":
            if e.obs != "field":
                out.append(n)
        elif e.kind == "rl":
            if e.obs == "field":
                out.append(n)
        elif not e.oracle and "field" in getattr(registry.load_class(e), "obs_modes", ()):
            out.append(n)
    return out


# -- arguments ---------------------------------------------------------------------------
def _controller_list(text: str) -> list[str]:
    out = [s.strip() for s in text.split(",") if s.strip()]
    if not out:
        raise argparse.ArgumentTypeError("empty controller list")
    return out


def build_parser() -> argparse.ArgumentParser:
    suite = "; ".join(f"{k}: {d}" for k, (_, d) in SUITE.items())
    ap = argparse.ArgumentParser(
        formatter_class=_cli.HelpFormatter,
        prog="benchmark.py",
        description="Benchmark every controller over the scenario suite (" + suite + ") "
                    "and write the leaderboard (CSV, Markdown) and the critical scenario's "
                    "trace plots.",
        epilog="Registered controllers: " + ", ".join(
            f"{n} ({e.kind}, obs {e.obs})" for n, e in registry.REGISTRY.items()))
    ap.add_argument("--quick", action="store_true",
                    help=f"short run for CI: --episode-s {QUICK_EPISODE_S:g}, scenarios "
                         f"{', '.join(QUICK_SCENARIOS)}, cheap tunings (explicit "
                         "--episode-s still wins)")
    ap.add_argument("--out", type=Path, default=Path("results"), metavar="DIR",
                    help="output folder (default results/)")
    ap.add_argument("--controllers", type=_controller_list, metavar="A,B,...",
                    help="controllers to run, comma-separated (default: all registered)")
    ap.add_argument("--episode-s", type=positive_float, metavar="S",
                    help=f"episode length [s] (default {DEFAULT_EPISODE_S:g}, --quick "
                         f"{QUICK_EPISODE_S:g})")
    ap.add_argument("--starts", "--seeds", dest="starts", type=positive_int, metavar="K",
                    help=f"seeded starts 0..K-1 per (controller, scenario): start k is the "
                         f"steady start of a rock U[0, --start-gap-mm] further below the "
                         f"hanging bit (seed [{START_SEED}, k, 1]) advanced a further U[0, "
                         f"--start-extra-s] seconds (seed [{START_SEED}, k]); the cell is "
                         f"their mean "
                         f"(default {DEFAULT_STARTS}, --quick {QUICK_STARTS}; --seeds is the "
                         "old name of the same option)")
    ap.add_argument("--start-extra-s", type=float, default=START_EXTRA_S, metavar="S",
                    help=f"the largest extra settle of a start [s] (default "
                         f"{START_EXTRA_S:g}: two stick-slip periods of the slowest suite "
                         "scenario); 0: every start is the plain steady start (the old "
                         "single-episode benchmark)")
    ap.add_argument("--start-gap-mm", type=float, default=1e3 * START_GAP_M, metavar="MM",
                    help=f"the largest extra rock gap of a start's hanging start [mm] "
                         f"(default {1e3 * START_GAP_M:g}: each start its own touchdown and "
                         "developed motion); 0: every start is a phase of the plain steady "
                         "start")
    ap.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1, metavar="N",
                    help="worker processes over runs (default: the core count, %(default)s "
                         "here; 1: in-process); results do not depend on it")
    ap.add_argument("--scenario", type=parse_scenario, action="append", default=[],
                    metavar="KEY=VAL,...",
                    help="extra held-out scenario (repeatable); keys: "
                         + ", ".join(SCENARIO_KEYS) + "; unset keys take the critical "
                         "point's values (120 rpm, 7 mm/s, absorber 100 %%/100 %%, "
                         "default rock and bit)")
    ap.add_argument("--held-out", action=argparse.BooleanOptionalAction, default=None,
                    help="add the benchmark's pre-registered held-out scenarios "
                         "(agents.bench.suite.HELD_OUT, before any --scenario; default: on, "
                         "off with --quick)")
    ap.add_argument("--track", default="main", choices=TRACKS,
                    help="main: every controller in its own observation mode (full or "
                         "surface, exact signals); field: every controller under the env's "
                         "sensing='field' preset (noisy surface signals, the downhole ones "
                         "through mud-pulse telemetry, actuator dynamics), the non-oracle "
                         "classical controllers that support it and the policies trained "
                         "under it; its README block has its own markers (default main)")
    ap.add_argument("--env", default="DrillString-v0", choices=tuple(ENVS),
                    help="the rig configuration (default DrillString-v0; "
                         "DrillString-Rig4DOF-v0: the thesis's rigid-bit rig, with the "
                         "controllers that need no absorber by default)")
    ap.add_argument("--variants", action="store_true",
                    help="also run the literature's variant models (RGD, Besselink, Liu "
                         "8-DOF) with their controllers (open loop, top-drive impedance) "
                         "and add their table (variants.csv/.md)")
    ap.add_argument("--update-readme", type=Path, metavar="README",
                    help=f"replace the block between {MARK_START} and {MARK_END} in this "
                         "file with the generated leaderboard and the command (the markers "
                         "must exist; default: no file is changed)")
    ap.add_argument("--keep-going", action="store_true",
                    help="record a run that raises as status=error and go on (exit 1 at "
                         "the end) instead of stopping at the first failure")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--allow-untrusted", type=Path, action="append", default=[],
                    metavar="PATH",
                    help="also run the policy .zip PATH (repeatable) although it is not "
                         "listed with matching hashes in the policy directory's MANIFEST; "
                         "prints the files it will unpickle first. Policies are code: "
                         "only for files you trust (default: none)")
    return ap


def check_markers(text: str, track: str = "main") -> tuple[int, int]:
    """Positions (end of the start marker, start of the end marker) of ``track``'s
    block; ``ValueError`` if the markers are missing, repeated or out of order."""
    start, end = MARKERS[track]
    ns, ne = text.count(start), text.count(end)
    if ns != 1 or ne != 1:
        raise ValueError(f"needs exactly one {start} and one {end} (found {ns} and {ne})")
    i, j = text.index(start) + len(start), text.index(end)
    if j < i:
        raise ValueError(f"{end} comes before {start}")
    return i, j


def _fail(msg: str):
    """A user error found after parsing: one line on stderr, exit status 2."""
    print(f"benchmark.py: error: {msg}", file=sys.stderr)
    raise SystemExit(2)


def parse_args(argv=None) -> argparse.Namespace:
    """Parse and validate everything (argparse error, exit 2, before anything runs).

    The RL policies are discovered here (:func:`agents.controllers.registry.discover_policies`):
    only those listed with matching SHA-256 in the policy directory's ``MANIFEST`` are
    registered; each refused one is reported on one line (file and reason) and left
    out, and naming it in ``--controllers`` is an error (exit 2).  ``--allow-untrusted
    PATH`` registers PATH anyway, after printing what it will unpickle."""
    ap = build_parser()
    a = ap.parse_args(argv)
    a.argv = list(sys.argv[1:] if argv is None else argv)
    if a.episode_s is None:
        a.episode_s = QUICK_EPISODE_S if a.quick else DEFAULT_EPISODE_S
    if a.starts is None:
        a.starts = QUICK_STARTS if a.quick else DEFAULT_STARTS
    if not (math.isfinite(a.start_extra_s) and 0.0 <= a.start_extra_s <= 60.0):
        ap.error(f"--start-extra-s must be in [0, 60] s, got {a.start_extra_s:g}")
    if not (math.isfinite(a.start_gap_mm) and 0.0 <= a.start_gap_mm <= 100.0):
        ap.error(f"--start-gap-mm must be in [0, 100] mm, got {a.start_gap_mm:g}")
    for p in a.allow_untrusted:
        if p.suffix != ".zip" or not p.is_file():
            _fail(f"--allow-untrusted {p}: no policy file (an SB3 model .zip)")
    try:
        registry.discover_policies(
            allow_untrusted=a.allow_untrusted,
            report=lambda line: print(f"benchmark.py: {line}", file=sys.stderr))
    except registry.PolicyRefused as exc:
        _fail(f"--allow-untrusted: {exc}")
    if a.track == "field" and (a.variants or a.env != "DrillString-v0"):
        ap.error("--track field is the main rig (DrillString-v0) only, without --variants")
    if a.controllers is None:
        try:
            a.controllers = list(ENVS[a.env] or track_controllers(a.track))
        except registry.ControllerImportError as exc:
            _fail(str(exc))
    refused = [c for c in a.controllers if c not in registry.REGISTRY
               and c in registry.REFUSED]
    if refused:
        why = registry.REFUSED[refused[0]]
        _fail(f"controller {refused[0]!r} refused: {why}"
              + (" (--allow-untrusted PATH runs it anyway)"
                 if registry.MANIFEST_NAME in why else ""))
    unknown = [c for c in a.controllers if c not in registry.REGISTRY]
    if unknown:
        ap.error(f"unknown controller(s) {', '.join(unknown)}; registered: "
                 + ", ".join(registry.REGISTRY))
    if len(set(a.controllers)) != len(a.controllers):
        ap.error("a controller is listed twice in --controllers")
    names = QUICK_SCENARIOS if a.quick else tuple(SUITE)
    a.scenarios = [(n, dict(SUITE[n][0]), False) for n in names]
    taken = set(names)
    if a.held_out is None:
        a.held_out = not a.quick
    for opts in (list(HELD_OUT) if a.held_out else []) + a.scenario:
        full = dict(CRITICAL, **opts)
        base = name = scenario_name(opts)
        i = 2
        while name in taken:
            name, i = f"{base}_{i}", i + 1
        taken.add(name)
        a.scenarios.append((name, full, True))
    if a.update_readme is not None:
        p = a.update_readme
        if not p.is_file():
            ap.error(f"--update-readme: no file {p}")
        try:
            check_markers(p.read_text(), a.track)
        except ValueError as exc:
            ap.error(f"--update-readme {p}: {exc}")
    return a


# -- runs --------------------------------------------------------------------------------
from agents.bench.suite import worker_init as _worker_init  # noqa: E402  (importable by workers)


def build_tasks(a: argparse.Namespace) -> list[dict]:
    """One task per (controller, scenario) cell with its ``--starts`` starts
    (:func:`agents.bench.suite.run_cell`: the controller is built once per cell)."""
    tasks = []
    seeds = list(range(a.starts))
    extras = [start_extra_s(k, a.start_extra_s) for k in seeds]
    gaps = [start_gap_m(k, 1e-3 * a.start_gap_mm) for k in seeds]
    for name in a.controllers:
        e = registry.get(name)
        if a.track == "field" and e.obs != "field":
            e = registry.with_obs(name, "field")
        for scen, opts, held in a.scenarios:
            tasks.append({"entry": e, "scenario": scen, "options": opts, "env_id": a.env,
                          "seeds": seeds, "start_extras": extras, "start_gaps": gaps,
                          "held_out": held,
                          "episode_s": a.episode_s, "quick": a.quick,
                          "record_seed": 0 if scen == "critical" else None,
                          "keep_going": a.keep_going})
    return tasks


def run_all(tasks: list[dict], workers: int, progress: bool) -> list[dict]:
    """Run the cells (in a process pool when ``workers > 1``); the runs' results in
    task order, then start order.  The bar counts runs (episodes) and shows the ETA."""
    from tqdm.auto import tqdm

    bar = tqdm(total=sum(len(t["seeds"]) for t in tasks), unit="run", desc="benchmark",
               disable=not progress, file=sys.stderr)
    results: list[list[dict] | None] = [None] * len(tasks)

    def done(i, rs):
        results[i] = rs
        row = rs[-1]["row"]
        si = [r["row"].get("si_bha", math.nan) for r in rs]
        bar.set_postfix_str(f"{row['controller']} @ {row['scenario']}: SI "
                            + "/".join(f"{x:.3g}" for x in si), refresh=False)
        bar.update(len(rs))

    try:
        workers = min(workers, len(tasks))
        if workers <= 1:
            _worker_init()
            for i, t in enumerate(tasks):
                done(i, run_cell(t))
        else:
            import multiprocessing as mp

            with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                     initializer=_worker_init) as ex:
                futs = {ex.submit(run_cell, t): i for i, t in enumerate(tasks)}
                try:
                    for f in as_completed(futs):
                        done(futs[f], f.result())
                except BaseException:
                    ex.shutdown(wait=False, cancel_futures=True)
                    raise
    finally:
        bar.close()
    return [r for rs in results for r in rs]  # type: ignore[union-attr]


# -- outputs -----------------------------------------------------------------------------
def _per_start(runs: list[dict]) -> dict:
    """controller -> scenario -> that cell's run rows, in start (seed) order."""
    out: dict = {}
    for r in runs:
        out.setdefault(r["controller"], {}).setdefault(r["scenario"], []).append(r)
    for rs in out.values():
        for v in rs.values():
            v.sort(key=lambda r: r["seed"])
    return out


def _stats(cells: dict, names: list[str], key: str = "si_bha") -> dict:
    """Mean and IQM with their intervals over ``names`` x starts (stratified by
    scenario); NaN when a scenario is missing or a value is not finite."""
    nan = {"mean": math.nan, "lo": math.nan, "hi": math.nan, "iqm": math.nan,
           "iqm_lo": math.nan, "iqm_hi": math.nan, "n": 0, "strata": []}
    if not names or any(n not in cells for n in names):
        return nan
    strata = [[r[key] for r in cells[n]] for n in names]
    if not all(math.isfinite(v) for s in strata for v in s):
        return dict(nan, n=sum(map(len, strata)), strata=strata)
    lo, hi = bootstrap_ci(strata)
    qlo, qhi = bootstrap_ci(strata, "iqm")
    return {"mean": point(strata), "lo": lo, "hi": hi, "iqm": point(strata, "iqm"),
            "iqm_lo": qlo, "iqm_hi": qhi, "n": sum(map(len, strata)), "strata": strata}


def _sidecar(entry) -> dict:
    path = entry.kwargs.get("path") if entry is not None else None
    if not path:
        return {}
    try:
        meta = json.loads(Path(path).with_suffix(".json").read_text())
    except (OSError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def seed_group(entry) -> str | None:
    """The training configuration an RL policy is one seed of: its sidecar's
    ``seed_group`` if set, else the stem of its ``config`` file (what
    ``scripts/ship_policy.py`` records: policies trained by the same config file with
    different seeds share it), or None."""
    if entry is None or entry.kind != "rl":
        return None
    meta = _sidecar(entry)
    g = meta.get("seed_group")
    if not (isinstance(g, str) and g) and isinstance(meta.get("config"), str):
        g = Path(meta["config"]).stem
    return g if isinstance(g, str) and g else None


def pooled_rows(rows: list[dict], runs: list[dict], group_of=None
                ) -> tuple[list[dict], list[dict], dict]:
    """The seed groups of two or more policies (``group_of(controller name)``, default
    :func:`seed_group` of its registry entry) as one more controller each,
    ``<group> (N seeds)``, whose cells pool the members' runs (seeds x starts per
    scenario): ``(rows, runs, {pooled name: member names})`` to append."""
    if group_of is None:
        group_of = lambda c: seed_group(registry.REGISTRY.get(c))  # noqa: E731
    members: dict[str, list[str]] = {}
    for ctrl in dict.fromkeys(r["controller"] for r in rows):
        g = group_of(ctrl)
        if g is not None:
            members.setdefault(g, []).append(ctrl)
    new_rows, new_runs, groups = [], [], {}
    for g, ms in members.items():
        if len(ms) < 2:
            continue
        name = f"{g} ({len(ms)} seeds)"
        groups[name] = ms
        pooled = [dict(r, controller=name) for m in ms for r in runs if r["controller"] == m]
        # seeds x starts: a start index that stays unique within the pooled cell
        for k, r in enumerate(pooled):
            r["seed"] = k
        new_runs += pooled
        new_rows += aggregate(pooled)
    return new_rows, new_runs, groups


def training_seeds(entry) -> int | None:
    """How many training runs (seeds) stand behind an RL policy: the sidecar's
    ``training_seeds`` (a list) if it has one, else 1 (one run, its ``seed``); None for
    a classical controller."""
    if entry.kind != "rl":
        return None
    path = entry.kwargs.get("path")
    if path:
        side = Path(path).with_suffix(".json")
        try:
            meta = json.loads(side.read_text())
        except (OSError, ValueError):
            meta = {}
        seeds = meta.get("training_seeds")
        if isinstance(seeds, list) and seeds:
            return len(seeds)
    return 1


def leaderboard(rows: list[dict], scenarios: list[tuple], runs: list[dict] | None = None,
                group_of=None) -> dict:
    """The ranking: per controller its critical-scenario row (means over the starts),
    its cells' per-start values, and the suite and held-out statistics of SI (BHA)
    (:func:`_stats`: mean and IQM over scenarios x starts with 95 % bootstrap
    intervals).  Ranked by the suite mean, controllers whose suite intervals overlap
    sharing a rank (:func:`agents.bench.suite.overlap_ranks`); the held-out ranks likewise.
    RL policies that are seeds of one training configuration (``group_of``, see
    :func:`pooled_rows`) get a pooled row as well (seeds x starts), which the claims
    use."""
    runs = rows if runs is None else runs
    p_rows, p_runs, groups = pooled_rows(rows, runs, group_of)
    rows, runs = rows + p_rows, runs + p_runs
    in_group = {m: g for g, ms in groups.items() for m in ms}
    by = {}
    for r in rows:
        by.setdefault(r["controller"], {})[r["scenario"]] = r
    cells_all = _per_start(runs)
    suite = [n for n, _, held in scenarios if not held]
    held = [n for n, _, h in scenarios if h]
    ranking = []
    for ctrl, rs in by.items():
        cells = cells_all.get(ctrl, {})
        first = next(iter(rs.values()))
        entry = registry.REGISTRY.get(ctrl)
        d = {"controller": ctrl, "kind": first["kind"], "obs": first["obs"],
             "crit": rs.get("critical"), "rows": rs, "cells": cells,
             "suite": _stats(cells, suite), "held": _stats(cells, held),
             "suite_si_bit": _stats(cells, suite, "si_bit")["mean"],
             "training_seeds": (len(groups[ctrl]) if ctrl in groups else
                                training_seeds(entry) if entry is not None else None),
             "members": groups.get(ctrl), "seed_of": in_group.get(ctrl),
             "oracle": bool(getattr(entry, "oracle", False))}
        d["suite_si_bha"], d["held_si_bha"] = d["suite"]["mean"], d["held"]["mean"]
        ranking.append(d)
    for part in ("suite", "held"):
        rk = overlap_ranks([(d[part]["mean"], d[part]["lo"], d[part]["hi"]) for d in ranking])
        for d, (r, tie) in zip(ranking, rk):
            d[f"{part}_rank"], d[f"{part}_tie"] = r, tie
    ranking.sort(key=lambda d: (d["suite_rank"], d["suite"]["mean"]
                                if math.isfinite(d["suite"]["mean"]) else math.inf))
    return {"ranking": ranking, "suite": suite, "held": held, "groups": groups}


#: the ROP rule: an entry's mean rate of penetration over a part (suite, held-out) should
#: stay within this fraction of the feed set-point (drilling faster or slower than asked
#: is not the same task); the leaderboard shows the deviation and marks a breach
ROP_TOLERANCE = 0.05


def rop_deviation(d: dict, names: list[str]) -> float:
    """Mean over the scenarios ``names`` of ``ROP / V_d - 1`` (cell means), NaN if a
    cell is missing or not finite."""
    vals = []
    for n in names:
        r = d["rows"].get(n)
        if r is None:
            return math.nan
        v = r.get("rop_mm_s", math.nan) / r.get("vd_mm_s", math.nan) - 1.0
        if not math.isfinite(v):
            return math.nan
        vals.append(v)
    return float(np.mean(vals)) if vals else math.nan


def _rop_cell(v: float) -> str:
    if not math.isfinite(v):
        return "–"
    mark = " ✗" if abs(v) > ROP_TOLERANCE else ""
    return f"{100 * v:+.1f} %{mark}".replace("-", "−")


def _rank(d: dict, part: str) -> str:
    if not math.isfinite(d[part]["mean"]):
        return "–"
    return ("=" if d[f"{part}_tie"] else "") + str(d[f"{part}_rank"])


def _ci(s: dict, spec: str = ".3f", key: str = "mean") -> str:
    lo, hi = ("lo", "hi") if key == "mean" else ("iqm_lo", "iqm_hi")
    return fmt_ci(s[key], s[lo], s[hi], spec)


def _pct(v: float, lo: float, hi: float) -> str:
    if not math.isfinite(v):
        return "–"
    s = f"{100 * v:+.0f} %"
    if math.isfinite(lo) and math.isfinite(hi):
        s += f" [{100 * lo:+.0f}, {100 * hi:+.0f}] %"
    return s.replace("-", "−")


def _protocol_line(board: dict, a: argparse.Namespace) -> str:
    rig = "" if a.env == "DrillString-v0" else f"{a.env}: "
    held = board["held"]
    parts = []
    if a.start_gap_mm > 0:
        parts.append(f"the paper's 60 s start with the rock a further U[0, "
                     f"{a.start_gap_mm:g} mm] below the hanging bit, drawn by "
                     f"`default_rng([{START_SEED}, k, 1])`: its own touchdown and "
                     "developed motion")
    else:
        parts.append("the scenario's steady start")
    if a.start_extra_s > 0:
        parts.append(f"advanced a further U[0, {a.start_extra_s:g} s] under the nominal "
                     f"inputs, drawn by `default_rng([{START_SEED}, k])`")
    if a.start_extra_s > 0 or a.start_gap_mm > 0:
        starts = (f"K = {a.starts} seeded start{'s' if a.starts > 1 else ''} per cell (start "
                  f"k: {', '.join(parts)}; the same for every controller)")
    else:
        starts = (f"K = {a.starts} episode{'s' if a.starts > 1 else ''} per cell, all from "
                  "the plain steady start (--start-extra-s 0 --start-gap-mm 0)")
    return (f"{rig}{a.episode_s:g} s episodes, {starts}; SI with the BHA velocity "
            f"(lower is smoother), mean over scenarios x starts with 95 % bootstrap "
            f"intervals [lo, hi] (percentile, {N_RESAMPLES} resamples, seed "
            f"{BOOTSTRAP_SEED}, starts resampled within each scenario: the intervals "
            f"cover the start-to-start variation, not the choice of scenarios). Ranked by "
            f"the suite mean; controllers whose intervals overlap (directly or through a "
            f"chain) share a rank, marked =. Suite: {', '.join(board['suite'])}."
            + (f" Held-out: {len(held)} pre-registered scenarios (per-scenario table)."
               if held else ""))


def markdown(board: dict, a: argparse.Namespace) -> str:
    """The leaderboard as Markdown: the ranking (suite and held-out statistics), the
    critical scenario's figures, SI (BHA) per scenario with intervals, and the claims
    computed from them (:func:`claims`)."""
    r0 = board["ranking"]
    held = board["held"]
    K = a.starts
    ns, nh = len(board["suite"]), len(held)
    head = ["rank", "controller", "kind", "obs", "training seeds",
            f"SI bha, suite ({ns} × {K})", f"SI bit, suite", "ROP − V_d, suite"]
    if held:
        head += ["rank, held-out", f"SI bha, held-out ({nh} × {K})"]
    head += [f"IQM SI bha, {'held-out' if held else 'suite'} (rl)"]
    lines = [_protocol_line(board, a), "",
             "| " + " | ".join(head) + " |",
             "|" + "|".join("---:" if i in (0, 4) or i >= 5 else "---"
                            for i in range(len(head))) + "|"]
    for d in r0:
        ts = d["training_seeds"]
        cells = [_rank(d, "suite"), d["controller"],
                 d["kind"] + (" (oracle)" if d.get("oracle") else ""), d["obs"],
                 "–" if ts is None else f"{ts} (protocol: ≥ 3)" if ts < 3 else str(ts),
                 _ci(d["suite"]), _fmt(d["suite_si_bit"], ".3f"),
                 _rop_cell(rop_deviation(d, board["suite"]))]
        if held:
            cells += [_rank(d, "held"), _ci(d["held"])]
        part = d["held"] if held else d["suite"]
        cells.append(_ci(part, key="iqm") if d["kind"] == "rl" else "–")
        lines.append("| " + " | ".join(cells) + " |")
    # the critical scenario (means over the starts)
    lines += ["", f"Critical scenario (120 rpm, 7 mm/s, absorber start 100 %/100 %), means "
              f"over the {K} start{'s' if K > 1 else ''}:", "",
              "| controller | SI bha | SI bit | SSI | stick % | off-bottom % | ROP mm/s | "
              "energy MJ/m |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for d in r0:
        c = d["crit"]
        if c is None:
            continue
        name = d["controller"]
        if c.get("terminated"):
            name += " (terminated)"
        if c.get("status") == "error":
            name += " (error)"
        lines.append("| " + " | ".join([
            name, fmt_ci(c["si_bha"], c.get("si_bha_lo", math.nan), c.get("si_bha_hi", math.nan)),
            _fmt(c["si_bit"]), _fmt(c["ssi"]), _fmt(100 * c["stick_fraction"], ".1f"),
            _fmt(100 * c["off_bottom_fraction"], ".1f"), _fmt(c["rop_mm_s"], ".2f"),
            _fmt(c["energy_per_m_mj"], ".2f")]) + " |")
    # per-scenario SI bha
    scen = [n for n, _, _ in a.scenarios]
    lines += ["", f"SI bha per scenario, mean [95 % interval] over the {K} start"
              f"{'s' if K > 1 else ''}" + (" (held-out scenarios marked *)" if held else "")
              + ":", "",
              "| controller | " + " | ".join(n + ("*" if n in held else "") for n in scen)
              + " |",
              "|---|" + "---:|" * len(scen)]
    for d in r0:
        cells = []
        for n in scen:
            r = d["rows"].get(n)
            s = fmt_ci(r["si_bha"], r.get("si_bha_lo", math.nan),
                       r.get("si_bha_hi", math.nan)) if r else "–"
            if r and r.get("terminated"):
                s += " (t)"
            cells.append(s)
        lines.append(f"| {d['controller']} | " + " | ".join(cells) + " |")
    lines += ["", f"ROP − V_d: the mean over the suite's scenarios of the rate of penetration "
              f"relative to the feed set-point; ✗ marks an entry outside the ROP rule "
              f"(±{100 * ROP_TOLERANCE:.0f} %), whose SI is then not for the same task."]
    lines += by_observation(board)
    cl = claims(board)
    if cl:
        lines += ["", "Claims (computed by the benchmark from the tables above):", ""]
        lines += [f"- {c}" for c in cl]
    return "\n".join(lines) + "\n"


OBS_LABELS = {"full": "full (exact state)", "surface": "surface (exact surface signals)",
              "field": "field (noisy surface, MWD telemetry, actuator dynamics)"}


def by_observation(board: dict) -> list[str]:
    """Markdown lines: per observation mode of the board, its best non-oracle classical
    controller and its best RL entry (pooled rows for seed groups), chosen by the
    held-out mean (the suite mean without a held-out set), with their suite and
    held-out means and intervals -- what each information structure costs."""
    r0 = board["ranking"]
    part = "held" if board["held"] else "suite"
    modes = list(dict.fromkeys(d["obs"] for d in r0))
    head = ["observation", "best classical", "suite", "held-out", "best RL", "suite",
            "held-out"]
    lines = ["", f"Best per observation mode (non-oracle classical; RL seed groups pooled; "
                 f"chosen by the {'held-out' if part == 'held' else 'suite'} mean):", "",
             "| " + " | ".join(head) + " |", "|---|---|---:|---:|---|---:|---:|"]
    for m in modes:
        cells = [OBS_LABELS.get(m, m)]
        for kind in ("classical", "rl"):
            ds = [d for d in r0 if d["obs"] == m and (d["kind"] == "rl") == (kind == "rl")
                  and not d.get("oracle") and not d.get("seed_of")]
            b = _best(ds, part)
            cells += (["–", "–", "–"] if b is None else
                      [f"`{b['controller']}`", _ci(b["suite"]),
                       _ci(b["held"]) if board["held"] else "–"])
        lines.append("| " + " | ".join(cells) + " |")
    return lines


#: the project's aim for the RL policies: this far below the best classical controller
#: on the held-out mean SI
AIM = 0.30


def _best(ds: list[dict], part: str):
    ok = [d for d in ds if math.isfinite(d[part]["mean"])]
    return min(ok, key=lambda d: d[part]["mean"]) if ok else None


def _compare(x: dict, y: dict, part: str, label: str) -> tuple[str, tuple]:
    """``x`` against ``y`` on ``part`` (``suite``/``held``): the means, the relative
    difference with its paired bootstrap interval, and whether the intervals separate."""
    sx, sy = x[part], y[part]
    rel = relative_difference_ci(sy["strata"], sx["strata"])
    v, lo, hi = rel
    word = "below" if v < 0 else "above"
    s = (f"{label}: `{x['controller']}` {_ci(sx)} vs `{y['controller']}` {_ci(sy)}; "
         f"`{x['controller']}` is {abs(100 * v):.0f} % {word} (relative difference "
         f"{_pct(v, lo, hi)}, paired bootstrap over the starts).")
    if math.isfinite(sx["hi"]) and math.isfinite(sy["lo"]):
        lower, upper = (x, y) if sx["mean"] <= sy["mean"] else (y, x)
        lo_s, up_s = lower[part], upper[part]
        sep = lo_s["hi"] < up_s["lo"]
        s += (f" The upper end of `{lower['controller']}`'s interval ({lo_s['hi']:.3f}) is "
              + ("below" if sep else "not below")
              + f" the lower end of `{upper['controller']}`'s ({up_s['lo']:.3f}): the "
              + ("intervals are separated." if sep else "intervals overlap."))
    return s, rel


def _lowest_count(board: dict, d: dict, names: list[str]) -> tuple[int, int]:
    r0 = board["ranking"]
    low = sep = 0
    for n in names:
        vals = [(e["rows"][n]["si_bha"], e) for e in r0 if n in e["rows"]
                and math.isfinite(e["rows"][n]["si_bha"])]
        if not vals or n not in d["rows"]:
            continue
        me = d["rows"][n]
        if min(v for v, _ in vals) == me["si_bha"]:
            low += 1
            hi = me.get("si_bha_hi", math.nan)
            others = [e["rows"][n].get("si_bha_lo", math.nan) for v, e in vals if e is not d]
            if math.isfinite(hi) and all(math.isfinite(o) and hi < o for o in others):
                sep += 1
    return low, sep


def claims(board: dict) -> list[str]:
    """The leaderboard's claims, computed: the best RL policy against the best
    classical controller on the held-out set and the suite (relative difference with its
    paired bootstrap interval, and whether the intervals separate), the aim, every other
    policy against the best classical with its observations, on how many scenarios the
    best of each kind is the lowest, the critical point's ROP and energy, and which
    controllers beat open loop there."""
    r0 = board["ranking"]
    # an RL configuration trained with several seeds is judged by its pooled row (seeds
    # x starts), not by its luckiest seed; its members are reported one by one below
    rl = [d for d in r0 if d["kind"] == "rl" and not d.get("seed_of")]
    # an oracle (tunes itself by simulating the scored scenario) is not a rig's
    # controller: the claims are made against the best non-oracle classical controller
    cl = [d for d in r0 if d["kind"] != "rl" and not d.get("oracle")]
    oracles = [d for d in r0 if d.get("oracle")]
    out = []
    if oracles:
        out.append("Oracles (tune themselves by simulating the scenario they are scored on; "
                   "shown as `classical (oracle)`, not compared below as a rig's controller): "
                   + ", ".join(f"`{d['controller']}`" for d in oracles) + ".")
    for d in r0:
        if d.get("members"):
            out.append(f"`{d['controller']}` pools the runs of the {len(d['members'])} "
                       f"training seeds " + ", ".join(f"`{m}`" for m in d["members"])
                       + " (seeds x starts per scenario); its members are ranked too, but "
                       "the RL claims use the pooled row.")
    parts = [("held", "Held-out set")] if board["held"] else []
    parts.append(("suite", "Suite"))
    best_rl = _best(rl, parts[0][0])
    best_cl = _best(cl, parts[0][0])
    if not rl:
        out.append("No RL policy was run: no RL-versus-classical claim.")
    for part, label in parts:
        x, y = _best(rl, part), _best(cl, part)
        if x is None or y is None:
            continue
        s, rel = _compare(x, y, part, f"{label}, best RL against best classical")
        out.append(s)
        if part == "held" and math.isfinite(rel[0]):
            v, lo, hi = rel
            if math.isfinite(hi) and hi <= -AIM:
                verdict_ = "met: the whole interval is at or below"
            elif v <= -AIM:
                verdict_ = ("met by the mean only, not by the whole interval (upper end "
                            + f"{100 * hi:+.0f} %); the interval is not entirely below"
                            .replace("-", "−"))
            else:
                verdict_ = "not met: the mean is above"
            out.append(f"Aim ({100 * AIM:.0f} % below the best classical controller on the "
                       f"held-out mean): {verdict_} −{100 * AIM:.0f} %.")
    main = parts[0][0]
    best_or = _best(oracles, main)
    if best_rl is not None and best_or is not None and math.isfinite(best_rl[main]["mean"]):
        out.append(_compare(best_rl, best_or, main, f"{parts[0][1]}, best RL against the "
                                                    "oracle")[0])
    for d in rl:
        if d is best_rl:
            continue
        y = _best(cl, main)
        if y is not None and math.isfinite(d[main]["mean"]):
            out.append(_compare(d, y, main, f"{parts[0][1]}, `{d['controller']}` against "
                                            "the best classical")[0])
    for d in rl:
        same = _best([c for c in cl if c["obs"] == d["obs"]], main)
        if same is not None and same is not best_cl and math.isfinite(d[main]["mean"]):
            out.append(_compare(d, same, main, f"{parts[0][1]}, `{d['controller']}` against "
                                               f"the best classical with {d['obs']} "
                                               "observations")[0])
    for d in (best_rl, best_cl):
        if d is None:
            continue
        parts_ = [(board["held"], "held-out")] if board["held"] else []
        parts_.append((board["suite"], "suite"))
        txt = []
        for names, what in parts_:
            low, sep = _lowest_count(board, d, names)
            txt.append(f"{low} of {len(names)} {what} scenarios (its interval below every "
                       f"other controller's on {sep})")
        out.append(f"`{d['controller']}` ({d['kind']}) has the lowest mean SI on "
                   + " and on ".join(txt) + ".")
    crit = [d for d in (best_rl, best_cl) if d is not None and d["crit"] is not None]
    if crit:
        out.append("At the critical point (feed set-point 7.0 mm/s): " + "; ".join(
            f"`{d['controller']}` drills at {_fmt(d['crit']['rop_mm_s'], '.2f')} mm/s with "
            f"{_fmt(d['crit']['energy_per_m_mj'], '.2f')} MJ/m" for d in crit)
            + " (means over the starts).")
    dev = [(d, rop_deviation(d, board["suite"])) for d in r0]
    bad = [f"`{d['controller']}` ({100 * v:+.1f} %)".replace("-", "−") for d, v in dev
           if math.isfinite(v) and abs(v) > ROP_TOLERANCE]
    out.append(f"ROP rule (suite-mean ROP within ±{100 * ROP_TOLERANCE:.0f} % of the feed "
               "set-point): " + ("kept by every entry." if not bad else
                                 "breached by " + ", ".join(bad) + "."))
    out.append(verdict(board))
    return out


def verdict(board: dict) -> str:
    """Which controllers beat open loop on the critical scenario (SI bha, mean over the
    starts; "clearly" when the intervals separate), and the winner there."""
    r0 = [d for d in board["ranking"] if d["crit"] is not None]
    ol = next((d for d in r0 if d["controller"] == "open_loop"), None)
    if ol is None:
        return "open_loop was not run: no comparison with open loop."
    oc = ol["crit"]
    ol_si = oc["si_bha"]
    others = [d for d in r0 if d["controller"] != "open_loop"]
    better = [d for d in others if math.isfinite(d["crit"]["si_bha"])
              and d["crit"]["si_bha"] < ol_si]
    worse = [d for d in others if d not in better]

    def clear(d):
        return d["crit"].get("si_bha_hi", math.nan) < oc.get("si_bha_lo", math.nan)

    fmt = lambda ds: ", ".join(  # noqa: E731
        f"{d['controller']} ({_fmt(d['crit']['si_bha'], '.3f')}"
        + (", clearly" if d in better and clear(d) else "") + ")"
        for d in sorted(ds, key=lambda d: d["crit"]["si_bha"]
                        if math.isfinite(d["crit"]["si_bha"]) else math.inf)) or "none"
    s = (f"On the critical scenario open loop has SI bha {ol_si:.3f} (mean over the starts). "
         f"Beat open loop: {fmt(better)}. Did not: {fmt(worse)}.")
    best = min((d for d in r0 if math.isfinite(d["crit"]["si_bha"])),
               key=lambda d: d["crit"]["si_bha"], default=None)
    if best is not None:
        s += f" Lowest there: {best['controller']} (SI bha {best['crit']['si_bha']:.3f})."
    return s


def text_table(board: dict, a: argparse.Namespace) -> str:
    """The leaderboard for the terminal (fixed width)."""
    held = board["held"]
    head = ["rank", "controller", "kind", "obs", "SI_bha_suite [95% CI]"]
    if held:
        head += ["rank_held", "SI_bha_held [95% CI]"]
    head += ["SI_bha_crit", "stick%", "ROP", "MJ/m"]
    rows = []
    for d in board["ranking"]:
        c = d["crit"] or {}
        name = d["controller"] + (" !" if c.get("status") in ("terminated", "error") else "")
        r = [_rank(d, "suite"), name, d["kind"], d["obs"], _ci(d["suite"], ".4f")]
        if held:
            r += [_rank(d, "held"), _ci(d["held"], ".4f")]
        r += [_fmt(c.get("si_bha", math.nan), ".4f"),
              _fmt(100 * c.get("stick_fraction", math.nan), ".1f"),
              _fmt(c.get("rop_mm_s", math.nan), ".2f"),
              _fmt(c.get("energy_per_m_mj", math.nan), ".2f")]
        rows.append(r)
    w = [max(len(h), *(len(r[j]) for r in rows)) if rows else len(h)
         for j, h in enumerate(head)]
    line = lambda cells: "  ".join(c.ljust(w[j]) if j in (1, 2, 3) else c.rjust(w[j])  # noqa: E731
                                   for j, c in enumerate(cells))
    out = [f"Leaderboard: {a.episode_s:g} s, {a.starts} start(s) per cell; SI_bha_suite over "
           f"{', '.join(board['suite'])}" + (f"; SI_bha_held over {len(held)} held-out "
                                             "scenarios" if held else "")
           + "; ranks: = marks a tie (overlapping intervals)",
           line(head), line(["-" * x for x in w])]
    out += [line(r) for r in rows]
    return "\n".join(out)


def controller_rows(board: dict) -> list[dict]:
    """``controllers.csv``: one row per controller, the ranking's statistics."""
    out = []
    for d in board["ranking"]:
        r = {"controller": d["controller"], "kind": d["kind"], "obs": d["obs"],
             "training_seeds": "" if d["training_seeds"] is None else d["training_seeds"]}
        for part in ("suite", "held"):
            s = d[part]
            r.update({f"{part}_rank": d[f"{part}_rank"], f"{part}_tie": d[f"{part}_tie"],
                      f"{part}_n": s["n"], f"{part}_si_bha": s["mean"],
                      f"{part}_si_bha_lo": s["lo"], f"{part}_si_bha_hi": s["hi"],
                      f"{part}_si_bha_iqm": s["iqm"], f"{part}_si_bha_iqm_lo": s["iqm_lo"],
                      f"{part}_si_bha_iqm_hi": s["iqm_hi"]})
        r["suite_si_bit"] = d["suite_si_bit"]
        out.append(r)
    return out


CONTROLLER_COLUMNS = ("controller", "kind", "obs", "training_seeds", *(
    f"{p}_{k}" for p in ("suite", "held") for k in (
        "rank", "tie", "n", "si_bha", "si_bha_lo", "si_bha_hi", "si_bha_iqm", "si_bha_iqm_lo",
        "si_bha_iqm_hi")), "suite_si_bit")


# -- provenance --------------------------------------------------------------------------
PACKAGES = ("numpy", "scipy", "numba", "gymnasium", "stable-baselines3", "torch", "control")


def _git(*args) -> str | None:
    import subprocess

    try:
        p = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                           timeout=30, env=dict(os.environ, GIT_OPTIONAL_LOCKS="0"))
    except (OSError, subprocess.SubprocessError):
        return None
    return p.stdout if p.returncode == 0 else None


def cpu_info() -> dict:
    """The CPU model and whether the SIMD extensions that change floating-point
    dispatch (avx2, fma, avx512f) are present, from ``/proc/cpuinfo``."""
    model, flags = None, set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, val = line.partition(":")
            key = key.strip()
            if key == "model name" and model is None:
                model = val.strip()
            elif key == "flags" and not flags:
                flags = set(val.split())
    except OSError:
        pass
    import platform

    return {"model": model or platform.processor() or platform.machine(),
            "avx2": "avx2" in flags, "fma": "fma" in flags, "avx512f": "avx512f" in flags,
            "count": os.cpu_count()}


def input_files(extra=(), controllers=None) -> list[str]:
    """The repository files the benchmark's numbers depend on: every module of the
    repository imported by this process or (``extra``: what the runs report,
    :func:`agents.bench.suite.repo_files`) by the workers -- the physics, the env, the
    controllers, the policy loaders and the protocol --, this script, and the files of
    every RL policy among ``controllers`` (its ``.zip``, statistics and sidecar, whose
    SHA-256 the MANIFEST pins; ``None``: the whole MANIFEST), so that shipping another
    policy does not make a block that did not run it stale."""
    import agents.controllers.runner  # noqa: F401
    import drill_env.envs.drill_string  # noqa: F401
    import drill_env.sim.simulator  # noqa: F401
    from agents.bench.suite import repo_files

    files = {"scripts/benchmark.py", *repo_files(), *extra}
    if controllers is None:
        paths = [registry.policy_dir() / registry.MANIFEST_NAME]
    else:
        paths = [p for n in controllers for p in policy_files(registry.get(n))]
    for p in paths:
        try:
            files.add(Path(p).resolve().relative_to(ROOT).as_posix())
        except ValueError:
            pass
    return sorted(files)


def policy_files(entry) -> list[Path]:
    """The files an RL entry unpickles or reads (model, statistics, sidecar); ``[]`` for
    a classical controller."""
    path = entry.kwargs.get("path") if entry.kind == "rl" else None
    if not path:
        return []
    zp = Path(path)
    vn = entry.kwargs.get("vecnormalize")
    out = [zp, zp.with_suffix(".json")]
    out.append(Path(vn) if vn else zp.with_name(zp.stem + ".vecnormalize.pkl"))
    return [p for p in out if p.is_file()]


def file_hashes(files: list[str], root: Path = ROOT) -> dict[str, str]:
    """``{path: first 16 hex digits of its SHA-256}`` (``"missing"`` if absent)."""
    import hashlib

    out = {}
    for f in files:
        p = root / f
        out[f] = hashlib.sha256(p.read_bytes()).hexdigest()[:16] if p.is_file() else "missing"
    return out


def protocol(a: argparse.Namespace) -> dict:
    """The settings that determine the numbers (also in the block's metadata)."""
    return {"env": a.env, "track": a.track, "episode_s": a.episode_s, "starts": a.starts,
            "start_extra_s": a.start_extra_s, "start_gap_mm": a.start_gap_mm,
            "start_seed": START_SEED,
            "quick": bool(a.quick), "variants": bool(a.variants),
            "controllers": list(a.controllers),
            "scenarios": [[n, o, bool(h)] for n, o, h in a.scenarios],
            "bootstrap": {"method": "percentile", "n_resamples": N_RESAMPLES,
                          "seed": BOOTSTRAP_SEED, "confidence": CONFIDENCE}}


def inputs_sha256(hashes: dict[str, str], proto: dict) -> str:
    import hashlib

    blob = json.dumps({"files": hashes, "protocol": proto}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def provenance(a: argparse.Namespace, wall_s: float | None = None, files=()) -> dict:
    """Where and how the numbers were made: the command, K and the protocol, the git
    commit and whether the tree was dirty, the physics hashes, the package versions,
    the CPU (model, avx2/fma/avx512f), Python and the platform."""
    import datetime
    import platform
    from importlib import metadata

    import drill_env.sim.cache
    import drill_env.sim.simulator

    pk = {}
    for name in PACKAGES:
        try:
            pk[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pk[name] = None
    commit = (_git("rev-parse", "HEAD") or "").strip() or None
    status = _git("status", "--porcelain", "--untracked-files=no")
    hashes = file_hashes(input_files(files, a.controllers))
    proto = protocol(a)
    return {"command": command_line(a), "starts": a.starts, "start_extra_s": a.start_extra_s,
            "start_gap_mm": a.start_gap_mm,
            "episode_s": a.episode_s, "workers": a.workers, "git_commit": commit,
            "git_dirty": None if status is None else bool(status.strip()),
            "physics_hash": drill_env.sim.simulator.physics_hash(),
            "cache_code_hash": drill_env.sim.cache.code_tag(), "packages": pk, "cpu": cpu_info(),
            "python": platform.python_version(), "platform": platform.platform(),
            "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime(
                "%Y-%m-%dT%H:%M:%SZ"),
            "wall_s": wall_s, "protocol": proto, "input_files": hashes,
            "inputs_sha256": inputs_sha256(hashes, proto)}


def provenance_line(p: dict) -> str:
    """One line of :func:`provenance` for the README block."""
    cpu = p["cpu"]
    simd = ", ".join(f"{'' if cpu[f] else 'no '}{f}" for f in ("avx2", "fma", "avx512f"))
    pk = ", ".join(f"{k} {v}" for k, v in p["packages"].items() if v is not None)
    commit = (p["git_commit"] or "unknown")[:10]
    dirty = {True: " (dirty tree)", False: "", None: ""}[p["git_dirty"]]
    return (f"Provenance: commit {commit}{dirty}, physics hash {p['physics_hash']} (cache "
            f"code {p['cache_code_hash']}), K = {p['starts']}; {pk}; CPU {cpu['model']} "
            f"({simd}; {cpu['count']} cores), Python {p['python']}; {p['date_utc'][:10]}; "
            "details in provenance.json.")


def plot_traces(results: list[dict], order: list[str], path: Path) -> None:
    """Bit speed (with the table speed) and BHA/bit axial velocity of each controller on
    the critical scenario, one row per controller (leaderboard order), shared axes."""
    from matplotlib.figure import Figure

    from drill_env.sim.simulator import RPM

    rec = {r["row"]["controller"]: r for r in results
           if r["row"]["scenario"] == "critical" and r["row"]["seed"] == 0 and r["traces"]}
    names = [n for n in order if n in rec]
    if not names:
        return
    n = len(names)
    fig = Figure(figsize=(13, 1.9 * n + 1.0), layout="constrained")
    axes = np.atleast_2d(fig.subplots(n, 2, sharex=True))
    # common y ranges (comparable rows) from the bit signals, robust to one wild trace
    # (the table speed may leave the range and is clipped by the axes)
    lims = []
    for keys, scale in ((("w",), 1.0 / RPM), (("v_a", "v_bit"), 1e3)):
        v = np.concatenate([rec[k]["traces"][key] * scale for k in names for key in keys])
        v = v[np.isfinite(v)]
        lo, hi = (np.percentile(v, [0.5, 99.5]) if v.size else (0.0, 1.0))
        lo, hi = min(lo, 0.0), max(hi, 1e-9)
        pad = 0.08 * (hi - lo)
        lims.append((lo - pad, hi + pad))
    set_style = dict(color="black", linestyle=(0, (4, 3)), linewidth=1.0, zorder=3)
    for i, name in enumerate(names):
        r = rec[name]
        tr, sp, row = r["traces"], r["setpoints"], r["row"]
        t = tr["t"]
        a, b = axes[i]
        a.plot(t, tr["w_rt"] / RPM, color="C0", linewidth=0.8, label=r"table $\omega_{rt}$")
        a.plot(t, tr["w"] / RPM, color="C1", linewidth=0.9, label=r"bit $\omega$")
        a.axhline(sp["wd"] / RPM, label=rf"$\omega_d$ = {sp['wd'] / RPM:g} rpm", **set_style)
        a.set_ylabel("speed [rpm]")
        a.set_title(f"{name}: SI bha {row['si_bha']:.3f}, stick {100 * row['stick_fraction']:.1f} %"
                    + (" (terminated)" if row["terminated"] else ""), loc="left", fontsize=10,
                    fontweight="bold")
        b.plot(t, tr["v_a"] * 1e3, color="C1", linewidth=0.8, label="BHA $v_a$")
        b.plot(t, tr["v_bit"] * 1e3, color="C0", linewidth=0.6, label="bit $v_{bit}$")
        b.axhline(sp["vd"] * 1e3, label=f"$V_d$ = {sp['vd'] * 1e3:g} mm/s", **set_style)
        b.set_ylabel("axial velocity [mm/s]")
        b.set_title(f"SI bit {row['si_bit']:.3f}, off bottom "
                    f"{100 * row['off_bottom_fraction']:.1f} %", loc="left", fontsize=10)
        for ax, lim in zip((a, b), lims):
            ax.grid(True, linewidth=0.4, alpha=0.6)
            ax.set_xlim(float(t[0]), float(t[-1]))
            ax.set_ylim(*lim)
            if i == 0:
                ax.legend(loc="upper right", ncol=3, fontsize=7, framealpha=0.85,
                          handlelength=1.5)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Critical scenario (120 rpm, 7 mm/s, absorber start 100 %/100 %): "
                 "bit speed and axial velocity per controller")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


RIG4DOF = "DrillString-Rig4DOF-v0"


def run_variants(out: Path, episode_s: float = DEFAULT_EPISODE_S) -> str:
    """The variant models' table: the rigid-bit rig (``DrillString-Rig4DOF-v0``, the
    main model's controllers that need no absorber, critical scenario, ``episode_s``)
    and every variant id of :mod:`agents.controllers.variants` with its controllers from its
    developed stick-slip start; writes ``variants.csv`` and ``variants.md`` and returns
    the Markdown (with its heading line)."""
    from agents.controllers.variants import CONTROLLERS, VARIANT_IDS, run_variant, variant_markdown

    rows = []
    for name in ENVS[RIG4DOF]:
        r = run_one({"entry": registry.get(name), "scenario": "critical",
                     "options": dict(CRITICAL), "env_id": RIG4DOF, "held_out": False,
                     "seed": 0, "episode_s": episode_s, "quick": False, "record": False,
                     "keep_going": False})["row"]
        rows.append(dict(r, env_id=RIG4DOF))
    rows += [run_variant(e, c) for e in VARIANT_IDS for c in CONTROLLERS]
    cols = ("env_id", "controller", "si_bha", "si_bit", "stick_fraction",
            "off_bottom_fraction", "steps", "terminated", "wall_s")
    write_csv(out / "variants.csv", rows, cols)
    md = (f"Variant models, one episode each (seed 0, not part of the K-start protocol): "
          f"{RIG4DOF} at the critical scenario ({episode_s:g} s, "
          "from the steady start); the others with `agents/controllers/variants.py`'s controllers, "
          "each from its developed stick-slip start over its registered episode:\n\n"
          + variant_markdown(rows))
    (out / "variants.md").write_text(md)
    print(md)
    return md


def command_line(a: argparse.Namespace) -> str:
    return "python scripts/benchmark.py" + ("" if not a.argv else " " + shlex.join(a.argv))


META_PREFIX = "<!-- leaderboard-meta "


def block_body_sha256(body: str) -> str:
    import hashlib

    return hashlib.sha256(body.encode()).hexdigest()


def readme_block(md: str, a: argparse.Namespace, prov: dict | None = None) -> str:
    """The README block: a do-not-edit line, a metadata comment (the SHA-256 of the
    rest of the block, the inputs' hashes and the protocol: what
    ``tests/test_readme_generated.py`` recomputes), the command, the provenance line and
    the leaderboard."""
    prov = prov if prov is not None else provenance(a)
    body = (f"Generated with `{command_line(a)}`:\n\n{provenance_line(prov)}\n\n{md}")
    meta = {"body_sha256": block_body_sha256(body), "inputs_sha256": prov["inputs_sha256"],
            "input_files": prov["input_files"], "protocol": prov["protocol"]}
    return (f"\n<!-- generated by scripts/benchmark.py; do not edit by hand -->\n"
            f"{META_PREFIX}{json.dumps(meta, sort_keys=True)} -->\n{body}")


def parse_block(text: str) -> tuple[dict | None, str]:
    """The metadata and the body of a generated block (the text between the markers);
    ``(None, text)`` when it has no metadata line (not made by this version)."""
    for i, line in enumerate(text.splitlines(keepends=True)):
        if line.startswith(META_PREFIX):
            meta = json.loads(line[len(META_PREFIX):].rstrip().removesuffix("-->").strip())
            return meta, "".join(text.splitlines(keepends=True)[i + 1:])
    return None, text


def update_readme(path: Path, block: str, track: str = "main") -> None:
    text = path.read_text()
    i, j = check_markers(text, track)
    path.write_text(text[:i] + block + text[j:])


def _json_default(v):
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def _json_clean(v):
    """NaN/inf -> None (strict JSON), recursively."""
    if isinstance(v, dict):
        return {k: _json_clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_clean(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    return v


# -- main --------------------------------------------------------------------------------
def check_controllers(a: argparse.Namespace) -> None:
    """Import every selected controller and check its observation mode (the track's),
    before running."""
    for name in a.controllers:
        e = registry.get(name)
        cls = registry.load_class(e)  # ControllerImportError names it
        modes = tuple(getattr(cls, "obs_modes", ("full", "surface")))
        obs = "field" if a.track == "field" else e.obs
        if obs not in modes:
            where = "the field track runs it" if a.track == "field" else "it is registered to run"
            raise registry.ControllerImportError(
                f"controller {name!r} ({e.target}): {where} in obs={obs!r} but it supports "
                f"only {modes}")


def main(argv=None) -> int:
    a = parse_args(argv)
    try:
        check_controllers(a)
    except registry.ControllerImportError as exc:
        print(f"benchmark.py: error: {exc}", file=sys.stderr)
        return 1
    tasks = build_tasks(a)
    print(f"benchmark: {len(a.controllers)} controller(s) x {len(a.scenarios)} scenario(s) x "
          f"{a.starts} start(s) = {len(tasks) * a.starts} runs of {a.episode_s:g} s, "
          f"{min(a.workers, len(tasks))} worker(s)", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        results = run_all(tasks, a.workers, progress=not a.no_progress)
    except RuntimeError as exc:
        print(f"benchmark.py: error: {exc}", file=sys.stderr)
        return 1
    wall = time.perf_counter() - t0
    runs = [r["row"] for r in results]
    rows = aggregate(runs)
    board = leaderboard(rows, a.scenarios, runs)
    out = a.out
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "leaderboard.csv", rows, COLUMNS)
    write_csv(out / "runs.csv", runs, RUN_COLUMNS)
    write_csv(out / "controllers.csv", controller_rows(board), CONTROLLER_COLUMNS)
    md = markdown(board, a)
    if a.variants:
        md += "\n" + run_variants(out, a.episode_s)
    (out / "leaderboard.md").write_text(md)
    prov = provenance(a, wall_s=wall,
                      files={f for r in results for f in r.get("files", ())})
    (out / "provenance.json").write_text(json.dumps(prov, indent=1, sort_keys=True) + "\n")
    (out / "leaderboard.json").write_text(json.dumps(_json_clean(
        {"provenance": prov, "controllers": controller_rows(board), "cells": rows,
         "claims": claims(board)}), indent=1, default=_json_default) + "\n")
    plot_traces(results, [d["controller"] for d in board["ranking"]],
                out / "critical_traces.png")
    print(text_table(board, a))
    print()
    if a.update_readme is not None:
        update_readme(a.update_readme, readme_block(md, a, prov), a.track)
        print(f"updated the leaderboard block of {a.update_readme}")
    print(f"wrote {out / 'leaderboard.csv'}, {out / 'runs.csv'}, {out / 'controllers.csv'}, "
          f"{out / 'leaderboard.md'}, {out / 'leaderboard.json'}, {out / 'provenance.json'}, "
          f"{out / 'critical_traces.png'}; {len(runs)} runs in {wall:.1f} s")
    print(verdict(board))
    errors = [r for r in runs if r["status"] == "error"]
    if errors:
        for r in errors:
            print(f"benchmark.py: error: {r['controller']} on {r['scenario']} seed "
                  f"{r['seed']}: {r['error']}", file=sys.stderr)
        return 1
    return 0


def entry() -> int:
    """The command line (``drill-env-benchmark``, ``python scripts/benchmark.py``): its exit status."""
    return main()


if __name__ == "__main__":
    sys.exit(entry())
