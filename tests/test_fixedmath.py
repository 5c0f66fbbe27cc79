"""The fixed-arithmetic elementary functions (:mod:`drill_env.fixedmath`): accurate, and
the only ones the kernels call."""

import math
import re

import gymnasium as gym
import numpy as np
import pytest

import drill_env  # noqa: F401
from drill_env import fixedmath as fm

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


#: libm entry points and the LLVM intrinsics that lower to them
LIBM = re.compile(r"call[^\n]*@(llvm\.)?(exp|exp2|expm1|log|log2|log10|log1p|pow|powi|sin|cos|"
                  r"tan|sinh|cosh|tanh|asin|acos|atan|atan2|hypot|cbrt|sincos)(\.f64)?\(")


_CHECK = r"""
import json, re, sys
import gymnasium as gym
import numba
import drill_env  # noqa: F401
LIBM = re.compile(sys.argv[1])
for env_id in sorted(i for i in gym.registry if i.startswith("DrillString")):
    env = gym.make(env_id)
    env.reset(seed=0)
    for _ in range(3):
        env.step(env.action_space.sample())
gym.make("DrillString-v0", sensing="field").reset(seed=0)
out = {}
for mname, mod in list(sys.modules.items()):
    if not mname.startswith("drill_env") or mname == "drill_env.fixedmath":
        continue
    for k, v in vars(mod).items():
        if isinstance(v, numba.core.registry.CPUDispatcher) and v.signatures:
            irs = list(v.inspect_llvm().values())
            calls = sorted(set(m.group(0)[-30:] for ir in irs for m in LIBM.finditer(ir)))
            out[f"{mname}.{k}"] = {"ir_chars": sum(len(ir) for ir in irs), "calls": calls}
print(json.dumps(out))
"""


@pytest.mark.slow
def test_no_kernel_calls_the_c_librarys_elementary_functions(tmp_path):
    """Compiled afresh (an empty ``NUMBA_CACHE_DIR``: kernels loaded from the cache have
    no IR to inspect) after one short episode of every env id: no per-step kernel's
    LLVM IR calls a libm function or an intrinsic that lowers to one."""
    import json
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    r = subprocess.run([sys.executable, "-c", _CHECK, LIBM.pattern], env=env,
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    kernels = json.loads(r.stdout.strip().splitlines()[-1])
    assert len(kernels) > 20 and "drill_env.dynamics.rhs_core" in kernels, sorted(kernels)
    assert all(k["ir_chars"] > 0 for k in kernels.values())
    bad = {name: k["calls"] for name, k in kernels.items() if k["calls"]}
    assert not bad, bad
