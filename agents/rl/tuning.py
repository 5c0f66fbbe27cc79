"""Hyperparameter search for the SB3 agents with Ray Tune (ASHA early stopping).

Each trial is one run of :func:`agents.rl.training.train` -- the training of
``scripts/train.py``, env, normalisation, seed and held-out evaluation included --
with some hyperparameters of the base config replaced by the trial's.  The trial
reports the mean held-out SI (BHA) of every evaluation to Tune (``eval_si``, with
``env_steps``); ASHA stops the trials whose SI lags at its rungs.  The best trial's
config is written back as an RL-Zoo style YAML that ``scripts/train.py --config``
takes as it is, and that reproduces the trial's evaluations bit for bit (same
``--seed`` and ``--timesteps``).

A search space maps hyperparameters (keyword arguments of the algorithm,
``policy_kwargs.NAME`` for the policy's, or ``n_envs``) to one distribution::

    learning_rate: {loguniform: [1.0e-4, 1.0e-3]}   # a "lin_" schedule stays linear
    n_epochs: {choice: [5, 10, 20]}
    gae_lambda: {uniform: [0.9, 0.99]}
    batch_size: {randint: [64, 257]}                # [low, high)
    policy_kwargs.net_arch: {grid: [[64, 64], [128, 128]]}  # every value, each sample

(:data:`DEFAULT_SPACES` per algorithm).  Ray is imported inside the functions: this
module imports without it (``pip install -e .[ray]`` for the search itself).
"""

from __future__ import annotations

import copy
import csv
import inspect
import math
import shlex
from pathlib import Path

__all__ = ["DISTRIBUTIONS", "DEFAULT_SPACES", "check_space", "apply_config", "tune",
           "TuneSummary", "write_best_yaml"]

DISTRIBUTIONS = ("uniform", "loguniform", "choice", "randint", "grid")
DEFAULT_SPACES = {
    "ppo": {"learning_rate": {"loguniform": [1e-4, 1e-3]},
            "n_epochs": {"choice": [5, 10, 20]},
            "gae_lambda": {"uniform": [0.9, 0.99]},
            "ent_coef": {"loguniform": [1e-5, 1e-2]},
            "policy_kwargs.log_std_init": {"uniform": [-2.0, 0.0]}},
    "recurrent_ppo": {"learning_rate": {"loguniform": [1e-4, 1e-3]},
                      "n_epochs": {"choice": [5, 10]},
                      "gae_lambda": {"uniform": [0.9, 0.99]}},
    "sac": {"learning_rate": {"loguniform": [1e-4, 1e-3]},
            "tau": {"loguniform": [1e-3, 2e-2]},
            "batch_size": {"choice": [128, 256, 512]}},
    "td3": {"learning_rate": {"loguniform": [1e-4, 1e-3]},
            "tau": {"loguniform": [1e-3, 2e-2]},
            "noise_std": {"uniform": [0.05, 0.3]}},
}


class SpaceError(ValueError):
    """A search space that cannot be searched (unknown key or distribution)."""


def _algo_params(algo: str) -> set[str]:
    from agents.rl.sb3 import _algos

    algos = _algos()
    if algo not in algos:
        raise SpaceError(f"algorithm {algo!r} is not available"
                         + (" (pip install sb3-contrib)" if algo == "recurrent_ppo" else ""))
    fixed = {"self", "policy", "env", "seed", "device", "verbose", "tensorboard_log",
             "_init_setup_model", "stats_window_size"}  # set by the training run itself
    return set(inspect.signature(algos[algo].__init__).parameters) - fixed


def check_space(space: dict, algo: str) -> dict:
    """Validate ``space`` (see the module docstring); return it as plain values."""
    if not isinstance(space, dict) or not space:
        raise SpaceError("a search space is a non-empty mapping of hyperparameter -> "
                         "{distribution: arguments}")
    known = _algo_params(algo) | {"n_envs", "noise_std"}
    out = {}
    for key, dist in space.items():
        top, dot, sub = str(key).partition(".")
        if dot and (top != "policy_kwargs" or not sub or "." in sub):
            raise SpaceError(f"{key!r}: only policy_kwargs.NAME may be dotted")
        if not dot and top not in known:
            raise SpaceError(f"{key!r} is not a hyperparameter of {algo}; known: "
                             + ", ".join(sorted(known)))
        if not isinstance(dist, dict) or len(dist) != 1:
            raise SpaceError(f"{key!r}: expected one of {{{', '.join(DISTRIBUTIONS)}: ...}}, "
                             f"got {dist!r}")
        (name, args), = dist.items()
        if name not in DISTRIBUTIONS:
            raise SpaceError(f"{key!r}: unknown distribution {name!r}; known: "
                             + ", ".join(DISTRIBUTIONS))
        if not isinstance(args, list) or not args:
            raise SpaceError(f"{key!r}: {name} takes a non-empty list")
        if name in ("uniform", "loguniform", "randint"):
            ok = len(args) == 2 and all(isinstance(v, (int, float)) and not isinstance(
                v, bool) and math.isfinite(v) for v in args) and args[0] < args[1]
            if not ok or (name == "loguniform" and args[0] <= 0):
                raise SpaceError(f"{key!r}: {name} takes [low, high] with low < high"
                                 + (" and low > 0" if name == "loguniform" else "")
                                 + f", got {args!r}")
        out[str(key)] = {name: list(args)}
    return out


def _ray_space(space: dict) -> dict:
    from ray import tune as rt

    make = {"uniform": rt.uniform, "loguniform": rt.loguniform, "randint": rt.randint,
            "choice": lambda *v: rt.choice(list(v)),
            "grid": lambda *v: rt.grid_search(list(v))}
    return {k: make[name](*args) for k, d in space.items() for name, args in d.items()}


def apply_config(base: dict, params: dict) -> dict:
    """A deep copy of the config ``base`` with the trial's ``params`` set
    (``policy_kwargs.NAME`` inside ``policy_kwargs``; a float for a ``lin_``
    schedule keeps it linear: ``lin_<value>``)."""
    cfg = copy.deepcopy(base)
    for key, v in params.items():
        top, dot, sub = key.partition(".")
        if dot:
            cfg[top] = dict(cfg.get(top) or {}, **{sub: v})
            continue
        old = cfg.get(top)
        if isinstance(old, str) and old.startswith("lin_") and isinstance(v, float):
            v = f"lin_{v!r}"
        cfg[top] = v
    return cfg


def _plain(v):
    """Tune's sampled values (numpy scalars, tuples) as YAML-safe Python values."""
    if hasattr(v, "item") and not isinstance(v, (list, tuple, dict)):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


def _trial(config: dict, base: dict, algo: str, seed: int, timesteps: int,
           threads: int, numba_threads: int = 1) -> None:
    """One trial (runs in a Ray worker): the training run of ``train.py`` with the
    trial's hyperparameters, reporting every evaluation to Tune."""
    from ray import tune as rt

    from agents.rl.training import set_threads, train

    set_threads(threads, numba_threads)
    cfg = apply_config(base, {k: _plain(v) for k, v in config.items()})
    out = Path(rt.get_context().get_trial_dir())

    def report(row: dict) -> None:
        rt.report({"eval_si": row["mean_si"], "env_steps": row["env_steps"],
                   "train_wall_s": row["train_wall_s"],
                   **{k: v for k, v in row.items() if k.startswith("si_")}})

    res = train(cfg, algo, seed, timesteps, out, progress=False, tensorboard=False,
                on_eval=report)
    res.model.get_env().close()


class TuneSummary:
    """A finished search: one dict per trial (``trial``, the searched values,
    ``eval_si`` (last), ``best_eval_si``, ``env_steps``, ``curve`` (every reported
    ``eval_si``), ``status``: ``ok``, ``stopped`` by ASHA or ``error``), the best
    trial and its config."""

    def __init__(self, trials: list[dict], best: dict, best_config: dict, path: Path):
        self.trials, self.best, self.best_config, self.path = trials, best, best_config, path


def tune(base: dict, algo: str, space: dict, timesteps: int, seed: int = 0,
         samples: int = 1, grace_steps: int | None = None, out: Path = Path("runs/tune"),
         address: str | None = None, threads: int = 1, cpus_per_trial: float = 1.0,
         verbose: int = 1, numba_threads: int = 1) -> TuneSummary:
    """ASHA search over ``space`` around the resolved config ``base``.

    Parameters
    ----------
    base : dict
        Resolved config (:func:`agents.rl.training.resolve_config`).
    algo : str
    space : dict
        Search space (:func:`check_space`).
    timesteps : int
        Env steps of a trial that is not stopped early (ASHA's ``max_t``).
    seed : int
        Training seed of every trial, and of the search's sampling.
    samples : int
        Trials drawn (each ``grid`` value is crossed with every sample).
    grace_steps : int, optional
        Env steps before ASHA may stop a trial (default: two evaluations).
    out : Path
        Ray's experiment folder goes to ``out / "ray"``.
    address : str, optional
        Ray cluster (default: the instance already initialised, else a local one).
    threads : int
        Torch threads per trial.
    numba_threads : int
        Numba threads per trial (:func:`agents.rl.training.set_threads`).
    cpus_per_trial : float
        Ray CPUs reserved per trial.
    """
    from agents.sweep import import_ray, init_ray

    ray = import_ray()
    from ray import tune as rt
    from ray.tune.schedulers import ASHAScheduler
    from ray.tune.search import BasicVariantGenerator

    owned = not ray.is_initialized()
    if owned:
        init_ray(address, configure_logging=False)
    try:
        freq = int(base["eval"]["freq"])
        sched = ASHAScheduler(time_attr="env_steps", max_t=int(timesteps),
                              grace_period=int(grace_steps or min(2 * freq, timesteps)),
                              reduction_factor=2)
        trainable = rt.with_resources(
            rt.with_parameters(_trial, base=base, algo=algo, seed=seed,
                               timesteps=int(timesteps), threads=threads,
                               numba_threads=numba_threads),
            {"cpu": cpus_per_trial})
        out = Path(out).resolve()
        tuner = rt.Tuner(
            trainable, param_space=_ray_space(space),
            tune_config=rt.TuneConfig(metric="eval_si", mode="min", scheduler=sched,
                                      num_samples=samples,
                                      search_alg=BasicVariantGenerator(random_state=seed)),
            run_config=rt.RunConfig(name=f"tune_{algo}", storage_path=str(out / "ray"),
                                    verbose=verbose))
        grid = tuner.fit()
    finally:
        if owned:
            ray.shutdown()
    trials = []
    for i, r in enumerate(grid):
        df = r.metrics_dataframe
        curve = [] if df is None or "eval_si" not in df else [float(v) for v in df["eval_si"]]
        m = r.metrics or {}
        trials.append({"trial": i, **{k: _plain(r.config[k]) for k in space},
                       "eval_si": float(m.get("eval_si", math.nan)),
                       "best_eval_si": min(curve) if curve else math.nan,
                       "env_steps": int(m.get("env_steps", 0)), "curve": curve,
                       "status": "error" if r.error else (
                           "ok" if m.get("env_steps", 0) >= timesteps else "stopped")})
    done = [t for t in trials if t["status"] != "error" and math.isfinite(t["eval_si"])]
    if not done:
        raise RuntimeError(f"every trial failed; see {out / 'ray'}")
    # a trial that ran to the end beats one ASHA stopped (its last SI is at fewer steps)
    best = min(done, key=lambda t: (t["env_steps"] < timesteps, t["eval_si"]))
    cfg = apply_config(base, {k: best[k] for k in space})
    return TuneSummary(trials, best, dict(cfg, n_timesteps=int(timesteps)), out)


def write_best_yaml(summary: TuneSummary, path: Path, algo: str, argv: list[str],
                    seed: int) -> Path:
    """The best trial's config as an RL Zoo hyperparameter file (the layout of
    ``agents/hyperparams/``: :func:`agents.rl.training.to_file_layout`), with the command,
    the trial's SI and how to retrain it in a comment header."""
    import yaml

    from agents.rl.training import ENV_ID, to_file_layout

    b = summary.best
    head = [f"# {algo.upper()} on {ENV_ID}: the best of {len(summary.trials)} Ray Tune "
            f"trial(s) (ASHA), by held-out eval SI (BHA)",
            "#   " + shlex.join(["python", "scripts/tune.py", *argv]),
            f"# trial {b['trial']}: eval SI {b['eval_si']:.6g} after {b['env_steps']} env "
            f"steps (best {b['best_eval_si']:.6g}); searched: "
            + ", ".join(f"{k}={b[k]!r}" for k in b if k not in (
                "trial", "eval_si", "best_eval_si", "env_steps", "curve", "status")),
            f"# retrain: python scripts/train.py --algo {algo} --config {path} --seed {seed}"]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(head) + "\n" + yaml.safe_dump(
        to_file_layout(summary.best_config), sort_keys=False, default_flow_style=None))
    return path


def write_trials_csv(summary: TuneSummary, path: Path) -> Path:
    """One row per trial (the curve as ``;``-separated SI values)."""
    rows = [dict(t, curve=";".join(repr(v) for v in t["curve"])) for t in summary.trials]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    return path
