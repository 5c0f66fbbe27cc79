"""The sweep's resumable CSV table (the format is in :mod:`agents.sweep`, "The table"):
the header line, one checksummed row per finished point, the scan that drops damaged
rows, :func:`read_table`, and the lock that keeps to one writer per table.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

try:
    import fcntl
except ImportError:  # not POSIX: tables are not locked
    fcntl = None

from agents.sweep.kinds import SweepError, kind
from agents.sweep.spec import Spec

FORMAT = 2  #: version of the table layout (2: a checksum per row)
HEADER = "# drill_env sweep "
ROW_SUM = "row_sha"  #: the last column: a checksum of the row's other cells
log = logging.getLogger("agents.sweep")


class TableMismatch(SweepError):
    """The table file holds the results of another spec, package version or physics."""


# -- the table -----------------------------------------------------------------------------
def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


def _parse(text: str, typ: type):
    if text == "" and typ is not str:
        return None
    if typ is bool:
        return text == "True"
    return typ(text)


def _physics() -> str:
    """The hash of the physics sources the steady-start cache also keys on."""
    from drill_env.sim import simulator

    return simulator.physics_hash()


def _meta(spec: Spec) -> dict:
    import drill_env

    return {"format": FORMAT, "package": "drill-env", "version": drill_env.__version__,
            "physics": _physics(), "spec_hash": spec.hash, "n_points": len(spec),
            "seed": spec.seed,
            "spec": spec.to_dict(), "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def _row_sum(cells: list[str]) -> str:
    """The row checksum: the first 12 hex digits of SHA-256 over the other cells."""
    return hashlib.sha256(json.dumps(cells, ensure_ascii=False).encode()).hexdigest()[:12]


@dataclass
class _Scan:
    """What :func:`_scan` found in a table file."""

    meta: dict
    header: list  #: the column names of the file (``row_sha`` last from format 2)
    rows: list  #: typed rows of the good records, first per key, in point order
    records: list  #: the good records (cell lists), first per key, in file order
    damaged: list  #: ``(line, point or None, reason)`` of each damaged record
    duplicates: int  #: good records of a key already seen (dropped)
    partial: bool  #: the file ends in a partly written line (a killed writer)


def _scan(path: Path) -> _Scan:
    """Parse a table: the header's JSON, then every record checked (number of cells,
    the row checksum, each cell's type); a damaged record is listed, never raised."""
    with open(path, newline="") as f:
        text = f.read()
    if not text.startswith(HEADER):
        raise SweepError(f"{path} is not a sweep table (no '{HEADER.strip()}' line)")
    first, _, body = text.partition("\n")
    meta = json.loads(first[len(HEADER):])
    partial = not body.endswith("\n") and body != ""
    if partial:
        body = body[:body.rfind("\n") + 1]
    cols = kind(meta["spec"]["kind"]).columns
    fmt = meta.get("format", 1)
    header = list(cols) + ([ROW_SUM] if fmt >= 2 else [])
    reader = csv.reader(io.StringIO(body, newline=""))
    found = next(reader, None)
    if found is None:
        raise SweepError(f"{path} has no column header")
    if fmt >= 2 and found != header:
        raise SweepError(f"{path}: unexpected columns (a table of another layout)")
    if fmt < 2:  # format 1: the columns by name, no checksums
        header = found
    rows, records, damaged, seen, dupes = [], [], [], set(), 0
    while True:
        line = reader.line_num + 1
        try:
            cells = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            damaged.append((line, None, f"unreadable: {exc}"))
            continue
        point = cells[0] if cells and cells[0].isdigit() else None
        if len(cells) != len(header):
            damaged.append((line, point, f"{len(cells)} cells, expected {len(header)}"))
            continue
        if fmt >= 2 and _row_sum(cells[:-1]) != cells[-1]:
            damaged.append((line, point, "checksum mismatch"))
            continue
        r = dict(zip(header, cells))
        try:
            row = {c: _parse(r[c], t) for c, t in cols.items() if c in r}
        except (TypeError, ValueError) as exc:
            damaged.append((line, point, f"bad value: {exc}"))
            continue
        if row["key"] in seen:
            dupes += 1
            continue
        seen.add(row["key"])
        rows.append(row)
        records.append(cells)
    rows.sort(key=lambda r: r["point"])
    return _Scan(meta, header, rows, records, damaged, dupes, partial)


def _report(path: Path, scan: _Scan, action: str) -> None:
    for line, point, reason in scan.damaged:
        log.warning(f"{path}: line {line}: damaged row"
                    f"{f' (point {point})' if point is not None else ''}: {reason}; {action}")


def read_table(path) -> tuple[dict, list[dict]]:
    """``(meta, rows)`` of a sweep table: the header's JSON and the finished points
    (typed: floats, ints, bools; ``None`` for an empty cell), in point order.  A partly
    written last line (a running or killed writer) is ignored; a damaged row (wrong
    number of cells, a checksum that does not match, a value that does not parse) is
    left out and reported (one line each, logger ``agents.sweep``); of rows with the
    same key the first is kept.  Reads the tables of format 1 (no checksums) too."""
    path = Path(path)
    scan = _scan(path)
    _report(path, scan, "left out")
    return scan.meta, scan.rows


class TableLocked(SweepError):
    """Another sweep is writing the table (its lock file is held)."""


def _lock_path(path: Path) -> Path:
    return path.with_name(path.name + ".lock")


def _acquire(path: Path):
    """An exclusive advisory lock (``fcntl.flock``) on the sidecar ``TABLE.lock``:
    the open file descriptor, or :class:`TableLocked` at once if another process holds
    it.  The kernel releases it when the holder exits, however it dies; the lock file
    stays (it holds the last writer's pid).  ``None`` where ``fcntl`` is missing."""
    if fcntl is None:
        return None
    lock = _lock_path(path)
    lock.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
        os.close(fd)
        raise TableLocked(f"{path} is being written by another sweep (pid "
                          f"{holder or '?'}, lock {lock.name}); wait for it to finish or "
                          "use another output") from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd


def _release(fd) -> None:
    if fd is not None:
        try:
            fcntl.flock(fd, fcntl.LOCK_UN)
        finally:
            os.close(fd)


class _Table:
    """The sweep's CSV file: opened for a fresh start or a resume, one row appended
    (and flushed) per finished point, each with its checksum (``row_sha``).  The
    writer holds the table's lock (:func:`_acquire`) from opening to :meth:`close`."""

    def __init__(self, path: Path, spec: Spec, restart: bool):
        self.path, self.spec = path, spec
        self.columns = list(kind(spec.kind).columns)
        self.done: list[dict] = []
        self.n_damaged = 0
        self.fh = None
        self._lock = _acquire(path)
        try:
            if path.exists() and path.stat().st_size and not restart:
                self._resume()
            else:
                path.parent.mkdir(parents=True, exist_ok=True)
                with open(path, "w", newline="") as f:
                    f.write(HEADER + json.dumps(_meta(spec)) + "\n")
                    csv.writer(f).writerow(self.columns + [ROW_SUM])
            self.fh = open(path, "a", newline="")
            self.writer = csv.writer(self.fh)
        except BaseException:
            _release(self._lock)
            raise

    def _resume(self) -> None:
        try:
            scan = _scan(self.path)
        except (SweepError, ValueError, KeyError, csv.Error) as exc:
            raise SweepError(f"{self.path}: cannot resume from this file ({exc}); "
                             "use another output or restart it (--restart)") from None
        meta = scan.meta
        import drill_env

        hint = "use another output or restart it (--restart)"
        if meta.get("spec_hash") != self.spec.hash:
            raise TableMismatch(f"{self.path} holds the results of another spec "
                                f"({meta.get('spec', {}).get('name')!r}, hash "
                                f"{meta.get('spec_hash')}, this one {self.spec.hash}); {hint}")
        if meta.get("version") != drill_env.__version__:
            raise TableMismatch(f"{self.path} was written by drill-env {meta.get('version')}"
                                f", this is {drill_env.__version__}; {hint}")
        if meta.get("physics") != _physics():
            raise TableMismatch(f"{self.path} was computed with other physics sources (hash "
                                f"{meta.get('physics')}, now {_physics()}); {hint}")
        if meta.get("format", 1) != FORMAT:
            raise TableMismatch(f"{self.path} is in table format {meta.get('format', 1)} (no "
                                f"row checksums), this is format {FORMAT}; {hint}")
        _report(self.path, scan, "dropped, its point runs again")
        self.n_damaged = len(scan.damaged)
        if scan.damaged or scan.duplicates or scan.partial:
            # keep the good rows only (atomically): the table reads as if never damaged
            with open(self.path, newline="") as f:
                first = f.readline()
            tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
            with open(tmp, "w", newline="") as f:
                f.write(first)
                w = csv.writer(f)
                w.writerow(scan.header)
                w.writerows(scan.records)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        self.done = scan.rows

    def append(self, row: dict) -> None:
        cells = [_cell(row.get(c)) for c in self.columns]
        self.writer.writerow(cells + [_row_sum(cells)])
        self.fh.flush()

    def close(self) -> None:
        try:
            if self.fh is not None:
                self.fh.close()
        finally:
            _release(self._lock)
            self._lock = None

