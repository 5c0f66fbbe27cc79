"""The controller interface and the episode runner."""

import gymnasium as gym
import numpy as np
import pytest

import drill_env  # noqa: F401  (registers the ids)
from agents import SURFACE_SIGNALS, Controller, Measurements, run_episode


class Nominal(Controller):
    """Holds the scenario's nominal voltages and start absorber (test stand-in)."""

    name = "nominal"

    def act(self, obs, info):
        sc = self.env.scenario
        return self.action(v_cd=sc.v_cd, v_c=sc.v_c, k_mr=sc.k_mr, c_mr=sc.c_mr)


class Peeker(Controller):
    """Tries to read the bit speed: must fail in surface mode."""

    name = "peeker"

    def act(self, obs, info):
        self.measure(info)["w"]
        return np.zeros(4, np.float32)


def test_measurements_hide_downhole_signals_in_surface_mode():
    info = {k: 1.0 for k in SURFACE_SIGNALS + ("w", "v_bit", "wob", "tob", "doc")}
    assert set(Measurements("surface")(info)) == set(SURFACE_SIGNALS)
    assert "w" in Measurements("full")(info)
    with pytest.raises(ValueError):
        Measurements("bogus")


def test_surface_controller_cannot_peek_downhole():
    env = gym.make("DrillString-v0", obs="surface", episode_s=1.0)
    ctrl = Peeker.from_env(env, obs_mode="surface")
    with pytest.raises(KeyError):
        run_episode(env, ctrl, seed=0)


def test_wrong_action_set_or_obs_mode_is_refused():
    with pytest.raises(ValueError, match="action_set"):
        Nominal.from_env(gym.make("DrillString-v0", action_set="absorber"))
    Nominal.obs_modes = ("full",)
    try:
        with pytest.raises(ValueError, match="obs modes"):
            Nominal.from_env(gym.make("DrillString-v0"), obs_mode="surface")
    finally:
        Nominal.obs_modes = ("full", "surface")


def test_run_episode_metrics_are_consistent():
    env = gym.make("DrillString-v0", episode_s=5.0)
    res = run_episode(env, Nominal.from_env(env), seed=3, record=True)
    m = res.metrics
    assert res.steps == 100 and not m["terminated"]
    # the env's reward is minus the time-average per step: return = -N SI^2
    assert res.ret == pytest.approx(-res.steps * m["si_bha"] ** 2, rel=1e-9)
    assert len(res.traces["t"]) == res.steps + 1
    assert np.all(np.isfinite(res.traces["w"]))
    assert m["rop_mm_s"] > 0 and m["mse_mpa"] > 0 and m["energy_per_m_mj"] > 0
    again = run_episode(env, Nominal.from_env(env), seed=3)
    assert again.metrics == m
