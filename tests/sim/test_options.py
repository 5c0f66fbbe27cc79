"""The option table (drill_env.sim.options): one source for Scenario.paper, the Scenario's
fields, the env's reset and the documented bounds."""

import math

import gymnasium as gym
import numpy as np
import pytest

import drill_env  # noqa: F401  (registers the ids)
from drill_env.envs.drill_string import DrillStringEnv
from drill_env.sim.options import (OPTIONS, RPM, SCENARIO_OPTIONS, OptionError, bounds_table,
                                   check_option, scenario_fields)
from drill_env.sim.params import RigParams
from drill_env.sim.simulator import Scenario


def _edges(opt, params):
    lo = 100.0 * getattr(params.absorber, opt.lo) if isinstance(opt.lo, str) else opt.lo
    return lo, opt.hi


@pytest.mark.parametrize("name", list(SCENARIO_OPTIONS))
def test_scenario_and_reset_reject_the_same_values_with_the_same_line(name):
    """Just outside each end of an option's range: the env's reset and the table's check
    (which Scenario.paper uses) raise the same one-line error naming the option."""
    env = gym.make("DrillString-v0").unwrapped
    opt = OPTIONS[name]
    lo, hi = _edges(opt, RigParams())
    for bad in (lo * 0.5 if lo > 0 else -1.0, hi * 2.0, float("nan"), "7", True):
        with pytest.raises(OptionError) as e_tab:
            check_option(name, bad, RigParams())
        with pytest.raises(OptionError) as e_env:
            env.core.resolve({name: bad}, np.random.default_rng(0))
        msg = str(e_tab.value)
        assert msg == str(e_env.value) and "\n" not in msg and msg.startswith(name)
        assert opt.unit in msg
    for good in (lo, hi):
        assert check_option(name, good, RigParams()) == good


def test_paper_units_convert_as_the_paper_does():
    """Scenario.paper's SI values are the paper's formulas to the bit (rpm * pi/30,
    mm/s * 1e-3, pct / 100) and the env's reset builds the same Scenario."""
    rng = np.random.default_rng(5)
    env = gym.make("DrillString-v0").unwrapped
    for _ in range(50):
        wd, vd = rng.uniform(10, 400), rng.uniform(0.5, 30)
        k, c = 10 ** rng.uniform(-3, 2), 10 ** rng.uniform(0, 2)
        sc = Scenario.paper(wd, vd, k, c)
        assert (sc.wd, sc.vd, sc.k_frac, sc.c_frac) == (wd * RPM, vd * 1e-3, k / 100.0,
                                                        c / 100.0)
        ep = env.core.resolve({"wd_rpm": wd, "vd_mm_s": vd, "kmr_pct": k, "cmr_pct": c},
                              np.random.default_rng(0))
        assert ep.scenario == sc


def test_rig_options_set_the_rig_parameters():
    f = scenario_fields({"eps_mpa": 60.0, "ln_mm": 2.0, "lp_m": 2000.0, "wd_rpm": 90.0},
                        RigParams())
    p = f["params"]
    assert (p.eps, p.l_n, p.L_p) == (60.0 * 1e6, 2.0 * 1e-3, 2000.0)
    assert f["wd"] == 90.0 * RPM and "vd" not in f
    for k, o in SCENARIO_OPTIONS.items():
        if o.param is not None:
            assert o.from_si(o.to_si(7.0)) == pytest.approx(7.0, rel=1e-15)


def test_device_range_follows_the_rig_and_rounding_is_absorbed():
    a = RigParams().absorber
    lo = 100.0 * a.K_frac_min
    assert check_option("kmr_pct", lo * (1 - 1e-13)) == lo  # rounding below: raised to it
    with pytest.raises(OptionError, match=r"kmr_pct must be in \[0.001, 100\] %"):
        check_option("kmr_pct", lo * 0.9)
    with pytest.raises(OptionError, match="unknown option 'wd'"):
        check_option("wd", 1.0)
    with pytest.raises(OptionError, match=r"Scenario.k_frac must be in"):
        Scenario(k_frac=a.K_frac_min / 2)


def test_documented_bounds_are_generated_from_the_table():
    doc = DrillStringEnv.__doc__
    rows = bounds_table((*SCENARIO_OPTIONS, "settle_s"), header=False, what=False)
    for row in rows.splitlines():
        assert row in doc
    assert "{option_bounds}" not in doc and "{bounds}" not in Scenario.__doc__
    assert "| `wd_rpm` | 10 .. 400 | rpm |" in doc
    assert "| `kc_mn_m` | 0.1 .. 10 000 | MN/m |" in doc
    assert math.isclose(OPTIONS["kc_mn_m"].lo, 0.1)
