"""Where numba caches the compiled kernels: a directory per version of the package's code.

numba's on-disk cache (``@njit(cache=True)``) checks only the timestamp and size of the
file that *defines* a function.  A kernel that reads a constant of another module
(``drill_env.sim.params.P_*``, ``NP``, ``dynamics.NX``) freezes it at compile time, so a
change to that other module alone (a ``git pull``, an edit) would leave a stale kernel
in use: wrong slots of the parameter vector, silently wrong numbers or a crash.  So
:func:`configure` (run by ``drill_env/__init__.py`` before any kernel is decorated)
points numba's cache at a subdirectory named by a hash of every ``.py`` source of the
package; a change anywhere in the package's code compiles afresh.

The base directory is ``$NUMBA_CACHE_DIR`` if set, else ``drill_env/__pycache__/numba``
if the package directory is writable (an editable install), else
``~/.cache/drill_env/numba``.  Under the package's own ``__pycache__`` the directories of
other versions of this checkout untouched for :data:`PRUNE_AFTER_S` are removed (a
process still running older code keeps its directory meanwhile); elsewhere nothing is
deleted.

numba's cache files are pickles, loaded without any check: whoever can write one runs
code in the next process that imports the package.  So the cache is used only where
just the current user (or root) can write: :func:`unprotected` checks, before numba
sees the folder, that every directory from the cache's folder up to ``/`` is owned by
the current user or root and not writable by group or others (an ancestor with the
sticky bit, as ``/tmp``, may be), and that every file and folder inside it is owned by
the user or root, not writable by group or others, and not a symbolic link.  A folder
that fails is not used: the next candidate above is tried, and if none passes, numba
compiles into a fresh private temporary folder (mode 700, removed at exit) -- the cost
of a cold start (see :func:`configure`) instead of running a planted file.  A user
whose umask makes new folders group-writable (``002``) gets that fallback too; set
``NUMBA_CACHE_DIR`` to a folder only you write.
"""

from __future__ import annotations

import atexit
import hashlib
import logging
import os
import shutil
import stat
import tempfile
import time
from pathlib import Path

log = logging.getLogger(__name__)

PACKAGE = Path(__file__).resolve().parents[1]  #: the drill_env package folder
PREFIX = "src-"
PRUNE_AFTER_S = 86400.0  #: age [s] after which another version's directory is removed


def source_hash(root: Path = PACKAGE) -> str:
    """SHA-256 (first 16 hex digits) over the relative paths and contents of every
    ``.py`` file under ``root``, in sorted order."""
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        if "__pycache__" in f.parts:
            continue
        h.update(f.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def _writable(d: Path) -> bool:
    try:
        d.mkdir(parents=True, exist_ok=True)
        probe = d / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
        return True
    except OSError:
        return False


_WRITE_GO = stat.S_IWGRP | stat.S_IWOTH


def _owner_ok(st: os.stat_result) -> bool:
    return st.st_uid in (os.getuid(), 0)


def _who(mode: int) -> str:
    return " and ".join(w for w, bit in (("group", stat.S_IWGRP), ("others", stat.S_IWOTH))
                        if mode & bit)


def unprotected(folder: Path) -> str | None:
    """Why numba's cache in ``folder`` could hold files written by someone other than the
    current user (or root), or None if it cannot: the rules of the module docstring.
    ``folder`` need not exist (its nearest existing ancestor is checked)."""
    folder = Path(os.path.abspath(folder))
    p = folder
    while True:  # the folder and its ancestors
        try:
            st = os.lstat(p)
        except FileNotFoundError:
            p = p.parent
            continue
        except OSError as exc:
            return f"{p} cannot be checked ({exc.strerror or exc})"
        if stat.S_ISLNK(st.st_mode):
            p = Path(os.path.realpath(p))  # a link: the chain of its target counts
            continue
        if not _owner_ok(st):
            return f"{p} is owned by uid {st.st_uid}"
        inside = p == folder or p.is_relative_to(folder)
        if st.st_mode & _WRITE_GO and (inside or not st.st_mode & stat.S_ISVTX):
            return f"{p} is writable by {_who(st.st_mode)}"
        if p.parent == p:
            break
        p = p.parent
    if not folder.is_dir():
        return None
    for dirpath, dirnames, filenames in os.walk(folder):  # everything inside
        for n in dirnames + filenames:
            f = os.path.join(dirpath, n)
            try:
                st = os.lstat(f)
            except OSError:
                continue  # removed meanwhile (another process pruning)
            if stat.S_ISLNK(st.st_mode):
                return f"{f} is a symbolic link"
            if not _owner_ok(st):
                return f"{f} is owned by uid {st.st_uid}"
            if st.st_mode & _WRITE_GO:
                return f"{f} is writable by {_who(st.st_mode)}"
    return None


def _private_dir() -> Path:
    """A fresh folder only this user can enter (removed at exit)."""
    d = Path(tempfile.mkdtemp(prefix="drill_env-numba-"))
    atexit.register(shutil.rmtree, d, ignore_errors=True)
    return d


#: why the last :func:`configure` did not use a persistent cache (None: it did)
REFUSED: str | None = None


def configure() -> Path:
    """Point numba's cache at this code version's directory (see the module docstring)
    if it is protected (:func:`unprotected`), else at a private temporary folder (one
    warning naming the problem); returns it.  Idempotent.

    Start-up of ``gym.make("DrillString-v0")`` + ``reset`` + ``step`` in a fresh process
    (2 shared cores): about 6 s from a protected cache, about 60-70 s compiling
    (a first run, or the private fallback every time); the check itself walks the
    cache's ~100 files in a few milliseconds."""
    import numba

    global REFUSED
    user = os.environ.get("NUMBA_CACHE_DIR", "")
    tag = f"{PREFIX}{source_hash()}"
    if user:
        candidates = [(Path(user), False)]
    else:
        candidates = [(PACKAGE / "__pycache__" / "numba", True),
                      (Path.home() / ".cache" / "drill_env" / "numba", False)]
    problems = []
    for base, own in candidates:
        why = unprotected(base / tag)
        if why is None and not (user or _writable(base)):
            why = f"{base} is not writable"
        if why is None:
            break
        problems.append(f"{base}: {why}")
    else:
        REFUSED = "; ".join(problems)
        target = _private_dir()
        log.warning("drill_env: numba's kernel cache is not used (%s): its files are "
                    "pickles anyone who can write them could plant; compiling into the "
                    "private folder %s instead (set NUMBA_CACHE_DIR to a folder only you "
                    "can write)", REFUSED, target)
        numba.config.CACHE_DIR = str(target)
        return target
    REFUSED = None
    target = base / tag
    if own and base.is_dir():
        now = time.time()
        for old in base.glob(f"{PREFIX}*"):
            try:
                stale = old != target and old.is_dir() and now - old.stat().st_mtime > PRUNE_AFTER_S
            except OSError:
                continue
            if stale:
                shutil.rmtree(old, ignore_errors=True)
    numba.config.CACHE_DIR = str(target)
    return target
