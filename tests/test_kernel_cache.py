"""numba's kernel cache is keyed by the package's code (:mod:`drill_env._support.kernel_cache`)."""

import os
import subprocess
import sys
import time
from pathlib import Path

import numba

from drill_env._support import kernel_cache as kc

ROOT = Path(__file__).resolve().parent.parent


def _tree(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "a.py").write_text("X = 1\n")
    (pkg / "sub" / "b.py").write_text("Y = 2\n")
    return pkg


def test_the_hash_changes_with_any_source_file_and_only_with_sources(tmp_path):
    pkg = _tree(tmp_path)
    h0 = kc.source_hash(pkg)
    assert kc.source_hash(pkg) == h0
    (pkg / "notes.txt").write_text("not code")
    (pkg / "__pycache__").mkdir()
    (pkg / "__pycache__" / "c.py").write_text("ignored")
    assert kc.source_hash(pkg) == h0
    (pkg / "sub" / "b.py").write_text("Y = 3\n")  # a constant another module reads
    h1 = kc.source_hash(pkg)
    assert h1 != h0
    (pkg / "sub" / "b.py").rename(pkg / "b.py")  # same content, another path
    assert kc.source_hash(pkg) not in (h0, h1)


def test_numba_caches_under_the_current_code_version():
    """The package has pointed numba's cache at ``<base>/src-<hash of its sources>``."""
    d = Path(numba.config.CACHE_DIR)
    assert d.name == kc.PREFIX + kc.source_hash()
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:
        assert d.parent == Path(user)


def test_only_old_versions_under_the_own_base_are_pruned(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(kc, "PACKAGE", tmp_path / "pkg")
    (tmp_path / "pkg").mkdir()
    base = tmp_path / "pkg" / "__pycache__" / "numba"
    old, recent = base / "src-old", base / "src-recent"
    for d in (old, recent):
        d.mkdir(parents=True)
    stamp = time.time() - 2 * kc.PRUNE_AFTER_S
    os.utime(old, (stamp, stamp))
    saved = numba.config.CACHE_DIR
    try:
        target = kc.configure()
        assert target.parent == base and numba.config.CACHE_DIR == str(target)
        assert not old.exists() and recent.exists()
        # a user's NUMBA_CACHE_DIR is used, and nothing in it is deleted
        user = tmp_path / "user"
        (user / "src-old").mkdir(parents=True)
        os.utime(user / "src-old", (stamp, stamp))
        monkeypatch.setenv("NUMBA_CACHE_DIR", str(user))
        assert kc.configure().parent == user
        assert (user / "src-old").exists()
    finally:
        numba.config.CACHE_DIR = saved


def test_a_changed_constant_is_compiled_afresh(tmp_path):
    """The failure this guards against: a kernel reads a constant of another module; the
    constant changes, the kernel's file does not.  In a copy of the package with a
    shared cache base, a cached kernel that returns ``params.NP`` follows an edit of
    ``params.py`` alone (numba by itself would load the stale kernel: its file and
    stamp are unchanged)."""
    import shutil

    src = tmp_path / "src"
    shutil.copytree(ROOT / "drill_env", src / "drill_env",
                    ignore=shutil.ignore_patterns("__pycache__"))
    probe = ("import numba\n"
             "from drill_env.sim.params import NP\n"
             "@numba.njit(cache=True)\n"
             "def n_slots():\n"
             "    return NP\n"
             "print(n_slots())\n")
    (src / "drill_env" / "probe_mod.py").write_text(probe)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=str(src))
    def run():
        r = subprocess.run([sys.executable, "-c", "import drill_env.probe_mod"], env=env,
                           capture_output=True, text=True, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        return r.stdout
    n0 = int(run())
    params = src / "drill_env" / "sim" / "params.py"
    text = params.read_text()
    assert "NP = 45" in text
    params.write_text(text.replace(" P_IMDW, P_TIDW, P_IMRT, P_TIRT) = range(45)\nNP = 45",
                                   " P_IMDW, P_TIDW, P_IMRT, P_TIRT, P_SPARE) = range(46)\nNP = 46"))
    assert int(run()) == n0 + 1
    assert len(list((tmp_path / "cache").glob("src-*"))) == 2
