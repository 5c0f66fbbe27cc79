"""An independent reference integration: scipy's Radau on the same right-hand side.

Used by the tests and ``scripts/bench_sim.py`` to check the production kernel
(adaptive ROS34PW2 + cell-grid profile, :mod:`drill_env.sim.dynamics`).  What is shared
is only the force law and equations (:func:`drill_env.sim.dynamics.rhs_core`); the
integrator (``scipy.integrate.Radau``, 5th-order implicit Runge-Kutta with its
own error control) and the regenerative delay are independent:

* the delay is kept as a history ``H(psi)`` of the surface left by the blade
  pass at unwrapped angle ``psi`` (a growing, monotone list of points sampled
  from Radau's dense output at a fine angular spacing), and the blade at angle
  ``theta`` reads ``S(theta) = H(theta - P)``, ``P = 2 pi / n``;
* bit bounce keeps the deepest cut: ``H(psi) = max(H(psi - P), x_bit)``;
* a new point is written only when the blade first reaches a new angle, so a
  stick (or creep backwards) leaves the surface unchanged.

It takes held inputs or the state's drive (with the start-up ramp) and is slow (a Python right-hand
side): use it on windows of seconds, or on the paper's 150 s for the benchmark.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import BDF, Radau

from . import dynamics as dyn
from .bitrock import NF
from .simulator import Inputs, Recording, Scenario, SimState


class _History:
    def __init__(self, psi, h):
        n = max(4096, 4 * len(psi))
        self.psi = np.empty(n)
        self.h = np.empty(n)
        self.n = len(psi)
        self.psi[: self.n] = psi
        self.h[: self.n] = h

    def __call__(self, q):
        """Height and slope of H at angle ``q`` (linear interpolation)."""
        psi = self.psi[: self.n]
        j = int(np.searchsorted(psi, q)) - 1
        j = min(max(j, 0), self.n - 2)
        dpsi = psi[j + 1] - psi[j]
        s = (self.h[j + 1] - self.h[j]) / dpsi
        return self.h[j] + s * (q - psi[j]), s

    def append(self, q, value):
        if q <= self.psi[self.n - 1]:
            return
        if self.n == self.psi.shape[0]:
            self.psi = np.concatenate([self.psi, np.empty_like(self.psi)])
            self.h = np.concatenate([self.h, np.empty_like(self.h)])
        self.psi[self.n] = q
        self.h[self.n] = value
        self.n += 1


def _initial_history(state: SimState, period: float) -> _History:
    """Unroll the cell profile into ``H`` over the last blade spacing."""
    prof, meta = state.profile, state.meta
    nc = prof.shape[0]
    dphi = period / nc
    th0 = state.y[dyn.TH]
    m_now = math.floor(th0 / dphi - 0.5)  # last centre at or behind the blade
    # previous-pass values: the cell with unwrapped centre index m (m_now <= m < m_now + nc)
    ms = np.arange(m_now, m_now + nc)
    psi = (ms + 0.5) * dphi - period
    h = prof[np.mod(ms, nc)]
    # the pending write of the current pass, just behind the blade
    if meta[0] >= 0:
        psi = np.append(psi, (m_now + 0.5) * dphi)
        h = np.append(h, max(meta[1], prof[int(meta[0])]))
    return _History(psi, h)


def solve_radau(scenario: Scenario, state: SimState, duration: float,
                inputs: Inputs | None = None, sample_dt: float = 0.001, rtol: float = 1e-8,
                atol_scale: float = 1e-8, max_step: float = 1e-3, method: str = "Radau"
                ) -> Recording:
    """Integrate from ``state`` for ``duration`` [s] with Radau (or ``method="BDF"``,
    scipy's variable-order BDF), under held ``inputs`` or (``None``) the state's own
    drive, the paper's start-up ramp included.

    ``atol`` per component is ``atol_scale * dynamics.ERR_SCALE``.  Returns a
    :class:`~drill_env.sim.simulator.Recording` sampled every ``sample_dt`` [s]
    (times relative to the state's own clock), with ``acc["nfev"]`` and
    ``acc["steps"]``.
    """
    p = scenario.params.to_array()
    period = scenario.params.blade_angle
    hist = _initial_history(state, period)
    drive = state.drive.copy()
    if inputs is not None:
        dyn.apply_inputs(drive, state.y, inputs.v_cd, inputs.v_c, inputs.k_mr, inputs.c_mr)
    u = drive[: dyn.NUH].copy()
    f = np.empty(dyn.NX)
    jac = np.zeros((dyn.NX, dyn.NX))
    frc = np.empty(NF)
    nfev = [0]

    def fun(t, y):
        u[1] = dyn.drawworks_voltage(drive, t)
        S, Sp = hist(y[dyn.TH] - period)
        dyn.rhs_core(y, u, S, Sp, p, f, jac, frc, False)
        nfev[0] += 1
        return f.copy()

    def jacfun(t, y):
        u[1] = dyn.drawworks_voltage(drive, t)
        S, Sp = hist(y[dyn.TH] - period)
        dyn.rhs_core(y, u, S, Sp, p, f, jac, frc, True)
        return jac.copy()

    def observe_row(t, y):
        u[1] = dyn.drawworks_voltage(drive, t)
        S, _ = hist(y[dyn.TH] - period)
        row = np.empty(dyn.NOBS)
        dyn.observe_core(y, u, S, 0.0, p, row, t)
        return row

    t0 = state.t
    t_end = t0 + duration
    atol = atol_scale * dyn.ERR_SCALE
    solvers = {"Radau": Radau, "BDF": BDF}
    if method not in solvers:
        raise ValueError(f"method must be one of {sorted(solvers)}, got {method!r}")
    solver = solvers[method](fun, t0, state.y.copy(), t_end, max_step=max_step, rtol=rtol,
                             atol=atol, jac=jacfun)
    dphi = period / state.profile.shape[0]
    rows = []
    n_samp = int(math.floor(duration / sample_dt + 1e-9))
    k_next = 1
    steps = 0
    while solver.status == "running":
        solver.step()
        steps += 1
        if solver.status == "failed":
            raise RuntimeError(f"{method} failed at t = {solver.t}")
        dense = solver.dense_output()
        ta, tb = solver.t_old, solver.t
        tha, thb = dense(ta)[dyn.TH], dense(tb)[dyn.TH]
        n_sub = max(2, int(math.ceil(abs(thb - tha) / (0.25 * dphi))) + 1)
        for tt in np.linspace(ta, tb, n_sub)[1:]:
            yy = dense(tt)
            q = yy[dyn.TH]
            if q > hist.psi[hist.n - 1]:
                prev, _ = hist(q - period)
                hist.append(q, max(prev, yy[dyn.X_BIT]))
        while k_next <= n_samp and t0 + k_next * sample_dt <= tb + 1e-12:
            ts = t0 + k_next * sample_dt
            rows.append(observe_row(ts, dense(ts)))
            k_next += 1
    rec = Recording(np.array(rows) if rows else np.empty((0, dyn.NOBS)),
                    {"nfev": float(nfev[0]), "steps": float(steps)})
    return rec
