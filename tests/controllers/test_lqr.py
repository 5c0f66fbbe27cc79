"""Tests of the LQR / LQG baselines (agents.controllers.lqr): torsional design, torque command."""

import warnings

import numpy as np
import pytest

import gymnasium as gym

import drill_env  # noqa: F401  (registers the ids)
from agents.controllers.base import Controller
from agents.controllers.lqr import LQGController, LQRController, closed_loop_eigenvalues
from agents.controllers.runner import run_episode
from chaos_util import clearly_below, kicked_metrics, mean_se

T_EP = 10.0
STEPS = int(round(T_EP / 0.05))


def make(obs="full", episode_s=T_EP, **kw):
    return gym.make("DrillString-v0", episode_s=episode_s,
                    max_episode_steps=int(round(episode_s / 0.05)), obs=obs, **kw)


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
def test_closed_loop_stable_on_design_model(designs, label, name):
    env, ctrl = designs[label, name]
    lam, mag = closed_loop_eigenvalues(ctrl)
    d = ctrl.design
    assert d.A.shape == (4, 4) and d.K.shape == (1, 4)
    assert lam.shape == mag.shape
    assert len(lam) == (4 if name == "lqr" else 8)
    assert np.all(mag < 1.0), mag.max()
    # the torsional open loop is marginal (rigid rotation, the integral) and
    # lightly damped; the closed loop damps every design root by > 0.3 1/s
    s = np.log(lam.astype(complex)) / env.unwrapped.control_dt
    assert np.all(s.real < -0.3), s


@pytest.mark.parametrize("name", ["lqr", "lqg"])
def test_full_model_eigenvalues_reported_honestly(designs, name):
    """On the full lifted model the axial BHA/bit root (+3.86 1/s) stays unstable
    (no surface torsional controller moves it); the torsional root is damped."""
    env, ctrl = designs["rigid", name]
    lam, mag = closed_loop_eigenvalues(ctrl, model="full")
    s = np.log(lam.astype(complex)) / env.unwrapped.control_dt
    assert np.isclose(s[0].real, 3.86, atol=0.05) and np.isclose(abs(s[0].imag), 24.85, atol=0.1)
    assert np.sum(mag > 1.0) == 2  # only that pair
    tors = s[np.argmin(np.abs(np.abs(s.imag) - 3.0) + 10 * (np.abs(s.real) > 5))]
    assert tors.real < -0.5, tors  # open loop -0.008 + 2.593i
    with pytest.raises(ValueError):
        closed_loop_eigenvalues(ctrl, model="bogus")
    # the stable soft point stays stable with the controller closed around it
    _, ctrl_s = designs["soft", name]
    assert closed_loop_eigenvalues(ctrl_s, model="full")[1].max() < 1.0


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


def test_voltages_clipped_to_box_and_drawworks_nominal(designs):
    env, ctrl = designs["rigid", "lqr"]
    _, info = env.reset(seed=0)
    ctrl.reset(0)
    m = ctrl.measure(info)
    lo = env.unwrapped.action_to_physical(-np.ones(4))
    hi = env.unwrapped.action_to_physical(np.ones(4))
    for sign, edge in ((1.0, lo["v_cd"]), (-1.0, hi["v_cd"])):
        a = ctrl.command(sign * np.array([1e3, 1e3, 0.0, 0.0]), m)
        assert np.all(np.abs(a) <= 1.0) and np.all(np.isfinite(a))
        assert ctrl.last_u[0] == edge
        assert np.isclose(ctrl.last_u[1], ctrl.design.model.u_eq[1])
    # conditional integration: no windup while clipped in the error's direction
    ctrl.reset(0)
    m2 = dict(m, w_rt=ctrl.design.model.op.w - 5.0)
    ctrl.command(np.array([1e3, 0.0, 0.0, 0.0]), m2)  # T << 0: V clipped low, e < 0
    assert ctrl.xi < 0.0
    ctrl.reset(0)
    ctrl.command(np.array([-1e3, 0.0, 0.0, 0.0]), m2)  # V clipped high, e < 0: frozen
    assert ctrl.xi == 0.0


@pytest.mark.parametrize("cls, obs", [(LQRController, "full"), (LQGController, "surface")])
def test_holds_stable_operating_point(cls, obs):
    """Soft absorber (stable point, steady start near the equilibrium): the
    controllers keep the nonlinear rig there."""
    env = make(obs, kmr_pct=0.4, cmr_pct=100)
    ctrl = cls.from_env(env, obs_mode=obs)
    res = run_episode(env, ctrl, seed=0)
    m = res.metrics
    # (the converged start keeps the soft absorber's small chaotic bit chatter, SI 0.02-0.045)
    assert m["si_bha"] < 0.06 and m["stick_fraction"] == 0.0, m
    assert m["off_bottom_fraction"] == 0.0
    assert abs(m["rop_mm_s"] - 7.06) < 0.1


@pytest.mark.chaos
def test_beat_open_loop_on_critical_scenario():
    """25 s from the critical steady start (fully developed stick-slip): both give a
    lower SI_bha than open loop, no stick, bit on bottom -- over
    :data:`chaos_util.K_STARTS` perturbed starts (means two standard errors apart; a
    single stick-slip episode's SI moves with the last bit of its start)."""
    T = 25.0
    res = {}
    for name, cls, obs in (("open", None, "full"), ("lqr", LQRController, "full"),
                           ("lqg", LQGController, "surface")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            res[name] = kicked_metrics(
                lambda obs=obs: make(obs, episode_s=T),
                lambda env, cls=cls, obs=obs: (OpenLoop(env) if cls is None
                                               else cls.from_env(env, obs_mode=obs)))
    assert all(m["stick_fraction"] > 0.0 for m in res["open"])  # open loop sticks
    ol = mean_se(res["open"], "si_bha")
    for name in ("lqr", "lqg"):
        si = mean_se(res[name], "si_bha")
        assert clearly_below(si, ol, 0.97), (name, si, ol)
        for m in res[name]:
            assert m["stick_fraction"] == 0.0 and m["off_bottom_fraction"] == 0.0, (name, m)
