"""The benchmark script (``scripts/benchmark.py``) and the controller registry.

The end-to-end runs use ``--quick`` (10 s episodes, two scenarios) with the real
``open_loop`` and ``fixed_absorber`` controllers in a subprocess; if ``agents.controllers.fixed``
cannot be imported they fall back to an in-process run of ``main()`` with a test-local
open-loop stand-in registered through the registry API.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.bench import blocks, protocol, provenance, report, stats
from agents.bench import board as bench_board
from agents.bench import runs as bench_runs
from agents.controllers import registry
from agents.controllers.base import Controller

from subproc_util import script_env  # tests/subproc_util.py

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "benchmark.py"

REQUIRED = ("controller", "kind", "scenario", "held_out", "si_bha", "si_bit", "ssi",
            "stick_fraction", "off_bottom_fraction", "rop_mm_s", "energy_per_m_mj", "mse_mpa",
            "obs", "seed", "wall_s", "terminated")
METRIC_COLS = ("si_bha", "si_bit", "ssi", "stick_fraction", "off_bottom_fraction", "rop_mm_s",
               "energy_per_m_mj", "mse_mpa", "return", "terminated")


bench = importlib.import_module("agents.cli.benchmark")


class StandInOpenLoop(Controller):
    """Test-local stand-in: nominal voltages, episode-start absorber, held."""

    name = "stand_in"
    action_set = "full"

    @classmethod
    def from_env(cls, env, **kw):
        kw.setdefault("obs_mode", env.unwrapped.obs_set)
        return cls(env, **kw)

    def act(self, obs, info):
        sc = self.env.scenario
        return self.action(v_cd=sc.v_cd, v_c=sc.v_c, k_mr=sc.k_mr, c_mr=sc.c_mr)


def _real_controllers_available() -> bool:
    try:
        registry.load_class("open_loop")
        registry.load_class("fixed_absorber")
        return True
    except registry.ControllerImportError:
        return False


REAL = _real_controllers_available()
CONTROLLERS = ["open_loop", "fixed_absorber"] if REAL else ["stand_in"]


def _env():
    return script_env()


def _cli(*args, timeout=120):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], cwd=ROOT,
                          env=_env(), capture_output=True, text=True, timeout=timeout)


def _run_bench(args: list[str]) -> int:
    """The benchmark with ``args`` (``--controllers`` added): a subprocess with the real
    controllers, else ``main()`` in-process with the stand-in registered."""
    args = ["--controllers", ",".join(CONTROLLERS), "--no-progress", *map(str, args)]
    if REAL:
        p = _cli(*args)
        assert p.returncode == 0, p.stderr[-3000:]
        return p.returncode
    # in-process, the script is not importable by a spawned worker: one process only
    if "--workers" in args:
        i = args.index("--workers")
        del args[i:i + 2]
    registry.register("stand_in", f"{__name__}:StandInOpenLoop", overwrite=True)
    try:
        return bench.main(args)
    finally:
        registry.REGISTRY.pop("stand_in", None)


def _read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


README = """# project

intro

<!-- leaderboard:start -->
old typed table
<!-- leaderboard:end -->

tail
"""
TOP = "# top\n<!-- leaderboard-top:start -->\n<!-- leaderboard-top:end -->\nend\n"


@pytest.fixture(scope="module")
def quick_runs(tmp_path_factory):
    """Two ``--quick`` runs with one held-out scenario: 1 worker (updating a README
    copy), and 2 workers."""
    base = tmp_path_factory.mktemp("bench")
    readme = base / "README.md"
    readme.write_text(README)
    (base / "docs").mkdir()
    top = base / "TOP.md"
    top.write_text(TOP)
    a, b = base / "a", base / "b"
    rc = _run_bench(["--quick", "--out", a, "--scenario", "wd_rpm=90,vd_mm_s=5",
                     "--update-readme", readme, "--readme-top", top])
    assert rc == 0
    rc = _run_bench(["--quick", "--out", b, "--scenario", "wd_rpm=90,vd_mm_s=5",
                     "--workers", "2"])
    assert rc == 0
    return a, b, readme, top


# -- end to end --------------------------------------------------------------------------
def test_quick_outputs(quick_runs):
    a = quick_runs[0]
    for f in ("leaderboard.csv", "leaderboard.md", "critical_traces.png", "runs.csv",
              "controllers.csv", "leaderboard.json", "provenance.json"):
        assert (a / f).is_file() and (a / f).stat().st_size > 0, f
    rows = _read_csv(a / "leaderboard.csv")
    assert set(REQUIRED) <= set(rows[0])
    assert set(bench_runs.CI_COLUMNS) <= set(rows[0])
    runs = _read_csv(a / "runs.csv")
    assert len(runs) == 2 * len(rows)  # one per start
    for r in runs:  # the controller's own compute per step: positive, below the step's
        assert 0.0 < float(r["act_ms"]) < 1e3 * float(r["wall_s"]) / int(r["steps"]), r
    prov = json.loads((a / "provenance.json").read_text())
    for k in provenance.PACKAGES:
        assert k in prov["packages"]
    assert prov["starts"] == 2 and prov["physics_hash"] and "avx2" in prov["cpu"]
    assert prov["command"].startswith("python scripts/benchmark.py --")
    assert "drill_env/sim/dynamics.py" in prov["input_files"]
    # the block depends on the files of the policies it ran: none here
    assert not any(f.startswith("agents/policies/") for f in prov["input_files"])
    registry.discover_policies()
    files = provenance.input_files(controllers=["open_loop", "ppo_residual_rock"])
    assert {f"agents/policies/ppo_residual_rock{x}" for x in (".zip", ".json",
                                                              ".vecnormalize.pkl")} <= set(files)
    assert not any("_s1" in f or "recurrent" in f for f in files)
    assert "agents/policies/MANIFEST" in provenance.input_files()  # no controller list: all
    scen = [*protocol.QUICK_SCENARIOS, "wd90_vd5"]
    assert [(r["controller"], r["scenario"]) for r in rows] == \
        [(c, s) for c in CONTROLLERS for s in scen]
    for r in rows:
        assert r["kind"] in ("classical", "rl")
        assert r["held_out"] == ("True" if r["scenario"] == "wd90_vd5" else "False")
        # --quick: K = 2 seeded starts per cell, their extra settles listed
        assert r["seed"] == "0;1" and r["n_seeds"] == "2"
        assert r["start_extra_s"] == ";".join(f"{protocol.start_extra_s(k):g}" for k in (0, 1))
        assert r["start_gap_m"] == ";".join(f"{protocol.start_gap_m(k):g}" for k in (0, 1))
        assert r["obs"] == "full" and r["status"] == "ok"
        lo, mean, hi = (float(r[k]) for k in ("si_bha_lo", "si_bha", "si_bha_hi"))
        assert lo <= mean <= hi
        for k in ("si_bha", "si_bit", "ssi", "rop_mm_s", "energy_per_m_mj", "wall_s"):
            assert math.isfinite(float(r[k])), (k, r)
        assert 0 <= float(r["stick_fraction"]) <= 1
    held = [r for r in rows if r["scenario"] == "wd90_vd5"]
    assert held and all(float(r["wd_rpm"]) == 90 and float(r["vd_mm_s"]) == 5 for r in held)
    hard = [r for r in rows if r["scenario"] == "hard_rock"]
    assert all(float(r["eps_mpa"]) == 60 and float(r["sigma_mpa"]) == 60 for r in hard)
    md = (a / "leaderboard.md").read_text()
    assert md.count("\n|") >= 2 + len(CONTROLLERS)
    for c in CONTROLLERS:
        assert f"| {c} |" in md
    compute = next(line for line in md.splitlines()
                   if line.startswith(report.COMPUTE_PREFIX))
    for c in CONTROLLERS:
        assert re.search(rf"\b{c} [0-9.e+-]+\b", compute), compute
    assert (a / "critical_traces.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_quick_open_loop_is_the_rigid_stick_slip(quick_runs):
    a = quick_runs[0]
    rows = {(r["controller"], r["scenario"]): r for r in _read_csv(a / "leaderboard.csv")}
    ol = rows[(CONTROLLERS[0], "critical")]
    # the rigid rig at the critical point is in stick-slip: SI ~ 0.8, bit stops
    assert 0.5 < float(ol["si_bha"]) < 1.2 and float(ol["stick_fraction"]) > 0.01
    assert abs(float(ol["rop_mm_s"]) - 7.0) < 1.0


def test_deterministic_and_independent_of_workers(quick_runs):
    a, b = quick_runs[:2]
    ra, rb = _read_csv(a / "leaderboard.csv"), _read_csv(b / "leaderboard.csv")
    assert len(ra) == len(rb)
    for x, y in zip(ra, rb):
        assert (x["controller"], x["scenario"]) == (y["controller"], y["scenario"])
        for k in METRIC_COLS:
            assert x[k] == y[k], (x["controller"], x["scenario"], k)


def test_model_based_design_is_worker_independent(tmp_path):
    """LQR designs through a Riccati solve whose rounding depends on the BLAS thread
    count; the stick-slip dynamics amplify that, so the script pins one BLAS thread
    (for any inherited environment; here none is set)."""
    try:
        registry.load_class("lqr")
    except registry.ControllerImportError as exc:
        pytest.skip(str(exc))
    env = {k: v for k, v in _env().items()
           if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    out = []
    for w in (1, 2):
        p = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--controllers", "lqr",
                            "--workers", str(w), "--out", str(tmp_path / f"w{w}"),
                            "--no-progress"], cwd=ROOT, env=env, capture_output=True,
                           text=True, timeout=120)
        assert p.returncode == 0, p.stderr[-3000:]
        out.append(_read_csv(tmp_path / f"w{w}" / "leaderboard.csv"))
    for x, y in zip(*out):
        for k in METRIC_COLS:
            assert x[k] == y[k], (x["scenario"], k, x[k], y[k])


def test_update_page_writes_the_block_its_metadata_and_figure(quick_runs):
    """``--update-readme`` (the old name of ``--update-page``) replaces the block between
    the markers; the metadata (body hash, protocol, provenance) is in the JSON beside the
    page, the interval figure beside it too, and ``--readme-top`` wrote the top rows with
    a link to the page and their hash in the same JSON."""
    a, _, readme, top = quick_runs
    text = readme.read_text()
    assert "old typed table" not in text
    assert text.startswith("# project\n\nintro\n\n<!-- leaderboard:start -->")
    assert text.endswith("<!-- leaderboard:end -->\n\ntail\n")
    assert "leaderboard-meta" not in text and len(text) < 6000  # no JSON comment in the page
    block = text.split("<!-- leaderboard:start -->")[1].split("<!-- leaderboard:end -->")[0]
    assert "python scripts/benchmark.py" in block and "--quick" in block
    assert (a / "leaderboard.md").read_text().strip() in block
    meta, body = blocks.read_page(readme)
    assert meta["body_sha256"] == blocks.block_body_sha256(body)
    assert meta["protocol"]["starts"] == 2 and meta["protocol"]["quick"]
    assert meta["provenance"]["physics_hash"] and "drill_env/sim/dynamics.py" in meta["input_files"]
    assert body.splitlines()[2].startswith("Provenance: commit ")
    assert "](README.png)" in body
    assert (readme.parent / "README.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (a / "leaderboard.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    entries = json.loads(blocks.meta_path(readme).read_text())
    tb = blocks.read_top(top)
    assert entries["leaderboard-top"]["body_sha256"] == blocks.block_body_sha256(tb)
    assert entries["leaderboard-top"]["page_body_sha256"] == meta["body_sha256"]
    assert "[README.md](README.md)" in tb and top.read_text().endswith("end\n")
    ranked = [d for d in csv.DictReader(open(a / "controllers.csv"))]
    assert [ln.split(" | ")[1] for ln in tb.splitlines() if ln.startswith("| ")][1:] == \
        [r["controller"] for r in ranked][:blocks.TOP_ROWS]


# -- argument errors (exit 2 before anything runs) ----------------------------------------
@pytest.mark.parametrize("spec, msg", [("bogus=1", "unknown scenario key 'bogus'"),
                                       ("wd_rpm=-5", "must be > 0"),
                                       ("vd_mm_s=abc", "not a number"),
                                       ("kmr_pct=150", "(0, 100]"),
                                       ("wd_rpm", "not KEY=VAL")])
def test_bad_scenario_exits_2(tmp_path, spec, msg):
    p = _cli("--quick", "--out", tmp_path / "o", "--scenario", spec)
    assert p.returncode == 2, p.stderr
    assert msg in p.stderr and "usage:" in p.stderr
    assert not (tmp_path / "o").exists()


def test_parse_scenario_unit():
    assert protocol.parse_scenario("wd_rpm=90, vd_mm_s=5") == {"wd_rpm": 90.0, "vd_mm_s": 5.0}
    assert protocol.parse_scenario("eps_mpa=60,ln_mm=2") == {"eps_mpa": 60.0, "ln_mm": 2.0}
    for bad in ("", "wd_rpm=0", "cmr_pct=0", "cmr_pct=0.5", "lp_m=nan", "wd_rpm=1,wd_rpm=2",
                "sigma_mpa=-1"):
        with pytest.raises(Exception):
            protocol.parse_scenario(bad)
    assert protocol.scenario_name({"wd_rpm": 90.0, "vd_mm_s": 5.0}) == "wd90_vd5"


def test_held_out_flag_adds_the_preregistered_scenarios(tmp_path):
    a = bench.parse_args(["--quick", "--held-out", "--scenario", "wd_rpm=100",
                          "--out", str(tmp_path)])
    held = [(n, o) for n, o, h in a.scenarios if h]
    assert [n for n, _ in held] == [protocol.scenario_name(h) for h in protocol.HELD_OUT] + ["wd100"]
    for (_, opts), h in zip(held, protocol.HELD_OUT):
        assert opts == dict(protocol.CRITICAL, **h)
    names = {protocol.scenario_name(h) for h in protocol.HELD_OUT}
    for argv, on in (([], True), (["--no-held-out"], False), (["--quick"], False)):
        a = bench.parse_args([*argv, "--out", str(tmp_path)])
        assert ({n for n, _, h in a.scenarios if h} == names) is on, argv


def test_update_readme_without_markers_is_an_error(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# no markers here\n")
    p = _cli("--quick", "--out", tmp_path / "o", "--update-readme", readme)
    assert p.returncode == 2 and "leaderboard:start" in p.stderr
    assert readme.read_text() == "# no markers here\n"
    assert not (tmp_path / "o").exists()
    p = _cli("--quick", "--out", tmp_path / "o", "--update-readme", tmp_path / "missing.md")
    assert p.returncode == 2 and not (tmp_path / "missing.md").exists()


def test_every_output_is_checked_before_any_run(tmp_path):
    """``--out`` an existing file or an unwritable place, the page's metadata or figure
    path a directory, a ``--readme-top`` without markers: exit 2 with one line naming the
    output, before the first run (no folder made, no page changed)."""
    page = tmp_path / "page.md"
    page.write_text("<!-- leaderboard:start -->\n<!-- leaderboard:end -->\n")
    afile = tmp_path / "afile"
    afile.write_text("x")
    cases = [(["--out", afile], f"--out {afile}: exists and is not a directory"),
             (["--out", "/proc/x"], "--out /proc/x: cannot be created")]
    (tmp_path / "o2").mkdir()
    (tmp_path / "o2" / "runs.csv").mkdir()
    cases.append((["--out", tmp_path / "o2"], "runs.csv: is a directory"))
    (tmp_path / "page.meta.json").mkdir()
    cases.append((["--out", tmp_path / "o", "--update-page", page],
                  "page.meta.json: is a directory"))
    for argv, msg in cases:
        p = _cli("--quick", "--controllers", "open_loop", "--no-progress", *argv, timeout=60)
        assert p.returncode == 2, (argv, p.stderr)
        line = p.stderr.strip().splitlines()[-1]
        assert msg in line and "Traceback" not in p.stderr, (argv, p.stderr)
        assert "runs of" not in p.stderr  # nothing ran
    (tmp_path / "page.meta.json").rmdir()
    (tmp_path / "page.png").mkdir()
    with pytest.raises(SystemExit) as exc:
        bench.parse_args(["--quick", "--out", str(tmp_path / "o"), "--update-page", str(page)])
    assert exc.value.code == 2
    with pytest.raises(SystemExit):  # the README without its top markers
        bench.parse_args(["--quick", "--out", str(tmp_path / "o"), "--update-page", str(page),
                          "--readme-top", str(afile)])
    assert not (tmp_path / "o").exists() and "leaderboard:end" in page.read_text()


class FailsOnHardRock(StandInOpenLoop):
    """Test-local stand-in that raises on the ``hard_rock`` scenario (eps 60 MPa)."""

    def act(self, obs, info):
        if self.env.scenario.params.eps > 50e6:
            raise RuntimeError("boom on hard rock")
        return super().act(obs, info)


def test_a_failed_run_keeps_the_runs_done_before_it(tmp_path, capsys):
    """``runs.csv`` is written as each cell completes: a run that raises (without
    ``--keep-going``) ends the benchmark with exit 1, and the runs of the cells completed
    before it are on disk, exact."""
    registry.register("fails_hard", f"{__name__}:FailsOnHardRock", overwrite=True)
    try:
        rc = bench.main(["--quick", "--out", str(tmp_path / "o"), "--controllers",
                         "fails_hard", "--no-progress", "--workers", "1"])
    finally:
        registry.REGISTRY.pop("fails_hard", None)
    assert rc == 1
    err = capsys.readouterr().err
    assert "boom on hard rock" in err and "runs.csv" in err
    rows = _read_csv(tmp_path / "o" / "runs.csv")
    assert [(r["scenario"], r["seed"]) for r in rows] == [("critical", "0"), ("critical", "1")]
    assert all(math.isfinite(float(r["si_bha"])) and r["status"] == "ok" for r in rows)
    assert not (tmp_path / "o" / "leaderboard.csv").exists()


def test_row_log_flushes_each_write(tmp_path):
    path = tmp_path / "t.csv"
    with bench_runs.RowLog(path, ("a", "b")) as log:
        log.write([{"a": 0.1, "b": "x"}])
        assert _read_csv(path) == [{"a": repr(0.1), "b": "x"}]  # on disk before closing
        log.write([{"a": math.nan}])
    assert _read_csv(path)[1] == {"a": "nan", "b": ""}


def test_unknown_controller_exits_2(tmp_path):
    p = _cli("--quick", "--out", tmp_path / "o", "--controllers", "open_loop,nope")
    assert p.returncode == 2 and "nope" in p.stderr


def test_missing_controller_fails_naming_it(tmp_path, capsys):
    registry.register("ghost", "agents.no_such_module:Ghost")
    try:
        rc = bench.main(["--quick", "--out", str(tmp_path / "o"), "--controllers", "ghost",
                         "--no-progress"])
    finally:
        registry.REGISTRY.pop("ghost")
    assert rc == 1
    err = capsys.readouterr().err
    assert "'ghost'" in err and "agents.no_such_module:Ghost" in err
    assert not (tmp_path / "o").exists()


def test_rig4dof_benchmark_runs_the_absorber_free_controllers(tmp_path):
    """``--env DrillString-Rig4DOF-v0``: the rigid-bit rig, by default with the
    controllers that need no absorber; open loop sticks and slips there too, and the
    torsional loops cut the sticking."""
    out = tmp_path / "o"
    a = bench.parse_args(["--env", "DrillString-Rig4DOF-v0", "--quick", "--out", str(out)])
    assert a.controllers == list(protocol.ENVS["DrillString-Rig4DOF-v0"])
    assert bench.main(["--env", "DrillString-Rig4DOF-v0", "--quick", "--out", str(out),
                       "--controllers", "open_loop,soft_torque", "--no-progress"]) == 0
    rows = {(r["controller"], r["scenario"]): r
            for r in csv.DictReader(open(out / "leaderboard.csv"))}
    ol, st = rows[("open_loop", "critical")], rows[("soft_torque", "critical")]
    # (a start can fall inside a stick, which the loop then ends: not exactly 0)
    assert float(ol["stick_fraction"]) > 0.03
    assert float(st["stick_fraction"]) < 0.5 * float(ol["stick_fraction"])
    assert float(ol["si_bha"]) == pytest.approx(float(ol["si_bit"]), rel=1e-9)  # rigid bit
    assert (out / "leaderboard.md").read_text().startswith("DrillString-Rig4DOF-v0: ")


def test_field_track_runs_the_field_legal_controllers_under_the_preset(tmp_path):
    """``--track field``: by default the non-oracle classical controllers that support
    the ``field`` mode (no oracle, no LQR on the exact state) and the policies trained
    under the preset; every run is under ``sensing="field"``, and the block has its own
    markers."""
    a = bench.parse_args(["--track", "field", "--quick", "--out", str(tmp_path / "x")])
    assert "soft_torque_fixed" in a.controllers and "lqg" in a.controllers
    assert not {"soft_torque_absorber", "fixed_absorber", "lqr"} & set(a.controllers)
    assert all(registry.get(n).obs == "field" for n in a.controllers
               if registry.get(n).kind == "rl")
    assert not any(registry.get(n).obs == "field" for n in bench_runs.track_controllers("main"))
    out = tmp_path / "o"
    readme = tmp_path / "R.md"
    readme.write_text("a\n<!-- leaderboard:start -->\nmain\n<!-- leaderboard:end -->\n"
                      "<!-- leaderboard-field:start -->\n<!-- leaderboard-field:end -->\n")
    blocks.meta_path(readme).write_text('{"leaderboard": {"body_sha256": "kept"}}')
    assert bench.main(["--track", "field", "--quick", "--out", str(out), "--no-progress",
                       "--controllers", "open_loop,soft_torque_skyhook", "--workers", "1",
                       "--update-page", str(readme)]) == 0
    rows = list(csv.DictReader(open(out / "runs.csv")))
    assert {r["obs"] for r in rows} == {"field"} and len(rows) == 8
    text = readme.read_text()
    assert "\nmain\n" in text  # the main block is untouched
    meta, body = blocks.read_page(readme, "field")
    assert body.startswith("Generated with `python scripts/benchmark.py --track field")
    assert "| field (noisy surface" in body and meta["protocol"]["track"] == "field"
    # the main block's entry beside the page is kept
    assert json.loads(blocks.meta_path(readme).read_text())["leaderboard"] == \
        {"body_sha256": "kept"}
    assert json.loads((out / "provenance.json").read_text())["protocol"]["track"] == "field"
    # an oracle (or a controller without a field mode) named on the field track is refused
    assert bench.main(["--track", "field", "--quick", "--out", str(tmp_path / "p"),
                       "--controllers", "lqr", "--no-progress"]) == 1
    with pytest.raises(SystemExit):
        bench.parse_args(["--track", "field", "--variants"])


# -- registry ----------------------------------------------------------------------------
def test_registry_names_and_modes():
    assert registry.names()[:7] == ["open_loop", "fixed_absorber", "pid", "soft_torque",
                                    "z_torque", "lqr", "lqg"]
    assert registry.get("lqg").obs == "surface"
    assert registry.names("classical")[7] == "soft_torque_absorber"
    assert all(registry.get(n).obs == "full" for n in registry.names("classical")
               if n not in ("lqg", "mpc_lqg"))
    assert registry.get("lqr").target == "agents.controllers.lqr:LQRController"
    with pytest.raises(KeyError, match="unknown controller"):
        registry.get("nope")
    with pytest.raises(ValueError, match="already registered"):
        registry.register("pid", "agents.controllers.pid:PIDController")
    with pytest.raises(ValueError):
        registry.register("bad", "no_colon")
    with pytest.raises(ValueError):
        registry.register("bad", "a:B", obs="downhole")


def test_registry_missing_class_is_named():
    registry.register("ghost2", "agents.controllers.base:NoSuchClass")
    try:
        with pytest.raises(registry.ControllerImportError, match="ghost2.*NoSuchClass"):
            registry.load_class("ghost2")
    finally:
        registry.REGISTRY.pop("ghost2")


def test_registry_make_runs_an_episode():
    from agents.controllers.runner import run_episode

    registry.register("stand_in2", f"{__name__}:StandInOpenLoop")
    try:
        env = registry.make_env("stand_in2", episode_s=1.0, wd_rpm=90, vd_mm_s=5)
        env.reset(seed=0)
        ctrl = registry.make("stand_in2", env)
        assert ctrl.obs_mode == "full"
        res = run_episode(env, ctrl, seed=0)
        assert res.steps == 20 and not res.metrics["terminated"]
        assert np.isfinite(res.metrics["si_bha"])
        env_s = registry.make_env("stand_in2", episode_s=1.0, obs="surface")
        assert registry.make("stand_in2", env_s).obs_mode == "surface"
    finally:
        registry.REGISTRY.pop("stand_in2")


def test_register_policy_hook(tmp_path, monkeypatch):
    # a folder outside the repository: its MANIFEST counts only when named
    monkeypatch.setenv(registry.TRUST_DIR_ENV, str(tmp_path))
    with pytest.raises(FileNotFoundError):
        registry.register_policy("ppo_x", tmp_path / "missing.zip")
    (tmp_path / "ppo_x.zip").write_bytes(b"PK")
    (tmp_path / "ppo_x.vecnormalize.pkl").write_bytes(b"")
    (tmp_path / "ppo_x.json").write_text('{"obs": "surface"}')
    reports = []
    # not in a manifest: refused (policies are code, see tests/rl/test_policy_trust.py)
    assert registry.discover_policies(tmp_path, report=reports.append) == []
    assert "ppo_x" not in registry.REGISTRY and "not listed" in reports[0]
    registry.update_manifest(tmp_path, sorted(tmp_path.iterdir()))
    try:
        (e,) = registry.discover_policies(tmp_path)
        assert e.name == "ppo_x" and e.kind == "rl" and e.obs == "surface"
        assert e.target == registry.POLICY_LOADER
        assert e.kwargs["path"].endswith("ppo_x.zip")
        assert e.kwargs["sha256"] == registry.sha256_file(tmp_path / "ppo_x.zip")
        assert "ppo_x" in registry.names(kind="rl")
        assert registry.discover_policies(tmp_path) == []  # already registered
    finally:
        registry.REGISTRY.pop("ppo_x", None)
        registry.REFUSED.clear()
    with pytest.raises(ValueError, match="loader"):  # the one loader whitelist
        registry.register_policy("ppo_y", tmp_path / "ppo_x.zip", loader="no_such_pkg:Loader")


# -- the statistical protocol ----------------------------------------------------------------
def test_start_extra_is_seeded_and_bounded():
    ex = [protocol.start_extra_s(k) for k in range(50)]
    assert ex == [protocol.start_extra_s(k) for k in range(50)]  # deterministic
    assert all(0.0 <= x <= protocol.START_EXTRA_S for x in ex)
    assert len(set(ex)) > 45 and all(x == round(x, 3) for x in ex)  # ms grid
    assert protocol.start_extra_s(3, 0.0) == 0.0
    assert protocol.start_extra_s(3, 1.0) <= 1.0


def test_start_gap_is_seeded_bounded_and_its_own_stream():
    gaps = [protocol.start_gap_m(k) for k in range(50)]
    assert gaps == [protocol.start_gap_m(k) for k in range(50)]  # deterministic
    assert all(0.0 <= g <= protocol.START_GAP_M for g in gaps)
    assert len(set(gaps)) > 45 and all(abs(g * 1e6 - round(g * 1e6)) < 1e-6 for g in gaps)
    assert protocol.start_gap_m(3, 0.0) == 0.0
    # not the extra settle's draw rescaled: the two perturbations are independent
    ex = [protocol.start_extra_s(k) for k in range(50)]
    assert abs(np.corrcoef(gaps, ex)[0, 1]) < 0.5


def test_gap_start_is_an_independent_steady_start():
    """With a rock gap the start is the steady start of the same scenario with the rock
    that much further below the hanging bit (the paper's 60 s start: its own touchdown
    and developed motion), then advanced like any start; the rest of the scenario is the
    env's.  This checks the mechanics: the exact state, the clock, and that the env runs
    from it (what the independent starts do to a cell's interval is measured on the
    benchmark's scenarios, see the README's protocol paragraph)."""
    import dataclasses

    from agents.controllers.runner import run_episode
    from drill_env.sim.simulator import steady_start

    registry.register("stand_in4", f"{__name__}:StandInOpenLoop", overwrite=True)
    try:
        env = registry.make_env("stand_in4", episode_s=0.5)
        env.reset(seed=0)
        ctrl = registry.make("stand_in4", env)
        sc, n = env.unwrapped.scenario, env.unwrapped.core.batch.n_cells
        plain_st = steady_start(sc, n_cells=n)
        gap = protocol.start_gap_m(0)
        assert gap > 0
        st = protocol.perturbed_start(0.0, gap)(sc, plain_st)
        ref = steady_start(dataclasses.replace(sc, rock_gap=sc.rock_gap + gap), n_cells=n)
        np.testing.assert_array_equal(st.y, ref.y)
        np.testing.assert_array_equal(st.profile, ref.profile)
        assert st.t == 0.0 and not np.array_equal(st.y, plain_st.y)
        both = protocol.perturbed_start(1.234, gap)(sc, plain_st)
        assert both.t == 0.0 and not np.array_equal(both.y, st.y)
        res = run_episode(env, ctrl, seed=0, record=True,
                          start=protocol.perturbed_start(1.234, gap))
        plain = run_episode(env, ctrl, seed=0, record=True)
    finally:
        registry.REGISTRY.pop("stand_in4", None)
    assert res.traces["t"][0] == 0.0 and res.steps == plain.steps
    assert res.traces["w"][0] != plain.traces["w"][0]


def test_perturbed_start_is_the_steady_start_advanced():
    """The perturbed start is the cached steady start advanced under the nominal inputs;
    the env's episode starts exactly there (clock at 0), and with no extra it is the
    plain steady start."""
    from agents.controllers.runner import run_episode

    registry.register("stand_in3", f"{__name__}:StandInOpenLoop", overwrite=True)
    try:
        env = registry.make_env("stand_in3", episode_s=0.5)
        env.reset(seed=0)
        ctrl = registry.make("stand_in3", env)
        plain = run_episode(env, ctrl, seed=0, record=True)
        same = run_episode(env, ctrl, seed=0, record=True,
                           start=protocol.perturbed_start(0.0))
        moved = run_episode(env, ctrl, seed=0, record=True,
                            start=protocol.perturbed_start(1.234))
    finally:
        registry.REGISTRY.pop("stand_in3", None)
    assert plain.metrics == same.metrics
    np.testing.assert_array_equal(plain.traces["w"], same.traces["w"])
    assert moved.traces["t"][0] == 0.0 and moved.steps == plain.steps
    assert moved.traces["w"][0] != plain.traces["w"][0]
    from drill_env.sim.simulator import steady_start

    plain_st = steady_start(env.unwrapped.scenario, n_cells=env.unwrapped.core.batch.n_cells)
    st = protocol.perturbed_start(1.234)(env.unwrapped.scenario, plain_st)
    assert st.t == 0.0 and not np.array_equal(st.y, plain_st.y)
    assert protocol.perturbed_start(0.0)(env.unwrapped.scenario, plain_st) is plain_st


def test_iqm_and_bootstrap_intervals():
    from scipy.stats import trim_mean

    x = np.random.default_rng(1).normal(size=9)
    assert stats.iqm(x) == pytest.approx(trim_mean(x, 0.25))
    assert stats.iqm([1.0, 2.0, 3.0, 4.0, 100.0]) == 3.0
    # degenerate cases: equal values -> (v, v); one value or NaN -> undefined
    assert stats.bootstrap_ci([[0.5, 0.5, 0.5]]) == (0.5, 0.5)
    assert all(math.isnan(v) for v in stats.bootstrap_ci([[0.5]]))
    assert all(math.isnan(v) for v in stats.bootstrap_ci([[0.5, math.nan]]))
    strata = [[0.30, 0.32, 0.31, 0.35, 0.29], [1.0, 1.2, 1.1, 0.9, 1.5]]
    lo, hi = stats.bootstrap_ci(strata)
    assert lo < stats.point(strata) < hi
    assert (lo, hi) == stats.bootstrap_ci(strata)  # fixed seed: reproducible
    qlo, qhi = stats.bootstrap_ci(strata, "iqm")
    assert qlo <= stats.point(strata, "iqm") <= qhi
    # the paired relative difference: b is ~half of a
    a = [[0.40, 0.41, 0.39, 0.42, 0.38]] * 3
    b = [[0.20, 0.25, 0.22, 0.21, 0.23]] * 3
    v, lo, hi = stats.relative_difference_ci(a, b)
    assert v == pytest.approx(0.222 / 0.4 - 1) and lo < v < hi < -0.4


def test_overlapping_intervals_share_a_rank():
    r = stats.overlap_ranks([(0.20, 0.18, 0.22), (0.21, 0.20, 0.25),
                                    (0.50, 0.45, 0.55), (math.nan,) * 3,
                                    (0.30, 0.24, 0.31), (0.90, math.nan, math.nan)])
    # 0.20, 0.21 and 0.30 overlap in a chain: one group, rank 1 (tied); then 0.50 (4th),
    # the point-only 0.90 (5th), the NaN last
    assert r == [(1, True), (1, True), (4, False), (6, False), (1, True), (5, False)]
    assert stats.overlap_ranks([(0.1, 0.05, 0.15), (0.3, 0.2, 0.4)]) == \
        [(1, False), (2, False)]


def test_claims_are_computed_from_the_tables():
    """A hand-built board: the claims state the best RL against the best classical with
    the relative difference and whether the intervals separate."""
    def cell(vals):
        return [{"si_bha": v, "seed": k} for k, v in enumerate(vals)]

    runs = []
    for ctrl, kind, vals in (("rl_a", "rl", (0.20, 0.22, 0.21)),
                             ("cl_b", "classical", (0.40, 0.42, 0.41))):
        for scen, held in (("critical", False), ("h1", True)):
            for r in cell(vals):
                runs.append(dict(r, controller=ctrl, kind=kind, scenario=scen,
                                 held_out=held, obs="full", si_bit=r["si_bha"], ssi=0.5,
                                 stick_fraction=0.0, off_bottom_fraction=0.0, rop_mm_s=7.0,
                                 energy_per_m_mj=9.0, mse_mpa=60.0, wall_s=1.0,
                                 terminated=False, status="ok", error="", start_extra_s=0.1,
                                 **{k: 1.0 for k in protocol.SCENARIO_KEYS},
                                 **{"return": -1.0}))
    rows = bench_runs.aggregate(runs)
    scen = [("critical", {}, False), ("h1", {}, True)]
    board = bench_board.leaderboard(rows, scen, runs)
    assert [d["controller"] for d in board["ranking"]] == ["rl_a", "cl_b"]
    cl = report.claims(board)
    text = "\n".join(cl)
    assert "Held-out set, best RL against best classical: `rl_a`" in text
    assert "is 49 % below" in text and "intervals are separated" in text
    assert "Aim (30 % below" in text and "met: the whole interval" in text


def test_seeds_of_one_config_are_pooled_and_the_claim_uses_the_pool():
    """Three seeds of one RL config (one lucky): the pooled row holds seeds x starts per
    scenario, its IQM and interval come from all of them, and the RL claim is made with
    the pooled row, not with the luckiest seed."""
    def rows_of(ctrl, kind, vals):
        out = []
        for scen, held in (("critical", False), ("h1", True)):
            for k, v in enumerate(vals):
                out.append(dict(controller=ctrl, kind=kind, scenario=scen, held_out=held,
                                obs="full", si_bha=v, seed=k, si_bit=v, ssi=0.5,
                                stick_fraction=0.0, off_bottom_fraction=0.0, rop_mm_s=7.0,
                                energy_per_m_mj=9.0, mse_mpa=60.0, wall_s=1.0,
                                terminated=False, status="ok", error="", start_extra_s=0.1,
                                **{k_: 1.0 for k_ in protocol.SCENARIO_KEYS},
                                **{"return": -1.0}))
        return out

    runs = (rows_of("rl_s0", "rl", (0.10, 0.11, 0.12)) + rows_of("rl_s1", "rl", (0.50, 0.52, 0.51))
            + rows_of("rl_s2", "rl", (0.55, 0.56, 0.54))
            + rows_of("cl", "classical", (0.40, 0.42, 0.41)))
    rows = bench_runs.aggregate(runs)
    scen = [("critical", {}, False), ("h1", {}, True)]
    group = {"rl_s0": "rl_cfg", "rl_s1": "rl_cfg", "rl_s2": "rl_cfg"}
    board = bench_board.leaderboard(rows, scen, runs, group_of=group.get)
    pooled = next(d for d in board["ranking"] if d["controller"] == "rl_cfg (3 seeds)")
    assert pooled["members"] == ["rl_s0", "rl_s1", "rl_s2"] and pooled["training_seeds"] == 3
    assert pooled["held"]["n"] == 9
    vals = sorted([0.10, 0.11, 0.12, 0.50, 0.52, 0.51, 0.55, 0.56, 0.54])
    assert pooled["held"]["mean"] == pytest.approx(np.mean(vals))
    assert pooled["held"]["iqm"] == pytest.approx(stats.iqm(vals))
    assert pooled["held"]["lo"] < pooled["held"]["mean"] < pooled["held"]["hi"]
    text = "\n".join(report.claims(board))
    # the lucky seed alone would beat the classical; the pool does not
    assert "best RL against best classical: `rl_cfg (3 seeds)`" in text
    assert "`rl_s0`" in text and "pools the runs of the 3 training seeds" in text
    assert "Aim (30 % below" in text and "not met" in text


def test_an_oracle_is_labelled_and_not_the_classical_reference():
    """soft_torque_absorber simulates the scenario to tune itself: the registry marks it,
    the claims compare the RL policy with the best non-oracle classical controller."""
    assert registry.get("soft_torque_absorber").oracle
    assert not registry.get("soft_torque_fixed").oracle

    def rows_of(ctrl, kind, vals):
        return [dict(controller=ctrl, kind=kind, scenario=scen, held_out=held, obs="full",
                     si_bha=v, seed=k, si_bit=v, ssi=0.5, stick_fraction=0.0,
                     off_bottom_fraction=0.0, rop_mm_s=7.0, energy_per_m_mj=9.0,
                     mse_mpa=60.0, wall_s=1.0, terminated=False, status="ok", error="",
                     start_extra_s=0.1, **{k_: 1.0 for k_ in protocol.SCENARIO_KEYS},
                     **{"return": -1.0})
                for scen, held in (("critical", False), ("h1", True))
                for k, v in enumerate(vals)]

    runs = (rows_of("soft_torque_absorber", "classical", (0.10, 0.11, 0.12))
            + rows_of("soft_torque_fixed", "classical", (0.40, 0.42, 0.41))
            + rows_of("rl_a", "rl", (0.20, 0.22, 0.21)))
    rows = bench_runs.aggregate(runs)
    board = bench_board.leaderboard(rows, [("critical", {}, False), ("h1", {}, True)], runs)
    text = "\n".join(report.claims(board))
    assert "best RL against best classical: `rl_a`" in text and "`soft_torque_fixed`" in text
    assert "Oracles (" in text and "best RL against the oracle" in text


def test_rop_deviation_and_rule():
    """The ROP column: mean over the suite of ROP / V_d - 1, marked outside +-5 %."""
    d = {"rows": {"a": {"rop_mm_s": 7.7, "vd_mm_s": 7.0}, "b": {"rop_mm_s": 5.0,
                                                             "vd_mm_s": 5.0}}}
    assert bench_board.rop_deviation(d, ["a", "b"]) == pytest.approx(0.05)
    assert bench_board.rop_deviation(d, ["a"]) == pytest.approx(0.10)
    assert "✗" in report._rop_cell(0.10) and "✗" not in report._rop_cell(-0.04)
    assert math.isnan(bench_board.rop_deviation(d, ["a", "missing"]))
