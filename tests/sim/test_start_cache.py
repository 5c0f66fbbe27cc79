"""The steady-start disk cache (drill_env/sim/cache.py): damaged or stale entries are
detected, logged, deleted and recomputed to the same state; the folder is bounded
(least recently used evicted); the command line."""

from __future__ import annotations

import io
import logging
import os
import shutil
import subprocess
import sys
import threading
from collections import OrderedDict
from pathlib import Path

import numpy as np
import pytest

from drill_env.sim import cache, simulator
from drill_env.sim import dynamics as dyn
from drill_env.sim.simulator import Scenario, steady_start

ROOT = Path(__file__).resolve().parents[2]
SETTLE = 0.4  #: a short start keeps the recomputations cheap (the checks do not care)
SC = Scenario.paper(wd_rpm=117.0)  # a scenario no other test caches


@pytest.fixture
def cdir(tmp_path, monkeypatch):
    """An empty cache folder of this test and an empty in-memory memo."""
    d = tmp_path / "cache"
    monkeypatch.setenv(cache.ENV_DIR, str(d))
    monkeypatch.delenv(cache.ENV_MAX_MB, raising=False)
    monkeypatch.setattr(simulator, "_MEMO", OrderedDict())
    return d


@pytest.fixture(scope="module")
def fresh():
    """The steady start computed without any cache."""
    memo = simulator._MEMO.copy()
    simulator._MEMO.clear()
    try:
        return steady_start(SC, settle=SETTLE, use_disk=False)
    finally:
        simulator._MEMO.clear()
        simulator._MEMO.update(memo)


def _same(a, b) -> None:
    assert a.t == b.t
    for f in ("y", "profile", "meta", "drive"):
        x, y = getattr(a, f), getattr(b, f)
        assert x.dtype == y.dtype and x.shape == y.shape
        assert x.tobytes() == y.tobytes(), f  # bit for bit


def _entry(cdir: Path) -> Path:
    files = sorted(cdir.glob("steady-*.npz"))
    assert len(files) == 1, files
    return files[0]


def _members(path: Path) -> dict:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _rewrite(path: Path, **changes) -> None:
    """Write the entry again (a valid npz) with some members changed."""
    m = {**_members(path), **changes}
    with open(path, "wb") as f:
        np.savez(f, **m)


def _resum(m: dict) -> np.str_:
    return np.str_(cache.checksum(m))


# each kind of damage: the file is changed in place, the entry name kept
def _truncate(p):
    d = p.read_bytes()
    p.write_bytes(d[: len(d) // 2])  # a crashed, non-atomic writer


def _flip(p):
    d = bytearray(p.read_bytes())
    d[len(d) // 3] ^= 0x10  # one bit, inside an array's data
    p.write_bytes(bytes(d))


def _zero(p):
    p.write_bytes(b"")


def _zeroed(p):
    p.write_bytes(bytes(p.stat().st_size))  # the size kept, every byte zero


def _shapes(p):
    m = _members(p)
    m["profile"] = m["profile"][:-1]
    _rewrite(p, profile=m["profile"], checksum=_resum(m))  # a consistent, wrong entry


def _nan(p):
    m = _members(p)
    m["y"] = m["y"].copy()
    m["y"][dyn.W] = np.nan
    _rewrite(p, y=m["y"], checksum=_resum(m))


def _scaled(p):
    m = _members(p)
    _rewrite(p, y=m["y"] * 1.01)  # the stored checksum is the old state's


def _other_code(p):
    _rewrite(p, code=np.str_("0" * 64))  # an entry made by other code


def _legacy(p):
    m = _members(p)
    _rewrite_raw(p, {k: m[k] for k in cache.ARRAYS})  # the old layout: arrays only


def _rewrite_raw(p, m):
    with open(p, "wb") as f:
        np.savez(f, **m)


def _pickle(p):
    m = _members(p)
    m["y"] = np.array([object()] * 3, dtype=object)
    with open(p, "wb") as f:
        np.savez(f, **m)  # a pickled member: never loaded


DAMAGE = {"truncated": _truncate, "bit_flipped": _flip, "zero_length": _zero,
          "zeroed": _zeroed,
          "wrong_shapes": _shapes, "nan": _nan, "scaled_wrong_checksum": _scaled,
          "other_code_hash": _other_code, "legacy_layout": _legacy, "pickled": _pickle}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_damaged_entry_is_recomputed_to_the_same_state(cdir, fresh, caplog, damage):
    clean = steady_start(SC, settle=SETTLE)
    _same(clean, fresh)
    path = _entry(cdir)
    DAMAGE[damage](path)
    simulator._MEMO.clear()
    with caplog.at_level(logging.WARNING, logger="drill_env.sim.cache"):
        again = steady_start(SC, settle=SETTLE)
    _same(again, fresh)
    lines = [r.getMessage() for r in caplog.records if r.name == "drill_env.sim.cache"]
    assert len(lines) == 1 and path.name in lines[0] and "recomputing" in lines[0], lines
    assert "\n" not in lines[0]
    # no line suggests an unsafe load (numpy's "load it unsafely using allow_pickle")
    assert "unsafe" not in lines[0] and "allow_pickle" not in lines[0], lines[0]
    if damage in ("zeroed", "pickled"):
        assert ("all zero bytes" if damage == "zeroed" else "never loaded") in lines[0]
    # the damaged file was replaced by a good entry, served without a word
    caplog.clear()
    simulator._MEMO.clear()
    with caplog.at_level(logging.WARNING, logger="drill_env.sim.cache"):
        third = steady_start(SC, settle=SETTLE)
    _same(third, fresh)
    assert not caplog.records
    assert _members(_entry(cdir))["code"] == cache.code_hash()


def test_a_clean_entry_is_served_from_disk(cdir, fresh, monkeypatch):
    steady_start(SC, settle=SETTLE)
    simulator._MEMO.clear()

    def no_sim(*a, **k):
        raise AssertionError("recomputed a valid entry")

    monkeypatch.setattr(simulator.Simulator, "run", no_sim)
    _same(steady_start(SC, settle=SETTLE), fresh)
    m = _members(_entry(cdir))
    assert set(m) == set(cache.ARRAYS) | {"schema", "key", "code", "checksum"}
    assert m["checksum"] == cache.checksum(m) and int(m["schema"]) == cache.SCHEMA


def test_env_reset_recovers_from_a_damaged_entry(cdir):
    """The scenario's entry (the env's 60 s start) damaged: the same observations."""
    import gymnasium as gym

    import drill_env  # noqa: F401

    def run():
        env = gym.make("DrillString-v0").unwrapped
        obs, _ = env.reset(seed=0)
        out = [obs]
        for _ in range(3):
            out.append(env.step(np.zeros(4, np.float32))[0])
        return np.stack(out)

    clean = run()
    _flip(_entry(cdir))
    simulator._MEMO.clear()
    damaged = run()
    assert damaged.tobytes() == clean.tobytes() and np.all(np.isfinite(damaged))
    _nan(_entry(cdir))
    simulator._MEMO.clear()
    assert run().tobytes() == clean.tobytes()


def test_code_hash_covers_every_module_the_simulator_imports(tmp_path, monkeypatch):
    names = {p.relative_to(cache._PKG).as_posix() for p in cache.code_files()}
    assert {"sim/simulator.py", "sim/dynamics.py", "sim/bitrock.py", "sim/params.py",
            "sim/bottomhole.py", "sim/metrics.py", "sim/cache.py",
            "_support/fixedmath.py", "sim/__init__.py"} <= names
    assert "envs/drill_string.py" not in names and "analysis/plots.py" not in names
    pkg = tmp_path / "pkg"
    shutil.copytree(ROOT / "drill_env", pkg, ignore=shutil.ignore_patterns("__pycache__"))
    base = cache.code_hash(pkg)
    assert base == cache.code_hash(pkg)
    plots = pkg / "analysis" / "plots.py"
    plots.write_text(plots.read_text() + "\n# not physics\n")
    assert cache.code_hash(pkg) == base  # a module the simulation does not import
    for name in ("sim/metrics.py", "sim/simulator.py", "sim/cache.py", "sim/bitrock.py",
                 "_support/fixedmath.py"):
        f = pkg / name
        old = f.read_text()
        f.write_text(old + "\n# changed\n")
        assert cache.code_hash(pkg) != base, name
        f.write_text(old)
    assert cache.code_hash(pkg) == base
    monkeypatch.setenv("DRILL_SOME_KNOB", "1")  # the package's environment knobs
    assert cache.code_hash(pkg) != base
    monkeypatch.setenv(cache.ENV_MAX_MB, "3")  # but not the cache's own
    monkeypatch.delenv("DRILL_SOME_KNOB")
    assert cache.code_hash(pkg) == base


def test_entry_of_other_code_is_never_served(cdir, fresh, caplog):
    """The name carries the code tag; an entry whose stored hash differs is refused
    even under the current name (e.g. copied from an older checkout)."""
    steady_start(SC, settle=SETTLE)
    path = _entry(cdir)
    assert path.name.startswith(f"steady-{cache.code_tag()}-")
    m = _members(path)
    m["y"] = m["y"] * 0.5
    _rewrite(path, y=m["y"], checksum=_resum(m), code=np.str_("f" * 64))
    simulator._MEMO.clear()
    with caplog.at_level(logging.WARNING, logger="drill_env.sim.cache"):
        _same(steady_start(SC, settle=SETTLE), fresh)
    assert "other code" in caplog.text


# -- the bound -----------------------------------------------------------------------------
def _arrays(v: float) -> dict:
    return {"t": 0.0, "y": np.full(dyn.NX, v), "profile": np.full(64, v),
            "meta": np.array([-1.0, v]), "drive": np.zeros(dyn.NU)}


SHAPES = {"t": (), "y": (dyn.NX,), "profile": (64,), "meta": (2,), "drive": (dyn.NU,)}


def test_lru_bound_evicts_the_least_recently_used(cdir, monkeypatch):
    a = cache.store("steady-a", _arrays(1.0))
    size = a.stat().st_size
    monkeypatch.setenv(cache.ENV_MAX_MB, str(2.5 * size / 1e6))  # room for two entries
    b = cache.store("steady-b", _arrays(2.0))
    os.utime(a, (1000.0, 1000.0))
    os.utime(b, (2000.0, 2000.0))
    assert cache.load("steady-a", SHAPES)["y"][0] == 1.0  # a hit: a is now the newest
    c = cache.store("steady-c", _arrays(3.0))
    assert a.exists() and c.exists() and not b.exists()
    assert cache.load("steady-b", SHAPES) is None
    # a stale temporary file of a crashed writer goes too, a fresh one stays
    old_tmp = cdir / ".steady-x.npz.123.abcd.tmp"
    new_tmp = cdir / ".steady-y.npz.124.abcd.tmp"
    old_tmp.write_bytes(b"half")
    new_tmp.write_bytes(b"half")
    os.utime(old_tmp, (1.0, 1.0))
    cache.store("steady-d", _arrays(4.0))
    assert not old_tmp.exists() and new_tmp.exists()
    assert sum(s for _, s, _ in cache.entries()) <= cache.max_bytes()
    assert len(cache.entries()) == 2


def test_bound_default_and_bad_values(monkeypatch, caplog):
    monkeypatch.delenv(cache.ENV_MAX_MB, raising=False)
    assert cache.max_bytes() == int(cache.DEFAULT_MAX_MB * 1e6) == 200_000_000
    monkeypatch.setenv(cache.ENV_MAX_MB, "0.5")
    assert cache.max_bytes() == 500_000
    for bad in ("lots", "-1", "nan"):
        monkeypatch.setenv(cache.ENV_MAX_MB, bad)
        with caplog.at_level(logging.WARNING, logger="drill_env.sim.cache"):
            assert cache.max_bytes() == 200_000_000
    assert "not a number" in caplog.text


def test_zero_bound_keeps_only_the_new_entry(cdir, monkeypatch):
    monkeypatch.setenv(cache.ENV_MAX_MB, "0")
    cache.store("steady-a", _arrays(1.0))
    cache.store("steady-b", _arrays(2.0))
    assert [p.name for _, _, p in cache.entries()] == ["steady-b.npz"]


def test_concurrent_writers_and_readers_see_whole_entries(cdir, caplog):
    """Threads storing and loading one entry: every load is a miss or a whole, valid
    entry (atomic replace), nothing is ever discarded."""
    errors = []

    def writer():
        for _ in range(20):
            cache.store("steady-shared", _arrays(5.0))

    def reader():
        for _ in range(60):
            z = cache.load("steady-shared", SHAPES)
            if z is not None and z["y"][0] != 5.0:
                errors.append(z)

    with caplog.at_level(logging.WARNING, logger="drill_env.sim.cache"):
        threads = [threading.Thread(target=f) for f in (writer, writer, reader, reader)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    assert not errors and not caplog.records
    assert [p.name for _, _, p in cache.entries()] == ["steady-shared.npz"]
    assert not list(cdir.glob(".*.tmp"))


def test_unwritable_folder_keeps_the_state_in_memory(tmp_path, monkeypatch, fresh):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv(cache.ENV_DIR, str(blocker / "cache"))
    monkeypatch.setattr(simulator, "_MEMO", OrderedDict())
    _same(steady_start(SC, settle=SETTLE), fresh)


# -- the command line ----------------------------------------------------------------------
def test_cli_info_clear_and_bad_usage(cdir, capsys):
    cache.store("steady-a", _arrays(1.0))
    cache.store("steady-b", _arrays(2.0))
    assert cache.main(["info"]) == 0
    out = capsys.readouterr().out
    assert str(cdir) in out and "entries: 2" in out and "bound: 200 MB" in out
    assert cache.main(["clear"]) == 0
    assert "removed 2 entries" in capsys.readouterr().out
    assert cache.entries() == []
    for argv in ([], ["purge"], ["info", "extra"]):
        assert cache.main(argv) == 2
        cap = capsys.readouterr()
        assert cap.out == "" and len(cap.err.strip().splitlines()) == 1
        assert cap.err.startswith("usage: python -m drill_env.sim.cache info|clear")


def test_cli_as_module(cdir):
    cache.store("steady-a", _arrays(1.0))
    env = dict(os.environ, **{cache.ENV_DIR: str(cdir), cache.ENV_MAX_MB: "1"})
    out = subprocess.run([sys.executable, "-m", "drill_env.sim.cache", "info"], cwd=ROOT,
                         env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "entries: 1" in out.stdout and "bound: 1 MB" in out.stdout
    assert out.stderr == "", out.stderr  # no runpy warning, no noise
    bad = subprocess.run([sys.executable, "-m", "drill_env.sim.cache", "purge"], cwd=ROOT,
                         env=env, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_load_of_garbage_in_memory_is_a_miss(cdir):
    """Not an npz at all (any bytes): a miss and the file removed."""
    cdir.mkdir()
    p = cdir / "steady-g.npz"
    p.write_bytes(io.BytesIO(b"PK\x03\x04" + os.urandom(300)).getvalue())
    assert cache.load("steady-g", SHAPES) is None and not p.exists()
