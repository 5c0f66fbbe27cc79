"""Tests of the linear MPC baselines (agents.controllers.mpc): constraints, regulation of
the linear model, SI against open loop over seeded starts, the registry."""

import numpy as np
import pytest

import drill_env  # noqa: F401  (registers the ids)
from agents.controllers import registry
from agents.controllers.mpc import DEFAULT_RATE, MPCController, MPCLQGController
from chaos_util import clearly_below, kicked_metrics, mean_se
from test_lqr import OpenLoop, make  # the same env and open-loop reference


def _actions(env, ctrl, seed=0):
    obs, info = env.reset(seed=seed)
    ctrl.reset(seed=seed)
    acts = []
    while True:
        a = ctrl.act(obs, info)
        acts.append(a.copy())
        obs, r, term, trunc, info = env.step(a)
        if term or trunc:
            return np.array(acts, dtype=np.float64)


@pytest.mark.parametrize("cls,obs,rate", [(MPCController, "full", None),
                                          (MPCLQGController, "surface", None),
                                          (MPCController, "full", 0.5)])
def test_actions_inside_range_and_rate_limits(cls, obs, rate):
    """From developed stick-slip (the critical scenario's steady start) every action is
    in the box and moves the voltages by at most the rate limit (the env's when set,
    else :data:`DEFAULT_RATE`) per period; the drawworks stays nominal, the absorber
    held; the slow ramp (0.5 units/s) binds."""
    kw = {} if rate is None else {"actuator_rate": (rate, rate, np.inf, np.inf)}
    env = make(obs, **kw)
    env.reset(seed=0)
    ctrl = cls.from_env(env, obs_mode=obs)
    acts = _actions(env, ctrl)
    step = (DEFAULT_RATE if rate is None else rate) * 0.05
    assert np.all(np.abs(acts) <= 1.0)
    d = np.abs(np.diff(np.vstack([np.zeros((1, 4)), acts]), axis=0))
    assert d[:, :2].max() <= step * (1 + 1e-6)
    if rate is not None:  # the slow ramp binds (the test can fail)
        assert np.mean(d[:, 0] >= step * 0.999) > 0.02
    assert np.all(acts[:, 1] == 0.0)  # V_c nominal
    assert np.all(acts[1:, 2:] == acts[0, 2:])  # absorber held
    assert all(s == "solved" for s in ctrl.qp_status)
    st = ctrl.solve_time_stats()
    assert st["steps"] == len(acts) and 0 < st["mean"] < 0.05


def _steady_measurements(d):
    op = d.model.op
    return {"w_rt": op.w, "I_m": op.I_m, "motor_torque": d.T_op,
            "surface_torque": op.surface_torque}


def _linear_closed_loop(ctrl, x0, steps):
    """The MPC closed around its own design model ``x+ = A x + B dT`` (the table drive
    at the operating point: its affine voltage map with the steady measurements)."""
    d = ctrl.design
    m = _steady_measurements(d)
    b = ctrl.drive.voltage(0.0, m)
    xs, us = [np.array(x0, dtype=float)], []
    x = xs[0].copy()
    for _ in range(steps):
        T = ctrl.torque(x, m)
        ctrl._ramp(np.array([ctrl.env.physical_to_action(v_cd=ctrl._aT * T + b)[0], 0.0]))
        dT = T - d.T_op
        x = d.A @ x + d.B[:, 0] * dT
        xs.append(x.copy())
        us.append(dT)
    return np.array(xs), np.array(us)


def test_regulates_the_linear_model_and_matches_lqr_unconstrained():
    """On the torsional design model (the lifted model's torsional part at the control
    period; the full lifted model keeps the axial bounce no surface input moves, see
    agents.controllers.lqr): from a large perturbed start (bit speed -60 % of the
    operating speed) the MPC drives the state to the operating point within 60 s with
    a slow ramp limit active early; near the point (no constraint active) its first move
    is the LQR's ``-K x``."""
    env = make(actuator_rate=(0.2, 0.2, np.inf, np.inf))  # a slow ramp: 10 s for the range
    env.reset(seed=0)
    ctrl = MPCController.from_env(env)
    ctrl.reset(seed=0)
    d = ctrl.design
    w = d.model.op.w
    x0 = np.array([0.0, 0.0, -0.6 * w, 0.0])
    xs, us = _linear_closed_loop(ctrl, x0, 1200)
    scale = np.array([d.model.op.tob / d.Kt, w, w, w])
    assert np.abs(xs[-1] / scale).max() < 1e-3
    assert np.abs(xs[:20] / scale).max() > 0.5
    dv = ctrl._aT * np.abs(np.diff(np.concatenate([[0.0], us[:100]])))  # voltage steps [V]
    ramp = 0.2 * 0.05 * ctrl._v_nom  # a step of the action below nominal (above: half)
    assert dv.max() <= ramp * (1 + 1e-6)
    assert np.sum(dv >= 0.499 * ramp) >= 10  # the ramp binds while far away
    # near the point: unconstrained, the LQR's move (terminal weight = Riccati solution)
    ctrl.reset(seed=0)
    m = _steady_measurements(d)
    x = 1e-3 * x0 + np.array([1e-4, 1e-3 * w, 0.0, 1e-3])
    dT = ctrl.torque(x, m) - d.T_op
    assert dT == pytest.approx(-(d.K[0] @ x), rel=1e-3)


@pytest.mark.chaos
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_reduces_si_against_open_loop_over_seeded_starts():
    """20 s from the critical steady start (developed stick-slip): the MPC (full state
    and on the Kalman estimate) gives a clearly lower SI_bha than open loop over
    :data:`chaos_util.K_STARTS` perturbed starts, and no stick."""
    def stats(obs, build):
        rows = kicked_metrics(lambda: make(obs, episode_s=20.0), build)
        return mean_se(rows, "si_bha"), [m["stick_fraction"] for m in rows]

    ol, ol_stick = stats("full", OpenLoop)
    assert min(ol_stick) > 0.0  # open loop sticks
    for cls, obs in ((MPCController, "full"), (MPCLQGController, "surface")):
        si, stick = stats(obs, lambda env, cls=cls, obs=obs: cls.from_env(env, obs_mode=obs))
        assert clearly_below(si, ol, 0.9), (cls.name, si, ol)
        assert max(stick) == 0.0, cls.name


@pytest.mark.parametrize("name,cls,obs", [("mpc", MPCController, "full"),
                                          ("mpc_lqg", MPCLQGController, "surface")])
def test_registry_builds_both(name, cls, obs):
    assert registry.get(name).obs == obs
    env = registry.make_env(name, episode_s=2.0)
    env.reset(seed=0)
    ctrl = registry.make(name, env)
    assert type(ctrl) is cls and ctrl.obs_mode == obs and ctrl.name == name
    a = _actions(env, ctrl)
    assert a.shape == (40, 4)


def test_missing_osqp_is_a_one_line_error(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_osqp(name, *a, **kw):
        if name == "osqp":
            raise ImportError("No module named 'osqp'")
        return real(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_osqp)
    env = make()
    env.reset(seed=0)
    with pytest.raises(ImportError, match=r"^the MPC controllers need OSQP: pip install "
                                          r"-e '\.\[mpc\]'$"):
        MPCController.from_env(env)
