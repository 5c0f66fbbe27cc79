"""Worker of ``tests/support/test_reproducible.py``: short chaotic episodes of every registered
``DrillString*`` env id and every classical controller, hashed.

Run as a script in a subprocess (the test sets ``OPENBLAS_CORETYPE``,
``NUMBA_CPU_NAME``, a fresh ``NUMBA_CACHE_DIR`` and ``DRILL_ENV_CACHE`` per machine
variant) and prints one JSON object on its last line of stdout::

    python tests/repro_worker.py hashes [--steps N] [--ir]
    python tests/repro_worker.py ulp [--steps N]

``hashes``: ``{"tableau": sha of drill_env.sim.dynamics' Rosenbrock tableau as imported,
"runs": {run: sha}, "seconds": float}``, one SHA-256 per run
over every step's observation (float32 bytes), reward, ``terminated``/``truncated``
and every numeric entry of ``info`` (``signals`` included, float64 bytes, sorted
keys), and with ``--ir`` also ``"ir": {kernel: {"ir_chars", "calls"}}`` (:func:`libm_calls`,
after the runs).  Runs: ``env:<id>`` (a seeded small random action sequence; the variant ids
from their developed stick-slip start), ``ctrl:<name>`` (each classical controller of
:mod:`agents.controllers.registry`, ``quick`` tuning, on its benchmark env at the critical
scenario, whose start is the developed stick-slip), ``variant:<id>:<controller>``
(:mod:`agents.controllers.variants`).

The tableau: ``drill_env.sim.dynamics`` computes its ROS34PW2 coefficients at import in a
fixed order of operations (:func:`drill_env._support.fixedla.rosenbrock_tableau`; ``np.linalg.inv``
and ``@`` gave other last bits under other OpenBLAS kernels); ``tableau`` reports them
for the tableau test.

``ulp``: for ``DrillString-v0`` and ``DrillString-Liu8DOF-v0``, the hash of an episode
and of the same episode with the bit speed of the start state moved by one ulp, and
the largest relative deviation of the final observation.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import sys
import time

import numpy as np

#: libm entry points and the LLVM intrinsics that lower to them (the ``--ir`` scan)
LIBM = re.compile(r"call[^\n]*@(llvm\.)?(exp|exp2|expm1|log|log2|log10|log1p|pow|powi|sin|cos|"
                  r"tan|sinh|cosh|tanh|asin|acos|atan|atan2|hypot|cbrt|sincos)(\.f64)?\(")
EPISODE_S = 6.0  #: main-rig episodes [s] (120 control steps; two stick-slip periods)
VARIANT_STEPS = 100  #: control steps of the variant episodes


def _tableau_arrays(dyn):
    return [dyn.TAB_A, dyn.TAB_C, dyn.TAB_M, dyn.TAB_E, dyn.TAB_CT, dyn.TAB_GT]


def tableau_hash() -> str:
    from drill_env.sim import dynamics as dyn

    h = hashlib.sha256()
    for a in _tableau_arrays(dyn):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    h.update(np.float64(dyn.GAMMA).tobytes())
    return h.hexdigest()


class Hasher:
    """SHA-256 over the steps of one episode (see the module docstring)."""

    def __init__(self):
        self.h = hashlib.sha256()
        self.last_obs = None

    def _numbers(self, d, prefix=""):
        out = []
        for k in sorted(d):
            v = d[k]
            if isinstance(v, dict):
                out += self._numbers(v, f"{prefix}{k}.")
            elif isinstance(v, (bool, np.bool_, int, np.integer, float, np.floating)):
                out.append((f"{prefix}{k}", float(v)))
        return out

    def add(self, obs, reward=0.0, term=False, trunc=False, info=None):
        obs = np.asarray(obs)
        self.last_obs = obs.astype(np.float64)
        self.h.update(np.ascontiguousarray(obs).tobytes())
        self.h.update(np.array([reward, float(term), float(trunc)]).tobytes())
        for k, v in self._numbers(info or {}):
            self.h.update(k.encode())
            self.h.update(np.float64(v).tobytes())

    def hexdigest(self) -> str:
        return self.h.hexdigest()


def _episode(env, policy, steps, seed=0, kick=False, options=None):
    """Run ``steps`` steps (or until the episode ends); returns the :class:`Hasher`."""
    obs, info = env.reset(seed=seed, options=options)
    if kick:
        _kick(env)
    hs = Hasher()
    hs.add(obs, info=info)
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(policy(obs, info))
        hs.add(obs, r, term, trunc, info)
        if term or trunc:
            break
    return hs


def _kick(env):
    """Move the bit speed of the current state by one ulp (upwards)."""
    u = env.unwrapped
    if hasattr(u.core, "batch"):  # the main rig's core
        from drill_env.sim import dynamics as dyn

        Y = u.core.batch.Y
        Y[0, dyn.W] = np.nextafter(Y[0, dyn.W], np.inf)
    else:
        st = u.sim._require()
        st.y[u.model.i_w] = np.nextafter(st.y[u.model.i_w], np.inf)


def _random_policy(env, seed=0, scale=0.2):
    rng = np.random.default_rng(seed)
    shape = env.action_space.shape

    def policy(obs, info):
        return np.clip(scale * rng.standard_normal(shape), -1, 1).astype(np.float32)
    return policy


def env_ids() -> list:
    import gymnasium as gym

    import drill_env  # noqa: F401  (registers the ids)

    return sorted(k for k in gym.registry if k.startswith("DrillString"))


def _is_variant(env_id) -> bool:
    import gymnasium as gym

    import drill_env  # noqa: F401  (registers the ids)

    return "model" in gym.spec(env_id).kwargs  # a variant model's id (-v0 or -v1)


def run_env(env_id, kick=False):
    import gymnasium as gym

    if _is_variant(env_id):
        env = gym.make(env_id, start="developed")
        steps = VARIANT_STEPS
    else:
        env = gym.make(env_id, episode_s=EPISODE_S,
                       max_episode_steps=int(round(EPISODE_S / 0.05)))
        steps = int(round(EPISODE_S / 0.05))
    hs = _episode(env, _random_policy(env), steps, kick=kick)
    env.close()
    return hs


def gym_make_field():
    import gymnasium as gym

    import drill_env  # noqa: F401

    return gym.make("DrillString-v0", sensing="field", episode_s=EPISODE_S,
                    max_episode_steps=int(round(EPISODE_S / 0.05)))


def classical_names() -> list:
    from agents.controllers import registry

    return [n for n in registry.names(kind="classical")]


def field_names() -> list:
    """The controllers of the benchmark's field track (``--track field``)."""
    from agents.controllers import registry

    return [n for n, e in registry.REGISTRY.items() if e.kind == "classical" and not e.oracle
            and "field" in getattr(registry.load_class(e), "obs_modes", ())]


def run_controller(name, obs=None):
    from agents.controllers import registry

    env = registry.make_env(name, episode_s=EPISODE_S, obs=obs)
    ctrl = registry.make(name, env, quick=True)
    env.reset(seed=0)
    ctrl.reset(seed=0)
    hs = _episode(env, ctrl.act, int(round(EPISODE_S / env.unwrapped.control_dt)))
    env.close()
    return hs


def run_variant_controller(env_id, cname):
    import gymnasium as gym

    from agents.controllers.variants import CONTROLLERS

    env = gym.make(env_id, start="developed")
    ctrl = CONTROLLERS[cname].from_env(env)
    ctrl.reset(0)
    hs = _episode(env, ctrl.act, VARIANT_STEPS)
    env.close()
    return hs


def hashes() -> dict:
    t0 = time.perf_counter()
    tab = tableau_hash()
    from agents.controllers.variants import CONTROLLERS, VARIANT_IDS

    runs = {}
    for env_id in env_ids():
        runs[f"env:{env_id}"] = run_env(env_id).hexdigest()
    for name in classical_names():
        runs[f"ctrl:{name}"] = run_controller(name).hexdigest()
    # the field preset: its noise, telemetry and actuator dynamics, and the controllers
    # of the field track on the field sensors
    env = gym_make_field()
    runs["env:DrillString-v0:field"] = _episode(env, _random_policy(env), int(round(
        EPISODE_S / 0.05))).hexdigest()
    for name in field_names():
        runs[f"field:{name}"] = run_controller(name, obs="field").hexdigest()
    for env_id in VARIANT_IDS:
        for cname in CONTROLLERS:
            runs[f"variant:{env_id}:{cname}"] = run_variant_controller(env_id, cname).hexdigest()
    return {"tableau": tab, "runs": runs,
            "seconds": time.perf_counter() - t0}


def libm_calls(prefix: str = "drill_env") -> dict:
    """Every numba function of the modules named ``prefix...`` that this process compiled
    (those of :mod:`drill_env._support.fixedmath` aside): the size of its LLVM IR and the
    :data:`LIBM` calls in it.  Kernels loaded from numba's cache have no IR (``ir_chars``
    0): run it in a process with a fresh ``NUMBA_CACHE_DIR``, after the runs have
    compiled them."""
    import numba

    out = {}
    for mname, mod in list(sys.modules.items()):
        if not mname.startswith(prefix) or mname == "drill_env._support.fixedmath":
            continue
        for k, v in vars(mod).items():
            if isinstance(v, numba.core.registry.CPUDispatcher) and v.signatures:
                irs = list(v.inspect_llvm().values())
                calls = sorted(set(m.group(0)[-30:] for ir in irs for m in LIBM.finditer(ir)))
                out[f"{mname}.{k}"] = {"ir_chars": sum(len(ir) for ir in irs), "calls": calls}
    return out


def ulp() -> dict:
    out = {}
    for env_id in ("DrillString-v0", "DrillString-Liu8DOF-v0"):
        a = run_env(env_id)
        b = run_env(env_id, kick=True)
        dev = float(np.max(np.abs(a.last_obs - b.last_obs) / np.maximum(np.abs(a.last_obs), 1e-3)))
        out[env_id] = {"base": a.hexdigest(), "kicked": b.hexdigest(), "dev": dev}
    return out


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    mode = argv.pop(0) if argv else "hashes"
    global EPISODE_S, VARIANT_STEPS
    if "--steps" in argv:
        n = int(argv[argv.index("--steps") + 1])
        EPISODE_S, VARIANT_STEPS = n * 0.05, n
    if mode == "hashes":
        res = hashes()
        if "--ir" in argv:
            res["ir"] = libm_calls()
    elif mode == "ulp":
        res = ulp()
    else:
        raise SystemExit(f"unknown mode {mode!r}")
    print(json.dumps(res, sort_keys=True, default=lambda v: None if not math.isfinite(v) else v))
    return 0


if __name__ == "__main__":
    sys.exit(main())
