"""Parameters: Table 1-2 values, derived quantities, pipe-length scaling, validation."""

import math

import numpy as np
import pytest

from drill_env.sim.params import NP, Absorber, Bit, Drawworks, DrillString, RigParams, Rock


def test_table_values_and_derived():
    p = RigParams()
    assert p.k_ds == pytest.approx(701.4e3, rel=1e-4)
    assert p.K == pytest.approx(937.2, rel=1e-4)
    assert p.m_pipe == pytest.approx(28_054.5, rel=1e-5)
    assert p.J_pipe == pytest.approx(97.5, rel=1e-6)
    assert p.m_a == pytest.approx(50_142, rel=1e-4)
    assert p.J == pytest.approx(135.0, rel=1e-6)
    assert p.T_fr == pytest.approx(40.95e3, rel=1e-9)
    assert p.d_star == pytest.approx(0.9504e-3, rel=1e-3)
    assert p.v_cd_for(120 * math.pi / 30) == pytest.approx(542.9, abs=0.05)
    # docs/model.md: the drawworks formula gives 8.01 V at 7 mm/s (not the table's 7.42 V)
    assert p.v_c_for(7e-3) == pytest.approx(8.01, abs=0.005)
    assert p.k_line() == pytest.approx(14 * 200e9 * math.pi * 0.025**2 / 4 / 20.0)
    assert p.k_line(40.0) == pytest.approx(p.k_line() / 2)
    assert p.J_dw_eff == pytest.approx(930 + 14.3**2 * 23)
    assert p.blade_angle == pytest.approx(2 * math.pi / 3)


def test_pipe_length_scales_stiffness_mass_inertia():
    p = RigParams()
    q = p.replace(L_p=2500.0)
    assert q.k_ds == pytest.approx(p.k_ds / 2.5)
    assert q.K == pytest.approx(p.K / 2.5)
    assert q.m_pipe == pytest.approx(p.m_pipe * 2.5)
    assert q.J_pipe == pytest.approx(p.J_pipe * 2.5)
    assert q.m_a == pytest.approx(p.m_bha + p.m_f + q.m_pipe / 3)
    assert p.L_p == 1000.0  # original untouched (frozen)


def test_replace_routes_flat_names_and_rejects_unknown():
    q = RigParams().replace(eps=60e6, sigma=50e6, k_c=40e6, l_n=2e-3, K_mr_max=1e9)
    assert (q.rock.eps, q.rock.sigma, q.rock.k_c, q.bit.l_n, q.absorber.K_mr_max) == (
        60e6, 50e6, 40e6, 2e-3, 1e9)
    assert q.d_star == pytest.approx(0.22 * 50e6 * 3 * 2e-3 / 40e6)
    with pytest.raises(ValueError, match="unknown rig parameter 'bogus'"):
        RigParams().replace(bogus=1.0)
    with pytest.raises(AttributeError):
        RigParams().bogus


@pytest.mark.parametrize("cls, field, value", [
    (DrillString, "m_bit", 0.0), (DrillString, "m_top", -1.0), (DrillString, "L_p", 0.0),
    (DrillString, "J_bha", -5.0), (Drawworks, "R_m", 0.0), (Drawworks, "J_dw", -1.0),
    (Rock, "k_c", 0.0), (Rock, "eps", float("nan")), (Bit, "R_b", -0.1),
    (Absorber, "K_mr_max", 0.0), (DrillString, "C_ds", -1.0), (DrillString, "A_p", float("inf")),
])
def test_validation_names_the_field(cls, field, value):
    with pytest.raises(ValueError, match=field):
        cls(**{field: value})


def test_validation_through_replace():
    with pytest.raises(ValueError, match="m_bit"):
        RigParams().replace(m_bit=float("nan"))
    with pytest.raises(ValueError, match="n_blades"):
        RigParams().replace(n_blades=2.5)


def test_packed_vector_is_finite_and_complete():
    """Every slot is finite but the drive current limits, +inf (no limit) by default."""
    from drill_env.sim.params import P_IMDW, P_IMRT

    a = RigParams().to_array()
    assert a.shape == (NP,)
    assert np.all(np.isinf(a[[P_IMDW, P_IMRT]]))
    assert np.all(np.isfinite(np.delete(a, [P_IMDW, P_IMRT])))
    b = RigParams().replace(I_max_rt=1500.0, I_max_dw=800.0).to_array()
    assert (b[P_IMRT], b[P_IMDW]) == (1500.0, 800.0)


@pytest.mark.parametrize("field", ["I_max_rt", "I_max_dw"])
@pytest.mark.parametrize("value", [0.0, -5.0, float("nan"), float("inf"), "1 kA", True])
def test_current_limit_is_none_or_positive_finite(field, value):
    with pytest.raises(ValueError, match=field):
        RigParams().replace(**{field: value})
