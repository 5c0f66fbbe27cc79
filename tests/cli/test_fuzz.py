"""Fuzzing of every user-facing input: reset options, constructor arguments,
``RigParams.replace``, ``Scenario.paper``, actions (main env, vector env, the variant
models) and the command-line scripts.

The contract checked: an input is accepted, or refused with a documented exception --
a ``ValueError``/``TypeError`` (``drill_env.sim.options.OptionError`` for bad values) whose
one-line message names the offending field -- and a script exits with status 2 and one
error line, never a traceback; nothing hangs (each test has a ``timeout``; values that
would be valid but expensive, such as a steady start or a long settle, are kept out of
the draws).  Bounded: ``max_examples`` per test, the whole file ~1 min on 2 cores.

``FUZZ_COUNTS`` tallies the campaign (inputs, refusals, tracebacks, hangs);
``python -m pytest tests/cli/test_fuzz.py -n 0 -s`` prints it at the end.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drill_env.sim.options import SCENARIO_OPTIONS
from drill_env.envs.drill_string import DrillStringEnv
from drill_env.sim.params import RigParams
from drill_env.sim.simulator import Scenario

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = ROOT / "scripts"
FUZZ_COUNTS = {"inputs": 0, "accepted": 0, "refused": 0, "tracebacks": 0, "hangs": 0}
#: ``DRILL_FUZZ_SCALE=k`` multiplies every ``max_examples`` (a longer, random campaign)
SCALE = int(os.environ.get("DRILL_FUZZ_SCALE", "1"))
FAST = settings(max_examples=60 * SCALE, deadline=None, derandomize=SCALE == 1,
                database=None, suppress_health_check=list(HealthCheck))

# -- values ------------------------------------------------------------------------------
ODD = [None, True, False, np.bool_(True), "", "x", "1", "nan", b"1", 1j, 1 + 0j,
       np.complex128(2), math.nan, math.inf, -math.inf, np.float64("nan"),
       np.float32(np.inf), np.int64(5), np.float64(100.0), 0, -1, 0.0, -0.0, 1e-300,
       1e300, 10**30, [1.0], (1.0, 2.0), {"a": 1}, np.array([1.0, 2.0]),
       np.ma.masked, object()]
wild = st.one_of(st.sampled_from(ODD), st.floats(allow_nan=True, allow_infinity=True),
                 st.integers(-10**12, 10**12), st.text(max_size=4))
# plausible physical values (valid or just outside)
plausible = st.one_of(st.floats(-1e4, 1e4), st.sampled_from(
    [0.4, 1.0, 5.0, 7.0, 10.0, 100.0, 120.0, 400.0, 401.0, 1e-6, 1e-3, 0.5, 30.0, 1000.0]))
value = st.one_of(wild, plausible)


def _accept_or_named(fn, names, *, one_line=True):
    """``fn()`` succeeds, or raises ValueError/TypeError naming one of ``names``."""
    FUZZ_COUNTS["inputs"] += 1
    try:
        out = fn()
    except (ValueError, TypeError) as exc:
        msg = str(exc)
        FUZZ_COUNTS["refused"] += 1
        assert any(n in msg for n in names), f"{type(exc).__name__} does not name {names}: {msg}"
        if one_line:
            assert "\n" not in msg, f"not one line: {msg!r}"
        return None
    except Exception:
        FUZZ_COUNTS["tracebacks"] += 1
        raise
    FUZZ_COUNTS["accepted"] += 1
    return out


@pytest.fixture(scope="module")
def env():
    e = DrillStringEnv(start="equilibrium", settle_s=0.0, n_cells=64)
    e.reset(seed=0)
    return e


# -- API ---------------------------------------------------------------------------------
RESET_KEYS = list(SCENARIO_OPTIONS) + ["randomize", "start", "settle_s", "bogus"]
cheap_start = st.sampled_from(["equilibrium", "steady ", "", None, 1, "EQUILIBRIUM"])
cheap_settle = st.one_of(st.sampled_from([0.0, 0.05, -1.0, 3601.0, 1e9, math.nan, "1", True]),
                         wild.filter(lambda v: not (isinstance(v, (int, float))
                                                    and not isinstance(v, bool)
                                                    and 0.1 < v <= 3600)))


@st.composite
def reset_options(draw):
    keys = draw(st.lists(st.sampled_from(RESET_KEYS), max_size=3, unique=True))
    opts = {}
    for k in keys:
        if k == "start":
            opts[k] = draw(cheap_start)
        elif k == "settle_s":
            opts[k] = draw(cheap_settle)
        elif k == "randomize":
            opts[k] = draw(st.one_of(value, st.dictionaries(
                st.sampled_from(list(SCENARIO_OPTIONS) + ["nope"]),
                st.one_of(value, st.tuples(value, value), st.tuples(plausible, plausible)),
                max_size=2)))
        else:
            opts[k] = draw(value)
    opts.setdefault("start", "equilibrium")
    return opts


@pytest.mark.timeout(120 * SCALE)
@FAST
@given(opts=reset_options())
def test_reset_options(env, opts):
    _accept_or_named(lambda: env.reset(seed=1, options=opts),
                     list(opts) + ["options", "randomize"])


ENV_ARGS = {"action_set": value, "obs": value, "control_dt": value, "alpha": value,
            "reward_velocity": value, "wd_rpm": value, "kmr_pct": value, "eps_mpa": value,
            "randomize": value, "start": cheap_start, "settle_s": cheap_settle,
            "params": value, "actuator_tau": value, "actuator_rate": value,
            "twist_off_torque": value, "charge_remaining": value, "episode_s": value,
            "obs_clip": value, "dt": value, "tol": value,
            "n_cells": st.one_of(wild, st.sampled_from([0, 8, 15, 16, 64, 100_001, 10**9])),
            "history_s": value, "render_mode": value, "sensing": value}


@pytest.mark.timeout(120 * SCALE)
@FAST
@given(data=st.data())
def test_env_constructor(data):
    key = data.draw(st.sampled_from(sorted(ENV_ARGS)))
    v = data.draw(ENV_ARGS[key])
    kw = {key: v}
    if key not in ("start", "settle_s"):
        kw.update(start="equilibrium", settle_s=0.0)
    if key != "n_cells":
        kw["n_cells"] = 64
    _accept_or_named(lambda: DrillStringEnv(**kw), [key])


RIG_FIELDS = sorted({f for g in ("drawworks", "string", "rotary", "bit", "rock", "absorber",
                                 "friction") for f in getattr(RigParams(), g)
                     .__dataclass_fields__} | {"g", "rock", "nonexistent"})


@pytest.mark.timeout(60 * SCALE)
@settings(FAST, max_examples=150 * SCALE)
@given(key=st.sampled_from(RIG_FIELDS), v=value)
def test_rigparams_replace(key, v):
    _accept_or_named(lambda: RigParams().replace(**{key: v}), [key])


@pytest.mark.timeout(60 * SCALE)
@settings(FAST, max_examples=120 * SCALE)
@given(key=st.sampled_from(["wd_rpm", "vd_mm_s", "kmr_pct", "cmr_pct", "eps", "l_n",
                            "params"]), v=value)
def test_scenario_paper(key, v):
    sc = _accept_or_named(lambda: Scenario.paper(**{key: v}), [key])
    if sc is not None:  # an accepted scenario is physical: bounded rewards
        assert 10 * math.pi / 30 * (1 - 1e-9) <= sc.wd <= 400 * math.pi / 30 * (1 + 1e-9)


actions = st.one_of(
    value, st.lists(value, min_size=4, max_size=4),
    st.lists(st.floats(-2, 2), min_size=4, max_size=4).map(np.array),
    st.sampled_from([np.zeros(4, complex), np.ma.masked_array(np.zeros(4), [1, 0, 0, 0]),
                     np.array(["a"] * 4), np.zeros(4, dtype=object), np.zeros(4, bool),
                     np.zeros((1, 4)), np.zeros(3), np.zeros(4, np.float16),
                     np.zeros(4, np.int8)]))


@pytest.mark.timeout(120 * SCALE)
@FAST
@given(a=actions)
def test_actions(env, a):
    _accept_or_named(lambda: env.step(a), ["action"])


@pytest.mark.timeout(120 * SCALE)
@settings(FAST, max_examples=30 * SCALE)
@given(opts=reset_options(), a=actions)
def test_vector_env(opts, a):
    from drill_env.envs.vector import DrillStringVectorEnv

    vec = _vec()
    _accept_or_named(lambda: vec.reset(seed=2, options=opts),
                     list(opts) + ["options", "randomize"])
    vec.reset(seed=2, options={"start": "equilibrium"})
    batch = a if not isinstance(a, np.ndarray) or a.shape != (4,) else np.stack([a, a])
    _accept_or_named(lambda: vec.step(batch), ["action"])
    assert isinstance(vec, DrillStringVectorEnv)


_VEC = []


def _vec():
    if not _VEC:
        from drill_env.envs.vector import DrillStringVectorEnv

        _VEC.append(DrillStringVectorEnv(2, start="equilibrium", settle_s=0.0, n_cells=64))
    return _VEC[0]


MODEL_ARGS = {"control_dt": value, "episode_steps": value, "alpha": value, "start": value,
              "perturb": value, "charge_remaining": value, "obs_clip": value, "h_max": value,
              "tol": value, "n_cells": st.one_of(wild, st.sampled_from([0, 15, 64, 10**9])),
              "action_inputs": value, "params": value,
              "settle": st.sampled_from([-1.0, 1e9, math.nan, "1", True, None, 3601.0])}


@pytest.mark.timeout(120 * SCALE)
@settings(FAST, max_examples=60 * SCALE)
@given(model=st.sampled_from(["rgd", "besselink", "liu8dof"]), data=st.data())
def test_model_env(model, data):
    from drill_env.envs.drill_string import DrillStringEnv

    key = data.draw(st.sampled_from(sorted(MODEL_ARGS)))
    v = data.draw(MODEL_ARGS[key])
    e = _accept_or_named(lambda: DrillStringEnv(model=model, **{key: v}), [key])
    if e is None:
        e = DrillStringEnv(model=model)
    opt = data.draw(st.sampled_from(["start", "perturb", "settle", "nope"]))
    ov = data.draw(MODEL_ARGS["settle"] if opt == "settle" else value)
    if opt == "start" and ov == "developed":
        ov = "developed?"
    _accept_or_named(lambda: e.reset(seed=0, options={opt: ov}), [opt, "options"])
    e.reset(seed=0)
    _accept_or_named(lambda: e.step(data.draw(actions)), ["action"])


# -- command line --------------------------------------------------------------------------
def _load(name):
    mod = importlib.import_module(f"agents.cli.{name}")
    return mod


BAD_OUT = "/proc/no/such/dir/out"  # not creatable: every script stops before computing
#: script -> (its flags with values, the poison that stops it before any computation)
CLI = {
    "simulate": (["--wd-rpm", "--vd-mm-s", "--kmr-pct", "--cmr-pct", "--t-end",
                  "--window-start", "--dt", "--tol", "--sample-dt", "--json", "--plot"],
                 ["--json", BAD_OUT + ".json"]),
    "bench_sim": (["--t-end", "--radau-window", "--radau-rtol", "--json"],
                  ["--json", BAD_OUT + ".json"]),
    "bench_env": (["--seconds"], ["--seconds", "nan"]),
    "action_convergence": (["--seeds", "--steps", "--workers", "--out"], ["--out", BAD_OUT]),
    "bench_compare": (["--ref", "--rounds", "--json"], ["--rounds", "0"]),
    "bench_sweep": (["--ray-cpus", "--json", "--backends", "--spec"],
                    ["--json", BAD_OUT + ".json"]),
    "sweep": (["--out", "--workers", "--backend"], ["--out", BAD_OUT + ".csv"]),
    "absorber_grid": (["--wd-rpm", "--vd-mm-s", "--kmr-pct", "--cmr-pct", "--t-end",
                       "--window-start", "--alpha", "--workers", "--sample-dt", "--out"],
                      ["--out", BAD_OUT]),
    "stability_map": (["--wd-range", "--n-wd", "--n-k", "--kmr-pct", "--json", "--out",
                       "--n-cheb"], ["--out", BAD_OUT + ".png"]),
    "fig_rgd": (["--t-end", "--small", "--large", "--beta", "--out"],
                ["--out", BAD_OUT + ".png"]),
    "fig_besselink": (["--n-grid", "--out"], ["--out", BAD_OUT + ".png"]),
    "fig_liu8dof": (["--low-rpm", "--high-rpm", "--duration", "--json", "--out"],
                    ["--out", BAD_OUT + ".png"]),
    "fig_rig4dof": (["--t-end", "--wd-rpm", "--vd-mm-s", "--json", "--out"],
                    ["--out", BAD_OUT + ".png"]),
    "ship_policy": (["--dest", "--description", "--rehash"], ["--dest", BAD_OUT]),
    "bench_train": (["--config", "--algo", "--timesteps", "--points", "--workers", "--seed"],
                    ["--timesteps", "0"]),
    "bench_peer": (["--windows", "--window", "--repeat", "--interval", "--sub-dt", "--json",
                    "--update-readme"], ["--json", BAD_OUT + ".json"]),
    "curves": (["--runs", "--out"], ["--runs", "x=/nonexistent"]),
    "power": (["--pair", "--part", "--n-scenarios", "--delta", "--power", "--alpha",
               "--starts"], ["/nonexistent/runs.csv"]),
    "train": (["--algo", "--config", "--timesteps", "--n-envs", "--episode-s",
               "--randomize-points", "--seed", "--out"],
              ["--algo", "ppo", "--config", str(ROOT / "agents/hyperparams/ppo.yml"),
               "--out", BAD_OUT]),
}
SPEC = str(ROOT / "agents/sweep/specs/absorber_quick.yml")
arg_text = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "0", "-1", "1e9", "1e-9", "abc", "", "1,2",
                     "0.4,100", "1e300", "10**9", "/tmp", "/proc/x", "/dev/null", "x.foo",
                     "ppo", "local", "ray", SPEC, "5", "100", "0.01"]),
    st.text(alphabet="0123456789.e-+,nainf/x", max_size=6))


def _run_cli(name, argv):
    mod = _load(name)
    from agents.cli import common as _cli

    err, out = io.StringIO(), io.StringIO()
    FUZZ_COUNTS["inputs"] += 1
    code = None
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = _cli.run(mod.main, argv)
        except SystemExit as exc:
            code = exc.code
    text = err.getvalue()
    if "Traceback" in text:
        FUZZ_COUNTS["tracebacks"] += 1
    return code, text


@pytest.mark.timeout(240 * SCALE)
@settings(FAST, max_examples=100 * SCALE)
@given(name=st.sampled_from(sorted(CLI)), data=st.data())
def test_cli_arguments(name, data):
    flags, poison = CLI[name]
    picked = data.draw(st.lists(st.sampled_from(flags), min_size=1, max_size=3, unique=True))
    argv = []
    for f in picked:
        argv += [f] + ([data.draw(arg_text)] * (2 if f == "--wd-range" else 1))
    if name == "sweep":
        argv = [data.draw(st.sampled_from([SPEC, "/tmp", "/dev/null", "nope.yml"]))] + argv
    if name == "ship_policy":
        argv = data.draw(st.sampled_from([[], ["/tmp", "x y"], ["/nonexistent", "p"]])) + argv
    argv += poison
    code, text = _run_cli(name, argv)
    assert "Traceback" not in text, f"{name} {argv}: {text}"
    assert code == 2, f"{name} {argv}: exit {code!r}, stderr {text!r}"
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert lines and "error" in lines[-1], f"{name} {argv}: {text!r}"
    FUZZ_COUNTS["refused"] += 1


@pytest.mark.timeout(120)
def test_cli_specs_and_outputs(tmp_path):
    """The reported cases: YAML bombs, huge samples, non-UTF-8 and deep specs, bad
    configs, clashing outputs -- each one line, exit 2, before any computation."""
    laughs = tmp_path / "laughs.yml"
    laughs.write_text('a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
                      + "".join(f"{c}: &{c} [" + ",".join([f"*{p}"] * 9) + "]\n"
                                for p, c in zip("abcdefgh", "bcdefghi")) + "kind: simulate\n")
    many = tmp_path / "many.yml"
    many.write_text("kind: simulate\nrandom: {vd_mm_s: {low: 5, high: 9}}\nsamples: 2000000\n")
    binary = tmp_path / "bin.yml"
    binary.write_bytes(b"kind: simulate\nname: \xff\xfe\n")
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    big = tmp_path / "big.yml"
    big.write_text("kind: simulate\n# " + "x" * 2_000_000 + "\n")
    cfg = tmp_path / "cfg.yml"
    cases = [("sweep", [str(p), "--dry-run"]) for p in (laughs, many, binary, deep, big)]
    for body in ("learning_rate: abc", "bogus_key: 1", "n_envs: 0", "policy: NoSuchPolicy",
                 "n_steps: true", "env_kwargs: {wd_rpm: 1e-9}", "randomize: {wd_rpm: 5}"):
        p = tmp_path / f"cfg{len(cases)}.yml"
        p.write_text("DrillString-v0:\n  policy: MlpPolicy\n  " + body + "\n")
        cases.append(("train", ["--algo", "ppo", "--config", str(p)]))
    cfg.write_text("DrillString-v0: [1, 2]\n")
    cases += [("train", ["--algo", "ppo", "--config", str(cfg)]),
              ("train", ["--algo", "ppo", "--config", str(laughs)]),
              ("simulate", ["--json", str(tmp_path / "a.png"), "--plot", str(tmp_path / "a.png")]),
              ("simulate", ["--json", str(tmp_path)]),
              ("simulate", ["--plot", str(tmp_path / "x.nofmt")]),
              ("bench_sim", ["--radau-rtol", "0"]),
              ("bench_sweep", ["--ray-cpus", "0"]),
              ("bench_compare", ["--ref", "no-such-ref"]),
              ("bench_compare", ["--ref", "HEAD~100000"]),
              ("fig_rig4dof", ["--json", str(tmp_path / "f.png"), "--out",
                               str(tmp_path / "f.png")])]
    for name, argv in cases:
        code, text = _run_cli(name, argv)
        assert "Traceback" not in text and code == 2, (name, argv, code, text)
        FUZZ_COUNTS["refused"] += 1


@pytest.mark.timeout(300)
@pytest.mark.parametrize("argv", [
    ["simulate.py", "--wd-rpm", "x"], ["simulate.py", "--json", BAD_OUT + ".json"],
    ["bench_sim.py", "--radau-rtol", "0"], ["bench_sweep.py", "--ray-cpus", "0"],
    ["sweep.py", "/dev/null", "--dry-run"], ["fig_rgd.py", "--t-end", "1e300"]])
def test_cli_entry_points(argv):
    """The ``python scripts/X.py`` entry points themselves (a handful, in subprocesses):
    exit 2, one error line, no traceback."""
    import subprocess

    FUZZ_COUNTS["inputs"] += 1
    r = subprocess.run([sys.executable, str(SCRIPTS / argv[0]), *argv[1:]], cwd=ROOT,
                       capture_output=True, text=True, timeout=240)
    if "Traceback" in r.stderr:
        FUZZ_COUNTS["tracebacks"] += 1
    assert r.returncode == 2 and "Traceback" not in r.stderr, (argv, r.returncode, r.stderr)
    assert "error" in r.stderr.strip().splitlines()[-1]
    FUZZ_COUNTS["refused"] += 1


def test_zz_report():
    """The campaign's tally (printed with ``-s``): no tracebacks, no hangs."""
    print(f"\nfuzz campaign: {FUZZ_COUNTS}")
    assert FUZZ_COUNTS["tracebacks"] == 0 and FUZZ_COUNTS["hangs"] == 0
