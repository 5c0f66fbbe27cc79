"""The benchmark's scenarios, episode runs and result tables, shared by
``scripts/benchmark.py``, ``scripts/train.py`` (held-out evaluation) and
``scripts/evaluate.py``: every controller and policy is scored by the same code."""

from __future__ import annotations

import argparse
import csv
import math
import time
import traceback
from pathlib import Path

import numpy as np

from agents import registry

SCENARIO_KEYS = ("wd_rpm", "vd_mm_s", "kmr_pct", "cmr_pct", "eps_mpa", "sigma_mpa",
                 "kc_mn_m", "ln_mm", "lp_m")
CRITICAL = {"wd_rpm": 120.0, "vd_mm_s": 7.0, "kmr_pct": 100.0, "cmr_pct": 100.0}

#: name -> (reset options, description); the first is the critical scenario
SUITE: dict[str, tuple[dict, str]] = {
    "critical": (dict(CRITICAL), "paper's critical point, 120 rpm / 7 mm/s"),
    "low_speed": (dict(CRITICAL, wd_rpm=90.0, vd_mm_s=5.0), "90 rpm / 5 mm/s"),
    "high_speed": (dict(CRITICAL, wd_rpm=150.0), "150 rpm / 7 mm/s"),
    "high_feed": (dict(CRITICAL, vd_mm_s=9.0), "120 rpm / 9 mm/s"),
    "hard_rock": (dict(CRITICAL, eps_mpa=60.0, sigma_mpa=60.0),
                  "harder rock, eps 60 MPa / sigma 60 MPa"),
    "worn_bit": (dict(CRITICAL, ln_mm=2.0), "worn bit, wear flat 2 mm"),
}
#: The benchmark's pre-registered held-out scenarios (run by ``scripts/benchmark.py``
#: unless ``--no-held-out``), for scoring trained policies against the classical controllers.  Drawn
#: uniformly from the randomisation box of ``agents/hyperparams/ppo_residual_rock.yml``
#: (wd 80-170 rpm, vd 4-10 mm/s, eps and sigma 30-90 MPa, wear flat 0.5-2.6 mm) with
#: ``numpy.random.default_rng(20261214)``, rounded (1 rpm, 0.1 mm/s, 1 MPa, 0.1 mm), and
#: committed before that training run started.  Training never samples them exactly, and
#: no training run may use them in its eval block (checkpoint selection):
#: ``agents.training.eval_scenarios`` refuses them.  Unset keys: the critical point's.
HELD_OUT: tuple[dict, ...] = (
    {"wd_rpm": 133.0, "vd_mm_s": 9.4, "eps_mpa": 57.0, "sigma_mpa": 42.0, "ln_mm": 1.7},
    {"wd_rpm": 119.0, "vd_mm_s": 8.4, "eps_mpa": 46.0, "sigma_mpa": 33.0, "ln_mm": 1.9},
    {"wd_rpm": 93.0, "vd_mm_s": 5.5, "eps_mpa": 36.0, "sigma_mpa": 80.0, "ln_mm": 1.2},
    {"wd_rpm": 119.0, "vd_mm_s": 9.6, "eps_mpa": 81.0, "sigma_mpa": 56.0, "ln_mm": 2.3},
)
DEFAULT_EPISODE_S = 60.0
#: env id -> the controllers that make sense on it by default (None: every registered
#: one).  The rigid-bit rig has no absorber: absorber controllers and the policies
#: trained with it are left out (``--controllers`` may still name them).
ENVS: dict[str, tuple | None] = {
    "DrillString-v0": None,
    "DrillString-Rig4DOF-v0": ("open_loop", "pid", "soft_torque", "z_torque", "lqr", "lqg"),
}

METRICS = ("si_bha", "si_bit", "ssi", "stick_fraction", "off_bottom_fraction", "rop_mm_s",
           "energy_per_m_mj", "mse_mpa", "return")
COLUMNS = ("controller", "kind", "scenario", "held_out", *METRICS, "obs", "seed", "n_seeds",
           "wall_s", "terminated", "status", "error", *SCENARIO_KEYS)
RUN_COLUMNS = ("controller", "kind", "scenario", "held_out", *METRICS, "obs", "seed",
               "steps", "wall_s", "terminated", "termination", "status", "error",
               *SCENARIO_KEYS)
_SHORT = {"wd_rpm": "wd", "vd_mm_s": "vd", "kmr_pct": "kmr", "cmr_pct": "cmr",
          "eps_mpa": "eps", "sigma_mpa": "sigma", "kc_mn_m": "kc", "ln_mm": "ln",
          "lp_m": "lp"}


def parse_scenario(text: str) -> dict:
    """``"wd_rpm=90,vd_mm_s=5"`` -> ``{"wd_rpm": 90.0, "vd_mm_s": 5.0}``, validated:
    known keys only, once each, finite numbers, speeds/feeds and rock/bit values > 0,
    percentages in (0, 100] (and in the absorber's range)."""
    out: dict[str, float] = {}
    items = [s.strip() for s in text.split(",") if s.strip()]
    if not items:
        raise argparse.ArgumentTypeError("empty scenario; expected KEY=VAL,... with keys "
                                         + ", ".join(SCENARIO_KEYS))
    for item in items:
        key, sep, val = item.partition("=")
        key, val = key.strip(), val.strip()
        if not sep or not key:
            raise argparse.ArgumentTypeError(f"{item!r} is not KEY=VAL (keys: "
                                             + ", ".join(SCENARIO_KEYS) + ")")
        if key not in SCENARIO_KEYS:
            raise argparse.ArgumentTypeError(f"unknown scenario key {key!r}; known: "
                                             + ", ".join(SCENARIO_KEYS))
        if key in out:
            raise argparse.ArgumentTypeError(f"scenario key {key!r} given twice")
        try:
            v = float(val)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{key}: not a number: {val!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{key}: must be finite, got {val!r}")
        if key.endswith("_pct"):
            if not 0.0 < v <= 100.0:
                raise argparse.ArgumentTypeError(f"{key}: a percentage must be in (0, 100], "
                                                 f"got {val}")
        elif not v > 0.0:
            what = {"wd_rpm": "table speed", "vd_mm_s": "feed"}.get(key, "value")
            raise argparse.ArgumentTypeError(f"{key}: the {what} must be > 0, got {val}")
        out[key] = v
    # the env's own checks (absorber range K >= 0.001 %, C >= 1 %, ...)
    from drill_env.core import check_option
    from drill_env.params import RigParams

    for k, v in out.items():
        try:
            check_option(k, v, RigParams())
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return out


def scenario_name(opts: dict) -> str:
    """A short name for a held-out scenario: ``wd90_vd5``."""
    return "_".join(f"{_SHORT[k]}{opts[k]:g}" for k in SCENARIO_KEYS if k in opts)


def positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return v


def _scenario_values(env) -> dict:
    """All scenario values of the env's current episode (rock and bit from the params)."""
    from drill_env.core import SCENARIO_OPTIONS

    u = env.unwrapped
    ep = u.core.episodes[0]
    p = u.scenario.params
    out = {}
    for k in SCENARIO_KEYS:
        if k in ep.values:
            out[k] = float(ep.values[k])
        else:
            pname, fac, _ = SCENARIO_OPTIONS[k]
            out[k] = float(getattr(p, pname)) / fac
    return out


def run_one(task: dict) -> dict:
    """One (controller, scenario, seed) episode; returns the run row (and traces).

    ``task``: ``entry`` (:class:`agents.registry.Entry`), ``scenario``, ``options``,
    ``held_out``, ``seed``, ``episode_s``, ``quick``, ``record``, ``keep_going`` and
    optionally ``env_id`` (a key of :data:`ENVS`; default ``DrillString-v0``).
    """
    e: registry.Entry = task["entry"]
    row = {"controller": e.name, "kind": e.kind, "scenario": task["scenario"],
           "held_out": bool(task["held_out"]), "obs": e.obs, "seed": int(task["seed"]),
           "status": "ok", "error": "", "termination": "", "terminated": False}
    row.update({k: task["options"].get(k, math.nan) for k in SCENARIO_KEYS})
    from agents.runner import run_episode

    t0 = time.perf_counter()
    traces, setpoints = {}, {}
    try:
        env = registry.make_env(e, episode_s=task["episode_s"],
                                env_id=task.get("env_id", "DrillString-v0"), **task["options"])
        env.reset(seed=task["seed"])  # the controller's from_env sees the scenario
        ctrl = registry.make(e, env, quick=task["quick"])
        res = run_episode(env, ctrl, seed=task["seed"], record=task["record"])
        row.update({k: float(res.metrics.get(k, math.nan)) for k in METRICS})
        row["steps"] = int(res.steps)
        row["terminated"] = bool(res.metrics.get("terminated", False))
        row["termination"] = res.termination or ""
        if row["terminated"]:
            row["status"] = "terminated"
        row.update(_scenario_values(env))
        sc = env.unwrapped.scenario
        setpoints = {"wd": float(sc.wd), "vd": float(sc.vd)}
        traces = res.traces
        env.close()
    except Exception as exc:
        if not task["keep_going"]:
            raise RuntimeError(f"{e.name} on scenario {task['scenario']!r} (seed "
                               f"{task['seed']}) failed:\n{traceback.format_exc()}") from exc
        row.update({k: math.nan for k in METRICS})
        row.update(status="error", error=f"{type(exc).__name__}: {exc}", steps=0)
    row["wall_s"] = time.perf_counter() - t0
    return {"row": row, "traces": traces, "setpoints": setpoints}


def aggregate(runs: list[dict]) -> list[dict]:
    """One row per (controller, scenario): metric means over the seeds, in run order."""
    groups: dict[tuple, list[dict]] = {}
    for r in runs:
        groups.setdefault((r["controller"], r["scenario"]), []).append(r)
    out = []
    for rows in groups.values():
        first = rows[0]
        agg = {k: first[k] for k in ("controller", "kind", "scenario", "held_out", "obs",
                                    *SCENARIO_KEYS)}
        for k in METRICS:  # an errored run has NaN metrics, and so has the mean
            agg[k] = float(np.mean([r[k] for r in rows]))
        agg["seed"] = ";".join(str(r["seed"]) for r in rows)
        agg["n_seeds"] = len(rows)
        agg["wall_s"] = float(sum(r["wall_s"] for r in rows))
        agg["terminated"] = any(r["terminated"] for r in rows)
        st = [r["status"] for r in rows]
        agg["status"] = "error" if "error" in st else ("terminated" if "terminated" in st
                                                       else "ok")
        agg["error"] = "; ".join(r["error"] for r in rows if r["error"])
        out.append(agg)
    return out


def _csv_value(v):
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return v


def write_csv(path: Path, rows: list[dict], columns) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: _csv_value(r.get(k, "")) for k in columns})


def _fmt(v, spec=".3f"):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return format(v, spec)
