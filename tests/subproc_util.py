"""The environment of a subprocess that runs this checkout's code (a script, ``python -c``,
RL Zoo): the caller's environment with the repository root first on ``PYTHONPATH``, so the
child imports this tree's ``drill_env`` and ``agents`` whatever is installed."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def script_env(**extra) -> dict:
    """``os.environ`` updated with ``extra`` (values turned into strings), with
    :data:`ROOT` prepended to ``PYTHONPATH`` (empty entries dropped)."""
    env = dict(os.environ, **{k: str(v) for k, v in extra.items()})
    parts = [str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join(parts)
    return env
