"""LQR and LQG baselines on the linearised, delay-lifted rig model.

Both controllers are designed on the **discrete** model of :meth:`drill_env.linear.
LinearModel.lifted` at the env's control period ``Ts`` (0.05 s, ``substeps=16``:
the regenerative delay ``tau = 2 pi / (n Omega)`` is carried as the past samples of
``z = x_bit - (V/Omega) th`` on the internal grid ``h = Ts/16``), **reduced**
(``reduced=True``: the structural double eigenvalue at 1 -- rigid rotation and
lowering of the whole string -- quotiented out, so the Riccati equations are
solvable).  The design is redone whenever an episode starts on a new scenario.

Inputs and what the absorber can do
-----------------------------------
The lifted model has the inputs ``(dV_CD, dV_c, dK_mr, dC_mr)``.  At the steady
drilling ``v_a = v_bit``, so ``dC_mr`` has no first-order authority, and under the
simulator's semi-active law (a change of ``K_mr`` re-anchors the spring, the force
stays continuous) neither has ``dK_mr``: both columns are exactly zero.  The LQR
therefore acts through the two **voltages** only (``control.dlqr`` on ``B[:, :2]``).
The absorber channels are commanded at the episode's start setting, clipped to
what the semi-active MRE device can realise, ``K_mr`` in [0.001 %, 100 %] of
7.54e9 N/m and ``C_mr`` in [1 %, 100 %] of 5.13e4 N s/m (the env's action box;
the device cannot add energy, only change its stiffness/damping).  Holding them
also keeps the spring anchor where the linearisation assumes it.  The voltages
``u = u_nom - K (x - x_op)`` are clipped to the action box (``V_CD`` in
[0, 1.5 V_CD,nom], ``V_c`` in [0, 2 V_c,nom]).

Weights (Bryson's rule on the signals that define the smoothness index)
------------------------------------------------------------------------
``SI^2`` is the mean of ``alpha (1 - w/w_d)^2 + (1-alpha)(1 - v_a/V_d)^2``; with an
acceptable deviation of ``dev_frac`` = 10 % of the set-points::

    Q = alpha     Cw^T Cw   / (dev_frac w_d)^2
      + (1-alpha) Cva^T Cva / (dev_frac V_d)^2            (alpha = 0.5)
    R = rho diag(1 / (u_frac V_CD,nom)^2, 1 / (u_frac V_c,nom)^2)
                                                          (u_frac = 10 %, rho = 1)

``Cw``, ``Cva``: the bit-speed and BHA-velocity output rows of the reduced lifted
model (state weights only through the SI signals; the remaining modes are
detectable because they are stable).

State feedback (``LQRController``, ``obs="full"``)
------------------------------------------------
The 14 physical deviations are rebuilt from ``self.measure(info)``: all positions,
velocities, currents and the bit angle are measured in full mode; the table
angle is ``th + T_surface / K`` and the drum angle follows from the hook load
(``dF = dF/dx_top dx_top + dF/dth_dw dth_dw``, the model's own hook-load row).
Positions and angles are taken relative to the equilibrium state ``y_eq`` without
the co-moving drift ``V t``, ``Omega t``: that drift (and any common offset of the
string's position or angle) is exactly a combination of the two symmetry vectors,
which the reduced coordinates ``q = Lv x`` annihilate, and it cancels in ``z``
(``V - (V/Omega) Omega = 0``), so the episode time is not needed.  The delayed
samples ``z(t - i h)``, ``i = 1 .. Nh``, come from the controller's own buffer of
``z`` at the control instants, linearly interpolated onto the fine grid (the
model's own assumption is linear interpolation between fine samples; the coarse
interpolation is an approximation, exact for steady motion).  Before the first
control instant the history is taken as steady (constant ``z``).

Observer (``LQGController``, ``obs="surface"``)
----------------------------------------------
The same gain on the estimate of a Kalman filter (``control.dlqe`` on the reduced
lifted model; the DARE's prior covariance ``P`` gives the *current* filter gain
``M = P C^T (C P C^T + Rn)^-1``, so the control at ``t_k`` uses ``y_k``) from the
surface signals of :data:`agents.base.SURFACE_SIGNALS` the model has: table speed
``w_rt``, pipe torque at the table, table-motor current ``I_m``, hook load, drum
speed ``w_dw``, block velocity ``v_top`` and drawworks current ``I`` (block
*position* is dropped: it sees the quotiented translation; motor torque is
``K_mo n_o I_m``, redundant).  Noise covariances (per control sample, the env
itself is noise-free; these are tuning):

* process noise ``w_k`` (held over the sample, lifted like an input): voltage
  disturbances of std 1 % of the nominal voltages, and bit-force disturbances
  (WOB and TOB, the unmodelled rock/stick-slip nonlinearity) of std
  ``force_frac`` = 10 % of ``WOB_op`` and ``TOB_op``;
* measurement noise ``v_k``, std: ``w_rt`` 0.5 % of ``w_op``; surface torque 1 % of
  ``TOB_op``; ``I_m`` 0.5 % of ``I_m,op``; hook load 0.5 % of ``WOB_op``; ``w_dw`` 1 %
  of its operating value; ``v_top`` 2 % of ``v_op``; ``I`` 1 % of ``|I_op|``;
* offset-free estimation: the state is augmented with one random-walk offset per
  measured signal (step std ``bias_frac`` = 5 % of that signal's noise std), so a
  slow model/measurement offset (e.g. the line payout the frozen-line model
  ignores) is not read as a state deviation -- without it a steady 2.5 um/s
  block-velocity offset alone moved the estimated command by ~15 V.

``closed_loop_eigenvalues(ctrl)`` returns the discrete closed-loop eigenvalues on
the reduced lifted model (for LQG, the regulator's and the estimator's, which by
separation are the closed loop's) and their magnitudes: stable if all ``|lam| < 1``.

What it does on the nonlinear rig (60 s episodes, seed 0, ``agents.runner``)
---------------------------------------------------------------------------
The linear closed loop is stable (``max |lam|`` 0.9908 for the LQR, the slowest
closed-loop pole ``-0.19 + 16.0i`` 1/s; 0.9979 with the LQG's estimator), but:

* default scenario (120 rpm, 7 mm/s, 100 %/100 %, steady start = fully developed
  stick-slip): the LQR is **much worse than open loop** (SI_bha 20.9 vs 0.84, the
  bit off bottom 38 % of the time): the stick-slip state is far outside the region
  where the linearisation holds, and the gains needed to stabilise the axial
  3.95 Hz mode through the surface voltages are huge (~1e6-1e7 V per metre of
  axial state), so the commands saturate at the box edges.  The LQG does not
  recover either (SI 1.05, stick 11 %).
* the same scenario started **on the equilibrium** (small perturbation): the LQR
  holds the linearly unstable steady drilling (SI 0.0064, SSI 1e-4) where open
  loop falls into stick-slip (SI 0.82): the design is right where the
  linearisation is.  The surface-only LQG does not (SI 1.01), although it is
  stable on the linear model and its measurements match the model's outputs of
  the true state exactly: the BHA/bit axial mode is seen only weakly through the
  string and the drill line, and the estimate is not robust to the remaining
  linear-vs-nonlinear mismatch (``drill_env.linear`` reports ~20 % agreement of
  growth rates).  Adding a downhole BHA-velocity measurement to the same filter
  (a diagnostic, not a mode offered here) holds it (SI 0.005).
* a stable point (0.4 %/100 %): both keep the rig there (SI 0.0065 / 0.0066 vs
  0.0093 open loop).
"""

from __future__ import annotations

import dataclasses
from collections import deque

import numpy as np

from drill_env import dynamics as dyn
from drill_env import linear
from drill_env.params import P_J, P_K, P_MBIT

from .base import Controller

__all__ = ["LQRController", "LQGController", "LQRDesign", "design_lqr",
           "closed_loop_eigenvalues"]

SUBSTEPS = 16
#: surface signals the Kalman filter reads (names in ``info["signals"]``)
KF_SIGNALS = ("w_rt", "surface_torque", "I_m", "hook_load", "w_dw", "v_top", "I")


def _quotient_maps(Nv: np.ndarray):
    """``V`` (reduced -> full) and ``Lv`` (full -> reduced) of
    :func:`drill_env.linear._quotient` for the symmetry subspace ``Nv``."""
    Q, _ = np.linalg.qr(Nv, mode="complete")
    m = Nv.shape[1]
    V = Q[:, m:]
    Tinv = np.linalg.inv(np.hstack([V, Nv]))
    return V, Tinv[:-m]


@dataclasses.dataclass
class LQRDesign:
    """Everything one scenario's design needs (see the module docstring)."""

    model: linear.LinearModel
    sys: object  # reduced lifted control.StateSpace
    A: np.ndarray
    B: np.ndarray  # voltage columns only
    V: np.ndarray
    Lv: np.ndarray
    Nh: int
    h: float
    K: np.ndarray  # (2, nq) gain on q
    Kx: np.ndarray  # (2, 14 + Nh) gain on the full lifted deviation
    Q: np.ndarray
    R: np.ndarray
    eig_cl: np.ndarray
    Gd: np.ndarray  # lifted disturbance input (reduced), for the Kalman filter


def design_lqr(sc, Ts: float, alpha: float = 0.5, dev_frac: float = 0.1,
               u_frac: float = 0.1, rho: float = 1.0) -> LQRDesign:
    """Discrete LQR on the reduced lifted model of scenario ``sc`` at period ``Ts``."""
    import control

    model = linear.linearize(sc, kmr_law="semi_active")
    pa = sc.params.to_array()
    # extended inputs: voltages, then bit-force disturbances (WOB on v_bit, TOB on w)
    Bx = np.zeros((model.n, 4))
    Bx[:, :2] = model.B[:, :2]
    Bx[dyn.V_BIT, 2] = -1.0 / pa[P_MBIT]
    Bx[dyn.W, 3] = -1.0 / pa[P_J]
    mx = dataclasses.replace(model, B=Bx, D=np.zeros((model.C.shape[0], 4)),
                             input_names=("V_CD", "V_c", "dWOB", "dTOB"), _cache={})
    sysx = mx.lifted(Ts, substeps=SUBSTEPS, reduced=True)
    full = mx.lifted(Ts, substeps=SUBSTEPS, reduced=False)
    Nh = full.nstates - model.n
    Nv = np.vstack([model.sym_vectors, np.tile(model.c @ model.sym_vectors, (Nh, 1))])
    V, Lv = _quotient_maps(Nv)
    A = np.asarray(sysx.A)
    B = np.asarray(sysx.B)[:, :2]
    Gd = np.asarray(sysx.B)
    if not np.allclose(Lv @ np.asarray(full.A) @ V, A, rtol=1e-8, atol=1e-8 * np.abs(A).max()):
        raise RuntimeError("reduced coordinates do not match drill_env.linear's quotient")
    names = list(sysx.output_labels)
    C = np.asarray(sysx.C)
    Cw, Cva = C[names.index("w")], C[names.index("v_a")]
    wd, vd = sc.wd, sc.vd
    Q = (alpha * np.outer(Cw, Cw) / (dev_frac * wd) ** 2
         + (1 - alpha) * np.outer(Cva, Cva) / (dev_frac * vd) ** 2)
    u_nom = model.u_eq
    R = rho * np.diag([1.0 / (u_frac * u_nom[0]) ** 2, 1.0 / (u_frac * u_nom[1]) ** 2])
    K, _, E = control.dlqr(A, B, Q, R)
    K = np.asarray(K)
    return LQRDesign(model=model, sys=sysx, A=A, B=B, V=V, Lv=Lv, Nh=Nh,
                     h=Ts / SUBSTEPS, K=K, Kx=K @ Lv, Q=Q, R=R, eig_cl=np.asarray(E), Gd=Gd)


class LQRController(Controller):
    """Discrete LQR (``control.dlqr``) on the reduced lifted linear model, full-state
    feedback rebuilt from the full measurements (module docstring: Q, R, clipping).

    Keyword arguments of :meth:`from_env`: ``alpha`` (0.5), ``dev_frac`` (0.1),
    ``u_frac`` (0.1), ``rho`` (1.0).
    """

    name = "lqr"
    obs_modes = ("full",)

    def __init__(self, env, obs_mode: str = "full", alpha: float = 0.5,
                 dev_frac: float = 0.1, u_frac: float = 0.1, rho: float = 1.0):
        super().__init__(env, obs_mode)
        self.tuning = dict(alpha=alpha, dev_frac=dev_frac, u_frac=u_frac, rho=rho)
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
            self._K = float(sc.params.to_array()[P_K])
            self._on_new_design()

    def _on_new_design(self):
        pass

    @property
    def K(self) -> np.ndarray:
        return self.design.K

    def reset(self, seed: int | None = None) -> None:
        self._ensure_design()
        if self.design is None:
            raise RuntimeError(f"{self.name}: reset the env before the controller")
        # the action box in physical units (the nominal voltages are the episode's)
        ones = np.ones(self.env.action_space.shape)
        self._lo = self.env.action_to_physical(-ones)
        self._hi = self.env.action_to_physical(ones)
        self._zbuf: deque = deque(maxlen=int(np.ceil(self.design.Nh * self.design.h
                                                     / self.control_dt)) + 3)

    # -- state reconstruction -----------------------------------------------------------
    def physical_deviation(self, m: dict) -> np.ndarray:
        """The 14 physical deviations from the full measurements (drift-free frame)."""
        d = self.design
        md = d.model
        y = md.y_eq
        op = md.op
        x = np.zeros(md.n)
        x[dyn.I_DW] = m["I"] - y[dyn.I_DW]
        x[dyn.W_DW] = m["w_dw"] - y[dyn.W_DW]
        for i, k in ((dyn.X_TOP, "x_top"), (dyn.V_TOP, "v_top"), (dyn.X_A, "x_a"),
                     (dyn.V_A, "v_a"), (dyn.X_BIT, "x_bit"), (dyn.V_BIT, "v_bit"),
                     (dyn.TH, "th"), (dyn.W, "w"), (dyn.W_RT, "w_rt"), (dyn.I_RT, "I_m")):
            x[i] = m[k] - y[i]
        x[dyn.TH_RT] = x[dyn.TH] + (m["surface_torque"] - op.surface_torque) / self._K
        ih = linear.OUTPUT_NAMES.index("hook_load")
        dFdx, dFdth = md.C[ih, dyn.X_TOP], md.C[ih, dyn.TH_DW]
        x[dyn.TH_DW] = (m["hook_load"] - op.hook_load - dFdx * x[dyn.X_TOP]) / dFdth
        return x

    def lifted_deviation(self, m: dict) -> np.ndarray:
        """Full lifted deviation ``(x, z_{j-1} .. z_{j-Nh})`` from the measurements and
        the buffer of past ``z`` at the control instants (interpolated on the fine grid)."""
        d = self.design
        x = self.physical_deviation(m)
        z = float(d.model.c @ x)
        t = float(m["t"])
        self._zbuf.append((t, z))
        ts = np.array([s[0] for s in self._zbuf])
        zs = np.array([s[1] for s in self._zbuf])
        tq = t - d.h * np.arange(1, d.Nh + 1)
        # before the first sample: steady (constant) history
        zd = np.interp(tq, ts, zs, left=zs[0])
        return np.concatenate([x, zd])

    # -- commands -----------------------------------------------------------------------
    def command(self, q: np.ndarray) -> np.ndarray:
        """Action for the reduced state deviation ``q``: voltages ``u_nom - K q``
        clipped to the box; the absorber at the start setting, clipped to the device."""
        d = self.design
        u_nom = d.model.u_eq
        dv = -d.K @ q
        v_cd = float(np.clip(u_nom[0] + dv[0], self._lo["v_cd"], self._hi["v_cd"]))
        v_c = float(np.clip(u_nom[1] + dv[1], self._lo["v_c"], self._hi["v_c"]))
        self.last_u = np.array([v_cd, v_c])
        kw = {"v_cd": v_cd, "v_c": v_c}
        if self.action_set == "full":
            kw["k_mr"] = float(np.clip(self.scenario.k_mr, self._lo["k_mr"], self._hi["k_mr"]))
            kw["c_mr"] = float(np.clip(self.scenario.c_mr, self._lo["c_mr"], self._hi["c_mr"]))
        return self.action(**kw)

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        m = self.measure(info)
        xl = self.lifted_deviation(m)
        return self.command(self.design.Lv @ xl)


class LQGController(LQRController):
    """The LQR gain on a Kalman-filter estimate (``control.dlqe``) from surface
    signals only (module docstring: noise covariances).

    Extra keyword arguments: ``force_frac`` (0.1, bit-force process noise std
    relative to ``WOB_op``/``TOB_op``), ``volt_frac`` (0.01), ``meas_scale`` (1.0,
    multiplies every measurement noise std), ``bias_frac`` (0.05, random-walk
    step std of the measurement offsets relative to the noise std; 0: no offset
    states).
    """

    name = "lqg"
    obs_modes = ("surface",)
    #: the signals the Kalman filter reads
    kf_signals = KF_SIGNALS

    def __init__(self, env, obs_mode: str = "surface", force_frac: float = 0.1,
                 volt_frac: float = 0.01, meas_scale: float = 1.0, bias_frac: float = 0.05,
                 **kw):
        self.noise = dict(force_frac=force_frac, volt_frac=volt_frac, meas_scale=meas_scale,
                          bias_frac=bias_frac)
        self._kf: dict = {}
        super().__init__(env, obs_mode, **kw)

    def _on_new_design(self):
        import control

        if self._key in self._kf:
            self.kf = self._kf[self._key]
            return
        d = self.design
        md, op = d.model, d.model.op
        y = md.y_eq
        nz = self.noise
        # measurement rows on the full physical state, mapped to q
        n = md.n
        y0, std = [], []
        Cfull = np.zeros((len(self.kf_signals), n + d.Nh))
        names = list(linear.OUTPUT_NAMES)
        spec = {"w_rt": (y[dyn.W_RT], 0.005 * op.w),
                "surface_torque": (op.surface_torque, 0.01 * op.tob),
                "I_m": (y[dyn.I_RT], 0.005 * abs(op.I_m)),
                "hook_load": (op.hook_load, 0.005 * op.wob),
                "w_dw": (y[dyn.W_DW], 0.01 * abs(y[dyn.W_DW])),
                "v_top": (y[dyn.V_TOP], 0.02 * op.v),
                "I": (y[dyn.I_DW], 0.01 * abs(op.I)),
                # downhole (not used in surface mode; for diagnostics with obs="full")
                "w": (y[dyn.W], 0.005 * op.w), "v_a": (y[dyn.V_A], 0.02 * op.v),
                "v_bit": (y[dyn.V_BIT], 0.02 * op.v)}
        sigs = self.kf_signals
        for k, s in enumerate(sigs):
            if s == "I":
                Cfull[k, dyn.I_DW] = 1.0
            else:
                Cfull[k, :n] = md.C[names.index(s)]
            y0.append(spec[s][0])
            std.append(spec[s][1] * nz["meas_scale"])
        Cq = Cfull @ d.V
        nq, ny = d.A.shape[0], len(sigs)
        u_nom = md.u_eq
        QN = np.diag([(nz["volt_frac"] * u_nom[0]) ** 2, (nz["volt_frac"] * u_nom[1]) ** 2,
                      (nz["force_frac"] * op.wob) ** 2, (nz["force_frac"] * op.tob) ** 2])
        RN = np.diag(np.square(std))
        W = d.Gd @ QN @ d.Gd.T
        W = 0.5 * (W + W.T)  # lifted process-noise covariance (symmetrised)
        # augmented with one random-walk offset per measured signal (offset-free
        # estimation: a slow model/measurement offset must not read as a state)
        nb = ny if nz["bias_frac"] > 0 else 0
        Aa = np.eye(nq + nb)
        Aa[:nq, :nq] = d.A
        Ca = np.hstack([Cq, np.eye(ny)[:, :nb]])
        Wa = np.zeros((nq + nb, nq + nb))
        Wa[:nq, :nq] = W
        Wa[nq:, nq:] = np.diag(np.square(nz["bias_frac"] * np.array(std)))[:nb, :nb]
        L, P, E = control.dlqe(Aa, np.eye(nq + nb), Ca, Wa, RN)
        P = np.asarray(P)
        S = Ca @ P @ Ca.T + RN
        M = np.linalg.solve(S, Ca @ P).T  # current-estimate gain, Aa M = L
        self.kf = dict(C=Ca, Cq=Cq, A=Aa, nq=nq, y0=np.array(y0), M=M, L=np.asarray(L), P=P,
                       QN=QN, RN=RN, W=Wa, eig_est=np.asarray(E), signals=sigs,
                       std=np.array(std))
        self._kf[self._key] = self.kf

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._xpred = np.zeros(self.kf["A"].shape[0])

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        m = self.measure(info)
        kf, d = self.kf, self.design
        ym = np.array([m[s] for s in kf["signals"]]) - kf["y0"]
        xh = self._xpred + kf["M"] @ (ym - kf["C"] @ self._xpred)
        nq = kf["nq"]
        a = self.command(xh[:nq])
        du = self.last_u - d.model.u_eq[:2]  # the voltages actually applied (clipped)
        self._xpred = kf["A"] @ xh
        self._xpred[:nq] += d.B @ du
        self.estimate = xh
        return a


def closed_loop_eigenvalues(ctrl) -> tuple[np.ndarray, np.ndarray]:
    """Discrete closed-loop eigenvalues of ``ctrl`` (an :class:`LQRController` or
    :class:`LQGController`) on the reduced lifted linear model at its control period,
    and their magnitudes (stable iff all ``< 1``).  For LQG: the regulator's
    ``eig(A - B K)`` and the estimator's ``eig(A - L C)`` (separation principle)."""
    d = ctrl.design
    lam = np.linalg.eigvals(d.A - d.B @ d.K)
    if isinstance(ctrl, LQGController):
        kf = ctrl.kf
        lam = np.concatenate([lam, np.linalg.eigvals(kf["A"] - kf["L"] @ kf["C"])])
    lam = lam[np.argsort(-np.abs(lam))]
    return lam, np.abs(lam)
