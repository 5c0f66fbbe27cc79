"""Work-precision of the simulator against compiled stiff peers on short windows.

The convergence tool's comparison with scipy's Radau/BDF (``scripts/convergence.py``,
``drill_env.sim.reference``) measures Python overhead: scipy calls the right-hand side
from Python.  Here the peers are what a user would pick instead:

* **LSODA** (ODEPACK's Adams/BDF switcher, C++) through ``numbalsoda``, driven from
  numba, calling the project's own numba right-hand side
  (:func:`drill_env.sim.dynamics.rhs_core`: the bit-rock law, the drives, the surface
  read from the same cell profile) through a C callback (``numba.cfunc``), so that no
  Python runs during an interval.  numbalsoda's LSODA takes no Jacobian: it forms its
  own by finite differences.
* **Kvaerno5** (diffrax's 5th-order ESDIRK, L-stable, on JAX, jit-compiled for the CPU
  in float64) on the same equations written in ``jax.numpy`` (:func:`jax_rhs`: JAX
  traces Python, not numba; checked against ``rhs_core`` by the tests), its Newton
  Jacobian by forward differentiation.  One compiled call per interval.

**The same model.**  The regenerative delay lives in the bottom-hole profile
(:mod:`drill_env.sim.bottomhole`), written after each of our integrator's steps from
the bit's path between the step's ends and read by the blade one blade spacing later.
Neither peer stops for a write after each of its steps, so a peer integrates
``--interval`` seconds at a time with the profile frozen, then writes the bit's path
sampled every ``--sub-dt`` seconds (its own interpolant) with the project's
:func:`~drill_env.sim.bottomhole.sweep`.  The surface the blade reads in an interval
was left a blade spacing earlier, so while the bit turns less than a blade spacing per
interval (checked in every interval: the run stops with an error otherwise) freezing
it changes nothing; the one difference is a bit turning backwards, which re-reads its
own groove of the same interval from the interval's end on (ours: from the next step
on).  The written path differs from ours by its sampling (``--sub-dt`` against our
step) and converges with it.  The error weights are ours: the peers take one scalar
``rtol`` and ``atol``, so they integrate the state scaled by
:data:`drill_env.sim.dynamics.ERR_SCALE` with the positions measured from the
interval's start (``rtol = atol = tol``: ``tol (ERR_SCALE + |y|)`` per component, as
our controller's ``tol (ERR_SCALE + ERR_REL |y|)`` where the positions' ``|y|`` is
their travel in the interval).

**The windows** (:data:`WINDOWS`): the convergence tool's hard points -- the paper
point in stick-slip, the soft absorber's chatter, the start-up bit bounce, low speed,
the stuck rigid bit -- for ``--window`` seconds from the steady start at 60 s
(:func:`drill_env.sim.simulator.steady_start`) or 2 s after the hanging start (the
bounce).  **The
error** is the convergence tool's (its Radau/BDF comparison): the smoothness indices
SI_BHA and SI_bit of the window from samples every millisecond, relative to the
reference's, the larger of the two; the reference is our integrator at
``dt 1e-4 s, tol 1e-11`` (:data:`REFERENCE`).  **CPU** is process CPU time of the
integration alone (numba and XLA compiled beforehand), the best of ``--repeat`` runs.

**The figure** (issue 32): at the error of our default ``(dt 2e-3, tol 1e-5)``, the
CPU the best peer needs for that error (log-log interpolation on the peers' joint
work-precision front, every tolerance and path sampling) over ours; the claim is a
ratio of at least 2 on every window.

    pip install -e ".[peer]"        # numbalsoda (needs a Fortran compiler), jax, diffrax
    python scripts/bench_peer.py              # 5 windows x 2 s, ~5 min on one core
    python scripts/bench_peer.py --json results/bench_peer.json \\
        --update-readme docs/numerics.md         # the block of the Numerics page
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numba as nb

from agents.cli import common as _cli
from agents.cli import docblocks
from drill_env.sim import dynamics as dyn
from drill_env.sim.bitrock import NF
from drill_env.sim.bottomhole import sweep

#: the windows: name -> (validation point of ``scripts/convergence.py``, start [s], what);
#: a window starts at the steady start (:data:`STEADY_S`) or that long after the hanging one
STEADY_S = 60.0
WINDOWS = {
    "paper point": ("100/100", STEADY_S, "stick-slip, 120 rpm, 7 mm/s"),
    "soft absorber": ("0.4/50", STEADY_S, "axial chatter on a soft absorber"),
    "bit bounce": ("100/100", 2.0, "the start-up bounce, off bottom 30 % of the time"),
    "low speed": ("60/4 K0.4", STEADY_S, "60 rpm, 4 mm/s"),
    "stuck bit": ("90/5 rigid", STEADY_S, "rigid absorber, stuck half the time"),
}
#: our integrator's rungs (dt [s], tol), the default second
LADDER = ((2e-3, 1e-4), (2e-3, 1e-5), (1e-3, 1e-6), (5e-4, 1e-7), (2.5e-4, 1e-8),
          (1e-4, 1e-9))
DEFAULT_RUNG = 1
#: the reference: our integrator this tight
REFERENCE = (1e-4, 1e-11)
#: LSODA's rtol = atol
PEER_TOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
#: Kvaerno5's rtol = atol (tighter ones take seconds per window)
JAX_TOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
SAMPLE_DT = 1e-3  #: the metric's sampling [s] (the convergence tool's Radau/BDF comparison)
INTERVAL_S = 0.04  #: a peer's interval with the profile frozen [s]
#: a peer's samplings of the bit's path for the profile [s] (each with every tolerance)
SUB_DTS = (1e-4, 2.5e-5)
CLAIM = 2.0  #: the issue's figure: ours at least this much less CPU at equal error
BLOCK = "bench-peer"
MISSING = ("numbalsoda is not installed: the compiled peers are an optional extra "
           "(pip install -e \".[peer]\"; it builds with a Fortran compiler, e.g. gfortran)")


class PeerMissing(RuntimeError):
    """The optional ``peer`` extra is not installed."""


# -- the peer: LSODA on the project's right-hand side ------------------------------------
_KERNEL = {}


def _offsets(n_p: int) -> tuple:
    """Where the parts of the peer's data vector start: after a header ``(n_p, n_cells,
    period)`` the rig parameters (``n_p``), the drive, the interval's origin and the
    scales of the state, the callback's scratch (state, derivative, bit forces, inputs,
    a 1x1 Jacobian), then the profile (``n_cells``, to the end)."""
    o_p = 3
    o_dr = o_p + n_p
    o_y0 = o_dr + dyn.NU
    o_sc = o_y0 + dyn.NX
    o_y = o_sc + dyn.NX
    o_f = o_y + dyn.NX
    o_frc = o_f + dyn.NX
    o_u = o_frc + NF
    o_j = o_u + dyn.NUH
    o_pr = o_j + 1
    return o_p, o_dr, o_y0, o_sc, o_y, o_f, o_frc, o_u, o_j, o_pr


@nb.njit(cache=True)
def sweep_path(prof, meta, path, period):
    """Write the bit's path (rows of states, in time order) into the profile with
    :func:`~drill_env.sim.bottomhole.sweep`; 0, or the index into :data:`STATUS` of
    what went wrong (a sweep of half a blade spacing; a turn of a blade spacing)."""
    dphi = period / prof.shape[0]
    th_lo = th_hi = path[0, dyn.TH]
    for k in range(1, path.shape[0]):
        if not sweep(prof, meta, path[k - 1, dyn.TH], path[k - 1, dyn.X_BIT],
                     path[k, dyn.TH], path[k, dyn.X_BIT], period):
            return 3
        th_lo = min(th_lo, path[k, dyn.TH])
        th_hi = max(th_hi, path[k, dyn.TH])
    return 2 if th_hi - th_lo > period - 2.0 * dphi else 0


def lsoda_kernel():
    """``(address of the C right-hand side, the numba driver)``, compiled once; raises
    :class:`PeerMissing` without numbalsoda."""
    if _KERNEL:
        return _KERNEL["rhs"], _KERNEL["run"]
    try:
        from numbalsoda import lsoda
    except ImportError as exc:
        raise PeerMissing(MISSING) from exc
    import numba as nb
    import numpy as np
    from numba import types

    from drill_env.sim.bottomhole import read_surface

    NX, NU, NUH, TH, X_BIT, W, V_A, V_BIT = (dyn.NX, dyn.NU, dyn.NUH, dyn.TH, dyn.X_BIT,
                                             dyn.W, dyn.V_A, dyn.V_BIT)
    IS_POS = dyn.IS_POS
    sig = types.void(types.double, types.CPointer(types.double),
                     types.CPointer(types.double), types.CPointer(types.double))

    offsets = nb.njit(inline="always")(_offsets)

    @nb.cfunc(sig)
    def rhs(t, z, dz, data):
        hdr = nb.carray(data, 3)
        n_p = int(hdr[0])
        nc = int(hdr[1])
        o_p, o_dr, o_y0, o_sc, o_y, o_f, o_frc, o_u, o_j, o_pr = offsets(n_p)
        d = nb.carray(data, o_pr + nc)
        zz = nb.carray(z, NX)
        out = nb.carray(dz, NX)
        drive = d[o_dr:o_y0]
        y0 = d[o_y0:o_sc]
        sc = d[o_sc:o_y]
        y = d[o_y:o_f]
        f = d[o_f:o_frc]
        u = d[o_u:o_j]
        for i in range(NX):
            y[i] = y0[i] + sc[i] * zz[i]
        for k in range(NUH):
            u[k] = drive[k]
        u[1] = dyn.drawworks_voltage(drive, t)
        S, Sp = read_surface(d[o_pr:o_pr + nc], y[TH], hdr[2])
        dyn.rhs_core(y, u, S, Sp, d[o_p:o_dr], f, d[o_j:o_pr].reshape((1, 1)),
                     d[o_frc:o_u], False)
        for i in range(NX):
            out[i] = f[i] / sc[i]

    @nb.njit
    def run(fp, data, y, meta, t0, t_end, interval, sub_dt, tol, every, out):
        """Integrate ``data``'s model from ``y`` at ``t0`` to ``t_end`` in place;
        ``out`` gets ``(w, v_a, v_bit)`` every ``every`` sub-samples from ``t0`` on.
        Returns ``(status, t, intervals)``: 0 ok, 1 LSODA failed, 2 the bit turned a
        blade spacing or more in one interval, 3 a sweep of half a blade spacing."""
        n_p = int(data[0])
        nc = int(data[1])
        period = data[2]
        o_p, o_dr, o_y0, o_sc, o_y, o_f, o_frc, o_u, o_j, o_pr = offsets(n_p)
        y0 = data[o_y0:o_sc]
        sc = data[o_sc:o_y]
        prof = data[o_pr:o_pr + nc]
        z = np.empty(NX)
        n_out = out.shape[0]
        out[0, 0] = y[W]
        out[0, 1] = y[V_A]
        out[0, 2] = y[V_BIT]
        k_out = 1
        n_tot = 0
        t = t0
        n_int = 0
        while t_end - t > 1e-12:
            n_sub = max(1, int(round(min(interval, t_end - t) / sub_dt)))
            te = np.empty(n_sub + 1)
            for k in range(n_sub + 1):
                te[k] = t + k * sub_dt
            if te[n_sub] > t_end or t_end - te[n_sub] < 1e-12:
                te[n_sub] = t_end
            for i in range(NX):
                y0[i] = y[i] if IS_POS[i] else 0.0
                z[i] = (y[i] - y0[i]) / sc[i]
            usol, ok = lsoda(fp, z, te, data, tol, tol, 100000000)
            if not ok:
                return 1, t, n_int
            path = np.empty((n_sub + 1, NX))
            for k in range(n_sub + 1):
                for i in range(NX):
                    path[k, i] = y0[i] + sc[i] * usol[k, i]
            status = sweep_path(prof, meta, path, period)
            if status != 0:
                return status, t, n_int
            for k in range(1, n_sub + 1):
                n_tot += 1
                if n_tot % every == 0 and k_out < n_out:
                    out[k_out, 0] = path[k, W]
                    out[k_out, 1] = path[k, V_A]
                    out[k_out, 2] = path[k, V_BIT]
                    k_out += 1
            for i in range(NX):
                y[i] = path[n_sub, i]
            t = te[n_sub]
            n_int += 1
        return 0, t, n_int

    _KERNEL.update(rhs=rhs.address, run=run)
    return _KERNEL["rhs"], _KERNEL["run"]


def peer_data(scenario, state):
    """The peer's data vector for ``scenario`` from ``state`` (see :func:`_offsets`)
    and a copy of the state's pending profile slot."""
    import numpy as np

    p = scenario.params.to_array()
    nc = state.profile.shape[0]
    o_p, o_dr, o_y0, o_sc, o_y, _, _, _, _, o_pr = _offsets(p.shape[0])
    data = np.zeros(o_pr + nc)
    data[:3] = (p.shape[0], nc, scenario.params.blade_angle)
    data[o_p:o_dr] = p
    data[o_dr:o_y0] = state.drive
    data[o_sc:o_y] = dyn.ERR_SCALE
    data[o_pr:] = state.profile
    return data, state.meta.copy()


STATUS = ("ok", "LSODA failed (too many steps or an error test it could not pass)",
          "the bit turned a blade spacing in one interval: give a shorter --interval",
          "the bit swept half a blade spacing between two samples: give a shorter --sub-dt")


def run_lsoda(scenario, state, window: float, tol: float, interval: float = INTERVAL_S,
             sub_dt: float = SUB_DTS[-1]):
    """LSODA (``rtol = atol = tol``) over ``window`` [s] from ``state``: the samples
    ``(w, v_a, v_bit)`` every :data:`SAMPLE_DT` from the start, the final state, the
    CPU seconds of the integration and the number of intervals."""
    import numpy as np

    fp, run = lsoda_kernel()
    data, meta = peer_data(scenario, state)
    y = state.y.copy()
    every = int(round(SAMPLE_DT / sub_dt))
    out = np.full((int(round(window / SAMPLE_DT)) + 1, 3), np.nan)
    c0 = time.process_time()
    status, t, n_int = run(fp, data, y, meta, state.t, state.t + window, interval, sub_dt,
                           tol, every, out)
    cpu = time.process_time() - c0
    if status != 0:
        raise RuntimeError(f"LSODA tol {tol:g}: {STATUS[status]} (at t = {t:.4f} s)")
    return out, y, cpu, n_int


# -- the second peer: diffrax's Kvaerno5 (JAX, jit-compiled on CPU) ----------------------
_JAX = {}
JAX_MISSING = ("jax and diffrax are not installed: the compiled peers are an optional "
               "extra (pip install -e \".[peer]\")")


def jax_rhs(jnp):
    """The right-hand side of :func:`drill_env.sim.dynamics.rhs_core` (``f`` only) and the
    surface read of :func:`drill_env.sim.bottomhole.read_surface` written in ``jnp``:
    JAX traces Python, not numba, so the peer needs the equations once more (a port,
    checked against ``rhs_core`` by ``tests/cli/test_bench_peer.py``); Kvaerno5 takes the
    Jacobian by forward differentiation of it."""
    from drill_env.sim import params as P

    def current_limit(V, I, emf, R, L, I_max, tau):
        base = emf + R * I
        hi = base + L * (I_max - I) / tau
        lo = base + L * (-I_max - I) / tau
        return jnp.where(V > hi, hi, jnp.where(V < lo, lo, V))

    def bit_forces(d, v_bit, w, p):
        R_b = p[P.P_RB]
        kf = 0.5 * p[P.P_GAMMA] * p[P.P_MU] * R_b
        fw = jnp.tanh(p[P.P_KW] * w + p[P.P_BW])
        w_contact = R_b * p[P.P_SIGMA] * p[P.P_WL]
        d_star = w_contact / p[P.P_KC]
        fv = 1.0 / (1.0 + jnp.exp(-(p[P.P_KV] * v_bit + p[P.P_BV])))
        wob_f = jnp.where(d < d_star, p[P.P_KC] * d, w_contact * fv)
        hw = 1.0 - p[P.P_GATE] * 0.5 * (1.0 - fw)
        c_t = 0.5 * p[P.P_EPS] * R_b * R_b
        wob = p[P.P_ZETA] * p[P.P_EPS] * R_b * d + wob_f
        tob = hw * c_t * d + kf * wob_f * fw
        on = d > 0.0
        return jnp.where(on, wob, 0.0), jnp.where(on, tob, 0.0)

    def surface(prof, th, period):
        nc = prof.shape[0]
        dphi = period / nc
        u = th / dphi - 0.5
        jf = jnp.floor(u)
        j0 = jnp.mod(jf.astype(jnp.int64), nc)
        j1 = jnp.mod(j0 + 1, nc)
        s0, s1 = prof[j0], prof[j1]
        return s0 + (u - jf) * (s1 - s0)

    def voltage(drive, t):
        s = t - drive[dyn.U_RAMP_T0]
        ramp = drive[dyn.U_VHOLD] + (drive[dyn.U_VC] - drive[dyn.U_VHOLD]) * jnp.tanh(
            drive[dyn.U_RAMP_B] * jnp.maximum(s, 0.0))
        return jnp.where(drive[dyn.U_RAMP_ON] > 0.0, ramp, drive[dyn.U_VC])

    def rhs(t, y, drive, prof, p, period):
        V_CD, V_c, K_mr, C_mr, z0 = (drive[dyn.U_VCD], voltage(drive, t), drive[dyn.U_KMR],
                                     drive[dyn.U_CMR], drive[dyn.U_Z0])
        (I, th_dw, w_dw, x_top, v_top, x_a, v_a, x_bit, v_bit, th, w, th_rt, w_rt,
         I_m) = (y[i] for i in range(dyn.NX))
        g = p[P.P_G]
        RN = p[P.P_RDW] / p[P.P_NL]
        L = jnp.maximum(p[P.P_LO] + th_dw * RN, 0.05 * p[P.P_LO])
        stretch = x_top - th_dw * RN
        F_hook = jnp.where(stretch > 0.0, p[P.P_ESA] / L * stretch, 0.0)
        tb = jnp.tanh(w_dw / p[P.P_WBR])
        Kn = p[P.P_KM] * p[P.P_NDW]
        V_app = current_limit(V_c, I, Kn * w_dw, p[P.P_RM], p[P.P_LC], p[P.P_IMDW],
                              p[P.P_TIDW])
        m_top, m_a, m_bit = p[P.P_MTOP], p[P.P_MA], p[P.P_MBIT]
        F_ds = p[P.P_CDS] * (v_top - v_a) + p[P.P_KDS] * (x_top - x_a)
        F_mr = C_mr * (v_a - v_bit) + K_mr * (x_a - x_bit - z0)
        d = p[P.P_N] * (x_bit - surface(prof, th, period))
        wob, tob = bit_forces(d, v_bit, w, p)
        rigid = p[P.P_RIGID] != 0.0
        a_lump = g + (F_ds - wob) / (m_a + m_bit)
        K, J, J_rt = p[P.P_K], p[P.P_J], p[P.P_JRT]
        Kmo = p[P.P_KMO] * p[P.P_NO]
        twist = th_rt - th
        V_rt = current_limit(V_CD, I_m, Kmo * w_rt, p[P.P_RMO], p[P.P_LI], p[P.P_IMRT],
                             p[P.P_TIRT])
        return jnp.stack([
            (V_app - p[P.P_RM] * I - Kn * w_dw) / p[P.P_LC],
            w_dw,
            (F_hook * RN + Kn * I - p[P.P_TFR] * tb) / p[P.P_JDW],
            v_top,
            g - (F_hook + F_ds) / m_top,
            v_a,
            jnp.where(rigid, a_lump, g + (F_ds - F_mr) / m_a),
            v_bit,
            jnp.where(rigid, a_lump, g + (F_mr - wob) / m_bit),
            w,
            (-p[P.P_CV] * w + K * twist - tob) / J,
            w_rt,
            (Kmo * I_m - K * twist - p[P.P_CRT] * w_rt) / J_rt,
            (V_rt - p[P.P_RMO] * I_m - Kmo * w_rt) / p[P.P_LI]])

    return rhs


def jax_kernel():
    """The jit-compiled interval solve of the diffrax peer; raises :class:`PeerMissing`
    without jax and diffrax."""
    if _JAX:
        return _JAX["solve"]
    try:
        import jax
        jax.config.update("jax_enable_x64", True)
        jax.config.update("jax_platforms", "cpu")
        import diffrax
        import jax.numpy as jnp
    except ImportError as exc:
        raise PeerMissing(JAX_MISSING) from exc
    rhs = jax_rhs(jnp)

    def vf(t, z, args):
        y0, sc, drive, prof, p, period = args
        return rhs(t, y0 + sc * z, drive, prof, p, period) / sc

    @jax.jit
    def solve(z0, ts, args, tol):
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(vf), diffrax.Kvaerno5(), ts[0], ts[-1], None, z0, args=args,
            saveat=diffrax.SaveAt(ts=ts),
            stepsize_controller=diffrax.PIDController(rtol=tol, atol=tol),
            max_steps=1_000_000, throw=False)
        return sol.ys, sol.result == diffrax.RESULTS.successful, sol.stats["num_steps"]

    _JAX["solve"] = solve
    return solve


def run_jax(scenario, state, window: float, tol: float, interval: float = INTERVAL_S,
            sub_dt: float = SUB_DTS[-1]):
    """Kvaerno5 (``rtol = atol = tol``) over ``window`` [s] from ``state``, the profile
    handled as for :func:`run_lsoda`: samples, final state, CPU seconds, intervals."""
    import numpy as np

    solve = jax_kernel()
    p = scenario.params.to_array()
    period = scenario.params.blade_angle
    prof, meta = state.profile.copy(), state.meta.copy()
    y = state.y.copy()
    every = int(round(SAMPLE_DT / sub_dt))
    n_per = int(round(interval / sub_dt))
    n_int = int(math.ceil(window / interval - 1e-9))
    out = [y[[dyn.W, dyn.V_A, dyn.V_BIT]][None]]
    y0 = np.zeros(dyn.NX)
    n_tot = 0
    c0 = time.process_time()
    for k in range(n_int):
        # every interval whole (one compiled shape): the last one's samples past the
        # window's end are dropped
        t0 = state.t + k * interval
        n = min(n_per, int(round((state.t + window - t0) / sub_dt)))
        ts = t0 + sub_dt * np.arange(n_per + 1)
        y0[:] = np.where(dyn.IS_POS, y, 0.0)
        z0 = (y - y0) / dyn.ERR_SCALE
        ys, ok, _ = solve(z0, ts, (y0, dyn.ERR_SCALE, state.drive, prof, p, period), tol)
        if not bool(ok):
            raise RuntimeError(f"Kvaerno5 tol {tol:g}: failed at t = {t0:.4f} s")
        path = y0 + dyn.ERR_SCALE * np.asarray(ys)[:n + 1]
        status = sweep_path(prof, meta, path, period)
        if status:
            raise RuntimeError(f"Kvaerno5 tol {tol:g}: {STATUS[status]} (at t = {t0:.4f} s)")
        keep = [i for i in range(1, n + 1) if (n_tot + i) % every == 0]
        out.append(path[keep][:, [dyn.W, dyn.V_A, dyn.V_BIT]])
        n_tot += n
        y = path[-1].copy()
    cpu = time.process_time() - c0
    return np.vstack(out), y, cpu, n_int


def run_ours(scenario, state, window: float, dt: float, tol: float):
    """Our integrator over ``window`` [s] from ``state``: samples, final state, CPU
    seconds and the accepted and rejected steps."""
    import numpy as np

    from drill_env.sim.simulator import Simulator

    sim = Simulator(scenario, dt=dt, tol=tol, n_cells=state.profile.shape[0])
    sim.reset(state)
    c0 = time.process_time()
    rec = sim.run(state.t + window, sample_dt=SAMPLE_DT)
    cpu = time.process_time() - c0
    out = np.empty((rec.t.shape[0] + 1, 3))
    out[0] = state.y[[dyn.W, dyn.V_A, dyn.V_BIT]]
    out[1:, 0], out[1:, 1], out[1:, 2] = rec.w, rec.v_a, rec.v_bit
    return out, sim.state.y, cpu, sim.steps


def metrics(samples, scenario) -> dict:
    """SI_BHA and SI_bit of the sampled window (as the convergence tool's comparison)."""
    import numpy as np

    from drill_env.sim.metrics import smoothness_index

    t = np.arange(samples.shape[0]) * SAMPLE_DT
    return {"si_bha": smoothness_index(t, samples[:, 0], samples[:, 1], scenario.wd,
                                       scenario.vd),
            "si_bit": smoothness_index(t, samples[:, 0], samples[:, 2], scenario.wd,
                                       scenario.vd)}


def error(m: dict, ref: dict) -> float:
    """The larger relative SI error to the reference."""
    return max(abs(m[k] - ref[k]) / abs(ref[k]) for k in ("si_bha", "si_bit"))


def timed(fn, repeat: int, budget: float = 1.0):
    """``fn()``'s result with the least CPU of up to ``repeat`` runs (fewer once they
    have taken ``budget`` CPU seconds)."""
    best, spent = None, 0.0
    for _ in range(repeat):
        r = fn()
        spent += r[2]
        if best is None or r[2] < best[2]:
            best = r
        if spent > budget:
            break
    return best


def start_state(name: str):
    """The scenario and start state of window ``name``."""
    from agents.cli.convergence import POINTS
    from drill_env.sim.simulator import Scenario, Simulator, steady_start

    point, start, _ = WINDOWS[name]
    wd, vd, k, c = POINTS[point]
    sc = Scenario.paper(wd_rpm=wd, vd_mm_s=vd, kmr_pct=k, cmr_pct=c)
    if start == STEADY_S:
        return sc, steady_start(sc, settle=STEADY_S)
    sim = Simulator(sc)
    sim.reset_hanging()
    sim.run(start, sample_dt=None)
    return sc, sim.state


def front(rows: list[dict], key: str = "error") -> list[tuple[float, float]]:
    """The work-precision front of ``rows``: (error ``key``, CPU) with no other row both
    more accurate and cheaper, most accurate first."""
    pts = sorted((r[key], r["cpu_s"]) for r in rows if key in r and math.isfinite(r[key]))
    out = []
    for e, c in pts:
        if not out or c < out[-1][1]:
            out.append((max(e, 1e-16), c))
    return out


def cpu_at(front_pts: list[tuple[float, float]], err: float) -> tuple[float, str]:
    """The CPU the front needs for ``err``, interpolated log-log, and how it was found:
    ``"="`` inside the front's range, ``"<="`` above its loosest error (its cheapest run
    is already more accurate), ``">"`` below its most accurate (it never got there)."""
    if not front_pts:
        return math.nan, "?"
    err = max(err, 1e-16)
    if err >= front_pts[-1][0]:
        return front_pts[-1][1], "<=" if err > front_pts[-1][0] else "="
    if err < front_pts[0][0]:
        return front_pts[0][1], ">"
    for (e0, c0), (e1, c1) in zip(front_pts, front_pts[1:]):
        if e0 <= err <= e1:
            s = (math.log(err) - math.log(e0)) / (math.log(e1) - math.log(e0))
            return math.exp(math.log(c0) + s * (math.log(c1) - math.log(c0))), "="
    return math.nan, "?"


def _peers() -> dict:
    """name -> (label in the tables, runner, compiler, tolerances)."""
    return {"lsoda": ("LSODA", run_lsoda, lsoda_kernel, PEER_TOLS),
            "kvaerno5": ("Kvaerno5", run_jax, jax_kernel, JAX_TOLS)}


def at_equal_error(rows: list[dict], d: dict, key: str = "error") -> dict:
    """The CPU the peers' ``rows`` need for ``d``'s error ``key`` (their joint front),
    its bound (:func:`cpu_at`) and the ratio to ``d``'s CPU."""
    c, how = cpu_at(front(rows, key), d[key])
    return {"cpu_s": c, "bound": how, "ratio": c / d["cpu_s"] if d["cpu_s"] > 0 else math.nan}


def bench_window(name: str, window: float, ladder, peers, repeat: int, interval: float,
                 sub_dts, quick: bool = False) -> dict:
    """One window: the reference, our rungs and each peer's, each with its error and CPU,
    and what the peers need at our default's error (each, and the best of them)."""
    import numpy as np

    sc, st = start_state(name)
    ref_s, ref_y, ref_cpu, ref_steps = run_ours(sc, st, window, *REFERENCE)
    ref = metrics(ref_s, sc)
    rows = []

    def row(method, setting, res, extra):
        samples, y, cpu, work = res
        m = metrics(samples, sc)
        dev = float(np.max(np.abs(samples[:, 0] - ref_s[:, 0]))) / sc.wd
        rows.append({"method": method, "setting": setting, "cpu_s": cpu,
                     "error": error(m, ref), **m, "w_dev": dev, **extra(work)})

    for dt, tol in ladder:
        row("ours", f"dt {dt:g}, tol {tol:g}",
            timed(lambda: run_ours(sc, st, window, dt, tol), repeat),
            lambda w: {"dt": dt, "tol": tol, "accepted": w[0], "rejected": w[1]})
    for peer in peers:
        label, runner, _, tols = _peers()[peer]
        for sub_dt in sub_dts:
            for tol in (tols[2:5] if quick else tols):
                setting = f"tol {tol:g}, path {sub_dt:g} s"
                try:
                    res = timed(lambda: runner(sc, st, window, tol, interval, sub_dt), repeat)
                except RuntimeError as exc:
                    rows.append({"method": label, "setting": setting, "tol": tol,
                                 "sub_dt": sub_dt, "failed": str(exc)})
                    continue
                row(label, setting, res, lambda w: {"tol": tol, "sub_dt": sub_dt,
                                                    "intervals": w})
    ours = [r for r in rows if r["method"] == "ours"]
    d = ours[min(DEFAULT_RUNG, len(ours) - 1)]
    ran = [r for r in rows if r["method"] != "ours" and "failed" not in r]
    each = {_peers()[k][0]: at_equal_error([r for r in ran if r["method"] == _peers()[k][0]],
                                           d) for k in peers}
    best = at_equal_error(ran, d)
    best_w = at_equal_error(ran, d, "w_dev")
    point, start, what = WINDOWS[name]
    return {"window": name, "point": point, "start_s": start, "what": what,
            "duration_s": window,
            "reference": {"dt": REFERENCE[0], "tol": REFERENCE[1], **ref, "cpu_s": ref_cpu,
                          "accepted": ref_steps[0]},
            "rows": rows, "default": d["setting"], "default_error": d["error"],
            "default_cpu_s": d["cpu_s"], "default_w_dev": d["w_dev"],
            # the best peer (the joint front of all) at our default's error, then the
            # same at its largest bit-speed deviation from the reference, then each peer
            "peer_cpu_at_default_error": best["cpu_s"], "peer_bound": best["bound"],
            "ratio": best["ratio"], "peer_cpu_at_default_w_dev": best_w["cpu_s"],
            "peer_bound_w": best_w["bound"], "ratio_w": best_w["ratio"], "each_peer": each}


def _ratio_text(w: dict, suffix: str = "") -> str:
    how = {"=": "", "<=": "at most ", ">": "more than ", "?": ""}[w["peer_bound" + suffix]]
    return f"{how}{w['ratio' + suffix]:.1f}x"


def table(w: dict) -> str:
    """The printed table of one window."""
    ref = w["reference"]
    lines = [f"{w['window']} ({w['point']}, {w['what']}; {w['duration_s']:g} s from "
             f"{w['start_s']:g} s): reference ours dt {ref['dt']:g}, tol {ref['tol']:g}: "
             f"SI_BHA {ref['si_bha']:.6g}, SI_bit {ref['si_bit']:.6g}, {ref['cpu_s']:.3f} CPU s",
             f"  {'method':<8} {'setting':<26} {'error':>9} {'|dw|/w_d':>9} {'CPU s':>9}"]
    for r in w["rows"]:
        if "failed" in r:
            lines.append(f"  {r['method']:<8} {r['setting']:<26} {r['failed']}")
            continue
        lines.append(f"  {r['method']:<8} {r['setting']:<26} {r['error']:9.2e} "
                     f"{r['w_dev']:9.2e} {r['cpu_s']:9.4f}")
    each = ", ".join(f"{k} {e['cpu_s']:.4f} s" for k, e in w["each_peer"].items())
    lines.append(f"  at the default's error {w['default_error']:.2e}: the best peer "
                 f"{w['peer_cpu_at_default_error']:.4f} CPU s ({each}), ours "
                 f"{w['default_cpu_s']:.4f}: ours {_ratio_text(w)} less CPU (at its "
                 f"|dw|/w_d {w['default_w_dev']:.1e}: {_ratio_text(w, '_w')})")
    return "\n".join(lines)


def verdict(windows: list[dict], peers) -> tuple[bool, str]:
    """Whether the issue's figure holds on every window, and one line saying so."""
    ok = all(w["ratio"] >= CLAIM and w["peer_bound"] in ("=", ">") for w in windows)
    worst = min(windows, key=lambda w: w["ratio"])
    names = " and ".join(_peers()[k][0] for k in peers)
    return ok, (f"ours at least {CLAIM:g}x less CPU than the best of {names} at equal error "
                f"on every window: {'holds' if ok else 'does not hold'} (least: "
                f"{_ratio_text(worst)} on {worst['window']})")


def markdown(windows: list[dict], line: str, command: str) -> str:
    """The Numerics page's block: per window, our default and the peers at its error."""
    from agents.bench.provenance import tree_line

    peers = list(windows[0]["each_peer"])
    lines = ["", f"<!-- generated by {command}; do not edit -->",
             f"Measured at {tree_line()}.", "",
             f"{windows[0]['duration_s']:g} s windows; error: the larger relative error of "
             f"SI_BHA and SI_bit (sampled every {SAMPLE_DT * 1e3:g} ms) to our integrator at "
             f"dt {REFERENCE[0]:g} s, tol {REFERENCE[1]:g}; CPU: the integration alone. "
             f"The peers on the same right-hand side and profile (frozen over "
             f"{windows[0]['interval_s']:g} s intervals, the bit's path written from "
             f"samples every {' or '.join(f'{d:g}' for d in windows[0]['sub_dt_s'])} s), "
             f"each at its cheapest setting for the error. {line[0].upper() + line[1:]}.", "",
             "| window | ours (default) error | ours CPU [ms] | "
             + " | ".join(f"{p} CPU at that error [ms]" for p in peers)
             + " | ours less CPU than the best | the same at equal max \\|dw\\|/w_d |",
             "|---|---:|---:|" + "---:|" * len(peers) + "---:|---:|"]
    how = {"=": "", "<=": "≤ ", ">": "> ", "?": ""}
    for w in windows:
        cells = " | ".join(f"{how[e['bound']]}{1e3 * e['cpu_s']:.2f}"
                           for e in w["each_peer"].values())
        lines.append(f"| {w['window']} ({w['point']}) | {w['default_error']:.1e} | "
                     f"{1e3 * w['default_cpu_s']:.2f} | {cells} | {_ratio_text(w)} | "
                     f"{_ratio_text(w, '_w')} |")
    return "\n".join(lines) + "\n"


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter,
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--windows", nargs="+", default=None, metavar="NAME",
                    help=f"a subset of the windows (default: all; {', '.join(WINDOWS)})")
    ap.add_argument("--window", type=float, default=2.0,
                    help="seconds of each window, in [0.01, 60] (default 2)")
    ap.add_argument("--quick", action="store_true",
                    help="our first three rungs and three tolerances of each peer (1e-5 .. 1e-7)")
    ap.add_argument("--repeat", type=int, default=5,
                    help="runs per setting, the least CPU kept (runs stop once they have "
                         "taken 1 CPU s), in [1, 20] (default 5)")
    ap.add_argument("--peers", nargs="+", default=None, choices=sorted(_peers()),
                    help="the compiled peers: lsoda (numbalsoda), kvaerno5 (jax + diffrax) "
                         "(default: each whose packages are installed)")
    ap.add_argument("--interval", type=float, default=INTERVAL_S,
                    help=f"a peer's interval with the profile frozen [s], in [1e-3, 0.1] "
                         f"(default {INTERVAL_S:g})")
    ap.add_argument("--sub-dt", type=float, nargs="+", default=list(SUB_DTS),
                    help=f"a peer's samplings of the bit's path for the profile [s], each "
                         f"run at every tolerance: {SAMPLE_DT:g} s over a whole number "
                         f"(default {' '.join(f'{d:g}' for d in SUB_DTS)})")
    ap.add_argument("--json", type=Path, default=None,
                    help="also write every row as JSON (default: not written)")
    ap.add_argument("--update-readme", type=Path, default=None, metavar="PAGE",
                    help=f"replace the {BLOCK} block of this page (docs/numerics.md; all "
                         f"windows, 2 s; default: no file is changed)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    names = list(a.windows or WINDOWS)
    unknown = [n for n in names if n not in WINDOWS]
    if unknown:
        ap.error(f"--windows: unknown {unknown}; known: {list(WINDOWS)}")
    _cli.check_number(ap, "--window", a.window, 0.01, 60.0, "s")
    _cli.check_count(ap, "--repeat", a.repeat, 1, 20)
    _cli.check_number(ap, "--interval", a.interval, 1e-3, 0.1, "s")
    for sub_dt in a.sub_dt:
        _cli.check_number(ap, "--sub-dt", sub_dt, 1e-6, SAMPLE_DT, "s")
        k = SAMPLE_DT / sub_dt
        if abs(k - round(k)) > 1e-9 * k:
            ap.error(f"--sub-dt {sub_dt:g} s: {SAMPLE_DT:g} s must be a whole number of it")
    if a.update_readme is not None:
        if a.windows or a.quick or a.window != 2.0:
            ap.error("--update-readme needs all windows at 2 s (no --windows/--quick/--window)")
        try:
            docblocks.read_block(a.update_readme.read_text(), BLOCK)
        except (OSError, ValueError) as exc:
            ap.error(f"--update-readme {a.update_readme}: {exc}")
    _cli.check_outputs(ap, ("--json", a.json, "file"),
                       ("--update-readme", a.update_readme, "file"))
    peers, missing = [], {}
    for k in a.peers or sorted(_peers()):
        try:
            _peers()[k][2]()  # import (and for LSODA, compile its callback)
            peers.append(k)
        except PeerMissing as exc:
            if a.peers:
                return _cli.fail(str(exc))
            missing[k] = str(exc)
    if not peers:
        return _cli.fail("; ".join(missing.values()))
    for k, why in missing.items():
        print(f"{k} skipped: {why}")
    ladder = LADDER[:DEFAULT_RUNG + 2] if a.quick else LADDER
    # compile before any clock runs: the peers' drivers (each shape), our kernel
    sc, st = start_state(names[0])
    for k in peers:
        for sub_dt in a.sub_dt:
            _peers()[k][1](sc, st, a.interval, 1e-6, a.interval, sub_dt)
    run_ours(sc, st, 0.01, *LADDER[DEFAULT_RUNG])
    c0 = time.process_time()
    out = []
    for name in names:
        w = bench_window(name, a.window, ladder, peers, a.repeat, a.interval, a.sub_dt,
                         a.quick)
        w.update(interval_s=a.interval, sub_dt_s=a.sub_dt)
        out.append(w)
        print(table(w), flush=True)
    ok, line = verdict(out, peers)
    print(line)
    print(f"{len(out)} windows in {time.process_time() - c0:.0f} CPU s")
    if a.json is not None:
        _cli.write_text("--json", a.json, json.dumps(
            {"windows": out, "claim": CLAIM, "holds": ok, "verdict": line,
             "ladder": ladder, "peers": {k: _peers()[k][3] for k in peers},
             "reference": REFERENCE,
             "sample_dt": SAMPLE_DT}, indent=1, default=float))
    if a.update_readme is not None:
        cmd = "scripts/bench_peer.py --update-readme " + str(a.update_readme)
        docblocks.update_file(a.update_readme, BLOCK, markdown(out, line, cmd))
        print(f"updated the {BLOCK} block of {a.update_readme}")
    return 0


def entry() -> int:
    """The command line (``drill-env-bench-peer``, ``python scripts/bench_peer.py``): its
    exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
