#!/usr/bin/env python3
"""Throughput of the sweep engine: the same sweep on the local backend with 1 and 2
workers and on Ray, side by side, with the overhead per task.

For each backend: the startup (a process pool spawned / Ray initialised, and a
warm-up of one point per worker so that every worker has loaded the numba kernels),
then two timed sweeps --

* the **real** sweep (default: 24 absorber settings x 40 s from the hanging start,
  the points of ``absorber_grid.py --quick`` and more): points per minute and the
  speed-up over one worker;
* a **tiny** sweep (40 points of 0.1 s of simulation, ~1 ms each): what the engine
  costs per point when the point costs nothing.

The overhead per task is ``(workers x wall - sum of the points' own wall_s) / points``:
the time a worker slot spends per point outside the point's simulation (dispatch,
(de)serialisation, the table, idle slots at the end).  The metrics of every backend
must equal the first one's bit for bit (checked, printed).

Example (from the repository root)::

    python scripts/bench_sweep.py                       # local-1, local-2, ray (2 CPUs)
    python scripts/bench_sweep.py --backends local1,local2 --json /tmp/bench_sweep.json
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from agents.cli import common as _cli
from agents import sweep  # noqa: E402

REAL = {"name": "bench_real", "kind": "simulate",
        "fixed": {"t_end": 40.0, "window_start": 20.0},
        "grid": {"kmr_pct": [0.4, 1.0, 2.0, 10.0, 50.0, 100.0],
                 "cmr_pct": [25.0, 50.0, 75.0, 100.0]}}
TINY = {"name": "bench_tiny", "kind": "simulate",
        "fixed": {"t_end": 0.1, "window_start": 0.05, "cmr_pct": 100.0},
        "grid": {"kmr_pct": [float(v) for v in range(1, 41)]}}
BACKENDS = ("local1", "local2", "ray")


def _backends(text: str) -> list[str]:
    out = [s.strip() for s in text.split(",") if s.strip()]
    bad = [s for s in out if s not in BACKENDS]
    if bad or not out:
        raise argparse.ArgumentTypeError(f"backends are {', '.join(BACKENDS)}; got {text!r}")
    return out


def make(name: str, cpus: int, address: str | None):
    if name.startswith("local"):
        return sweep.LocalBackend(int(name[5:]))
    ray = sweep.import_ray()
    if not ray.is_initialized():
        sweep.init_ray(address, num_cpus=cpus, log_to_driver=False)
    return sweep.RayBackend(address)


def measure(name: str, spec_real, spec_tiny, tmp: Path, cpus: int, address) -> dict:
    """Startup, the real and the tiny sweep on one backend (tables in a fresh folder
    ``tmp``)."""
    tmp.mkdir(parents=True)
    t0 = time.perf_counter()
    be = make(name, cpus, address)
    be.start()
    workers = max(1, be.workers)
    warm = sweep.Spec.from_dict(dict(TINY, name="warm", grid={
        "kmr_pct": [float(v) for v in range(1, 4 * workers + 1)]}))
    sweep.run_sweep(warm, tmp / f"{name}_warm.csv", backend=be, progress=False)
    startup = time.perf_counter() - t0
    out = {"backend": name, "workers": workers, "startup_s": startup}
    try:
        for label, spec in (("real", spec_real), ("tiny", spec_tiny)):
            res = sweep.run_sweep(spec, tmp / f"{name}_{label}.csv", backend=be,
                                  progress=False)
            cpu = sum(r["wall_s"] for r in res.rows)
            out[label] = {"points": res.n_run, "wall_s": res.wall_s,
                          "points_per_min": res.n_run / res.wall_s * 60,
                          "point_s": cpu / res.n_run,
                          "overhead_ms": (workers * res.wall_s - cpu) / res.n_run * 1e3,
                          "cpu_s": sum(r["cpu_s"] for r in res.rows) / res.n_run,
                          "rows": [{k: v for k, v in r.items() if k not in ("wall_s", "cpu_s")}
                                   for r in res.rows]}
    finally:
        be.close()
    return out


def _same(a: list[dict], b: list[dict]) -> bool:
    def norm(rows):
        return [{k: ("nan" if isinstance(v, float) and math.isnan(v) else v)
                 for k, v in r.items()} for r in rows]
    return norm(a) == norm(b)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter,
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--backends", type=_backends, default=list(BACKENDS),
                    help="comma-separated, of " + ", ".join(BACKENDS) + " (default: all, "
                         + ",".join(BACKENDS) + ")")
    ap.add_argument("--spec", type=Path, help="the real sweep (default: 24 x 40 s absorber "
                                              "points)")
    ap.add_argument("--ray-cpus", type=int, default=2,
                    help="CPUs of the local Ray instance, 1 .. the machine's cores (default 2)")
    ap.add_argument("--address", help="benchmark a Ray cluster instead of a local instance "
                                      "(default: a local instance of --ray-cpus CPUs)")
    ap.add_argument("--json", type=Path,
                    help="also write the figures as JSON (default: not written)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    _cli.check_count(ap, "--ray-cpus", a.ray_cpus, 1, os.cpu_count() or 1)
    if a.address is not None and not a.address.strip():
        ap.error("--address must not be empty")
    _cli.check_outputs(ap, ("--json", a.json, "file"))
    try:
        real = sweep.load_spec(a.spec) if a.spec else sweep.Spec.from_dict(REAL)
        tiny = sweep.Spec.from_dict(TINY)
        if "ray" in a.backends:
            sweep.import_ray()
    except (sweep.SpecError, sweep.SweepError) as exc:
        ap.error(str(exc))
    print(f"real sweep: {len(real)} {real.kind} points; tiny sweep: {len(tiny)} points of "
          f"{TINY['fixed']['t_end']:g} s; machine: {os.cpu_count()} cores, load average "
          + " ".join(f"{v:.2f}" for v in os.getloadavg()), flush=True)
    results = []
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        for name in a.backends:
            print(f"  {name} ...", flush=True)
            results.append(measure(name, real, tiny, Path(tmp) / f"{len(results)}_{name}",
                                   a.ray_cpus, a.address))
    base = results[0]
    head = (f"{'backend':<8} {'workers':>7} {'startup s':>9} {'points/min':>10} "
            f"{'speed-up':>8} {'s/point':>8} {'cpu s/point':>11} {'overhead/task ms':>16} "
            f"{'tiny points/min':>15} {'tiny overhead ms':>16} {'identical':>9}")
    print(head)
    print("-" * len(head))
    for r in results:
        same = _same(r["real"]["rows"], base["real"]["rows"]) and \
            _same(r["tiny"]["rows"], base["tiny"]["rows"])
        r["identical_to_first"] = same
        print(f"{r['backend']:<8} {r['workers']:>7} {r['startup_s']:>9.2f} "
              f"{r['real']['points_per_min']:>10.0f} "
              f"{r['real']['points_per_min'] / base['real']['points_per_min']:>8.2f} "
              f"{r['real']['point_s']:>8.3f} {r['real']['cpu_s']:>11.3f} "
              f"{r['real']['overhead_ms']:>16.1f} "
              f"{r['tiny']['points_per_min']:>15.0f} {r['tiny']['overhead_ms']:>16.1f} "
              f"{'yes' if same else 'NO':>9}")
    print("s/point, cpu s/point: the mean wall and CPU time of a point's simulation "
          "(cpu < wall: the cores are shared); overhead/task: (workers x wall - sum of the "
          "points' wall time) / points")
    if a.json:
        for r in results:
            for label in ("real", "tiny"):
                r[label].pop("rows")
        _cli.write_text("--json", a.json, json.dumps(results, indent=1) + "\n")
        print(f"wrote {a.json}")
    return 0 if all(r["identical_to_first"] for r in results) else 1


def entry() -> int:
    """The command line (``drill-env-bench-sweep``, ``python scripts/bench_sweep.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
