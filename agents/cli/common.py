"""What every script of ``scripts/`` shares on the command line: output paths checked
before any computation, bounded numeric arguments, and one line (exit status 2) instead
of a traceback for a user error.

* :func:`check_outputs` -- each output path (``--out``, ``--json``, ``--plot``, ...) is
  checked up front: a file is not an existing directory, a directory not an existing
  file; the nearest existing ancestor is a writable directory (so the parents can be
  created); an existing file is writable; no two outputs are the same file.
  A file that exists is replaced (``exists="replace"``, the default), kept and extended
  (``"resume"``: a run that appends its rows) or refused (``"refuse"``); the file
  system must have free space (where it reports it: not ``/dev/full``).
* :func:`writing` / :func:`write_text` -- the write itself: an ``OSError`` while writing
  (a full disk, a file removed meanwhile) becomes one line naming the option and the
  file (``--json /dev/full: cannot write: No space left on device``).
* :func:`check_range` -- a ``LOW HIGH`` pair (``--wd-range 30 250``): finite, in its
  bounds, ``LOW < HIGH``; every range argument of the scripts goes through it.
* :func:`check_number` -- an argument within its documented bounds
  (:func:`drill_env.sim.options.check_real`'s one-line message, as an argparse error).
* :func:`run` -- ``sys.exit(run(main))``: a :class:`drill_env.sim.options.OptionError` (any
  ``ValueError``), an ``OSError`` on a user-given path or a YAML error that escapes
  ``main`` prints ``<script>: error: <one line>`` and exits 2; Ctrl-C exits 130 with one
  line; a closed output pipe (``| head``) exits 141 quietly.  Other exceptions are bugs
  and keep their traceback.
* :class:`HelpFormatter` / :class:`RawDescriptionHelpFormatter` -- every option's help
  states its default: a help that does not mention one gets ``(default: VALUE)``
  appended, or ``(off by default)`` for an on/off flag; an option whose default is
  computed later (``None``) must say it in its own words (``tests/cli/test_script_help.py``
  checks every script).

The scripts import it as ``_cli`` (their own folder is ``sys.path[0]``).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import re
import sys
import tempfile
import warnings
from pathlib import Path

import gymnasium  # noqa: F401  (its logger sets the warning filter that the next line refines)

from drill_env.sim.options import OptionError, check_int, check_real

#: the benchmark and its tools run the ``-v0`` ids on purpose (the shipped policies and the
#: leaderboard's episodes are theirs): Gymnasium's "out of date, consider v1" note is noise here
warnings.filterwarnings("ignore", message=r".*DrillString\S*-v0 is out of date",
                        category=DeprecationWarning)

__all__ = ["check_outputs", "check_number", "check_count", "check_range", "writing",
           "write_text", "RowWriter", "OutputError", "run", "fail", "HelpFormatter",
           "RawDescriptionHelpFormatter", "states_default"]


def states_default(help_text: str) -> bool:
    """Whether a help text says what happens without the option ("default ...", "off by
    default", "(default)")."""
    return re.search(r"\bdefault", help_text, re.IGNORECASE) is not None


def _show(value) -> str:
    """A default as one would type it: ``120`` for 120.0, lists space-separated."""
    if isinstance(value, (list, tuple)):
        return " ".join(_show(v) for v in value)
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


class _StatesDefaults:
    """Appends the default to a help text that does not state one (see the module
    docstring); a text that mentions it (``(default 120)``, ``default: the config's``)
    is left as written."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.default is argparse.SUPPRESS or states_default(text) or action.required:
            return text
        if action.nargs == 0 and isinstance(action.default, bool):  # store_true/_false
            return f"{text} ({'on' if action.default else 'off'} by default)".lstrip()
        if action.default is not None and not (isinstance(action.default, (list, tuple))
                                               and len(action.default) == 0):
            return (f"{text} (default: " + _show(action.default).replace("%", "%%")
                    + ")").lstrip()
        return text


class HelpFormatter(_StatesDefaults, argparse.HelpFormatter):
    """argparse's formatter, every option's default stated."""


class RawDescriptionHelpFormatter(_StatesDefaults, argparse.RawDescriptionHelpFormatter):
    """argparse's raw-description formatter, every option's default stated."""


def _writable_dir(d: Path) -> Path | None:
    """The nearest existing ancestor of ``d`` (itself included) if it is a writable
    directory, else None."""
    p = d
    while not p.exists():
        if p.parent == p:
            return None
        p = p.parent
    if not p.is_dir():
        return None
    try:  # a probe, not os.access: root passes that on read-only or virtual file systems
        with tempfile.TemporaryFile(dir=p):
            pass
    except OSError:
        return None
    return p


def _no_space(d: Path) -> bool:
    """Whether the file system of the directory ``d`` reports no free space (unknown:
    False)."""
    try:
        return shutil.disk_usage(d).free == 0 and os.statvfs(d).f_blocks > 0
    except (OSError, AttributeError):
        return False


def _full_device(path: Path) -> bool:
    """Whether ``path`` is a character device that refuses writes for want of space
    (``/dev/full``): a zero-byte write is accepted, so one byte is tried."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)
    except OSError:
        return False
    try:
        os.write(fd, b"\n")
    except OSError as exc:
        return exc.errno == 28  # ENOSPC
    finally:
        os.close(fd)
    return False


#: what :func:`check_outputs` does with a file output that exists already
EXISTS_POLICIES = ("replace", "resume", "refuse")


def output_problem(path: Path, kind: str = "file", exists: str = "replace") -> str | None:
    """Why ``path`` cannot be written as a ``kind`` ("file" or "dir"), or None.
    ``exists``: one of :data:`EXISTS_POLICIES` (for a file; a directory output that
    exists is written into)."""
    path = Path(path)
    if str(path) == "" or "\0" in str(path):
        return "is not a path"
    if exists not in EXISTS_POLICIES:
        raise ValueError(f"exists={exists!r}: not one of {EXISTS_POLICIES}")
    if kind == "file":
        if path.is_dir():
            return "is a directory"
        if path.exists():
            if exists == "refuse":
                return "exists already (remove it or choose another path)"
            if not os.access(path, os.W_OK):
                return "is not writable"
            if path.is_char_device() and _full_device(path):
                return "cannot be written: no space left on device"
        parent = path.parent
    else:
        if path.exists() and not path.is_dir():
            return "exists and is not a directory"
        parent = path
    anc = _writable_dir(parent.resolve() if parent != Path("") else Path("."))
    if anc is None:
        return f"cannot be created: no writable directory above {parent}"
    if not (kind == "file" and path.is_char_device()) and _no_space(anc):
        return f"cannot be written: no space left on the file system of {anc}"
    return None


#: figure formats matplotlib writes (a suffix outside them fails only at savefig)
FIGURE_SUFFIXES = {"", ".png", ".pdf", ".svg", ".svgz", ".jpg", ".jpeg", ".eps", ".ps",
                   ".tif", ".tiff", ".webp", ".pgf", ".raw", ".rgba"}


def check_outputs(ap: argparse.ArgumentParser, *outputs) -> None:
    """``outputs``: ``(flag, path, kind)`` or ``(flag, path, kind, exists)`` tuples
    (``path`` None: not asked for; kind "file", "figure" -- a file with a matplotlib
    suffix -- or "dir"; ``exists`` one of :data:`EXISTS_POLICIES`, default
    ``"replace"``).  ``ap.error`` (exit 2, one line) on the first problem; the files
    must be pairwise distinct."""
    seen = {}
    for flag, path, kind, *policy in outputs:
        exists = policy[0] if policy else "replace"
        if path is None:
            continue
        if kind == "figure":
            if Path(path).suffix.lower() not in FIGURE_SUFFIXES:
                ap.error(f"{flag} {path}: unknown figure format {Path(path).suffix!r}; use one "
                         f"of {', '.join(sorted(s for s in FIGURE_SUFFIXES if s))}")
            kind = "file"
        why = output_problem(Path(path), kind, exists)
        if why:
            ap.error(f"{flag} {path}: {why}")
        if kind == "file":
            key = os.path.abspath(os.path.expanduser(str(path)))
            if key in seen:
                ap.error(f"{flag} and {seen[key]} are the same file ({path})")
            seen[key] = flag


class OutputError(OSError):
    """Writing an output failed; the message is one line naming the option and file."""


@contextlib.contextmanager
def writing(flag: str, path):
    """Context in which the output ``flag`` (``path``) is written: an ``OSError``
    raised inside (``open``, ``write``, ``close``, ``savefig``...) becomes an
    :class:`OutputError` ``"<flag> <path>: cannot write: <reason>"`` (one line, which
    :func:`run` prints with exit status 2)."""
    try:
        yield Path(path)
    except (OutputError, ConnectionError):  # named already / not the file's
        raise
    except OSError as exc:
        reason = exc.strerror or str(exc) or type(exc).__name__
        where = f"{flag} {path}" if flag else str(path)
        raise OutputError(f"{where}: cannot write: {reason}") from None


def write_text(flag: str, path, text: str) -> Path:
    """Write ``text`` to the output ``flag`` (``path``, its parents created) under
    :func:`writing`; returns the path."""
    path = Path(path)
    with writing(flag, path):
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "w") as fh:
            fh.write(text)
    return path


class RowWriter:
    """A CSV output written as the rows come (each row flushed), so that an
    interrupted or failed run keeps the rows done; every ``OSError`` is one line naming
    ``flag`` and the file (:func:`writing`).  ``value(v)``: a cell's text (default
    ``str``).  Use as a context manager: the header is written on entry."""

    def __init__(self, flag: str, path, columns, value=str):
        self.flag, self.path, self.columns, self.value = flag, Path(path), list(columns), value
        self._fh = self._w = None

    def __enter__(self) -> "RowWriter":
        import csv

        with writing(self.flag, self.path):
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.path, "w", newline="")
            self._w = csv.DictWriter(self._fh, fieldnames=self.columns, extrasaction="ignore")
            self._w.writeheader()
            self._fh.flush()
        return self

    def write(self, row: dict) -> None:
        """Append ``row`` (its ``columns``; missing: empty) and flush it to the file."""
        with writing(self.flag, self.path):
            self._w.writerow({k: self.value(row.get(k, "")) for k in self.columns})
            self._fh.flush()

    def __exit__(self, *exc) -> None:
        with writing(self.flag, self.path):
            self._fh.close()


def check_range(ap: argparse.ArgumentParser, flag: str, pair, lo=None, hi=None,
                unit: str = "", names=None, **kw) -> tuple[float, float]:
    """A ``LOW HIGH`` argument ``flag`` (``--wd-range 30 250``), or two arguments that
    bound a range (``names=("--window-start", "--t-end")``): both finite numbers within
    ``lo``/``hi`` (as :func:`check_number`, ``**kw`` its ``lo_open``/``hi_open``) and
    ``LOW < HIGH`` (``ap.error`` otherwise, one line); returns ``(LOW, HIGH)``."""
    n_lo, n_hi = names or (f"{flag} LOW", "HIGH")
    low = check_number(ap, n_lo, pair[0], lo, hi, unit, **kw)
    high = check_number(ap, n_hi if names else f"{flag} HIGH", pair[1], lo, hi, unit, **kw)
    if not low < high:
        ap.error(f"{n_lo} must be below {n_hi}, got {low:g} and {high:g}")
    return low, high


def check_number(ap: argparse.ArgumentParser, flag: str, value, lo=None, hi=None,
                 unit: str = "", **kw) -> float:
    """``value`` checked by :func:`drill_env.sim.options.check_real` as argument ``flag``."""
    try:
        return check_real(flag, value, lo, hi, unit, **kw)
    except OptionError as exc:
        ap.error(str(exc))


def check_count(ap: argparse.ArgumentParser, flag: str, value, lo=None, hi=None) -> int:
    """A whole-number argument in ``[lo, hi]``."""
    try:
        return check_int(flag, value, lo, hi)
    except OptionError as exc:
        ap.error(str(exc))


def fail(message: str, prog: str | None = None) -> int:
    """Print ``<prog>: error: <message>`` (one line) to stderr; return 2."""
    prog = prog or Path(sys.argv[0]).name
    print(f"{prog}: error: {' '.join(str(message).split())}", file=sys.stderr)
    return 2


def _user_errors() -> tuple:
    errs = [ValueError, OSError]
    try:
        import yaml

        errs.append(yaml.YAMLError)
    except ImportError:  # pragma: no cover
        pass
    return tuple(errs)


def _stdout_reader_gone() -> bool:
    """Whether standard output is a pipe whose reading end is closed (``... | head``
    that has read enough): ``poll`` reports an error on the writing end."""
    try:
        import select

        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(ev & select.POLLERR for _, ev in poller.poll(0))
    except (AttributeError, OSError, ValueError):  # no poll (Windows), no real stdout
        return False


#: exit status after the reader of standard output went away (as a Unix tool killed by
#: SIGPIPE reports it: 128 + 13)
CLOSED_PIPE = 141


def run(main, argv=None):
    """``main(argv)`` with user errors turned into one line and exit status 2.

    A reader that closes the output pipe early (``script.py | head``) ends the script
    quietly with :data:`CLOSED_PIPE`: nothing more can reach it, and standard output is
    pointed at ``/dev/null`` so that the interpreter's last flush does not fail either.
    A ``BrokenPipeError`` on anything else (a socket) stays a one-line error."""
    try:
        out = main(argv)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return out
    except KeyboardInterrupt:
        print(f"{Path(sys.argv[0]).name}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError as exc:
        if not _stdout_reader_gone():
            return fail(str(exc) or type(exc).__name__)
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return CLOSED_PIPE
    except _user_errors() as exc:
        return fail(str(exc) or type(exc).__name__)
