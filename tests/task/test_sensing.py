"""Information-structure presets (drill_env.task.sensing): full/surface unchanged, the field
preset's telemetry, quantisation, dropouts, noise, actuators, determinism, vector ==
scalar."""

import math

import numpy as np
import pytest

from drill_env.envs.drill_string import DrillStringEnv
from drill_env.sim.options import OptionError
from drill_env.task.sensing import LOCAL_NAMES, FieldSensing
from drill_env.envs.vector import DrillStringVectorEnv

QUIET = FieldSensing(noise_surface=0.0, noise_downhole=0.0, dropout=0.0, update_s=0.5,
                     delay_s=0.75)


def _run(env, actions, seed=0):
    obs, _ = env.reset(seed=seed)
    out, rew, clean, local = [obs], [], [_clean(env)], [env.unwrapped.core.local_obs()[0]]
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rew.append(r)
        clean.append(_clean(env))
        local.append(env.unwrapped.core.local_obs()[0])
        assert not term
    return np.array(out), np.array(rew), np.array(clean), np.array(local)


def _clean(env):
    core = env.unwrapped.core
    return core.observer(core.batch, core.batch.T)[0].copy()


def _actions(n, dim=4, seed=1):
    return np.random.default_rng(seed).uniform(-1, 1, (n, dim)).astype(np.float32)


@pytest.mark.parametrize("kw, ref", [({"sensing": "full"}, {}),
                                     ({"sensing": "surface"}, {"obs": "surface"})])
def test_full_and_surface_presets_are_the_former_envs(kw, ref):
    acts = _actions(30)
    a = _run(DrillStringEnv(episode_s=5.0, **kw), acts)
    b = _run(DrillStringEnv(episode_s=5.0, **ref), acts)
    for x, y in zip(a[:2], b[:2]):
        assert np.array_equal(x, y)
    env = DrillStringEnv(**kw)
    assert env.unwrapped.obs_set == kw["sensing"]
    assert not env.unwrapped.core.actions.lagged


def test_field_spaces_and_actuator_defaults():
    env = DrillStringEnv(sensing="field")
    u = env.unwrapped
    assert u.obs_names[-1] == "mwd_age" and len(u.obs_names) == 19
    assert env.observation_space.shape == (19,)
    assert u.obs_groups[-1] == "telemetry"
    assert u.downhole_mask.sum() == 6
    assert u.obs_set == "field"
    am = u.core.actions
    assert np.array_equal(am.tau, [0.0, 0.0, 0.03, 0.03])
    assert np.array_equal(am.rate, [2.0, 2.0, math.inf, math.inf])
    # explicit actuator arguments win over the preset's
    am2 = DrillStringEnv(sensing="field", actuator_tau=0.0, actuator_rate=math.inf).unwrapped
    assert not am2.core.actions.lagged


def test_option_errors():
    with pytest.raises(OptionError, match="contradicts"):
        DrillStringEnv(sensing="field", obs="full")
    with pytest.raises(OptionError, match="contradicts"):
        DrillStringEnv(sensing="surface", obs="full")
    with pytest.raises(OptionError, match="sensing must be one of"):
        DrillStringEnv(sensing="mwd")
    with pytest.raises(OptionError, match="sensing.dropout"):
        DrillStringEnv(sensing=FieldSensing(dropout=1.0))
    with pytest.raises(TypeError, match="sensing"):
        DrillStringEnv(model="rgd", sensing="field")


def test_telemetry_delivers_delayed_quantised_frames():
    env = DrillStringEnv(sensing=QUIET, episode_s=10.0)
    sn = env.unwrapped.core.sensing
    U, D, q = sn.U, sn.D, sn.q
    assert (U, D) == (10, 15)
    obs, _, clean, _ = _run(env, _actions(80))
    dh = np.flatnonzero(env.unwrapped.downhole_mask)
    surf = [j for j, g in enumerate(env.unwrapped.obs_groups) if g == "surface"]
    quant = QUIET.lo + np.round((np.clip(clean[:, dh].astype(np.float64), QUIET.lo, QUIET.hi) - QUIET.lo) / q) * q
    for k in range(len(obs)):
        j = max((k - D) // U, 0) if k >= D else 0
        np.testing.assert_array_equal(obs[k, dh], quant[j * U].astype(np.float32))
        assert obs[k, -1] == np.float32((k - j * U) * 0.05 / 10.0)
        # surface, actuator and set-point entries: exact, at the control rate
        np.testing.assert_array_equal(obs[k, :18][surf], clean[k][surf])
        np.testing.assert_array_equal(obs[k, 12:18], clean[k, 12:18])
    # the values lie on the 8-bit grid of [lo, hi]
    n = (obs[:, dh].astype(np.float64) - QUIET.lo) / q
    assert np.allclose(n, np.round(n), atol=1e-4) and n.min() >= 0 and n.max() <= 255


def test_dropouts_hold_the_last_frame():
    spec = QUIET.replace(dropout=0.5)
    env = DrillStringEnv(sensing=spec, episode_s=20.0)
    sn = env.unwrapped.core.sensing
    U, D, q = sn.U, sn.D, sn.q
    obs, _, clean, _ = _run(env, _actions(300), seed=4)
    dh = np.flatnonzero(env.unwrapped.downhole_mask)
    quant = (spec.lo + np.round((np.clip(clean[:, dh].astype(np.float64), spec.lo, spec.hi) - spec.lo) / q) * q
             ).astype(np.float32)
    held = lost = 0
    for k in range(1, len(obs)):
        arrival = k >= D and (k - D) % U == 0 and k > D
        if arrival and np.array_equal(obs[k, dh], quant[(k - D) // U * U]) and \
                obs[k, -1] == np.float32(D * 0.05 / 10.0):
            held += 1
        else:  # no arrival, or a lost frame: the previous values, one period older
            np.testing.assert_array_equal(obs[k, dh], obs[k - 1, dh])
            assert obs[k, -1] == pytest.approx(obs[k - 1, -1] + 0.005, abs=1e-6)
            lost += arrival
    assert held > 5 and lost > 5  # ~half of ~28 frames each


def test_noise_statistics():
    acts = _actions(400)
    noisy = _run(DrillStringEnv(sensing="field", episode_s=30.0), acts, seed=2)
    clean = _run(DrillStringEnv(sensing=FieldSensing(noise_surface=0.0, noise_downhole=0.0),
                                episode_s=30.0), acts, seed=2)
    # the same physics (noise never reaches the plant) and the same frame losses
    np.testing.assert_array_equal(noisy[1], clean[1])
    env = DrillStringEnv(sensing="field")
    groups = np.array(env.unwrapped.obs_groups)
    surf = groups == "surface"
    e = (noisy[0][:, surf].astype(np.float64) - clean[0][:, surf])
    assert abs(e.mean()) < 0.001 and e.std() == pytest.approx(0.01, rel=0.05)
    exact = ~np.isin(groups, ("surface", "downhole"))
    np.testing.assert_array_equal(noisy[0][:, exact], clean[0][:, exact])
    # downhole-local signals: noise_downhole on the 7 measured entries, none on the rest
    el = (noisy[3].astype(np.float64) - clean[3])[:, :7]
    inside = np.abs(clean[3][:, :7]) < 9.5  # not at the clip (a soft absorber's stroke is)
    assert el[inside].std() == pytest.approx(0.02, rel=0.05) and abs(el[inside].mean()) < 0.002
    np.testing.assert_array_equal(noisy[3][:, 7:], clean[3][:, 7:])
    # telemetry samples carry noise too (quantised): the held frames differ
    dh = groups == "downhole"
    assert not np.array_equal(noisy[0][:, dh], clean[0][:, dh])


def test_same_seed_same_episode_other_seed_other_noise():
    acts = _actions(60)
    a = _run(DrillStringEnv(sensing="field", episode_s=5.0), acts, seed=7)
    b = _run(DrillStringEnv(sensing="field", episode_s=5.0), acts, seed=7)
    c = _run(DrillStringEnv(sensing="field", episode_s=5.0), acts, seed=8)
    for x, y in zip(a, b):
        assert np.array_equal(x, y)
    assert not np.array_equal(a[0], c[0])


def test_vector_equals_scalar_field_with_autoreset():
    n, steps = 3, 70
    kw = dict(sensing=FieldSensing(update_s=0.3, delay_s=0.4, dropout=0.3), episode_s=1.5)
    vec = DrillStringVectorEnv(num_envs=n, **kw)
    envs = [DrillStringEnv(**kw) for _ in range(n)]
    ov, _ = vec.reset(seed=11)
    for i, e in enumerate(envs):
        o, _ = e.reset(seed=11 + i)
        assert np.array_equal(o, ov[i])
    assert np.array_equal(vec.core.local_obs(), np.array([e.unwrapped.core.local_obs()[0]
                                                          for e in envs]))
    acts = _actions(steps * n, seed=5).reshape(steps, n, 4)
    done = np.zeros(n, dtype=bool)
    for k in range(steps):
        ov, rv, tv, trv, _ = vec.step(acts[k])
        for i, e in enumerate(envs):
            if done[i]:
                o, _ = e.reset()
                r = 0.0
            else:
                o, r, _, _, _ = e.step(acts[k, i])
            assert np.array_equal(o, ov[i]), (k, i)
            assert r == rv[i]
            assert np.array_equal(e.unwrapped.core.local_obs()[0], vec.core.local_obs()[i])
        done = tv | trv
    assert vec.core.steps.max() < 30  # the rows autoreset (episode 30 steps)


def test_local_signals_layout():
    env = DrillStringEnv(sensing="full")
    env.reset(seed=0)
    loc = env.unwrapped.core.local_obs()
    assert loc.shape == (1, len(LOCAL_NAMES)) and loc.dtype == np.float32
    obs, *_ = env.step(np.zeros(4, np.float32))
    loc = env.unwrapped.core.local_obs()[0]
    names = env.unwrapped.obs_names
    for name in ("bha_velocity", "wob", "tob", "bit_speed", "k_mr", "c_mr", "wd", "vd"):
        assert loc[LOCAL_NAMES.index(name)] == pytest.approx(obs[names.index(name)], abs=1e-6)


def test_surface_signals_match_agents_base():
    from agents.controllers.base import SURFACE_SIGNALS as agents_surface
    from drill_env.task.sensing import SURFACE_SIGNALS

    assert SURFACE_SIGNALS == agents_surface


# -- the field measurements in info (what physical-signal controllers read) -------------
def _field_infos(env, acts, seed=0):
    obs, info = env.reset(seed=seed)
    out = [(obs, info, env.unwrapped.core.local_obs()[0])]
    for a in acts:
        obs, _, term, trunc, info = env.step(a)
        out.append((obs, info, env.unwrapped.core.local_obs()[0]))
        if term or trunc:
            break
    return out


def test_field_info_is_the_observation_in_SI():
    """meas_* are the noisy observation entries in SI, mwd_* the telemetered ones,
    tool_* the downhole-local observation's noisy entries: one set of draws."""
    from drill_env.task.sensing import FIELD_INFO_KEYS, MWD_SIGNALS

    env = DrillStringEnv(sensing="field", episode_s=10.0)
    steps = _field_infos(env, _actions(150), seed=3)
    core = env.unwrapped.core
    c, s = core.observer.center[0], core.observer.scale[0]
    names = env.unwrapped.obs_names
    surface = {"table_speed": "w_rt", "surface_torque": "surface_torque",
               "motor_current": "I_m", "hook_load": "hook_load", "drum_speed": "w_dw"}
    down = ("bit_speed", "bit_velocity", "bha_velocity", "wob", "tob", "doc")
    p = env.unwrapped.scenario.params
    for obs, info, loc in steps[1:]:
        assert set(FIELD_INFO_KEYS) <= set(info)
        for name, key in surface.items():
            j = names.index(name)
            assert info["meas_" + key] == pytest.approx(c[j] + s[j] * float(obs[j]), rel=1e-12)
        assert info["meas_motor_torque"] == pytest.approx(p.K_mo * p.n_o * info["meas_I_m"])
        for name, key in zip(down, MWD_SIGNALS):
            j = names.index(name)
            assert info["mwd_" + key] == pytest.approx(c[j] + s[j] * float(obs[j]), rel=1e-6,
                                                       abs=1e-9 * abs(s[j]))
        assert info["mwd_age"] == pytest.approx(10.0 * float(obs[-1]), abs=1e-5)
        # the tool: the local observation's noisy entries, in SI
        stroke = (info["tool_x_a"] - info["tool_x_bit"]) / 0.01
        ls = float(loc[LOCAL_NAMES.index("stroke")])
        assert stroke == pytest.approx(ls, abs=1e-5) or (abs(ls) == 10.0 and abs(stroke) > 10)
        j = names.index("wob")
        assert info["tool_wob"] == pytest.approx(  # loc is float32
            c[j] + s[j] * float(loc[LOCAL_NAMES.index("wob")]), abs=1e-6 * s[j])
        assert info["tool_x_bit"] == info["x_bit"] and info["tool_k_mr"] == info["k_mr"]


def test_field_measurements_noise_and_delay():
    """Over an episode: the surface measurements scatter around the truth by the preset's
    relative noise; the telemetered bit speed is the truth of its sampling instant."""
    env = DrillStringEnv(sensing="field", episode_s=40.0)
    steps = _field_infos(env, _actions(800), seed=5)
    op = env.unwrapped.core.observer
    w_op, v_op, i_op = op.scale[0, 0], op.v_op[0], op.i_op[0]
    infos = [i for _, i, _ in steps]
    rel = np.array([(i["meas_w_rt"] - i["w_rt"]) / w_op for i in infos])
    assert rel.std() == pytest.approx(0.01, rel=0.1) and abs(rel.mean()) < 0.002
    for key, scale in (("v_top", v_op), ("I", i_op)):
        e = np.array([(i["meas_" + key] - i[key]) / scale for i in infos])
        assert e.std() == pytest.approx(0.01, rel=0.1)
    # a frame sampled at step k arrives 7 s (140 steps) later: mwd_w then tracks w of
    # 7 s before within the downhole noise (2 % of w_op) and the 8-bit step (1.6 %)
    ages = np.array([i["mwd_age"] for i in infos])
    assert ages.min() >= 0 and ages.max() < 20.0
    ok = [k for k, i in enumerate(infos) if k >= 140 and abs(i["mwd_age"] - 7.0) < 1e-9]
    assert len(ok) > 3
    err = np.array([(infos[k]["mwd_w"] - infos[k - 140]["w"]) / w_op for k in ok])
    assert np.abs(err).max() < 0.1
    # the downhole tool's signals: noisy, unbiased, at the control rate
    e = np.array([(i["tool_w"] - i["w"]) / w_op for i in infos])
    assert e.std() == pytest.approx(0.02, rel=0.1)


def test_full_preset_info_has_no_field_keys_and_vector_equals_scalar():
    from drill_env.task.sensing import FIELD_INFO_KEYS

    env = DrillStringEnv(episode_s=1.0)
    _, info = env.reset(seed=0)
    assert not set(FIELD_INFO_KEYS) & set(info)
    kw = dict(sensing="field", episode_s=1.0)
    vec = DrillStringVectorEnv(num_envs=2, **kw)
    envs = [DrillStringEnv(**kw) for _ in range(2)]
    _, iv = vec.reset(seed=4)
    infos = [e.reset(seed=4 + i)[1] for i, e in enumerate(envs)]
    acts = _actions(30, seed=9).reshape(15, 2, 4)
    for k in range(15):
        _, _, _, _, iv = vec.step(acts[k])
        infos = [e.step(acts[k, i])[4] for i, e in enumerate(envs)]
        for key in FIELD_INFO_KEYS:
            for i in range(2):
                assert iv[key][i] == infos[i][key], (k, key)


def test_measurements_field_mode_reads_only_the_field_sensors():
    from agents.controllers.base import SURFACE_SIGNALS, Measurements
    from drill_env.task.sensing import LOCAL_SIGNALS, MWD_SIGNALS

    env = DrillStringEnv(sensing="field", episode_s=2.0)
    env.reset(seed=1)
    _, _, _, _, info = env.step(np.zeros(4, np.float32))
    m = Measurements("field")(info)
    assert set(m) == set(SURFACE_SIGNALS) | set(MWD_SIGNALS) | {"mwd_age"}
    assert m["w_rt"] == info["meas_w_rt"] != info["w_rt"]
    assert m["w"] == info["mwd_w"] != info["w"]
    d = Measurements("field", "downhole")(info)
    assert set(d) == set(LOCAL_SIGNALS)
    assert d["v_a"] == info["tool_v_a"] != info["v_a"]
    full_info = DrillStringEnv(episode_s=2.0).reset(seed=1)[1]
    with pytest.raises(KeyError, match="sensing='field'"):
        Measurements("field")(full_info)
    with pytest.raises(ValueError, match="side"):
        Measurements("field", "rig floor")
