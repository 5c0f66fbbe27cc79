"""Training configs: RL-Zoo style hyperparameter files read, checked and resolved
into the flat config :func:`agents.rl.training.train` takes, and the command-line options
that build one.

A config file like ``agents/hyperparams/ppo.yml`` is an RL Baselines3 Zoo
hyperparameter file (``rl_zoo3.train`` trains with it unchanged): its ``DrillString-v0``
mapping holds the zoo's keys, the ``residual`` base and the ``reward_floor`` are
``env_wrapper`` entries (:mod:`agents.rl.zoo`), ``randomize`` is one of the ``env_kwargs``,
and the keys only this project reads (``eval``, ``checkpoint_freq``) sit in the
top-level ``project`` mapping, which the zoo ignores.  :func:`load_config` turns it into
the config the training works on: the algorithm's keyword arguments plus the
:data:`META_KEYS` (``n_envs``, ``policy``, ``normalize``, ``env_kwargs``,
``randomize``, ``eval``, ...).

Stable-Baselines3 and torch are imported inside the functions: importing this module
is cheap.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

ENV_ID = "DrillString-v0"
#: config keys that are not keyword arguments of the algorithm
META_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "env_kwargs", "randomize",
             "eval", "checkpoint_freq", "noise_type", "noise_std", "residual",
             "reward_floor", "privileged")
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



# -- config ------------------------------------------------------------------------------
class ConfigError(ValueError):
    """A bad training config (file, key or value); the message names it, one line."""


#: the top-level mapping of a config file with the keys only ``scripts/train.py`` (and
#: ``tune.py``) read; RL Zoo reads only the env id's mapping and never sees it
PROJECT_SECTION = "project"
#: the keys the :data:`PROJECT_SECTION` may hold
PROJECT_KEYS = ("eval", "checkpoint_freq", "privileged")
#: the ``env_wrapper`` entries (:mod:`agents.rl.zoo`) that stand for a config key
ZOO_WRAPPERS = {"agents.rl.zoo.ResidualWrapper": "residual",
                "agents.rl.zoo.RewardFloorWrapper": "reward_floor"}
#: ``policy_kwargs`` activation classes (as the zoo writes them, ``nn.Tanh``) and the
#: names the config holds
ACTIVATIONS = {"Tanh": "tanh", "ReLU": "relu", "ELU": "elu", "LeakyReLU": "leaky_relu"}


def load_config(path) -> dict:
    """The config of an RL Zoo hyperparameter file, read by
    :func:`agents.documents.read_document` (size cap, UTF-8, no YAML anchors/aliases,
    nesting depth); :class:`ConfigError` otherwise.

    The file is ``{DrillString-v0: {...}, project: {...}}`` (:func:`from_file_layout`:
    the zoo's keys, and the project-only ones in the ``project`` mapping, which the zoo
    never reads); the returned config is the flat mapping of :data:`META_KEYS` and
    algorithm keyword arguments the rest of this module takes.  A file with the flat
    mapping under ``DrillString-v0`` (the former layout, ``runs/*/config.yml``) reads
    the same."""
    from agents.documents import read_document

    doc = read_document(path, "config", error=ConfigError)
    if not isinstance(doc, dict) or ENV_ID not in doc:
        raise ConfigError(f"{path}: expected a top-level {ENV_ID!r} mapping")
    return from_file_layout(doc, path)


def from_file_layout(doc: dict, path="config") -> dict:
    """The flat config of a parsed config file ``doc`` (see :func:`load_config`):

    * ``env_kwargs.randomize`` -> ``randomize`` (the env's constructor takes it);
    * ``env_wrapper`` entries :data:`ZOO_WRAPPERS` -> ``residual`` (the wrapper's
      keyword arguments ``base``, ``base_kw``, ``scale``) and ``reward_floor``
      (``floor``); other wrappers are refused (``train.py`` builds its env itself);
    * ``policy_kwargs`` given as the zoo's Python expression (``"dict(net_arch=[64,
      64], activation_fn=nn.Tanh)"``) -> a mapping (activation by name, ``tanh``),
      read by :func:`parse_policy_kwargs`, never evaluated;
    * the :data:`PROJECT_SECTION` mapping's :data:`PROJECT_KEYS` merged in.

    A key given twice (e.g. ``randomize`` both top level and in ``env_kwargs``) is a
    :class:`ConfigError`.  :func:`to_file_layout` is the inverse."""
    zoo = doc.get(ENV_ID)
    if not isinstance(zoo, dict):
        raise ConfigError(f"{path}: {ENV_ID} must be a mapping of config keys")
    cfg = dict(zoo)

    def put(key, value, where):
        if key in cfg:
            raise ConfigError(f"{path}: {key} given twice ({where} and {ENV_ID}.{key})")
        cfg[key] = value

    ek = cfg.get("env_kwargs")
    if isinstance(ek, dict) and "randomize" in ek:
        ek = dict(ek)
        rnd = ek.pop("randomize")
        cfg["env_kwargs"] = ek
        put("randomize", rnd, f"{ENV_ID}.env_kwargs.randomize")
    if "env_wrapper" in cfg:
        wrappers = cfg.pop("env_wrapper")
        for entry in (wrappers if isinstance(wrappers, list) else [wrappers]):
            if isinstance(entry, str):
                name, kw = entry, None
            elif isinstance(entry, dict) and len(entry) == 1:
                (name, kw), = entry.items()
            else:
                raise ConfigError(f"{path}: env_wrapper entries must be a class name or "
                                  f"{{name: {{kwargs}}}}, got {entry!r}")
            if name not in ZOO_WRAPPERS:
                raise ConfigError(f"{path}: env_wrapper {name!r}: scripts/train.py applies "
                                  f"only {', '.join(ZOO_WRAPPERS)}")
            kw = {} if kw is None else kw
            if not isinstance(kw, dict):
                raise ConfigError(f"{path}: env_wrapper {name}: keyword arguments must be a "
                                  f"mapping, got {kw!r}")
            key = ZOO_WRAPPERS[name]
            if key == "reward_floor":
                if set(kw) != {"floor"}:
                    raise ConfigError(f"{path}: env_wrapper {name} takes floor: F, got "
                                      f"{kw!r}")
                kw = kw["floor"]
            else:
                kw = dict(kw)
            put(key, kw, f"env_wrapper {name}")
    if isinstance(cfg.get("policy_kwargs"), str):
        try:
            cfg["policy_kwargs"] = parse_policy_kwargs(cfg["policy_kwargs"])
        except ValueError as exc:
            raise ConfigError(f"{path}: policy_kwargs: {exc}") from None
    project = doc.get(PROJECT_SECTION)
    if project is not None:
        if not isinstance(project, dict):
            raise ConfigError(f"{path}: {PROJECT_SECTION} must be a mapping, got {project!r}")
        bad = sorted(str(k) for k in project if k not in PROJECT_KEYS)
        if bad:
            raise ConfigError(f"{path}: unknown {PROJECT_SECTION} key(s) {', '.join(bad)}; "
                              f"known: {', '.join(PROJECT_KEYS)} (the others belong in "
                              f"{ENV_ID})")
        for k, v in project.items():
            put(k, v, f"{PROJECT_SECTION}.{k}")
    if "policy" not in cfg:
        raise ConfigError(f"{path}: {ENV_ID}.policy is required")
    return cfg


def to_file_layout(cfg: dict) -> dict:
    """The config file (``{DrillString-v0: ..., project: ...}``, loadable by RL Zoo)
    of the flat config ``cfg``: the inverse of :func:`from_file_layout`."""
    cfg = dict(cfg)
    project = {k: cfg.pop(k) for k in PROJECT_KEYS if k in cfg}
    rnd, res, floor = cfg.pop("randomize", None), cfg.pop("residual", None), \
        cfg.pop("reward_floor", None)
    if rnd:
        cfg["env_kwargs"] = dict(cfg.get("env_kwargs") or {}, randomize=rnd)
    wrappers = []
    if res is not None:
        wrappers.append({"agents.rl.zoo.ResidualWrapper": dict(res)})
    if floor is not None:
        wrappers.append({"agents.rl.zoo.RewardFloorWrapper": {"floor": floor}})
    if wrappers:
        cfg["env_wrapper"] = wrappers
    if isinstance(cfg.get("policy_kwargs"), dict):
        cfg["policy_kwargs"] = policy_kwargs_text(cfg["policy_kwargs"])
    return {ENV_ID: cfg, **({PROJECT_SECTION: project} if project else {})}


def parse_policy_kwargs(text: str) -> dict:
    """The mapping of a zoo-style ``policy_kwargs`` expression, ``dict(k=v, ...)`` or
    ``{"k": v, ...}``, with literal values (numbers, strings, booleans, ``None``,
    lists, tuples, nested ``dict(...)``/``{...}``) and activation classes
    ``nn.Tanh``/``nn.ReLU``/``nn.ELU``/``nn.LeakyReLU`` (-> ``"tanh"``, ...).  Read
    from the syntax tree; nothing is evaluated (``ValueError`` for anything else)."""
    import ast

    acts = {f"{m}.{c}": n for c, n in ACTIVATIONS.items() for m in ("nn", "th.nn", "torch.nn")}

    def value(node):
        if isinstance(node, ast.Constant) and not isinstance(node.value, (bytes, complex)):
            return node.value
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)) \
                and isinstance(node.operand, ast.Constant) \
                and isinstance(node.operand.value, (int, float)) \
                and not isinstance(node.operand.value, bool):
            v = node.operand.value
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.List):
            return [value(e) for e in node.elts]
        if isinstance(node, ast.Tuple):
            return tuple(value(e) for e in node.elts)
        if isinstance(node, (ast.Dict, ast.Call)):
            return mapping(node)
        if isinstance(node, ast.Attribute):
            name = ast.unparse(node)
            if name in acts:
                return acts[name]
            raise ValueError(f"{name} is not one of the activations "
                             f"{', '.join('nn.' + c for c in ACTIVATIONS)}")
        raise ValueError(f"{ast.unparse(node)!r} is not a literal or an nn activation")

    def mapping(node):
        if isinstance(node, ast.Call):
            if not (isinstance(node.func, ast.Name) and node.func.id == "dict") or node.args \
                    or any(k.arg is None for k in node.keywords):
                raise ValueError(f"expected dict(key=value, ...), got {ast.unparse(node)!r}")
            return {k.arg: value(k.value) for k in node.keywords}
        if isinstance(node, ast.Dict):
            if not all(isinstance(k, ast.Constant) and isinstance(k.value, str)
                       for k in node.keys):
                raise ValueError(f"expected string keys, got {ast.unparse(node)!r}")
            return {k.value: value(v) for k, v in zip(node.keys, node.values)}
        raise ValueError(f"expected dict(key=value, ...), got {ast.unparse(node)!r}")

    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, RecursionError, MemoryError) as exc:
        raise ValueError(f"not a Python expression: {text!r} ({exc})") from None
    try:
        return mapping(tree.body)
    except RecursionError:
        raise ValueError(f"nested too deeply: {text[:60]!r}...") from None


def policy_kwargs_text(pk: dict) -> str:
    """The zoo-style expression of a ``policy_kwargs`` mapping (activation names as
    ``nn.<Class>``): the inverse of :func:`parse_policy_kwargs`."""
    names = {n: c for c, n in ACTIVATIONS.items()}

    def text(v, key=None):
        if key == "activation_fn" and str(v).lower() in names:
            return "nn." + names[str(v).lower()]
        if isinstance(v, dict):
            if all(isinstance(k, str) and k.isidentifier() for k in v):
                return "dict(" + ", ".join(f"{k}={text(x, k)}" for k, x in v.items()) + ")"
            return "{" + ", ".join(f"{k!r}: {text(x, k)}" for k, x in v.items()) + "}"
        if isinstance(v, list):
            return "[" + ", ".join(text(x) for x in v) + "]"
        if isinstance(v, tuple):
            return "(" + ", ".join(text(x) for x in v) + ("," if len(v) == 1 else "") + ")"
        return repr(v)

    return text(pk)


#: ranges of the numeric hyperparameters every algorithm shares (others: a finite number)
HYPER_RANGES = {"learning_rate": (0.0, 1.0), "gamma": (0.0, 1.0), "gae_lambda": (0.0, 1.0),
                "clip_range": (0.0, 10.0), "n_steps": (1, 1_000_000),
                "batch_size": (1, 1_000_000), "n_epochs": (1, 1000),
                "buffer_size": (1, 100_000_000), "learning_starts": (0, 100_000_000),
                "tau": (0.0, 1.0), "train_freq": (1, 1_000_000),
                "gradient_steps": (-1, 1_000_000), "ent_coef": (0.0, 10.0),
                "vf_coef": (0.0, 100.0), "max_grad_norm": (0.0, 1e6)}
MAX_TRAIN_ENVS = 256  #: ``n_envs`` of a config
MAX_TIMESTEPS = 1_000_000_000  #: ``n_timesteps``, ``--timesteps``


def _algo_class(algo: str):
    from agents.rl.sb3 import _algos

    algos = _algos()
    if algo not in algos:
        raise ConfigError(f"algorithm {algo!r} is not available"
                          + (" (pip install sb3-contrib)" if algo == "recurrent_ppo" else ""))
    return algos[algo]


def _number(key, v, lo=None, hi=None, integer=False):
    from drill_env.sim.options import OptionError, check_int, check_real

    try:
        return check_int(key, v, lo, hi) if integer else check_real(key, v, lo, hi)
    except OptionError as exc:
        raise ConfigError(str(exc)) from None


def check_config(cfg: dict, algo: str) -> dict:
    """Validate a resolved config for ``algo`` before anything trains: known keys (the
    :data:`META_KEYS` and the algorithm's keyword arguments), ``policy`` one of the
    algorithm's, numbers that are numbers in their ranges (:data:`HYPER_RANGES`;
    ``lin_<x>`` schedules for ``learning_rate``/``clip_range``), ``n_envs`` 1 ..
    :data:`MAX_TRAIN_ENVS`, the env arguments accepted by ``DrillStringEnv``, the
    ``eval`` block.  :class:`ConfigError` names the key; returns ``cfg``."""
    import inspect

    cls = _algo_class(algo)
    sig = inspect.signature(cls.__init__).parameters
    fixed = {"self", "policy", "env", "seed", "device", "verbose", "tensorboard_log",
             "_init_setup_model"}
    known = (set(sig) - fixed) | set(META_KEYS)
    unknown = sorted(str(k) for k in cfg if k not in known)
    if unknown:
        raise ConfigError(f"unknown config key(s) {', '.join(unknown)} for {algo}")
    aliases = getattr(cls, "policy_aliases", {}) or {}
    if not isinstance(cfg.get("policy"), str) or (aliases and cfg["policy"] not in aliases):
        raise ConfigError(f"policy must be one of {', '.join(sorted(aliases))}, got "
                          f"{cfg.get('policy')!r}")
    _number("n_envs", cfg.get("n_envs", 1), 1, MAX_TRAIN_ENVS, integer=True)
    if "n_timesteps" in cfg:
        _number("n_timesteps", cfg["n_timesteps"], 1, MAX_TIMESTEPS, integer=True)
    for key, v in cfg.items():
        if key in META_KEYS or key == "policy_kwargs":
            continue
        default = sig[key].default if key in sig else None
        if key in ("learning_rate", "clip_range") and isinstance(v, str):
            if not v.startswith("lin_"):
                raise ConfigError(f"{key} must be a number or lin_<number>, got {v!r}")
            _number(key, _float_text(key, v[4:]), *HYPER_RANGES[key])
        elif isinstance(v, str) and isinstance(default, str):
            if key == "ent_coef" and not v.startswith("auto"):
                raise ConfigError(f"ent_coef must be a number, auto or auto_<number>, got "
                                  f"{v!r}")
        elif key == "train_freq" and isinstance(v, (list, tuple)):
            if len(v) != 2 or v[1] not in ("step", "episode"):
                raise ConfigError(f"train_freq must be N or [N, step|episode], got {v!r}")
            _number("train_freq", v[0], 1, 1_000_000, integer=True)
        elif key in HYPER_RANGES:
            lo, hi = HYPER_RANGES[key]
            _number(key, v, lo, hi, integer=isinstance(lo, int) and key != "learning_rate")
        elif isinstance(default, bool):
            if not isinstance(v, bool):
                raise ConfigError(f"{key} must be true or false, got {v!r}")
        elif isinstance(default, (int, float)) and default is not None:
            _number(key, v)
    pk = cfg.get("policy_kwargs")
    if pk is not None and not isinstance(pk, dict):
        raise ConfigError(f"policy_kwargs must be a mapping, got {pk!r}")
    if pk and "activation_fn" in pk and str(pk["activation_fn"]).lower() not in (
            "tanh", "relu", "elu", "leaky_relu"):
        raise ConfigError(f"policy_kwargs.activation_fn must be tanh, relu, elu or "
                          f"leaky_relu, got {pk['activation_fn']!r}")
    if pk and "net_arch" in pk:
        arch = pk["net_arch"]
        layers = arch if isinstance(arch, list) else (
            [x for v in arch.values() for x in (v if isinstance(v, list) else [v])]
            if isinstance(arch, dict) else None)
        if layers is None or not all(not isinstance(x, bool) and isinstance(x, int)
                                     and 1 <= x <= 4096 for x in layers):
            raise ConfigError(f"policy_kwargs.net_arch must be a list of layer sizes in "
                              f"[1, 4096] (or a dict of them), got {arch!r}")
    if cfg.get("noise_type") not in (None, "normal", "ornstein-uhlenbeck"):
        raise ConfigError(f"noise_type must be normal or ornstein-uhlenbeck, got "
                          f"{cfg['noise_type']!r}")
    if "noise_std" in cfg:
        _number("noise_std", cfg["noise_std"], 0.0, 10.0)
    if "checkpoint_freq" in cfg:
        _number("checkpoint_freq", cfg["checkpoint_freq"], 0, MAX_TIMESTEPS, integer=True)
    if "privileged" in cfg:
        if not isinstance(cfg["privileged"], bool):
            raise ConfigError(f"privileged must be true or false, got {cfg['privileged']!r}")
        if cfg["privileged"]:
            from agents.rl.asymmetric import policy_class

            try:
                policy_class(cfg["policy"], algo)
            except ValueError as exc:
                raise ConfigError(str(exc)) from None
    if not isinstance(cfg.get("normalize", False), (bool, dict)):
        raise ConfigError(f"normalize must be true, false or a mapping, got "
                          f"{cfg['normalize']!r}")
    for key in ("env_kwargs", "randomize"):
        if not isinstance(cfg.get(key) or {}, dict):
            raise ConfigError(f"{key} must be a mapping, got {cfg[key]!r}")
    kw = env_kwargs_checked(cfg)
    try:  # the env's own checks, without a reset (no simulation)
        from drill_env.envs.drill_string import DrillStringEnv

        DrillStringEnv(**kw)
    except TypeError as exc:
        raise ConfigError(f"env_kwargs: {exc}") from None
    except ValueError as exc:
        raise ConfigError(f"env_kwargs/randomize: {exc}") from None
    ev = cfg.get("eval") or {}
    if not isinstance(ev, dict):
        raise ConfigError(f"eval must be a mapping, got {ev!r}")
    bad = sorted(str(k) for k in ev if k not in DEFAULT_EVAL)
    if bad:
        raise ConfigError(f"unknown eval key(s) {', '.join(bad)}; known: "
                          f"{', '.join(DEFAULT_EVAL)}")
    _number("eval.freq", ev.get("freq", 1), 1, MAX_TIMESTEPS, integer=True)
    _number("eval.episode_s", ev.get("episode_s", 20.0), 0.05, 3600.0)
    _number("eval.n_episodes", ev.get("n_episodes", 1), 1, 100, integer=True)
    if not isinstance(ev.get("scenarios", []), list) or not ev.get("scenarios", [1]):
        raise ConfigError("eval.scenarios must be a non-empty list")
    return cfg


def _float_text(key: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"{key}: lin_<number> needs a number, got {text!r}") from None


def env_kwargs_checked(cfg: dict) -> dict:
    """:func:`env_kwargs` with the ``randomize`` ranges checked to be pairs."""
    rnd = cfg.get("randomize") or {}
    for k, v in rnd.items():
        if not isinstance(v, (list, tuple)) or len(v) not in (2, 3):
            raise ConfigError(f"randomize.{k} must be [lo, hi] or [lo, hi, log], got {v!r}")
    return env_kwargs(cfg)


def resolve_config(cfg: dict, n_envs: int | None = None, episode_s: float | None = None,
                   eval_freq: int | None = None, randomize_points: int | None = None) -> dict:
    """A copy of ``cfg`` with the command-line overrides and the ``eval`` block
    completed from :data:`DEFAULT_EVAL` (``episode_s`` [s] sets both the training
    and the evaluation episodes; ``randomize_points`` the training env's start
    library, see :func:`prefill_start_library`)."""
    cfg = dict(cfg)
    reward_floor(cfg.get("reward_floor"))  # a bad value fails here, before training
    if n_envs:
        cfg["n_envs"] = n_envs
    if episode_s:
        cfg["env_kwargs"] = dict(cfg.get("env_kwargs") or {}, episode_s=episode_s)
    if randomize_points:
        cfg["env_kwargs"] = dict(cfg.get("env_kwargs") or {},
                                 randomize_points=randomize_points)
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
    (unset keys: the critical point's values); a ``ValueError`` for a scenario of either
    held-out set (``HELD_OUT``, ``HELD_OUT_2``)."""
    from agents.bench import protocol

    out, taken = [], set()
    for s in spec:
        s = str(s)
        if "=" in s:
            opts = protocol.parse_scenario(s)
            name, full = protocol.scenario_name(opts), dict(protocol.CRITICAL, **opts)
        elif s in protocol.SUITE:
            name, full = s, dict(protocol.SUITE[s][0])
        else:
            raise ValueError(f"eval scenario {s!r}: not a suite name "
                             f"({', '.join(protocol.SUITE)}) nor key=val,...")
        if name in taken:
            raise ValueError(f"eval scenario {name!r} given twice")
        for var, held in (("HELD_OUT", protocol.HELD_OUT), ("HELD_OUT_2", protocol.HELD_OUT_2)):
            if any(full == dict(protocol.CRITICAL, **h) for h in held):
                raise ValueError(f"eval scenario {name!r} is one of the benchmark's held-out "
                                 f"scenarios (agents.bench.protocol.{var}); checkpoint "
                                 "selection must not see them")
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

    from drill_env.envs.drill_string import DrillStringEnv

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


def seed_arg(text: str) -> int:
    """``--seed``: a whole number in [0, 2^32) (numpy's and SB3's seed range)."""
    import argparse

    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 0 <= v < 2 ** 32:
        raise argparse.ArgumentTypeError(f"must be in [0, 2^32), got {v}")
    return v


def add_config_args(ap) -> None:
    """The options of ``train.py`` and ``tune.py`` that pick and override a config:
    ``--algo --config --timesteps --eval-freq --n-envs --episode-s
    --randomize-points --seed --threads --numba-threads``."""
    from agents.cli.args import positive_float, positive_int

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
                    help="episode length [s] (default: the config's env_kwargs.episode_s; "
                         "also sets eval.episode_s)")
    ap.add_argument("--randomize-points", type=positive_int, metavar="M",
                    help="start library: draw the training scenarios from M fixed seeded "
                         "points of the randomize box, whose steady starts are computed on "
                         "all cores before training and then come from the cache (default: "
                         "the config's env_kwargs.randomize_points, else a new draw and a "
                         "new 60 s start per episode)")
    ap.add_argument("--seed", type=seed_arg, default=0,
                    help="seed, 0 .. 2^32 - 1 (default 0): torch, the policy's sampling "
                         "and the training rows' independent streams (training_row_seeds)")
    ap.add_argument("--threads", type=positive_int, default=1,
                    help="torch threads (default 1: two were ~12x slower on 2 cores)")
    ap.add_argument("--numba-threads", type=positive_int, default=1,
                    help="numba threads stepping the vector env's rows, at most "
                         "NUMBA_NUM_THREADS (default 1: alone on 2 cores, 2 trained 1.2x "
                         "faster; two runs at once, the same; with more jobs than cores "
                         "numba's OpenMP workers spin-wait: at load 6-8 a run with 2 used "
                         "over 4.9x the CPU per env step)")


def check_numba_threads(n: int) -> None:
    """ConfigError unless ``n`` is at most the thread pool numba started with
    (``NUMBA_NUM_THREADS``): ``numba.set_num_threads`` refuses more."""
    import numba

    if n > numba.config.NUMBA_NUM_THREADS:
        raise ConfigError(f"--numba-threads must be <= NUMBA_NUM_THREADS "
                          f"({numba.config.NUMBA_NUM_THREADS}), got {n}")


def config_from_args(ap, a) -> tuple[dict, int]:
    """The resolved config of the :func:`add_config_args` options and its env steps;
    a bad file or eval block is an argparse error (exit status 2)."""
    import argparse

    try:
        cfg = resolve_config(load_config(a.config), a.n_envs, a.episode_s, a.eval_freq,
                             a.randomize_points)
        check_config(cfg, a.algo)
        check_held_out(env_kwargs(cfg), eval_scenarios(cfg["eval"]["scenarios"]))
        if a.timesteps is not None and a.timesteps > MAX_TIMESTEPS:
            raise ConfigError(f"--timesteps must be in [1, {MAX_TIMESTEPS}], got {a.timesteps}")
        check_numba_threads(a.numba_threads)
    except (OSError, ValueError, argparse.ArgumentTypeError) as exc:
        ap.error(str(exc))
    return cfg, int(a.timesteps or float(cfg.get("n_timesteps", 1e5)))


