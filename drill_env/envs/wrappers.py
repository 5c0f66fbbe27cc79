"""Observation wrappers for realistic sensing: MWD telemetry and sensor noise.

Both act on observations only (the physics, the reward and ``info`` are those of
the wrapped env) and read which entries are downhole / measured from the base env
(``env.unwrapped.downhole_mask``, ``env.unwrapped.obs_groups``).  For the physical
order -- noise at the sensor, then telemetry -- wrap as
``MWDTelemetry(SensorNoise(env))``.  They wrap scalar envs; for many rigs use
``gym.make_vec(..., vectorization_mode="sync", wrappers=[...])``.

>>> import gymnasium as gym, drill_env
>>> from drill_env.envs.wrappers import MWDTelemetry, SensorNoise
>>> env = MWDTelemetry(SensorNoise(gym.make("DrillString-v0"), std=0.01, seed=0))
"""

from __future__ import annotations

import numpy as np

import gymnasium as gym
from gymnasium.utils import seeding

from ..sim.options import check_array
from ..task.sensing import Telemetry, check_telemetry_times

__all__ = ["MWDTelemetry", "SensorNoise"]


def _base_attr(env: gym.Env, name: str):
    base = env.unwrapped
    if not hasattr(base, name):
        raise TypeError(f"{type(base).__name__} has no {name!r}: these wrappers need a "
                        f"drill_env environment underneath")
    return getattr(base, name)


_ROW = np.zeros(1, dtype=np.int64)  # the one row of a scalar env's telemetry


def _control_dt(env: gym.Env) -> float:
    return float(_base_attr(env, "control_dt"))


class MWDTelemetry(gym.Wrapper):
    """Mud-pulse MWD: downhole observation entries arrive late and seldom.

    The downhole tool samples the downhole entries (``env.unwrapped.downhole_mask``:
    bit speed, bit and BHA axial velocity, WOB, TOB, depth of cut) every
    ``update_s`` seconds, starting at the reset; each sample reaches the surface
    ``delay_s`` seconds after it was taken.  The observation shows, in the
    downhole entries, the latest sample that has arrived (until the first one
    arrives: the values at the reset, the surface's last reading from before the
    episode); surface, actuator and set-point entries pass through unchanged.
    Typical mud pulse: a few bits per second, so a frame of six channels takes
    seconds -- defaults ``delay_s = 5``, ``update_s = 2``.

    Both times are rounded to whole control periods (``update_s`` at least one).
    ``delay_s = 0, update_s = control_dt`` is the identity.  The frames are those of
    the ``field`` preset (:class:`drill_env.task.sensing.Telemetry`), exact and none lost.

    Parameters
    ----------
    env : gym.Env
        A drill_env environment (possibly wrapped).
    delay_s : float
        Telemetry latency [s], >= 0.
    update_s : float
        Sample interval of the downhole tool [s], > 0.
    """

    def __init__(self, env: gym.Env, delay_s: float = 5.0, update_s: float = 2.0):
        super().__init__(env)
        # bounded: the ring holds delay_s / update_s frames
        update_s, delay_s = check_telemetry_times(update_s, delay_s)
        self.mask = np.asarray(_base_attr(env, "downhole_mask"), dtype=bool).copy()
        self.mwd = Telemetry(1, int(self.mask.sum()), update_s, delay_s, _control_dt(env))
        self.delay_steps, self.update_steps = self.mwd.D, self.mwd.U
        self.delay_s, self.update_s = self.mwd.delay_s, self.mwd.update_s
        self._k = 0

    def _deliver(self, obs: np.ndarray) -> np.ndarray:
        out = np.array(obs, dtype=np.float32, copy=True)
        k = np.array([self._k])
        sample = self.mwd.sampling(k)
        values = out[self.mask][None].astype(np.float64)[sample]
        self.mwd.update(_ROW, k, sample, values, False)
        out[self.mask] = self.mwd.held[0]
        return out

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._k = 0
        return self._deliver(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._k += 1
        return self._deliver(obs), reward, terminated, truncated, info


class SensorNoise(gym.Wrapper):
    """Additive Gaussian noise on the observations (not on ``info`` or the reward).

    ``obs + std * N(0, 1)`` per entry, clipped to the observation space, from the
    wrapper's own RNG: seeded by ``seed`` at construction and re-seeded by every
    ``reset(seed=s)`` (independently of the env's RNG), so a seed gives the same
    noisy episode.  The noise is in observation units (normalised deviations: 0.01
    is 1 % of the operating value).

    Parameters
    ----------
    env : gym.Env
        A drill_env environment (possibly wrapped).
    std : float or array_like
        A scalar applies to the *measured* entries (groups ``surface`` and
        ``downhole``; the held actuator inputs and the set-points are known
        exactly and stay clean); an array of the observation's length gives every
        entry its own standard deviation.
    seed : int, optional
        Seed of the noise RNG.
    """

    def __init__(self, env: gym.Env, std=0.01, seed: int | None = None):
        super().__init__(env)
        space = env.observation_space
        n = space.shape[0]
        arr = check_array("std", std)
        if arr.ndim == 0:
            groups = _base_attr(env, "obs_groups")
            measured = np.array([g in ("surface", "downhole") for g in groups])
            arr = np.where(measured, float(arr), 0.0)
        if arr.shape != (n,):
            raise ValueError(f"std must be a scalar or have {n} entries, got shape {arr.shape}")
        if np.any(arr < 0) or np.any(arr > 1e3):
            raise ValueError(f"std must be in [0, 1000] (observation units), got {std!r}")
        self.std = arr
        self._low = space.low.astype(np.float64)
        self._high = space.high.astype(np.float64)
        self._rng, _ = seeding.np_random(seed)

    def _noisy(self, obs: np.ndarray) -> np.ndarray:
        z = np.asarray(obs, dtype=np.float64) + self.std * self._rng.standard_normal(self.std.shape)
        return np.clip(z, self._low, self._high).astype(np.float32)

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        if seed is not None:
            self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5E_75_0A]))
        return self._noisy(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._noisy(obs), reward, terminated, truncated, info
