#!/usr/bin/env python3
"""Ray Tune hyperparameter search (ASHA) for the Stable-Baselines3 agents on
``DrillString-v0``; the best trial's config is written back as RL-Zoo style YAML.

Every trial is a training run of ``scripts/train.py`` (:func:`agents.rl.training.train`:
the same env, normalisation, seed and held-out evaluation) with the searched
hyperparameters replaced; it reports the mean held-out SI (BHA) of each evaluation
(``eval_si``, every ``--eval-freq`` env steps) and ASHA stops the trials that lag.
The search space is ``--space SPACE.yml`` (format in :mod:`agents.rl.tuning`) or the
algorithm's default.

Outputs in ``--out DIR`` (default ``runs/tune_<algo>``): ``best.yml`` (the config:
``python scripts/train.py --algo ALGO --config DIR/best.yml --seed S`` retrains the
best trial exactly), ``trials.csv`` (the searched values, last and best SI, env
steps and the SI curve of every trial) and ``ray/`` (Ray's experiment folder).

Examples (from the repository root; needs ``pip install -e .[rl,ray]``)::

    python scripts/tune.py --algo ppo --config agents/hyperparams/ppo.yml \\
        --samples 8 --timesteps 200000 --eval-freq 20000
    python scripts/tune.py --algo ppo --config agents/hyperparams/ppo.yml \\
        --space my_space.yml --address auto            # on a Ray cluster
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from agents.cli import common as _cli
from agents.rl import training, tuning  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def build_parser() -> argparse.ArgumentParser:
    from agents.cli.args import positive_float, positive_int

    ap = argparse.ArgumentParser(prog="tune.py", description=__doc__.split("\n\n")[0],
                                 formatter_class=_cli.RawDescriptionHelpFormatter)
    training.add_config_args(ap)  # --timesteps: of a trial that ASHA does not stop
    ap.add_argument("--space", type=Path, metavar="PATH",
                    help="search space YAML (default: the algorithm's, agents.rl.tuning."
                         "DEFAULT_SPACES)")
    ap.add_argument("--samples", type=positive_int, default=4,
                    help="trials to draw (default 4; each grid value is crossed with them)")
    ap.add_argument("--grace-steps", type=positive_int, metavar="N",
                    help="env steps before ASHA may stop a trial (default two evaluations)")
    ap.add_argument("--out", type=Path, metavar="DIR",
                    help="output folder (default runs/tune_<algo>)")
    ap.add_argument("--address", metavar="ADDR",
                    help="Ray cluster address (default: a local Ray instance)")
    ap.add_argument("--cpus-per-trial", type=positive_float, default=1.0,
                    help="Ray CPUs reserved per trial (default 1)")
    ap.add_argument("--quiet", action="store_true", help="no Tune progress table")
    return ap


def main(argv=None) -> int:
    from agents.sweep import SweepError, import_ray

    argv = list(sys.argv[1:] if argv is None else argv)  # for best.yml's header
    ap = build_parser()
    a = ap.parse_args(argv)
    try:
        import_ray()
    except SweepError as exc:
        ap.error(str(exc))
    cfg, timesteps = training.config_from_args(ap, a)
    if a.samples > 10_000:
        ap.error(f"--samples must be in [1, 10000], got {a.samples}")
    _cli.check_number(ap, "--cpus-per-trial", a.cpus_per_trial, 0.0, 1024.0, lo_open=True)
    try:
        if a.space is not None:
            from agents.documents import read_document

            space = read_document(a.space, "search space", error=tuning.SpaceError)
        else:
            space = tuning.DEFAULT_SPACES[a.algo]
        space = tuning.check_space(space, a.algo)
    except (OSError, ValueError, ImportError) as exc:
        ap.error(str(exc))
    out = a.out or ROOT / "runs" / f"tune_{a.algo}"
    _cli.check_outputs(ap, ("--out", out, "dir"), ("--out", out / "best.yml", "file"),
                       ("--out", out / "trials.csv", "file"))
    print(f"tuning {a.algo.upper()}: {a.samples} sample(s) of "
          + ", ".join(space) + f"; {timesteps} env steps per full trial, eval every "
          f"{cfg['eval']['freq']} on " + ", ".join(map(str, cfg["eval"]["scenarios"]))
          + f"; output {out}", flush=True)
    summary = tuning.tune(cfg, a.algo, space, timesteps, seed=a.seed, samples=a.samples,
                          grace_steps=a.grace_steps, out=out, address=a.address,
                          threads=a.threads, numba_threads=a.numba_threads,
                          cpus_per_trial=a.cpus_per_trial,
                          verbose=0 if a.quiet else 1)
    with _cli.writing("--out", out / "best.yml"):
        best_yml = tuning.write_best_yaml(summary, out / "best.yml", a.algo, argv, a.seed)
    with _cli.writing("--out", out / "trials.csv"):
        trials_csv = tuning.write_trials_csv(summary, out / "trials.csv")
    for t in sorted(summary.trials, key=lambda t: t["eval_si"]):
        print(f"  trial {t['trial']}: eval SI {t['eval_si']:.4f} at {t['env_steps']} env "
              "steps; " + ", ".join(f"{k}={t[k]!r}" for k in space) + f" [{t['status']}]")
    b = summary.best
    print(f"best: trial {b['trial']}, eval SI {b['eval_si']:.4f}; wrote {best_yml}, "
          f"{trials_csv}")
    return 0


def entry() -> int:
    """The command line (``drill-env-tune``, ``python scripts/tune.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
