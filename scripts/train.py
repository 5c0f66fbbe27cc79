#!/usr/bin/env python3
"""Train a Stable-Baselines3 agent (PPO, SAC, TD3; or sb3-contrib's RecurrentPPO for
the surface-only observations) on ``DrillString-v0``.

The training env is the native batched vector env (:class:`agents.sb3.DrillVecEnv` over
:class:`drill_env.vector_env.DrillStringVectorEnv`) with the config's ``env_kwargs``
and domain randomisation (``randomize``, drawn at every reset from each row's seeded
RNG), wrapped in ``VecMonitor`` and ``VecNormalize`` (saved with the model).  An
evaluation callback runs the current policy, deterministically, through
:func:`agents.runner.run_episode` on scalar envs of the held-out scenarios of the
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
import csv
import json
import math
import shlex
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

ENV_ID = "DrillString-v0"
#: config keys that are not keyword arguments of the algorithm
META_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "env_kwargs", "randomize",
             "eval", "checkpoint_freq", "noise_type", "noise_std")
ALGO_CHOICES = ("ppo", "sac", "td3", "recurrent_ppo")
DEFAULT_EVAL = {"freq": 50000, "episode_s": 20.0, "n_episodes": 1,
                "scenarios": ["critical", "hard_rock"]}


# -- config ------------------------------------------------------------------------------
def load_config(path) -> dict:
    import yaml

    with open(path) as f:
        doc = yaml.safe_load(f)
    if not isinstance(doc, dict) or ENV_ID not in doc:
        raise ValueError(f"{path}: expected a top-level {ENV_ID!r} mapping")
    cfg = dict(doc[ENV_ID])
    if "policy" not in cfg:
        raise ValueError(f"{path}: {ENV_ID}.policy is required")
    return cfg


def eval_scenarios(spec) -> list[tuple[str, dict]]:
    """``[(name, reset options)]`` of the eval block's ``scenarios``: benchmark suite
    names, or ``key=val,...`` strings parsed by the benchmark's ``parse_scenario``
    (unset keys: the critical point's values)."""
    from agents import bench

    out, taken = [], set()
    for s in spec:
        s = str(s)
        if "=" in s:
            opts = bench.parse_scenario(s)
            name, full = bench.scenario_name(opts), dict(bench.CRITICAL, **opts)
        elif s in bench.SUITE:
            name, full = s, dict(bench.SUITE[s][0])
        else:
            raise ValueError(f"eval scenario {s!r}: not a suite name "
                             f"({', '.join(bench.SUITE)}) nor key=val,...")
        if name in taken:
            raise ValueError(f"eval scenario {name!r} given twice")
        taken.add(name)
        out.append((name, full))
    return out


def _schedule(v):
    """``lin_3e-4`` -> a linear schedule (RL-Zoo style); numbers unchanged."""
    if isinstance(v, str) and v.startswith("lin_"):
        from stable_baselines3.common.utils import LinearSchedule

        v0 = float(v[4:])
        return LinearSchedule(v0, 0.0, 1.0)
    return float(v) if isinstance(v, str) else v


def algo_kwargs(cfg: dict, algo: str, n_actions: int) -> dict:
    import torch.nn as nn

    kw = {k: v for k, v in cfg.items() if k not in META_KEYS}
    for k in ("learning_rate", "clip_range"):
        if k in kw:
            kw[k] = _schedule(kw[k])
    pk = dict(kw.pop("policy_kwargs", None) or {})
    if "activation_fn" in pk:
        acts = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
        pk["activation_fn"] = acts[str(pk["activation_fn"]).lower()]
    if pk:
        kw["policy_kwargs"] = pk
    if cfg.get("noise_type"):
        from stable_baselines3.common.noise import (NormalActionNoise,
                                                    OrnsteinUhlenbeckActionNoise)

        std = float(cfg.get("noise_std", 0.1)) * np.ones(n_actions)
        cls = {"normal": NormalActionNoise,
               "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise}[cfg["noise_type"]]
        kw["action_noise"] = cls(mean=np.zeros(n_actions), sigma=std)
    return kw


def env_kwargs(cfg: dict) -> dict:
    kw = dict(cfg.get("env_kwargs") or {})
    rnd = cfg.get("randomize") or {}
    if rnd:
        kw["randomize"] = {k: tuple(v) for k, v in rnd.items()}
    return kw


def check_held_out(train_kw: dict, scenarios) -> None:
    """Reject an eval scenario that training sees every episode: with no
    randomisation and the steady start, one equal to the fixed training scenario."""
    import inspect

    from drill_env.env import DrillStringEnv

    if train_kw.get("randomize") or train_kw.get("start", "steady") != "steady":
        return
    params = inspect.signature(DrillStringEnv.__init__).parameters
    for name, opts in scenarios:
        if all(train_kw.get(k, params[k].default) == v for k, v in opts.items()):
            raise ValueError(f"eval scenario {name!r} is the training scenario itself; "
                             "held-out scenarios must differ from what training sees")


# -- callbacks ---------------------------------------------------------------------------
def make_callbacks(args, model_dir: Path, scen, eval_cfg, train_kw, algo, t_start):
    from stable_baselines3.common.callbacks import BaseCallback

    from agents.runner import run_episode
    from agents.sb3 import ObsNormalizer, SB3Policy

    import gymnasium as gym

    import drill_env  # noqa: F401
    from drill_env.env import DEFAULT_CONTROL_DT

    obs_mode = train_kw.get("obs", "full")
    action_set = train_kw.get("action_set", "full")
    ep_s = float(eval_cfg["episode_s"])
    cdt = float(train_kw.get("control_dt", DEFAULT_CONTROL_DT))
    fixed = {k: v for k, v in train_kw.items()
             if k in ("control_dt", "alpha", "reward_velocity", "actuator_tau",
                      "actuator_rate", "obs_clip", "charge_remaining")}

    class SIEval(BaseCallback):
        """Every ``freq`` env steps: SI of the deterministic policy on the held-out
        scenarios (scalar envs, :func:`run_episode`), logged and written to eval.csv;
        saves ``best.*``; prints the training throughput."""

        def __init__(self):
            super().__init__()
            self.freq = int(eval_cfg["freq"])
            self.next = self.freq
            self.eval_wall = 0.0
            self.rows = []
            self.best = math.inf
            self.envs = {}

        def _env(self, name, opts):
            if name not in self.envs:
                self.envs[name] = gym.make(
                    ENV_ID, obs=obs_mode, action_set=action_set, episode_s=ep_s,
                    max_episode_steps=max(1, int(round(ep_s / cdt))), **fixed, **opts)
            return self.envs[name]

        def evaluate(self):
            t0 = time.perf_counter()
            vn = self.model.get_vec_normalize_env()
            norm = ObsNormalizer.from_vecnormalize(vn) if vn is not None \
                else ObsNormalizer.identity()
            si = {}
            for name, opts in scen:
                env = self._env(name, opts)
                vals = []
                for k in range(int(eval_cfg["n_episodes"])):
                    env.reset(seed=k)
                    pol = SB3Policy(env, model=self.model, normalizer=norm, name=algo)
                    vals.append(run_episode(env, pol, seed=k).metrics["si_bha"])
                si[name] = float(np.mean(vals))
            mean = float(np.mean(list(si.values())))
            self.eval_wall += time.perf_counter() - t0
            wall = time.perf_counter() - t_start
            train_wall = wall - self.eval_wall
            row = {"env_steps": int(self.num_timesteps), "wall_s": wall,
                   "train_wall_s": train_wall, "mean_si": mean,
                   **{f"si_{k}": v for k, v in si.items()}}
            self.rows.append(row)
            self.logger.record("eval/mean_si", mean)
            for k, v in si.items():
                self.logger.record(f"eval/si_{k}", v)
            self.logger.record("eval/train_wall_s", train_wall)
            sps = self.num_timesteps / max(train_wall, 1e-9)
            self.logger.record("time/env_steps_per_s", sps)
            self.logger.dump(self.num_timesteps)
            print(f"[eval] {self.num_timesteps} env steps, {wall:.0f} s wall "
                  f"({train_wall:.0f} s training, {sps:.0f} env steps/s): mean SI "
                  f"{mean:.4f} (" + ", ".join(f"{k} {v:.4f}" for k, v in si.items()) + ")",
                  flush=True)
            if mean < self.best:
                self.best = mean
                save_model(self.model, model_dir / "best", algo, obs_mode, action_set,
                           {"eval_mean_si": mean, "env_steps": int(self.num_timesteps)})
            return mean

        def _on_training_start(self) -> None:
            self.evaluate()  # the untrained policy: the curve's first point

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next:
                while self.next <= self.num_timesteps:
                    self.next += self.freq
                self.evaluate()
            return True

        def _on_training_end(self) -> None:
            if not self.rows or self.rows[-1]["env_steps"] != self.num_timesteps:
                self.evaluate()
            for e in self.envs.values():
                e.close()

    return SIEval


def save_model(model, stem: Path, algo, obs_mode, action_set, meta=None) -> Path:
    from agents.sb3 import vecnormalize_path, write_sidecar

    zp = stem.with_suffix(".zip")
    model.save(str(zp))
    vn = model.get_vec_normalize_env()
    if vn is not None:
        vn.save(str(vecnormalize_path(zp)))
    write_sidecar(zp, obs=obs_mode, action_set=action_set, algo=algo, **(meta or {}))
    return zp


def write_eval_csv(rows, path: Path) -> None:
    if not rows:
        return
    cols = list(rows[0])
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)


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
    axs[0].set_ylabel("SI (BHA) on held-out scenarios")
    axs[1].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- main --------------------------------------------------------------------------------
def _pos_int(text):
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def build_parser():
    ap = argparse.ArgumentParser(prog="train.py", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--algo", required=True, choices=ALGO_CHOICES,
                    help="recurrent_ppo (sb3-contrib RecurrentPPO, for obs=surface) needs "
                         "pip install sb3-contrib")
    ap.add_argument("--config", required=True, type=Path, metavar="PATH",
                    help="RL-Zoo style YAML (agents/hyperparams/<algo>.yml)")
    ap.add_argument("--timesteps", type=_pos_int, metavar="N",
                    help="env steps (default: the config's n_timesteps)")
    ap.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    ap.add_argument("--out", type=Path, metavar="DIR",
                    help="output folder (default runs/<algo>_seed<S>)")
    ap.add_argument("--eval-freq", type=_pos_int, metavar="N",
                    help="evaluate every N env steps (default: the config's eval.freq)")
    ap.add_argument("--n-envs", type=_pos_int, metavar="N",
                    help="parallel rigs (default: the config's n_envs)")
    ap.add_argument("--episode-s", type=float, metavar="S",
                    help="override env_kwargs.episode_s (and eval.episode_s)")
    ap.add_argument("--threads", type=_pos_int, default=1,
                    help="torch threads (default 1: two were ~12x slower on 2 cores)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        cfg = load_config(a.config)
    except (OSError, ValueError) as exc:
        ap.error(str(exc))
    if a.n_envs:
        cfg["n_envs"] = a.n_envs
    if a.episode_s:
        cfg.setdefault("env_kwargs", {})["episode_s"] = a.episode_s
    ev = dict(DEFAULT_EVAL, **(cfg.get("eval") or {}))
    if a.eval_freq:
        ev["freq"] = a.eval_freq
    if a.episode_s:
        ev["episode_s"] = a.episode_s
    cfg["eval"] = ev
    timesteps = int(a.timesteps or float(cfg.get("n_timesteps", 1e5)))
    out = a.out or ROOT / "runs" / f"{a.algo}_seed{a.seed}"
    try:
        scen = eval_scenarios(ev["scenarios"])
        train_kw = env_kwargs(cfg)
        check_held_out(train_kw, scen)
    except (ValueError, argparse.ArgumentTypeError) as exc:
        ap.error(str(exc))

    import torch

    torch.set_num_threads(a.threads)
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.sb3 import DrillVecEnv, _algos

    algos = _algos()
    if a.algo not in algos:
        ap.error(f"--algo {a.algo} needs sb3-contrib (pip install sb3-contrib)")

    out.mkdir(parents=True, exist_ok=True)
    (out / "config.yml").write_text(
        "# " + shlex.join(["python", "scripts/train.py", *argv]) + "\n"
        + json.dumps({ENV_ID: dict(cfg, n_timesteps=timesteps)}, indent=2, default=str) + "\n")
    set_random_seed(a.seed)
    n_envs = int(cfg.get("n_envs", 1))
    venv = DrillVecEnv(n_envs, **train_kw)
    venv = VecMonitor(venv)
    norm = cfg.get("normalize", False)
    norm_kw = dict(norm) if isinstance(norm, dict) else ({} if norm else None)
    if norm_kw is not None:
        venv = VecNormalize(venv, **norm_kw)

    tb = None
    try:
        import tensorboard  # noqa: F401

        tb = str(out / "tb")
    except ImportError:
        print("note: tensorboard is not installed -- no TensorBoard logs "
              "(pip install tensorboard)", flush=True)
    progress = not a.no_progress
    if progress:
        try:
            import rich  # noqa: F401
            import tqdm  # noqa: F401
        except ImportError:
            print("note: the progress bar needs tqdm and rich (pip install rich)", flush=True)
            progress = False

    algo_cls = algos[a.algo]
    n_act = int(np.prod(venv.action_space.shape))
    kw = algo_kwargs(cfg, a.algo, n_act)
    model = algo_cls(cfg["policy"], venv, seed=a.seed, verbose=0, tensorboard_log=tb,
                     device="cpu", **kw)
    t_start = time.perf_counter()
    SIEval = make_callbacks(a, out, scen, ev, train_kw, a.algo, t_start)
    ev_cb = SIEval()
    cbs = [ev_cb]
    ck = int(cfg.get("checkpoint_freq", 0) or 0)
    if ck > 0:
        cbs.append(CheckpointCallback(save_freq=max(ck // n_envs, 1),
                                      save_path=str(out / "checkpoints"), name_prefix=a.algo,
                                      save_vecnormalize=True))
    print(f"training {a.algo.upper()} for {timesteps} env steps on {n_envs} rigs "
          f"(seed {a.seed}); eval every {ev['freq']} steps on "
          + ", ".join(n for n, _ in scen) + f"; output {out}", flush=True)
    import warnings

    warnings.filterwarnings("ignore", message="rich is experimental")  # SB3's progress bar
    model.learn(total_timesteps=timesteps, callback=CallbackList(cbs),
                progress_bar=progress, tb_log_name=a.algo)
    wall = time.perf_counter() - t_start
    train_wall = wall - ev_cb.eval_wall
    steps = int(model.num_timesteps)
    sps = steps / max(train_wall, 1e-9)
    obs_mode = train_kw.get("obs", "full")
    zp = save_model(model, out / a.algo, a.algo, obs_mode, train_kw.get("action_set", "full"),
                    {"env_steps": steps, "train_wall_s": round(train_wall, 1),
                     "seed": a.seed, "config": str(a.config),
                     "eval_mean_si": ev_cb.rows[-1]["mean_si"] if ev_cb.rows else None})
    write_eval_csv(ev_cb.rows, out / "eval.csv")
    if ev_cb.rows:
        plot_curves(ev_cb.rows, out / "learning_curve.png",
                    f"{a.algo.upper()} seed {a.seed}: eval SI on held-out scenarios")
    venv.close()
    print(f"done: {steps} env steps in {wall:.1f} s ({train_wall:.1f} s training, "
          f"{sps:.0f} env steps/s during training); model {zp}", flush=True)
    print(f"final eval mean SI {ev_cb.rows[-1]['mean_si']:.4f}; best {ev_cb.best:.4f}; "
          f"curves {out / 'learning_curve.png'}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
