"""The drives' armature current limits (``RotaryTable.I_max_rt``, ``Drawworks.I_max_dw``,
:func:`drill_env.sim.dynamics.current_limit`) and the ``field`` preset that sets them."""

import gymnasium as gym
import numpy as np
import pytest

import drill_env  # noqa: F401  (registers the ids)
from drill_env.sim import dynamics as dyn
from drill_env.sim.bitrock import NF
from drill_env.sim.dynamics import current_limit
from drill_env.sim.options import OptionError
from drill_env.sim.params import RigParams
from drill_env.task.sensing import FieldSensing
from drill_env.sim.simulator import Scenario, Simulator, equilibrium_state, steady_start


def rhs(y, u, p, want_jac=False):
    f = np.empty(dyn.NX)
    jac = np.zeros((dyn.NX, dyn.NX))
    dyn.rhs_core(y, np.asarray(u, float), y[dyn.X_BIT] - 1e-3, 5e-4, p, f, jac, np.empty(NF),
                 want_jac)
    return f, jac


def _state_and_inputs():
    sc = Scenario.paper()
    st = equilibrium_state(sc)
    return sc, st.y.copy(), [sc.v_cd, sc.v_c, sc.k_mr, sc.c_mr, 0.0]


@pytest.mark.parametrize("dv", [-400.0, -40.0, 0.0, 40.0, 400.0])
def test_kernel_applies_the_documented_law(dv):
    """The kernel's armature equations are ``L I' = current_limit(V, ...) - R I - emf``
    for both drives; with the limit unset they are the plain armature law, bit for bit."""
    sc, y, u = _state_and_inputs()
    u[0] += dv
    u[1] += dv
    prm = sc.params.replace(I_max_rt=1.05 * abs(y[dyn.I_RT]), I_max_dw=1.05 * abs(y[dyn.I_DW]))
    f, _ = rhs(y, u, prm.to_array())
    r, d = prm.rotary, prm.drawworks
    emf_rt = r.K_mo * r.n_o * y[dyn.W_RT]
    v_rt = current_limit(u[0], y[dyn.I_RT], emf_rt, r.R_mo, r.L_i, r.I_max_rt, r.tau_i_rt)
    assert f[dyn.I_RT] == pytest.approx((v_rt - r.R_mo * y[dyn.I_RT] - emf_rt) / r.L_i,
                                        rel=1e-12, abs=1e-9)
    emf_dw = d.K_m * d.n_dw * y[dyn.W_DW]
    v_dw = current_limit(u[1], y[dyn.I_DW], emf_dw, d.R_m, d.L_c, d.I_max_dw, d.tau_i_dw)
    assert f[dyn.I_DW] == pytest.approx((v_dw - d.R_m * y[dyn.I_DW] - emf_dw) / d.L_c,
                                        rel=1e-12, abs=1e-9)
    if abs(dv) >= 400.0:  # far beyond: the current loop holds I' = (+-I_max - I) / tau
        s = np.sign(dv)
        assert f[dyn.I_RT] == pytest.approx((s * r.I_max_rt - y[dyn.I_RT]) / r.tau_i_rt)
    free, _ = rhs(y, u, sc.params.to_array())
    free_f = (u[0] - r.R_mo * y[dyn.I_RT] - emf_rt) / r.L_i
    assert free[dyn.I_RT] == free_f  # no limit: the plain law exactly


@pytest.mark.parametrize("dv", [-400.0, 400.0])
def test_jacobian_at_the_limit_matches_central_differences(dv):
    sc, y, u = _state_and_inputs()
    u[0] += dv
    u[1] += dv
    p = sc.params.replace(I_max_rt=1.05 * abs(y[dyn.I_RT]),
                          I_max_dw=1.05 * abs(y[dyn.I_DW])).to_array()
    _, jac = rhs(y, u, p, True)
    for i, cols in ((dyn.I_RT, (dyn.W_RT, dyn.I_RT)), (dyn.I_DW, (dyn.W_DW, dyn.I_DW))):
        for j in cols:
            h = 1e-6 * max(1.0, abs(y[j]))
            e = np.zeros(dyn.NX)
            e[j] = h
            num = (rhs(y + e, u, p)[0][i] - rhs(y - e, u, p)[0][i]) / (2 * h)
            assert jac[i, j] == pytest.approx(num, rel=1e-6, abs=1e-9), (i, j)


def _stick_slip(limit):
    """20 s of open-loop stick-slip at the paper's critical point (rigid absorber) from
    the cached steady start, the table drive limited to ``limit`` [A] (None: no limit)."""
    sc = Scenario.paper(kmr_pct=100.0, cmr_pct=100.0)
    if limit is not None:
        sc = Scenario.paper(kmr_pct=100.0, cmr_pct=100.0,
                            params=sc.params.replace(I_max_rt=limit))
    sim = Simulator(sc)
    sim.reset(steady_start(Scenario.paper(kmr_pct=100.0, cmr_pct=100.0)))
    return sc, sim.run(20.0, sample_dt=0.01)


def test_the_current_and_torque_stay_within_the_limit():
    """Under stick-slip the table current swings ~15 .. 234 A; limited to 150 A it stays
    below 150 A (to the integrator's tolerance), the table's motor torque below
    ``K_mo n_o I_max``, and the limit changes the motion (the drive cannot push as hard
    when the bit sticks)."""
    _, free = _stick_slip(None)
    assert free.I_m.max() > 200.0
    sc, lim = _stick_slip(150.0)
    r = sc.params.rotary
    assert lim.I_m.max() <= 150.0 * (1 + 1e-4)
    assert lim.I_m.max() >= 150.0 * (1 - 1e-3)  # it binds
    assert (r.K_mo * r.n_o * lim.I_m).max() <= r.K_mo * r.n_o * 150.0 * (1 + 1e-4)
    assert np.all(np.isfinite(lim.data))
    assert np.abs(lim.w - free.w).max() > 0.1


def test_a_limit_that_never_binds_changes_nothing():
    _, free = _stick_slip(None)
    _, high = _stick_slip(1500.0)
    np.testing.assert_array_equal(free.data, high.data)


def test_the_field_preset_sets_the_documented_limits():
    env = gym.make("DrillString-v0", sensing="field")
    p = env.unwrapped.core.params
    assert (p.rotary.I_max_rt, p.drawworks.I_max_dw) == FieldSensing().current_limit
    assert FieldSensing().current_limit == (1500.0, 1500.0)
    for name in ("full", "surface"):
        q = gym.make("DrillString-v0", sensing=name).unwrapped.core.params
        assert (q.rotary.I_max_rt, q.drawworks.I_max_dw) == (None, None)
    off = gym.make("DrillString-v0", sensing=FieldSensing(current_limit=(None, None)))
    q = off.unwrapped.core.params
    assert (q.rotary.I_max_rt, q.drawworks.I_max_dw) == (None, None)
    own = gym.make("DrillString-v0", sensing="field",
                   params=RigParams().replace(I_max_rt=900.0))
    q = own.unwrapped.core.params
    assert (q.rotary.I_max_rt, q.drawworks.I_max_dw) == (900.0, 1500.0)  # params win


@pytest.mark.parametrize("bad", [(0.0, 1500.0), (1500.0, -1.0), (1500.0,), "1.5 kA",
                                 (float("nan"), 1.0)])
def test_a_bad_current_limit_is_a_one_line_error(bad):
    with pytest.raises(OptionError, match=r"sensing\.current_limit"):
        gym.make("DrillString-v0", sensing=FieldSensing(current_limit=bad))
