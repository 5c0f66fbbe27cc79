"""The benchmark's runs: one (controller, scenario) cell of seeded starts
(:func:`run_cell`), the cells of a benchmark in a process pool (:func:`run_all`), the
per-cell means (:func:`aggregate`) and the CSV tables (:func:`write_csv`,
:class:`RowLog`).

Runs are independent: a run builds its env and controller from its own inputs only, so
the numbers do not depend on the worker count or on the order runs finish.
"""

from __future__ import annotations

import csv
import math
import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from agents.bench.protocol import CRITICAL, DEFAULT_EPISODE_S, ENVS, SCENARIO_KEYS
from agents.bench.protocol import perturbed_start, start_extra_s, start_gap_m
from agents.bench.stats import bootstrap_ci, iqm
from agents.controllers import registry

METRICS = ("si_bha", "si_bit", "ssi", "stick_fraction", "off_bottom_fraction", "rop_mm_s",
           "energy_per_m_mj", "mse_mpa", "return")
#: per-cell interval columns of ``leaderboard.csv`` (SI bha over the starts)
CI_COLUMNS = ("si_bha_lo", "si_bha_hi", "si_bha_iqm", "si_bha_iqm_lo", "si_bha_iqm_hi")
COLUMNS = ("controller", "kind", "scenario", "held_out", *METRICS, *CI_COLUMNS, "obs",
           "seed", "n_seeds", "start_extra_s", "start_gap_m", "wall_s", "act_ms", "terminated",
           "status", "error", *SCENARIO_KEYS)
RUN_COLUMNS = ("controller", "kind", "scenario", "held_out", *METRICS, "obs", "seed",
               "start_extra_s", "start_gap_m", "steps", "wall_s", "act_ms", "terminated",
               "termination", "status", "error", *SCENARIO_KEYS)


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
            row["act_ms"] = 1e3 * res.act_cpu_s / max(int(res.steps), 1)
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
            row.update(status="error", error=f"{type(exc).__name__}: {exc}", steps=0,
                       act_ms=math.nan)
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
        agg["act_ms"] = float(np.mean([r.get("act_ms", math.nan) for r in rows]))
        agg["terminated"] = any(r["terminated"] for r in rows)
        st = [r["status"] for r in rows]
        agg["status"] = "error" if "error" in st else ("terminated" if "terminated" in st
                                                       else "ok")
        agg["error"] = "; ".join(r["error"] for r in rows if r["error"])
        out.append(agg)
    return out




def csv_value(v):
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return v


class RowLog:
    """A CSV table written as its rows come: the header on opening, each :meth:`write`
    flushed to disk, so that an interrupted or failed run keeps the rows written (floats
    as ``repr``: read back exactly).  A context manager."""

    def __init__(self, path: Path, columns):
        self.path, self.columns = Path(path), list(columns)
        self._f = open(self.path, "w", newline="")
        self._w = csv.DictWriter(self._f, fieldnames=self.columns, extrasaction="ignore")
        self._w.writeheader()
        self._f.flush()

    def write(self, rows) -> None:
        for r in rows:
            self._w.writerow({k: csv_value(r.get(k, "")) for k in self.columns})
        self._f.flush()

    def close(self) -> None:
        self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def write_csv(path: Path, rows: list[dict], columns) -> None:
    """The table ``rows`` (dicts; the ``columns`` in order, missing ones empty) at ``path``."""
    with RowLog(path, columns) as log:
        log.write(rows)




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


def build_tasks(a) -> list[dict]:
    """One task per (controller, scenario) cell with its ``--starts`` starts
    (:func:`run_cell`: the controller is built once per cell)."""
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


def run_all(tasks: list[dict], workers: int, progress: bool, on_cell=None) -> list[dict]:
    """Run the cells (in a process pool when ``workers > 1``); the runs' results in
    task order, then start order.  The bar counts runs (episodes) and shows the ETA.
    ``on_cell(results)`` is called with each cell's results as it completes (in
    completion order), e.g. :meth:`RowLog.write` of their rows."""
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
        if on_cell is not None:
            on_cell(rs)

    try:
        workers = min(workers, len(tasks))
        if workers <= 1:
            worker_init()
            for i, t in enumerate(tasks):
                done(i, run_cell(t))
        else:
            import multiprocessing as mp

            with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                     initializer=worker_init) as ex:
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


def check_controllers(a) -> None:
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
