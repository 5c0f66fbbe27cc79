"""Training machinery shared by ``scripts/train.py`` and ``scripts/tune.py``: RL-Zoo
style configs, the training env, the model, the evaluation callback (SI on the eval
scenarios) and one whole training run (:func:`train`).

The configs (RL-Zoo style hyperparameter files, :func:`load_config`, the checks and
the command-line options) are :mod:`agents.rl.train_config`; this module re-exports its
public names.  The training env is :class:`agents.rl.sb3.DrillVecEnv`
over the native batched env, in ``VecMonitor`` and (``normalize``) ``VecNormalize``;
the evaluation runs the deterministic policy through
:func:`agents.controllers.runner.run_episode` on scalar envs of the eval scenarios, so its SI is
the benchmark's.  The eval scenarios are never trained on but pick the best checkpoint,
so they are not a test set: the benchmark's is ``agents.bench.protocol.HELD_OUT``.  Runs are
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

from agents.rl.train_config import (ALGO_CHOICES, DEFAULT_EVAL, ENV_ID, META_KEYS, PROJECT_KEYS,
                                    PROJECT_SECTION, ZOO_WRAPPERS, ConfigError, add_config_args,
                                    algo_kwargs, check_config, check_held_out,
                                    check_numba_threads, config_from_args,
                                    env_kwargs, eval_scenarios, from_file_layout, load_config,
                                    parse_policy_kwargs, policy_kwargs_text, resolve_config,
                                    reward_floor, seed_arg, to_file_layout)

__all__ = ["ENV_ID", "META_KEYS", "ALGO_CHOICES", "DEFAULT_EVAL", "load_config",
           "from_file_layout", "to_file_layout", "parse_policy_kwargs", "policy_kwargs_text",
           "PROJECT_SECTION", "PROJECT_KEYS", "ZOO_WRAPPERS",
           "resolve_config", "eval_scenarios", "algo_kwargs", "env_kwargs",
           "check_held_out", "add_config_args", "config_from_args", "make_callbacks",
           "prefill_start_library", "training_row_seeds", "TRAIN_ROWS_SEED",
           "save_model", "train", "TrainResult", "reward_floor", "RewardFloor", "ConfigError",
           "check_config", "seed_arg", "set_threads"]

#: entropy tag of the training rows' seeds (:func:`training_row_seeds`)
TRAIN_ROWS_SEED = 20261218


def training_row_seeds(seed: int, n_envs: int) -> list[int]:
    """The seeds of the ``n_envs`` training rows of training seed ``seed``: the 32-bit
    words of ``numpy.random.SeedSequence([TRAIN_ROWS_SEED, seed])`` (NumPy's way to
    seed independent streams).

    SB3's ``VecEnv.seed(s)`` seeds row ``i`` with ``s + i``: training seeds ``s`` and
    ``s + 1`` would then share ``n_envs - 1`` rows' scenario streams (the same
    randomised episodes, in the same order, shifted by one row), and a mean over
    training seeds would count correlated runs as independent ones."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a whole number >= 0, got {seed!r}")
    words = np.random.SeedSequence([TRAIN_ROWS_SEED, int(seed)]).generate_state(int(n_envs))
    return [int(w) for w in words]


def _drill_vec_env(venv):
    """The :class:`agents.rl.sb3.DrillVecEnv` inside SB3's ``VecEnvWrapper`` chain."""
    from .sb3 import DrillVecEnv

    while not isinstance(venv, DrillVecEnv):
        venv = venv.venv
    return venv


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


# -- callbacks ---------------------------------------------------------------------------
def make_callbacks(model_dir: Path, scen, eval_cfg, train_kw, algo, t_start,
                   on_eval: Callable[[dict], None] | None = None, residual=None):
    """The class of the eval-scenario SI callback (SB3 ``BaseCallback``).

    Every ``eval_cfg["freq"]`` env steps (and at the start and the end) it runs the
    deterministic policy on the scenarios ``scen`` (``eval_cfg["n_episodes"]`` seeds
    each, ``eval_cfg["episode_s"]`` [s]), logs the mean SI (BHA), keeps the rows
    (``env_steps, wall_s, train_wall_s, mean_si, si_<scenario>...``) in ``.rows``,
    saves ``model_dir/best.*`` at a new lowest mean and calls ``on_eval(row)``.
    With ``residual`` (:func:`agents.rl.residual.residual_spec`) the policy acts on
    top of its base controller (:class:`agents.rl.residual.ResidualPolicy`).
    """
    from stable_baselines3.common.callbacks import BaseCallback

    from agents.controllers.runner import run_episode
    from agents.rl.residual import policy_controller
    from agents.rl.sb3 import ObsNormalizer

    import gymnasium as gym

    import drill_env  # noqa: F401
    from drill_env.envs.drill_string import DEFAULT_CONTROL_DT

    obs_mode = policy_obs_mode(train_kw)
    obs_kw = {"sensing": obs_mode} if obs_mode == "field" else {"obs": obs_mode}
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
                    ENV_ID, **obs_kw, action_set=action_set, episode_s=ep_s,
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
    from agents.rl.residual import sidecar_meta
    from agents.rl.sb3 import vecnormalize_path, write_sidecar

    zp = stem.with_suffix(".zip")
    model.save(str(zp))
    vn = model.get_vec_normalize_env()
    if vn is not None:
        vn.save(str(vecnormalize_path(zp)))
    write_sidecar(zp, obs=obs_mode, action_set=action_set, algo=algo,
                  **dict(meta or {}, **sidecar_meta(residual)))
    return zp


def policy_obs_mode(env_kwargs: dict) -> str:
    """The observation mode of a policy trained with ``env_kwargs`` (its sidecar's
    ``obs``): a sensing preset's name wins (``"field"``: the env's ``sensing="field"``
    preset), else ``obs`` (default ``"full"``)."""
    return env_kwargs.get("sensing") or env_kwargs.get("obs", "full")


def set_threads(torch_threads: int = 1, numba_threads: int = 1) -> None:
    """Threads of a training process: torch's intra-op threads and the numba threads
    that step the native vector env's rows (``numba.set_num_threads``; rows are
    independent, so the episodes are the same bits for any count).

    One of each is the default.  Between two env steps the process runs the policy
    and the update in torch; numba's OpenMP workers spin-wait for the next parallel
    region meanwhile.  Alone on a machine that costs nothing (a second numba thread
    trained 1.2x faster on 2 cores), but with more jobs than cores the spinning takes
    the cores from the others (the measurements: ``--numba-threads`` in ``train.py``'s
    help).  ValueError if a count is not a whole number >= 1, or if ``numba_threads`` exceeds
    the pool numba started with (``NUMBA_NUM_THREADS``)."""
    import numba
    import torch

    for name, n in (("torch threads", torch_threads), ("numba threads", numba_threads)):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"{name} must be a whole number >= 1, got {n!r}")
    check_numba_threads(numba_threads)
    torch.set_num_threads(int(torch_threads))
    numba.set_num_threads(int(numba_threads))


def prefill_start_library(env_kw: dict, workers: int | None = None) -> int:
    """Compute the steady starts of the training env's start library (its
    ``randomize_points`` fixed points of the ``randomize`` box,
    :meth:`drill_env.task.rig.DrillCore.library_scenarios`) that the cache does not hold,
    on ``workers`` processes (default: the cores), so that no training episode waits
    for a 60 s start simulation; returns how many were computed (0 without a library
    or with ``start="equilibrium"``)."""
    if not env_kw.get("randomize_points") or env_kw.get("start", "steady") != "steady":
        return 0
    from drill_env.envs.drill_string import make_core
    from drill_env.sim.simulator import prefill_steady_starts

    core = make_core(1, None, env_kw, "the training env")
    scenarios = core.library_scenarios() if hasattr(core, "library_scenarios") else []
    return prefill_steady_starts(scenarios, workers, n_cells=core.batch.n_cells)


# -- one training run --------------------------------------------------------------------
class TrainResult:
    """A finished run: the model (its env still open: ``model.get_env().close()``),
    the evaluation callback (``.rows``, ``.best``), the env steps and the wall
    times [s] (``train_wall_s`` excludes the evaluations), the validated
    ``residual`` block (``None``: a plain policy) and the training rows' seeds
    (:func:`training_row_seeds`)."""

    def __init__(self, model, callback, steps: int, wall_s: float, train_wall_s: float,
                 residual: dict | None = None, row_seeds: list[int] | None = None):
        self.model, self.callback = model, callback
        self.steps, self.wall_s, self.train_wall_s = steps, wall_s, train_wall_s
        self.residual = residual
        self.row_seeds = row_seeds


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

    from agents.rl.residual import residual_spec, training_vec_env
    from agents.rl.sb3 import _algos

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
    t_lib = time.perf_counter()
    n_lib = prefill_start_library(train_kw)
    if n_lib:
        print(f"start library: computed {n_lib} steady starts in "
              f"{time.perf_counter() - t_lib:.0f} s", flush=True)
    privileged = bool(cfg.get("privileged", False))
    venv = VecMonitor(training_vec_env(n_envs, train_kw, residual, privileged))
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
    kw = algo_kwargs(cfg, algo, n_act)
    policy = cfg["policy"]
    if privileged:  # the critic sees the exact state, the actor the measured part
        from agents.rl.asymmetric import policy_class

        policy = policy_class(policy, algo)
        kw["policy_kwargs"] = dict(kw.get("policy_kwargs") or {},
                                   actor_dims=_drill_vec_env(venv).actor_dims)
    model = algos[algo](policy, venv, seed=seed, verbose=0, tensorboard_log=tb,
                        device="cpu", **kw)
    # SB3 seeded the rows seed + i: replace them by independent streams per training seed
    row_seeds = training_row_seeds(seed, n_envs)
    _drill_vec_env(venv).seed_rows(row_seeds)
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
                       residual, row_seeds)
