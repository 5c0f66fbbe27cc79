#!/usr/bin/env python3
"""Write Minari offline-RL datasets of controller episodes on ``DrillString-v1``.

One dataset per controller, ``drill_env/DrillString-v1/<controller>-v0`` under ``--out``
(Minari's dataset root: load them with ``MINARI_DATASETS_PATH=OUT`` and
``minari.load_dataset(id)``).  Each episode starts from ``reset(seed=s)``, which draws
the start and the scenario from the training box of
``agents/hyperparams/ppo_residual_rock.yml``; the dataset's metadata names the env spec,
the controller and its keyword arguments, the seeds, the project version, the git
commit and the physics hash (:mod:`agents.rl.datasets`).  ``--check`` replays every
written dataset (the recovered env, the recorded seeds and actions) and fails unless
the rewards are the recorded ones bit for bit.

Needs Minari (``pip install -e ".[offline]"``).  Example::

    python scripts/datasets.py --out datasets --episodes 20 --check

Exit status 2 with a one-line message on a bad argument (an unknown controller, an
output that cannot be written, Minari missing); 1 when ``--check`` finds a replay that
differs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agents.cli import common as _cli
from agents.rl.datasets import DEFAULT_CONTROLLERS


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter, prog="datasets.py",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, metavar="DIR",
                    help="the Minari dataset root to write into (a dataset of the same id "
                         "there is replaced)")
    ap.add_argument("--controllers", nargs="+", default=list(DEFAULT_CONTROLLERS),
                    metavar="NAME", help="registered controllers or shipped policies")
    ap.add_argument("--episodes", type=int, default=10, help="episodes per controller")
    ap.add_argument("--seed", type=int, default=0,
                    help="the first episode's seed; episode i has seed SEED + i")
    ap.add_argument("--episode-s", type=float, default=20.0,
                    help="episode length [s], the training episodes' (default: 20)")
    ap.add_argument("--check", action="store_true",
                    help="replay each dataset after writing it and fail unless the "
                         "rewards match bit for bit")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    _cli.check_outputs(ap, ("--out", a.out, "dir"))
    n = _cli.check_count(ap, "--episodes", a.episodes, 1, 100_000)
    seed = _cli.check_count(ap, "--seed", a.seed, 0, 2**32 - 1 - n)
    episode_s = _cli.check_number(ap, "--episode-s", a.episode_s, 0.5, 3600.0)
    try:
        import minari  # noqa: F401
    except ImportError:
        return _cli.fail('Minari is not installed: pip install -e ".[offline]"', "datasets.py")
    from agents.rl import datasets as ds

    try:
        ds.ensure_registered(a.controllers)
    except KeyError as exc:
        ap.error(f"--controllers: {exc.args[0]}")
    seeds = list(range(seed, seed + n))
    bad = 0
    for name in a.controllers:
        def progress(ep, name=name):
            print(f"{name}: seed {ep.seed}: {len(ep.rewards)} steps, return "
                  f"{ep.rewards.sum():.4f}, {ep.wall_s:.2f} s", flush=True)

        data = ds.build_dataset(name, a.out, seeds, episode_s=episode_s, progress=progress)
        size = sum(f.stat().st_size for f in Path(data.storage.data_path).rglob("*")
                   if f.is_file())
        print(f"wrote {data.spec.dataset_id}: {data.total_episodes} episodes, "
              f"{data.total_steps} steps, {size / 1e6:.2f} MB in {data.storage.data_path}")
        if a.check:
            checks = ds.replay(data)
            worst = max(c.max_abs_diff for c in checks)
            bad += worst != 0.0
            print(f"replay {data.spec.dataset_id}: "
                  + ("rewards identical bit for bit" if worst == 0.0 else
                     f"rewards differ by up to {worst:.3g}"), flush=True)
    return 1 if bad else 0


def entry() -> int:
    """The command line (``drill-env-datasets``, ``python scripts/datasets.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
