"""Tests of the LQR / LQG baselines (agents.lqr)."""

import warnings

import numpy as np
import pytest

import gymnasium as gym

import drill_env  # noqa: F401  (registers the ids)
from agents.base import Controller
from agents.lqr import LQGController, LQRController, closed_loop_eigenvalues
from agents.runner import run_episode

T_EP = 10.0
STEPS = int(round(T_EP / 0.05))


def make(obs="full", **kw):
    return gym.make("DrillString-v0", episode_s=T_EP, max_episode_steps=STEPS, obs=obs, **kw)


class OpenLoop(Controller):
    """Nominal voltages, absorber held at the start setting."""

    name = "open"

    def act(self, obs, info):
        return self.action()


@pytest.fixture(scope="module")
def designs():
    """LQR and LQG at the default (unstable) point and at a stable soft absorber."""
    out = {}
    for label, kw in (("rigid", {}), ("soft", {"kmr_pct": 0.4, "cmr_pct": 100})):
        for cls, obs in ((LQRController, "full"), (LQGController, "surface")):
            env = make(obs, **kw)
            env.reset(seed=0)
            out[label, cls.name] = (env, cls.from_env(env, obs_mode=obs))
    return out


@pytest.mark.parametrize("label", ["rigid", "soft"])
@pytest.mark.parametrize("name", ["lqr", "lqg"])
def test_closed_loop_stable_on_linear_model(designs, label, name):
    env, ctrl = designs[label, name]
    lam, mag = closed_loop_eigenvalues(ctrl)
    n_reg = ctrl.design.A.shape[0]
    assert lam.shape == mag.shape
    assert len(lam) == (n_reg if name == "lqr" else n_reg + ctrl.kf["A"].shape[0])
    assert np.all(mag < 1.0), mag.max()
    # the open-loop lifted model is unstable at the default point (the 3.95 Hz BHA/bit
    # axial mode, ~ +3.9 1/s) and stable with the soft absorber
    ol = np.abs(np.linalg.eigvals(ctrl.design.A)).max()
    if label == "rigid":
        assert ol > 1.1
        s = np.log(lam[0]) / env.unwrapped.control_dt
        assert s.real < 0
    else:
        assert ol < 1.0


def test_gain_acts_through_voltages_only(designs):
    env, ctrl = designs["rigid", "lqr"]
    d = ctrl.design
    assert d.K.shape == (2, d.A.shape[0])
    # the dK_mr and dC_mr columns of the linearisation are structurally zero
    assert np.all(d.model.B[:, 2:] == 0)
    # the full-state gain ignores the symmetries (rigid rotation, lowering)
    Nv = np.vstack([d.model.sym_vectors, np.tile(d.model.c @ d.model.sym_vectors, (d.Nh, 1))])
    assert np.abs(d.Kx @ Nv).max() < 1e-10 * np.abs(d.Kx).max()


def _run_checked(env, ctrl, seed=0):
    """Run one episode, checking every action (finite, float32, in the box)."""
    obs, info = env.reset(seed=seed)
    ctrl.reset(seed=seed)
    box = env.action_space
    n = 0
    while True:
        a = ctrl.act(obs, info)
        assert a.dtype == np.float32 and a.shape == box.shape
        assert np.all(np.isfinite(a)) and box.contains(a), a
        phys = env.unwrapped.action_to_physical(a)
        # absorber commands within what the semi-active device realises
        assert 0.001e-2 * 7.54e9 * (1 - 1e-6) <= phys["k_mr"] <= 7.54e9 * (1 + 1e-6)
        assert 0.01 * 5.13e4 * (1 - 1e-6) <= phys["c_mr"] <= 5.13e4 * (1 + 1e-6)
        obs, r, term, trunc, info = env.step(a)
        n += 1
        assert not term, info.get("termination")
        if trunc:
            break
    return n, info


@pytest.mark.parametrize("cls, obs", [(LQRController, "full"), (LQGController, "surface")])
def test_episode_runs_in_its_obs_mode(cls, obs):
    env = make(obs)  # default scenario: fully developed stick-slip
    ctrl = cls.from_env(env, obs_mode=obs)  # before the first reset: designed lazily
    n, info = _run_checked(env, ctrl)
    assert n == STEPS
    assert np.isfinite(info["si_bha"])


def test_obs_modes_enforced():
    env = make("surface")
    _, info = env.reset(seed=0)
    with pytest.raises(ValueError):
        LQRController.from_env(env, obs_mode="surface")
    with pytest.raises(ValueError):
        LQGController.from_env(env, obs_mode="full")
    # the LQG reads no downhole signal: Measurements in surface mode would raise
    ctrl = LQGController.from_env(env)
    assert ctrl.measure.obs_mode == "surface"
    assert set(ctrl.kf["signals"]) <= set(ctrl.measure(info))
    with pytest.raises(KeyError):
        ctrl.measure(info)["w"]


def test_voltages_clipped_to_box(designs):
    env, ctrl = designs["rigid", "lqr"]
    ctrl.reset(0)
    q = np.linalg.lstsq(ctrl.design.K, np.array([1e6, -1e6]), rcond=None)[0]
    a = ctrl.command(q)
    assert np.all(np.abs(a) <= 1.0) and np.all(np.isfinite(a))
    lo = env.unwrapped.action_to_physical(-np.ones(4))
    hi = env.unwrapped.action_to_physical(np.ones(4))
    assert ctrl.last_u[0] in (lo["v_cd"], hi["v_cd"])
    assert ctrl.last_u[1] in (lo["v_c"], hi["v_c"])


@pytest.mark.parametrize("cls, obs", [(LQRController, "full"), (LQGController, "surface")])
def test_holds_stable_operating_point(cls, obs):
    """Soft absorber (stable point, steady start near the equilibrium): the
    controllers keep the nonlinear rig there."""
    env = make(obs, kmr_pct=0.4, cmr_pct=100)
    ctrl = cls.from_env(env, obs_mode=obs)
    res = run_episode(env, ctrl, seed=0)
    m = res.metrics
    assert m["si_bha"] < 0.02 and m["stick_fraction"] == 0.0, m
    assert m["off_bottom_fraction"] == 0.0
    assert abs(m["rop_mm_s"] - 7.06) < 0.1


def test_lqr_stabilises_unstable_equilibrium_on_nonlinear_rig():
    """At the default (linearly unstable) point, started on the equilibrium (only a
    small perturbation): open loop falls into vibration, the LQR holds it."""
    kw = dict(start="equilibrium", settle_s=0.5)
    env = make("full", **kw)
    ol = run_episode(env, OpenLoop(env), seed=0).metrics
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        lqr = run_episode(env, LQRController.from_env(env), seed=0).metrics
    assert ol["si_bha"] > 0.3
    assert lqr["si_bha"] < 0.02 and lqr["ssi"] < 0.01 and lqr["stick_fraction"] == 0.0
