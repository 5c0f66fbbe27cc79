"""Classical baselines: open loop, tuned fixed absorber, PID, SoftTorque, Z-Torque."""

import math

import gymnasium as gym
import numpy as np
import pytest

import drill_env  # noqa: F401  (registers the ids)
from agents import SURFACE_SIGNALS, run_episode
from agents.controllers import fixed
from agents.controllers.fixed import FixedAbsorber, OpenLoop, tune_absorber
from agents.controllers.pid import PIDController, pi_for_margin, table_admittance, table_loop_roots
from agents.controllers.softtorque import (SoftTorque, ZTorque, pipe_impedance,
                                           sampled_loop_roots, torsional_frequency)
from drill_env.analysis.linear import linearize
from drill_env.sim.simulator import Scenario

from chaos_util import clearly_below, kicked_metrics, mean_se

CONTROL_DT = 0.05
SMALL_GRID = {"k_pcts": (1.0, 100.0), "c_pcts": (25.0, 100.0)}
CLASSES = (OpenLoop, FixedAbsorber, PIDController, SoftTorque, ZTorque)


def make(obs="full", episode_s=10.0, **kw):
    steps = int(round(episode_s / CONTROL_DT))
    return gym.make("DrillString-v0", obs=obs, episode_s=episode_s, max_episode_steps=steps,
                    **kw)


def build(cls, env):
    if cls is FixedAbsorber:
        return cls.from_env(env, tune_kw=dict(SMALL_GRID, episode_s=10.0))
    return cls.from_env(env)


class Recorder:
    """Wraps a controller, checks every action against the box and keeps them."""

    def __init__(self, ctrl, space):
        self.ctrl, self.space, self.actions = ctrl, space, []

    def reset(self, seed=None):
        self.ctrl.reset(seed)

    def act(self, obs, info):
        a = self.ctrl.act(obs, info)
        self.actions.append(np.array(a))
        return a


@pytest.mark.parametrize("obs", ["full", "surface"])
@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.name)
def test_controller_runs_an_episode(cls, obs):
    env = make(obs)
    ctrl = build(cls, env)
    assert obs in ctrl.obs_modes and ctrl.obs_mode == obs
    assert ctrl.action_set == "full" and ctrl.kind == "classical"
    rec = Recorder(ctrl, env.action_space)
    res = run_episode(env, rec, seed=0)
    assert res.steps == 200 and not res.metrics["terminated"]
    A = np.array(rec.actions)
    assert A.shape == (200, 4) and A.dtype == np.float32
    assert np.all(np.isfinite(A)) and np.all(A >= -1) and np.all(A <= 1)
    for k in ("si_bha", "si_bit", "stick_fraction"):
        assert math.isfinite(res.metrics[k])


def test_names():
    assert [c.name for c in CLASSES] == ["open_loop", "fixed_absorber", "pid", "soft_torque",
                                        "z_torque"]


@pytest.mark.parametrize("cls", CLASSES[1:], ids=lambda c: c.name)
def test_surface_controllers_read_only_surface_signals(cls):
    """In surface mode a controller sees only SURFACE_SIGNALS: hand it an info whose
    signals lack every downhole entry -- it must still act (so it never reads them)."""
    env = make("surface", episode_s=2.0)
    ctrl = build(cls, env)
    obs, info = env.reset(seed=0)
    ctrl.reset(0)
    for _ in range(5):
        surf = {k: info[k] for k in SURFACE_SIGNALS}
        a = ctrl.act(obs, surf)
        obs, _, _, _, info = env.step(a)


def test_surface_mode_blocks_downhole_access():
    class Cheater(PIDController):
        name = "cheater"

        def act(self, obs, info):
            self.measure(info)["w"]  # the bit speed: downhole
            return super().act(obs, info)

    env = make("surface", episode_s=1.0)
    c = Cheater.from_env(env)
    obs, info = env.reset(seed=0)
    with pytest.raises(KeyError):
        c.act(obs, info)
    full = make("full", episode_s=1.0)
    c = Cheater.from_env(full)
    obs, info = full.reset(seed=0)
    c.act(obs, info)  # allowed with the full observation


def test_from_env_tuning_is_deterministic():
    env = make()
    for cls in (PIDController, SoftTorque, ZTorque):
        a, b = cls.from_env(env).tuning, cls.from_env(env).tuning
        assert a == b
    sc = Scenario.paper()
    fixed._CACHE.clear()
    r1 = tune_absorber(sc, episode_s=5.0, **SMALL_GRID)
    fixed._CACHE.clear()
    r2 = tune_absorber(sc, episode_s=5.0, **SMALL_GRID)
    assert r1 == r2
    assert tune_absorber(sc, episode_s=5.0, **SMALL_GRID) == r1  # memory cache


def test_tune_absorber_json_cache(tmp_path):
    sc = Scenario.paper()
    path = tmp_path / "absorber.json"
    fixed._CACHE.clear()
    r1 = tune_absorber(sc, episode_s=3.0, cache_file=path, **SMALL_GRID)
    assert path.exists()
    fixed._CACHE.clear()
    r2 = tune_absorber(sc, episode_s=3.0, cache_file=path, **SMALL_GRID)
    assert r1 == r2
    g = np.array(r1["grid"], dtype=float)
    assert g.shape == (2, 2) and r1["si"] == np.nanmin(g)


def test_tuned_fixed_absorber_beats_open_loop():
    env = make(episode_s=20.0)
    fa = FixedAbsorber.from_env(env, tune_kw=dict(SMALL_GRID, episode_s=20.0))
    assert (fa.k_pct, fa.c_pct) != (100.0, 100.0)
    si_fa = run_episode(env, fa, seed=0).metrics["si_bha"]
    si_ol = run_episode(env, OpenLoop.from_env(env), seed=0).metrics["si_bha"]
    assert si_fa < 0.85 * si_ol, (si_fa, si_ol)  # 20 s: 0.671 vs 0.829 (K 1 %, C 25 %)
    # the grid's SI of the chosen point is the episode's (same start, horizon, inputs)
    assert si_fa == pytest.approx(fa.tuning["si"], rel=0.05)


def test_given_absorber_is_held():
    env = make(episode_s=1.0)
    fa = FixedAbsorber.from_env(env, k_pct=0.4, c_pct=50)
    assert fa.tuning is None
    obs, info = env.reset(seed=0)
    obs, _, _, _, info = env.step(fa.act(obs, info))
    p = env.unwrapped.scenario.params
    assert info["input_k_mr"] == pytest.approx(p.k_mr(0.004), rel=1e-5)
    assert info["input_c_mr"] == pytest.approx(p.c_mr(0.5), rel=1e-5)


def test_open_loop_holds_the_nominal_inputs():
    env = make(episode_s=1.0, kmr_pct=0.4, cmr_pct=100)
    ol = OpenLoop.from_env(env)
    obs, info = env.reset(seed=0)
    a = ol.act(obs, info)
    np.testing.assert_allclose(a[:2], 0.0, atol=1e-6)
    sc = env.unwrapped.scenario
    phys = env.unwrapped.action_to_physical(a)
    assert phys["k_mr"] == pytest.approx(sc.k_mr, rel=1e-5)
    assert phys["c_mr"] == pytest.approx(sc.c_mr, rel=1e-5)


def test_tuning_rules():
    sc = Scenario.paper()
    p = sc.params
    assert pipe_impedance(p) == pytest.approx(302.29, rel=1e-3)
    f = torsional_frequency(sc)
    assert f == pytest.approx(2.593 / (2 * math.pi), rel=5e-3)
    env = make(episode_s=1.0)
    st = SoftTorque.from_env(env)
    w_s = 2 * math.pi * f
    # K&N: Kp = Z, Ki = w_s^2 J_v; the virtual inertia J_v = Z/(2 w_s) (Q = 1/2)
    assert st.kp == pytest.approx(pipe_impedance(p))
    assert st.J_v == pytest.approx(pipe_impedance(p) / (2 * w_s))
    assert st.ki == pytest.approx(w_s ** 2 * st.J_v)
    # ... whose compliance s/(J_v s^2 + Kp s + Ki) has the double real pole -w_s
    np.testing.assert_allclose(np.roots([st.J_v, st.kp, st.ki]), [-w_s, -w_s], rtol=1e-4)
    # the speed PI meets its 1 Hz / 60 deg spec on the loop it closes (with F T_s)
    w1 = 2 * math.pi * 1.0
    L1 = (st.kp_speed + st.ki_speed / (1j * w1)) * st._speed_plant(linearize(sc), 1j * w1)
    assert abs(L1) == pytest.approx(1.0, rel=1e-9)
    assert 180 + math.degrees(np.angle(L1)) == pytest.approx(60.0, abs=1e-6)
    for kw in ({"structure": "torque"}, {"inertia": "table"}):  # the rule on the table
        assert SoftTorque.from_env(env, **kw).ki == pytest.approx(w_s ** 2 * p.J_rt_eff)
    with pytest.raises(ValueError):
        SoftTorque.from_env(env, structure="voltage")
    assert SoftTorque.from_env(env, impedance="lumped").kp == pytest.approx(
        math.sqrt(p.K * p.J))
    # PI design hits the requested crossover and margin on the exact delayed model
    lm = linearize(sc)
    w_c = 2 * math.pi * 0.1
    P = table_admittance(lm, 1j * w_c)
    kp, ki = pi_for_margin(P, w_c, 60.0)
    L = (kp + ki / (1j * w_c)) * P
    assert abs(L) == pytest.approx(1.0, rel=1e-9)
    assert 180 + math.degrees(np.angle(L)) == pytest.approx(60.0, abs=1e-6)
    pid = PIDController.from_env(env)
    assert (pid.kp, pid.ki) == pytest.approx((kp, ki))
    with pytest.raises(ValueError):
        pi_for_margin(1.0, 1.0, 60.0)  # a static plant: a PI cannot lag 120 deg


def test_linear_design_checks():
    """Closed-loop torsional roots on the linear model (the docstrings' numbers)."""
    sc = Scenario.paper()
    env = make(episode_s=1.0)
    pid, zt = PIDController.from_env(env), ZTorque.from_env(env)

    def torsional(ev):
        return [e for e in ev if 1.0 < abs(e.imag) < 4.0]

    ev_pid = table_loop_roots(sc, pid.kp, pid.ki, k=60)
    assert max(e.real for e in torsional(ev_pid)) < -0.02
    ev_z = table_loop_roots(sc, zt.kp, zt.ki, z=zt.Z, k=60)
    assert max(e.real for e in torsional(ev_z)) < -1.0
    # SoftTorque, sampled at the control period (its own discrete equations):
    # the torque-PI form is unstable at 20 Hz, the SoftSpeed form damps the mode

    def slow(ev, hi):  # the torsional and speed/compliance pairs (upper half plane)
        return [e for e in ev if 0.5 < e.imag < hi and e.real > -5.0]

    ev_t = sampled_loop_roots(SoftTorque.from_env(env, structure="torque"), sc, k=40)
    pairs = slow(ev_t, 4.0)  # +0.108 + 2.950i, +0.078 + 2.292i
    assert len(pairs) == 2 and min(e.real for e in pairs) > 0.05
    st = SoftTorque.from_env(env)
    low = slow(sampled_loop_roots(st, sc, k=40), 8.0)
    assert len(low) == 2 and max(e.real for e in low) < -0.5  # -0.57 + 1.05i, -1.16 + 5.05i


@pytest.mark.chaos
def test_closed_loop_reduces_stick_slip():
    """Over 25 s at the critical point: Z-Torque removes sticking and lowers the SI,
    PID lowers the stick fraction; SoftTorque (SoftSpeed on the speed loop) removes
    sticking and lowers the SI too.  Means over :data:`chaos_util.K_STARTS` perturbed
    starts (a single stick-slip episode's figures move with the last bit of its
    start), two standard errors apart."""
    res = {c.name: kicked_metrics(lambda: make(episode_s=25.0), lambda env, c=c: build(c, env))
           for c in (OpenLoop, PIDController, SoftTorque, ZTorque)}
    st = {name: mean_se(rows, "stick_fraction") for name, rows in res.items()}
    si = {name: mean_se(rows, "si_bha") for name, rows in res.items()}
    ol_st, ol_si = st["open_loop"], si["open_loop"]
    assert ol_st[0] - 2 * ol_st[1] > 0.03 and ol_si[0] - 2 * ol_si[1] > 0.7, (st, si)
    assert clearly_below(st["z_torque"], ol_st, 0.2), st
    assert clearly_below(si["z_torque"], ol_si), si
    assert clearly_below(st["pid"], ol_st), st
    assert clearly_below(st["soft_torque"], ol_st, 0.2), st
    assert clearly_below(si["soft_torque"], ol_si, 0.95), si


@pytest.mark.chaos
def test_composite_takes_each_part_s_channels_and_beats_both():
    """SoftTorque + an absorber tuned with it in the loop: the table/drawworks
    actions are SoftTorque's, the absorber actions the absorber part's, and over
    25 s from developed stick-slip the combination is smoother (SI bha) than either
    part alone (measured 0.35 vs 0.77 SoftTorque, 0.70 the same absorber alone)."""
    from agents.controllers import registry
    from agents.controllers.composite import Composite

    env = make(episode_s=25.0)
    env.reset(seed=0)
    comp = Composite.from_env(env, closed_loop_grid=((0.3, 1.0), (25.0,)))
    assert comp.tuning["k_pct"] == 0.3 and comp.tuning["c_pct"] == 25.0
    soft, absorber = comp.parts
    assert (soft.name, absorber.name) == ("soft_torque", "fixed_absorber")
    assert (absorber.k_pct, absorber.c_pct) == (0.3, 25.0)
    res = {}
    for name, ctrl in (("composite", comp), ("soft", SoftTorque.from_env(env)),
                       ("absorber", FixedAbsorber.from_env(env, k_pct=0.3, c_pct=25.0))):
        rec = Recorder(ctrl, env.action_space)
        res[name] = (run_episode(env, rec, seed=0).metrics, np.array(rec.actions))
    assert res["composite"][0]["si_bha"] == pytest.approx(comp.tuning["si"], rel=1e-12)
    # the composite's first action: SoftTorque's voltages, the absorber's setting
    a_c, a_s, a_a = (res[k][1][0] for k in ("composite", "soft", "absorber"))
    np.testing.assert_array_equal(a_c[:2], a_s[:2])
    np.testing.assert_array_equal(a_c[2:], a_a[2:])
    # smoother than either part: means over perturbed starts (chaos_util), not the one
    # chaotic episode above
    si = {name: mean_se(kicked_metrics(lambda: env, lambda e, c=ctrl: c), "si_bha")
          for name, ctrl in (("composite", comp), ("soft", SoftTorque.from_env(env)),
                             ("absorber", FixedAbsorber.from_env(env, k_pct=0.3,
                                                                 c_pct=25.0)))}
    assert clearly_below(si["composite"], si["soft"], 0.6), si
    assert clearly_below(si["composite"], si["absorber"], 0.6), si
    assert registry.get("soft_torque_absorber").target == "agents.controllers.composite:Composite"
    with pytest.raises(ValueError, match="action_set"):
        Composite.from_env(gym.make("DrillString-v0", action_set="absorber"))
