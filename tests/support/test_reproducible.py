"""Numbers that hold on any x86-64 machine: no BLAS/LAPACK kernel choice, no numba CPU
target reaches a trajectory.

A stick-slip episode is chaotic: a difference in the last bit of any number that feeds
it grows to a different trajectory within seconds (``test_one_ulp_changes_the_hash``:
one ulp of the start state's bit speed moves the final observation by tens of percent
in 6 s).  OpenBLAS picks its kernel for the CPU at run time, and its kernels differ in
the last bits, so every per-step path computes without BLAS (:mod:`drill_env._support.fixedla`)
and every design-time LAPACK result is rounded before it drives an episode.

``test_trajectories_identical_across_machines`` runs ``tests/repro_worker.py`` (short
episodes of every registered ``DrillString*`` id and every classical controller, from
their stick-slip starts, and of the ``field`` preset with the field track's controllers
on the field sensors, hashed) in subprocesses that emulate other machines, each
differing from the host in two ways: an old CPU (OpenBLAS's ``Prescott`` kernels, SSE3,
and no FMA as far as glibc's libm is concerned, below) and a new one (``Haswell``
kernels, AVX2+FMA, with ``NUMBA_CPU_NAME=generic``: no host-specific code generation).
Each has a fresh numba cache (so numba really compiles for its target) and a fresh
steady-start cache, and the test requires the host's hashes everywhere (two changes
cannot restore the host's bits by chance; split a variant in :data:`VARIANTS` to tell
which of its two made a difference).  Two subprocesses run at a time (~2 min on 2 idle
cores).

The C library's ``exp``/``tanh``/``sin``/``pow``... have FMA variants (glibc selects
them on FMA machines; ``GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA`` changed ~0.1 % of
their results in the last bit, and then every trajectory but RGD's): the per-step
paths use :mod:`drill_env._support.fixedmath` instead, the variant ``sse3_no_fma`` hides glibc's
FMA variants (numba, numpy and OpenBLAS read the CPU themselves and are unaffected),
and ``test_no_kernel_calls_the_c_librarys_elementary_functions`` reads the LLVM IR of
every kernel the host's run compiled afresh.  The Rosenbrock tableau
is computed in a fixed order (:func:`drill_env._support.fixedla.rosenbrock_tableau`):
``test_tableau_independent_of_blas`` checks its bits under every kernel.
"""

from __future__ import annotations

import inspect
import json
import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from subproc_util import script_env  # tests/subproc_util.py

ROOT = Path(__file__).resolve().parents[2]
WORKER = ROOT / "tests" / "repro_worker.py"
#: the machine variants: name -> environment settings (None: unset)
VARIANTS = {
    "host": {},
    "sse3_no_fma": {"OPENBLAS_CORETYPE": "Prescott",
                    "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX,-FMA4"},
    "haswell_generic": {"OPENBLAS_CORETYPE": "Haswell", "NUMBA_CPU_NAME": "generic"},
}
_UNSET = ("OPENBLAS_CORETYPE", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES", "NUMBA_CACHE_DIR",
          "DRILL_ENV_CACHE", "GOTO_CORETYPE")


def _env(settings: dict, tmp: Path) -> dict:
    env = {k: v for k, v in script_env().items() if k not in _UNSET}
    env.update(settings)
    env["NUMBA_CACHE_DIR"] = str(tmp / "numba")
    env["DRILL_ENV_CACHE"] = str(tmp / "steady")
    env["NUMBA_NUM_THREADS"] = "1"
    env["OPENBLAS_NUM_THREADS"] = "1"
    return env


def _run_worker(args, settings, tmp: Path) -> dict:
    tmp.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run([sys.executable, str(WORKER), *args], cwd=ROOT,
                          env=_env(settings, tmp), capture_output=True, text=True,
                          timeout=1200)
    assert proc.returncode == 0, (f"worker {args} {settings} failed:\n"
                                  f"{proc.stderr[-4000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def variant_runs(tmp_path_factory):
    """``{variant: worker output}`` of the ``hashes`` mode (two subprocesses at a time;
    the host's also scans the LLVM IR of the kernels it compiled: ``--ir``)."""
    base = tmp_path_factory.mktemp("repro")

    def one(item):
        name, settings = item
        return name, _run_worker(["hashes"] + (["--ir"] if name == "host" else []), settings,
                                 base / name)

    with ThreadPoolExecutor(max_workers=max(1, min(2, os.cpu_count() or 1))) as ex:
        out = dict(ex.map(one, VARIANTS.items()))
    out["_dir"] = base
    return out


def test_runs_cover_every_env_and_classical_controller(variant_runs):
    import gymnasium as gym

    import drill_env  # noqa: F401
    from agents.controllers import registry
    from agents.controllers.variants import CONTROLLERS, VARIANT_IDS

    runs = set(variant_runs["host"]["runs"])
    want = {f"env:{k}" for k in gym.registry if k.startswith("DrillString")}
    want |= {f"ctrl:{n}" for n in registry.names(kind="classical")}
    want |= {f"variant:{e}:{c}" for e in VARIANT_IDS for c in CONTROLLERS}
    want |= {"env:DrillString-v0:field"} | {f"field:{n}" for n in registry.names(kind="classical")
                                            if not registry.get(n).oracle
                                            and n not in ("lqr", "mpc")}
    assert want <= runs, sorted(want - runs)


def test_trajectories_identical_across_machines(variant_runs):
    """Every run hashes the same under every emulated machine."""
    ref = variant_runs["host"]["runs"]
    bad = {}
    for name in VARIANTS:
        runs = variant_runs[name]["runs"]
        diff = sorted(k for k in ref if runs.get(k) != ref[k])
        if diff:
            bad[name] = diff
    assert not bad, f"trajectories differ from the host's: {bad}"


def test_tableau_independent_of_blas(variant_runs):
    tabs = {name: variant_runs[name]["tableau"] for name in VARIANTS}
    assert len(set(tabs.values())) == 1, tabs


def test_no_kernel_calls_the_c_librarys_elementary_functions(variant_runs):
    """The host's run compiled every per-step kernel afresh (an empty ``NUMBA_CACHE_DIR``:
    kernels loaded from the cache have no IR to inspect), after the episodes of every env
    id, controller and variant: no kernel's LLVM IR calls a libm function or an intrinsic
    that lowers to one (``repro_worker.LIBM``; :mod:`drill_env._support.fixedmath` excepted).
    Before that module, glibc's FMA variants hidden gave other hashes."""
    kernels = variant_runs["host"]["ir"]
    assert len(kernels) > 20 and "drill_env.sim.dynamics.rhs_core" in kernels, sorted(kernels)
    assert all(k["ir_chars"] > 0 for k in kernels.values())
    bad = {name: k["calls"] for name, k in kernels.items() if k["calls"]}
    assert not bad, bad


def test_one_ulp_changes_the_hash(variant_runs):
    """The test can fail: one ulp of the start state's bit speed changes the hash, and
    the episode is chaotic enough to grow it far beyond rounding (the host variant's
    numba cache is reused: no recompilation)."""
    res = _run_worker(["ulp"], VARIANTS["host"], variant_runs["_dir"] / "host")
    ref = variant_runs["host"]["runs"]
    for env_id, r in res.items():
        assert r["base"] == ref[f"env:{env_id}"]  # the same episode as the hashes run
        assert r["kicked"] != r["base"], env_id
        assert r["dev"] > 1e-9, (env_id, r["dev"])  # grown from 1e-16


# -- the per-step paths use no BLAS (a static guard against regressions) ------------------
_BLAS = re.compile(r"np\.dot|np\.linalg|np\.matmul|np\.einsum|np\.inner|scipy\.linalg|"
                   r"\bsla\.|\.dot\(|[\w\)\]]\s*@\s*[\w\(\[]|np\.vdot|np\.tensordot")


def _src(obj) -> str:
    obj = getattr(obj, "py_func", obj)
    lines = inspect.getsource(obj).splitlines()
    code = [ln.split("#")[0] for ln in lines]
    text = "\n".join(code)
    return re.sub(r'"""[\s\S]*?"""', "", text)  # docstrings


def _per_step_functions():
    import numba

    import agents.controllers.composite
    import agents.controllers.fixed
    import agents.controllers.lqr
    import agents.controllers.mpc
    import agents.controllers.pid
    import agents.rl.residual
    import agents.controllers.softtorque
    import agents.controllers.variants
    import drill_env.task.rig
    import drill_env.envs.drill_string
    import drill_env._support.fixedla
    import drill_env.models.task
    import drill_env.models.kernel
    import drill_env.envs.vector
    import drill_env.envs.wrappers
    from drill_env.models import MODELS, model_class

    out = []
    kernels = [drill_env.models.kernel, drill_env._support.fixedla, drill_env.task.rig]
    kernels += [sys.modules[model_class(k).__module__] for k in MODELS]
    for mod in kernels:  # every numba function of the variant kernels
        for name, f in vars(mod).items():
            if isinstance(f, numba.core.registry.CPUDispatcher) and \
                    getattr(f.py_func, "__module__", None) == mod.__name__:
                out.append((f"{mod.__name__}.{name}", f))
    per_step = ("act", "command", "state", "torque", "_ramp", "_command", "voltage", "step",
                "_observe", "_info", "observe", "__call__", "combine", "info_row", "info_arrays",
                "to_physical", "reset_rows", "_observe_row", "_record")
    for mod in (agents.controllers.lqr, agents.controllers.mpc, agents.controllers.pid, agents.controllers.softtorque, agents.controllers.fixed, agents.controllers.composite,
                agents.controllers.variants, agents.rl.residual, drill_env.envs.drill_string, drill_env.models.task,
                drill_env.envs.vector, drill_env.envs.wrappers, drill_env.task.rig):
        for cname, cls in vars(mod).items():
            if inspect.isclass(cls) and cls.__module__ == mod.__name__:
                for meth in per_step:
                    f = cls.__dict__.get(meth)
                    if inspect.isfunction(f):
                        out.append((f"{mod.__name__}.{cname}.{meth}", f))
    for k in MODELS:
        cls = model_class(k)
        for meth in ("observe", "info", "whirl_state"):
            if meth in cls.__dict__:
                out.append((f"{cls.__module__}.{cls.__name__}.{meth}", cls.__dict__[meth]))
    return out


def test_no_blas_on_per_step_paths():
    funcs = _per_step_functions()
    assert len(funcs) > 30
    bad = [name for name, f in funcs if _BLAS.search(_src(f))]
    assert not bad, f"BLAS/LAPACK on a per-step path: {bad}"


def test_fixedla_agrees_with_numpy_and_rounds():
    from drill_env._support import fixedla, fixedmath

    rng = np.random.default_rng(0)
    A, b = rng.standard_normal((6, 6)), rng.standard_normal(6)
    np.testing.assert_allclose(fixedla.matvec(A, b, np.empty(6)), A @ b, rtol=1e-13,
                               atol=1e-13)
    np.testing.assert_allclose(fixedla.solve(A, b), np.linalg.solve(A, b), rtol=1e-11)
    assert fixedla.dot(b, b) == pytest.approx(float(b @ b), rel=1e-14)
    with pytest.raises(np.linalg.LinAlgError):
        fixedla.solve(np.zeros((2, 2)), np.ones(2))
    L = np.tril(rng.standard_normal((4, 4))) + 3 * np.eye(4)
    np.testing.assert_allclose(fixedla.lower_inverse(L) @ L, np.eye(4), atol=1e-14)
    np.testing.assert_allclose(fixedla.matmul(A[:4, :4], L), A[:4, :4] @ L, rtol=1e-13,
                               atol=1e-13)
    assert fixedla.round_design(1.0 / 3.0) == 0.3333333333
    assert fixedla.round_design(1.0 / 3.0 + 1e-16) == 0.3333333333  # the last bit gone
    z = fixedla.round_design(np.array([1 / 3 + 2j / 3]))
    assert z.dtype == complex and z[0] == complex(0.3333333333, 0.6666666667)
    assert np.isnan(fixedla.round_design(float("nan")))
    x = rng.uniform(1e-5, 1e5, 1000)
    np.testing.assert_allclose(fixedmath.log10_each(x), np.log10(x), rtol=1e-15)
    np.testing.assert_allclose(fixedmath.exp10_each(np.log10(x)), x, rtol=1e-14)
    assert fixedmath.log10_each(np.array([0.0]))[0] == -np.inf
