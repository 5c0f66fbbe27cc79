"""Every option of every script says its default, its unit and its choices (issue 15).

Each ``scripts/*.py`` exposes ``build_parser()``; the parsers are built in this process
(the scripts import their heavy modules lazily, ~2 s for all of them) and every option's
help is expanded as ``--help`` prints it, so the defaults that
:class:`scripts._cli.HelpFormatter` appends count.  The checks:

* the help states a default (``default``, ``off by default``, ...) unless the option is
  required (required options and positionals have none);
* a default written out by hand is the option's actual default (a stale "default 120"
  fails);
* an option whose name carries a unit (``--wd-rpm``, ``--vd-mm-s``, ``--kmr-pct``,
  ``--episode-s``, ...) or is a duration (``--t-end``, ``--sample-dt``, ...) names it;
* choices hidden by a ``metavar`` are listed in the help.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = ROOT / "scripts"
NAMES = sorted(p.stem for p in SCRIPTS.glob("*.py") if not p.name.startswith("_"))
from agents.cli import common as _cli

#: unit carried by an option's name (dest suffix) -> the pattern its help must contain
UNIT_SUFFIXES = {
    "_rpm": r"\brpm\b",
    "_mm_s": r"mm/s",
    "_pct": r"%",
    "_mpa": r"\bMPa\b",
    "_s": r"\[s\]|\bseconds?\b",
}
#: names of durations without a unit suffix; the help names seconds (or t*, RGD's time)
DURATION = re.compile(r"^(t_end|window_start|sample_dt|dt|duration|seconds|.*_window)$")
TIME_UNIT = r"\[s\]|\[t\*\]|\bseconds?\b|\bs\b"

#: options defined outside scripts/ (agents/ has other owners) that miss a check:
#: (script, option) -> why; each must still fail, so that a fix removes its entry
KNOWN: dict = {}  # (script, option) -> why it is allowed to fail the checks (none now)


def _load(name: str):
    mod = importlib.import_module(f"agents.cli.{name}")
    return mod


def _shown(value) -> list[str]:
    """How a help may write ``value``: 120 / 120.0, 1e-05 / 1e-5, lists space- or
    comma-separated."""
    if isinstance(value, (list, tuple)):
        return [sep.join(v) for v in zip(*(_shown(x) for x in value)) for sep in (" ", ",")]
    if isinstance(value, float):
        g = f"{value:g}"
        return [g, re.sub(r"e([+-])0*(\d)", r"e\1\2", g).replace("e+", "e"), repr(value)]
    return [str(value)]


def help_problems(ap: argparse.ArgumentParser) -> dict[str, str]:
    """``{option: what its help misses}`` for one parser."""
    fmt = ap._get_formatter()
    out = {}
    for act in ap._actions:
        if isinstance(act, (argparse._HelpAction, argparse._VersionAction)):
            continue
        key = act.option_strings[0] if act.option_strings else act.dest
        if not act.help or act.help is argparse.SUPPRESS:
            out[key] = "no help"
            continue
        text = fmt._expand_help(act)  # as --help prints it, the formatter's additions in
        required = act.required or (not act.option_strings and act.nargs not in ("?", "*"))
        if not required and not _cli.states_default(text):
            out[key] = f"no default stated: {text!r}"
            continue
        dflt = act.default
        if ("%(default)" not in act.help and dflt is not None and dflt != [] and dflt != ()
                and not isinstance(dflt, bool)):
            # "(default 120)", "default: the core count, 2 here", "local: ... (default)"
            if not any(re.search(r"default.{0,40}?(?<![\w.])" + re.escape(s) + r"(?!\w)"
                                 r"|(?<![\w.])" + re.escape(s) + r"\b[^;]{0,60}?\(default\)",
                                 text, re.IGNORECASE | re.DOTALL) for s in _shown(dflt)):
                out[key] = f"stated default is not the default {dflt!r}: {text!r}"
                continue
        suffix = next((s for s in UNIT_SUFFIXES if act.dest.endswith(s)), None)
        unit = UNIT_SUFFIXES[suffix] if suffix else TIME_UNIT if DURATION.match(act.dest) else None
        if unit and not re.search(unit, text):
            out[key] = f"no unit ({unit}): {text!r}"
        elif act.choices is not None and act.metavar is not None:
            missing = [c for c in act.choices if str(c) not in text]
            if missing:
                out[key] = f"choices {missing} hidden by the metavar: {text!r}"
    return out


@pytest.fixture(scope="module")
def parsers():
    return {name: _load(name).build_parser() for name in NAMES}


@pytest.mark.parametrize("name", NAMES)
def test_every_option_states_default_unit_choices(parsers, name):
    ap = parsers[name]
    ap.format_help()  # a stray % in a help raises here
    problems = help_problems(ap)
    known = {opt for (script, opt) in KNOWN if script == name}
    for opt in known:
        assert opt in problems, f"{name} {opt} passes now: remove it from KNOWN"
    bad = {opt: why for opt, why in problems.items() if opt not in known}
    assert not bad, f"scripts/{name}.py:\n" + "\n".join(f"  {o}: {w}" for o, w in bad.items())


def test_checker_catches_a_missing_default_a_stale_default_and_a_missing_unit():
    """The checks can fail (on a parser built here with the scripts' formatter)."""
    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter)
    ap.add_argument("--out", help="output folder")  # None: nothing to append
    ap.add_argument("--n", type=int, default=3, help="points (default 4)")
    ap.add_argument("--wd-rpm", type=float, default=120.0, help="table speed")
    ap.add_argument("--mode", choices=("a", "b"), default="a", metavar="M", help="mode")
    ap.add_argument("--fast", action="store_true", help="go fast")  # gets "off by default"
    ap.add_argument("--k", type=float, default=1e-5, help="tolerance")  # gets the default
    assert set(help_problems(ap)) == {"--out", "--n", "--wd-rpm", "--mode"}


def test_every_script_is_an_installed_command():
    """``[project.scripts]`` installs ``drill-env-<name>`` for every ``scripts/<name>.py``,
    each the ``entry`` of ``agents.cli.<name>``; three of them answer ``--help`` as
    installed commands (in a subprocess, from another folder)."""
    import shutil
    import subprocess
    import tomllib

    table = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    want = {f"drill-env-{n.replace('_', '-')}": f"agents.cli.{n}:entry" for n in NAMES}
    assert table == want
    for target in table.values():
        mod, func = target.split(":")
        assert callable(getattr(importlib.import_module(mod), func))
    for cmd in ("drill-env-benchmark", "drill-env-simulate", "drill-env-train"):
        exe = shutil.which(cmd)
        if exe is None:
            pytest.skip(f"{cmd} is not installed (pip install -e .)")
        r = subprocess.run([exe, "--help"], capture_output=True, text=True, cwd="/",
                           timeout=300)
        assert r.returncode == 0 and r.stdout.startswith("usage: "), (cmd, r.stderr[-500:])
