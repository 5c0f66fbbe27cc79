"""Statistics of chaotic (stick-slip) episodes over seeded perturbed starts.

One stick-slip episode is chaotic: the last bit of its start (or of any number on the
way, e.g. the BLAS kernel a machine picks) moves its stick fraction or SI by a few
percent.  A test of a controller's effect therefore compares means over ``K``
starts, each the env's start with the bit speed moved by a relative ``REL`` times a
seeded standard normal -- far below anything physical, far above the last bit -- with
a tolerance from their spread (:func:`clearly_below`).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

REL = 1e-6  #: relative kick of the start state's bit speed
K_STARTS = 3  #: perturbed starts per statistic


class KickedStart(gym.Wrapper):
    """``reset()`` of a main-rig env (``DrillString*``), then the bit speed of the start
    state multiplied by ``1 + rel z``, ``z ~ N(0, 1)`` from ``kick_seed`` (``kick_seed``
    0: no kick).  Controllers built on it see the same env (``unwrapped``)."""

    def __init__(self, env, kick_seed: int, rel: float = REL):
        super().__init__(env)
        self.kick_seed, self.rel = int(kick_seed), float(rel)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        if self.kick_seed:
            from drill_env.sim import dynamics as dyn

            z = np.random.default_rng(self.kick_seed).standard_normal()
            Y = self.env.unwrapped.core.batch.Y
            Y[0, dyn.W] *= 1.0 + self.rel * z
        return obs, info


def kicked_metrics(make_env, make_ctrl, k: int = K_STARTS, seed: int = 0) -> list[dict]:
    """The :func:`agents.controllers.runner.run_episode` metrics of ``k`` starts (kick seeds ``0 ..
    k-1``; 0 is the unperturbed start): ``make_env()`` a fresh env, ``make_ctrl(env)``
    the controller for it."""
    from agents.controllers.runner import run_episode

    out = []
    for s in range(k):
        env = KickedStart(make_env(), s)
        out.append(run_episode(env, make_ctrl(env), seed=seed).metrics)
    return out


def mean_se(rows: list[dict], key: str) -> tuple[float, float]:
    """Mean and standard error of ``key`` over ``rows``."""
    v = np.array([r[key] for r in rows], dtype=float)
    se = float(v.std(ddof=1) / math.sqrt(len(v))) if len(v) > 1 else 0.0
    return float(v.mean()), se


def clearly_below(a, b, factor: float = 1.0) -> bool:
    """Mean-and-s.e. pair ``a`` below ``factor`` times ``b``, two standard errors apart."""
    return a[0] + 2.0 * a[1] < factor * (b[0] - 2.0 * b[1])
