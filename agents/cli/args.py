"""Argument checks shared by the command-line scripts (argparse errors, exit code 2)."""

from __future__ import annotations

import argparse
import math


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def check_finite(ap: argparse.ArgumentParser, a: argparse.Namespace, names) -> None:
    """Every named option is a finite number."""
    for name in names:
        if not math.isfinite(getattr(a, name)):
            ap.error(f"{_flag(name)} must be finite, got {getattr(a, name)}")


def check_setpoints(ap: argparse.ArgumentParser, a: argparse.Namespace) -> None:
    """``--wd-rpm`` and ``--vd-mm-s`` are > 0."""
    for name in ("wd_rpm", "vd_mm_s"):
        if getattr(a, name) <= 0:
            ap.error(f"{_flag(name)} must be > 0, got {getattr(a, name):g}")


def check_pct(ap: argparse.ArgumentParser, name: str, values) -> None:
    """Absorber percentages are in (0, 100]."""
    for v in values:
        if not 0 < v <= 100:
            ap.error(f"{_flag(name)} must be in (0, 100], got {v:g}")


def check_window(ap: argparse.ArgumentParser, a: argparse.Namespace) -> None:
    """``0 <= --window-start < --t-end`` (:func:`agents.cli.common.check_range`) and ``--sample-dt`` leaves two samples in it."""
    from agents.cli.common import check_range

    check_range(ap, "", (a.window_start, a.t_end), 0, None, "s",
                names=("--window-start", "--t-end"))
    if not 0 < a.sample_dt <= (a.t_end - a.window_start) / 2:
        ap.error(f"--sample-dt must be > 0 and leave at least two samples in the window, "
                 f"got {a.sample_dt:g}")


def positive_int(text: str) -> int:
    """argparse type: a whole number >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return v
