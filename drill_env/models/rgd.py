"""Richard-Germay-Detournay: the dimensionless 2-DOF axial-torsional model
(Germay, Detournay et al.).

The bit's axial and angular perturbations of the steady motion, with a rate-independent
bit-rock law and the regenerative, state-dependent delay.  All quantities are in the
model's scaling (time ``t*``, length ``L*``, angles rad).  The scaling, the mapping onto
:func:`drill_env.sim.bitrock.bit_forces`, the regularisation and the parameter values are
on the documentation page "The RGD model" (``docs/notes/rgd.rst``).

State and inputs (one right-hand side, :func:`family_rhs`, serves this model and
:mod:`drill_env.models.besselink`)::

    0 x_bit    bit axial position (down) [L*]     3 w          bit speed [1/t*]
    1 v_bit    bit axial velocity [L*/t*]         4 x_top      top axial position [L*]
    2 theta    bit angle (unwrapped) [rad]        5 theta_top  top angle [rad]
    u = (w_top, v_top, W_hook)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from ..sim.bitrock import (F_DTOB_DD, F_DTOB_DV, F_DTOB_DW, F_DWOB_DD, F_DWOB_DV, F_PHASE, F_TOB,
                           F_WOB, bit_forces, bit_forces_py)
from ..sim.dynamics import STICK_THRESHOLD
from ..sim.params import (NP, P_BV, P_BW, P_EPS, P_GAMMA, P_GATE, P_KC, P_KV, P_KW, P_MU, P_N,
                          P_RB, P_SIGMA, P_WL, P_ZETA, check_fields)
from ..sim.bottomhole import DEFAULT_CELLS
from .base import Model, ModelState, helix_profile

__all__ = ["RGDParams", "RGDModel", "family_rhs", "family_integrand", "pack_family",
           "seed_coefficients", "seed_P", "STATE_NAMES", "INPUT_NAMES"]

STATE_NAMES = ("x_bit", "v_bit", "theta", "w", "x_top", "theta_top")
X_BIT, V_BIT, TH, W, X_TOP, TH_TOP = range(6)
INPUT_NAMES = ("w_top", "v_top", "w_hook")
U_WTOP, U_VTOP, U_HOOK = range(3)

# packed parameters: the bit_forces slots of drill_env.sim.params (P_*), then these
(Q_PSI, Q_K2, Q_XI, Q_ETA, Q_INCL, Q_WEPS, Q_WD, Q_VD, Q_TORS) = range(NP, NP + 9)
NQ = NP + 9


def pack_family(n_blades: int, psi: float, beta: float, lam: float, delta_star: float,
                k_q: float, b_q: float, k_w: float, incl: bool, w_eps: float, wd: float,
                vd: float, kappa2: float = 0.0, xi: float = 0.0, eta: float = 0.0,
                torsion: bool = True) -> np.ndarray:
    """The packed parameter vector of :func:`family_rhs` (mapping in the module
    docstring): ``bit_forces``' slots, then ``psi, kappa^2, xi, eta``, the direction
    argument (``incl``: trajectory slope ``q = v/sqrt(w^2 + w_eps^2)``, else ``q = v``),
    ``w_eps``, the set-points ``wd, vd`` and ``torsion`` (False: the bit turns at its
    initial speed, the torsional equation frozen)."""
    p = np.zeros(NQ)
    n = float(n_blades)
    p[P_N], p[P_RB], p[P_EPS], p[P_ZETA] = n, 1.0, 2.0, 0.5
    p[P_WL], p[P_SIGMA], p[P_KC] = 1.0, n * lam, n * lam / delta_star
    p[P_GAMMA], p[P_MU] = 2.0 * beta, 1.0
    p[P_KV], p[P_BV], p[P_KW], p[P_BW], p[P_GATE] = k_q, b_q, k_w, 0.0, 1.0
    p[Q_PSI], p[Q_K2], p[Q_XI], p[Q_ETA] = psi, kappa2, xi, eta
    p[Q_INCL], p[Q_WEPS], p[Q_WD], p[Q_VD] = 1.0 if incl else 0.0, w_eps, wd, vd
    p[Q_TORS] = 1.0 if torsion else 0.0
    return p


@nb.njit(cache=True)
def _direction(v, w, p):
    """Argument of the contact step and its partials: ``(q, dq/dv, dq/dw)``."""
    if p[Q_INCL] > 0.0:
        r2 = w * w + p[Q_WEPS] * p[Q_WEPS]
        g = 1.0 / math.sqrt(r2)
        return v * g, g, -v * w * g / r2
    return v, 1.0, 0.0


@nb.njit(cache=True)
def family_rhs(y, t, u, S, Sp, p, f, jac, frc, want_jac):
    """Right-hand side of the RGD/Besselink family (equations in the module docstring);
    the contract of :mod:`drill_env.models.base`.  Returns the depth of cut [L*]."""
    n = p[P_N]
    x = y[X_BIT]
    v = y[V_BIT]
    w = y[W]
    psi = p[Q_PSI]
    k2 = p[Q_K2]
    xi = p[Q_XI]
    eta = p[Q_ETA]
    tors = p[Q_TORS]
    d = n * (x - S)
    q, dq_dv, dq_dw = _direction(v, w, p)
    bit_forces(d, q, w, p, frc)
    f[X_BIT] = v
    f[V_BIT] = psi * (u[U_HOOK] - frc[F_WOB]) + k2 * (y[X_TOP] - x) - xi * v
    f[TH] = w
    f[W] = tors * ((y[TH_TOP] - y[TH]) - frc[F_TOB] - eta * w)
    f[X_TOP] = u[U_VTOP]
    f[TH_TOP] = u[U_WTOP]
    if want_jac:
        for i in range(6):
            for j in range(6):
                jac[i, j] = 0.0
        dWd = frc[F_DWOB_DD] * n
        dWq = frc[F_DWOB_DV]
        dTd = frc[F_DTOB_DD] * n
        dTq = frc[F_DTOB_DV]
        jac[X_BIT, V_BIT] = 1.0
        jac[V_BIT, X_BIT] = -k2 - psi * dWd
        jac[V_BIT, V_BIT] = -xi - psi * dWq * dq_dv
        jac[V_BIT, TH] = psi * dWd * Sp
        jac[V_BIT, W] = -psi * dWq * dq_dw
        jac[V_BIT, X_TOP] = k2
        jac[TH, W] = 1.0
        jac[W, X_BIT] = -tors * dTd
        jac[W, V_BIT] = -tors * dTq * dq_dv
        jac[W, TH] = tors * (dTd * Sp - 1.0)
        jac[W, W] = -tors * (eta + frc[F_DTOB_DW] + dTq * dq_dw)
        jac[W, TH_TOP] = tors
    return d


@nb.njit(cache=True)
def family_integrand(y, u, frc, p, out):
    """Episode integrands (contract of :mod:`drill_env.models.base`); the bit is the
    BHA, so slots 1 and 2 are both ``(1 - v_bit/v_d)^2``."""
    w = y[W]
    v = y[V_BIT]
    ew = 1.0 - w / p[Q_WD]
    ev = 1.0 - v / p[Q_VD]
    out[0] = ew * ew
    out[1] = ev * ev
    out[2] = ev * ev
    out[3] = frc[F_TOB] * w
    out[4] = frc[F_WOB] * v
    out[5] = 1.0 if w < STICK_THRESHOLD * p[Q_WD] else 0.0
    out[6] = 1.0 if frc[F_PHASE] == 0.0 else 0.0
    out[7] = w


def _check(obj, positive=(), nonnegative=()):
    """The rig parameters' validation (finite, signs), and a whole ``n_blades >= 1``."""
    check_fields(obj, positive, nonnegative)
    nb_ = obj.n_blades
    if isinstance(nb_, bool) or int(nb_) != nb_ or nb_ < 1:
        raise ValueError(f"{type(obj).__name__}.n_blades must be a whole number >= 1, got "
                         f"{nb_!r}")


@dataclass(frozen=True)
class RGDParams:
    """Parameters of the RGD model (dimensionless, the paper's scaling; values and
    their origin in the module docstring)."""

    n_blades: int = 3  #: blades ``n``
    psi: float = 22.7  #: system number ``psi = zeta eps a t*^2 / M``
    beta: float = 0.31  #: bit geometry number ``beta = mu gamma zeta``
    lam: float = 1.74  #: wear number ``lambda`` (contact force per blade, phase II)
    delta_star: float = 1.10  #: depth of cut (all blades) where the contact saturates
    alpha_star: float = 2.5e-3  #: contact transition angle ``alpha*`` [rad]
    theta_wf: float = 0.0  #: wear-flat inclination ``Theta`` [rad]
    a: float = 256.0  #: bit radius in ``L*``
    w0: float = 4.77  #: stationary bit speed = top speed set-point ``omega_0``
    v0: float = 3.09  #: stationary feed (rate of penetration) set-point
    k_w: float = 1e4  #: steepness of the rotation sign ``tanh(k_w w)`` [t*]
    w_eps: float = 1e-2  #: regularisation speed of the trajectory slope [1/t*]
    eta: float = 0.0  #: torsional viscous damping (the paper has none)

    def __post_init__(self):
        _check(self, ("psi", "lam", "delta_star", "alpha_star", "a", "w0", "v0", "k_w",
                      "w_eps"), ("beta", "eta"))

    def k_q(self) -> float:
        """Slope ``2 / (a alpha*)`` of the logistic's argument per unit trajectory slope."""
        return 2.0 / (self.a * self.alpha_star)

    def b_q(self) -> float:
        """Offset ``2 Theta / alpha*`` of the logistic's argument."""
        return 2.0 * self.theta_wf / self.alpha_star

    def to_array(self) -> np.ndarray:
        return pack_family(self.n_blades, self.psi, self.beta, self.lam, self.delta_star,
                           self.k_q(), self.b_q(), self.k_w, True, self.w_eps, self.w0,
                           self.v0, eta=self.eta)


class FamilyModel(Model):
    """Shared Python side of :func:`family_rhs` models (RGD, Besselink)."""

    state_names = STATE_NAMES
    state_units = ("L*", "L*/t*", "rad", "1/t*", "L*", "rad")
    input_names = INPUT_NAMES
    input_units = ("1/t*", "L*/t*", "zeta eps a L*")
    i_theta, i_xbit, i_w, i_v = TH, X_BIT, W, V_BIT
    time_unit = "t*"
    rhs = staticmethod(family_rhs)
    integrand = staticmethod(family_integrand)

    @property
    def n_blades(self) -> int:
        return int(self.p[P_N])

    def setpoints(self):
        return float(self.p[Q_WD]), float(self.p[Q_VD])

    def operating_forces(self) -> tuple[float, float, float]:
        """``(d0, WOB0, TOB0)`` of the stationary motion at the set-points."""
        wd, vd = self.setpoints()
        d0 = self.period * vd / wd * self.n_blades
        q = vd / math.sqrt(wd * wd + self.p[Q_WEPS] ** 2) if self.p[Q_INCL] > 0 else vd
        bf = bit_forces_py(d0, q, wd, self.p)
        return d0, bf["wob"], bf["tob"]

    def nominal_inputs(self) -> np.ndarray:
        wd, vd = self.setpoints()
        _, wob, _ = self.operating_forces()
        if self.p[Q_K2] > 0:
            hook = self.hook_load
        else:
            hook = wob + self.p[Q_XI] * vd / self.p[Q_PSI]
        return np.array([wd, vd, hook])

    hook_load = 0.0  # W_hook held when the string is elastic (kappa^2 > 0)

    def input_bounds(self):
        nom = self.nominal_inputs()
        lo = np.array([0.0, 0.0, 0.0])
        hi = np.array([2.0 * nom[0], 2.0 * nom[1], 2.0 * nom[2]])
        if self.p[Q_K2] > 0:
            lo[U_HOOK] = hi[U_HOOK] = nom[U_HOOK]
        else:
            lo[U_VTOP] = hi[U_VTOP] = nom[U_VTOP]
        return lo, hi

    def stationary(self, n_cells: int = DEFAULT_CELLS) -> ModelState:
        wd, vd = self.setpoints()
        d0, wob, tob = self.operating_forces()
        u = self.nominal_inputs()
        th, prof, meta = helix_profile(n_cells, self.period, 0.0, vd, wd)
        y = np.zeros(6)
        y[V_BIT], y[TH], y[W] = vd, th, wd
        if self.p[Q_K2] > 0:
            y[X_TOP] = (self.p[Q_PSI] * (wob - u[U_HOOK]) + self.p[Q_XI] * vd) / self.p[Q_K2]
        y[TH_TOP] = th + tob + self.p[Q_ETA] * wd
        return ModelState(0.0, y, prof, meta, u)

    def err_scale(self) -> np.ndarray:
        wd, vd = self.setpoints()
        d0 = self.operating_forces()[0]
        return np.array([0.3 * d0, vd, 1.0, wd, 0.3 * d0, 1.0])

    def err_rel(self) -> np.ndarray:
        return np.array([0.0, 1.0, 0.0, 1.0, 0.0, 0.0])

    def bounds(self) -> np.ndarray:
        wd, vd = self.setpoints()
        return np.array([np.inf, 1e4 * vd, np.inf, 1e3 * wd, np.inf, np.inf])

    def position_states(self) -> tuple:
        return (X_BIT, TH, X_TOP, TH_TOP)

    def sym_vectors(self) -> np.ndarray:
        rot = np.zeros(6)
        rot[TH] = rot[TH_TOP] = 1.0
        tr = np.zeros(6)
        tr[X_BIT] = tr[X_TOP] = 1.0
        if self.p[Q_K2] > 0:
            return np.stack([rot, tr], axis=1)
        top = np.zeros(6)
        top[X_TOP] = 1.0
        tr[X_TOP] = 0.0
        return np.stack([rot, tr, top], axis=1)

    def signals(self, rec) -> dict:
        out = {name: getattr(rec, name) for name in rec.names}
        out["twist"] = rec.theta_top - rec.theta  # the string torque, units of C
        out["phi_dot"] = rec.w - self.setpoints()[0]
        return out


class RGDModel(FamilyModel):
    """The Richard-Germay-Detournay model (module docstring): inputs ``w_top`` (top
    speed) and ``w_hook`` (weight on bit held by the hook, ``W_0``) are controlled;
    ``v_top`` only moves the decoupled reference ``x_top``."""

    name = "rgd"
    params_class = RGDParams
    default_h_max = 0.05
    default_tol = 1e-4
    control_dt = 0.1  # ~60 control steps per torsional period (2 pi t*)
    settle_time = 100.0  # a 50 % kick falls into stick-slip within ~20 t*
    action_inputs = (U_WTOP, U_HOOK)


def seed_coefficients(model: FamilyModel) -> dict:
    """The paper's ``kappa, v, chi`` (and ``n, tau, psi, beta, v0, omega0``) of the law
    ``bit_forces`` implements, at the stationary motion of ``model``.

    The paper's contact force per blade is linearised as ``delta W^f_n = chi
    delta(delta_n) + t_n0 (kappa u' - v phi')``, so ``chi = dWOB_f/dd`` (the depth slope;
    > 0 in phase I), ``kappa = (dWOB/dq) (dq/dv) / (n t_n0)``, ``v = -(dWOB/dq) (dq/dw) /
    (n t_n0)`` (``= (v0/omega0) kappa`` for the trajectory-slope argument).  The
    torque's wear-flat part must be ``beta W^f`` at the stationary speed (``f_w = 1``).
    """
    p = model.p
    wd, vd = model.setpoints()
    n = model.n_blades
    tau = model.period / wd
    d0 = n * vd * tau
    q, dq_dv, dq_dw = _direction(vd, wd, p)
    bf = bit_forces_py(d0, q, wd, p)
    c_w = p[P_ZETA] * p[P_EPS] * p[P_RB]
    chi = bf["dwob_dd"] - c_w
    kappa = bf["dwob_dv"] * dq_dv / (n * tau)
    nu = -bf["dwob_dv"] * dq_dw / (n * tau)
    return {"n": n, "tau": tau, "psi": float(p[Q_PSI]), "beta": 0.5 * p[P_GAMMA] * p[P_MU],
            "kappa": kappa, "v": nu, "chi": chi, "v0": vd, "w0": wd}


def seed_P(s, n, tau, psi, beta, kappa, v, chi, v0, w0):
    """The paper's characteristic function ``P(s)`` (its Eq. 1), for complex ``s``."""
    s = np.asarray(s, dtype=complex)
    E = 1.0 - np.exp(-s * tau)
    r = v0 / w0
    return s * (s**4 + n * tau * (kappa * psi - beta * v) * s**3
                + (1.0 + n * E * (psi * (1.0 + chi) - r * (1.0 + beta * chi))) * s**2
                + n * tau * psi * (kappa + n * E * (1.0 - beta) * (v - r * kappa)) * s
                + n * psi * (1.0 + chi) * E)
