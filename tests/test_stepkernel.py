"""The fused control step (drill_env.stepkernel) is the composition of the core's parts.

``DrillCore.step`` makes one compiled call for the action map, the inputs, the
integrator, the reward and the termination test.  Here the same period is composed
from the parts' own methods -- ``ActionMap.apply``, ``RigBatch.set_inputs``,
``RigBatch.advance``, ``SmoothnessReward``, ``Termination``, ``Observer`` -- on a copy
of the core, and the two must agree bit for bit: states, held inputs, accumulators,
rewards, terminations, observations; scalar and batched (threads), with actuator
lag and rate limit, ``action_zero="start"``, masked rows (a vector env's autoreset)
and a twist-off termination.
"""

import copy

import numpy as np
import pytest

from drill_env import dynamics as dyn
from drill_env.core import DrillCore, piecewise_action


def _composed_step(core, actions, active):
    """One control period from the parts (the core's pre-fusion step)."""
    b = core.batch
    U = core.actions.apply(actions, active)
    b.set_inputs(U, active)
    before = b.ACC.copy()
    b.advance(core.control_dt if active is None else np.where(active, core.control_dt, 0.0))
    reward = core.reward_fn(before, b.ACC)
    term, reasons = core.termination(b)
    if active is not None:
        reward = np.where(active, reward, 0.0)
        term &= active
        reasons = [r if active[i] else None for i, r in enumerate(reasons)]
    core.steps += True if active is None else active
    if term.any():  # the charge for the steps a failure leaves undone
        left = np.maximum(core.horizon - core.steps, 0)
        reward = np.where(term, reward - core.charge_remaining * left, reward)
    return core.observer(b, b.T), reward, term, reasons


def _bits(x):
    x = np.ascontiguousarray(x)
    return x.view(np.uint8) if x.dtype.kind == "f" else x


CASES = {
    "scalar": dict(n=1),
    "batch_lag": dict(n=3, actuator_tau=0.1, actuator_rate=4.0),
    "batch_zero_start": dict(n=3, action_zero="start", defaults={"kmr_pct": 0.4,
                                                                   "cmr_pct": 50.0}),
    "absorber_set": dict(n=2, action_set="absorber", defaults={"kmr_pct": 1.0}),
    "twist_off": dict(n=2, twist_off_torque=5600.0),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_fused_step_is_the_composed_parts_bit_for_bit(case):
    kw = dict(CASES[case])
    n = kw.pop("n")
    fused = DrillCore(n, **kw)
    rng = np.random.default_rng(7)
    fused.reset_rows(list(range(n)), [fused.resolve(None, rng) for _ in range(n)])
    parts = copy.deepcopy(fused)
    arng = np.random.default_rng(11)
    n_term = 0
    for k in range(40):
        a = arng.uniform(-1.4, 1.4, (n, fused.actions.dim))  # beyond [-1, 1]: clipped
        active = None if n == 1 or k % 3 else arng.random(n) < 0.6
        if active is not None:
            active[0] = True
        want = _composed_step(parts, a, active)
        got = fused.step(a, active)
        for w, g in zip(want[:3], got[:3]):
            np.testing.assert_array_equal(_bits(w), _bits(g))
        assert want[3] == got[3]
        for name in ("Y", "PROF", "META", "T", "HST", "DRIVE", "ACC", "STATUS", "OBS"):
            np.testing.assert_array_equal(_bits(getattr(parts.batch, name)),
                                          _bits(getattr(fused.batch, name)), err_msg=name)
        for name in ("z", "z_held", "U_held"):
            np.testing.assert_array_equal(_bits(getattr(parts.actions, name)),
                                          _bits(getattr(fused.actions, name)), err_msg=name)
        # a terminated row is reset by its env: restart both copies' rows alike
        done = np.flatnonzero(got[2])
        n_term += len(done)
        if len(done):
            eps = [fused.resolve(None, rng) for _ in done]
            fused.reset_rows(done, eps)
            parts.reset_rows(done, eps)
    if case == "twist_off":
        assert n_term > 0  # the termination path was exercised


def test_fused_action_map_is_the_documented_map():
    """The row arithmetic against ActionMap's table: z = 0 gives the nominal voltages,
    K_mr 10^-2.5 K_max and C_mr 10^-1 C_max; z = +-1 the ends; actions beyond [-1, 1]
    are clipped."""
    core = DrillCore(1)
    core.reset_rows([0], [core.resolve(None, np.random.default_rng(0))])
    am = core.actions
    for a, want in (((0.0, 0.0, 0.0, 0.0), (1.0, 1.0, 10 ** -2.5, 0.1)),
                    ((1.0, 1.0, 1.0, 1.0), (1.5, 2.0, 1.0, 1.0)),
                    ((-1.0, -1.0, -1.0, -1.0), (0.0, 0.0, 1e-5, 1e-2)),
                    ((7.0, -3.0, 2.0, -9.0), (1.5, 0.0, 1.0, 1e-2))):
        U = am.apply(np.array([a]))[0]
        got = U / np.array([am.v_cd_nom[0], am.v_c_nom[0], am.k_max[0], am.c_max[0]])
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-300)


def test_piecewise_action_broadcasts_and_maps_both_sides():
    mid = np.array([0.2, -0.5])
    got = piecewise_action(np.array([[-1.0, 1.0], [0.5, -0.5]]), mid, -1.0, 1.0)
    np.testing.assert_allclose(got, [[-1.0, 1.0], [0.6, -0.75]], rtol=1e-15)
    assert piecewise_action(0.0, 3.0, 1.0, 5.0).shape == ()
    assert float(piecewise_action(-0.5, 3.0, 1.0, 5.0)) == 2.0
