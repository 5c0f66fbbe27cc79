"""The on-disk cache of steady starts (:func:`drill_env.sim.simulator.steady_start`).

One ``.npz`` file per entry in :func:`cache_dir` (``$DRILL_ENV_CACHE``, default
``~/.cache/drill_env``), named ``steady-<code>-<scenario key>-<dt>-<tol>-<cells>-<settle>.npz``.

What an entry holds, besides its arrays (``t, y, profile, meta, drive``, float64):

* ``schema`` -- the entry layout (:data:`SCHEMA`);
* ``key`` -- the full name it was stored under (a renamed or copied file is refused);
* ``code`` -- :func:`code_hash` of the code that computed it;
* ``checksum`` -- SHA-256 over the arrays' names, dtypes, shapes and bytes.

An entry is checked on every load (:func:`load`): the file parses as an ``.npz``
without pickles, has exactly the expected members, the schema, key and code hash
match, every array is float64 of the expected shape (``y (NX,)``, ``profile
(n_cells,)`` ...) and finite, and the checksum matches.  Anything wrong -- a
truncated, bit-flipped or empty file, a half-written file of a crashed writer, wrong
shapes, NaN, edited values, an entry of other code -- is logged (one line, logger
``drill_env.sim.cache``), the file is deleted and the caller recomputes the state.  The
checksum guards integrity, not authenticity: a deliberately forged entry with a
recomputed checksum passes.

The code hash is SHA-256 over :data:`SCHEMA`, the source of every module of the
package that ``drill_env/sim/simulator.py`` imports, directly or through other package
modules (found by parsing the files: today ``simulator, dynamics, bitrock, params,
profile, metrics`` and this module), the ``major.minor`` versions of numpy and numba,
and every ``DRILL_*`` environment variable other than this module's own (the package
reads some at import time).  Any change to any of them makes older entries
unreachable (their names change) and refused (their ``code`` differs).

Writes are atomic (a temporary file in the same folder, fsynced, then
``os.replace``), so two processes may compute and store the same entry at once; a
reader always sees a whole file, and a partial one (a crash without the rename, or a
copy) fails the checks.  The folder is bounded: after each write the least recently
used entries (by modification time; a hit touches its file) are deleted until the
total is at most ``$DRILL_ENV_CACHE_MAX_MB`` megabytes (10^6 bytes, default
:data:`DEFAULT_MAX_MB`; ``0`` keeps nothing but the entry just written), along with
temporary files older than an hour.

Command line::

    python -m drill_env.sim.cache info     # folder, entries, total size, bound, code hash
    python -m drill_env.sim.cache clear    # delete every entry (and stale temporary files)

Bad usage exits with status 2 and one line on stderr.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import io
import logging
import os
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["SCHEMA", "DEFAULT_MAX_MB", "ENV_DIR", "ENV_MAX_MB", "cache_dir", "max_bytes",
           "code_hash", "code_tag", "code_files", "checksum", "load", "store", "entries", "evict",
           "clear", "info", "main"]

SCHEMA = 2  #: layout of an entry (1: the bare arrays of SimState.to_npz)
DEFAULT_MAX_MB = 200.0  #: default bound of the cache folder [MB]
ENV_DIR = "DRILL_ENV_CACHE"
ENV_MAX_MB = "DRILL_ENV_CACHE_MAX_MB"
PREFIX = "steady-"
SUFFIX = ".npz"
TMP_SUFFIX = ".tmp"
TMP_MAX_AGE_S = 3600.0  #: temporary files older than this are a crashed writer's
ARRAYS = ("t", "y", "profile", "meta", "drive")
_FIELDS = ("schema", "key", "code", "checksum")

log = logging.getLogger("drill_env.sim.cache")
_PKG = Path(__file__).resolve().parents[1]  #: the drill_env package folder
_warned: set = set()


# -- where, how much -------------------------------------------------------------------------
def cache_dir() -> Path:
    """Where steady starts are cached: ``$DRILL_ENV_CACHE`` or ``~/.cache/drill_env``."""
    return Path(os.environ.get(ENV_DIR, Path.home() / ".cache" / "drill_env"))


def _warn_once(msg: str) -> None:
    if msg not in _warned:
        _warned.add(msg)
        log.warning(msg)


def max_bytes() -> int:
    """The bound of the folder [bytes]: ``$DRILL_ENV_CACHE_MAX_MB`` (a number >= 0)
    times 10^6, default :data:`DEFAULT_MAX_MB`; an invalid value is warned about once
    and the default used."""
    raw = os.environ.get(ENV_MAX_MB, "").strip()
    mb = DEFAULT_MAX_MB
    if raw:
        try:
            mb = float(raw)
            if not (mb >= 0 and np.isfinite(mb)):
                raise ValueError
        except ValueError:
            _warn_once(f"drill_env cache: ${ENV_MAX_MB}={raw!r} is not a number >= 0; "
                       f"using {DEFAULT_MAX_MB:g} MB")
            mb = DEFAULT_MAX_MB
    return int(mb * 1e6)


# -- the code hash ---------------------------------------------------------------------------
def _package_imports(path: Path, root: Path) -> set[Path]:
    """The package modules (files under ``root``, the package folder) that ``path`` imports
    relatively (``from . import x``, ``from ..sim.x import y``, at any level)."""
    out = set()
    try:
        tree = ast.parse(path.read_text())
    except (OSError, SyntaxError, ValueError):
        return out
    here = path.parent.relative_to(root).parts
    for node in ast.walk(tree):
        if not (isinstance(node, ast.ImportFrom) and node.level >= 1):
            continue
        if node.level - 1 > len(here):
            continue  # above the package
        base = here[:len(here) - (node.level - 1)]
        target = base + tuple(node.module.split(".")) if node.module else base
        candidates = [target] + [target + (a.name,) for a in node.names]
        for c in candidates:
            for f in (root.joinpath(*c).with_suffix(".py") if c else None,
                      root.joinpath(*c, "__init__.py")):
                if f is not None and f.is_file():
                    out.add(f)
    return out


def code_files(root: Path | None = None) -> list[Path]:
    """The source files a steady start depends on: ``sim/simulator.py`` in ``root`` (the
    package folder) and every package module it imports, transitively (packages'
    ``__init__.py`` included), plus this module; sorted by path."""
    root = Path(root) if root is not None else _PKG
    seen, todo = set(), [root / "sim" / "simulator.py", root / "sim" / "cache.py"]
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        todo.extend(_package_imports(f, root) - seen)
    return sorted(seen)


def _major_minor(version: str) -> str:
    return ".".join(version.split(".")[:2])


def _compute_code_hash(root: Path | None = None) -> str:
    import numba

    h = hashlib.sha256(f"drill_env steady-start cache, schema {SCHEMA}\n".encode())
    base = Path(root) if root is not None else _PKG
    for f in code_files(base):
        try:
            data = f.read_bytes()
        except OSError:
            data = b"<missing>"
        h.update(f"{f.relative_to(base).as_posix()} {len(data)}\n".encode())
        h.update(data)
    h.update(f"numpy {_major_minor(np.__version__)} numba {_major_minor(numba.__version__)}\n"
             .encode())
    for k in sorted(os.environ):
        if k.startswith("DRILL_") and k not in (ENV_DIR, ENV_MAX_MB):
            h.update(f"{k}={os.environ[k]}\n".encode())
    return h.hexdigest()


@functools.lru_cache(maxsize=None)
def _code_hash_memo() -> str:
    return _compute_code_hash()


def code_hash(root: Path | None = None) -> str:
    """SHA-256 (hex) of everything that shapes a steady start (see the module
    docstring); of this package (computed once per process) or of the package folder
    ``root``."""
    return _code_hash_memo() if root is None else _compute_code_hash(root)


def code_tag() -> str:
    """The first 12 hex digits of :func:`code_hash`, in the entries' file names."""
    return code_hash()[:12]


# -- entries ---------------------------------------------------------------------------------
def checksum(arrays: dict) -> str:
    """SHA-256 (hex) of the arrays of :data:`ARRAYS`: name, dtype, shape and bytes."""
    h = hashlib.sha256()
    for name in ARRAYS:
        a = np.asarray(arrays[name])
        h.update(f"{name} {a.dtype.str} {a.shape}\n".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _path(key: str) -> Path:
    return cache_dir() / f"{key}{SUFFIX}"


def _check(z, key: str, shapes: dict) -> dict:
    """The arrays of the open npz ``z``, or ValueError saying what is wrong."""
    names = set(z.files)
    want = set(ARRAYS) | set(_FIELDS)
    if names != want:
        missing, extra = sorted(want - names), sorted(names - want)
        raise ValueError("members " + ", ".join(
            s for s in (f"missing {missing}" if missing else "",
                        f"unexpected {extra}" if extra else "") if s))
    fields = {}
    for name in _FIELDS:
        a = z[name]
        if a.shape != () or a.dtype.kind not in "iuU":
            raise ValueError(f"{name} is not a scalar")
        fields[name] = a.item()
    if fields["schema"] != SCHEMA:
        raise ValueError(f"schema {fields['schema']}, expected {SCHEMA}")
    if fields["key"] != key:
        raise ValueError(f"stored under another key ({fields['key']})")
    if fields["code"] != code_hash():
        raise ValueError(f"computed by other code (hash {str(fields['code'])[:12]}, "
                         f"this code {code_hash()[:12]})")
    out = {}
    for name in ARRAYS:
        a = z[name]
        if a.dtype != np.float64:
            raise ValueError(f"{name} has dtype {a.dtype}, expected float64")
        if a.shape != tuple(shapes.get(name, a.shape)):
            raise ValueError(f"{name} has shape {a.shape}, expected {tuple(shapes[name])}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} holds non-finite values")
        out[name] = np.array(a, dtype=np.float64, copy=True)
    if checksum(out) != fields["checksum"]:
        raise ValueError("checksum mismatch")
    return out


#: the first bytes of a zip archive (an .npz entry)
_ZIP_MAGIC = b"PK\x03\x04"


def _reason(exc: BaseException) -> str:
    """One line on why an entry was not loaded.  numpy's refusal of pickled data suggests
    loading it "unsafely using allow_pickle"; the cache never does, so that advice is
    not repeated."""
    text = " ".join(str(exc).split())
    if "pickle" in text.lower():
        return "holds pickled (object) data, which is never loaded"
    return text if type(exc) is ValueError else f"{type(exc).__name__}: {text}"


def _discard(path: Path, st: os.stat_result | None, reason: str) -> None:
    """Log one line and delete ``path`` (unless another writer replaced it meanwhile)."""
    log.warning(f"drill_env cache: discarded {path.name} ({reason}); recomputing")
    try:
        if st is None or os.stat(path).st_ino == st.st_ino:
            os.unlink(path)
    except OSError:
        pass


def load(key: str, shapes: dict) -> dict | None:
    """The checked arrays of entry ``key`` (``{name: float64 array}``; ``t`` 0-d), or
    ``None`` if there is none or it is damaged (then logged and deleted).  ``shapes``:
    the expected shape of each array (``{"y": (NX,), ...}``).  A hit touches the file
    (least-recently-used eviction)."""
    path = _path(key)
    try:
        with open(path, "rb") as f:
            st = os.fstat(f.fileno())
            data = f.read()
    except FileNotFoundError:
        return None
    except OSError as exc:
        _warn_once(f"drill_env cache: cannot read {path} ({exc.strerror or exc})")
        return None
    if not data.startswith(_ZIP_MAGIC):  # np.load would try (and refuse) a pickle
        _discard(path, st, "not an .npz archive" + (" (all zero bytes)" if data and
                                                   not data.strip(b"\0") else ""))
        return None
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            out = _check(z, key, shapes)
    except Exception as exc:  # any damage: BadZipFile, EOFError, ValueError, KeyError...
        _discard(path, st, _reason(exc))
        return None
    try:
        os.utime(path)
    except OSError:
        pass
    return out


def store(key: str, arrays: dict) -> Path | None:
    """Write entry ``key`` atomically (temporary file + ``os.replace``), then evict
    the least recently used entries beyond :func:`max_bytes`.  Returns the path, or
    ``None`` if the folder is not writable (the cache is then memory-only)."""
    path = _path(key)
    arrs = {n: np.array(arrays[n], dtype=np.float64, order="C") for n in ARRAYS}
    fields = {"schema": np.int64(SCHEMA), "key": np.str_(key), "code": np.str_(code_hash()),
              "checksum": np.str_(checksum(arrs))}
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{os.urandom(4).hex()}{TMP_SUFFIX}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as f:
            np.savez(f, **arrs, **fields)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        _warn_once(f"drill_env cache: cannot write to {path.parent} "
                   f"({exc.strerror or exc}); steady starts are kept in memory only")
        try:
            tmp.unlink()
        except OSError:
            pass
        return None
    evict(keep=path)
    return path


def entries(directory: Path | None = None) -> list[tuple[float, int, Path]]:
    """``(mtime, size, path)`` of every entry in the folder, oldest first."""
    d = Path(directory) if directory is not None else cache_dir()
    out = []
    try:
        it = list(os.scandir(d))
    except OSError:
        return out
    for e in it:
        if e.name.startswith(PREFIX) and e.name.endswith(SUFFIX):
            try:
                s = e.stat()
            except OSError:
                continue
            out.append((s.st_mtime, s.st_size, Path(e.path)))
    out.sort(key=lambda r: (r[0], r[2].name))
    return out


def _stale_tmp(d: Path, max_age: float) -> list[Path]:
    now = time.time()
    out = []
    try:
        for e in os.scandir(d):
            if e.name.startswith("." + PREFIX) and e.name.endswith(TMP_SUFFIX):
                try:
                    if now - e.stat().st_mtime >= max_age:
                        out.append(Path(e.path))
                except OSError:
                    pass
    except OSError:
        pass
    return out


def evict(keep: Path | None = None, limit: int | None = None) -> int:
    """Delete the least recently used entries until the folder holds at most ``limit``
    bytes (default :func:`max_bytes`), never ``keep``; also temporary files older
    than :data:`TMP_MAX_AGE_S`.  Returns the number of entries deleted."""
    limit = max_bytes() if limit is None else int(limit)
    d = cache_dir()
    for p in _stale_tmp(d, TMP_MAX_AGE_S):
        try:
            p.unlink()
        except OSError:
            pass
    ents = entries(d)
    total = sum(s for _, s, _ in ents)
    n = 0
    for _, size, p in ents:
        if total <= limit:
            break
        if keep is not None and p == keep:
            continue
        try:
            p.unlink()
            n += 1
        except FileNotFoundError:
            pass
        except OSError:
            continue
        total -= size
    return n


def clear() -> tuple[int, int]:
    """Delete every entry and every temporary file; ``(entries, bytes)`` deleted."""
    d = cache_dir()
    n = size = 0
    for _, s, p in entries(d):
        try:
            p.unlink()
            n, size = n + 1, size + s
        except OSError:
            pass
    for p in _stale_tmp(d, 0.0):
        try:
            p.unlink()
        except OSError:
            pass
    return n, size


def info() -> dict:
    """The folder, its entries and total size, the bound and the code hash."""
    d = cache_dir()
    ents = entries(d)
    prefix = f"{PREFIX}{code_tag()}-"
    return {"dir": str(d), "entries": len(ents), "bytes": sum(s for _, s, _ in ents),
            "current": sum(p.name.startswith(prefix) for _, _, p in ents),
            "max_bytes": max_bytes(), "code_hash": code_hash()}


USAGE = "usage: python -m drill_env.sim.cache info|clear"


def main(argv=None) -> int:
    """``info`` or ``clear`` (see the module docstring); 2 for bad usage."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv in (["-h"], ["--help"]):
        print(USAGE + "\n  info   the cache folder, its entries, total size and bound\n"
              "  clear  delete every cached steady start\n"
              f"environment: ${ENV_DIR} the cache folder (default: ~/.cache/drill_env); "
              f"${ENV_MAX_MB} its bound [MB] (default: {DEFAULT_MAX_MB:g})")
        return 0
    if argv == ["info"]:
        i = info()
        print(f"cache dir: {i['dir']}  (${ENV_DIR})")
        print(f"entries: {i['entries']} ({i['current']} of this code), "
              f"{i['bytes'] / 1e6:.3f} MB")
        print(f"bound: {i['max_bytes'] / 1e6:g} MB  (${ENV_MAX_MB}, least recently used "
              f"evicted)")
        print(f"code hash: {i['code_hash'][:12]}")
        return 0
    if argv == ["clear"]:
        n, size = clear()
        print(f"removed {n} entries ({size / 1e6:.3f} MB) from {cache_dir()}")
        return 0
    what = f"unknown command {' '.join(argv)!r}" if argv else "a command is required"
    print(f"{USAGE}: {what}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
