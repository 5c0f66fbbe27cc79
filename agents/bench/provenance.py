"""Where and how the benchmark's numbers were made: the input files and their hashes,
the protocol settings, the git commit, the package versions and the machine.
"""

from __future__ import annotations

import json
import math
import os
import shlex
from pathlib import Path

import numpy as np

from agents.bench.protocol import START_SEED
from agents.bench.stats import BOOTSTRAP_SEED, CONFIDENCE, N_RESAMPLES
from agents.controllers import registry

ROOT = Path(__file__).resolve().parents[2]

PACKAGES = ("numpy", "scipy", "numba", "gymnasium", "stable-baselines3", "torch", "control")


def _git(*args) -> str | None:
    import subprocess

    try:
        p = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                           timeout=30, env=dict(os.environ, GIT_OPTIONAL_LOCKS="0"))
    except (OSError, subprocess.SubprocessError):
        return None
    return p.stdout if p.returncode == 0 else None


def commit_state() -> tuple[str | None, bool | None]:
    """``(commit, dirty)`` of the checkout: the full ``HEAD`` hash and whether a tracked
    file differs from it (untracked files do not count); ``None`` for what git cannot
    tell (no git, not a checkout)."""
    commit = (_git("rev-parse", "HEAD") or "").strip() or None
    status = _git("status", "--porcelain", "--untracked-files=no")
    return commit, None if status is None else bool(status.strip())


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
    :func:`agents.bench.runs.repo_files`) by the workers -- the physics, the env, the
    controllers, the policy loaders and the protocol --, this script, and the files of
    every RL policy among ``controllers`` (its ``.zip``, statistics and sidecar, whose
    SHA-256 the MANIFEST pins; ``None``: the whole MANIFEST), so that shipping another
    policy does not make a block that did not run it stale."""
    import agents.controllers.runner  # noqa: F401
    import drill_env.envs.drill_string  # noqa: F401
    import drill_env.sim.simulator  # noqa: F401
    from agents.bench.runs import repo_files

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


def protocol(a) -> dict:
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


def provenance(a, wall_s: float | None = None, files=()) -> dict:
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
    commit, dirty = commit_state()
    hashes = file_hashes(input_files(files, a.controllers))
    proto = protocol(a)
    return {"command": command_line(a), "starts": a.starts, "start_extra_s": a.start_extra_s,
            "start_gap_mm": a.start_gap_mm,
            "episode_s": a.episode_s, "workers": a.workers, "git_commit": commit,
            "git_dirty": dirty,
            "physics_hash": drill_env.sim.simulator.physics_hash(),
            "cache_code_hash": drill_env.sim.cache.code_tag(), "packages": pk, "cpu": cpu_info(),
            "python": platform.python_version(), "platform": platform.platform(),
            "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime(
                "%Y-%m-%dT%H:%M:%SZ"),
            "wall_s": wall_s, "protocol": proto, "input_files": hashes,
            "inputs_sha256": inputs_sha256(hashes, proto)}


def provenance_line(p: dict, details: str = "provenance.json") -> str:
    """One line of :func:`provenance` for a page's block (``details``: the file with the
    rest)."""
    cpu = p["cpu"]
    simd = ", ".join(f"{'' if cpu[f] else 'no '}{f}" for f in ("avx2", "fma", "avx512f"))
    pk = ", ".join(f"{k} {v}" for k, v in p["packages"].items() if v is not None)
    commit = (p["git_commit"] or "unknown")[:10]
    dirty = {True: " (dirty tree)", False: "", None: ""}[p["git_dirty"]]
    return (f"Provenance: commit {commit}{dirty}, physics hash {p['physics_hash']} (cache "
            f"code {p['cache_code_hash']}), K = {p['starts']}; {pk}; CPU {cpu['model']} "
            f"({simd}; {cpu['count']} cores), Python {p['python']}; {p['date_utc'][:10]}; "
            f"details in {details}.")



def tree_line() -> str:
    """``"commit 1a2b3c4d5e (dirty tree), CPU <model> (2 cores), 2026-12-25"``: where a
    machine-dependent figure (CPU time) was measured, for a generated block that cannot
    be re-run number for number."""
    import datetime

    commit, dirty = commit_state()
    cpu = cpu_info()
    day = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d")
    return (f"commit {(commit or 'unknown')[:10]}{' (dirty tree)' if dirty else ''}, "
            f"CPU {cpu['model']} ({cpu['count']} cores), {day}")


def command_line(a) -> str:
    return "python scripts/benchmark.py" + ("" if not a.argv else " " + shlex.join(a.argv))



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
