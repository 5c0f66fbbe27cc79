"""The sweep engine (agents/sweep/__init__.py, scripts/sweep.py): specs, determinism, the
local and Ray backends giving the same numbers, resuming an interrupted sweep."""

from __future__ import annotations

import doctest
import importlib.util
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from agents import sweep
from agents.sweep import table as sweep_table
from agents.sweep import Spec, SpecError, SweepError, init_ray, read_table, run_sweep

from subproc_util import script_env  # tests/subproc_util.py

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "sweep.py"

#: small specs of every kind of point (short runs: the numbers, not the physics)
SIMULATE = {"name": "sim", "kind": "simulate", "seed": 3,
            "fixed": {"t_end": 3.0, "window_start": 1.5},
            "grid": {"kmr_pct": [0.4, 100.0], "cmr_pct": [50.0, 100.0]}}
EPISODE = {"name": "ep", "kind": "episode", "fixed": {"episode_s": 1.0},
           "grid": {"controller": ["open_loop", "pid"]},
           "random": {"wd_rpm": {"low": 110.0, "high": 130.0}}, "samples": 1}
LINEAR = {"name": "lin", "kind": "linear", "grid": {"kmr_pct": [0.3, 100.0]},
          "fixed": {"n_cheb": 48}}


def _script():
    return importlib.import_module("agents.cli.sweep")


def _metrics(rows: list[dict]) -> list[dict]:
    """Every column but the timings, NaN as a string (so that == compares bits)."""
    return [{k: ("nan" if isinstance(v, float) and math.isnan(v) else v)
             for k, v in r.items() if k not in ("wall_s", "cpu_s")} for r in rows]


def _env():
    return script_env()


# -- specs ---------------------------------------------------------------------------------
def test_module_docstring_example():
    res = doctest.testmod(sweep, optionflags=doctest.ELLIPSIS)
    assert res.attempted > 0 and res.failed == 0


def test_points_are_deterministic():
    a, b = Spec.from_dict(EPISODE), Spec.from_dict(EPISODE)
    pa, pb = a.points(), b.points()
    assert len(pa) == len(a) == 2
    assert [p.key for p in pa] == [p.key for p in pb]
    assert [p.params for p in pa] == [p.params for p in pb]
    assert pa[0].params["seed"] != pa[1].params["seed"]  # derived per point
    other = Spec.from_dict(dict(EPISODE, seed=1)).points()
    assert other[0].params["wd_rpm"] != pa[0].params["wd_rpm"]  # another random draw
    g = Spec.from_dict(SIMULATE).points()  # the grid's product, the last axis fastest
    assert [(p.params["kmr_pct"], p.params["cmr_pct"]) for p in g] == [
        (0.4, 50.0), (0.4, 100.0), (100.0, 50.0), (100.0, 100.0)]
    assert g[0].params["eps_mpa"] is None and g[0].params["wd_rpm"] == 120.0
    assert Spec.from_dict(dict(SIMULATE, fixed={**SIMULATE["fixed"], "seed": 7})
                          ).points()[3].params["seed"] == 7
    swapped = Spec.from_dict(dict(SIMULATE, grid=dict(reversed(SIMULATE["grid"].items()))))
    assert swapped.hash != Spec.from_dict(SIMULATE).hash  # another order of the points
    fixed_rev = dict(reversed(SIMULATE["fixed"].items()))
    assert Spec.from_dict(dict(SIMULATE, fixed=fixed_rev)).hash == Spec.from_dict(SIMULATE).hash


@pytest.mark.parametrize("patch, message", [
    ({"grids": {}}, "unknown spec key(s) 'grids'"),
    ({"kind": "simulation"}, "unknown kind 'simulation'"),
    ({"grid": {"kmr": [1.0]}}, "unknown parameter 'kmr' for kind 'simulate'"),
    ({"grid": {"kmr_pct": [0.4, 150.0]}}, "kmr_pct must be in"),
    ({"grid": {"kmr_pct": []}}, "must be a non-empty list"),
    ({"grid": {"kmr_pct": [1.0, 1.0]}}, "lists a value twice"),
    ({"fixed": {"t_end": 1.0, "window_start": 2.0}}, "must be greater than window_start"),
    ({"fixed": {"t_end": 3.0, "window_start": 1.5, "kmr_pct": 1.0}}, "in both"),
    ({"random": {"vd_mm_s": {"low": 9.0, "high": 5.0}}, "samples": 2}, "must be below"),
    ({"random": {"vd_mm_s": {"low": 5.0, "high": 9.0}}}, "needs 'samples'"),
    ({"random": {"vd_mm_s": {"lo": 5.0, "hi": 9.0}}, "samples": 2}, "needs 'low' and 'high'"),
    ({"samples": 3}, "'samples' goes with 'random'"),
    ({"seed": -1}, "'seed' must be an integer"),
    ({"fixed": {"t_end": "long", "window_start": 1.5}}, "t_end must be a number"),
])
def test_bad_specs_are_clear_errors(patch, message):
    with pytest.raises(SpecError) as ei:
        Spec.from_dict(dict(SIMULATE, **patch))
    assert message in str(ei.value)


def test_episode_needs_a_known_controller():
    with pytest.raises(SpecError, match="needs the parameter 'controller'"):
        Spec.from_dict({"kind": "episode"})
    with pytest.raises(SpecError, match="unknown controller 'pdi'"):
        Spec.from_dict({"kind": "episode", "grid": {"controller": ["pdi"]}})


def test_cli_bad_spec_exits_2_without_traceback(tmp_path, capsys):
    bad = tmp_path / "bad.yml"
    bad.write_text("kind: simulate\ngrid: {kmr_pct: [0.0, 1.0]}\n")
    good = tmp_path / "good.json"
    good.write_text('{"kind": "linear"}')
    cli = _script()
    for argv, text in (([str(bad)], "kmr_pct must be in"),
                       ([str(tmp_path / "missing.yml")], "cannot read the spec"),
                       ([str(good), "--backend", "ray", "--workers", "2"], "--workers"),
                       ([str(good), "--address", "auto"], "--address goes with")):
        with pytest.raises(SystemExit) as ei:
            cli.main(argv)
        err = capsys.readouterr().err
        assert ei.value.code == 2 and text in err and "Traceback" not in err, err


def test_ray_backend_without_ray_names_the_extra(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(SweepError, match=r"pip install -e \.\[ray\]"):
        sweep.make_backend("ray")
    spec = tmp_path / "s.json"
    spec.write_text('{"kind": "linear"}')
    with pytest.raises(SystemExit) as ei:
        _script().main([str(spec), "--backend", "ray"])
    assert ei.value.code == 2 and "pip install -e .[ray]" in capsys.readouterr().err


# -- running, the table, resuming ------------------------------------------------------------
@pytest.fixture(scope="module")
def local_runs(tmp_path_factory):
    """Each small spec on the local backend: in-process (1 worker) and a pool of 2."""
    d = tmp_path_factory.mktemp("local")
    pool = sweep.LocalBackend(2)  # one pool for the three specs (spawning costs ~3 s)
    try:
        return {(name, w): run_sweep(spec, d / f"{name}_{w}.csv", progress=False,
                                     backend=sweep.LocalBackend(1) if w == 1 else pool)
                for name, spec in (("sim", SIMULATE), ("ep", EPISODE), ("lin", LINEAR))
                for w in (1, 2)}
    finally:
        pool.close()


def test_local_runs_write_the_table(local_runs):
    res = local_runs[("sim", 2)]
    assert res.complete and res.n_run == 4 and res.n_resumed == 0 and res.workers == 2
    meta, rows = read_table(res.table)
    import drill_env

    assert meta["version"] == drill_env.__version__ and meta["n_points"] == 4
    assert meta["spec"]["grid"] == SIMULATE["grid"] and meta["seed"] == 3
    assert [r["point"] for r in rows] == [0, 1, 2, 3]
    assert _metrics(rows) == _metrics(res.rows)  # the file reads back bit for bit
    for r in rows:
        assert r["status"] == "ok" and r["si_bha"] > 0 and r["wall_s"] > 0 < r["cpu_s"]
        assert r["steps_accepted"] > 0 and isinstance(r["steps_accepted"], int)
    ep = local_runs[("ep", 2)].rows
    assert [r["controller"] for r in ep] == ["open_loop", "pid"]
    assert all(r["status"] == "ok" and r["steps"] == 20 for r in ep)
    lin = local_runs[("lin", 2)].rows
    assert lin[0]["linear_stable"] and not lin[1]["linear_stable"]
    assert lin[1]["re_max_1_s"] == pytest.approx(3.86, abs=0.01)


@pytest.mark.parametrize("name", ["sim", "ep", "lin"])
def test_worker_count_does_not_change_the_numbers(local_runs, name):
    assert _metrics(local_runs[(name, 1)].rows) == _metrics(local_runs[(name, 2)].rows)


def test_growth_kind_checks_the_linear_verdict(tmp_path):
    spec = {"kind": "growth", "fixed": {"sim_s": 6.0},
            "grid": {"kmr_pct": [0.4, 100.0]}}
    rows = run_sweep(spec, tmp_path / "g.csv", workers=1, progress=False).rows
    soft, rigid = rows
    assert soft["linear_stable"] and soft["sim_stable"] and soft["growth_1_s"] < 0.03
    assert not rigid["linear_stable"] and not rigid["sim_stable"]
    assert soft["agree"] and rigid["agree"]


def test_interrupted_sweep_resumes_only_the_missing_points(local_runs, tmp_path):
    table = tmp_path / "t.csv"
    first = run_sweep(SIMULATE, table, workers=1, progress=False, stop_after=3)
    assert first.n_run == 3 and not first.complete
    with open(table, "a") as f:  # a killed writer's partial last line
        f.write("3,deadbeef,12")
    again = run_sweep(SIMULATE, table, workers=1, progress=False)
    assert (again.n_run, again.n_resumed) == (1, 3) and again.complete
    assert _metrics(again.rows) == _metrics(local_runs[("sim", 1)].rows)
    _, rows = read_table(table)
    assert len(rows) == 4 and len({r["key"] for r in rows}) == 4
    assert run_sweep(SIMULATE, table, workers=1, progress=False).n_run == 0
    with pytest.raises(sweep.TableMismatch, match="another spec"):
        run_sweep(dict(SIMULATE, seed=4), table, workers=1, progress=False)
    assert run_sweep(dict(SIMULATE, seed=4), table, workers=1, progress=False,
                     restart=True).n_run == 4


def test_killed_subprocess_then_restarted_finishes_the_rest(tmp_path):
    """A real kill: SIGKILL once 3 of 8 points are in the table, then the same command
    again runs only the missing ones."""
    spec = tmp_path / "kill.yml"
    spec.write_text("kind: simulate\nfixed: {t_end: 12.0, window_start: 6.0}\n"
                    "grid: {kmr_pct: [0.3, 0.4, 1.0, 100.0], cmr_pct: [50.0, 100.0]}\n")
    table = tmp_path / "kill.csv"
    cmd = [sys.executable, str(SCRIPT), str(spec), "--out", str(table), "--workers", "1",
           "--no-progress"]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < 120:
            n = table.read_text().count("\n") - 2 if table.exists() else 0
            if n >= 3 or proc.poll() is not None:
                break
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(30)
    done_before = len(read_table(table)[1])
    assert 3 <= done_before < 8, done_before
    out = subprocess.run(cmd, cwd=ROOT, env=_env(), capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert f"{8 - done_before} point(s) run, {done_before} already in the table" in out.stdout
    _, rows = read_table(table)
    assert [r["point"] for r in rows] == list(range(8))


# -- Ray -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ray_local():
    """A local Ray instance of 2 CPUs for this module, shut down after it."""
    ray = pytest.importorskip("ray")
    if ray.is_initialized():
        ray.shutdown()
    init_ray(num_cpus=2, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_a_local_ray_runs_its_workers_at_the_drivers_priority(ray_local):
    """``init_ray`` starts the local workers at the driver's niceness, not Ray's 15 (at
    15, beside one busy process on 2 cores, a worker gets about a tenth of a core)."""
    nice = ray_local.remote(lambda: os.nice(0))
    assert ray_local.get([nice.remote() for _ in range(2)]) == [os.nice(0)] * 2


@pytest.mark.parametrize("name, spec", [("sim", SIMULATE), ("ep", EPISODE), ("lin", LINEAR)])
def test_ray_equals_local_bit_for_bit(ray_local, local_runs, tmp_path, name, spec):
    res = run_sweep(spec, tmp_path / f"{name}.csv", backend="ray", progress=False)
    assert res.backend == "ray" and res.workers == 2 and res.complete
    assert _metrics(res.rows) == _metrics(local_runs[(name, 2)].rows)
    assert ray_local.is_initialized()  # the caller's instance is left running


def test_ray_resume_after_a_local_start(ray_local, local_runs, tmp_path):
    table = tmp_path / "mixed.csv"
    run_sweep(SIMULATE, table, workers=1, progress=False, stop_after=2)
    res = run_sweep(SIMULATE, table, backend="ray", progress=False)
    assert (res.n_run, res.n_resumed) == (2, 2)
    assert _metrics(res.rows) == _metrics(local_runs[("sim", 1)].rows)


# -- damaged tables, one writer per table, workers die with the sweep -----------------------
def _data_lines(table: Path) -> list[str]:
    return table.read_text().splitlines()[2:]


def test_damaged_rows_are_reported_and_run_again(local_runs, tmp_path, caplog):
    """A last row cut short (still ending in a newline: the old resume crashed on it)
    and a number shortened in place (the old resume kept it): both reported, dropped
    and run again; the table then reads as an uninterrupted one."""
    table = tmp_path / "d.csv"
    run_sweep(SIMULATE, table, workers=1, progress=False)
    lines = table.read_text().splitlines(keepends=True)
    assert lines[1].rstrip("\n").split(",")[-1] == "row_sha"
    row1 = lines[3].split(",")
    col = lines[1].rstrip("\n").split(",").index("si_bha")
    assert len(row1[col]) > 6
    row1[col] = row1[col][:6]  # 0.8438... -> 0.8438: a number shortened in place
    lines[3] = ",".join(row1)
    lines[-1] = lines[-1][: len(lines[-1]) // 2] + "\n"  # the last row cut short
    lines.insert(4, "not,a,row\n")  # and a line of garbage
    table.write_text("".join(lines))
    with caplog.at_level("WARNING", logger="agents.sweep"):
        _, rows = read_table(table)
    assert [r["point"] for r in rows] == [0, 2]
    assert len(caplog.records) == 3 and "damaged row" in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING", logger="agents.sweep"):
        again = run_sweep(SIMULATE, table, workers=1, progress=False)
    msgs = [r.getMessage() for r in caplog.records]
    assert len(msgs) == 3 and all("runs again" in m and "\n" not in m for m in msgs), msgs
    assert "checksum mismatch" in msgs[0] and "(point 1)" in msgs[0]
    assert (again.n_run, again.n_resumed, again.n_damaged) == (2, 2, 3) and again.complete
    assert _metrics(again.rows) == _metrics(local_runs[("sim", 1)].rows)
    caplog.clear()
    with caplog.at_level("WARNING", logger="agents.sweep"):
        _, rows = read_table(table)
    assert not caplog.records  # the damaged lines are gone from the file
    assert _metrics(rows) == _metrics(local_runs[("sim", 1)].rows)
    data = _data_lines(table)
    assert len(data) == 4 and len({line.split(",")[1] for line in data}) == 4
    assert run_sweep(SIMULATE, table, workers=1, progress=False).n_run == 0


def test_format_1_tables_still_read(tmp_path, local_runs):
    """A table of the previous layout (no row_sha column) reads back; resuming it is
    refused as another layout (restart overwrites)."""
    table = tmp_path / "old.csv"
    run_sweep(SIMULATE, table, workers=1, progress=False)
    lines = table.read_text().splitlines()
    meta = json.loads(lines[0][len(sweep_table.HEADER):])
    meta["format"] = 1
    old = [sweep_table.HEADER + json.dumps(meta)] + [line.rsplit(",", 1)[0] for line in lines[1:]]
    table.write_text("\n".join(old) + "\n")
    _, rows = read_table(table)
    assert _metrics(rows) == _metrics(local_runs[("sim", 1)].rows)
    with pytest.raises(sweep.TableMismatch, match="table format 1"):
        run_sweep(SIMULATE, table, workers=1, progress=False)


KILL_SPEC = ("kind: simulate\nfixed: {t_end: 12.0, window_start: 6.0}\n"
             "grid: {kmr_pct: [0.3, 0.4, 1.0, 100.0], cmr_pct: [50.0, 100.0]}\n")


@pytest.mark.skipif(sweep_table.fcntl is None, reason="no fcntl: tables are not locked")
def test_a_second_writer_stops_at_once(tmp_path):
    table = tmp_path / "locked.csv"
    fd = sweep_table._acquire(table)  # another writer holds the table
    try:
        with pytest.raises(sweep.TableLocked, match="being written by another sweep"):
            run_sweep(SIMULATE, table, workers=1, progress=False)
        assert not table.exists()
        spec = tmp_path / "s.yml"
        spec.write_text(KILL_SPEC)
        out = subprocess.run([sys.executable, str(SCRIPT), str(spec), "--out", str(table),
                              "--workers", "1", "--no-progress"], cwd=ROOT, env=_env(),
                             capture_output=True, text=True, timeout=120)
        assert out.returncode == 2
        err = out.stderr.strip().splitlines()
        assert len(err) == 1 and "being written by another sweep" in err[0], out.stderr
        assert f"pid {os.getpid()}" in err[0]
    finally:
        sweep_table._release(fd)
    assert run_sweep(SIMULATE, table, workers=1, progress=False, stop_after=1).n_run == 1


@pytest.mark.skipif(sweep_table.fcntl is None, reason="no fcntl: tables are not locked")
def test_two_concurrent_sweeps_leave_no_duplicates(tmp_path):
    spec = tmp_path / "two.yml"
    spec.write_text(KILL_SPEC)
    table = tmp_path / "two.csv"
    cmd = [sys.executable, str(SCRIPT), str(spec), "--out", str(table), "--workers", "1",
           "--no-progress"]
    procs = [subprocess.Popen(cmd, cwd=ROOT, env=_env(), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    codes = sorted(p.returncode for p in procs)
    assert codes in ([0, 0], [0, 2]), outs
    for p, (_, err) in zip(procs, outs):
        if p.returncode == 2:
            assert "being written by another sweep" in err
    data = _data_lines(table)
    keys = [line.split(",")[1] for line in data]
    assert len(keys) == len(set(keys)) == 8
    assert [r["point"] for r in read_table(table)[1]] == list(range(8))


def _children(pid: int) -> set[int]:
    """Every live descendant of ``pid`` (from /proc)."""
    parents = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rfind(")") + 2:].split()
            if fields[0] != "Z":
                parents.setdefault(int(fields[1]), set()).add(int(d.name))
    out, todo = set(), [pid]
    while todo:
        for c in parents.get(todo.pop(), ()):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def _alive(pids) -> set[int]:
    out = set()
    for p in pids:
        try:
            if Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
                out.add(p)
        except (OSError, IndexError):
            pass
    return out


def _start_pool_sweep(tmp_path, name: str):
    spec = tmp_path / f"{name}.yml"
    spec.write_text("kind: simulate\nfixed: {t_end: 150.0, window_start: 60.0}\n"
                    "grid: {kmr_pct: [0.3, 0.4, 1.0, 100.0], cmr_pct: [20.0, 50.0, 100.0]}\n")
    table = tmp_path / f"{name}.csv"
    proc = subprocess.Popen([sys.executable, str(SCRIPT), str(spec), "--out", str(table),
                             "--workers", "2", "--no-progress"], cwd=ROOT, env=_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    kids: set[int] = set()
    while time.monotonic() - t0 < 120 and proc.poll() is None:
        kids = _children(proc.pid)
        if len(kids) >= 3:  # the two workers and the resource tracker
            break
        time.sleep(0.05)
    assert proc.poll() is None and len(kids) >= 3, (kids, proc.poll())
    time.sleep(0.5)
    return proc, _children(proc.pid) | kids, table


def _gone_within(pids, seconds: float) -> set[int]:
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds and _alive(pids):
        time.sleep(0.1)
    return _alive(pids)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigkill_of_a_pool_sweep_leaves_no_process_behind(tmp_path):
    proc, kids, table = _start_pool_sweep(tmp_path, "k")
    proc.kill()
    proc.wait(30)
    left = _gone_within(kids, 10.0)
    assert not left, f"processes left behind: {left}"
    # the lock died with the writer: the same sweep resumes
    res = run_sweep(sweep.load_spec(tmp_path / "k.yml"), table, workers=1, progress=False)
    assert res.complete


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigterm_tears_the_pool_down(tmp_path):
    proc, kids, table = _start_pool_sweep(tmp_path, "t")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "stopped by SIGTERM" in err and "Traceback" not in err, err
    left = _gone_within(kids, 10.0)
    assert not left, f"processes left behind: {left}"
    read_table(table)  # whole rows only
