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
  through :func:`agents.bench.runs.run_one` (the benchmark's loop and metrics);
* ``linear`` -- the rightmost characteristic root of the linearised delay model at
  the scenario (:func:`drill_env.analysis.linear.stability_map` at one point;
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
die with the sweep's process, even a SIGKILLed one
(:func:`agents.sweep.backends._worker_init`); an error, Ctrl-C or SIGTERM/SIGHUP
(:func:`stop_on_signals`) kills them at once when :func:`run_sweep` made the backend
(``LocalBackend.terminate`` otherwise).  ``"ray"``: one Ray task per point
(``num_cpus=1``) on the cluster at ``address`` (default: a Ray instance already
initialised in this process, else a new local one); needs the optional extra,
``pip install -e .[ray]``.  Both run each point with one BLAS/OpenMP thread.

The parts
---------
This module runs a sweep (:func:`run_sweep`) and re-exports the public names of its
parts: :mod:`agents.sweep.kinds` (what one point runs: the kinds, their parameters,
:func:`run_point`), :mod:`agents.sweep.spec` (the spec and its points),
:mod:`agents.sweep.table` (the resumable table and its lock),
:mod:`agents.sweep.backends` (the process pool, Ray, the signals) and
:mod:`agents.documents` (spec files read as data).

>>> from agents.sweep import Spec
>>> spec = Spec.from_dict({"kind": "simulate", "fixed": {"t_end": 4.0, "window_start": 2.0},
...                        "grid": {"kmr_pct": [0.4, 100.0]}})
>>> [p.params["kmr_pct"] for p in spec.points()]
[0.4, 100.0]
>>> res = run_sweep(spec, "/tmp/ray_sweep/doc.csv", workers=1, restart=True,
...                 progress=False)  # doctest: +SKIP
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

from agents.documents import read_document
from agents.sweep.backends import (RAY_HINT, THREAD_ENV, LocalBackend, RayBackend,
                                   SweepInterrupted, add_backend_args, backend_from_args,
                                   import_ray, init_ray, make_backend, stop_on_signals)
from agents.sweep.kinds import KINDS, Kind, SpecError, SweepError, kind, run_point
from agents.sweep.spec import Point, Spec, load_spec
from agents.sweep.table import TableLocked, TableMismatch, _Table, read_table

__all__ = ["Spec", "Point", "Kind", "KINDS", "SpecError", "SweepError", "TableMismatch",
           "TableLocked", "SweepInterrupted", "SweepResult",
           "LocalBackend", "RayBackend", "make_backend", "add_backend_args",
           "backend_from_args", "init_ray", "import_ray", "stop_on_signals",
           "run_sweep", "run_point", "read_table", "load_spec", "read_document",
           "RAY_HINT", "THREAD_ENV"]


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
