"""The bit-rock law: phases, the analytic operating point, derivatives, reverse gate."""

import numpy as np
import pytest

from drill_env.sim.bitrock import NF, OFF_BOTTOM, PHASE_I, PHASE_II, bit_forces, bit_forces_py
from drill_env.sim.params import RigParams

P = RigParams().to_array()
P_PRINTED = RigParams().replace(gate_cutting=0.0).to_array()


def test_operating_point_forces():
    # docs/model.md: 120 rpm / 7 mm/s -> d = 3.5 mm/rev, WOB ~ 63.4 kN, TOB ~ 5.34 kN m
    f = bit_forces_py(3.5e-3, 7e-3, 4 * np.pi, P)
    assert f["phase"] == PHASE_II
    assert f["wob"] == pytest.approx(63.36e3, rel=1e-3)
    assert f["tob"] == pytest.approx(5.340e3, rel=2e-3)


def test_phases_and_off_bottom():
    assert bit_forces_py(-1e-4, 0.01, 10.0, P)["phase"] == OFF_BOTTOM
    off = bit_forces_py(0.0, 0.01, 10.0, P)
    assert off["wob"] == 0.0 and off["tob"] == 0.0
    p1 = bit_forces_py(0.5e-3, 0.0, 10.0, P)
    assert p1["phase"] == PHASE_I
    assert p1["wob"] == pytest.approx((0.8 * 45e6 * 0.22 + 37.5e6) * 0.5e-3)
    assert bit_forces_py(1.0e-3, 0.007, 10.0, P)["phase"] == PHASE_II
    # the contact force is released when the bit moves up (smoothed step f(v))
    up = bit_forces_py(3e-3, -1e-3, 10.0, P)["wob"]
    down = bit_forces_py(3e-3, 1e-3, 10.0, P)["wob"]
    assert up == pytest.approx(0.8 * 45e6 * 0.22 * 3e-3, rel=1e-6)
    assert down > up + 35e3


@pytest.mark.parametrize("d, v, w", [(0.5e-3, 1e-3, 5.0), (3e-3, 7e-3, 12.0),
                                     (3e-3, -5e-6, 1e-6), (2e-3, 1e-5, -5e-6)])
@pytest.mark.parametrize("p", [P, P_PRINTED])
def test_derivatives_match_finite_differences(d, v, w, p):
    out = np.empty(NF)
    bit_forces(d, v, w, p, out)
    def f(dd, vv, ww):
        o = np.empty(NF)
        bit_forces(dd, vv, ww, p, o)
        return o[:2]
    for k, (step, slot) in enumerate([(1e-9, (2, 4)), (1e-10, (3, 5)), (1e-9, (None, 6))]):
        x = [d, v, w]
        xp, xm = list(x), list(x)
        xp[k] += step
        xm[k] -= step
        num = (f(*xp) - f(*xm)) / (2 * step)
        if slot[0] is not None:
            assert out[slot[0]] == pytest.approx(num[0], rel=1e-4, abs=1e-3)
        assert out[slot[1]] == pytest.approx(num[1], rel=1e-4, abs=1e-3)


def test_reverse_rotation_does_not_cut():
    d = 3.5e-3
    tc = 0.5 * 45e6 * 0.22**2 * d
    tf = 0.5 * 1.3 * 0.3 * 0.22 * (0.22 * 45e6 * 3.6e-3)
    back = bit_forces_py(d, 7e-3, -1e-3, P)["tob"]
    assert back == pytest.approx(-tf, rel=1e-6)  # pure friction resisting reverse motion
    fwd = bit_forces_py(d, 7e-3, 1e-3, P)["tob"]
    assert fwd == pytest.approx(tc + tf, rel=1e-9)  # the paper's law when turning forward
    printed = bit_forces_py(d, 7e-3, -1e-3, P_PRINTED)["tob"]
    assert printed == pytest.approx(tc - tf, rel=1e-6)
