"""The fixed-arithmetic elementary functions (:mod:`drill_env._support.fixedmath`): accurate, and
the only ones the kernels call (``tests/support/test_reproducible.py`` reads the kernels' IR)."""

import math

import numpy as np
import pytest

import drill_env  # noqa: F401
from drill_env._support import fixedmath as fm

RNG = np.random.default_rng(20261217)

#: name -> (ours, the C library's, arguments, max ulp)
CASES = {
    "exp": (fm.exp, math.exp, np.r_[RNG.uniform(-50, 50, 10000), RNG.uniform(-700, 700, 3000),
                                    RNG.uniform(-1e-5, 1e-5, 1000)], 1),
    "expm1": (fm.expm1, math.expm1, np.r_[RNG.uniform(-3, 3, 10000),
                                          RNG.uniform(-1e-8, 1e-8, 1000),
                                          RNG.uniform(-0.4, 0.4, 3000)], 3),
    "tanh": (fm.tanh, math.tanh, np.r_[RNG.uniform(-5, 5, 10000), RNG.uniform(-1e-6, 1e-6, 1000),
                                       RNG.uniform(-30, 30, 2000)], 4),
    "cosh": (fm.cosh, math.cosh, RNG.uniform(-20, 20, 10000), 2),
    "log": (fm.log, math.log, np.r_[np.exp(RNG.uniform(-700, 700, 10000)),
                                    RNG.uniform(0.5, 2, 5000)], 1),
    "log10": (fm.log10, math.log10, np.r_[np.exp(RNG.uniform(-700, 700, 10000)),
                                          RNG.uniform(0.5, 2, 5000)], 2),
    "exp10": (fm.exp10, lambda v: math.pow(10.0, v), np.r_[RNG.uniform(-300, 300, 10000),
                                                          RNG.uniform(-6, 1, 5000)], 1),
    "sin": (fm.sin, math.sin, np.r_[RNG.uniform(-10, 10, 10000), RNG.uniform(-1e5, 1e5, 5000),
                                    RNG.uniform(-1e6, 1e6, 1000)], 2),
    "cos": (fm.cos, math.cos, np.r_[RNG.uniform(-10, 10, 10000), RNG.uniform(-1e5, 1e5, 5000),
                                    RNG.uniform(-1e6, 1e6, 1000)], 2),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_within_a_few_ulp_of_the_c_library(name):
    ours, ref, xs, max_ulp = CASES[name]
    a = np.array([ours(float(x)) for x in xs])
    b = np.array([ref(float(x)) for x in xs])
    ulp = np.abs(a - b) / np.spacing(np.abs(b))
    assert ulp.max() <= max_ulp, (name, xs[np.argmax(ulp)], ulp.max())


def test_special_values():
    inf, nan = math.inf, math.nan
    assert fm.exp(0.0) == 1.0 and fm.exp(1000.0) == inf and fm.exp(-1000.0) == 0.0
    assert math.isnan(fm.exp(nan)) and math.isnan(fm.tanh(nan)) and math.isnan(fm.sin(inf))
    assert fm.tanh(0.0) == 0.0 and fm.tanh(50.0) == 1.0 and fm.tanh(-50.0) == -1.0
    assert fm.tanh(1e-300) == 1e-300 and fm.expm1(1e-310) == 1e-310
    assert fm.log(1.0) == 0.0 and fm.log(0.0) == -inf and math.isnan(fm.log(-1.0))
    assert fm.log10(0.0) == -inf and fm.log10(inf) == inf and math.isnan(fm.log10(-2.0))
    assert fm.cosh(0.0) == 1.0 and fm.cosh(800.0) == inf
    assert fm.sin(0.0) == 0.0 and fm.cos(0.0) == 1.0
    assert fm.powr(8.0, -1.0 / 3.0) == pytest.approx(0.5, rel=4e-16)


def test_powers_of_ten_are_exact():
    for n in range(-22, 23):
        assert fm.exp10(float(n)) == float(f"1e{n}")
        assert fm.log10(float(f"1e{n}")) == n
    x = RNG.uniform(1e-5, 1e5, 1000)
    np.testing.assert_array_equal(fm.log10_each(x), [fm.log10(v) for v in x])
    np.testing.assert_array_equal(fm.exp10_each(-x / 1e5), [fm.exp10(-v / 1e5) for v in x])
    assert fm.log10_each(np.zeros((2, 3))).shape == (2, 3)


def test_the_identities_hold():
    x = RNG.uniform(-3, 3, 2000)
    s = np.array([fm.sin(v) for v in x])
    c = np.array([fm.cos(v) for v in x])
    np.testing.assert_allclose(s * s + c * c, 1.0, atol=4e-16)
    t = np.array([fm.tanh(v) for v in x])
    e = np.array([fm.exp(2 * v) for v in x])
    np.testing.assert_allclose(t, (e - 1) / (e + 1), rtol=1e-14, atol=1e-16)


def test_the_ir_scan_sees_a_libm_call(monkeypatch):
    """The scan behind ``test_reproducible.test_no_kernel_calls_the_c_librarys_elementary_
    functions`` (which reads the IR of every kernel a fresh process compiled) can fail: a
    numba function of a ``drill_env`` module that calls ``math.exp`` and ``math.tanh`` is
    reported, and one that calls :mod:`drill_env._support.fixedmath` is not."""
    import sys
    import types

    import repro_worker

    mod = types.ModuleType("drill_env._libm_probe")
    exec("import math, numba\nfrom drill_env._support import fixedmath as fm\n"
         "@numba.njit\ndef bad(x):\n    return math.exp(x) + math.tanh(x)\n"
         "@numba.njit\ndef good(x):\n    return fm.exp(x) + fm.tanh(x)\n", mod.__dict__)
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    assert mod.bad(0.5) == pytest.approx(mod.good(0.5), rel=1e-15)
    out = repro_worker.libm_calls(prefix=mod.__name__)
    assert set(out) == {f"{mod.__name__}.bad", f"{mod.__name__}.good"}
    assert out[f"{mod.__name__}.good"]["ir_chars"] > 0 and not out[f"{mod.__name__}.good"]["calls"]
    calls = " ".join(out[f"{mod.__name__}.bad"]["calls"])
    assert "exp" in calls and "tanh" in calls, calls
