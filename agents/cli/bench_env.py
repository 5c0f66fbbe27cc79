#!/usr/bin/env python
"""Environment throughput: DrillString-v0 scalar, native vector, SyncVectorEnv, Pendulum.

Measures env steps per second in one run, after a warm-up (numba compilation and the
steady-start cache are excluded from the timing), with random actions at the default
control period (0.05 s).  Episodes autoreset inside the timed window (the resets come
from the in-memory steady-start cache).  Also reports the integrator steps per control
step, which set the cost of the physics, and the same figures with the action held at a
smooth operating point (absorber K 0.4 %, C 100 %, nominal voltages) to separate the
Python overhead from the physics.  The random actions' integrator steps are also split
by the absorber stiffness the action commands and, replayed one integrator step at a
time, by the bit's contact with the rock (in flight, on bottom in phase I or II, a
touchdown or lift-off): where the physics costs steps.

*Python per env step outside the kernel* (:func:`python_per_step`): the CPU time
(``time.process_time``) of ``env.step`` on a *null-physics* copy of the env -- every row
made inactive (``core.batch._all`` False), so the one compiled step call integrates a
zero-length window -- against a ``Pendulum-v1`` step (both made by ``gym.make``, so both
carry the same wrappers), in alternating rounds in the same process, best round of
each.  The null step runs the whole Python path of a real step: the action check, the
compiled call's dispatch and argument unboxing, the observation, the reward and
termination bookkeeping and the ``info`` dict; it leaves out only the integrator's
steps.  Its compiled call still does work of its own -- the zero-length window's set-up
(the integrator's workspace) and one observation of the state, the action map, the
reward and the observation's arithmetic -- so that call, captured from one null step
with its arguments, is also timed inside compiled code (a numba loop calling it: no
dispatch from Python), and *Python* is the null step less that in-kernel time: the
interpreter's work, numpy's and numba's dispatch and argument unboxing.  Both are
printed, in Pendulum steps, with the full step's CPU time on the same actions.  The
vector env's figures are the same over 64 rows, per row.  ``--python-only`` prints just
this block.

Usage::

    python scripts/bench_env.py                # ~3 s per measurement
    python scripts/bench_env.py --seconds 1    # quicker
    python scripts/bench_env.py --python-only  # the Python-per-step figures only
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numba as nb
import numpy as np

import gymnasium as gym

from agents.cli import common as _cli
import drill_env  # noqa: F401  (registers the ids)
from drill_env.sim.dynamics import STICK_THRESHOLD
from drill_env.sim.simulator import DEFAULT_DT

ENV_ID = "DrillString-v0"
#: the smooth operating point of the held-action figures: the env's scenario options and
#: the physical inputs the action commands (K 0.4 % of 7.54e9 N/m, C 5.13e4 N s/m)
HELD_OPTS = dict(kmr_pct=0.4, cmr_pct=100.0)
HELD_INPUTS = dict(k_mr=0.004 * 7.54e9, c_mr=5.13e4)


def _hst(env) -> np.ndarray:
    """The integrator's counters summed over the rows: accepted, rejected, forced,
    resolution-capped steps (see :func:`drill_env.sim.dynamics.advance`)."""
    b = env.unwrapped.core.batch if hasattr(env, "unwrapped") else env.core.batch
    out = np.zeros(4)
    k = min(b.HST.shape[1] - 1, 4)
    out[:k] = b.HST[:, 1:1 + k].sum(axis=0)
    return out


def _kernel_steps(env) -> float:
    c = _hst(env)
    return float(c[0] + c[1])


def step_causes(make, actions, n_steps: int = 400) -> dict:
    """Integrator steps per control step split by cause, over ``n_steps`` env steps:
    ``chatter`` -- accepted steps the resolution bound shortened (the bit's mode on a
    soft absorber); ``switch`` -- rejected and forced steps (the step controller
    meeting a switch of the bit law: a friction band, touchdown, lift-off);
    ``smooth`` -- the other accepted steps."""
    env = make()
    env.reset(seed=1)
    tot = np.zeros(4)
    c0 = _hst(env)
    for i in range(n_steps):
        _, _, te, tr, _ = env.step(actions[i % len(actions)])
        if te or tr:
            tot += _hst(env) - c0
            env.reset()
            c0 = _hst(env)
    tot += _hst(env) - c0
    acc, rej, forced, cap = tot / n_steps
    return {"smooth": acc - cap, "chatter": cap, "switch": rej + forced, "forced": forced}


def _k_bands(par) -> list[tuple]:
    """The bands of the commanded absorber stiffness, as fractions of ``K_mr_max``:
    ``(name, lo, hi)``.  The edges come from the bit's mode on the absorber alone,
    ``sqrt(K_mr / m_bit) / 2 pi``: below 1 % of ``K_mr_max``; up to the resolution
    frequency (:data:`drill_env.sim.dynamics.RES_HZ`, where the resolution bound holds the
    step); above it (the mode left to the error control, which follows its ringing
    after each change of ``K_mr``)."""
    from drill_env.sim import dynamics as dyn
    k_res = par.string.m_bit * (2.0 * np.pi * dyn.RES_HZ) ** 2 / par.absorber.K_mr_max
    return [("K < 1 %", 0.0, 0.01),
            (f"1 % <= K < {100 * k_res:.0f} %", 0.01, k_res),
            (f"K >= {100 * k_res:.0f} % (> {dyn.RES_HZ:g} Hz)", k_res, np.inf)]


def steps_by_stiffness(split: dict, n_steps: int) -> list[tuple]:
    """Integrator steps (accepted + rejected) per control step, split by the absorber
    stiffness ``K_mr`` the action commands (:func:`_k_bands`), from the
    :func:`steps_by_contact` table of ``n_steps`` control steps (a control step lies
    in one band: its time share is its share of the control steps).  Returns ``(band,
    share of control steps, integrator steps per control step, share of all integrator
    steps)`` rows."""
    tab = split["table"]
    steps = (tab[..., 1] + tab[..., 2]).sum(axis=1)
    share = tab[..., 0].sum(axis=1) / tab[..., 0].sum()
    return [(name, float(share[k]),
             float(steps[k] / (share[k] * n_steps)) if share[k] > 0 else float("nan"),
             float(steps[k] / steps.sum())) for k, name in enumerate(split["bands"])]


#: the bit's contact over one integrator step (:func:`steps_by_contact`)
CONTACT = ("in flight", "on bottom, phase I", "on bottom, phase II", "touchdown or lift-off")


def steps_by_contact(make, actions, n_steps: int = 800) -> dict:
    """Integrator steps split by the bit's contact with the rock over each step and by
    the commanded stiffness band (:func:`_k_bands`), over ``n_steps`` control steps.

    Each control step is replayed from a copy of the row taken before it, one kernel
    call per integrator step (:func:`drill_env.sim.dynamics.advance` paused after each
    step, with the inputs the env's step held), so every integrator step is classified:
    :data:`CONTACT` from the off-bottom integral over the step (off bottom at both ends,
    on bottom at both ends, or a touchdown or lift-off inside: half the step) and, on
    bottom, the bit law's phase at the step's start.  The replay must end on the env's
    own state bit for bit (else ``RuntimeError``).  Returns ``{"bands": names,
    "table": (bands, CONTACT, 4)}`` with the time [s], accepted, rejected and
    resolution-capped steps (``hstate[4]``) of each cell, ``"off_bottom_s"``, the
    env's own off-bottom time over the same control steps, and ``"stuck"``: the time [s]
    and the attempts (accepted + rejected) of the steps that start with the bit stuck
    (``w < 1 %`` of ``w_d``, the first band of ``bench_sim.PHASES``), what a switched stick
    phase could save.
    """
    from drill_env.sim import dynamics as dyn
    env = make()
    env.reset(seed=1)
    core, par = env.unwrapped.core, env.unwrapped.params
    b = core.batch
    bands = _k_bands(par)
    edges = np.array([lo for _, lo, _ in bands[1:]])
    tab = np.zeros((len(bands), len(CONTACT), 4))
    rec, obs = np.empty((1, dyn.NOBS)), np.empty(dyn.NOBS)
    period = 2.0 * np.pi / b.P[0, dyn.P_N]
    off_env = 0.0
    stuck = np.zeros(2)
    for i in range(n_steps):
        y, prof, meta = b.Y[0].copy(), b.PROF[0].copy(), b.META[0].copy()
        hst, acc, t = b.HST[0].copy(), b.ACC[0].copy(), float(b.T[0])
        off0 = acc[dyn.A_OFF]
        _, _, te, tr, _ = env.step(actions[i % len(actions)])
        off_env += b.ACC[0, dyn.A_OFF] - off0
        drive = b.DRIVE[0].copy()  # the inputs the step held
        k = int(np.searchsorted(edges, drive[dyn.U_KMR] / par.absorber.K_mr_max,
                                side="right"))
        t_end = t + core.control_dt
        u = drive[:dyn.NUH].copy()
        while t < t_end:
            u[1] = dyn.drawworks_voltage(drive, t)
            dyn.observe(y, u, prof, period, b.P[0], obs, t)
            before = (acc[dyn.A_OFF], hst[1], hst[2], hst[4])
            is_stuck = y[dyn.W] < STICK_THRESHOLD * float(b.WD[0])
            status, t_new, _ = dyn.advance(y, prof, meta, t, t_end, b.dt, b.tol, hst, drive,
                                           b.P[0], float(b.WD[0]), float(b.VD[0]), 0.0, 0.0,
                                           rec, acc, t + 1e-12)
            if status != dyn.OK:
                raise RuntimeError(f"the contact split diverged at t = {t:.3f} s")
            h = t_new - t
            off = (acc[dyn.A_OFF] - before[0]) / h
            c = (0 if off > 0.75 else 3 if off > 0.25
                 else 1 if obs[dyn.O_PHASE] == 1.0 else 2)
            tab[k, c] += (h, hst[1] - before[1], hst[2] - before[2], hst[4] - before[3])
            if is_stuck:
                stuck += (h, hst[1] - before[1] + hst[2] - before[2])
            t = t_new
        if not (np.array_equal(y, b.Y[0]) and t == b.T[0]):
            raise RuntimeError(f"the replay of control step {i} left the env's trajectory")
        if te or tr:
            env.reset()
    return {"bands": [name for name, _, _ in bands], "table": tab, "off_bottom_s": off_env,
            "stuck": stuck}


def compare_methods(make, actions, n_steps: int = 400, rounds: int = 3) -> dict:
    """The integration methods of :class:`drill_env.sim.simulator.Simulator` (``method=``)
    on the same control steps: the env runs ``n_steps`` steps of ``actions`` (its own
    single-rate kernel), and each control step is integrated again from the row's state
    before it, with the inputs the step held, by each method's kernel (each carrying its
    own step-size memory from one control step to the next).  Returns, per method, the
    kernel CPU time per control step [us] (the median over ``rounds`` rounds, the methods
    alternating) and the integrator attempts per control step (macro and fast ones for
    the multirate method); ``"final_dev"`` is the largest deviation of the multirate end
    states from the single-rate ones in units of the error norm's scale times ``tol``
    (median over the steps)."""
    from drill_env.sim import dynamics as dyn
    from drill_env.sim import multirate as mr
    env = make()
    env.reset(seed=1)
    core = env.unwrapped.core
    b = core.batch
    starts = []
    for i in range(n_steps):
        y, prof, meta = b.Y[0].copy(), b.PROF[0].copy(), b.META[0].copy()
        t = float(b.T[0])
        _, _, te, tr, _ = env.step(actions[i % len(actions)])
        starts.append((y, prof, meta, b.DRIVE[0].copy(), t))
        if te or tr:
            env.reset()
    kernels = {"ros34pw2": (dyn.advance, dyn.NHST), "multirate": (mr.advance_mr, mr.NHST_MR)}
    rec = np.empty((1, dyn.NOBS))
    p, wd, vd = b.P[0], float(b.WD[0]), float(b.VD[0])
    out = {m: {"cpu_us": [], "attempts": 0.0, "macro": 0.0} for m in kernels}
    ends = {}
    for _ in range(rounds):
        for name, (kern, nh) in kernels.items():
            hst = np.zeros(nh)
            cpu = 0
            fin = []
            for y0, prof0, meta0, drive, t in starts:
                y, prof, meta, acc = y0.copy(), prof0.copy(), meta0.copy(), np.zeros(dyn.NACC)
                c0 = time.process_time_ns()
                status, _, _ = kern(y, prof, meta, t, t + core.control_dt, b.dt, b.tol, hst,
                                    drive, p, wd, vd, 0.0, 0.0, rec, acc, np.inf)
                cpu += time.process_time_ns() - c0
                if status != dyn.OK:
                    raise RuntimeError(f"{name} diverged at t = {t:.3f} s")
                fin.append(y)
            out[name]["cpu_us"].append(cpu / 1e3 / len(starts))
            att = hst[1] + hst[2] if name == "ros34pw2" else hst[5] + hst[6]
            out[name]["attempts"] = att / len(starts)
            out[name]["macro"] = (hst[1] + hst[2]) / len(starts)
            ends[name] = np.array(fin)
    for v in out.values():
        v["cpu_us"] = float(np.median(v["cpu_us"]))
    scale = b.tol * (dyn.ERR_SCALE + dyn.ERR_REL * np.abs(ends["ros34pw2"]))
    dev = np.max(np.abs(ends["multirate"] - ends["ros34pw2"]) / scale, axis=1)
    out["final_dev"] = float(np.median(dev))
    return out


def print_methods(name: str, res: dict) -> None:
    r, m = res["ros34pw2"], res["multirate"]
    print(f"  {name:<20} ros34pw2 {r['cpu_us']:8.0f} us/step {r['attempts']:7.1f} attempts   "
          f"multirate {m['cpu_us']:8.0f} us/step {m['attempts']:7.1f} fast + {m['macro']:5.1f} "
          f"macro attempts   speed-up {r['cpu_us'] / m['cpu_us']:5.2f} x   end-state "
          f"deviation (median) {res['final_dev']:.1f} tol units")


def bench_single(make, actions, seconds: float):
    """Steps/s of one scalar env; returns (steps/s, integrator steps per env step)."""
    env = make()
    env.reset(seed=0)
    for a in actions[:20]:  # warm-up
        _, _, te, tr, _ = env.step(a)
        if te or tr:
            env.reset()
    n, k0, ksum = 0, None, 0.0
    env.reset(seed=1)
    k0 = _kernel_steps(env)
    t0 = time.perf_counter()
    while True:
        for a in actions:
            _, _, te, tr, _ = env.step(a)
            n += 1
            if te or tr:
                ksum += _kernel_steps(env) - k0
                env.reset()
                k0 = _kernel_steps(env)
        if time.perf_counter() - t0 >= seconds:
            break
    el = time.perf_counter() - t0
    ksum += _kernel_steps(env) - k0
    return n / el, ksum / n


def bench_vector(envs, actions, seconds: float, kernel=True):
    """Total env-steps/s of a vector env (actions: (m, N, dim))."""
    envs.reset(seed=0)
    for a in actions[:10]:
        envs.step(a)
    envs.reset(seed=1)
    k0 = _kernel_steps(envs) if kernel else 0.0
    n = 0
    t0 = time.perf_counter()
    while True:
        for a in actions:
            envs.step(a)
            n += envs.num_envs
        if time.perf_counter() - t0 >= seconds:
            break
    el = time.perf_counter() - t0
    # integrator steps are counted per episode row and reset with it: lower bound
    ks = (_kernel_steps(envs) - k0) / n if kernel else float("nan")
    return n / el, ks


def bench_pendulum(seconds: float):
    env = gym.make("Pendulum-v1")
    rng = np.random.default_rng(0)
    acts = rng.uniform(-2, 2, (1000, 1)).astype(np.float32)
    env.reset(seed=0)
    n = 0
    t0 = time.perf_counter()
    while True:
        for a in acts:
            _, _, te, tr, _ = env.step(a)
            n += 1
            if te or tr:
                env.reset()
        if time.perf_counter() - t0 >= seconds:
            break
    return n / (time.perf_counter() - t0)


def _null_physics(env):
    """``env`` with every row of its core made inactive: its compiled step call then
    integrates a zero-length window (the state does not move); checked after one step."""
    core = env.unwrapped.core
    core.batch._all[:] = False
    t0 = core.batch.T.copy()
    return core, t0


@nb.njit
def _repeat(kernel, args, m):
    """``kernel(*args)`` ``m`` times from compiled code (no dispatch from Python)."""
    for _ in range(m):
        kernel(*args)


def _captured_kernel(env, action):
    """``(kernel, args)`` of the compiled step call that one ``env.step(action)`` makes
    (:func:`drill_env.task.stepkernel.step_rows` or its parallel twin)."""
    from drill_env.task import stepkernel as sk

    names = ("step_rows", "step_rows_parallel")
    orig = {k: getattr(sk, k) for k in names}
    got = {}

    def recorder(name):
        def call(*args):
            got["call"] = (orig[name], args)
            return orig[name](*args)
        return call

    for k in names:
        setattr(sk, k, recorder(k))
    try:
        env.step(action)
    finally:
        for k, f in orig.items():
            setattr(sk, k, f)
    return got["call"]


def _cpu_per_call(fn, n: int) -> float:
    """CPU microseconds per call of ``fn(k)`` over ``k = 0 .. n-1``."""
    t0 = time.process_time()
    for k in range(n):
        fn(k)
    return (time.process_time() - t0) / n * 1e6


def python_per_step(make, actions, seconds: float, rounds: int = 5) -> dict:
    """CPU microseconds of one step of the env ``make()`` outside the integrator, against
    a ``Pendulum-v1`` step, in the same process (module docstring).

    ``actions`` ``(m, dim)`` for a scalar env or ``(m, N, dim)`` for a vector env.  The
    null-physics step and the Pendulum step are timed in ``rounds`` alternating rounds
    of about ``seconds / rounds`` each; the best round of each is kept.  Returns
    ``{"null_us", "kernel_us", "python_us", "pendulum_us", "ratio_null", "ratio",
    "full_us", "rows"}``: the null step, its compiled call's own time, their difference
    (Python) and ``full_us`` (a real step's CPU time on the same actions, best of
    ``rounds`` runs of at most 100 steps) per step of all ``rows``; ``ratio_null`` and
    ``ratio`` the null step and Python per row, in Pendulum steps."""
    full = make()
    full.reset(seed=1)
    m = len(actions)
    full_us = []
    for _ in range(rounds):  # the real step: at most one episode's worth per round
        full.reset(seed=1)
        full_us.append(_cpu_per_call(lambda k: full.step(actions[k % m]), min(m, 100)))
    env = make()
    env.reset(seed=1)
    env.step(actions[0])
    core, t0 = _null_physics(env)
    pend = gym.make("Pendulum-v1")
    pend.reset(seed=0)
    pa = np.random.default_rng(0).uniform(-2, 2, (1000, 1)).astype(np.float32)

    def pend_step(k):
        _, _, te, tr, _ = pend.step(pa[k % 1000])
        if te or tr:
            pend.reset()

    def null_step(k):
        env.step(actions[k % m])

    kernel, args = _captured_kernel(env, actions[0])
    _repeat(kernel, args, 1)

    def in_kernel(k):
        _repeat(kernel, args, n_env)

    # the calls per round, from a warm-up of each (a few ms)
    n = max(100, int(seconds / rounds / (_cpu_per_call(pend_step, 2000) * 1e-6)))
    n_env = max(20, int(seconds / rounds / (_cpu_per_call(null_step, 50) * 1e-6)))
    best_null, best_pend, best_kernel = np.inf, np.inf, np.inf
    for _ in range(rounds):
        best_null = min(best_null, _cpu_per_call(null_step, n_env))
        best_pend = min(best_pend, _cpu_per_call(pend_step, n))
        best_kernel = min(best_kernel, _cpu_per_call(in_kernel, 1) / n_env)
    if not np.array_equal(core.batch.T, t0):
        raise RuntimeError("the null-physics env moved: the figure would include physics")
    python = best_null - best_kernel
    return {"null_us": best_null, "kernel_us": best_kernel, "python_us": python,
            "pendulum_us": best_pend, "ratio_null": best_null / core.n / best_pend,
            "ratio": python / core.n / best_pend, "full_us": min(full_us), "rows": core.n}


def print_python(res: dict) -> None:
    """Print :func:`python_per_step`'s figures (``res``: name -> result)."""
    print("Python per env step outside the kernel vs Pendulum-v1 step (CPU time, same "
          "process, alternating rounds, best of each; target: Python <= 1 Pendulum step;\n"
          f"  drill_env from {os.path.dirname(drill_env.__file__)}):")
    print(f"  {'us per env step (per row for N > 1)':<42} {'Python':>7} {'null':>7} "
          f"{'kernel':>7} {'Pendulum':>8} {'Python':>7} {'null':>6} {'full step':>9}")
    print(f"  {'':<42} {'us':>7} {'us':>7} {'us':>7} {'us':>8} {'Pend.':>7} {'Pend.':>6} "
          f"{'us':>9}")
    for name, r in res.items():
        n = r["rows"]
        print(f"  {name:<42} {r['python_us'] / n:7.2f} {r['null_us'] / n:7.2f} "
              f"{r['kernel_us'] / n:7.2f} {r['pendulum_us']:8.2f} {r['ratio']:7.2f} "
              f"{r['ratio_null']:6.2f} {r['full_us'] / n:9,.0f}")


def python_figures(seconds: float, rand1, held1, opts) -> dict:
    """:func:`python_per_step` for one env (random and held actions) and the native
    vector env of 64 rows (random actions)."""
    rng = np.random.default_rng(2)
    acts64 = rng.uniform(-1, 1, (20, 64, 4)).astype(np.float32)
    return {
        "DrillString-v0, 1 env, random actions": python_per_step(
            lambda: gym.make(ENV_ID), rand1, seconds),
        "DrillString-v0, 1 env, held action": python_per_step(
            lambda: gym.make(ENV_ID, **opts), held1, seconds),
        "DrillStringVectorEnv N=64, random actions": python_per_step(
            lambda: gym.make_vec(ENV_ID, num_envs=64, vectorization_mode="vector_entry_point"),
            acts64, seconds)}


def kernel_cost_us() -> float:
    """Microseconds per integrator step of the physics kernel (rigid stick-slip case)."""
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    b = env.core.batch
    b.advance(0.5)
    k0 = _kernel_steps(env)
    t0 = time.perf_counter()
    b.advance(5.0)
    el = time.perf_counter() - t0
    return el / (_kernel_steps(env) - k0) * 1e6


def print_contact(split: dict, n_steps: int) -> None:
    """Print :func:`steps_by_contact`'s table: per stiffness band and contact, the share
    of the time, integrator steps (accepted + rejected) per control step, share of all
    integrator steps, rejected share, resolution-capped share of the accepted steps and
    the mean accepted step; then the bound on what a free flight would save."""
    tab = split["table"]
    steps = tab[..., 1] + tab[..., 2]
    t_all, s_all = tab[..., 0].sum(), steps.sum()
    print(f"random actions by the commanded stiffness and the bit's contact (1 env, {n_steps} "
          f"steps, replayed step by step):")
    print(f"  {'band':<26} {'contact':<22} {'time':>6} {'steps/ctl':>9} {'share':>6} "
          f"{'rej.':>6} {'capped':>6} {'mean h':>9}")
    rows = [(name, tab[k]) for k, name in enumerate(split["bands"])]
    rows.append(("all bands", tab.sum(axis=0)))
    for name, part in rows:
        for c, contact in enumerate(CONTACT):
            tm, ac, rj, cp = part[c]
            if ac + rj == 0:
                continue
            print(f"  {name:<26} {contact:<22} {100 * tm / t_all:5.1f}% {(ac + rj) / n_steps:9.1f} "
                  f"{100 * (ac + rj) / s_all:5.1f}% {100 * rj / (ac + rj):5.1f}% "
                  f"{100 * cp / max(ac, 1):5.1f}% {1e3 * tm / max(ac, 1):6.3f} ms")
    flight = steps[:, 0].sum() / s_all
    print(f"  in flight: {100 * flight:.1f} % of the integrator steps; with every one of them "
          f"free, {(1 - flight) * s_all / n_steps:.0f} per control step would remain "
          f"(at most {1 / (1 - flight):.2f} x fewer)")
    st_t, st_n = split["stuck"]
    print(f"  the bit stuck (w < {100 * STICK_THRESHOLD:g} % of w_d at the step's start): "
          f"{100 * st_t / t_all:.1f} % of the time, {100 * st_n / s_all:.1f} % of the "
          f"integrator steps; with every one of them free, at most "
          f"{1 / (1 - st_n / s_all):.2f} x fewer (a switched stick phase)")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter,
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0,
                    help="timed seconds per measurement (default 3, in (0, 600])")
    ap.add_argument("--python-only", action="store_true",
                    help="print only the Python-per-step figure (outside the kernel, vs "
                         "Pendulum-v1)")
    ap.add_argument("--methods", action="store_true",
                    help="only compare the integration methods (Simulator(method=)): kernel "
                         "CPU time and attempts per control step on the same control steps, "
                         "random and held actions (default: the throughput table)")
    return ap


def main(argv=None):
    ap = build_parser()
    args = ap.parse_args(argv)
    s = args.seconds
    if not 0.0 < s <= 600.0:  # also refuses nan
        ap.error(f"--seconds must be in (0, 600], got {s}")
    rng = np.random.default_rng(0)
    m = 400
    rand1 = rng.uniform(-1, 1, (m, 4)).astype(np.float32)

    # warm-up: compile the kernels and fill the steady-start cache
    w = gym.make(ENV_ID)
    w.reset(seed=0)
    w.step(rand1[0])
    smooth_opts = HELD_OPTS
    w2 = gym.make(ENV_ID, **smooth_opts)
    w2.reset(seed=0)
    a_smooth = w2.unwrapped.physical_to_action(**HELD_INPUTS)
    held1 = np.tile(a_smooth, (m, 1))
    if args.python_only and args.methods:
        ap.error("--python-only and --methods are two separate measurements: give one")
    if args.python_only:
        print()
        print_python(python_figures(s, rand1, held1, smooth_opts))
        print()
        return []
    if args.methods:
        print("\nintegration methods, kernel only, the same control steps (1 env, 400 steps, "
              "control period 0.05 s, 3 alternating rounds):")
        res = {"random actions": compare_methods(lambda: gym.make(ENV_ID), rand1),
               "held smooth action": compare_methods(
                   lambda: gym.make(ENV_ID, **smooth_opts), held1)}
        for name, r in res.items():
            print_methods(name, r)
        return res

    rows = []
    sps, ks = bench_single(lambda: gym.make(ENV_ID), rand1, s)
    rows.append(("DrillString-v0, 1 env (gym.make), random actions", sps, ks))
    single = sps
    sps_u, ks_u = bench_single(lambda: gym.make(ENV_ID).unwrapped, rand1, s)
    rows.append(("DrillString-v0, 1 env (unwrapped), random actions", sps_u, ks_u))
    vec = {}
    for n in (16, 64):
        acts = rng.uniform(-1, 1, (max(4, 4000 // n), n, 4)).astype(np.float32)
        envs = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point")
        vec[n], kv = bench_vector(envs, acts, s)
        rows.append((f"DrillStringVectorEnv N={n}, random actions", vec[n], kv))
    acts16 = rng.uniform(-1, 1, (250, 16, 4)).astype(np.float32)
    sync = gym.make_vec(ENV_ID, num_envs=16, vectorization_mode="sync")
    sync_sps, _ = bench_vector(sync, acts16, s, kernel=False)
    rows.append(("SyncVectorEnv N=16 (scalar envs), random actions", sync_sps, float("nan")))
    # the same with the action held at a smooth operating point (physics ~50 steps/step)
    sps_h, ks_h = bench_single(lambda: gym.make(ENV_ID, **smooth_opts), held1, s)
    rows.append(("DrillString-v0, 1 env, held smooth action", sps_h, ks_h))
    envs = gym.make_vec(ENV_ID, num_envs=64, vectorization_mode="vector_entry_point",
                        **smooth_opts)
    vh, kvh = bench_vector(envs, np.tile(a_smooth, (60, 64, 1)), s)
    rows.append(("DrillStringVectorEnv N=64, held smooth action", vh, kvh))
    causes = {"random actions": step_causes(lambda: gym.make(ENV_ID), rand1),
              "held smooth action": step_causes(lambda: gym.make(ENV_ID, **smooth_opts),
                                                held1)}
    by_c = steps_by_contact(lambda: gym.make(ENV_ID),
                            np.random.default_rng(1).uniform(-1, 1, (800, 4)).astype(np.float32))
    by_k = steps_by_stiffness(by_c, 800)
    pend = bench_pendulum(s)
    rows.append(("Pendulum-v1, 1 env (gym.make), random actions", pend, float("nan")))
    us = kernel_cost_us()
    py = python_figures(s, rand1, held1, smooth_opts)

    print(f"\nEnvironment throughput (control period 0.05 s; {s:g} s per measurement)\n")
    print(f"{'configuration':<52} {'env steps/s':>12} {'integr. steps/step':>19}")
    print("-" * 85)
    for name, v, k in rows:
        kk = f"{k:19.0f}" if np.isfinite(k) else f"{'-':>19}"
        print(f"{name:<52} {v:12,.0f} {kk}")
    print("-" * 85)
    print(f"vector N=64 / single env (random actions): {vec[64] / single:6.1f} x   "
          f"(target >= 10 x)")
    print(f"vector N=16 / SyncVectorEnv N=16:          {vec[16] / sync_sps:6.1f} x")
    print(f"single env vs target 5000 steps/s:         {single / 5000:6.2f} x")
    print(f"smooth held action, single env:            {sps_h:8,.0f} steps/s  "
          f"({1e6 / sps_h:.0f} us/step)")
    print(f"physics kernel: {us:.2f} us per integrator step (stick-slip case); a control step "
          f"takes >= {0.05 / DEFAULT_DT:.0f} integrator steps (h_max = {DEFAULT_DT * 1e3:g} ms)")
    print("integrator steps per control step by cause (1 env, 400 steps):")
    for name, c in causes.items():
        print(f"  {name:<20} smooth {c['smooth']:7.1f}  chatter (resolution bound) "
              f"{c['chatter']:7.1f}  switch (rejected + forced) {c['switch']:7.1f}  "
              f"of which forced {c['forced']:.2f}")
    print("random actions by the commanded absorber stiffness (1 env, 800 steps): share of "
          "control steps, integrator steps per control step, share of integrator steps:")
    for name, share, per, cshare in by_k:
        print(f"  {name:<26} {100 * share:5.1f} %  {per:7.1f}  {100 * cshare:5.1f} %")
    print_contact(by_c, 800)
    print_python(py)
    print()
    return rows


def entry() -> int:
    """The command line (``drill-env-bench-env``, ``python scripts/bench_env.py``): its exit status."""
    rc = _cli.run(main)  # main returns the rows; user errors exit 2 in one line
    return rc if isinstance(rc, int) else 0


if __name__ == "__main__":
    sys.exit(entry())
