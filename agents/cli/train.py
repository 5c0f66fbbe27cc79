#!/usr/bin/env python3
"""Train a Stable-Baselines3 agent (PPO, SAC, TD3; or sb3-contrib's RecurrentPPO for
the surface-only observations) on ``DrillString-v0``.

The training env is the native batched vector env (:class:`agents.rl.sb3.DrillVecEnv` over
:class:`drill_env.envs.vector.DrillStringVectorEnv`) with the config's ``env_kwargs``
and domain randomisation (``randomize``, drawn at every reset from each row's seeded
RNG; the rows' seeds are ``agents.rl.training.training_row_seeds(--seed, n_envs)``,
independent streams for every training seed, recorded as ``row_seeds`` in the sidecar),
wrapped in ``VecMonitor`` and ``VecNormalize`` (saved with the model).  An
evaluation callback runs the current policy, deterministically, through
:func:`agents.controllers.runner.run_episode` on scalar envs of the eval scenarios (checkpoint selection) of the
config's ``eval`` block (benchmark suite names or ``key=val,...`` as the benchmark's
``--scenario``; each started from its cached steady state -- fully developed
stick-slip -- which the equilibrium-start training episodes never see), and logs the
mean SI (BHA) versus env steps and wall time.

Outputs in ``--out DIR`` (default ``runs/<algo>_seed<S>``):

* ``<algo>.zip`` + ``<algo>.vecnormalize.pkl`` + ``<algo>.json`` -- the final model, its
  normalisation statistics and the registry sidecar (copy all three to
  ``agents/policies/NAME.*`` to ship it); ``best.*`` -- the lowest eval SI so far;
* ``checkpoints/`` -- periodic checkpoints ``<algo>_<N>_steps.zip`` with their statistics
  ``<algo>_vecnormalize_<N>_steps.pkl`` (SB3's names: evaluate one with
  ``scripts/evaluate.py CKPT.zip --vecnormalize CKPT_STATS.pkl``);
* ``eval.csv`` -- env steps, wall time, training wall time, mean SI and SI per
  scenario at every evaluation; ``learning_curve.png`` -- eval SI versus env steps
  and versus training wall time;
* ``tb/`` -- TensorBoard logs (if ``tensorboard`` is installed, else a note);
* ``config.yml`` -- the resolved config and the command line.

Runs are deterministic given ``--seed`` (one torch thread, seeded envs and eval).

Example::

    python scripts/train.py --algo ppo --config agents/hyperparams/ppo.yml --seed 0
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import shlex
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# the config and training machinery lives in agents.rl.training (shared with tune.py);
# re-exported here for the scripts and tests that read it from train.py
from agents.cli import common as _cli
from agents.rl.training import (ALGO_CHOICES, DEFAULT_EVAL, ENV_ID, META_KEYS, add_config_args,
                                algo_kwargs, check_held_out, config_from_args, env_kwargs,
                                eval_scenarios, load_config, make_callbacks, policy_obs_mode,
                                resolve_config, save_model, train)


class EvalCsv:
    """``eval.csv`` written as the evaluations come (``write(row)``, the callback's
    ``on_eval``): an interrupted or failed training keeps the rows done.  The columns
    are the first row's (``env_steps, wall_s, train_wall_s, mean_si, si_<scenario>``)."""

    def __init__(self, path: Path):
        self.path, self._out = Path(path), None

    def write(self, row: dict) -> None:
        if self._out is None:
            self._out = _cli.RowWriter("--out", self.path, list(row)).__enter__()
        self._out.write(row)

    def close(self) -> None:
        if self._out is not None:
            self._out.__exit__(None, None, None)
            self._out = None


def plot_curves(rows, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    steps = [r["env_steps"] for r in rows]
    wall = [r["train_wall_s"] for r in rows]
    keys = [k for k in rows[0] if k.startswith("si_")]
    for ax, x, lab in ((axs[0], steps, "env steps"), (axs[1], wall, "training wall time [s]")):
        for k in keys:
            ax.plot(x, [r[k] for r in rows], ".-", lw=0.8, alpha=0.6, label=k[3:])
        ax.plot(x, [r["mean_si"] for r in rows], "k.-", lw=2, label="mean")
        ax.set_xlabel(lab)
        ax.grid(alpha=0.3)
    axs[0].set_ylabel("SI (BHA) on the eval scenarios")
    axs[1].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- main --------------------------------------------------------------------------------
def build_parser():
    ap = argparse.ArgumentParser(prog="train.py", description=__doc__.split("\n\n")[0],
                                 formatter_class=_cli.RawDescriptionHelpFormatter)
    add_config_args(ap)
    ap.add_argument("--out", type=Path, metavar="DIR",
                    help="output folder (default runs/<algo>_seed<S>)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    argv = list(sys.argv[1:] if argv is None else argv)
    cfg, timesteps = config_from_args(ap, a)
    out = a.out or ROOT / "runs" / f"{a.algo}_seed{a.seed}"
    _cli.check_outputs(ap, ("--out", out, "dir"), *(("--out", out / f, "file") for f in (
        "config.yml", "eval.csv", "learning_curve.png")))

    from agents.rl.training import set_threads

    set_threads(a.threads, a.numba_threads)  # counts checked by config_from_args
    from agents.rl.sb3 import _algos

    if a.algo not in _algos():
        ap.error(f"--algo {a.algo} needs sb3-contrib (pip install sb3-contrib)")

    _cli.write_text("--out", out / "config.yml",
        "# " + shlex.join(["python", "scripts/train.py", *argv]) + "\n"
        + json.dumps({ENV_ID: dict(cfg, n_timesteps=timesteps)}, indent=2, default=str) + "\n")
    progress = not a.no_progress
    if progress:
        try:
            import rich  # noqa: F401
            import tqdm  # noqa: F401
        except ImportError:
            print("note: the progress bar needs tqdm and rich (pip install rich)", flush=True)
            progress = False

    eval_csv = EvalCsv(out / "eval.csv")  # each evaluation's row as it completes
    try:
        res = train(cfg, a.algo, a.seed, timesteps, out, progress=progress,
                    on_eval=eval_csv.write)
    finally:
        eval_csv.close()
    model, ev_cb = res.model, res.callback
    steps, wall, train_wall = res.steps, res.wall_s, res.train_wall_s
    sps = steps / max(train_wall, 1e-9)
    train_kw = env_kwargs(cfg)
    zp = save_model(model, out / a.algo, a.algo, policy_obs_mode(train_kw),
                    train_kw.get("action_set", "full"),
                    {"env_steps": steps, "train_wall_s": round(train_wall, 1),
                     "seed": a.seed, "row_seeds": res.row_seeds, "config": str(a.config),
                     "eval_mean_si": ev_cb.rows[-1]["mean_si"] if ev_cb.rows else None},
                    residual=res.residual)
    if ev_cb.rows:
        with _cli.writing("--out", out / "learning_curve.png"):
            plot_curves(ev_cb.rows, out / "learning_curve.png",
                        f"{a.algo.upper()} seed {a.seed}: eval SI (scenarios never trained on)")
    model.get_env().close()
    print(f"done: {steps} env steps in {wall:.1f} s ({train_wall:.1f} s training, "
          f"{sps:.0f} env steps/s during training); model {zp}", flush=True)
    print(f"final eval mean SI {ev_cb.rows[-1]['mean_si']:.4f}; best {ev_cb.best:.4f}; "
          f"curves {out / 'learning_curve.png'}", flush=True)
    return 0


def entry() -> int:
    """The command line (``drill-env-train``, ``python scripts/train.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
