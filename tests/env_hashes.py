"""Episode hashes of every registered env id, recorded before the env-layer redesign
(issue 15) so that ``tests/envs/test_env_layer.py`` can show the episodes did not change.

Each run hashes, step by step, the observation (float32 bytes), the reward, the
``terminated``/``truncated`` flags and the numeric ``info`` entries that both the
former (nested ``info["signals"]``) and the current (flat) layouts carry: the
scalar keys of :data:`SCALAR_KEYS` and every physical signal, read from
``info["signals"][k]`` if present, else ``info[k]``.

    python tests/env_hashes.py record     # writes tests/data/env_layer_hashes.json
    python tests/env_hashes.py check      # prints the runs whose hash differs
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

HASH_FILE = Path(__file__).parent / "data" / "env_layer_hashes.json"
SCALAR_KEYS = ("t", "si_bha", "si_bit", "stick_fraction", "off_bottom_fraction", "wob",
               "tob", "doc")
MAIN_SIGNALS = ("t", "w", "w_rt", "v_bit", "v_a", "v_top", "wob", "tob", "doc", "hook_load",
                "surface_torque", "motor_torque", "phase", "x_bit", "x_a", "x_top", "w_dw",
                "I", "I_m", "k_mr", "c_mr", "v_cd", "v_c", "th")


def _signal(info: dict, k: str):
    if "signals" in info and isinstance(info["signals"], dict):
        return info["signals"][k]
    return info[k]


def _update(h, obs, rew, term, trunc, info, signals) -> None:
    h.update(np.ascontiguousarray(obs, dtype=np.float32).tobytes())
    h.update(np.asarray(rew, dtype=np.float64).tobytes())
    h.update(np.asarray(term, dtype=np.bool_).tobytes())
    h.update(np.asarray(trunc, dtype=np.bool_).tobytes())
    for k in SCALAR_KEYS:
        h.update(np.asarray(info[k], dtype=np.float64).tobytes())
    for k in signals:
        h.update(np.asarray(_signal(info, k), dtype=np.float64).tobytes())


def _variant_signals(env) -> tuple:
    m = env.unwrapped.model
    return ("t",) + tuple(m.state_names) + ("wob", "tob", "doc", "phase")


def scalar_run(env_id: str, steps: int = 100, seed: int = 0, **kwargs) -> str:
    import gymnasium as gym

    import drill_env  # noqa: F401

    env = gym.make(env_id, **kwargs)
    signals = MAIN_SIGNALS if not hasattr(env.unwrapped, "model") else _variant_signals(env)
    rng = np.random.default_rng(seed + 1)
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed)
    _update(h, obs, 0.0, False, False, info, signals)
    for _ in range(steps):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        _update(h, obs, r, term, trunc, info, signals)
        if term or trunc:
            obs, info = env.reset()
            _update(h, obs, 0.0, False, False, info, signals)
    env.close()
    return h.hexdigest()


def vector_run(env_id: str = "DrillString-v0", n: int = 3, steps: int = 100, seed: int = 5,
               **kwargs) -> str:
    import gymnasium as gym

    import drill_env  # noqa: F401

    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    rng = np.random.default_rng(seed + 1)
    h = hashlib.sha256()
    obs, info = envs.reset(seed=seed)

    def upd(obs, r, term, trunc, info):
        for i in range(n):
            row = {k: info[k][i] for k in SCALAR_KEYS}
            if "signals" in info:
                row["signals"] = {k: info["signals"][k][i] for k in MAIN_SIGNALS}
            else:
                row.update({k: info[k][i] for k in MAIN_SIGNALS})
            _update(h, obs[i], r[i], term[i], trunc[i], row, MAIN_SIGNALS)

    upd(obs, np.zeros(n), np.zeros(n, bool), np.zeros(n, bool), info)
    for _ in range(steps):
        a = rng.uniform(-1, 1, envs.action_space.shape).astype(np.float32)
        upd(*envs.step(a))
    envs.close()
    return h.hexdigest()


RUNS = {
    "scalar:DrillString-v0": lambda: scalar_run("DrillString-v0"),
    "scalar:DrillString-Absorber-v0": lambda: scalar_run("DrillString-Absorber-v0"),
    "scalar:DrillString-Surface-v0": lambda: scalar_run("DrillString-Surface-v0"),
    "scalar:DrillString-Rig4DOF-v0": lambda: scalar_run("DrillString-Rig4DOF-v0"),
    "scalar:DrillString-v0:lag+eq": lambda: scalar_run(
        "DrillString-v0", steps=60, seed=3, actuator_tau=0.2, start="equilibrium",
        settle_s=1.0, randomize={"wd_rpm": (90.0, 150.0), "ln_mm": (0.5, 2.0, "log")},
        episode_s=2.0),
    "vector:DrillString-v0:autoreset": lambda: vector_run(
        episode_s=2.0, start="equilibrium", settle_s=1.0,
        randomize={"wd_rpm": (100.0, 140.0)}),
    "vector:DrillString-Absorber-v0": lambda: vector_run("DrillString-Absorber-v0", n=2,
                                                         steps=40),
    "scalar:DrillString-RGD-v0": lambda: scalar_run("DrillString-RGD-v0"),
    "scalar:DrillString-Besselink-v0": lambda: scalar_run("DrillString-Besselink-v0"),
    "scalar:DrillString-Liu8DOF-v0": lambda: scalar_run("DrillString-Liu8DOF-v0", steps=60),
    "scalar:DrillString-RGD-v0:developed": lambda: scalar_run(
        "DrillString-RGD-v0", steps=40, seed=2, start="developed"),
}


def compute(names=None) -> dict:
    return {k: RUNS[k]() for k in (names or RUNS)}


if __name__ == "__main__":
    cmd = sys.argv[1] if len(sys.argv) > 1 else "check"
    got = compute()
    if cmd == "record":
        HASH_FILE.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
        print(f"wrote {HASH_FILE}")
    else:
        want = json.loads(HASH_FILE.read_text())
        bad = [k for k in got if got[k] != want.get(k)]
        print("differ:", bad if bad else "none")
