"""Every output of every command-line program is checked before the work, a failed write
is one line naming the file, and long runs keep the rows done (issue 36, item 3).

The command lines run in this process (``main(argv)`` through :func:`agents.cli.common.run`,
as ``entry()`` runs them) under an alarm: a check that is missing shows as work started
(the alarm, or output on stdout), not as a silent pass.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import importlib
import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from interrupt_util import interrupt_after_first_row

from agents.cli import common as _cli

ROOT = Path(__file__).resolve().parents[2]
CLI = sorted(p.stem for p in (ROOT / "agents" / "cli").glob("*.py")
             if p.stem not in ("__init__", "common", "args", "docblocks"))
#: the benchmark's own output handling belongs to agents/cli/benchmark.py's tests
NOT_HERE = {"benchmark"}
#: option names that are outputs (a new one must be listed in OUTPUTS)
OUTPUT_NAMES = {"out", "json", "csv", "plot", "dest", "update_readme"}
SPEC = str(ROOT / "agents" / "sweep" / "specs" / "absorber_quick.yml")
TRAIN = ["--algo", "ppo", "--config", str(ROOT / "agents" / "hyperparams" / "ppo.yml")]
POLICY = str(ROOT / "agents" / "policies" / "ppo_residual_rock.zip")
#: script -> (its output options and their kind, the other arguments it needs)
OUTPUTS = {
    "absorber_grid": ({"--out": "dir"}, []),
    "action_convergence": ({"--out": "dir"}, []),
    "bench_compare": ({"--json": "file"}, []),
    "bench_peer": ({"--json": "file", "--update-readme": "existing"}, []),
    "bench_sim": ({"--json": "file"}, []),
    "bench_sweep": ({"--json": "file"}, []),
    "convergence": ({"--out": "dir", "--update-readme": "existing"}, []),
    "curves": ({"--out": "dir"}, ["--runs", "g={run}"]),
    "datasets": ({"--out": "dir"}, []),
    "evaluate": ({"--csv": "file"}, [POLICY]),
    "fig_besselink": ({"--out": "file"}, []),
    "fig_liu8dof": ({"--out": "file", "--json": "file"}, []),
    "fig_rgd": ({"--out": "file"}, []),
    "fig_rig4dof": ({"--out": "file", "--json": "file"}, []),
    "results": ({"--update-readme": "existing"}, []),
    "ship_policy": ({"--dest": "dir"}, ["{run}", "shipped"]),
    "simulate": ({"--json": "file", "--plot": "file"}, []),
    "stability_map": ({"--out": "file", "--json": "file"}, []),
    "sweep": ({"--out": "file"}, [SPEC]),
    "train": ({"--out": "dir"}, TRAIN),
    "tune": ({"--out": "dir"}, TRAIN),
}


def _module(name):
    return importlib.import_module(f"agents.cli.{name}")


@pytest.mark.parametrize("name", CLI)
def test_every_output_option_is_listed_here(name):
    """Each output-like option of each program is in :data:`OUTPUTS` (so it is tested)."""
    if name in NOT_HERE:
        return
    ap = _module(name).build_parser()
    found = {a.option_strings[-1] for a in ap._actions
             if a.option_strings and a.dest in OUTPUT_NAMES}
    assert found == set(OUTPUTS.get(name, ({}, []))[0]), (name, found)


class _Alarm(Exception):
    pass


def _run_main(name, argv, seconds=60):
    """``(exit status, stdout, stderr)`` of ``main(argv)`` through :func:`_cli.run`,
    stopped by an alarm after ``seconds`` (then: the check is missing)."""
    def ring(*_):
        raise _Alarm(f"{name} {argv}: still running after {seconds} s: no check up front")

    old = signal.signal(signal.SIGALRM, ring)
    signal.alarm(seconds)
    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = _cli.run(_module(name).main, argv)
            except SystemExit as exc:  # argparse's ap.error
                rc = exc.code
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return rc, out.getvalue(), err.getvalue()


def _one_line(err: str) -> str:
    lines = [x for x in err.splitlines() if x.strip() and not x.startswith(("usage:", " "))]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _cases():
    for name, (outs, _) in OUTPUTS.items():
        for flag, kind in outs.items():
            yield name, flag, kind, "unwritable"
            if kind in ("file", "existing"):
                yield name, flag, kind, "directory"
            if kind == "file":
                yield name, flag, kind, "full device"
            if kind == "dir":
                yield name, flag, kind, "a file"


@pytest.mark.parametrize("name,flag,kind,bad", list(_cases()))
def test_a_bad_output_is_one_line_before_any_work(name, flag, kind, bad, tmp_path,
                                                  monkeypatch):
    monkeypatch.chdir(tmp_path)
    run = tmp_path / "run"
    run.mkdir()
    for f in ("best.zip", "best.vecnormalize.pkl", "config.yml", "eval.csv"):
        (run / f).write_text("")
    (run / "best.json").write_text("{}")
    extra = [a.format(run=run) for a in OUTPUTS[name][1]]
    suffix = ".png" if flag in ("--out", "--plot") and kind == "file" else ".json"
    path = {"unwritable": f"/proc/no/such/x{suffix}", "directory": str(tmp_path),
            "full device": "/dev/full", "a file": str(run / "config.yml")}[bad]
    if bad == "full device" and suffix == ".png":
        pytest.skip("/dev/full has no figure suffix")  # refused by its format alone
    t0 = time.perf_counter()
    rc, out, err = _run_main(name, [*extra, flag, path])
    line = _one_line(err)
    assert rc == 2, (rc, err)
    assert f"{flag} {path}" in line or (bad == "unwritable" and path in line), line
    assert out == "" or name in ("evaluate",) and "loading" not in out, out
    assert time.perf_counter() - t0 < 30


@pytest.mark.parametrize("argv,msg", [
    (["--wd-range", "100", "50"], "--wd-range LOW must be below HIGH, got 100 and 50"),
    (["--vd-range", "5", "5"], "--vd-range LOW must be below HIGH"),
    (["--k-range", "50", "10"], "--k-range LOW must be below HIGH"),
    (["--c-range", "10", "200"], "--c-range HIGH must be"),
    (["--wd-range", "-1", "50"], "--wd-range LOW must be"),
    (["--vd-range", "1", "nan"], "--vd-range HIGH must be"),
])
def test_stability_map_ranges(argv, msg, tmp_path):
    rc, out, err = _run_main("stability_map", [*argv, "--out", str(tmp_path / "m.png")], 20)
    assert rc == 2 and msg in _one_line(err) and out == "", err


@pytest.mark.parametrize("name", CLI)
def test_every_range_argument_checks_low_below_high(name):
    """Every ``LOW HIGH`` option (``nargs=2``) of every program refuses a reversed pair
    in one line before any work."""
    if name in NOT_HERE:
        return
    ap = _module(name).build_parser()
    for a in ap._actions:
        if a.nargs == 2 and a.option_strings:
            lo, hi = a.default
            flag = a.option_strings[-1]
            rc, out, err = _run_main(name, [flag, f"{hi:g}", f"{lo:g}"], 20)
            assert rc == 2 and f"{flag} LOW must be below HIGH" in _one_line(err), err


@pytest.mark.parametrize("name,argv,msg", [
    ("fig_liu8dof", ["--low-rpm", "240", "--high-rpm", "40"],
     "--low-rpm must be below --high-rpm, got 240 and 40"),
    ("simulate", ["--t-end", "10", "--window-start", "20"],
     "--window-start must be below --t-end, got 20 and 10"),
    ("absorber_grid", ["--t-end", "10", "--window-start", "10"],
     "--window-start must be below --t-end"),
])
def test_option_pairs_that_bound_a_range(name, argv, msg, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = _run_main(name, argv, 20)
    assert rc == 2 and msg in _one_line(err), err


# -- the write itself ---------------------------------------------------------------------
def test_a_failed_write_is_one_line_naming_the_option_and_file(capsys):
    """A write that fails after the checks (here ``/dev/full``, which the check would have
    caught) is one line with exit status 2, not ``No space left on device`` alone."""
    def main(argv):
        _cli.write_text("--json", "/dev/full", "x" * 100_000)

    assert _cli.run(main) == 2
    err = capsys.readouterr().err
    assert _one_line(err).endswith("error: --json /dev/full: cannot write: No space left on "
                                   "device"), err


def test_a_failed_figure_names_the_file(tmp_path, capsys):
    from matplotlib.figure import Figure

    d = tmp_path / "gone"
    d.mkdir()

    def main(argv):
        with _cli.writing("--plot", d / "x.png"):
            os.rmdir(d)  # removed between the check and the write
            Figure().savefig(d / "x.png")

    assert _cli.run(main) == 2
    assert f"--plot {d / 'x.png'}: cannot write: No such file or directory" in \
        _one_line(capsys.readouterr().err)


def test_rows_written_before_a_failure_are_kept(tmp_path):
    path = tmp_path / "rows.csv"
    with pytest.raises(KeyboardInterrupt):
        with _cli.RowWriter("--csv", path, ["a", "b"]) as w:
            w.write({"a": 1, "b": 2.5})
            w.write({"a": 2})
            raise KeyboardInterrupt
    assert list(csv.DictReader(path.open())) == [{"a": "1", "b": "2.5"}, {"a": "2", "b": ""}]
    with pytest.raises(_cli.OutputError, match="--csv /dev/full: cannot write"):
        with _cli.RowWriter("--csv", "/dev/full", ["a"]) as w:
            w.write({"a": "x" * 100_000})


def test_the_existing_file_policy(tmp_path):
    ap = argparse.ArgumentParser(prog="p")
    f = tmp_path / "f.csv"
    f.write_text("old")
    _cli.check_outputs(ap, ("--out", f, "file"))  # replaced (the default)
    _cli.check_outputs(ap, ("--out", f, "file", "resume"))
    with pytest.raises(SystemExit):
        _cli.check_outputs(ap, ("--out", f, "file", "refuse"))
    with pytest.raises(SystemExit):
        _cli.check_outputs(ap, ("--out", f, "file"), ("--json", f, "file"))
    assert _cli.output_problem(f, "file", "refuse").startswith("exists already")
    with pytest.raises(ValueError):
        _cli.output_problem(f, "file", "keep")


def test_evaluate_keeps_the_rows_of_an_interrupted_run(tmp_path):
    """``evaluate --csv`` writes a scenario's row when its episodes are done: interrupted
    in the second scenario, the first one's row is in the file (and the exit is 130)."""
    out = tmp_path / "eval.csv"
    rc, so, se = interrupt_after_first_row(
        "evaluate.py", [POLICY, "--scenario", "critical", "--scenario", "wd_rpm=100",
                        "--episode-s", "0.5", "--episodes", "1", "--csv", out], out)
    rows = list(csv.DictReader(out.open()))
    assert rows and rows[0]["scenario"] == "critical", (so, se)
    assert float(rows[0]["si_bha"]) >= 0
    assert rc in (0, 130), se  # 0: it finished before the signal arrived
    if rc == 130:
        assert _one_line(se).endswith("interrupted") and len(rows) == 1


def test_the_simulate_progress_bar_prints_rounded_counts(capsys):
    """The progress bar over simulated time prints ``2.5/3.0``, never the float sum
    (``24.010187000000002/150.0``)."""
    import re

    from drill_env.sim.simulator import Scenario, Simulator

    sim = Simulator(Scenario.paper())
    sim.reset_hanging()
    sim.run(3.0, sample_dt=0.01, progress=True)
    err = capsys.readouterr().err
    counts = re.findall(r"\| (\S+)/(\S+) sim s", err)
    assert counts and counts[-1][1] == "3.0", err
    assert all(re.fullmatch(r"\d+\.\d", n) for pair in counts for n in pair), counts
