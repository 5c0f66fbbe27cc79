"""LQR and LQG baselines: a discrete LQR on the **torsional subsystem** of the
linearised rig, acting through a motor-torque command on the rotary table.

Why the design is torsional, the closed-loop eigenvalues and what the controllers do on
the nonlinear rig: the documentation page "The LQR and LQG baselines"
(``docs/notes/lqr.rst``).

Design model (:func:`design_lqr`)
---------------------------------
From ``m = linearize(sc)`` the torsional rows and columns of ``A0 + A1`` (the
delay-free low-frequency limit: the regenerative delay ``tau`` = 0.167 s is short
against the 2.4 s torsional period, and the delayed and undelayed halves of the
``th`` term cancel at low frequency) with the axial coupling (``x_bit``,
``v_bit`` -> bit torque) dropped: it enters as a bit-torque disturbance.  The
rotation symmetry is quotiented out by using the pipe twist.  States::

    x = (phi = th_rt - th [rad], w_rt [rad/s], w [rad/s], xi [rad])
    phi' = w_rt - w
    w_rt' = (T_m - K phi) / J_rt,eff          (A0[w_rt, th_rt], B = A0[w_rt, I_m]/(K_mo n_o))
    w'    = (K phi - c_w w - dTOB) / J         (A0[w, th_rt], (A0+A1)[w, w])
    xi'   = w_rt                                (integral of the table-speed error)

all as deviations from the steady drilling, input the **motor-torque** deviation
``dT_m`` [N m], discretised exactly (ZOH, ``expm`` of the augmented matrix) at the
control period ``Ts`` = 0.05 s.  The torque is realised on ``V_CD`` by
:class:`agents.controllers.pid.TorqueDrive` (steady-state DC-motor law plus a one-period
current loop), which is what makes a 20 Hz loop usable: the voltage itself is a
poor actuator near the motor's lightly damped 2.1 Hz electromechanical resonance.

Weights (Bryson): ``Q = diag(0, 0, 1/(dev_frac w_d)^2, q_int/(dev_frac w_d)^2)`` --
bit-speed deviation of ``dev_frac`` = 10 % of ``w_d`` acceptable, a small weight
``q_int`` = 0.1 on the table-speed integral (holds the mean table speed at
``w_d``; with weight 0 its unit eigenvalue would be undetectable);
``R = 1/(u_frac TOB_op)^2`` with ``u_frac`` = 1 (a torque deviation of one
operating bit torque, 5.37 kN m, acceptable).  ``control.dlqr`` gives
``dT_m = -K x``; at the default scenario ``K`` = (8.38e3 N m/rad, 6.50e3 and
-1.61e3 N m s/rad, 1.25e3 N m/rad).  The voltage is clipped to ``0 .. 1.5 V_CD,nom`` and the
integral stops while it is clipped in the error's direction; ``V_c`` is held at
its nominal value, the absorber at the episode-start setting (clipped to the
device's range).

State feedback (``LQRController``, ``obs="full"``): ``phi`` from the surface
torque (``(T_s - T_s,op)/K``), ``w_rt`` and the bit speed ``w`` measured, ``xi``
integrated by the controller.

LQG (``LQGController``, ``obs="surface"``): the same gain on a Kalman estimate of
``(phi, w_rt, w)`` from ``w_rt`` and the surface torque (``control.dlqe``; current
estimator, ``M = P C^T (C P C^T + Rn)^-1``), the model augmented with a
random-walk bit-torque disturbance ``dTOB`` (offset-free: the mean bit torque in
stick-slip is not the operating point's).  The bit-speed estimate is in effect
``w_rt - d(twist)/dt`` from the torque.  The prediction uses the commanded
torque; the integral ``xi`` comes from the measured ``w_rt``.  Covariances (per
control sample, tuning): process noise on ``dTOB`` (white) std ``force_frac`` =
10 % of ``TOB_op`` through the ZOH disturbance column, random-walk step std
``drift_frac`` = 5 % of ``TOB_op``; measurement noise std 0.5 % of ``w_op`` on
``w_rt`` and 1 % of ``TOB_op`` on the surface torque.  The table-motor current is
not used by the filter (it only enters the torque drive).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg as sla

from drill_env.sim import dynamics as dyn
from drill_env.analysis import linear
from drill_env._support.fixedla import dot, matvec, round_design

from .base import Controller
from .pid import TorqueDrive

__all__ = ["LQRController", "LQGController", "LQRDesign", "design_lqr",
           "closed_loop_eigenvalues", "SUBSTEPS"]

SUBSTEPS = 16
#: design-model state names
STATES = ("phi", "w_rt", "w", "xi")
#: surface signals the Kalman filter reads (keys of the flat ``info``)
KF_SIGNALS = ("w_rt", "surface_torque")


def _quotient_maps(Nv: np.ndarray):
    """``V`` (reduced -> full) and ``Lv`` (full -> reduced) of
    :func:`drill_env.analysis.linear._quotient` for the symmetry subspace ``Nv``."""
    Q, _ = np.linalg.qr(Nv, mode="complete")
    m = Nv.shape[1]
    V = Q[:, m:]
    Tinv = np.linalg.inv(np.hstack([V, Nv]))
    return V, Tinv[:-m]


@dataclasses.dataclass
class LQRDesign:
    """One scenario's torsional design (see the module docstring)."""

    model: linear.LinearModel
    Ac: np.ndarray  # continuous torsional model (4x4), input dT_m, disturbance dTOB
    Bc: np.ndarray
    Gc: np.ndarray
    A: np.ndarray  # discrete (ZOH at Ts)
    B: np.ndarray
    G: np.ndarray
    K: np.ndarray  # (1, 4) gain on (phi, w_rt, w, xi)
    Q: np.ndarray
    R: np.ndarray
    eig_cl: np.ndarray
    Ts: float
    T_op: float  # nominal motor torque K_mo n_o I_m,op [N m]
    Kt: float  # pipe torsional stiffness [N m/rad]


def design_lqr(sc, Ts: float, dev_frac: float = 0.1, u_frac: float = 1.0,
               q_int: float = 0.1) -> LQRDesign:
    """Discrete LQR on the torsional subsystem of ``linearize(sc)`` at period ``Ts``."""
    import control

    model = linear.linearize(sc, kmr_law="semi_active")
    A = model.A0 + model.A1
    p = sc.params
    kn = p.rotary.K_mo * p.rotary.n_o
    Ac = np.zeros((4, 4))
    Bc = np.zeros((4, 1))
    Gc = np.zeros((4, 1))
    Ac[0, 1], Ac[0, 2] = 1.0, -1.0
    Ac[1, 0], Ac[1, 1] = A[dyn.W_RT, dyn.TH_RT], A[dyn.W_RT, dyn.W_RT]
    Ac[2, 0], Ac[2, 2] = A[dyn.W, dyn.TH_RT], A[dyn.W, dyn.W]
    Ac[3, 1] = 1.0
    Bc[1, 0] = A[dyn.W_RT, dyn.I_RT] / kn
    Gc[2, 0] = -1.0 / p.J
    Mx = np.zeros((6, 6))
    Mx[:4, :4], Mx[:4, 4:5], Mx[:4, 5:6] = Ac, Bc, Gc
    E = sla.expm(Mx * Ts)
    Ad, Bd, Gd = E[:4, :4], E[:4, 4:5], E[:4, 5:6]
    wd = sc.wd
    Q = np.diag([0.0, 0.0, 1.0, q_int]) / (dev_frac * wd) ** 2
    R = np.array([[1.0 / (u_frac * model.op.tob) ** 2]])
    K, _, eig = control.dlqr(Ad, Bd, Q, R)
    # the episode uses A, B, G, K: LAPACK results (expm, the Riccati solve), made
    # independent of the BLAS kernel (drill_env._support.fixedla.round_design)
    Ad, Bd, Gd = round_design(Ad), round_design(Bd), round_design(Gd)
    K = round_design(np.asarray(K, dtype=np.float64))
    return LQRDesign(model=model, Ac=Ac, Bc=Bc, Gc=Gc, A=Ad, B=Bd, G=Gd, K=K,
                     Q=Q, R=R, eig_cl=np.asarray(eig), Ts=Ts,
                     T_op=kn * model.op.I_m, Kt=float(p.K))


class LQRController(Controller):
    """Discrete LQR (``control.dlqr``) on the torsional subsystem, motor-torque
    command realised by :class:`agents.controllers.pid.TorqueDrive`; full-state feedback from
    the full measurements (module docstring: states, Q, R).

    Keyword arguments of :meth:`from_env`: ``dev_frac`` (0.1), ``u_frac`` (1.0),
    ``q_int`` (0.1).
    """

    name = "lqr"
    obs_modes = ("full",)

    def __init__(self, env, obs_mode: str = "full", dev_frac: float = 0.1,
                 u_frac: float = 1.0, q_int: float = 0.1):
        super().__init__(env, obs_mode)
        self.tuning = dict(dev_frac=dev_frac, u_frac=u_frac, q_int=q_int)
        self._designs: dict = {}
        self.design = None
        self._key = None
        self._ensure_design()

    # -- design --------------------------------------------------------------------
    def _ensure_design(self):
        sc = self.env.scenario
        if sc is None:  # env not reset yet: designed at the first reset
            return
        key = sc.key() if hasattr(sc, "key") else repr(sc)
        if key != self._key:
            if key not in self._designs:
                self._designs[key] = design_lqr(sc, self.control_dt, **self.tuning)
            self.design = self._designs[key]
            self._key = key
            self.scenario = sc
            self.drive = TorqueDrive(sc.params, self.control_dt)
            self._on_new_design()

    def _on_new_design(self):
        pass

    @property
    def K(self) -> np.ndarray:
        return self.design.K

    def reset(self, seed: int | None = None) -> None:
        self._ensure_design()
        if self.design is None:
            raise RuntimeError(f"{type(self).__name__}: call env.reset(seed=...) before "
                               f"controller.reset() (the design is made for the episode's "
                               f"scenario, which env.reset() draws)")
        ones = np.ones(self.env.action_space.shape)
        self._lo = self.env.action_to_physical(-ones)
        self._hi = self.env.action_to_physical(ones)
        self.xi = 0.0

    # -- commands -----------------------------------------------------------------------
    def command(self, x: np.ndarray, m: dict) -> np.ndarray:
        """Action for the torsional state deviation ``x = (phi, w_rt, w, xi)``:
        torque ``T_op - K x`` through the torque drive, ``V_CD`` clipped to the box
        (conditional integration of ``xi``), ``V_c`` nominal, absorber held."""
        d = self.design
        self.last_T = self.torque(np.asarray(x, dtype=np.float64), m)
        v = self.drive.voltage(self.last_T, m)
        v_cd = float(np.clip(v, self._lo["v_cd"], self._hi["v_cd"]))
        v_c = float(np.clip(d.model.u_eq[1], self._lo["v_c"], self._hi["v_c"]))
        self.last_u = np.array([v_cd, v_c])
        e = m["w_rt"] - d.model.op.w
        if not ((v > self._hi["v_cd"] and e < 0) or (v < self._lo["v_cd"] and e > 0)):
            self.xi += self.control_dt * e
        kw = {"v_cd": v_cd, "v_c": v_c}
        if self.action_set == "full":
            kw["k_mr"] = float(np.clip(self.scenario.k_mr, self._lo["k_mr"], self._hi["k_mr"]))
            kw["c_mr"] = float(np.clip(self.scenario.c_mr, self._lo["c_mr"], self._hi["c_mr"]))
        return self.action(**kw)

    def torque(self, x: np.ndarray, m: dict) -> float:
        """The motor-torque command [N m] for the state deviation ``x``: ``T_op - K x``."""
        d = self.design
        return d.T_op - dot(d.K[0], x)

    def state(self, m: dict) -> np.ndarray:
        """``(phi, w_rt, w, xi)`` from the full measurements."""
        op = self.design.model.op
        return np.array([(m["surface_torque"] - op.surface_torque) / self.design.Kt,
                         m["w_rt"] - op.w, m["w"] - op.w, self.xi])

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        m = self.measure(info)
        return self.command(self.state(m), m)


class LQGController(LQRController):
    """The LQR gain on a Kalman-filter estimate (``control.dlqe``) of the torsional
    state from the table speed and the surface torque (module docstring).

    Extra keyword arguments: ``force_frac`` (0.1, white bit-torque process noise
    std relative to ``TOB_op``), ``drift_frac`` (0.05, random-walk step std of the
    bit-torque offset), ``meas_scale`` (1.0, multiplies the measurement noise stds).
    """

    name = "lqg"
    obs_modes = ("surface", "field")
    kf_signals = KF_SIGNALS

    def __init__(self, env, obs_mode: str = "surface", force_frac: float = 0.1,
                 drift_frac: float = 0.05, meas_scale: float = 1.0, **kw):
        self.noise = dict(force_frac=force_frac, drift_frac=drift_frac, meas_scale=meas_scale)
        self._kf: dict = {}
        super().__init__(env, obs_mode, **kw)

    def _on_new_design(self):
        import control

        if self._key in self._kf:
            self.kf = self._kf[self._key]
            return
        d, nz = self.design, self.noise
        op = d.model.op
        # estimated: (phi, w_rt, w, dTOB)
        Aa = np.zeros((4, 4))
        Aa[:3, :3], Aa[:3, 3:4], Aa[3, 3] = d.A[:3, :3], d.G[:3], 1.0
        Ba = np.vstack([d.B[:3], [[0.0]]])
        Ca = np.array([[0.0, 1.0, 0.0, 0.0], [d.Kt, 0.0, 0.0, 0.0]])
        W = np.zeros((4, 4))
        W[:3, :3] = d.G[:3] @ d.G[:3].T * (nz["force_frac"] * op.tob) ** 2
        W[3, 3] = (nz["drift_frac"] * op.tob) ** 2
        std = nz["meas_scale"] * np.array([0.005 * op.w, 0.01 * op.tob])
        RN = np.diag(std ** 2)
        L, P, E = control.dlqe(Aa, np.eye(4), Ca, W, RN)
        P = np.asarray(P)
        M = round_design(np.linalg.solve(Ca @ P @ Ca.T + RN, Ca @ P).T)  # LAPACK: rounded
        self.kf = dict(A=Aa, B=Ba, C=Ca, M=np.ascontiguousarray(M), L=np.asarray(L), P=P,
                       W=W, RN=RN,
                       eig_est=np.asarray(E), signals=self.kf_signals, std=std,
                       y0=np.array([op.w, op.surface_torque]))
        self._kf[self._key] = self.kf

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._xpred = np.zeros(4)
        self._ytmp, self._xtmp = np.empty(2), np.empty(4)

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        # the filter's products by fixed-order loops (drill_env._support.fixedla), not BLAS
        m = self.measure(info)
        kf = self.kf
        ym = np.array([m[s] for s in kf["signals"]]) - kf["y0"]
        innov = ym - matvec(kf["C"], self._xpred, self._ytmp)
        xh = self._xpred + matvec(kf["M"], innov, self._xtmp)
        a = self.command(np.array([xh[0], xh[1], xh[2], self.xi]), m)
        self._xpred = (matvec(kf["A"], xh, self._xtmp)
                       + kf["B"][:, 0] * (self.last_T - self.design.T_op))
        self.estimate = xh
        return a


def _full_closed_loop(ctrl) -> np.ndarray:
    """Closed-loop matrix of ``ctrl`` around the full reduced lifted model (V_CD
    input, the torque drive as a linear map, no clipping)."""
    d = ctrl.design
    md = d.model
    Ts = d.Ts
    sysl = md.lifted(Ts, substeps=SUBSTEPS, reduced=True)
    full = md.lifted(Ts, substeps=SUBSTEPS, reduced=False)
    Nh = full.nstates - md.n
    Nv = np.vstack([md.sym_vectors, np.tile(md.c @ md.sym_vectors, (Nh, 1))])
    V, _ = _quotient_maps(Nv)
    Af = np.asarray(sysl.A)
    Bf = np.asarray(sysl.B)[:, :1]
    nq = Af.shape[0]

    def row(r14):
        r = np.zeros(md.n + Nh)
        r[:md.n] = r14
        return r @ V

    e = np.eye(md.n)
    ist = linear.OUTPUT_NAMES.index("surface_torque")
    c_phi = row(e[dyn.TH_RT] - e[dyn.TH])
    c_wrt, c_w, c_im = row(e[dyn.W_RT]), row(e[dyn.W]), row(e[dyn.I_RT])
    c_ts = row(md.C[ist])
    dr = ctrl.drive
    # dV = aT dT + kn (w_rt + dt/2 (kn I_m - T_s)/J) - L/Tc I_m
    aT = (dr.R + dr.L / dr.t_c) / dr.kn
    Dq = (dr.kn * (c_wrt + 0.5 * dr.dt * (dr.kn * c_im - c_ts) / dr.J)
          - dr.L / dr.t_c * c_im)
    K = d.K[0]
    if isinstance(ctrl, LQGController):
        kf = ctrl.kf
        Cy = np.vstack([c_wrt, c_ts])
        M, Aa, Ba, Ca = kf["M"], kf["A"], kf["B"], kf["C"]
        ne = Aa.shape[0]
        # xh = Hx xp + Hq q ; T = -K3 xh - ki xi
        Hx, Hq = np.eye(ne) - M @ Ca, M @ Cy
        K3 = np.zeros(ne)
        K3[:3] = K[:3]
        Tq, Txi, Txp = -(K3 @ Hq), -K[3], -(K3 @ Hx)
        n = nq + 1 + ne
        Acl = np.zeros((n, n))
        # plant
        Acl[:nq, :nq] = Af + Bf @ (aT * Tq + Dq)[None, :]
        Acl[:nq, nq] = Bf[:, 0] * aT * Txi
        Acl[:nq, nq + 1:] = np.outer(Bf[:, 0], aT * Txp)
        # integral of the measured table speed
        Acl[nq, :nq] = Ts * c_wrt
        Acl[nq, nq] = 1.0
        # filter prediction xp+ = Aa xh + Ba T
        Acl[nq + 1:, :nq] = Aa @ Hq + np.outer(Ba[:, 0], Tq)
        Acl[nq + 1:, nq] = Ba[:, 0] * Txi
        Acl[nq + 1:, nq + 1:] = Aa @ Hx + np.outer(Ba[:, 0], Txp)
        return Acl
    Tq = -(K[0] * c_phi + K[1] * c_wrt + K[2] * c_w)
    Acl = np.zeros((nq + 1, nq + 1))
    Acl[:nq, :nq] = Af + Bf @ (aT * Tq + Dq)[None, :]
    Acl[:nq, nq] = Bf[:, 0] * aT * (-K[3])
    Acl[nq, :nq] = Ts * c_wrt
    Acl[nq, nq] = 1.0
    return Acl


def closed_loop_eigenvalues(ctrl, model: str = "design") -> tuple[np.ndarray, np.ndarray]:
    """Discrete closed-loop eigenvalues of ``ctrl`` and their magnitudes, sorted by
    decreasing magnitude (stable iff all ``< 1``).

    ``model="design"``: on the torsional design model, ``eig(A - B K)`` (for the
    LQG also the estimator's ``eig(A_a - L C_a)``, separation principle).
    ``model="full"``: the controller closed around the full reduced delay-lifted
    linear model -- unstable at the default point (the axial BHA/bit root stays;
    module docstring)."""
    d = ctrl.design
    if model == "design":
        lam = np.linalg.eigvals(d.A - d.B @ d.K)
        if isinstance(ctrl, LQGController):
            kf = ctrl.kf
            lam = np.concatenate([lam, np.linalg.eigvals(kf["A"] - kf["L"] @ kf["C"])])
    elif model == "full":
        lam = np.linalg.eigvals(_full_closed_loop(ctrl))
    else:
        raise ValueError(f"model must be 'design' or 'full', got {model!r}")
    lam = lam[np.argsort(-np.abs(lam))]
    return lam, np.abs(lam)
