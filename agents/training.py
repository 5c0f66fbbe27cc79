"""Training machinery shared by ``scripts/train.py`` and ``scripts/tune.py``: RL-Zoo
style configs, the training env, the model, the evaluation callback (SI on the eval
scenarios) and one whole training run (:func:`train`).

A config is the ``DrillString-v0`` mapping of a YAML file like
``agents/hyperparams/ppo.yml``: the algorithm's keyword arguments plus the
:data:`META_KEYS` (``n_envs``, ``policy``, ``normalize``, ``env_kwargs``,
``randomize``, ``eval``, ...).  The training env is :class:`agents.sb3.DrillVecEnv`
over the native batched env, in ``VecMonitor`` and (``normalize``) ``VecNormalize``;
the evaluation runs the deterministic policy through
:func:`agents.runner.run_episode` on scalar envs of the eval scenarios, so its SI is
the benchmark's.  The eval scenarios are never trained on but pick the best checkpoint,
so they are not a test set: the benchmark's is ``agents.bench.HELD_OUT``.  Runs are
deterministic given the seed (one torch thread).

Stable-Baselines3 and torch are imported inside the functions: importing this module
is cheap.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Callable

import numpy as np

__all__ = ["ENV_ID", "META_KEYS", "ALGO_CHOICES", "DEFAULT_EVAL", "load_config",
           "resolve_config", "eval_scenarios", "algo_kwargs", "env_kwargs",
           "check_held_out", "add_config_args", "config_from_args", "make_callbacks",
           "save_model", "train", "TrainResult", "reward_floor", "RewardFloor"]

ENV_ID = "DrillString-v0"
#: config keys that are not keyword arguments of the algorithm
META_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "env_kwargs", "randomize",
             "eval", "checkpoint_freq", "noise_type", "noise_std", "residual",
             "reward_floor")
ALGO_CHOICES = ("ppo", "sac", "td3", "recurrent_ppo")
DEFAULT_EVAL = {"freq": 50000, "episode_s": 20.0, "n_episodes": 1,
                "scenarios": ["critical", "hard_rock"]}


# -- reward floor ------------------------------------------------------------------------
def reward_floor(value) -> float | None:
    """A config's ``reward_floor`` validated: a finite number < 0, or ``None`` (absent)."""
    if value is None:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"reward_floor must be a negative number, got {value!r}") from None
    if not (math.isfinite(v) and v < 0.0):
        raise ValueError(f"reward_floor must be a finite number < 0, got {value!r}")
    return v


def RewardFloor(venv, floor: float):
    """``venv`` with every step reward raised to at least ``floor`` (training only).

    The env's reward is minus the control-period mean of the SI integrand, so an
    episode returns ``-N SI^2``: across a wide randomisation box one bouncing rig (SI
    15-50 at a 4 mm/s set-point) returns 10^2-10^3 times a typical episode, sets
    ``VecNormalize``'s return scale by itself and leaves the value function unable to
    fit (negative explained variance).  A floor of, e.g., -4 (an integrand of 4: an SI
    of 2 over that step) keeps such steps the worst the policy can see without letting
    them swamp the batch.  Wraps ``VecMonitor`` (outside it), so the logged
    episode returns stay the env's; evaluation always uses the true SI.
    """
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class _Floor(VecEnvWrapper):
        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            obs, rew, done, info = self.venv.step_wait()
            return obs, np.maximum(rew, floor), done, info

    return _Floor(venv)


# -- config ------------------------------------------------------------------------------
def load_config(path) -> dict:
    """The ``DrillString-v0`` mapping of an RL-Zoo style YAML file."""
    import yaml

    with open(path) as f:
        doc = yaml.safe_load(f)
    if not isinstance(doc, dict) or ENV_ID not in doc:
        raise ValueError(f"{path}: expected a top-level {ENV_ID!r} mapping")
    cfg = dict(doc[ENV_ID])
    if "policy" not in cfg:
        raise ValueError(f"{path}: {ENV_ID}.policy is required")
    return cfg


def resolve_config(cfg: dict, n_envs: int | None = None, episode_s: float | None = None,
                   eval_freq: int | None = None) -> dict:
    """A copy of ``cfg`` with the command-line overrides and the ``eval`` block
    completed from :data:`DEFAULT_EVAL` (``episode_s`` [s] sets both the training
    and the evaluation episodes)."""
    cfg = dict(cfg)
    reward_floor(cfg.get("reward_floor"))  # a bad value fails here, before training
    if n_envs:
        cfg["n_envs"] = n_envs
    if episode_s:
        cfg["env_kwargs"] = dict(cfg.get("env_kwargs") or {}, episode_s=episode_s)
    ev = dict(DEFAULT_EVAL, **(cfg.get("eval") or {}))
    if eval_freq:
        ev["freq"] = eval_freq
    if episode_s:
        ev["episode_s"] = episode_s
    cfg["eval"] = ev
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
        if any(full == dict(bench.CRITICAL, **h) for h in bench.HELD_OUT):
            raise ValueError(f"eval scenario {name!r} is one of the benchmark's held-out "
                             "scenarios (agents.bench.HELD_OUT); checkpoint selection "
                             "must not see them")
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
    """The algorithm's keyword arguments of ``cfg`` (schedules, activation and action
    noise objects built)."""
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
    """The training env's constructor arguments (``env_kwargs`` + ``randomize``)."""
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


# -- command line ------------------------------------------------------------------------
def _steps(text: str) -> int:
    """A positive whole number of env steps (``2e5`` allowed)."""
    import argparse

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and v >= 1 and v == int(v)):
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text}")
    return int(v)


def add_config_args(ap) -> None:
    """The options of ``train.py`` and ``tune.py`` that pick and override a config:
    ``--algo --config --timesteps --eval-freq --n-envs --episode-s --seed
    --threads``."""
    from agents.bench import positive_float, positive_int

    ap.add_argument("--algo", required=True, choices=ALGO_CHOICES,
                    help="recurrent_ppo (sb3-contrib RecurrentPPO, for obs=surface) needs "
                         "pip install sb3-contrib")
    ap.add_argument("--config", required=True, type=Path, metavar="PATH",
                    help="RL-Zoo style YAML (agents/hyperparams/<algo>.yml)")
    ap.add_argument("--timesteps", type=_steps, metavar="N",
                    help="env steps (default: the config's n_timesteps)")
    ap.add_argument("--eval-freq", type=_steps, metavar="N",
                    help="evaluate every N env steps (default: the config's eval.freq)")
    ap.add_argument("--n-envs", type=positive_int, metavar="N",
                    help="parallel rigs (default: the config's n_envs)")
    ap.add_argument("--episode-s", type=positive_float, metavar="S",
                    help="override env_kwargs.episode_s (and eval.episode_s) [s]")
    ap.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    ap.add_argument("--threads", type=positive_int, default=1,
                    help="torch threads (default 1: two were ~12x slower on 2 cores)")


def config_from_args(ap, a) -> tuple[dict, int]:
    """The resolved config of the :func:`add_config_args` options and its env steps;
    a bad file or eval block is an argparse error (exit status 2)."""
    import argparse

    try:
        cfg = resolve_config(load_config(a.config), a.n_envs, a.episode_s, a.eval_freq)
        check_held_out(env_kwargs(cfg), eval_scenarios(cfg["eval"]["scenarios"]))
    except (OSError, ValueError, argparse.ArgumentTypeError) as exc:
        ap.error(str(exc))
    return cfg, int(a.timesteps or float(cfg.get("n_timesteps", 1e5)))


# -- callbacks ---------------------------------------------------------------------------
def make_callbacks(model_dir: Path, scen, eval_cfg, train_kw, algo, t_start,
                   on_eval: Callable[[dict], None] | None = None, residual=None):
    """The class of the eval-scenario SI callback (SB3 ``BaseCallback``).

    Every ``eval_cfg["freq"]`` env steps (and at the start and the end) it runs the
    deterministic policy on the scenarios ``scen`` (``eval_cfg["n_episodes"]`` seeds
    each, ``eval_cfg["episode_s"]`` [s]), logs the mean SI (BHA), keeps the rows
    (``env_steps, wall_s, train_wall_s, mean_si, si_<scenario>...``) in ``.rows``,
    saves ``model_dir/best.*`` at a new lowest mean and calls ``on_eval(row)``.
    With ``residual`` (:func:`agents.residual.residual_spec`) the policy acts on
    top of its base controller (:class:`agents.residual.ResidualPolicy`).
    """
    from stable_baselines3.common.callbacks import BaseCallback

    from agents.runner import run_episode
    from agents.residual import policy_controller
    from agents.sb3 import ObsNormalizer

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
        """Every ``freq`` env steps: SI of the deterministic policy on the eval
        scenarios (scalar envs, :func:`run_episode`), logged and kept in ``rows``;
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
                    pol = policy_controller(env, residual, model=self.model,
                                            normalizer=norm, name=algo)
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
                           {"eval_mean_si": mean, "env_steps": int(self.num_timesteps)},
                           residual=residual)
            if on_eval is not None:
                on_eval(row)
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


def save_model(model, stem: Path, algo, obs_mode, action_set, meta=None,
               residual=None) -> Path:
    """``stem.zip`` + its ``VecNormalize`` statistics + the registry sidecar (which
    names the residual base, if any)."""
    from agents.residual import sidecar_meta
    from agents.sb3 import vecnormalize_path, write_sidecar

    zp = stem.with_suffix(".zip")
    model.save(str(zp))
    vn = model.get_vec_normalize_env()
    if vn is not None:
        vn.save(str(vecnormalize_path(zp)))
    write_sidecar(zp, obs=obs_mode, action_set=action_set, algo=algo,
                  **dict(meta or {}, **sidecar_meta(residual)))
    return zp


# -- one training run --------------------------------------------------------------------
class TrainResult:
    """A finished run: the model (its env still open: ``model.get_env().close()``),
    the evaluation callback (``.rows``, ``.best``), the env steps and the wall
    times [s] (``train_wall_s`` excludes the evaluations) and the validated
    ``residual`` block (``None``: a plain policy)."""

    def __init__(self, model, callback, steps: int, wall_s: float, train_wall_s: float,
                 residual: dict | None = None):
        self.model, self.callback = model, callback
        self.steps, self.wall_s, self.train_wall_s = steps, wall_s, train_wall_s
        self.residual = residual


def train(cfg: dict, algo: str, seed: int, timesteps: int, out: Path,
          progress: bool = False, tensorboard: bool = True,
          on_eval: Callable[[dict], None] | None = None) -> TrainResult:
    """Train ``algo`` on the resolved config ``cfg`` (:func:`resolve_config`) for
    ``timesteps`` env steps from ``seed``, evaluating on its eval scenarios
    (``on_eval(row)`` after each evaluation); ``best.*``, checkpoints and TensorBoard
    logs go to ``out``.  Raises ``ValueError`` for a bad eval block and
    ``ImportError`` for an algorithm that is not installed."""
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.residual import residual_spec, training_vec_env
    from agents.sb3 import _algos

    ev = cfg["eval"]
    scen = eval_scenarios(ev["scenarios"])
    train_kw = env_kwargs(cfg)
    check_held_out(train_kw, scen)
    algos = _algos()
    if algo not in algos:
        raise ImportError(f"algorithm {algo} needs sb3-contrib (pip install sb3-contrib)")
    set_random_seed(seed)
    n_envs = int(cfg.get("n_envs", 1))
    residual = residual_spec(cfg.get("residual"))
    venv = VecMonitor(training_vec_env(n_envs, train_kw, residual))
    floor = reward_floor(cfg.get("reward_floor"))
    if floor is not None:
        venv = RewardFloor(venv, floor)
    norm = cfg.get("normalize", False)
    norm_kw = dict(norm) if isinstance(norm, dict) else ({} if norm else None)
    if norm_kw is not None:
        venv = VecNormalize(venv, **norm_kw)
    tb = None
    if tensorboard:
        try:
            import tensorboard as _tb  # noqa: F401

            tb = str(out / "tb")
        except ImportError:
            print("note: tensorboard is not installed -- no TensorBoard logs "
                  "(pip install tensorboard)", flush=True)
    n_act = int(np.prod(venv.action_space.shape))
    model = algos[algo](cfg["policy"], venv, seed=seed, verbose=0, tensorboard_log=tb,
                        device="cpu", **algo_kwargs(cfg, algo, n_act))
    t_start = time.perf_counter()
    ev_cb = make_callbacks(out, scen, ev, train_kw, algo, t_start, on_eval, residual)()
    cbs = [ev_cb]
    ck = int(cfg.get("checkpoint_freq", 0) or 0)
    if ck > 0:
        cbs.append(CheckpointCallback(save_freq=max(ck // n_envs, 1),
                                      save_path=str(out / "checkpoints"), name_prefix=algo,
                                      save_vecnormalize=True))
    print(f"training {algo.upper()} for {timesteps} env steps on {n_envs} rigs "
          f"(seed {seed}); eval every {ev['freq']} steps on "
          + ", ".join(n for n, _ in scen) + f"; output {out}", flush=True)
    import warnings

    warnings.filterwarnings("ignore", message="rich is experimental")  # SB3's progress bar
    model.learn(total_timesteps=timesteps, callback=CallbackList(cbs),
                progress_bar=progress, tb_log_name=algo)
    wall = time.perf_counter() - t_start
    return TrainResult(model, ev_cb, int(model.num_timesteps), wall, wall - ev_cb.eval_wall,
                       residual)
