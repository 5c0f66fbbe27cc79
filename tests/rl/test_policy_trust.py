"""Policies are code: the benchmark and ``scripts/evaluate.py`` load only the policy
files listed with their SHA-256 in the policy directory's ``MANIFEST``
(:mod:`agents.controllers.registry`), sidecars are validated before anything is imported, and
``--allow-untrusted PATH`` is the one way to run another file.

The malicious policy is a zip whose ``data`` entry is what SB3's loader unpickles
(``{":serialized:": base64(pickle)}``); its payload writes a marker file.  Every refusal
test asserts the marker never appears; the ``--allow-untrusted`` tests show the payload
does write it when the file is loaded, so the refusal tests can fail.  The policy
directory is a tmp dir (``$DRILL_ENV_POLICY_DIR`` for the scripts, the ``directory``
argument in process), trusted by name (``$DRILL_ENV_TRUST_POLICY_DIR``) except in the tests
of trust by location, where a planted folder with its own ``MANIFEST`` is refused.
Nothing is trained.
"""

from __future__ import annotations

import base64
import json
import pathlib
import pickle
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from agents.controllers import registry

from subproc_util import script_env  # tests/subproc_util.py

ROOT = Path(__file__).resolve().parents[2]
BENCHMARK = ROOT / "scripts" / "benchmark.py"
EVALUATE = ROOT / "scripts" / "evaluate.py"
SHIPPED = ("ppo_residual_rock", "ppo_residual_rock_s1", "ppo_residual_rock_s2",
           "recurrent_ppo_residual_rock", "recurrent_ppo_residual_rock_s1",
           "recurrent_ppo_residual_rock_s2",
           "recurrent_ppo_residual_field",
           "recurrent_ppo_residual_field_s1", "recurrent_ppo_residual_field_s2",
           "recurrent_ppo_residual_field_asym", "recurrent_ppo_residual_field_asym_s1",
           "recurrent_ppo_residual_field_asym_s2",
           "recurrent_ppo_residual_field_mpc", "recurrent_ppo_residual_field_mpc_s1",
           "recurrent_ppo_residual_field_mpc_s2",
           "recurrent_ppo_residual_field_mpc_kl", "recurrent_ppo_residual_field_mpc_kl_s1",
           "recurrent_ppo_residual_field_mpc_kl_s2",
           "recurrent_ppo_residual_rock_mpc", "recurrent_ppo_residual_rock_mpc_s1",
           "recurrent_ppo_residual_rock_mpc_s2",
           "recurrent_ppo_residual_rock_mpc_eval60", "recurrent_ppo_residual_rock_mpc_eval60_s1",
           "recurrent_ppo_residual_rock_mpc_eval60_s2")


class _Payload:
    """Unpickles to ``Path(marker).write_text("pwned")`` (no class needed on load)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (pathlib.Path.write_text, (pathlib.Path(self.marker), "pwned"))


def evil_zip(path: Path, marker: Path) -> Path:
    """An SB3-looking model zip whose ``data`` makes SB3's loader unpickle the payload
    (``policy_class`` names a PPO policy module, so the algorithm is told without
    unpickling, as :func:`agents.rl.sb3.algo_of` does)."""
    ser = {":type:": "<class 'stable_baselines3.ppo.policies.MlpPolicy'>",
           ":serialized:": base64.b64encode(pickle.dumps(_Payload(marker))).decode(),
           "__module__": "stable_baselines3.ppo.policies"}
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps({"policy_class": ser}))
    return path


def evil_pkl(path: Path, marker: Path) -> Path:
    path.write_bytes(pickle.dumps(_Payload(marker)))
    return path


@pytest.fixture
def pol(tmp_path, monkeypatch):
    """An empty policy directory (``$DRILL_ENV_POLICY_DIR``), a marker path, and the
    registry cleaned of what a test registers."""
    d = tmp_path / "policies"
    d.mkdir()
    monkeypatch.setenv(registry.POLICY_DIR_ENV, str(d))
    monkeypatch.setenv(registry.TRUST_DIR_ENV, str(d))  # outside the repository: named
    before = set(registry.REGISTRY)
    yield d, tmp_path / "MARKER"
    for n in set(registry.REGISTRY) - before:
        registry.REGISTRY.pop(n)
    registry.REFUSED.clear()


def _run(script: Path, *args, policy_dir: Path, timeout=300, trust=True):
    env = script_env()
    env[registry.POLICY_DIR_ENV] = str(policy_dir)
    if trust:
        env[registry.TRUST_DIR_ENV] = str(policy_dir)
    else:
        env.pop(registry.TRUST_DIR_ENV, None)
    env.setdefault("NUMBA_NUM_THREADS", "1")
    return subprocess.run([sys.executable, str(script), *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


def _discover(d: Path, **kw):
    lines: list[str] = []
    entries = registry.discover_policies(d, report=lines.append, **kw)
    return entries, lines


def _one_line_error(stderr: str) -> str:
    lines = [x for x in stderr.splitlines() if x.strip()]
    assert "Traceback" not in stderr, stderr
    assert lines and lines[-1].startswith(("benchmark.py: error:", "evaluate.py: error:")), stderr
    return lines[-1]


# -- a dropped zip -----------------------------------------------------------------------
def test_dropped_zip_is_refused_by_discovery_and_loading(pol):
    d, marker = pol
    evil_zip(d / "evil.zip", marker)
    evil_pkl(d / "evil.vecnormalize.pkl", marker)
    entries, lines = _discover(d)
    assert entries == [] and "evil" not in registry.REGISTRY
    assert len(lines) == 1 and "evil.zip" in lines[0] and "not listed" in lines[0]
    assert "evil" in registry.REFUSED
    with pytest.raises(registry.PolicyRefused, match="not listed"):
        registry.inspect_policy(d / "evil.zip")
    assert not marker.exists()


def test_dropped_zip_is_left_out_of_a_default_benchmark(pol, capsys):
    """``benchmark.py`` without ``--controllers``: the dropped policy is reported and
    not in the run list (parsed in process; nothing runs)."""
    d, marker = pol
    evil_zip(d / "evil.zip", marker)
    import importlib.util

    bench = importlib.import_module("agents.cli.benchmark")
    a = bench.parse_args(["--quick", "--no-progress"])
    assert "evil" not in a.controllers and "open_loop" in a.controllers
    err = capsys.readouterr().err
    assert "refused policy 'evil'" in err and "evil.zip" in err and "not listed" in err
    with pytest.raises(SystemExit) as exc:
        bench.parse_args(["--controllers", "evil"])
    assert exc.value.code == 2
    line = _one_line_error(capsys.readouterr().err)
    assert "'evil' refused" in line and "--allow-untrusted" in line
    assert not marker.exists()


def test_evaluate_refuses_a_dropped_zip(pol):
    d, marker = pol
    zp = evil_zip(d / "evil.zip", marker)
    evil_pkl(d / "evil.vecnormalize.pkl", marker)
    p = _run(EVALUATE, zp, "--scenario", "critical", "--episode-s", "0.5", policy_dir=d)
    assert p.returncode == 2, p.stderr
    line = _one_line_error(p.stderr)
    assert "evil.zip" in line and "not listed" in line and "--allow-untrusted" in line
    # an explicit --vecnormalize pickle is checked too (model listed, statistics not)
    registry.update_manifest(d, [zp])
    p = _run(EVALUATE, zp, "--vecnormalize", d / "evil.vecnormalize.pkl", "--scenario",
             "critical", "--episode-s", "0.5", policy_dir=d)
    assert p.returncode == 2 and "evil.vecnormalize.pkl" in _one_line_error(p.stderr)
    assert not marker.exists()


def test_a_model_outside_the_policy_directory_is_refused(pol, tmp_path):
    d, marker = pol
    other = tmp_path / "elsewhere"
    other.mkdir()
    zp = evil_zip(other / "evil.zip", marker)
    registry.update_manifest(other, [zp])  # a manifest beside it is not the trust root
    p = _run(EVALUATE, zp, "--no-vecnormalize", "--episode-s", "0.5", policy_dir=d)
    assert p.returncode == 2 and "outside the policy directory" in _one_line_error(p.stderr)
    assert not marker.exists()


# -- hashes ------------------------------------------------------------------------------
def test_hash_mismatch_is_refused(pol):
    d, marker = pol
    zp = evil_zip(d / "evil.zip", marker)
    (d / "evil.json").write_text(json.dumps({"kwargs": {"vecnormalize": False}}))
    registry.update_manifest(d, [zp, d / "evil.json"])
    text = (d / registry.MANIFEST_NAME).read_text()
    h = registry.sha256_file(zp)
    (d / registry.MANIFEST_NAME).write_text(text.replace(h, "0" * 64))
    entries, lines = _discover(d)
    assert entries == [] and len(lines) == 1
    assert "evil.zip" in lines[0] and "does not match" in lines[0]
    assert not marker.exists()


def test_a_file_swapped_after_discovery_is_not_unpickled(pol):
    """The verified hash is pinned in the entry and checked on the bytes that would be
    unpickled: replacing the zip after discovery is refused at load time."""
    d, marker = pol
    for suffix in (".zip", ".vecnormalize.pkl", ".json"):
        shutil.copy(registry.POLICY_DIR / f"ppo_residual_rock{suffix}",
                    d / f"swap_me{suffix}")
    registry.update_manifest(d, sorted(d.iterdir()))
    (e,), lines = _discover(d)
    assert e.name == "swap_me" and lines == []
    assert e.kwargs["sha256"] == registry.sha256_file(d / "swap_me.zip")
    evil_zip(d / "swap_me.zip", marker)
    env = registry.make_env(e, episode_s=0.5)
    env.reset(seed=0)
    with pytest.raises(registry.PolicyRefused, match="swap_me.zip"):
        registry.make(e, env)
    with pytest.raises(ValueError, match="cannot be overridden"):
        registry.make(e, env, path=str(d / "swap_me.zip"), sha256=None)
    assert not marker.exists()


# -- sidecars ----------------------------------------------------------------------------
@pytest.mark.parametrize("loader", ["os:system", "trust_probe_module:Loader",
                                    "agents.rl.sb3:DrillVecEnv", "agents.rl.sb3"])
def test_sidecar_loader_outside_the_whitelist_is_refused_without_importing(
        pol, tmp_path, monkeypatch, loader):
    d, marker = pol
    # a module that would leave a marker if anything imported it
    mods = tmp_path / "mods"
    mods.mkdir()
    (mods / "trust_probe_module.py").write_text(
        f"import pathlib\npathlib.Path({str(marker)!r}).write_text('imported')\n"
        "class Loader:\n    pass\n")
    monkeypatch.syspath_prepend(str(mods))
    zp = evil_zip(d / "evil.zip", marker)
    (d / "evil.json").write_text(json.dumps({"loader": loader,
                                             "kwargs": {"vecnormalize": False}}))
    registry.update_manifest(d, [zp, d / "evil.json"])  # listed: the whitelist refuses
    entries, lines = _discover(d)
    assert entries == [] and len(lines) == 1
    assert "evil.json" in lines[0] and "loader" in lines[0] and loader in lines[0]
    p = _run(EVALUATE, zp, "--allow-untrusted", zp, "--episode-s", "0.5", policy_dir=d)
    assert p.returncode == 2 and "not an allowed policy loader" in _one_line_error(p.stderr)
    assert "trust_probe_module" not in sys.modules
    assert not marker.exists()
    with pytest.raises(ValueError, match="loader"):
        registry.register_policy("evil", zp, loader=loader)


@pytest.mark.parametrize("kwargs, msg", [
    ({"vecnormalize": "/etc/passwd"}, "points outside"),
    ({"vecnormalize": "../outside.pkl"}, "points outside"),
    ({"vecnormalize": "sub/../../outside.pkl"}, "points outside"),
    ({"path": "../outside.zip"}, "not allowed"),
    ({"sha256": "0" * 64}, "not allowed"),
    ({"base": "ppo_residual_rock", "base_kw": {"path": "../outside.zip"}}, "classical"),
    ({"base": "no_such_controller"}, "classical"),
])
def test_sidecar_paths_and_kwargs_are_confined(pol, kwargs, msg):
    d, marker = pol
    evil_pkl(d.parent / "outside.pkl", marker)
    evil_zip(d.parent / "outside.zip", marker)
    zp = evil_zip(d / "evil.zip", marker)
    evil_pkl(d / "evil.vecnormalize.pkl", marker)
    registry.REGISTRY.setdefault("ppo_residual_rock", registry.Entry(
        "ppo_residual_rock", registry.POLICY_LOADER, kind="rl"))
    (d / "evil.json").write_text(json.dumps({"kwargs": kwargs}))
    registry.update_manifest(d, [zp, d / "evil.vecnormalize.pkl", d / "evil.json"])
    entries, lines = _discover(d)
    assert entries == [] and len(lines) == 1 and msg in lines[0], lines
    assert not marker.exists()


def test_vecnormalize_symlink_out_of_the_directory_is_refused(pol):
    d, marker = pol
    zp = evil_zip(d / "evil.zip", marker)
    (d / "evil.vecnormalize.pkl").symlink_to(evil_pkl(d.parent / "outside.pkl", marker))
    registry.update_manifest(d, [zp])
    entries, lines = _discover(d)
    assert entries == [] and "outside.pkl" in lines[0] and "outside the policy" in lines[0]
    assert not marker.exists()


def test_malformed_sidecar_affects_only_its_own_policy(pol):
    d, marker = pol
    for suffix in (".zip", ".vecnormalize.pkl", ".json"):
        shutil.copy(registry.POLICY_DIR / f"ppo_residual_rock{suffix}", d / f"good{suffix}")
    evil_zip(d / "broken.zip", marker)
    (d / "broken.json").write_text('{"obs": "full",')  # truncated JSON
    (d / "listed.json").write_text("[1, 2]")  # valid JSON, not an object
    evil_zip(d / "listed.zip", marker)
    registry.update_manifest(d, sorted(d.iterdir()))
    entries, lines = _discover(d)
    assert [e.name for e in entries] == ["good"]
    assert len(lines) == 2
    assert "broken.json" in lines[0] and "malformed sidecar JSON" in lines[0]
    assert "listed.json" in lines[1] and "JSON object" in lines[1]
    # the benchmark still runs (open loop only), reporting the refusal
    p = _run(BENCHMARK, "--controllers", "open_loop", "--quick", "--episode-s", "0.5",
             "--no-progress", "--out", d.parent / "out", policy_dir=d)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "broken.json: malformed sidecar JSON" in p.stderr
    assert "open_loop" in p.stdout
    assert not marker.exists()


def test_malformed_manifest_lines_are_reported_and_ignored(pol):
    d, marker = pol
    zp = evil_zip(d / "evil.zip", marker)
    (d / registry.MANIFEST_NAME).write_text(
        f"# comment\n\nnot a hash line\n{registry.sha256_file(zp)}  ../evil.zip\n")
    entries, lines = _discover(d)
    assert entries == []
    assert sum("MANIFEST: line" in x for x in lines) == 2
    assert any("evil.zip" in x and "not listed" in x for x in lines)
    assert not marker.exists()


# -- --allow-untrusted -------------------------------------------------------------------
def test_the_payload_runs_when_allowed_in_process(pol):
    """The control of every refusal test: loading the file unpickles the payload."""
    d, marker = pol
    zp = evil_zip(d / "evil.zip", marker)
    (d / "evil.json").write_text(json.dumps({"kwargs": {"vecnormalize": False}}))
    (e,), lines = _discover(d, allow_untrusted=[zp])
    assert len(lines) == 1 and "will unpickle" in lines[0] and str(zp) in lines[0]
    assert registry.sha256_file(zp) in lines[0]
    env = registry.make_env(e, episode_s=0.5)
    env.reset(seed=0)
    assert not marker.exists()  # nothing unpickled before the controller is built
    with pytest.raises(Exception):
        registry.make(e, env)  # not a real model: SB3 fails after unpickling
    assert marker.read_text() == "pwned"


def test_evaluate_allow_untrusted_prints_then_unpickles(pol):
    d, marker = pol
    zp = evil_zip(d / "evil.zip", marker)
    pkl = evil_pkl(d / "evil.vecnormalize.pkl", marker.with_name("MARKER_PKL"))
    p = _run(EVALUATE, "--allow-untrusted", zp, "--scenario", "critical", "--episode-s",
             "0.5", policy_dir=d)
    assert p.returncode == 1, p.stderr  # the payload ran, then the fake model failed
    out = p.stdout
    assert f"will unpickle {zp.resolve()} (sha256 {registry.sha256_file(zp)})" in out
    assert f"{pkl.resolve()} (sha256 {registry.sha256_file(pkl)})" in out
    assert marker.read_text() == "pwned"
    assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1
    # --allow-untrusted names the MODEL, not another file
    p = _run(EVALUATE, zp, "--allow-untrusted", pkl, policy_dir=d)
    assert p.returncode == 2 and "is not MODEL" in _one_line_error(p.stderr)


def test_benchmark_allow_untrusted_prints_then_unpickles(pol, tmp_path):
    d, marker = pol
    other = tmp_path / "run"
    other.mkdir()
    zp = evil_zip(other / "evil.zip", marker)
    (other / "evil.json").write_text(json.dumps({"kwargs": {"vecnormalize": False}}))
    p = _run(BENCHMARK, "--allow-untrusted", zp, "--controllers", "evil", "--quick",
             "--episode-s", "0.5", "--no-progress", "--out", tmp_path / "out", policy_dir=d)
    assert p.returncode == 1, p.stderr[-3000:]  # the fake model fails after unpickling
    i = p.stderr.index("will unpickle")
    assert f"{zp.resolve()} (sha256 {registry.sha256_file(zp)})" in p.stderr[i:]
    assert p.stderr.index("benchmark:") > i  # printed before anything runs
    assert marker.read_text() == "pwned"
    # a bad --allow-untrusted path: exit 2, one line
    p = _run(BENCHMARK, "--allow-untrusted", tmp_path / "missing.zip", policy_dir=d)
    assert p.returncode == 2 and "missing.zip" in _one_line_error(p.stderr)
    (other / "evil.json").write_text('{"loader": "os:system"}')
    p = _run(BENCHMARK, "--allow-untrusted", zp, "--controllers", "evil", policy_dir=d)
    assert p.returncode == 2 and "not an allowed policy loader" in _one_line_error(p.stderr)


# -- the shipped policies ----------------------------------------------------------------
@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_policies_pass_the_manifest(name):
    listed, problems = registry.read_manifest(registry.POLICY_DIR)
    assert problems == []
    pf = registry.inspect_policy(registry.POLICY_DIR / f"{name}.zip",
                                 directory=registry.POLICY_DIR)
    assert pf.trusted and pf.vecnormalize is not None and pf.sidecar is not None
    for f in (pf.zip, pf.vecnormalize, pf.sidecar):
        assert listed[f.name] == pf.hashes[f] == registry.sha256_file(f)
    kw = pf.register_kwargs()
    assert kw["loader"] in registry.POLICY_LOADERS
    assert kw["sha256"] == pf.hashes[pf.zip]


def test_shipped_policies_are_discovered_and_load(monkeypatch):
    monkeypatch.delenv(registry.POLICY_DIR_ENV, raising=False)
    for n in SHIPPED:
        registry.REGISTRY.pop(n, None)
    lines: list[str] = []
    entries = registry.discover_policies(report=lines.append)
    assert sorted(e.name for e in entries) == sorted(SHIPPED) and lines == []
    e = registry.get("ppo_residual_rock")
    env = registry.make_env(e, episode_s=0.5)
    env.reset(seed=0)
    ctrl = registry.make(e, env)  # the pinned hashes are checked on the loaded bytes
    assert ctrl.kind == "rl" and ctrl.name == "ppo_residual_rock"


def test_ship_policy_rehash_writes_the_manifest(tmp_path, capsys):
    """``ship_policy.py --rehash`` (the command that wrote the shipped entries) gives
    the same manifest lines as the committed ones."""
    import importlib.util

    ship = importlib.import_module('agents.cli.ship_policy')
    dest = tmp_path / "policies"
    dest.mkdir()
    for n in SHIPPED:
        for suffix in (".zip", ".vecnormalize.pkl", ".json"):
            shutil.copy(registry.POLICY_DIR / f"{n}{suffix}", dest / f"{n}{suffix}")
    argv = ["--dest", str(dest)] + [x for n in SHIPPED for x in ("--rehash", n)]
    assert ship.main(argv) == 0
    assert registry.read_manifest(dest)[0] == registry.read_manifest(registry.POLICY_DIR)[0]
    with pytest.raises(SystemExit) as exc:
        ship.main(["--dest", str(dest), "--rehash", "nope"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no policy" in err[0]


# -- trust by location: a planted folder with its own MANIFEST ---------------------------
def _planted(pol):
    """A policy folder outside the repository holding a payload policy *and* a MANIFEST
    that lists it with the right hashes (what an attacker who can write there makes)."""
    d, marker = pol
    evil_zip(d / "evil.zip", marker)
    evil_pkl(d / "evil.vecnormalize.pkl", marker)
    registry.update_manifest(d, [d / "evil.zip", d / "evil.vecnormalize.pkl"])
    assert set(registry.read_manifest(d)[0]) == {"evil.zip", "evil.vecnormalize.pkl"}
    return d, marker


def test_a_planted_folder_with_its_manifest_is_refused_in_process(pol, monkeypatch):
    d, marker = _planted(pol)
    monkeypatch.delenv(registry.TRUST_DIR_ENV)
    assert not d.resolve().is_relative_to(registry.REPOSITORY)
    entries, lines = _discover(d)
    assert entries == [] and "evil" not in registry.REGISTRY
    assert len(lines) == 1 and "outside the repository" in lines[0], lines
    assert "outside the repository" in registry.REFUSED["evil"]
    with pytest.raises(registry.PolicyRefused, match="outside the repository"):
        registry.inspect_policy(d / "evil.zip")
    assert not marker.exists()
    # named explicitly (the env var, or trust_policy_dir): the folder's MANIFEST counts
    monkeypatch.setenv(registry.TRUST_DIR_ENV, str(d))
    assert registry.manifest_untrusted(d) is None
    assert registry.inspect_policy(d / "evil.zip").trusted
    monkeypatch.delenv(registry.TRUST_DIR_ENV)
    assert registry.manifest_untrusted(d) is not None
    try:
        registry.trust_policy_dir(d)
        assert registry.manifest_untrusted(d) is None
    finally:
        registry.TRUSTED_DIRS.discard(d.resolve())
    assert registry.manifest_untrusted(registry.POLICY_DIR) is None  # the shipped ones
    assert not marker.exists()  # inspecting never unpickles


def test_evaluate_refuses_a_planted_folder_with_its_manifest(pol):
    d, marker = _planted(pol)
    p = _run(EVALUATE, d / "evil.zip", "--scenario", "critical", "--episode-s", "0.5",
             policy_dir=d, trust=False)
    assert p.returncode == 2, p.stderr
    line = _one_line_error(p.stderr)
    assert "outside the repository" in line and "--trust-policy-dir" in line
    assert f"--allow-untrusted {d / 'evil.zip'}" in line
    assert p.stdout == "" and not marker.exists()
    # the control: vouched for with --trust-policy-dir, the planted payload is loaded
    p = _run(EVALUATE, d / "evil.zip", "--trust-policy-dir", d, "--scenario", "critical",
             "--episode-s", "0.5", policy_dir=d, trust=False)
    assert marker.exists(), (p.stdout, p.stderr)


def test_benchmark_refuses_a_planted_folder_with_its_manifest(pol, tmp_path):
    d, marker = _planted(pol)
    p = _run(BENCHMARK, "--controllers", "evil", "--quick", "--no-progress", "--out",
             tmp_path / "out", policy_dir=d, trust=False)
    assert p.returncode == 2, p.stderr
    line = _one_line_error(p.stderr)
    assert "'evil' refused" in line and "outside the repository" in line
    assert not marker.exists()
