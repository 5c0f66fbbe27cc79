"""The fused control step (drill_env.task.stepkernel) is the composition of the core's parts.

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

from drill_env.sim import dynamics as dyn
from drill_env.task.rig import DrillCore, piecewise_action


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


def _to_action_formula(am, rows, physical):
    """The inverse action map as the documented numpy formula (the map's former code):
    the start inputs with the given ones replaced, ``z`` of them, the action channels,
    and around the start for ``action_zero="start"``."""
    from drill_env.task.rig import INPUT_NAMES
    from drill_env._support.fixedmath import log10_each

    U = am._from_z(am.z_start)[rows]
    for c, name in enumerate(INPUT_NAMES):
        if name in physical:
            U[:, c] = physical[name]
    z = np.empty_like(U)
    r = U[:, 0] / am.v_cd_nom[rows] - 1.0
    z[:, 0] = np.where(r < 0.0, r, 2.0 * r)
    z[:, 1] = U[:, 1] / am.v_c_nom[rows] - 1.0
    z[:, 2] = 1.0 + 2.0 * log10_each(U[:, 2] / am.k_max[rows]) / am.k_dec[rows]
    z[:, 3] = 1.0 + 2.0 * log10_each(U[:, 3] / am.c_max[rows]) / am.c_dec[rows]
    z = z[:, am.channels]
    if am.zero != "start":
        return z
    mid = am.z_start[rows][:, am.channels]
    dn, up = mid + 1.0, 1.0 - mid
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(z < mid, np.where(dn > 0, (z - mid) / np.where(dn > 0, dn, 1.0), 0.0),
                        np.where(up > 0, (z - mid) / np.where(up > 0, up, 1.0), 0.0))


@pytest.mark.parametrize("zero", ["absolute", "start"])
def test_inverse_action_map_is_the_documented_formula_bit_for_bit(zero):
    """``ActionMap.to_action`` (one compiled call, :func:`to_action_rows`, what a
    residual policy's base controller calls for every row at every step) is the
    documented inverse map to the last bit, for one row, a list of rows, a mask and all
    rows, numbers or one value per row; and it inverts the forward map."""
    core = DrillCore(4, action_zero=zero, randomize={"wd_rpm": (80.0, 170.0),
                                                      "vd_mm_s": (4.0, 10.0),
                                                      "kmr_pct": (0.1, 100.0, "log")})
    rng = np.random.default_rng(5)
    core.reset_rows(list(range(4)), [core.resolve(None, rng) for _ in range(4)])
    am = core.actions
    for k in range(60):
        kw = {}
        if k % 2:
            kw["v_cd"] = rng.uniform(0.0, 600.0)
        if k % 3:
            kw["k_mr"] = 10.0 ** rng.uniform(2.0, 10.5)  # beyond the range: unclipped
        if k % 5:
            kw["c_mr"] = 10.0 ** rng.uniform(0.5, 5.0, 4)  # one per row (cut to the rows below)
        rows = [None, [k % 4], [3, 1], np.array([True, False, True, True])][k % 4]
        idx = np.arange(4) if rows is None else np.arange(4)[np.atleast_1d(rows)]
        if "c_mr" in kw:
            kw["c_mr"] = kw["c_mr"][: len(idx)]
        np.testing.assert_array_equal(_bits(am.to_action(rows, **kw)),
                                      _bits(_to_action_formula(am, idx, kw)))
    # the round trip: the action of the physical inputs an action commands is that
    # action; around the start, the start inputs' action is 0
    a = rng.uniform(-1.0, 1.0, (4, am.dim))
    U = am._from_z(_z_of(am, a))
    back = am.to_action(**dict(zip(("v_cd", "v_c", "k_mr", "c_mr"), U.T)))
    if zero == "absolute":
        np.testing.assert_allclose(back, a, atol=1e-12)
    else:
        np.testing.assert_allclose(am.to_action(), 0.0, atol=1e-12)


def _z_of(am, a):
    """The normalised inputs that actions ``a`` command (no lag): the held ``z`` with the
    action channels replaced by their commanded values."""
    z = am.z_start.copy()
    z[:, am.channels] = am.command(a)
    return z


def _info_bits(info):
    return {k: (type(v), np.float64(v).tobytes() if isinstance(v, float) else v)
            for k, v in info.items()}


@pytest.mark.parametrize("kw", [dict(n=1), dict(n=3, sensing="field", obs=None),
                                dict(n=2, twist_off_torque=5600.0)])
def test_step_info_is_info_row_after_the_step(kw):
    """The ``info`` the environments return right after a step (:meth:`DrillCore.step_info`,
    from the numbers the compiled step computed) is :meth:`DrillCore.info_row` computed
    afresh, and ``info_row`` over an :meth:`DrillCore.info_table`: the same keys in the
    same order, the same types and the same bits; with masked rows, the field preset's
    entries and terminations."""
    kw = dict(kw)
    n = kw.pop("n")
    core = DrillCore(n, **kw)
    rng = np.random.default_rng(3)
    core.reset_rows(list(range(n)), [core.resolve(None, rng) for _ in range(n)])
    arng = np.random.default_rng(4)
    for k in range(12):
        active = None if n == 1 or k % 2 else np.arange(n) != k % n
        _, _, term, _ = core.step(arng.uniform(-1.2, 1.2, (n, core.actions.dim)), active)
        table = core.info_table()
        for i in range(n):
            got = core.step_info(i)
            assert list(got) == list(core.info_row(i))
            assert _info_bits(got) == _info_bits(core.info_row(i))
            assert _info_bits(got) == _info_bits(core.info_row(i, table))
            assert type(got["stick"]) is bool and type(got["t"]) is float
        done = np.flatnonzero(term)
        if len(done):
            core.reset_rows(done, [core.resolve(None, rng) for _ in done])


def test_action_check_quick_path_is_check_array():
    """``ActionMap.check``'s quick path for float arrays returns what
    :func:`~drill_env.sim.options.check_array` returns and refuses what it refuses, with
    the same one-line message."""
    from drill_env.sim.options import OptionError, check_array
    from drill_env.task.rig import ActionMap

    what = "a real-valued array of shape (4,) in [-1, 1]"
    for a in (np.array([0.1, -2.0, 3.5, 1e-30], dtype=np.float32),
              np.array([0.3, 0.2, -0.1, 0.0]), np.array([1, 2, 3, 4], dtype=np.float16)):
        got = ActionMap.check(a, (4,))
        assert got.dtype == np.float64 and got is not a
        np.testing.assert_array_equal(_bits(got), _bits(check_array("action", a, (4,), what)))
    for bad in (np.array([0.0, np.nan, 0.0, 0.0], dtype=np.float32),
                np.array([np.inf, 0.0, 0.0, 0.0]), np.zeros(3, dtype=np.float32)):
        with pytest.raises(OptionError) as want:
            check_array("action", bad, (4,), what)
        with pytest.raises(OptionError) as got:
            ActionMap.check(bad, (4,))
        assert str(got.value) == str(want.value)
