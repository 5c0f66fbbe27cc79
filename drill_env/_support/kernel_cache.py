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
"""

from __future__ import annotations

import hashlib
import os
import shutil
import time
from pathlib import Path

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


def configure() -> Path:
    """Point numba's cache at this code version's directory (see the module docstring);
    returns it.  Idempotent."""
    import numba

    user = os.environ.get("NUMBA_CACHE_DIR", "")
    own = not user
    if user:
        base = Path(user)
    else:
        base = PACKAGE / "__pycache__" / "numba"
        if not _writable(base):
            base, own = Path.home() / ".cache" / "drill_env" / "numba", False
    target = base / f"{PREFIX}{source_hash()}"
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
