#!/usr/bin/env python3
"""The benchmark: every controller over a scenario suite, ranked by smoothness.

Each run is one episode of ``DrillString-v0`` of one registered controller
(:mod:`agents.controllers.registry`, in the observation mode the registry gives it) at one
scenario and seeded start, lasting ``--episode-s`` seconds; every (controller, scenario)
cell is the mean over ``--starts K`` seeded starts with 95 % bootstrap intervals.  The
protocol -- the suite (:data:`agents.bench.protocol.SUITE`), the pre-registered held-out
sets (:data:`agents.bench.protocol.HELD_OUT`; ``--held-out-set 2``:
:data:`agents.bench.protocol.HELD_OUT_2`, its K and primary statistic, ranked by
distinguishable groups), the seeded starts, the statistics and the
tracks -- is written once in ``docs/benchmark/protocol.md``; the code is
:mod:`agents.bench` (protocol, runs, stats, board, report, plots, provenance, blocks).
This module is the command line only.

Outputs (in ``--out DIR``, default ``results/``): ``runs.csv`` (one row per run, written
as each cell completes, so an interrupted or failed benchmark keeps what was done),
``leaderboard.csv`` (per cell), ``controllers.csv`` (per controller), ``leaderboard.json``,
``provenance.json``, ``leaderboard.md``, ``leaderboard.png`` (each controller's mean and
interval, suite and held-out) and ``critical_traces.png`` (the critical scenario from
start 0).  Every output is checked before the first run.

``--update-page PAGE`` (old name ``--update-readme``) writes the track's block into
``PAGE`` (between ``<!-- leaderboard:start -->`` and ``<!-- leaderboard:end -->``; the field
track ``leaderboard-field``), the metadata (body hash, input files' hashes, protocol,
provenance) into ``<PAGE stem>.meta.json`` beside it and the interval figure into
``<PAGE stem>.png``; ``--readme-top README`` also writes the top rows into README's
``<!-- leaderboard-top:start -->`` block (:mod:`agents.bench.blocks`;
``tests/bench/test_generated_pages.py`` checks them).

Examples (from the repository root)::

    python scripts/benchmark.py                                  # the full benchmark
    python scripts/benchmark.py --quick --out /tmp/bench        # CI
    python scripts/benchmark.py --held-out-set 2 --out results/held2   # the second set, K = 8
    python scripts/benchmark.py --controllers open_loop,pid --scenario wd_rpm=100,ln_mm=3
    python scripts/benchmark.py --variants --no-progress \\
        --update-page docs/benchmark/leaderboard.md --readme-top README.md
    python scripts/benchmark.py --track field --no-progress --update-page docs/benchmark/field.md

RL policies are code (their files are pickles): only the policies of ``agents/policies``
(``$DRILL_ENV_POLICY_DIR``) listed with matching SHA-256 in its ``MANIFEST`` are run; every
other one is refused with one line on stderr and left out.  ``--allow-untrusted PATH``
runs the policy PATH anyway, after printing the files it will unpickle and their SHA-256.

Exit status: 0 on success, 2 on a bad argument or output (before anything runs; a refused
policy named in ``--controllers``), 1 when a controller cannot be imported or a run raised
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

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from agents.bench import blocks, outputs, report  # noqa: E402
from agents.bench.protocol import (DEFAULT_EPISODE_S, DEFAULT_STARTS, ENVS,  # noqa: E402
                                   HELD_OUT_2_SEED, HELD_OUT_2_STARTS, HELD_OUT_2_STATISTIC,
                                   QUICK_EPISODE_S, QUICK_SCENARIOS, QUICK_STARTS,
                                   SCENARIO_KEYS, START_EXTRA_S, START_GAP_M, START_SEED,
                                   SUITE, benchmark_scenarios, parse_scenario)
from agents.bench.runs import (RIG4DOF, RUN_COLUMNS, RowLog, build_tasks,  # noqa: E402,F401
                               check_controllers, run_all, track_controllers)
from agents.cli import common as _cli  # noqa: E402
from agents.cli.args import positive_float, positive_int  # noqa: E402
from agents.controllers import registry  # noqa: E402  (light: controllers load lazily)

#: the benchmark's tracks: what the controllers observe (``docs/benchmark/protocol.md``)
TRACKS = tuple(blocks.BLOCKS)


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
                         "(agents.bench.protocol.HELD_OUT, or the --held-out-set, before any "
                         "--scenario; default: on, off with --quick)")
    ap.add_argument("--held-out-set", choices=("1", "2", "both"), default=None,
                    help="which pre-registered held-out set: 1 (HELD_OUT, 4 scenarios), 2 "
                         "(HELD_OUT_2: 12 scenarios drawn from the training box with seed "
                         f"{HELD_OUT_2_SEED}, ranked by its primary statistic "
                         f"({HELD_OUT_2_STATISTIC}) with its distinguishable groups; "
                         f"--starts defaults to {HELD_OUT_2_STARTS}) or both (default 1; "
                         "naming one turns --held-out on)")
    ap.add_argument("--track", default="main", choices=TRACKS,
                    help="main: every controller in its own observation mode (full or "
                         "surface, exact signals); field: every controller under the env's "
                         "sensing='field' preset (noisy surface signals, the downhole ones "
                         "through mud-pulse telemetry, actuator dynamics), the non-oracle "
                         "classical controllers that support it and the policies trained "
                         "under it; its page block has its own markers (default main)")
    ap.add_argument("--env", default="DrillString-v0", choices=tuple(ENVS),
                    help="the rig configuration (default DrillString-v0; "
                         "DrillString-Rig4DOF-v0: the thesis's rigid-bit rig, with the "
                         "controllers that need no absorber by default)")
    ap.add_argument("--variants", action="store_true",
                    help="also run the literature's variant models (RGD, Besselink, Liu "
                         "8-DOF) with their controllers (open loop, top-drive impedance) "
                         "and add their table (variants.csv/.md)")
    ap.add_argument("--update-page", "--update-readme", dest="update_page", type=Path,
                    metavar="PAGE",
                    help="write the track's block (between <!-- leaderboard:start --> and "
                         "<!-- leaderboard:end -->, the field track's leaderboard-field) into "
                         "this Markdown page, its metadata into <PAGE stem>.meta.json and the "
                         "interval figure into <PAGE stem>.png beside it (the markers must "
                         "exist; default: no page is changed)")
    ap.add_argument("--readme-top", type=Path, metavar="README",
                    help="with --update-page on the main track: also write the top "
                         f"{blocks.TOP_ROWS} rows, linking to the page, between "
                         "<!-- leaderboard-top:start --> and <!-- leaderboard-top:end --> in "
                         "this file (default: none)")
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
    ap.add_argument("--trust-policy-dir", type=Path, action="append", default=[],
                    metavar="DIR",
                    help="trust the MANIFEST of the policy folder DIR although DIR is outside "
                         "the repository (repeatable; also $DRILL_ENV_TRUST_POLICY_DIR; "
                         "default: none)")
    return ap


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
    if a.held_out_set is not None and a.held_out is False:
        ap.error(f"--held-out-set {a.held_out_set} and --no-held-out contradict each other")
    if a.held_out_set is not None:
        a.held_out = True
    else:
        a.held_out_set = "1"
    if a.starts is None:
        a.starts = (QUICK_STARTS if a.quick else
                    HELD_OUT_2_STARTS if a.held_out_set in ("2", "both") else DEFAULT_STARTS)
    if not (math.isfinite(a.start_extra_s) and 0.0 <= a.start_extra_s <= 60.0):
        ap.error(f"--start-extra-s must be in [0, 60] s, got {a.start_extra_s:g}")
    if not (math.isfinite(a.start_gap_mm) and 0.0 <= a.start_gap_mm <= 100.0):
        ap.error(f"--start-gap-mm must be in [0, 100] mm, got {a.start_gap_mm:g}")
    for p in a.allow_untrusted:
        if p.suffix != ".zip" or not p.is_file():
            _fail(f"--allow-untrusted {p}: no policy file (an SB3 model .zip)")
    for d in a.trust_policy_dir:
        registry.trust_policy_dir(d)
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
    if a.held_out is None:
        a.held_out = not a.quick
    a.scenarios = benchmark_scenarios(a.quick, a.held_out, a.scenario, a.held_out_set)
    check_pages(ap, a)
    _cli.check_outputs(ap, *outputs.planned(a))
    return a


def check_pages(ap: argparse.ArgumentParser, a: argparse.Namespace) -> None:
    """``--update-page`` and ``--readme-top`` name existing files with their markers."""
    if a.readme_top is not None and (a.update_page is None or a.track != "main"):
        ap.error("--readme-top needs --update-page on the main track")
    for flag, p, name in (("--update-page", a.update_page, blocks.BLOCKS[a.track]),
                          ("--readme-top", a.readme_top, blocks.TOP_BLOCK)):
        if p is None:
            continue
        if not p.is_file():
            ap.error(f"{flag}: no file {p}")
        try:
            blocks.check_markers(p.read_text(), name)
        except (ValueError, OSError, UnicodeDecodeError) as exc:
            ap.error(f"{flag} {p}: {exc}")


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
    a.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    try:
        with RowLog(a.out / "runs.csv", RUN_COLUMNS) as log:
            results = run_all(tasks, a.workers, progress=not a.no_progress,
                              on_cell=lambda rs: log.write(r["row"] for r in rs))
    except RuntimeError as exc:
        print(f"benchmark.py: error: {exc}", file=sys.stderr)
        print(f"benchmark.py: the runs completed before it are in {a.out / 'runs.csv'}",
              file=sys.stderr)
        return 1
    wall = time.perf_counter() - t0
    board = outputs.write_all(a, results, wall)
    print(report.text_table(board, a))
    print()
    names = ", ".join(str(a.out / f) for f in (*outputs.OUT_FILES, *outputs.OUT_FIGURES))
    print(f"wrote {names}; {len(results)} runs in {wall:.1f} s")
    print(report.verdict(board))
    errors = [r["row"] for r in results if r["row"]["status"] == "error"]
    for r in errors:
        print(f"benchmark.py: error: {r['controller']} on {r['scenario']} seed "
              f"{r['seed']}: {r['error']}", file=sys.stderr)
    return 1 if errors else 0


def entry() -> int:
    """The command line (``drill-env-benchmark``, ``python scripts/benchmark.py``): its exit
    status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
