"""numba's kernel cache is keyed by the package's code (:mod:`drill_env._support.kernel_cache`)."""

import os
import subprocess
import sys
import time
from pathlib import Path

import numba
import pytest

from drill_env._support import kernel_cache as kc

from subproc_util import script_env  # tests/subproc_util.py

ROOT = Path(__file__).resolve().parents[2]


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


# -- trust by location: numba's cache files are pickles ----------------------------------
ENV_PY = ("import drill_env; from drill_env._support import fixedmath, kernel_cache; "
          "fixedmath.exp(0.5); print('REFUSED', kernel_cache.REFUSED)")


class _Payload:
    """Unpickling this creates ``marker`` (what a planted cache file could do)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _kernel_run(cache: Path):
    env = script_env(NUMBA_CACHE_DIR=cache)
    p = subprocess.run([sys.executable, "-c", ENV_PY], env=env, capture_output=True,
                       text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    return p


def _plant(cache: Path, marker: Path) -> list[Path]:
    import pickle

    nbi = sorted(cache.rglob("*.nbi"))
    assert nbi, "the first run cached nothing"
    for f in nbi:
        f.write_bytes(pickle.dumps(_Payload(marker)))
    return nbi


def _other_uid():
    return 4242 if os.getuid() == 0 else None


@pytest.mark.parametrize("how", ["folder group-writable", "folder world-writable",
                                 "file owned by another user", "file group-writable",
                                 "a symbolic link inside"])
def test_a_planted_cache_pickle_never_runs(tmp_path, how):
    """A real payload planted in every index file of numba's cache runs when the cache is
    the user's own (the control: the payload works and is reached), and never runs when
    the folder or a file in it could have been written by someone else: the package then
    compiles into a private folder (and says so on stderr)."""
    if how == "file owned by another user" and _other_uid() is None:
        pytest.skip("changing a file's owner needs root")
    cache = tmp_path / "cache"
    cache.mkdir(mode=0o700)
    marker = tmp_path / "payload-ran"
    _kernel_run(cache)  # compiles and caches the kernel
    _plant(cache, marker)
    p = _kernel_run(cache)  # the control: a protected cache is trusted
    assert marker.exists() and "REFUSED None" in p.stdout, p.stdout
    marker.unlink()
    nbi = _plant(cache, marker)
    target = nbi[0].parent.parent
    if how == "folder group-writable":
        os.chmod(target, 0o770)
    elif how == "folder world-writable":
        os.chmod(cache, 0o707)
    elif how == "file owned by another user":
        os.chown(nbi[0], _other_uid(), -1)
    elif how == "file group-writable":
        os.chmod(nbi[-1], 0o660)
    else:
        (nbi[0].parent / "elsewhere").symlink_to(tmp_path)
    p = _kernel_run(cache)
    assert not marker.exists(), p.stderr
    assert "REFUSED None" not in p.stdout
    assert "kernel cache is not used" in p.stderr and "private folder" in p.stderr, p.stderr


def test_the_protection_rules(tmp_path, monkeypatch):
    d = tmp_path / "c"
    assert kc.unprotected(d) is None  # missing: its (protected) ancestors count
    d.mkdir(mode=0o755)
    (d / "f").write_text("")
    os.chmod(d / "f", 0o644)
    assert kc.unprotected(d) is None
    os.chmod(d / "f", 0o646)
    assert kc.unprotected(d) == f"{d / 'f'} is writable by others"
    os.chmod(d / "f", 0o644)
    os.chmod(tmp_path, 0o777)  # an ancestor anyone may change
    assert kc.unprotected(d) == f"{tmp_path} is writable by group and others"
    os.chmod(tmp_path, 0o1777)  # sticky, as /tmp: others cannot replace d
    assert kc.unprotected(d) is None
    os.chmod(tmp_path, 0o700)


def test_configure_falls_back_to_a_private_folder(tmp_path, monkeypatch, caplog):
    loose = tmp_path / "loose"
    loose.mkdir()
    os.chmod(loose, 0o777)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(loose))
    saved = numba.config.CACHE_DIR
    try:
        with caplog.at_level("WARNING", logger=kc.__name__):
            target = kc.configure()
        assert not target.is_relative_to(loose) and kc.REFUSED.startswith(str(loose))
        assert (target.stat().st_mode & 0o777) == 0o700 and target.stat().st_uid == os.getuid()
        assert numba.config.CACHE_DIR == str(target)
        assert "kernel cache is not used" in caplog.text
        os.chmod(loose, 0o755)
        assert kc.configure().parent == loose and kc.REFUSED is None
    finally:
        numba.config.CACHE_DIR = saved
