"""Linear MPC baselines: a constrained receding-horizon version of the torsional LQR
(:mod:`agents.controllers.lqr`), the QP solved by OSQP at every control period.

Prediction model
----------------
The torsional design model of :func:`agents.controllers.lqr.design_lqr`: the exact
ZOH discretisation at the control period ``Ts`` (0.05 s) of the delay-free torsional
subsystem of the linearised rig, state ``x = (phi, w_rt, w, xi)`` (pipe twist, table
and bit speed deviations, table-speed integral), input the motor-torque deviation
``dT_m`` realised on ``V_CD`` by :class:`agents.controllers.pid.TorqueDrive`.  Why the
torsional subsystem and not the full 66-state lifted model
(:meth:`drill_env.analysis.linear.LinearModel.lifted`): the lifted model's rightmost
root is the BHA/bit axial bounce (``+3.86 + 24.85i`` 1/s at the default point), which
the surface voltages reach only through gains of 1e6-1e7 V/m (the lqr module
docstring); over a 1 s horizon it grows 47-fold and would decide every prediction,
while no feasible voltage sequence moves it.

The four actuators
------------------
* ``V_CD`` (table voltage): the decision variable, through the torque drive.  Its
  range ``0 .. 1.5 V_CD,nom`` and its rate limit are constraints of the QP: the drive
  law is affine in the torque, ``V = a_T T + b(m)`` (``a_T = (R + L/T_c)/(K_mo n_o)``,
  ``b`` from the measured table speed, current and torques), with ``b`` held at its
  present value over the horizon.
* ``V_c`` (drawworks voltage): no authority on the torsional model (it acts on the
  axial states, dropped with the bounce they carry); held at its nominal value, which
  satisfies its range and rate limit.
* ``K_mr``, ``C_mr`` (absorber): **no first-order authority** at the operating point
  (:func:`drill_env.analysis.linear.linearize`: a change of ``K_mr`` re-anchors the
  semi-active spring, force continuous; ``C_mr`` multiplies ``v_a - v_bit = 0``); they
  enter bilinearly, so a linear MPC cannot use them.  They change the plant instead,
  so they are a **scheduled held value**: tuned once on the training box (below), in
  range, constant over the episode (rate zero).

Rate limits: the env's ``actuator_rate`` per channel where finite, else
:data:`DEFAULT_RATE` (2 normalised units/s on the voltages: the whole range in 1 s,
the drive ramp of the ``field`` preset).  In the QP the first voltage step is bounded
exactly (the voltages of the previous action plus and minus ``rate Ts``), the later
ones by ``rate Ts V_CD,nom / 2`` (the action scale above nominal, the smaller of the
two sides of the piecewise map); the action is then clipped to the exact normalised
rate and range, so every commanded action is inside both.

The QP (condensed, built once per design)
-----------------------------------------
Horizon ``N``, decision ``v = (dT_0 .. dT_{N-1}) / (u_frac TOB_op)`` (scaled to
order one).  Cost ``sum_{k=1}^{N-1} x_k' Q x_k + x_N' P x_N + sum_k dT_k' R dT_k``
with the LQR's Bryson weights (``Q``, ``R`` of :func:`~agents.controllers.lqr.design_lqr` with this
controller's ``dev_frac``, ``u_frac``, ``q_int``) and the terminal weight ``P`` the
discrete Riccati solution, so that without active constraints the first move is that
of the LQR of the same weights (to the QP tolerance): the MPC is the LQR made aware of
the drive's range and ramp.  ``0.5 v' H v + (F x)' v`` with constraints ``l <= [I; D]
v <= u`` (``D`` the first differences).  ``H``, ``F`` and ``P`` are built once per
design in fixed-order arithmetic (:class:`MPCDesign`, :func:`riccati`: numba loops, no
BLAS/LAPACK, from the rounded design matrices of :func:`~agents.controllers.lqr.design_lqr`); per step only
``F x``
(:func:`~drill_env._support.fixedla.matvec`) and the bounds (Python floats) are
computed and passed to OSQP (``update(q, l, u)``, warm-started from the previous
solution), whose linear algebra is QDLDL and its own fixed-order vector loops (no
BLAS).  OSQP's settings are fixed (:data:`OSQP_SETTINGS`: rho adapted every 25
iterations -- an interval of 0 would adapt it on the measured setup time, which is not
reproducible -- and no time limit):
the same inputs give the same iterates, so the same seed gives the same episode on
every CPU.  :attr:`MPCController.solve_times` records the wall time of every solve.

Solve time (OSQP 1.1.3, horizon 40, one 60 s benchmark episode of 1,200 steps at the
critical scenario, seed 0, on a 2-core machine under a load average of ~15): OSQP
stops at its first termination check in 1,199 of 1,200 steps (25 iterations; max
50), median 62 us per solve, mean 0.30-0.42 ms and p95 0.14-0.21 ms over repeated
runs (the mean above the p95: a few solves of 15-20 ms when the process is
descheduled); the whole ``act`` median 0.15 ms.  ``mpc_lqg`` the same within the
noise (mean 0.38 ms, p95 0.18 ms).

Variants: ``MPCController`` (``mpc``, full state as ``lqr``) and
``MPCLQGController`` (``mpc_lqg``, the state from the LQG's Kalman filter on the table
speed and surface torque: the observer of :class:`agents.controllers.lqr.LQGController`,
inherited).

Tuning (once, on the training box)
----------------------------------
Like the semi-active classics (:mod:`agents.controllers.semiactive`): the grid
:data:`TUNING_GRID` of ``mpc`` over its six :data:`~agents.controllers.semiactive.TUNING_SCENARIOS`
(20 s, steady start from the absorber at 100 %/100 %, seed 0), scored by the geometric
mean SI (BHA) (:func:`~agents.controllers.semiactive.score`)::

    NUMBA_NUM_THREADS=1 python -m agents.controllers.mpc --tune

The run (score; the winner is the constructor default):

==============================================  ==========================================  =====
point (K, C: the held absorber [%])             SI (BHA) per tuning scenario                score
==============================================  ==========================================  =====
N 10, u_frac 0.5, K 0.2 / C 100                 12.5  1.17  17.2  1.38  38.9  1.15          4.99
N 10, u_frac 1.0, K 0.2 / C 100                 9.11  1.20  25.4  1.30  43.6  1.06          5.06
N 20, u_frac 0.5, K 0.2 / C 100                 12.5  1.17  14.6  1.38  42.4  1.15          4.93
N 20, u_frac 1.0, K 0.2 / C 100                 9.95  1.20  20.6  1.30  41.7  1.10          4.95
**N 40, u_frac 0.5, K 0.2 / C 100**             13.7  1.17  13.2  1.37  39.6  1.13          4.85
N 40, u_frac 1.0, K 0.2 / C 100                 9.54  1.20  24.5  1.30  42.1  1.07          5.04
N 20, u_frac 1.0, absorber held at the start    52.6  1.35  37.2  1.51  145   0.98          9.09
N 20, u_frac 1.0, K 0.3 / C 100                 13.4  1.30  19.2  1.25  42.2  1.21          5.27
N 20, u_frac 1.0, dev_frac 0.05, K 0.2 / C 100  11.2  1.19  15.6  1.32  46.5  1.08          4.89
==============================================  ==========================================  =====

(``dev_frac`` 0.1 and ``q_int`` 0.1 elsewhere, the LQR's.)  The held absorber decides
most of it, as for the semi-active laws (start setting 100 %/100 %: 9.09; K 0.3 %:
5.27); horizon and weights move the score by 4 % (4.85-5.06), within the noise of one
chaotic episode per scenario, so the winner is a tie-break, not a finding
(``soft_torque_fixed``'s held K 0.2 % / C 100 % scored 4.84 on the same six).  The
winner's horizon is 2 s, about one torsional period; ``u_frac`` 0.5 allows half the
operating bit torque as a torque deviation (the LQR's 1.0 is the others' choice).
"""

from __future__ import annotations

import math
import time

import numba as nb
import numpy as np
from drill_env._support.fixedla import matvec

from .lqr import LQGController, LQRController

__all__ = ["MPCController", "MPCLQGController", "MPCDesign", "build_qp", "DEFAULT_RATE",
           "TUNING_GRID", "OSQP_SETTINGS", "require_osqp", "riccati"]

#: rate limit [normalised units/s] of the voltages when the env sets none
DEFAULT_RATE = 2.0
#: the fixed OSQP settings (deterministic: rho adapted every 25 iterations, no time limit)
OSQP_SETTINGS = dict(verbose=False, eps_abs=1e-6, eps_rel=1e-6, max_iter=4000,
                     polishing=False, adaptive_rho=True, adaptive_rho_interval=25,
                     warm_starting=True, check_termination=25)


def require_osqp():
    """The ``osqp`` module, or a one-line ``ImportError`` naming the extra."""
    try:
        import osqp
    except ImportError:
        raise ImportError("the MPC controllers need OSQP: pip install -e '.[mpc]'") from None
    return osqp


@nb.njit(cache=True)
def _riccati_kernel(A, b, Q, r, max_iter):
    n = A.shape[0]
    P = Q.copy()
    Pn = np.empty((n, n))
    PA = np.empty((n, n))
    Pb = np.empty(n)
    g = np.empty(n)
    for _ in range(max_iter):
        for i in range(n):
            s = 0.0
            for k in range(n):
                s += P[i, k] * b[k]
            Pb[i] = s
            for j in range(n):
                s = 0.0
                for k in range(n):
                    s += P[i, k] * A[k, j]
                PA[i, j] = s
        den = r
        for i in range(n):
            den += b[i] * Pb[i]
        for i in range(n):  # g = A' P b
            s = 0.0
            for k in range(n):
                s += A[k, i] * Pb[k]
            g[i] = s
        same = True
        for i in range(n):
            for j in range(n):
                s = 0.0
                for k in range(n):
                    s += A[k, i] * PA[k, j]
                Pn[i, j] = Q[i, j] + s - g[i] * g[j] / den
        for i in range(n):
            for j in range(i, n):
                v = 0.5 * (Pn[i, j] + Pn[j, i])
                if v != P[i, j]:
                    same = False
                Pn[i, j] = v
                Pn[j, i] = v
        P, Pn = Pn, P
        if same:
            break
    return P


def riccati(A, B, Q, R, max_iter: int = 100000) -> np.ndarray:
    """The stabilising solution ``P`` of the discrete algebraic Riccati equation of
    ``(A, B, Q, R)`` (one input) by the Riccati iteration from ``P = Q`` to its fixed
    point, in fixed-order loops (numba, no BLAS): the same bits on every CPU, where
    LAPACK's solve differs beyond ten digits in its poorly determined entries."""
    return _riccati_kernel(np.ascontiguousarray(A, dtype=np.float64),
                           np.ascontiguousarray(B[:, 0], dtype=np.float64),
                           np.ascontiguousarray(Q, dtype=np.float64), float(R[0, 0]),
                           int(max_iter))


@nb.njit(cache=True)
def _condense_kernel(A, b, Q, P, r, N, s):
    """``H``, ``F`` of :class:`MPCDesign` in fixed-order loops."""
    n = A.shape[0]
    Ak = np.zeros((N + 1, n, n))  # A^k
    for i in range(n):
        Ak[0, i, i] = 1.0
    for p in range(1, N + 1):
        for i in range(n):
            for j in range(n):
                acc = 0.0
                for k in range(n):
                    acc += A[i, k] * Ak[p - 1, k, j]
                Ak[p, i, j] = acc
    M = np.zeros((N, n))  # A^p b
    for p in range(N):
        for i in range(n):
            acc = 0.0
            for k in range(n):
                acc += Ak[p, i, k] * b[k]
            M[p, i] = acc
    WM = np.zeros((N, N, n))  # W_k A^p b, W_k = Q (k < N-1), P (k = N-1)
    for k in range(N):
        for p in range(k + 1):
            for i in range(n):
                acc = 0.0
                for m in range(n):
                    w = P[i, m] if k == N - 1 else Q[i, m]
                    acc += w * M[p, m]
                WM[k, p, i] = acc
    H = np.zeros((N, N))
    F = np.zeros((N, n))
    for i in range(N):
        for j in range(i, N):
            acc = 0.0
            for k in range(j, N):
                for m in range(n):
                    acc += M[k - i, m] * WM[k, k - j, m]
            H[i, j] = 2.0 * s * s * acc
            H[j, i] = H[i, j]
        H[i, i] += 2.0 * s * s * r
        for c in range(n):  # x_{k+1} = A^{k+1} x0 + ...: 2 s (A^{k+1})' W_k A^{k-i} b
            acc = 0.0
            for k in range(i, N):
                for m in range(n):
                    acc += Ak[k + 1, m, c] * WM[k, k - i, m]
            F[i, c] = 2.0 * s * acc
    return H, F


class MPCDesign:
    """The condensed QP of one design (module docstring): ``H`` (N x N), ``F`` (N x 4),
    the constraint rows, the input scale ``s`` [N m] and the terminal weight ``P``.

    Built in fixed-order loops (:func:`riccati`, a numba kernel) from the rounded
    design matrices: ``H`` and ``F`` are the same bits on every CPU (``H`` sums
    products of widely different size, whose BLAS last bits survive any rounding to
    ten digits)."""

    def __init__(self, A, B, Q, R, N: int, scale: float):
        N, s = int(N), float(scale)
        A = np.ascontiguousarray(A, dtype=np.float64)
        b = np.ascontiguousarray(B[:, 0], dtype=np.float64)
        Q = np.ascontiguousarray(Q, dtype=np.float64)
        self.P = riccati(A, B, Q, R)
        self.H, self.F = _condense_kernel(A, b, Q, self.P, float(R[0, 0]), N, s)
        self.N, self.scale = N, s
        D = np.zeros((N - 1, N))
        for k in range(N - 1):
            D[k, k], D[k, k + 1] = -1.0, 1.0
        self.Ac = np.vstack([np.eye(N), D])


def build_qp(design: MPCDesign):
    """An OSQP problem set up with ``design`` (linear term and bounds zero until the
    first ``update``)."""
    osqp = require_osqp()
    import scipy.sparse as sp

    N = design.N
    prob = osqp.OSQP()
    prob.setup(sp.triu(sp.csc_matrix(design.H), format="csc"), np.zeros(N),
               sp.csc_matrix(design.Ac), -np.ones(2 * N - 1), np.ones(2 * N - 1),
               **OSQP_SETTINGS)
    return prob


class MPCController(LQRController):
    """Linear MPC (OSQP) on the torsional design model, full state (module docstring).

    Keyword arguments of :meth:`from_env` (defaults: the tuned values): ``horizon``
    (40 steps), ``dev_frac`` (0.1), ``u_frac`` (0.5), ``q_int`` (0.1) (the LQR's
    weights), ``k_pct`` (0.2), ``c_pct`` (100) (the held absorber [% of the device's
    maximum]; None: the episode-start setting).
    """

    name = "mpc"
    obs_modes = ("full",)

    def __init__(self, env, obs_mode: str = "full", horizon: int = 40,
                 dev_frac: float = 0.1, u_frac: float = 0.5, q_int: float = 0.1,
                 k_pct: float | None = 0.2, c_pct: float | None = 100.0, **kw):
        require_osqp()
        if int(horizon) < 2:
            raise ValueError(f"horizon must be >= 2 steps, got {horizon}")
        self.horizon = int(horizon)
        self.absorber = (k_pct, c_pct)
        self._qps: dict = {}
        self.solve_times: list[float] = []
        super().__init__(env, obs_mode, dev_frac=dev_frac, u_frac=u_frac, q_int=q_int, **kw)

    def _on_new_design(self):
        super()._on_new_design()
        if self._key not in self._qps:
            d = self.design
            des = MPCDesign(d.A, d.B, d.Q, d.R, self.horizon,
                            self.tuning["u_frac"] * d.model.op.tob)
            self._qps[self._key] = (des, build_qp(des))
        self.qp, self.prob = self._qps[self._key]
        dr = self.drive
        self._aT = (dr.R + dr.L / dr.t_c) / dr.kn

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        u = self.env
        rate = np.asarray(u.actuator_rate, dtype=float)[:2]
        self._step = np.where(np.isfinite(rate), rate, DEFAULT_RATE) * self.control_dt
        self._v_nom = float(u.action_to_physical(np.zeros(u.action_space.shape))["v_cd"])
        self._ramp(np.zeros(2))
        k, c = self.absorber
        kw = {}
        if k is not None:
            kw["k_mr"] = k / 100.0 * self.scenario.params.absorber.K_mr_max
        if c is not None:
            kw["c_mr"] = c / 100.0 * self.scenario.params.absorber.C_mr_max
        self._abs_action = np.clip(u.physical_to_action(**kw)[2:], -1.0, 1.0)
        self.prob.warm_start(x=np.zeros(self.qp.N), y=np.zeros(2 * self.qp.N - 1))
        self.solve_times = []
        self.qp_status: list[str] = []

    def torque(self, x: np.ndarray, m: dict) -> float:
        """The first move of the QP's optimal torque sequence [N m]."""
        d, qp = self.design, self.qp
        N, s, aT = qp.N, qp.scale, self._aT
        b = self.drive.voltage(0.0, m)
        dv = float(self._step[0]) * 0.5 * self._v_nom
        lo_t = ((self._lo["v_cd"] - b) / aT - d.T_op) / s
        hi_t = ((self._hi["v_cd"] - b) / aT - d.T_op) / s
        l, u = np.empty(2 * N - 1), np.empty(2 * N - 1)
        l[:N], u[:N] = lo_t, hi_t
        l[0] = max(lo_t, ((self._v_ramp[0] - b) / aT - d.T_op) / s)
        u[0] = min(hi_t, ((self._v_ramp[1] - b) / aT - d.T_op) / s)
        if l[0] > u[0]:  # the previous voltage outside the range: the nearest bound
            l[0] = u[0] = min(max(l[0], lo_t), hi_t)
        l[N:], u[N:] = -dv / (aT * s), dv / (aT * s)
        q = matvec(qp.F, x, np.empty(N))
        self.prob.update(q=q, l=l, u=u)
        t0 = time.perf_counter()
        res = self.prob.solve(raise_error=False)
        self.solve_times.append(time.perf_counter() - t0)
        self.qp_status.append(res.info.status)
        v0 = float(res.x[0]) if res.x is not None and math.isfinite(res.x[0]) else 0.0
        return d.T_op + s * min(max(v0, l[0]), u[0])

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        a = super().act(obs, info)
        lo, hi = self._a_prev - self._step, self._a_prev + self._step
        a[:2] = np.clip(np.clip(a[:2], lo, hi), -1.0, 1.0)
        a[2:] = self._abs_action
        self._ramp(a[:2].astype(np.float64))
        return a

    def _ramp(self, a_prev: np.ndarray) -> None:
        """The previous voltages' action and the ``V_CD`` reachable in one period [V]."""
        self._a_prev = a_prev
        phys = self.env.action_to_physical
        z = np.zeros(self.env.action_space.shape)
        z[0] = a_prev[0] - self._step[0]
        lo = float(phys(z)["v_cd"])
        z[0] = a_prev[0] + self._step[0]
        self._v_ramp = (lo, float(phys(z)["v_cd"]))

    def solve_time_stats(self) -> dict:
        """Mean, p95 and max of the per-step solve times of the episode so far [s]."""
        t = np.asarray(self.solve_times)
        return {"mean": float(t.mean()), "p95": float(np.percentile(t, 95)),
                "max": float(t.max()), "steps": int(t.size)}


class MPCLQGController(MPCController, LQGController):
    """The MPC on the Kalman estimate of :class:`agents.controllers.lqr.LQGController`
    (table speed and surface torque; extra keyword arguments as there)."""

    name = "mpc_lqg"
    obs_modes = ("surface", "field")

    def __init__(self, env, obs_mode: str = "surface", **kw):
        super().__init__(env, obs_mode, **kw)


#: the grid tried by :func:`tune` (``mpc``)
TUNING_GRID: list[dict] = (
    [{"horizon": N, "u_frac": uf, "k_pct": 0.2, "c_pct": 100.0}
     for N in (10, 20, 40) for uf in (0.5, 1.0)]
    + [{"horizon": 20, "u_frac": 1.0, "k_pct": None, "c_pct": None},
       {"horizon": 20, "u_frac": 1.0, "k_pct": 0.3, "c_pct": 100.0},
       {"horizon": 20, "u_frac": 1.0, "dev_frac": 0.05, "k_pct": 0.2, "c_pct": 100.0}])


def evaluate(overrides: dict, scenarios=None, episode_s: float = 20.0,
             seed: int = 0) -> list[float]:
    """SI (BHA) of ``mpc`` with ``overrides`` on each tuning scenario (one episode from
    the steady start, absorber start 100 %/100 %); a terminated episode scores inf."""
    from . import registry
    from .runner import run_episode
    from .semiactive import TUNING_SCENARIOS

    out = []
    for opts in (TUNING_SCENARIOS if scenarios is None else scenarios):
        env = registry.make_env("mpc", episode_s=episode_s,
                                **{"kmr_pct": 100.0, "cmr_pct": 100.0, **opts})
        env.reset(seed=seed)
        ctrl = MPCController(env, **overrides)
        m = run_episode(env, ctrl, seed=seed).metrics
        out.append(math.inf if m["terminated"] else float(m["si_bha"]))
        env.close()
    return out


def tune(grid=None, episode_s: float = 20.0, verbose: bool = True):
    """The grid search of :data:`TUNING_GRID`; returns ``(best, score, rows)``."""
    from .semiactive import score

    rows = []
    for ov in (TUNING_GRID if grid is None else grid):
        si = evaluate(ov, episode_s=episode_s)
        rows.append((ov, si))
        if verbose:
            print(f"{ov}  SI {np.round(si, 3).tolist()}  score {score(si):.4f}", flush=True)
    best = min(rows, key=lambda r: score(r[1]))
    return best[0], score(best[1]), rows


if __name__ == "__main__":  # pragma: no cover
    import argparse

    ap = argparse.ArgumentParser(description="tune the linear MPC once on the training box")
    ap.add_argument("--tune", action="store_true", help="run the grid search")
    ap.add_argument("--episode-s", type=float, default=20.0)
    a = ap.parse_args()
    if a.tune:
        print("->", tune(episode_s=a.episode_s)[:2])
