"""Tests of the scalar Gymnasium environment DrillString-v0 (drill_env.envs.drill_string / core)."""

import math
import pickle
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import gymnasium as gym

import drill_env  # noqa: F401  (registers the ids)
from drill_env.sim import dynamics as dyn
from drill_env.task.rig import (ActionMap, RigBatch, SmoothnessReward, Termination,
                                TWIST_OFF_TORQUE, INFO_KEYS, INPUT_INFO_KEYS)
from drill_env.envs.drill_string import DrillStringEnv
from drill_env.envs.registration import ENV_IDS, MAX_EPISODE_STEPS
from drill_env.sim.simulator import RPM, Scenario, steady_start

# every registered configuration, plus the surface-observation variant of each action set
CONFIGS = [(env_id, {}) for env_id in ENV_IDS] + [
    ("DrillString-v0", {"obs": "surface"}),
    ("DrillString-Absorber-v0", {"obs": "surface"}),
]
SPACE_WORDS = ("space", "bound", "dtype", "infinity", "precision", "normaliz", "symmetric",
               "float32", "shape")


def _space_warnings(records):
    return [str(r.message) for r in records
            if any(w in str(r.message).lower() for w in SPACE_WORDS)]


def _rollout(env, actions, seed=0, options=None):
    obs, info = env.reset(seed=seed, options=options)
    out = [(obs, 0.0, False, False, info)]
    for a in actions:
        out.append(env.step(a))
        if out[-1][2] or out[-1][3]:
            break
    return out


def _same_rollouts(r1, r2):
    assert len(r1) == len(r2)
    for (o1, rw1, te1, tr1, i1), (o2, rw2, te2, tr2, i2) in zip(r1, r2):
        assert o1.dtype == o2.dtype == np.float32
        assert np.array_equal(o1, o2)
        assert rw1 == rw2 and te1 == te2 and tr1 == tr2
        assert i1 == i2


# -- registration, spaces ----------------------------------------------------------------
def test_registration_and_spaces():
    for env_id, kwargs in ENV_IDS.items():
        spec = gym.spec(env_id)
        assert spec.max_episode_steps == MAX_EPISODE_STEPS == 1200
        assert spec.vector_entry_point == "drill_env.envs.vector:DrillStringVectorEnv"
    env = gym.make("DrillString-v0")
    assert env.action_space == gym.spaces.Box(-1, 1, (4,), np.float32)
    assert env.observation_space.shape == (18,) and env.observation_space.dtype == np.float32
    base = env.unwrapped
    assert len(base.obs_names) == 18 and base.downhole_mask.sum() == 6
    assert base.action_names == ("v_cd", "v_c", "k_mr", "c_mr")
    assert gym.make("DrillString-Absorber-v0").unwrapped.action_names == ("k_mr", "c_mr")
    assert gym.make("DrillString-Surface-v0").unwrapped.action_names == ("v_cd", "v_c")
    surf = gym.make("DrillString-v0", obs="surface").unwrapped
    assert surf.observation_space.shape == (12,)
    assert not surf.downhole_mask.any()
    assert set(surf.obs_names) == {n for n, g in zip(base.obs_names, base.obs_groups)
                                   if g != "downhole"}
    assert 0.05 * 1200 == 60.0 and base.control_dt == 0.05


@pytest.mark.parametrize("env_id,kwargs", CONFIGS)
def test_gymnasium_env_checker(env_id, kwargs):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, **kwargs)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # also renders every declared mode via the spec
    assert _space_warnings(rec) == []
    # the checker's own warnings (gymnasium logger): none at all
    assert [str(r.message) for r in rec if "WARN" in str(r.message)] == []


@pytest.mark.parametrize("env_id,kwargs", CONFIGS)
def test_sb3_env_checker(env_id, kwargs):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(env_id, **kwargs)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        sb3_checker.check_env(env, warn=True)
    assert _space_warnings(rec) == []


# -- determinism, pickling ------------------------------------------------------------------
def test_same_seed_same_episode():
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1.2, 1.2, (40, 4)).astype(np.float32)
    opts = {"randomize": {"eps_mpa": (40, 50), "kmr_pct": (0.3, 3, "log")},
            "start": "equilibrium", "settle_s": 1.0}
    r1 = _rollout(gym.make("DrillString-v0"), actions, seed=11, options=opts)
    r2 = _rollout(gym.make("DrillString-v0"), actions, seed=11, options=opts)
    _same_rollouts(r1, r2)
    # and a second episode of the same env object with the same seed
    env = gym.make("DrillString-v0")
    _rollout(env, actions[:5], seed=4)
    _same_rollouts(_rollout(env, actions, seed=11, options=opts), r1)
    # another seed draws another scenario
    r3 = _rollout(gym.make("DrillString-v0"), actions[:1], seed=12, options=opts)
    assert not np.array_equal(r3[0][0], r1[0][0])


def test_pickle_mid_episode_continues_identically():
    env = gym.make("DrillString-v0")
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    for a in rng.uniform(-1, 1, (10, 4)):
        env.step(a)
    clone = pickle.loads(pickle.dumps(env))
    for a in rng.uniform(-1, 1, (15, 4)):
        s1, s2 = env.step(a), clone.step(a)
        assert np.array_equal(s1[0], s2[0]) and s1[1:] == s2[1:]
    # a fresh unwrapped env with a render mode pickles too (figure dropped)
    raw = DrillStringEnv(render_mode="rgb_array")
    raw.reset(seed=0)
    raw.render()
    clone = pickle.loads(pickle.dumps(raw))
    assert clone.render().shape == raw.render().shape


# -- actions -----------------------------------------------------------------------------------
def test_action_mapping_and_clipping():
    env = DrillStringEnv()
    env.reset(seed=0)
    sc = env.scenario
    lo = env.action_to_physical([-1, -1, -1, -1])
    hi = env.action_to_physical([1, 1, 1, 1])
    mid = env.action_to_physical([0, 0, 0, 0])
    assert lo["v_cd"] == 0.0 and hi["v_cd"] == pytest.approx(1.5 * sc.v_cd)
    assert lo["v_c"] == 0.0 and hi["v_c"] == pytest.approx(2.0 * sc.v_c)
    assert mid["v_cd"] == pytest.approx(sc.v_cd) and mid["v_c"] == pytest.approx(sc.v_c)
    assert lo["k_mr"] == pytest.approx(1e-5 * 7.54e9) and hi["k_mr"] == pytest.approx(7.54e9)
    assert lo["c_mr"] == pytest.approx(1e-2 * 5.13e4) and hi["c_mr"] == pytest.approx(5.13e4)
    assert mid["k_mr"] == pytest.approx(10**-2.5 * 7.54e9)
    a = env.physical_to_action(k_mr=0.004 * 7.54e9, c_mr=5.13e4)
    back = env.action_to_physical(a)
    assert back["k_mr"] == pytest.approx(0.004 * 7.54e9, rel=1e-6)
    assert back["v_cd"] == pytest.approx(sc.v_cd)
    # out-of-range actions are clipped: same trajectory as the clipped action
    e1, e2 = DrillStringEnv(), DrillStringEnv()
    e1.reset(seed=0)
    e2.reset(seed=0)
    s1 = e1.step(np.array([5.0, -7.0, 2.0, 1.5], np.float32))
    s2 = e2.step(np.array([1.0, -1.0, 1.0, 1.0], np.float32))
    assert np.array_equal(s1[0], s2[0]) and s1[1] == s2[1]
    assert all(s1[4][k] == s2[4][k] for k in INPUT_INFO_KEYS)
    assert s1[4]["input_v_cd"] == pytest.approx(1.5 * sc.v_cd)
    assert s1[4]["input_v_c"] == 0.0


@pytest.mark.parametrize("bad", [[np.nan, 0, 0, 0], [0, np.inf, 0, 0], [0, 0, -np.inf, 0]])
def test_nonfinite_action_raises(bad):
    env = DrillStringEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array(bad, dtype=np.float32))


def test_wrong_action_shape_raises():
    env = DrillStringEnv(action_set="absorber")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(4, np.float32))
    with pytest.raises(ValueError):
        env.step("no")


def test_action_sets_hold_the_other_inputs():
    env = DrillStringEnv(action_set="absorber")
    _, info = env.reset(seed=0, options={"wd_rpm": 100.0})
    _, _, _, _, info = env.step(np.array([0.0, 1.0], np.float32))
    sc = env.scenario
    assert sc.wd == pytest.approx(100 * RPM)
    assert info["input_v_cd"] == pytest.approx(sc.v_cd)
    assert info["input_v_c"] == pytest.approx(sc.v_c)
    env = DrillStringEnv(action_set="surface", kmr_pct=0.4, cmr_pct=50.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.2, -0.1], np.float32))
    assert info["input_k_mr"] == pytest.approx(0.004 * 7.54e9)
    assert info["input_c_mr"] == pytest.approx(0.5 * 5.13e4)
    assert info["input_v_cd"] == pytest.approx(1.1 * env.scenario.v_cd)
    assert info["input_v_c"] == pytest.approx(0.9 * env.scenario.v_c)


def test_actuator_lag_and_rate_limit_exact():
    dt, tau = 0.05, 0.2
    am = ActionMap(1, "absorber", dt, tau=tau)
    am.reset_row(0, Scenario.paper(kmr_pct=100, cmr_pct=100))
    z0 = am.z[0, 2]
    assert z0 == pytest.approx(1.0)
    lam = math.exp(-dt / tau)
    c = 1.0 / (1.0 - lam) - tau / dt
    am.apply(np.array([[-1.0, 1.0]]))
    z1 = lam * z0 + (1 - lam) * -1.0
    assert am.z[0, 2] == pytest.approx(z1)
    assert am.z_held[0, 2] == pytest.approx(z0 + c * (z1 - z0))  # exact period mean
    assert 0.5 < c < 1.0
    # the mean of the continuous lag over the period, numerically
    s = np.linspace(0, dt, 20001)
    z_cont = -1.0 + (z0 + 1.0) * np.exp(-s / tau)
    assert am.z_held[0, 2] == pytest.approx(np.trapezoid(z_cont, s) / dt, abs=1e-8)
    # rate limit: at most rate*dt per step (normalised units)
    ar = ActionMap(1, "full", dt, rate=2.0)
    ar.reset_row(0, Scenario.paper())
    for k in range(1, 4):
        ar.apply(np.array([[1.0, 1.0, -1.0, -1.0]]))
        assert ar.z[0, 0] == pytest.approx(min(0.1 * k, 1.0))
        assert ar.z[0, 2] == pytest.approx(1.0 - 0.1 * k)
    # default off: the held input is the command
    off = ActionMap(1, "full", dt)
    off.reset_row(0, Scenario.paper())
    off.apply(np.array([[0.3, -0.2, 0.1, 0.7]]))
    assert np.allclose(off.z_held[0], [0.3, -0.2, 0.1, 0.7])
    with pytest.raises(ValueError):
        ActionMap(1, "full", dt, tau=-1.0)
    with pytest.raises(ValueError):
        ActionMap(1, "nope", dt)


def test_lagged_env_moves_gradually():
    env = DrillStringEnv(action_set="absorber", actuator_tau=0.5)
    env.reset(seed=0)
    k_prev = env.core.actions.U_held[0, 2]
    ks = []
    for _ in range(6):
        _, _, _, _, info = env.step(np.array([-1.0, 1.0], np.float32))
        ks.append(info["input_k_mr"])
    assert ks[0] < k_prev and all(b < a for a, b in zip(ks, ks[1:]))
    assert ks[-1] > 1e-5 * 7.54e9 * 1.01  # still on the way down


# -- reset options -------------------------------------------------------------------------------
@pytest.mark.parametrize("options,match", [
    ({"bogus": 1.0}, "unknown reset option"),
    ({"wd_rpm": -10.0}, "wd_rpm"),
    ({"vd_mm_s": 0.0}, "vd_mm_s"),
    ({"eps_mpa": float("nan")}, "finite"),
    ({"kmr_pct": 1e-4}, "kmr_pct"),
    ({"cmr_pct": 150.0}, "cmr_pct"),
    ({"lp_m": float("inf")}, "finite"),
    ({"start": "hanging"}, "start"),
    ({"settle_s": -1.0}, "settle_s"),
    ({"randomize": {"eps_mpa": (50, 40)}}, "lo"),
    ({"randomize": {"foo": (1, 2)}}, "randomize"),
    ({"randomize": {"ln_mm": 3}}, "randomize"),
    ({"randomize": {"lp_m": (-1, 2)}}, "lp_m"),
])
def test_reset_option_validation(options, match):
    env = DrillStringEnv()
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)


def test_constructor_validation():
    with pytest.raises(ValueError):
        DrillStringEnv(action_set="everything")
    with pytest.raises(ValueError):
        DrillStringEnv(obs="downhole")
    with pytest.raises(ValueError):
        DrillStringEnv(alpha=1.5)
    with pytest.raises(ValueError):
        DrillStringEnv(reward_velocity="top")
    with pytest.raises(ValueError):
        DrillStringEnv(wd_rpm=float("nan"))
    with pytest.raises(ValueError):
        DrillStringEnv(control_dt=0.0)
    with pytest.raises(ValueError):
        DrillStringEnv(render_mode="ansi")


def test_reset_options_set_the_scenario():
    env = DrillStringEnv()
    opts = {"wd_rpm": 90.0, "vd_mm_s": 5.0, "kmr_pct": 1.0, "cmr_pct": 50.0, "eps_mpa": 50.0,
            "sigma_mpa": 40.0, "kc_mn_m": 30.0, "ln_mm": 1.0, "lp_m": 1500.0,
            "start": "equilibrium", "settle_s": 0.5}
    obs, info = env.reset(seed=0, options=opts)
    sc = env.scenario
    p = sc.params
    assert sc.wd == pytest.approx(90 * RPM) and sc.vd == pytest.approx(5e-3)
    assert sc.k_frac == pytest.approx(0.01) and sc.c_frac == pytest.approx(0.5)
    assert (p.eps, p.sigma, p.k_c, p.l_n, p.L_p) == pytest.approx((50e6, 40e6, 30e6, 1e-3, 1500))
    assert info["t"] == 0.0 and np.all(np.isfinite(obs))
    # set-point entries of the observation
    names = env.obs_names
    assert obs[names.index("wd")] == pytest.approx(90 / 120 - 1, abs=1e-6)
    assert obs[names.index("vd")] == pytest.approx(5 / 7 - 1, abs=1e-6)
    # the next plain reset is back at the constructor defaults
    env.reset(seed=0, options={"start": "equilibrium", "settle_s": 0.0})
    assert env.scenario.wd == pytest.approx(120 * RPM) and env.scenario.params.L_p == 1000.0


def test_randomize_draws_from_env_rng():
    env = DrillStringEnv(randomize={"eps_mpa": (30.0, 60.0), "kmr_pct": (0.1, 10.0, "log")},
                         start="equilibrium", settle_s=0.0)
    vals = []
    for seed in (1, 1, 2):
        env.reset(seed=seed)
        vals.append(dict(env.core.episodes[0].values))
    assert vals[0] == vals[1] and vals[0] != vals[2]
    for v in vals:
        assert 30 <= v["eps_mpa"] <= 60 and 0.1 <= v["kmr_pct"] <= 10
    env.reset()  # continues the RNG: another draw
    assert env.core.episodes[0].values != vals[0]
    # an explicit option wins over the range
    env.reset(seed=1, options={"eps_mpa": 45.0})
    assert env.core.episodes[0].values["eps_mpa"] == 45.0


def test_steady_start_is_the_cached_state():
    env = DrillStringEnv()
    env.reset(seed=0)
    st = steady_start(Scenario.paper())
    assert np.array_equal(env.batch.Y[0], st.y)
    assert np.array_equal(env.batch.PROF[0], st.profile)


# -- reward, info, termination ---------------------------------------------------------------------
def test_info_contents():
    env = DrillStringEnv()
    _, info0 = env.reset(seed=0)
    _, _, _, _, info = env.step(env.physical_to_action())
    for key in INFO_KEYS + dyn.OBS_NAMES + INPUT_INFO_KEYS:
        assert key in info and key in info0
    # flat: every value a Python scalar (no nested dicts), the keys exactly these
    assert set(info) == set(INFO_KEYS) | set(dyn.OBS_NAMES) | set(INPUT_INFO_KEYS)
    assert all(isinstance(v, (bool, float)) for v in info.values())
    assert INPUT_INFO_KEYS == ("input_v_cd", "input_v_c", "input_k_mr", "input_c_mr")
    # the held inputs are what the kernel holds
    for k in ("v_cd", "v_c", "k_mr", "c_mr"):
        assert info["input_" + k] == pytest.approx(info[k], rel=1e-12)
    assert isinstance(info["stick"], bool) and isinstance(info["off_bottom"], bool)
    assert all(isinstance(info[k], float) for k in INFO_KEYS if k not in ("stick", "off_bottom"))
    assert info["t"] == pytest.approx(0.05)
    assert info["wob"] == info["wob"] > 0


def test_reward_integrates_exactly():
    """Per-step rewards are exact control-period means of the integrand; the sum is -N SI^2."""
    r = SmoothnessReward(alpha=0.3, velocity="bit", control_dt=0.1)
    a0 = np.zeros((1, dyn.NACC))
    a1 = np.zeros((1, dyn.NACC))
    a1[0, dyn.A_EW2], a1[0, dyn.A_EVB2], a1[0, dyn.A_EVA2], a1[0, dyn.A_TIME] = 0.02, 0.05, 9.0, 0.1
    assert r(a0, a1)[0] == pytest.approx(-(0.3 * 0.02 + 0.7 * 0.05) / 0.1)
    assert r.si(a1)[0] == pytest.approx(math.sqrt((0.3 * 0.02 + 0.7 * 0.05) / 0.1))


@pytest.mark.chaos
def test_rigid_absorber_shows_stick_slip():
    env = gym.make("DrillString-v0")
    env.reset(seed=0)
    a = env.unwrapped.physical_to_action()  # nominal voltages, K = C = 100 %
    sticks, w = [], []
    for _ in range(200):  # 10 s: four stick-slip cycles
        _, _, term, trunc, info = env.step(a)
        assert not term and not trunc
        sticks.append(info["stick"])
        w.append(info["w"])
    wd = 120 * RPM
    assert any(sticks) and not all(sticks)
    assert min(w) < 0.01 * wd and max(w) > 1.5 * wd
    assert info["ssi"] > 0.8 and info["stick_fraction"] > 0.02
    assert info["si_bha"] > 0.3
    assert info["input_k_mr"] == pytest.approx(7.54e9)


def test_soft_absorber_drills_smoothly_return_is_minus_n_si2():
    env = gym.make("DrillString-Absorber-v0")
    env.reset(seed=0, options={"kmr_pct": 0.4, "cmr_pct": 100.0})
    a = env.unwrapped.physical_to_action(k_mr=0.004 * 7.54e9, c_mr=5.13e4)
    ret, n = 0.0, 0
    while True:
        _, r, term, trunc, info = env.step(a)
        ret += r
        n += 1
        assert not term
        if trunc:
            break
    assert n == 1200 and info["t"] == pytest.approx(60.0)
    si = info["si_bha"]
    assert si < 0.1
    assert not info["stick"] and info["stick_fraction"] == 0.0
    assert ret == pytest.approx(-n * si**2, rel=1e-6)
    assert info["rop"] == pytest.approx(7.06e-3, rel=0.02)


def test_termination_twist_off_and_charge():
    env = DrillStringEnv(twist_off_torque=6e3)  # below the stick-slip torque peaks
    env.reset(seed=0)
    a = env.physical_to_action()
    for k in range(1, 400):
        _, r, term, trunc, info = env.step(a)
        if term:
            break
    assert term and "twist-off" in info["termination"]
    assert abs(info["surface_torque"]) > 6e3
    assert r <= -(1200 - k) + 1e-9  # the remaining steps are charged as a stopped rig
    env0 = DrillStringEnv(twist_off_torque=6e3, charge_remaining=0.0)
    env0.reset(seed=0)
    for _ in range(k):
        _, r0, term0, _, _ = env0.step(a)
    assert term0 and r0 > -5.0
    assert TWIST_OFF_TORQUE == pytest.approx(57.3e3)


def test_termination_on_divergence_status():
    b = RigBatch(3, n_cells=64)
    b.STATUS[1] = dyn.NONFINITE
    b.OBS[2, dyn.O_STQ] = -1e5
    term, reasons = Termination()(b)
    assert term.tolist() == [False, True, True]
    assert reasons[0] is None and "divergence" in reasons[1] and "twist-off" in reasons[2]
    assert not Termination(None)(b)[0][2]


def test_equilibrium_start_and_render():
    env = DrillStringEnv(render_mode="rgb_array", start="equilibrium", settle_s=1.0,
                         kmr_pct=0.4)
    obs, info = env.reset(seed=0)
    assert info["t"] == 0.0
    # on the analytic steady motion: every deviation near zero
    assert np.max(np.abs(obs[:12])) < 0.05
    for _ in range(5):
        env.step(env.physical_to_action())
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[:2] == (480, 640) and frame.std() > 0
    env.close()


# -- property: random actions never give NaN/inf ---------------------------------------------------
_ENVS = {}


def _cached_env(action_set):
    if action_set not in _ENVS:
        _ENVS[action_set] = DrillStringEnv(action_set=action_set)
    return _ENVS[action_set]


@settings(max_examples=20, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(action_set=st.sampled_from(["full", "absorber", "surface"]),
       seed=st.integers(0, 2**16),
       actions=st.lists(st.lists(st.floats(-1.5, 1.5, allow_nan=False), min_size=4, max_size=4),
                        min_size=1, max_size=15))
def test_random_actions_never_nonfinite(action_set, seed, actions):
    env = _cached_env(action_set)
    obs, _ = env.reset(seed=seed)
    assert np.all(np.isfinite(obs))
    dim = env.action_space.shape[0]
    for a in actions:
        obs, r, term, trunc, info = env.step(np.array(a[:dim], dtype=np.float32))
        assert obs in env.observation_space
        assert np.all(np.isfinite(obs)) and math.isfinite(r)
        assert all(math.isfinite(info[k]) for k in dyn.OBS_NAMES)
        if term:
            break
