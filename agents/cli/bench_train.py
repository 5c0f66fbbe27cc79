#!/usr/bin/env python
"""Training throughput with and without the start library, measured in one run.

Trains the same config twice from the same seed for ``--timesteps`` env steps
(:func:`agents.rl.training.train`; evaluations only at the start and the end, and their
wall time excluded): once with the config's continuous scenario draws, where every
episode starts from a new 60 s steady-start simulation, and once with the start
library (``randomize_points`` = ``--points``: the scenarios are M fixed points of the
same box, whose starts are computed on all cores before training and then come from
the cache).  Both run on a cold steady-start cache of their own (a temporary folder).  Prints the env steps per second of both trainings, their ratio, the cost
of computing the library and the training length from which it pays for itself.  The
library is shared by every later run of the same box (other seeds, tuning trials):
its cost is paid once per machine and code version.

Usage::

    python scripts/bench_train.py                      # residual PPO, 2 x 32,768 steps
    python scripts/bench_train.py --timesteps 16384 --points 128
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from agents.cli import common as _cli

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_CONFIG = Path("agents/hyperparams/ppo_residual_rock_floor.yml")  # under ROOT


def build_parser() -> argparse.ArgumentParser:
    from agents.cli.args import positive_int
    from agents.rl.training import seed_arg

    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter,
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=DEFAULT_CONFIG, metavar="PATH",
                    help="training config, relative to the working directory or the "
                         "repository (default: the residual PPO config, %(default)s)")
    ap.add_argument("--algo", default="ppo", choices=("ppo", "sac", "td3", "recurrent_ppo"),
                    help="algorithm (default ppo)")
    ap.add_argument("--timesteps", type=positive_int, default=32768, metavar="N",
                    help="env steps per training, at most 10,000,000 (default %(default)s)")
    ap.add_argument("--points", type=positive_int, default=256, metavar="M",
                    help="start-library size, at most 100,000 (default %(default)s)")
    ap.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1,
                    help="processes computing the library (default: the cores, %(default)s)")
    ap.add_argument("--seed", type=seed_arg, default=0,
                    help="seed of both trainings, 0 .. 2^32 - 1 (default 0)")
    return ap


def _train(cfg: dict, algo: str, seed: int, steps: int, out: Path):
    from agents.rl.training import train

    res = train(cfg, algo, seed, steps, out, progress=False, tensorboard=False)
    res.model.get_env().close()
    return res.steps, res.train_wall_s


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.timesteps > 10_000_000:
        ap.error(f"--timesteps must be at most 10,000,000, got {a.timesteps}")
    if a.points > 100_000:
        ap.error(f"--points must be at most 100,000, got {a.points}")
    if not a.config.is_file() and not a.config.is_absolute():
        a.config = ROOT / a.config
    from agents.rl.training import (ConfigError, check_config, env_kwargs, load_config,
                                    prefill_start_library, resolve_config, set_threads)

    set_threads(1, 1)  # train.py's defaults: one torch and one numba thread
    try:
        cfg = resolve_config(load_config(a.config), eval_freq=10 ** 9)
        check_config(cfg, a.algo)
    except (OSError, ValueError, ConfigError) as exc:
        ap.error(f"--config {a.config}: {exc}")
    if not env_kwargs(cfg).get("randomize"):
        ap.error(f"--config {a.config}: no randomize box, so there is no library to build")
    lib_cfg = resolve_config(cfg, randomize_points=a.points)
    with tempfile.TemporaryDirectory() as tmp:
        # a cold cache of its own: no start of an earlier run (the same seed draws the
        # same scenarios) may make the continuous training look cheap
        os.environ["DRILL_ENV_CACHE"] = str(Path(tmp) / "cache")
        steps_c, wall_c = _train(cfg, a.algo, a.seed, a.timesteps, Path(tmp) / "continuous")
        t0 = time.perf_counter()
        n_new = prefill_start_library(env_kwargs(lib_cfg), a.workers)
        lib_wall = time.perf_counter() - t0
        steps_l, wall_l = _train(lib_cfg, a.algo, a.seed, a.timesteps, Path(tmp) / "library")
    sps_c, sps_l = steps_c / wall_c, steps_l / wall_l
    saved = 1.0 / sps_c - 1.0 / sps_l  # wall seconds saved per env step
    print(f"\nTraining throughput, {a.algo.upper()} on {a.config.name}, seed {a.seed}, "
          f"{a.timesteps:,} env steps each (evaluation time excluded)\n")
    print(f"{'scenario draws':<44} {'env steps/s':>12} {'training s':>11}")
    print("-" * 69)
    print(f"{'continuous (a new 60 s start per episode)':<44} {sps_c:12,.0f} {wall_c:11.1f}")
    print(f"{f'start library, M = {a.points} points':<44} {sps_l:12,.0f} {wall_l:11.1f}")
    print("-" * 69)
    print(f"library / continuous:        {sps_l / sps_c:6.2f} x   (target >= 2 x)")
    print(f"library computed:            {n_new} new starts in {lib_wall:.1f} s on "
          f"{a.workers} processes ({a.points - n_new} already cached)")
    if saved > 0 and n_new:
        print(f"pays for itself after:       {lib_wall / saved:,.0f} env steps of one "
              f"training (then free for every later run of the box)")
    print()
    return 0


def entry() -> int:
    """The command line (``drill-env-bench-train``, ``python scripts/bench_train.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
