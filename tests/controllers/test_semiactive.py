"""The semi-active absorber classics (agents/controllers/semiactive.py): downhole-local signals only,
the switching laws' sign conditions, passivity, the clipped-optimal design, bit-exact
reproducibility, and closed-loop episodes on DrillString-v0."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.controllers import registry
from agents.controllers import semiactive as sa
from agents.controllers.runner import run_episode

LAWS = tuple(sa.LAWS)
COMPOSITES = ("soft_torque_skyhook", "soft_torque_groundhook", "soft_torque_onoff",
              "soft_torque_clipped_optimal")


@pytest.fixture(scope="module")
def env():
    e = registry.make_env("soft_torque_skyhook", episode_s=2.0)
    e.reset(seed=0)
    yield e
    e.close()


def _sig(env, **over):
    """A signal dict with only the downhole-local signals, at the operating point of the
    env's scenario (BHA and bit at the feed, the absorber at rest), then ``over``."""
    sc = env.unwrapped.scenario
    d = {"t": 0.0, "v_a": sc.vd, "v_bit": sc.vd, "x_a": 10.0, "x_bit": 10.003,
         "wob": 6.0e4, "tob": 5.0e3, "w": sc.wd}
    d.update(over)
    assert set(d) == set(sa.DOWNHOLE_SIGNALS)
    return _info(d)


def _info(signals: dict) -> dict:
    """An ``info`` holding only ``signals``, in the layout the controllers'
    ``self.measure(info)`` reads (flat signals by name; the former layout nested them
    under ``info["signals"]``)."""
    from agents.controllers.base import Measurements

    flat = dict(signals)
    try:
        Measurements("full")(flat)["v_a"]
        return flat
    except (KeyError, TypeError):
        return {"signals": flat}


def _law(env, name, **kw):
    ctrl = sa.LAWS[name](env, **kw)
    ctrl.reset(seed=0)
    return ctrl


def test_downhole_signal_set_is_physical_and_local():
    from drill_env.sim.dynamics import OBS_NAMES
    from agents.controllers.base import SURFACE_SIGNALS

    assert set(sa.DOWNHOLE_SIGNALS) <= set(OBS_NAMES)
    # nothing measured at the surface, no actuator or rock quantity
    assert not set(sa.DOWNHOLE_SIGNALS) & (set(SURFACE_SIGNALS) - {"t"})
    assert not {"doc", "phase", "th", "k_mr", "c_mr", "hook_load"} & set(sa.DOWNHOLE_SIGNALS)


@pytest.mark.parametrize("name", LAWS)
def test_reads_only_downhole_signals(env, name):
    """An info whose signals hold only DOWNHOLE_SIGNALS must not raise (so nothing else
    is read), and the action is in the box."""
    ctrl = _law(env, name)
    rng = np.random.default_rng(1)
    for k in range(50):
        info = _sig(env, t=0.05 * k, v_a=env.unwrapped.scenario.vd + rng.normal(0, 3e-3),
                    v_bit=env.unwrapped.scenario.vd + rng.normal(0, 3e-2),
                    x_bit=10.003 + rng.normal(0, 1e-3), wob=6e4 + rng.normal(0, 1e4))
        a = ctrl.act(None, info)
        assert a.shape == (4,) and np.all(np.abs(a) <= 1.0)


def test_skyhook_sign_condition(env):
    ctrl = _law(env, "skyhook")
    vd = env.unwrapped.scenario.vd
    # BHA faster than the feed and compressing the absorber (s = v_a - v_bit > 0): the
    # damper force pushes the BHA up, against its excess speed -> C_max
    cases = [(+1e-3, +2e-3, True), (+1e-3, -2e-3, False), (-1e-3, -2e-3, True),
             (-1e-3, +2e-3, False)]
    for dv, s, on in cases:
        k, c = ctrl.law(ctrl.local(_sig(env, v_a=vd + dv, v_bit=vd + dv - s)))
        assert c == (ctrl.c_max if on else ctrl.c_min), (dv, s)
        assert k == ctrl.k_on


def test_groundhook_sign_condition(env):
    ctrl = _law(env, "groundhook")
    vd = env.unwrapped.scenario.vd
    # bit faster than the feed; the damper pushes the bit down with C s: helps (brakes
    # the bit) only when s < 0, i.e. the bit moves away from the BHA
    for dvb, s, on in [(+1e-3, -2e-3, True), (+1e-3, +2e-3, False), (-1e-3, +2e-3, True),
                       (-1e-3, -2e-3, False)]:
        v_bit = vd + dvb
        k, c = ctrl.law(ctrl.local(_sig(env, v_a=v_bit + s, v_bit=v_bit)))
        assert c == (ctrl.c_max if on else ctrl.c_min), (dvb, s)


def test_onoff_sign_condition(env):
    ctrl = _law(env, "onoff", k_off_pct=0.1)
    vd = env.unwrapped.scenario.vd
    ctrl.law(ctrl.local(_sig(env)))  # sets the mean compression (x_bit - x_a = 3 mm)
    for dq, s, on in [(+1e-4, +1e-3, True), (+1e-4, -1e-3, False), (-1e-4, -1e-3, True),
                      (-1e-4, +1e-3, False)]:
        ctrl._qmean = -0.003  # held: compression -(x_bit - x_a) at rest
        m = ctrl.local(_sig(env, x_bit=10.003 - dq, v_a=vd + s, v_bit=vd))
        k, c = ctrl.law(m)
        assert (k, c) == ((ctrl.k_on, ctrl.c_max) if on else (ctrl.k_off, ctrl.c_min))
    assert ctrl.k_off < ctrl.k_on


@pytest.mark.parametrize("name", LAWS)
def test_passive_commands(env, name):
    """Every command is a passive device setting: C in [C_min, C_max] within the device
    range (so the damper power C s^2 >= 0), K within the device range."""
    ctrl = _law(env, name)
    p = env.unwrapped.scenario.params
    rng = np.random.default_rng(2)
    vd = env.unwrapped.scenario.vd
    for k in range(300):
        s = rng.normal(0, 5e-2)
        v_a = vd + rng.normal(0, 5e-3)
        k_mr, c_mr = ctrl.law(ctrl.local(_sig(env, t=0.05 * k, v_a=v_a, v_bit=v_a - s,
                                             x_bit=10.003 + rng.normal(0, 2e-4),
                                             wob=6e4 + rng.normal(0, 2e4))))
        assert ctrl.c_min <= c_mr <= ctrl.c_max
        assert p.c_mr(0.01) * (1 - 1e-12) <= c_mr <= p.c_mr(1.0) * (1 + 1e-12)
        assert p.k_mr(1e-5) <= k_mr <= p.k_mr(1.0)
        assert c_mr * s * s >= 0.0


def test_clipped_optimal_is_the_clip_of_the_active_design(env):
    """The damper realises the LQG force where it can (f = C s = f_des) and otherwise the
    nearest passive setting: C = clip(f_des / s, C_min, C_max); a force the damper would
    have to *inject* (f_des s < 0) gives C_min."""
    ctrl = _law(env, "clipped_optimal")
    rng = np.random.default_rng(3)
    vd = env.unwrapped.scenario.vd
    n_inside = n_inject = 0
    for k in range(400):
        s = rng.normal(0, 2e-2)
        v_a = vd + rng.normal(0, 1e-2)
        m = ctrl.local(_sig(env, t=0.05 * k, v_a=v_a, v_bit=v_a - s,
                            wob=6e4 + rng.normal(0, 2e4)))
        s = ctrl.compression_rate(m)  # the stroke rate as the tool forms it
        _, c = ctrl.law(m)
        f = ctrl.f_des
        assert c == min(max(f / s, ctrl.c_min), ctrl.c_max)
        if f * s < 0:
            n_inject += 1
            assert c == ctrl.c_min
        elif ctrl.c_min < f / s < ctrl.c_max:
            n_inside += 1
            assert c * s == pytest.approx(f, rel=1e-12)
    assert n_inject > 10 and n_inside > 3
    # Dyke's on-off rule: C_max exactly when the present damper force is below the
    # desired one in the desired direction
    dy = _law(env, "clipped_optimal", mode="dyke")
    for f_des, s, c_prev, on in [(1e3, 0.01, dy.c_min, True), (1e3, -0.01, dy.c_min, False),
                                 (-1e3, -0.01, dy.c_min, True), (1e2, 0.01, dy.c_max, False)]:
        dy.last_c = c_prev
        assert dy.damping(f_des, s) == (dy.c_max if on else dy.c_min)


def test_clipped_optimal_design():
    """The design model: the force column (0, -1/m_a, 0, 1/m_bit), the pipe spring and
    the rock's cutting stiffness holding the chain (no rigid mode: two oscillatory
    pairs, the BHA mode ~2.5 Hz, the bit on absorber + rock ~100 Hz), the damper removed
    (the bit mode undamped but for no rock damping); the LQR and the Kalman filter
    stable on the discrete model."""
    from drill_env.sim.params import RigParams

    p = RigParams()
    d = sa.design_clipped_optimal(120.0, 7.0, sa.ClippedOptimalTuning(), 0.05)
    np.testing.assert_allclose(d.Bc, [0.0, -1.0 / p.m_a, 0.0, 1.0 / p.string.m_bit], rtol=1e-9)
    ev = np.linalg.eigvals(d.Ac)
    f = np.sort(np.abs(ev.imag)) / (2 * math.pi)
    assert 2.0 < f[0] < 3.5 and 80.0 < f[-1] < 120.0
    assert np.all(ev.real <= 1e-9)
    assert np.all(np.abs(d.eig_cl) < 1.0) and np.all(np.abs(d.eig_est) < 1.0)
    # the gain opposes the BHA's velocity: f_des > 0 (push the BHA up) when it runs ahead
    assert d.K[1] < 0


def test_tuning_scenarios_are_in_the_box_and_not_held_out():
    from agents.bench.protocol import HELD_OUT

    assert len(sa.TUNING_SCENARIOS) >= 3
    for sc in sa.TUNING_SCENARIOS:
        assert sc not in HELD_OUT
        for k, (lo, hi) in sa.TRAINING_BOX.items():
            assert lo <= sc[k] <= hi


@pytest.mark.parametrize("name", COMPOSITES)
def test_composite_reproducible(name):
    """Same seed -> the same action sequence, bit for bit (two fresh builds)."""
    runs = []
    for _ in range(2):
        env = registry.make_env(name, episode_s=2.0)
        ctrl = registry.make(name, env)
        res = run_episode(env, ctrl, seed=3, record=True)
        runs.append(res.actions)
        env.close()
        assert not res.metrics["terminated"]
    assert runs[0].shape == (40, 4)
    assert runs[0].tobytes() == runs[1].tobytes()
    assert ctrl.name == name and ctrl.parts[0].name == "soft_torque"


def _si(name, episode_s, **opts):
    env = registry.make_env(name, episode_s=episode_s, **opts)
    ctrl = registry.make(name, env)
    m = run_episode(env, ctrl, seed=0).metrics
    env.close()
    assert not m["terminated"]
    return m["si_bha"]


@pytest.mark.parametrize("name", COMPOSITES)
def test_composite_matches_fixed_absorber_when_smooth(name):
    """A non-chaotic case: 150 rpm / 7 mm/s from the settled steady-drilling
    equilibrium with the absorber already soft (K 0.2 % / C 100 %): smooth drilling,
    SI ~ 0.007 with the absorber held (``soft_torque_fixed``).  Each semi-active
    composite keeps it smooth (SI < 0.02; stick-slip is SI > 0.3) and within 0.01 of the
    held absorber.  Measured: fixed 0.0069, skyhook 0.0075, groundhook 0.0069, on-off
    0.0076, clipped-optimal 0.0131 (its damping chatter adds a little axial vibration:
    it matches, it does not improve)."""
    opts = dict(wd_rpm=150.0, start="equilibrium", kmr_pct=0.2, cmr_pct=100.0)
    ref = _si("soft_torque_fixed", 10.0, **opts)
    si = _si(name, 10.0, **opts)
    assert ref < 0.01
    assert si < 0.02 and si <= ref + 0.01, (si, ref)


@pytest.mark.slow
@pytest.mark.parametrize("name", COMPOSITES)
def test_composite_beats_fixed_absorber_critical(name):
    """The critical point from developed stick-slip (chaotic), 20 s, the benchmark's
    first 5 seeded starts (agents.bench.protocol.perturbed_start, paired: the same start state
    for both): each composite is below the nominal-voltage fixed absorber
    (``fixed_absorber`` at its documented 60 s tuning K 0.3 % / C 25 %) on every start,
    and on average by more than 0.05.  Measured with the former phase-only starts (the
    independent starts of agents.bench.protocol.start_gap_m pass too): fixed 0.73-0.82 (mean 0.764);
    skyhook 0.54-0.74 (0.616), groundhook 0.640, on-off 0.636, clipped-optimal 0.620
    (``soft_torque_fixed``, the same SoftTorque with the absorber held at K 0.2 % /
    C 100 %: 0.611)."""
    from agents.bench.protocol import perturbed_start, start_extra_s, start_gap_m
    from agents.controllers.fixed import FixedAbsorber

    def si(make):
        out = []
        for k in range(5):
            env = registry.make_env(name, episode_s=20.0)
            ctrl = make(env)
            res = run_episode(env, ctrl, seed=k,
                              start=perturbed_start(start_extra_s(k), start_gap_m(k)))
            assert not res.metrics["terminated"]
            out.append(res.metrics["si_bha"])
            env.close()
        return np.array(out)

    fixed = si(lambda e: FixedAbsorber.from_env(e, k_pct=0.3, c_pct=25.0))
    comp = si(lambda e: registry.make(name, e))
    d = comp - fixed
    assert np.all(d < 0) and d.mean() < -0.05, (comp, fixed)


def test_no_blas_on_the_per_step_paths():
    """The laws' per-step methods use no BLAS/LAPACK (numpy's ``@``/``dot``/``linalg``
    pick a CPU-dependent kernel); the same pattern as tests/support/test_reproducible.py."""
    import inspect
    import re

    blas = re.compile(r"np\.dot|np\.linalg|np\.matmul|np\.einsum|np\.inner|scipy\.linalg|"
                      r"\bsla\.|\.dot\(|[\w\)\]]\s*@\s*[\w\(\[]|np\.vdot|np\.tensordot")
    per_step = ("act", "law", "local", "damping", "v_abs", "compression_rate", "reset",
                "_setup")
    seen = []
    for cls in (sa.SemiActiveAbsorber, *sa.LAWS.values(), sa.SoftTorqueSemiActive):
        for meth in per_step:
            f = cls.__dict__.get(meth)
            if f is None:
                continue
            f = getattr(f, "__func__", f)
            src = "\n".join(ln.split("#")[0] for ln in inspect.getsource(f).splitlines())
            src = re.sub(r'"""[\s\S]*?"""', "", src)
            seen.append(f"{cls.__name__}.{meth}")
            assert not blas.search(src), f"{cls.__name__}.{meth}"
    assert "ClippedOptimal.law" in seen and "Skyhook.law" in seen
