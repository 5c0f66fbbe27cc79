"""The linearised rig: steady drilling (phase II) as a linear delay system, its
delay-free representations and its characteristic roots.

:func:`linearize` gives a :class:`LinearModel` ``dx/dt = A0 x + A1 x(t - tau) + B u`` in
a co-moving frame (only ``z = delta x_bit - (V/Omega) delta th`` is delayed);
:meth:`LinearModel.pade` and :meth:`LinearModel.lifted` are ``control.StateSpace``
representations; :func:`rightmost_roots`, :func:`stability_map` and :func:`absorber_map`
find the characteristic roots.  The derivation, the choices and what the analysis
finds are on the documentation page "Linear analysis" (``docs/linear-analysis.md``,
``docs/notes/linear.rst``).

States (SI, co-moving deviations): :data:`drill_env.sim.dynamics.STATE_NAMES`.
Inputs ``u = (delta V_CD [V], delta V_c [V], delta K_mr [N/m], delta C_mr [N s/m])``.
Outputs: :data:`OUTPUT_NAMES` (rad/s, m/s, N, N m, m, A).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from ..sim import dynamics as dyn
from ..sim.bitrock import F_DTOB_DD, F_DTOB_DV, F_DTOB_DW, F_DWOB_DD, F_DWOB_DV, F_PHASE, NF
from ..sim.params import P_J, P_K, P_KMO, P_MBIT, P_MA, P_N, P_NO, P_RIGID
from ..sim.simulator import Scenario, equilibrium_state, operating_point

__all__ = ["LinearModel", "linearize", "rightmost_roots", "count_roots", "is_stable",
           "stability_margin", "stability_map", "absorber_map", "RootResult",
           "OUTPUT_NAMES", "INPUT_NAMES", "STATE_NAMES", "StructuralModesWarning", "minreal"]

STATE_NAMES = dyn.STATE_NAMES
INPUT_NAMES = ("V_CD", "V_c", "K_mr", "C_mr")
#: Outputs of the linear model (co-moving deviations, SI).  ``x_top`` is the block
#: position relative to the nominal feed, ``motor_torque`` ``K_mo n_o I_m``.
OUTPUT_NAMES = ("w", "w_rt", "v_bit", "v_a", "v_top", "wob", "tob", "doc", "hook_load",
                "surface_torque", "motor_torque", "w_dw", "I_m", "x_top")


class StructuralModesWarning(RuntimeWarning):
    """A delay-free model kept the structural rigid-body modes (``reduced=False``):
    its ``A`` is singular (eigenvalues 0 / 1 up to rounding), so ``control.dcgain``,
    ``minreal`` and ``lqr`` on it are wrong or fail.  Silence it with
    ``warnings.filterwarnings("ignore", category=StructuralModesWarning)``."""


def _slycot_available() -> bool:
    try:
        import slycot  # noqa: F401
    except ImportError:
        return False
    return True


def minreal(sys, tol: float | None = None, method: str | None = None):
    """Minimal realisation of a ``control.StateSpace`` (continuous or discrete).

    ``method="slycot"``: ``control.minreal`` (SLICOT ``TB01PD``; needs slycot: ``pip
    install -e ".[control]"``); ``"numpy"``: an orthogonal staircase here (no
    slycot): after a diagonal balancing of ``A``, the controllable subspace by block
    Krylov iteration with SVD rank decisions (a direction counts when its part
    orthogonal to the basis exceeds ``tol * ||A||``), then the observable part of
    that (the same on ``A^T, C^T``); the reduced matrices are the orthogonal
    projections.  Default: slycot when importable, else ``"numpy"``.  ``tol``
    default ``1e-9`` (numpy) / slycot's.  Signal names are kept; states are
    renamed ``m0 ...``.
    """
    import control

    if method is None:
        method = "slycot" if _slycot_available() else "numpy"
    if method == "slycot":
        return control.minreal(sys, tol=tol, verbose=False)
    if method != "numpy":
        raise ValueError(f"method must be 'slycot', 'numpy' or None, got {method!r}")
    tol = 1e-9 if tol is None else float(tol)
    A, B, C, D = (np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    if n == 0:
        return sys
    _, (sc, _) = sla.matrix_balance(A, permute=False, separate=True)
    Ab = A / sc[:, None] * sc[None, :]
    Bb, Cb = B / sc[:, None], C * sc[None, :]
    thr = tol * max(np.linalg.norm(Ab, 2), np.finfo(float).tiny)

    def reach(A_, B_):
        """Orthonormal basis of the reachable subspace of ``(A_, B_)``."""
        nb = max(np.linalg.norm(B_, 2), np.finfo(float).tiny)
        Q = np.zeros((A_.shape[0], 0))
        W = B_ / nb * np.linalg.norm(A_, 2) if nb > 0 else B_
        while True:
            for _ in range(2):  # re-orthogonalised Gram-Schmidt
                W = W - Q @ (Q.T @ W)
            if W.size == 0:
                return Q
            U, sv, _ = np.linalg.svd(W, full_matrices=False)
            new = U[:, sv > thr]
            if new.shape[1] == 0 or Q.shape[1] >= A_.shape[0]:
                return Q
            Q = np.hstack([Q, new])[:, :A_.shape[0]]
            W = A_ @ new

    Vc = reach(Ab, Bb)
    Ac, Bc, Cc = Vc.T @ Ab @ Vc, Vc.T @ Bb, Cb @ Vc
    Vo = reach(Ac.T, Cc.T)
    Am, Bm, Cm = Vo.T @ Ac @ Vo, Vo.T @ Bc, Cc @ Vo
    kw = {"inputs": sys.input_labels, "outputs": sys.output_labels,
          "states": [f"m{k}" for k in range(Am.shape[0])]}
    if sys.isdtime(strict=True):
        return control.ss(Am, Bm, Cm, D, sys.dt, **kw)
    return control.ss(Am, Bm, Cm, D, **kw)


def _as_model(obj, **kw) -> "LinearModel":
    if isinstance(obj, LinearModel):
        return obj
    if isinstance(obj, Scenario):
        return linearize(obj, **kw)
    raise TypeError(f"expected a Scenario or a LinearModel, got {type(obj).__name__}")


@dataclass
class LinearModel:
    """The linearised steady drilling of one scenario (see the module docstring).

    Attributes
    ----------
    scenario : Scenario
    op : OperatingPoint
        The analytic steady drilling solution linearised about.
    tau : float
        Regenerative delay ``2 pi / (n Omega)`` [s].
    A0, A1 : ndarray (14, 14)
        Undelayed and delayed state matrices [1/s and mixed SI]; ``A1 = outer(b1, c)``.
    B : ndarray (14, 4)
        Input matrix for ``(dV_CD, dV_c, dK_mr, dC_mr)``.
    C, C1 : ndarray (ny, 14)
        Undelayed and delayed output matrices; ``C1 = outer(cd, c)``.
    D : ndarray (ny, 4)
        Feedthrough (zero: no output depends on the inputs directly).
    b1, c, cd : ndarray
        The rank-one factors: ``z = c @ x`` [m] is the delayed signal, ``b1`` its
        state gain [per m], ``cd`` its output gain.
    y_eq : ndarray (14,)
        The equilibrium state at ``t = 0`` (``equilibrium_state(sc).y``).
    u_eq : ndarray (4,)
        The nominal inputs ``(V_CD, V_c, K_mr, C_mr)``.
    sym_vectors : ndarray (14, n_sym)
        Null vectors of ``A0 + A1`` and of ``C + C1`` (all outputs but ``x_top``,
        which sees the translation): the rotation (bit and table angle together)
        and the translation (top, BHA, bit and drum together); with the bit rigid
        on the BHA also the bit's copied states ``e_x_bit``, ``e_v_bit``.
    residual : ndarray (14,)
        ``rhs_core`` at the equilibrium minus the steady drift (a check: ~1e-10).
    """

    scenario: Scenario
    op: object
    tau: float
    A0: np.ndarray
    A1: np.ndarray
    B: np.ndarray
    C: np.ndarray
    C1: np.ndarray
    D: np.ndarray
    b1: np.ndarray
    c: np.ndarray
    cd: np.ndarray
    y_eq: np.ndarray
    u_eq: np.ndarray
    sym_vectors: np.ndarray
    residual: np.ndarray
    kmr_law: str = "semi_active"
    freeze_line: bool = True
    state_names: tuple = STATE_NAMES
    input_names: tuple = INPUT_NAMES
    output_names: tuple = OUTPUT_NAMES
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def n(self) -> int:
        return self.A0.shape[0]

    @property
    def n_sym(self) -> int:
        """Number of structural zero roots (symmetries) removed by the stability analysis."""
        return self.sym_vectors.shape[1]

    # -- characteristic equation --------------------------------------------------
    def _balanced(self):
        """Diagonal similarity ``T`` balancing ``A0 + A1`` and the balanced factors
        ``(A0b, b1b, cb)``, ``A0b = T^-1 A0 T`` (determinants and roots unchanged)."""
        if "bal" not in self._cache:
            _, (scale, _) = sla.matrix_balance(self.A0 + self.A1, permute=False,
                                               separate=True)
            A0b = self.A0 / scale[:, None] * scale[None, :]
            self._cache["bal"] = (scale, A0b, self.b1 / scale, self.c * scale)
        return self._cache["bal"]

    def _modal(self):
        """Eigenvalues of ``A0`` and the residues of ``G0(s) = c^T (sI - A0)^-1 b1``."""
        if "modal" not in self._cache:
            _, A0b, b1b, cb = self._balanced()
            lam, V = np.linalg.eig(A0b)
            cond = np.linalg.cond(V)
            W = np.linalg.solve(V, np.eye(self.n))
            r = (cb @ V) * (W @ b1b)
            self._cache["modal"] = (lam, r, cond)
        return self._cache["modal"]

    def char_matrix(self, s) -> np.ndarray:
        """``M(s) = s I - A0 - A1 e^{-s tau}`` for a scalar or an array of ``s`` [1/s]
        (shape ``s.shape + (14, 14)``); the roots are the ``s`` with ``det M = 0``."""
        s = np.asarray(s, dtype=complex)
        E = np.exp(-s * self.tau)[..., None, None]
        return s[..., None, None] * np.eye(self.n) - self.A0 - self.A1 * E

    def char_logdet(self, s) -> np.ndarray:
        """Complex ``log det M(s)`` (balanced evaluation; the imaginary part is the
        argument modulo 2 pi)."""
        _, A0b, b1b, cb = self._balanced()
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        out = np.empty(s.shape, dtype=complex)
        flat = s.ravel()
        res = out.ravel()
        I = np.eye(self.n)
        A1b = np.outer(b1b, cb)
        for k0 in range(0, flat.size, 4096):
            ss = flat[k0:k0 + 4096]
            M = ss[:, None, None] * I - A0b - A1b * np.exp(-ss * self.tau)[:, None, None]
            sign, logabs = np.linalg.slogdet(M)
            res[k0:k0 + 4096] = logabs + 1j * np.angle(sign)
        return out

    def transfer(self, s) -> np.ndarray:
        """Exact transfer matrix of the delay system at complex frequency ``s`` [1/s]:
        ``H(s) = (C + C1 e^{-s tau}) M(s)^-1 B + D`` (outputs x inputs; e.g. for
        loop shaping and PID tuning on the true delayed plant)."""
        s = complex(s)
        M = self.char_matrix(s)
        return (self.C + self.C1 * np.exp(-s * self.tau)) @ np.linalg.solve(M, self.B) + self.D

    def loop_gain(self, s) -> np.ndarray:
        """``L(s) = -e^{-s tau} c^T (s I - A0)^-1 b1``: ``det M(s) = det(sI - A0) (1 + L(s))``
        (the regenerative loop around the scalar delay; Nyquist point -1)."""
        lam, r, _ = self._modal()
        s = np.asarray(s, dtype=complex)
        G0 = np.sum(r / (s[..., None] - lam), axis=-1)
        return -np.exp(-s * self.tau) * G0

    def static_gain(self) -> np.ndarray:
        """DC gain of the delay system (outputs but ``x_top`` x inputs), from ``A0``,
        ``A1``, ``B``, ``C``, ``C1`` directly (no Padé, no lifting, no quotient).

        A constant input step ``u`` ends on a steady motion ``x(t) = x0 + g t`` that
        drifts along the symmetries, ``g = N gamma`` (``N = sym_vectors``: a change of
        ``V_CD`` changes the speed, so the angles drift; of ``V_c`` the feed, so the
        depth).  Substituting into ``x' = A0 x + A1 x(t - tau) + B u`` with
        ``(A0 + A1) N = 0``::

            (A0 + A1) x0 - (I + tau A1) N gamma = -B u,    N^T x0 = 0 (gauge)

        and ``y = (C + C1) x0 - tau C1 N gamma + D u`` (``(C + C1) N = 0`` for every
        output but ``x_top``, which drifts: infinite gain).  Rows: the outputs of the
        reduced models (``pade()``, ``lifted()``), whose ``control.dcgain`` equals it.
        """
        n, m = self.n, self.n_sym
        Nv = self.sym_vectors
        As = self.A0 + self.A1
        M = np.zeros((n + m, n + m))
        M[:n, :n] = As
        M[:n, n:] = -(np.eye(n) + self.tau * self.A1) @ Nv
        M[n:, :n] = Nv.T
        rhs = np.zeros((n + m, self.B.shape[1]))
        rhs[:n] = -self.B
        # balance the bordered system (mixed units: rad, m, N, A)
        _, (sc, _) = sla.matrix_balance(M, permute=False, separate=True)
        sol = np.linalg.solve(M / sc[:, None] * sc[None, :], rhs / sc[:, None]) * sc[:, None]
        x0, gamma = sol[:n], sol[n:]
        Y = (self.C + self.C1) @ x0 - self.tau * self.C1 @ Nv @ gamma + self.D
        keep = [k for k, name in enumerate(self.output_names) if name != "x_top"]
        return Y[keep]

    # -- delay-free representations -------------------------------------------------
    def _names(self, extra):
        return list(self.state_names) + list(extra)

    def pade(self, order: int = 6, sections: int = 1, reduced: bool = True):
        """Delay-free continuous model with the delay of ``z`` replaced by Padé.

        Parameters
        ----------
        order : int
            Order of ``control.pade(tau / sections, order)``.
        sections : int
            Cascade of ``sections`` equal Padé blocks (each of delay ``tau/sections``);
            ``order * sections`` delay states.  High single-block orders are
            ill-conditioned (``control.pade`` builds polynomial coefficients);
            cascading keeps large total orders usable.
        reduced : bool
            Default ``True``: quotient out the ``n_sym`` structural zero modes (see
            :func:`_quotient`): the rotation is unobservable from every output; the
            translation only from all but ``x_top`` (the block position), which the
            reduced model therefore drops.  The reduced model has no eigenvalue at
            0, so ``control.dcgain``, ``control.poles``, ``control.lqr`` and
            :func:`minreal` work on it and are right (its DC gain is
            :meth:`static_gain`; ``control.lqr``'s slycot backend, when slycot is
            installed, returns a non-stabilising gain on this stiff, mixed-unit
            realisation: pass ``method="scipy"``).  ``False`` keeps the 14 physical states (e.g. to
            start from a physical deviation); the rigid-body modes are then
            eigenvalues at 0 up to rounding (~1e-15), ``A`` is singular and
            ``control.dcgain`` fails or returns finite wrong numbers: a
            :class:`StructuralModesWarning` says so.

        Returns
        -------
        control.StateSpace
            States: reduced coordinates ``q0 ...``, or (``reduced=False``) the 14
            physical states then the Padé states ``pade0 ...``; inputs
            :data:`INPUT_NAMES`, outputs :data:`OUTPUT_NAMES` (without ``x_top``
            when reduced).  The Padé approximant is exact at ``s = 0`` (DC gain 1,
            ramps delayed exactly), so the symmetries survive as zero eigenvalues
            (unless ``reduced``) and the reduced DC gain is the delay system's.
        """
        import control

        order, sections = int(order), int(sections)
        if order < 1 or sections < 1:
            raise ValueError("order and sections must be >= 1")
        num, den = control.pade(self.tau / sections, order)
        blk = control.tf2ss(control.tf(num, den))
        Ab, Bb, Cb, Db = (np.asarray(m, dtype=float) for m in (blk.A, blk.B, blk.C, blk.D))
        # cascade of identical blocks: z -> blk -> blk -> ... -> zd
        m = Ab.shape[0]
        npd = m * sections
        Ap = np.zeros((npd, npd))
        Bp = np.zeros((npd, 1))
        Cp = np.zeros((1, npd))
        Dp = np.array([[1.0]])
        for k in range(sections):
            sl = slice(k * m, (k + 1) * m)
            Ap[sl, sl] = Ab
            # input of block k: Cp_prev xi + Dp_prev z
            Ap[sl, :] += Bb @ Cp
            Bp[sl] = Bb @ Dp
            Cp = Db @ Cp
            Cp[:, sl] += Cb
            Dp = Db @ Dp
        n = self.n
        b1 = self.b1[:, None]
        c = self.c[None, :]
        cd = self.cd[:, None]
        A = np.block([[self.A0 + b1 @ Dp @ c, b1 @ Cp], [Bp @ c, Ap]])
        B = np.vstack([self.B, np.zeros((npd, self.B.shape[1]))])
        C = np.hstack([self.C + cd @ Dp @ c, cd @ Cp])
        D = self.D.copy()
        names = self._names(f"pade{k}" for k in range(npd))
        outputs = list(self.output_names)
        if reduced:
            xi = -np.linalg.solve(Ap, Bp @ (self.c @ self.sym_vectors)[None, :])
            N = np.vstack([self.sym_vectors, xi])
            A, B, C, D, outputs = self._reduce(A, B, C, D, N, discrete=False)
            names = [f"q{k}" for k in range(A.shape[0])]
        else:
            self._warn_structural("pade", "0")
        return control.ss(A, B, C, D, inputs=list(self.input_names), outputs=outputs,
                          states=names)

    def _warn_structural(self, what, where):
        warnings.warn(f"{what}(reduced=False) keeps the {self.n_sym} structural rigid-body "
                      f"modes (eigenvalues at {where} up to rounding, singular for "
                      f"dcgain): control.dcgain/minreal/lqr on it are wrong or fail; "
                      f"use reduced=True (the default) for them", StructuralModesWarning,
                      stacklevel=3)

    def _reduce(self, A, B, C, D, N, discrete):
        """Quotient by the symmetry subspace; outputs that see it (``x_top``, the block
        position, sees the translation) are dropped."""
        keep = [k for k, name in enumerate(self.output_names) if name != "x_top"]
        C, D = C[keep], D[keep]
        A, B, C, _ = _quotient(A, B, C, N, discrete=discrete)
        return A, B, C, D, [self.output_names[k] for k in keep]

    def lifted(self, Ts: float | None = None, N: int | None = None, substeps: int = 1,
               reduced: bool = True):
        """Discrete-time (sampled-data) model whose state carries the delayed samples.

        Parameters
        ----------
        Ts : float, optional
            Sample time [s]; the internal step ``h = Ts / substeps`` must satisfy
            ``0 < h <= tau``.  Default ``tau / N``.
        N : int, optional
            Samples per delay when ``Ts`` is not given (default 32).
        substeps : int
            Internal steps per sample (inputs held over the whole sample): the
            delayed signal is stored on the finer grid ``h``, so a coarse control
            period (e.g. the env's 0.05 s) keeps the accuracy of the fine step.
        reduced : bool
            Default ``True``: quotient out the structural eigenvalues at 1 (see
            :meth:`pade`; ``x_top`` dropped, states ``q0 ...``), so that
            ``control.dcgain`` (at ``z = 1``), ``dlqr`` and :func:`minreal` are
            right.  ``False``: the physical state below (for
            :meth:`to_lifted_state`), with a :class:`StructuralModesWarning`.

        Returns
        -------
        control.StateSpace
            ``dt = Ts``.  State ``(x_k, z_{j-1}, ..., z_{j-Nh})`` with ``z_j = c^T x(j h)``
            [m] the delayed signal's samples on the internal grid (``j = k substeps``),
            ``Nh = floor(tau/h)`` (+1 when ``tau/h`` is fractional); inputs held (ZOH)
            over each sample; outputs ``y_k = C x_k + cd z(k Ts - tau) + D u_k``.

        Notes
        -----
        What "exact" means here: writing ``tau = (Nd + alpha) h`` (``Nd`` integer,
        ``0 <= alpha < 1``), each internal step integrates ``dx/dt = A0 x + b1 zd(t) +
        B u`` exactly (matrix exponentials, Van Loan), with the delayed signal ``zd(t)
        = z(t - tau)`` on the step taken as the **piecewise-linear interpolation of
        the stored samples** of ``z`` (two linear pieces when ``alpha > 0``: the
        fractional delay is handled by the interpolation, not by rounding ``tau``).
        The lifting is therefore exact for ZOH inputs whenever ``z`` is linear between
        samples (in particular for steady states and ramps, so the structural modes
        stay exactly at 1), and otherwise carries an ``O(h^2)`` interpolation error of
        the delayed signal only: the discrete eigenvalues converge to ``exp(s Ts)`` of
        the delay system's roots at second order in ``h``, for roots with ``|s| h <<
        1`` (measured: 3e-3 1/s at ``h = tau/128`` on the rigid case's 3.95 Hz root).
        Faster roots (the bit chatter at ``omega tau ~ 100``) need ``h`` well below
        ``1/omega``; the undelayed fast dynamics (the 1.3 kHz bit-on-absorber mode)
        are exact at any ``h``.
        """
        import control

        tau = self.tau
        if Ts is None:
            N = 32 if N is None else int(N)
            if N < 1:
                raise ValueError("N must be >= 1")
            Ts = tau / N
        Ts = float(Ts)
        substeps = int(substeps)
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        h = Ts / substeps
        if not (0 < h <= tau * (1 + 1e-12)):
            raise ValueError(f"Ts / substeps must be in (0, tau = {tau:.6g}] s, got {h}")
        A, B, C, D, Nh = self._lift(h)
        if substeps > 1:
            Ak = np.eye(A.shape[0])
            Bk = np.zeros_like(B)
            for _ in range(substeps):
                Bk = A @ Bk + B
                Ak = A @ Ak
            A, B = Ak, Bk
        names = self._names(f"z[j-{j}]" for j in range(1, Nh + 1))
        outputs = list(self.output_names)
        if reduced:
            Nv = np.vstack([self.sym_vectors,
                            np.tile(self.c @ self.sym_vectors, (Nh, 1))])
            A, B, C, D, outputs = self._reduce(A, B, C, D, Nv, discrete=True)
            names = [f"q{k}" for k in range(A.shape[0])]
        else:
            self._warn_structural("lifted", "1")
        return control.ss(A, B, C, D, Ts, inputs=list(self.input_names), outputs=outputs,
                          states=names)

    def _lift(self, Ts):
        """The one-step lifted matrices at step ``Ts <= tau`` (see :meth:`lifted`)."""
        tau = self.tau
        ratio = tau / Ts
        Nd = int(math.floor(ratio + 1e-9))
        alpha = ratio - Nd
        if alpha < 1e-9:
            alpha = 0.0
        Nd = max(Nd, 1)
        Nh = Nd + (1 if alpha > 0 else 0)
        n, nu = self.n, self.B.shape[1]
        scale, A0b, b1b, _ = self._balanced()
        Bb = self.B / scale[:, None]

        def step(h):
            """Exact maps over a step of length h with zd = a + beta s and held u:
            x(h) = Phi x(0) + G0 a + G1 beta + Gu u (original coordinates)."""
            if h <= 0:
                return np.eye(n), np.zeros(n), np.zeros(n), np.zeros((n, nu))
            M = np.zeros((n + 2 + nu, n + 2 + nu))
            M[:n, :n] = A0b
            M[:n, n] = b1b
            M[n, n + 1] = 1.0
            M[:n, n + 2:] = Bb
            E = sla.expm(M * h)
            Phi = E[:n, :n] * scale[:, None] / scale[None, :]
            return (Phi, E[:n, n] * scale, E[:n, n + 1] * scale, E[:n, n + 2:] * scale[:, None])

        ns = n + Nh

        def zsel(j):
            """Row selecting z_{k-j} from the state (z_k = c^T x_k)."""
            r = np.zeros(ns)
            if j == 0:
                r[:n] = self.c
            else:
                r[n + j - 1] = 1.0
            return r

        h1, h2 = alpha * Ts, (1.0 - alpha) * Ts
        # piece 1 (length h1):
        #   zd = alpha z_{k-Nd-1} + (1-alpha) z_{k-Nd} + s (z_{k-Nd} - z_{k-Nd-1})/Ts
        # piece 2 (length h2): zd = z_{k-Nd} + s (z_{k-Nd+1} - z_{k-Nd})/Ts
        zN = zsel(Nd)
        zN1 = zsel(Nd + 1) if alpha > 0 else np.zeros(ns)
        zNm = zsel(Nd - 1)
        a1 = alpha * zN1 + (1 - alpha) * zN
        be1 = (zN - zN1) / Ts
        a2 = zN
        be2 = (zNm - zN) / Ts
        X0 = np.zeros((n, ns))
        X0[:, :n] = np.eye(n)
        P1, G01, G11, Gu1 = step(h1)
        P2, G02, G12, Gu2 = step(h2)
        Xm = P1 @ X0 + np.outer(G01, a1) + np.outer(G11, be1)
        Xn = P2 @ Xm + np.outer(G02, a2) + np.outer(G12, be2)
        Un = P2 @ Gu1 + Gu2
        A = np.zeros((ns, ns))
        A[:n] = Xn
        A[n] = zsel(0)  # z_k becomes z_{(k+1)-1}
        for j in range(1, Nh):
            A[n + j, n + j - 1] = 1.0
        B = np.zeros((ns, nu))
        B[:n] = Un
        zd0 = a1 if alpha > 0 else zN  # zd at t = k Ts
        C = np.zeros((self.C.shape[0], ns))
        C[:, :n] = self.C
        C += np.outer(self.cd, zd0)
        return A, B, C, self.D.copy(), Nh

    def to_lifted_state(self, x0: np.ndarray, sys, history: np.ndarray | None = None
                        ) -> np.ndarray:
        """Initial state of the non-reduced lifted model ``sys`` (``lifted(...,
        reduced=False)``) for the physical
        deviation ``x0`` [SI], with the delayed samples from ``history`` (default
        zero: the steady motion before ``t = 0``)."""
        out = np.zeros(sys.nstates)
        out[:self.n] = x0
        if history is not None:
            out[self.n:] = history
        return out


def _quotient(A, B, C, N, discrete):
    """Exact reduced realisation on the quotient by the invariant, unobservable
    subspace ``span N`` (``A N = 0`` continuous / ``A N = N`` discrete, ``C N = 0``).

    With ``[V N]`` invertible (``V`` an orthonormal complement of ``N``) and its
    inverse ``[[Lv], [Ln]]``: ``x = V q + N eta`` gives ``q' = Lv A V q + Lv B u``,
    ``y = C V q + D u`` exactly (``eta`` never feeds back)."""
    Q, _ = np.linalg.qr(N, mode="complete")
    m = N.shape[1]
    V = Q[:, m:]
    T = np.hstack([V, N])
    Tinv = np.linalg.inv(T)
    Lv = Tinv[:-m]
    target = N if discrete else np.zeros_like(N)
    err = np.abs(A @ N - target).max() / max(1.0, np.abs(A).max())
    yerr = np.abs(C @ N).max() / max(1.0, np.abs(C).max() * np.abs(N).max())
    if err > 1e-8 or yerr > 1e-8:
        warnings.warn(f"symmetry subspace not exactly invariant/unobservable ({err:.2e}, "
                      f"{yerr:.2e}); reduced model approximate", RuntimeWarning)
    return Lv @ A @ V, Lv @ B, C @ V, T


# ---------------------------------------------------------------------------------
def linearize(sc: Scenario, *, kmr_law: str = "semi_active", freeze_line: bool = True
              ) -> LinearModel:
    """Linearise the rig about the steady drilling of ``sc`` (phase I or II).

    Parameters
    ----------
    sc : Scenario
        Operating point ``(wd, vd)`` [rad/s, m/s], absorber ``K_mr, C_mr`` and
        parameters.  The linearisation is about :func:`operating_point` (the bit
        speed and feed the nominal voltages actually give, slightly off ``wd, vd``).
    kmr_law : {"semi_active", "anchored"}
        First-order action of ``delta K_mr`` (module docstring): none (the
        simulator's semi-active, force-continuous law) or through the static
        compression (``rhs_core`` at a held spring anchor).
    freeze_line : bool
        Freeze the drill-line stiffness at the equilibrium line length (module
        docstring); ``False`` keeps ``rhs_core``'s Jacobian exactly.

    With the bit rigid on the BHA (``Absorber.rigid``) the model is the two-mass
    one projected onto the constraint (module docstring, :func:`_rigid_projection`);
    ``kmr_law`` then changes nothing (no absorber: zero ``K_mr``, ``C_mr`` columns).

    Returns
    -------
    LinearModel

    Raises
    ------
    ValueError
        When the steady motion is off bottom (no depth of cut) or for a bad option.
    """
    if kmr_law not in ("semi_active", "anchored"):
        raise ValueError(f"kmr_law must be 'semi_active' or 'anchored', got {kmr_law!r}")
    op = operating_point(sc)
    st = equilibrium_state(sc)
    p = sc.params.to_array()
    y = st.y.copy()
    u = st.drive[:dyn.NUH].copy()
    n_bl = p[P_N]
    tau = 2.0 * math.pi / (n_bl * op.w)
    Sp = op.v / op.w  # helix slope dS/dth [m/rad]
    S = y[dyn.X_BIT] - op.doc / n_bl
    f = np.empty(dyn.NX)
    jac = np.zeros((dyn.NX, dyn.NX))
    frc = np.empty(NF)
    rigid = sc.params.absorber.rigid
    if rigid:
        # the rigid rig's own right-hand side (for the residual) and the exact
        # Jacobian of the two-mass model without absorber force, projected below
        dyn.rhs_core(y, u, S, Sp, p, f, jac, frc, False)
        p2 = p.copy()
        p2[P_RIGID] = 0.0
        u2 = u.copy()
        u2[dyn.U_KMR] = u2[dyn.U_CMR] = 0.0
        d, hook = dyn.rhs_core(y, u2, S, Sp, p2, np.empty(dyn.NX), jac, frc, True)
    else:
        d, hook = dyn.rhs_core(y, u, S, Sp, p, f, jac, frc, True)
    if frc[F_PHASE] == 0 or not d > 0:
        raise ValueError("the steady motion is off bottom: nothing to linearise")
    RN = p[dyn.P_RDW] / p[dyn.P_NL]
    L = p[dyn.P_LO] + y[dyn.TH_DW] * RN
    Ks = p[dyn.P_ESA] / L
    stretch = y[dyn.X_TOP] - y[dyn.TH_DW] * RN
    A0 = jac.copy()
    if freeze_line and stretch > 0:
        dF_dth = -Ks * RN
        A0[dyn.W_DW, dyn.TH_DW] = dF_dth * RN / p[dyn.P_JDW]
        A0[dyn.V_TOP, dyn.TH_DW] = -dF_dth / p[dyn.P_MTOP]
    else:
        dF_dth = -Ks * RN - stretch * Ks * RN / L if stretch > 0 else 0.0
    dF_dx = Ks if stretch > 0 else 0.0
    # drift of the steady motion (positions advance, velocities constant)
    drift = np.zeros(dyn.NX)
    drift[dyn.TH_DW] = y[dyn.W_DW]
    for i in (dyn.X_TOP, dyn.X_A, dyn.X_BIT):
        drift[i] = y[i + 1]
    drift[dyn.TH] = y[dyn.W]
    drift[dyn.TH_RT] = y[dyn.W_RT]
    residual = f - drift
    m_bit, m_a, J = p[P_MBIT], p[P_MA], p[P_J]
    # delayed channel: d = n (x_bit - S(th)), S = previous blade's path, delta S = z(t - tau)
    g = np.zeros(dyn.NX)  # df/dd
    g[dyn.V_BIT] = -frc[F_DWOB_DD] / m_bit
    g[dyn.W] = -frc[F_DTOB_DD] / J
    c = np.zeros(dyn.NX)
    c[dyn.X_BIT] = 1.0
    c[dyn.TH] = -Sp
    b1 = -n_bl * g
    A1 = np.outer(b1, c)
    # inputs
    B = np.zeros((dyn.NX, 4))
    B[dyn.I_RT, 0] = 1.0 / p[dyn.P_LI]
    B[dyn.I_DW, 1] = 1.0 / p[dyn.P_LC]
    if kmr_law == "anchored":
        comp = y[dyn.X_A] - y[dyn.X_BIT] - u[dyn.U_Z0]  # static compression [m]
        B[dyn.V_A, 2] = -comp / m_a
        B[dyn.V_BIT, 2] = comp / m_bit
    rel_v = y[dyn.V_A] - y[dyn.V_BIT]  # zero at the equilibrium
    B[dyn.V_A, 3] = -rel_v / m_a
    B[dyn.V_BIT, 3] = rel_v / m_bit
    # outputs
    ny = len(OUTPUT_NAMES)
    C = np.zeros((ny, dyn.NX))
    cd = np.zeros(ny)
    o = {name: k for k, name in enumerate(OUTPUT_NAMES)}
    C[o["w"], dyn.W] = 1.0
    C[o["w_rt"], dyn.W_RT] = 1.0
    C[o["v_bit"], dyn.V_BIT] = 1.0
    C[o["v_a"], dyn.V_A] = 1.0
    C[o["v_top"], dyn.V_TOP] = 1.0
    dW_dd, dT_dd = frc[F_DWOB_DD], frc[F_DTOB_DD]
    # delta d = n (c^T x - z(t - tau))
    C[o["doc"]] = n_bl * c
    cd[o["doc"]] = -n_bl
    C[o["wob"]] = dW_dd * n_bl * c
    C[o["wob"], dyn.V_BIT] += frc[F_DWOB_DV]
    cd[o["wob"]] = -dW_dd * n_bl
    C[o["tob"]] = dT_dd * n_bl * c
    C[o["tob"], dyn.V_BIT] += frc[F_DTOB_DV]
    C[o["tob"], dyn.W] += frc[F_DTOB_DW]
    cd[o["tob"]] = -dT_dd * n_bl
    C[o["hook_load"], dyn.X_TOP] = dF_dx
    C[o["hook_load"], dyn.TH_DW] = dF_dth
    C[o["surface_torque"], dyn.TH_RT] = p[P_K]
    C[o["surface_torque"], dyn.TH] = -p[P_K]
    C[o["motor_torque"], dyn.I_RT] = p[P_KMO] * p[P_NO]
    C[o["w_dw"], dyn.W_DW] = 1.0
    C[o["I_m"], dyn.I_RT] = 1.0
    C[o["x_top"], dyn.X_TOP] = 1.0
    C1 = np.outer(cd, c)
    D = np.zeros((ny, 4))
    # symmetries
    rot = np.zeros(dyn.NX)
    rot[dyn.TH] = rot[dyn.TH_RT] = 1.0
    # translation: lower top, BHA and bit together and turn the drum so that the hook
    # load is unchanged (1/RN with the frozen line, 1/(RN (1 + stretch/L)) without)
    ax = np.zeros(dyn.NX)
    ax[[dyn.X_TOP, dyn.X_A, dyn.X_BIT]] = 1.0
    ax[dyn.TH_DW] = -dF_dx / dF_dth if dF_dth != 0 else 0.0
    sym = np.array([rot, ax]).T
    if rigid:
        A0, b1, c, B, C, sym = _rigid_projection(A0, b1, c, B, C, sym, m_a, m_bit)
        A1 = np.outer(b1, c)
        C1 = np.outer(cd, c)
    u_eq = st.drive[:4].copy()
    return LinearModel(scenario=sc, op=op, tau=tau, A0=A0, A1=A1, B=B, C=C, C1=C1, D=D,
                       b1=b1, c=c, cd=cd, y_eq=y, u_eq=u_eq, sym_vectors=sym,
                       residual=residual, kmr_law=kmr_law, freeze_line=freeze_line)


def _rigid_projection(A0, b1, c, B, C, sym, m_a, m_bit):
    """The linear model of the rig with the bit rigid on the BHA (``Absorber.rigid``),
    from the two-mass model's matrices (absorber force zero).

    The lump ``m_a + m_bit`` moves under the sum of the forces on BHA and bit (the
    constraint force cancels): its row is ``(m_a row_v_a + m_bit row_v_bit) / (m_a +
    m_bit)``, and every column of ``x_bit, v_bit`` (the bit forces' slopes, the
    delayed signal ``z``, the outputs) moves to ``x_a, v_a``.  The 14-state layout is
    kept (consumers index it by :mod:`drill_env.sim.dynamics`' names): the rows of
    ``x_bit, v_bit`` repeat those of ``x_a, v_a`` and no row or output reads their
    columns, so ``e_x_bit`` and ``e_v_bit`` are two more structural null vectors
    (``n_sym = 4``) and the bit-on-absorber chain is gone."""
    n = A0.shape[0]
    L = np.eye(n)  # rows: the constrained equations
    L[dyn.X_BIT] = 0.0
    L[dyn.X_BIT, dyn.X_A] = 1.0
    w = np.zeros(n)
    w[dyn.V_A], w[dyn.V_BIT] = m_a, m_bit
    L[dyn.V_A] = L[dyn.V_BIT] = w / (m_a + m_bit)
    T = np.eye(n)  # columns: x_bit = x_a, v_bit = v_a
    T[dyn.X_BIT, dyn.X_BIT] = T[dyn.V_BIT, dyn.V_BIT] = 0.0
    T[dyn.X_BIT, dyn.X_A] = T[dyn.V_BIT, dyn.V_A] = 1.0
    extra = np.zeros((n, 2))
    extra[dyn.X_BIT, 0] = extra[dyn.V_BIT, 1] = 1.0
    return L @ A0 @ T, L @ b1, c @ T, L @ B, C @ T, np.hstack([sym, extra])


# ---------------------------------------------------------------------------------
# Characteristic roots
# ---------------------------------------------------------------------------------
def _cheb(N: int):
    """Chebyshev extremal nodes ``x_j = cos(pi j / N)`` and the differentiation
    matrix (Trefethen, Spectral Methods in MATLAB, ``cheb``)."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    cc = np.hstack([2.0, np.ones(N - 1), 2.0]) * (-1.0) ** np.arange(N + 1)
    X = np.tile(x, (N + 1, 1)).T
    dX = X - X.T
    Dm = np.outer(cc, 1.0 / cc) / (dX + np.eye(N + 1))
    Dm -= np.diag(Dm.sum(axis=1))
    return x, Dm


def _generator(model: LinearModel, N: int, wc: float = 0.0) -> np.ndarray:
    """Pseudospectral discretisation of the infinitesimal generator (Breda, Maset &
    Vermiglio 2005) of the delay system, for the **scalar** delay line only.

    State ``(x, phi_1..phi_N)``: ``x`` the present state, ``phi_j = z(theta_j)`` the
    history of the delayed signal at the Chebyshev nodes ``theta_j = tau (x_j -
    1)/2`` of ``[-tau, 0)`` (``theta_0 = 0`` carries ``z = c^T x``, ``theta_N =
    -tau``).  ``x' = A0 x + b1 phi_N``; ``phi' = D phi`` at the nodes ``j >= 1``.
    Its eigenvalues approximate the characteristic roots (spectral accuracy for
    ``|s| tau`` up to about ``N``; size ``14 + N`` instead of the ``14 (N + 1)`` of
    the full-state discretisation).

    With ``wc != 0`` the system is demodulated, ``x = e^{i wc t} xi``: ``A0 -> A0 -
    i wc I``, ``b1 -> b1 e^{-i wc tau}``; its eigenvalues are ``s - i wc``, so the
    same ``N`` resolves roots within about ``N / tau`` of ``i wc`` (a frequency-shifted
    collocation for the high-frequency loop resonances).
    """
    _, A0b, b1b, cb = model._balanced()
    n = model.n
    tau = model.tau
    _, Dm = _cheb(N)
    Dm = Dm * (2.0 / tau)
    dtype = complex if wc else float
    G = np.zeros((n + N, n + N), dtype=dtype)
    G[:n, :n] = A0b - 1j * wc * np.eye(n) if wc else A0b
    G[:n, n + N - 1] = b1b * (np.exp(-1j * wc * tau) if wc else 1.0)
    G[n:, :n] = np.outer(Dm[1:, 0], cb)
    G[n:, n:] = Dm[1:, 1:]
    return G


def _newton(model: LinearModel, s0, maxit: int = 40):
    """Newton's method (vectorised over starting points ``s0``) on the exact
    characteristic function deflated by the structural roots, ``h(s) = det M(s) /
    s^n_sym``: ``h'/h = tr(M^-1 (I + tau A1 e^{-s tau})) - n_sym / s``.

    Returns ``(s, ok)`` arrays (``ok``: the last step was below 1e-10 relative)."""
    _, A0b, b1b, cb = model._balanced()
    n, tau, m = model.n, model.tau, model.n_sym
    I = np.eye(n)
    A1b = np.outer(b1b, cb)
    s = np.array(s0, dtype=complex).ravel()
    ok = np.zeros(s.size, dtype=bool)
    act = np.ones(s.size, dtype=bool)
    for _ in range(maxit):
        if not act.any():
            break
        sa = s[act]
        e = np.exp(-sa * tau)
        M = sa[:, None, None] * I - A0b - A1b * e[:, None, None]
        with np.errstate(all="ignore"):
            try:
                Minv = np.linalg.inv(M)
            except np.linalg.LinAlgError:
                Minv = np.stack([np.linalg.pinv(Mi) for Mi in M])
            tr = np.trace(Minv, axis1=1, axis2=2) + tau * e * np.einsum("i,kij,j->k", cb,
                                                                         Minv, b1b)
            tr = tr - m / np.where(sa == 0, np.inf, sa)
            ds = -1.0 / tr
        good = np.isfinite(ds)
        idx = np.flatnonzero(act)
        s[idx[good]] += ds[good]
        conv = good & (np.abs(ds) <= 1e-12 * np.maximum(1.0, np.abs(s[idx])))
        ok[idx[conv]] = True
        act[idx[conv | ~good]] = False
    # not converged within maxit: accept when the last step was tiny
    if act.any():
        idx = np.flatnonzero(act)
        sa = s[idx]
        e = np.exp(-sa * tau)
        M = sa[:, None, None] * I - A0b - A1b * e[:, None, None]
        with np.errstate(all="ignore"):
            Minv = np.linalg.inv(M)
            tr = np.trace(Minv, axis1=1, axis2=2) + tau * e * np.einsum("i,kij,j->k", cb,
                                                                         Minv, b1b)
            tr = tr - m / np.where(sa == 0, np.inf, sa)
            ds = np.abs(1.0 / tr)
        ok[idx] = np.isfinite(ds) & (ds <= 1e-10 * np.maximum(1.0, np.abs(sa)))
    return s, ok


def _loc_radius(model: LinearModel, sigma: float, gamma: float = 1.0) -> float:
    """Radius ``R`` of the localisation discs: every characteristic root with
    ``Re s >= sigma`` lies within ``R`` of an eigenvalue of ``A0`` (see
    :func:`rightmost_roots`); with ``gamma < 1``, ``|L(s)| >= gamma`` on
    ``Re s >= sigma`` only within ``R`` of one."""
    _, r, _ = model._modal()
    return float(np.sum(np.abs(r)) * math.exp(-sigma * model.tau) / gamma)


def _loc_intervals(model: LinearModel, sigma: float, gamma: float = 1.0):
    """Frequencies ``omega >= 0`` (merged intervals) that the localisation discs
    reach on ``Re s >= sigma``."""
    lam, _, _ = model._modal()
    R = _loc_radius(model, sigma, gamma)
    iv = []
    for l in lam:
        dx = max(0.0, sigma - l.real)
        if R <= dx:
            continue
        h = math.sqrt(R * R - dx * dx)
        lo, hi = l.imag - h, l.imag + h
        if hi < 0:
            continue
        iv.append([max(lo, 0.0), hi])
    iv.sort()
    merged = []
    for a, b in iv:
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    return [tuple(v) for v in merged]


@dataclass
class RootResult:
    """Rightmost characteristic roots and how they were obtained.

    Attributes
    ----------
    roots : ndarray of complex
        Distinct roots with ``Im s >= 0`` (one per conjugate pair) [1/s], by
        decreasing real part; the structural double root at 0 is excluded.
    verified : bool or None
        Whether the argument-principle count at ``sigma_check`` equals the number
        of roots found right of it (``None``: not checked).
    sigma_check : float
        Abscissa of the check [1/s].
    count : int or None
        Roots right of ``sigma_check`` by the argument principle (both conjugates).
    bands : list of (center, half_width)
        The collocations used [rad/s] (the first is the base, centre 0).
    n_cheb : int
        Chebyshev order of the base collocation.
    """

    roots: np.ndarray
    verified: bool | None
    sigma_check: float
    count: int | None
    bands: list
    n_cheb: int

    @property
    def rightmost(self) -> complex:
        return complex(self.roots[0])


def _refine(model, cand, center, radius, found, sigma_floor=-np.inf):
    """Newton-refine collocation eigenvalues ``cand`` trusted within ``radius`` of
    ``i center`` and right of ``sigma_floor``; append new distinct roots to ``found``."""
    cand = np.asarray(cand)
    cand = cand[(np.abs(cand - 1j * center) <= radius) & (cand.real >= sigma_floor)]
    if not cand.size:
        return
    roots, ok = _newton(model, cand)
    for s in roots[ok]:
        if not np.isfinite(s):
            continue
        if abs(s) < 1e-7 * max(1.0, 1.0 / model.tau):
            continue  # converged onto the structural root
        if s.imag < 0:
            s = s.conjugate()
        if abs(s.imag) < 1e-9 * max(1.0, abs(s)):
            s = complex(s.real, 0.0)
        if all(abs(s - f) > 1e-7 * max(1.0, abs(s)) for f in found):
            found.append(complex(s))


def _floor(ev, k, radius, center=0.0):
    """Real-part floor for the Newton candidates: the ``k``-th largest real part
    among the trusted eigenvalues, less a margin (collocation errors there are far
    below it)."""
    tr = ev[np.abs(ev - 1j * center) <= radius]
    if tr.size <= 2 * k:
        return -np.inf
    re = np.sort(tr.real)[::-1]
    kth = re[min(2 * k + 1, re.size - 1)]  # conjugates appear twice in a real problem
    return kth - 1.0 - 0.1 * abs(kth)


def rightmost_roots(model, k: int = 6, n_cheb: int = 96, n_band: int = 96,
                    verify: bool = True, max_bands: int = 64, **lin_kw) -> RootResult:
    """The ``k`` rightmost characteristic roots of ``det(sI - A0 - A1 e^{-s tau}) = 0``.

    Parameters
    ----------
    model : LinearModel or Scenario
        (a Scenario is linearised with ``lin_kw``).
    k : int
        Number of roots (conjugate pairs counted once).
    n_cheb : int
        Chebyshev order of the base collocation (trusted for ``|s| tau <= n_cheb``).
    n_band : int
        Chebyshev order of each frequency-shifted band collocation.
    verify : bool
        Check completeness by the argument principle (:func:`count_roots`).

    Returns
    -------
    RootResult

    Notes
    -----
    Method, and why it finds every root that matters:

    1. **Base collocation.**  The eigenvalues of the pseudospectral generator
       (:func:`_generator`, order ``N = n_cheb``) converge spectrally to the roots with
       ``|s| tau`` below about ``N`` (measured: relative error < 1e-6 for
       ``|Im s| tau < 1.1 N`` on the 0.001 % absorber's root chain); those within
       ``|s| <= N / tau`` are kept.  The torsional, axial, motor and BHA-on-rock
       roots are all there (below ~100 rad/s).
    2. **Localisation.**  ``A1 = b1 c^T`` is rank one, so ``det M(s) = det(sI - A0)
       (1 - e^{-s tau} G0(s))`` with ``G0(s) = c^T (sI - A0)^-1 b1 = sum r_i / (s -
       lambda_i)``.  A root off the spectrum of ``A0`` has ``|G0(s)| = e^{Re s tau}``,
       so ``sum |r_i| / |s - lambda_i| >= e^{sigma tau}`` if ``Re s >= sigma``, and
       then ``|s - lambda_i| <= R = e^{-sigma tau} sum |r_j|`` for some ``i`` (weights
       ``|r_i| / sum |r_j|``).  Every root right of ``sigma`` therefore lies in the
       discs of radius ``R`` around the eigenvalues of ``A0`` -- a rigorous
       statement given ``A0``'s eigen-decomposition (well conditioned here,
       ``cond(V) ~ 2e4``).  Far from the loop's resonances the regenerative gain is
       small and no root can be there; near a lightly damped fast mode of ``A0``
       (the bit on the absorber: 1.26 kHz, ``omega tau ~ 1300`` at ``K_mr`` 100 %,
       or 106 Hz at 0.4 %) the discs are where the bit-chatter root chains live.
    3. **Band collocations.**  The parts of those discs beyond the base band are
       covered by frequency-shifted collocations (:func:`_generator` with ``wc``),
       each trusted within ``0.9 n_band / tau`` of its centre.  With ``sigma`` the
       real part of the ``k``-th rightmost root so far, this finds every root right
       of ``sigma``: the ``k`` returned are the true ``k`` rightmost.
    4. **Newton** on the exact characteristic function (deflated by the structural
       double root at 0) refines every trusted eigenvalue to machine precision.
    5. **Check** (``verify``): the number of roots right of an abscissa between the
       ``k``-th and ``(k+1)``-th root, counted by the argument principle along that
       vertical line (:func:`count_roots`, independent of the collocations), must
       equal the number found.  A mismatch doubles ``n_cheb``/``n_band`` (twice)
       before giving up with a warning and ``verified = False``.

    Why not only a global collocation: resolving the 1.26 kHz chain at ``K_mr``
    100 % needs ``N >~ 1300`` (a 1300+ dense eigenproblem, and ``14 x 1300`` for the
    full-state discretisation); why not Newton from the delay-free roots of ``A0``
    alone: a lightly damped fast mode under a regenerative delay becomes a chain of
    roots spaced ``2 pi / tau`` apart, and the rightmost member is generally not the
    one nearest the delay-free eigenvalue.
    """
    model = _as_model(model, **lin_kw)
    k = max(1, int(k))
    res = None
    for attempt in range(3):
        res = _rightmost_once(model, k, n_cheb, n_band, verify, max_bands)
        if res.verified is not False:
            return res
        n_cheb, n_band = 2 * n_cheb, 2 * n_band
    warnings.warn(f"rightmost_roots: argument-principle count {res.count} right of "
                  f"{res.sigma_check:.4g} disagrees with the roots found; result unverified",
                  RuntimeWarning)
    return res


def _rightmost_once(model, k, N, Nb, verify, max_bands):
    tau = model.tau
    m = model.n_sym
    G = _generator(model, N)
    ev = np.linalg.eigvals(G)
    # drop the structural roots (exact for the collocation: constants are polynomials)
    order = np.argsort(np.abs(ev))
    ev = ev[order[m:]]
    W0 = N / tau
    found: list = []
    _refine(model, ev[ev.imag >= -1e-9], 0.0, W0, found, _floor(ev, k, W0))
    bands = [(0.0, W0)]

    def kth_sigma():
        re = sorted((f.real for f in found), reverse=True)
        return re[min(k, len(re)) - 1] if re else -1.0 / tau

    def loc_sigma():
        kth = kth_sigma()
        return kth - (0.25 + 0.05 * abs(kth))  # localise a little left of the k-th root

    sigma_ref = loc_sigma()
    covered = [(-np.inf, W0 * 0.98)]
    for _ in range(4):  # bands may find roots further right: re-localise
        # long stretches to cover: fewer, larger bands (at most ~16 of them)
        todo = sum(max(0.0, b - max(a, W0 * 0.98)) for a, b in _loc_intervals(model, sigma_ref))
        Nb = int(min(max(Nb, math.ceil(todo * tau / (2 * 0.9 * 16))), 512))
        rb = Nb / tau
        hw = 0.9 * math.sqrt(max(rb * rb - sigma_ref * sigma_ref, 0.0))
        if hw <= 0:
            break
        new = False
        for a, b in _loc_intervals(model, sigma_ref):
            # parts of [a, b] not yet covered
            lo = a
            for ca, cb_ in covered:
                if ca <= lo <= cb_:
                    lo = cb_
            while lo < b:
                if len(bands) >= max_bands:
                    warnings.warn("rightmost_roots: band limit reached; high-frequency roots "
                                  "may be missing", RuntimeWarning)
                    break
                wc = lo + hw
                Gb = _generator(model, Nb, wc)
                evb = np.linalg.eigvals(Gb) + 1j * wc
                _refine(model, evb, wc, hw, found, max(sigma_ref - 1.0, _floor(evb, k, hw, wc)))
                bands.append((wc, hw))
                covered.append((wc - hw, wc + hw))
                lo = wc + hw
                new = True
        s_new = loc_sigma()
        if not new or s_new <= sigma_ref:
            break
        sigma_ref = s_new
    roots = np.array(sorted(found, key=lambda z: (-z.real, abs(z.imag))), dtype=complex)
    verified, count, sigma_chk = None, None, float("nan")
    if len(roots):
        re = roots.real
        j = min(k, len(roots)) - 1
        sigma_chk = re[j] - max(1e-3, 1e-3 * abs(re[j]))
        # place the check between the k-th root and the next distinct one
        nxt = re[re < re[j] - 1e-9 * max(1.0, abs(re[j]))]
        if len(nxt):
            sigma_chk = 0.5 * (re[j] + nxt[0])
        # the search is complete right of sigma_ref only
        sigma_chk = max(sigma_chk, 0.5 * (re[j] + sigma_ref))
        roots_k = roots[:j + 1]
        if verify:
            count = count_roots(model, sigma_chk, hint=roots)
            mult = np.where(np.abs(roots.imag) > 0, 2, 1)
            expected = int(np.sum(mult[roots.real > sigma_chk]))
            verified = count == expected
    else:
        roots_k = roots
    return RootResult(roots=roots_k, verified=verified, sigma_check=sigma_chk, count=count,
                      bands=bands, n_cheb=N)


def count_roots(model, sigma: float = 0.0, hint=None, return_info: bool = False, **lin_kw):
    """Number of characteristic roots with ``Re s > sigma`` (both members of a pair,
    the structural double root at 0 excluded), by the argument principle.

    Parameters
    ----------
    model : LinearModel or Scenario
    sigma : float
        Abscissa [1/s] (should not pass through a root).
    hint : array of complex, optional
        Known roots (sampled around, for speed; not trusted).
    return_info : bool
        Also return a dict (samples, refinements, residual argument).

    Notes
    -----
    The count is the winding of ``F(s) = det M(s) / (s^m prod_i (s - mu_i))`` along
    ``Re s = sigma`` (``m = n_sym``; ``mu_i`` reference points placed left of the line,
    one per eigenvalue of ``A0`` but the ``m`` nearest 0, so ``F`` has no pole right of
    it (the ``s^m`` cancels the structural root exactly) and ``F -> 1`` at infinity;
    conjugate symmetry halves the line).  ``det M`` is evaluated exactly (balanced
    LU).  Sampling: spacing ``pi / (8 tau)`` wherever the regenerative loop gain can
    reach 1/4 (the localisation discs of :func:`rightmost_roots` with ``gamma =
    1/4``: there the phase turns with ``e^{-i omega tau}``), coarse elsewhere (there
    ``|L| < 1/4`` keeps ``arg(1 + L)`` within +-15 deg), log-spaced points around
    every eigenvalue of ``A0`` and every hint, then bisection of every interval whose
    argument step exceeds 45 deg.
    """
    model = _as_model(model, **lin_kw)
    tau = model.tau
    m = model.n_sym
    lam, _, _ = model._modal()
    keep = np.argsort(np.abs(lam))[m:]
    lk = lam[keep]
    rho = 1.0 + 0.05 * np.abs(lk)
    mu = (np.minimum(lk.real, sigma) - rho) + 1j * lk.imag
    lam_max = float(np.max(np.abs(lam)))
    w_start = 0.0 if abs(sigma) > 1e-9 else 1e-6 / tau
    dense = _loc_intervals(model, sigma, gamma=0.25)
    hd = math.pi / (8.0 * tau)
    pts = [np.array([w_start])]
    for a, b in dense:
        pts.append(np.arange(max(a, w_start), b + hd, hd))
    w_far = 2.0 * max(lam_max, (dense[-1][1] if dense else 0.0), 10.0 / tau)
    pts.append(np.linspace(w_start, w_far, 400))
    pts.append(np.geomspace(max(w_far, 1.0), 50.0 * max(w_far, lam_max + float(np.max(rho))),
                            200))
    offs = np.geomspace(1e-3, 1e3, 25)
    centres = [(l.imag, max(abs(sigma - l.real), 1e-9)) for l in lam]
    if hint is not None:
        centres += [(h.imag, max(abs(sigma - h.real), 1e-9)) for h in np.atleast_1d(hint)]
    for wi, di in centres:
        wi = abs(wi)
        pts.append(wi + di * np.concatenate([-offs, [0.0], offs]))
    w = np.unique(np.concatenate(pts))
    w = w[w >= w_start]

    def argF(wv):
        s = sigma + 1j * wv
        lf = model.char_logdet(s) - m * np.log(s) - np.sum(np.log(s[:, None] - mu), axis=1)
        return lf.imag, lf

    ph, lf = argF(w)
    n_ref = 0
    for _ in range(80):
        dph = np.angle(np.exp(1j * np.diff(ph)))
        bad = np.abs(dph) > math.pi / 4
        gap = np.diff(w)
        bad &= gap > 1e-13 * np.maximum(1.0, w[1:])
        if not bad.any():
            break
        mids = 0.5 * (w[:-1][bad] + w[1:][bad])
        phm, lfm = argF(mids)
        n_ref += mids.size
        w = np.concatenate([w, mids])
        ph = np.concatenate([ph, phm])
        lf = np.concatenate([lf, lfm])
        o = np.argsort(w)
        w, ph, lf = w[o], ph[o], lf[o]
    dph = np.angle(np.exp(1j * np.diff(ph)))
    total = float(np.sum(dph))
    # to infinity: F -> 1 (arg 0); F(w_end) must be close to 1 already
    F_end = np.exp(lf[-1])
    tail = -float(np.angle(F_end))
    # from omega = 0: F(sigma) is real, its argument a multiple of pi
    head = float(ph[0] - math.pi * round(ph[0] / math.pi))
    z = -(total + tail + head) / math.pi
    zi = int(round(z))
    info = {"samples": int(w.size), "refined": n_ref, "z": z, "F_end": F_end,
            "w_end": float(w[-1])}
    if abs(z - zi) > 0.1 or abs(F_end - 1.0) > 0.5:
        warnings.warn(f"count_roots: winding {z:.3f} not an integer or F(end) = {F_end:.3g} "
                      "not near 1; count unreliable", RuntimeWarning)
    if return_info:
        return zi, info
    return zi


def is_stable(model, **lin_kw) -> bool:
    """Whether the steady drilling is linearly stable: no characteristic root with
    ``Re s > 0`` besides the structural double root at 0 (argument-principle count,
    :func:`count_roots`)."""
    return count_roots(model, 0.0, **lin_kw) == 0


def stability_margin(model, **lin_kw) -> float:
    """Decay rate of the least stable vibration mode, ``-max Re s`` [1/s] over the
    characteristic roots (structural root excluded): > 0 stable, < 0 unstable (then
    its magnitude is the growth rate of the small perturbations)."""
    return -rightmost_roots(model, k=1, **lin_kw).rightmost.real


# ---------------------------------------------------------------------------------
# Stability maps
# ---------------------------------------------------------------------------------
def _map(scenarios, shape, verify, lin_kw, root_kw):
    re = np.full(shape, np.nan)
    im = np.full(shape, np.nan)
    ok = np.ones(shape, dtype=bool)
    for idx, sc in scenarios:
        try:
            model = linearize(sc, **lin_kw)
        except ValueError:
            continue  # off bottom: nothing to linearise
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            res = rightmost_roots(model, k=1, verify=verify, **root_kw)
        re[idx], im[idx] = res.rightmost.real, res.rightmost.imag
        ok[idx] = res.verified is not False
    return re, im, ok


def stability_map(wd_rpm_grid, vd_mm_s_grid, kmr_pct: float = 100.0, cmr_pct: float = 100.0,
                  params=None, verify: bool = False, return_all: bool = False,
                  lin_kw: dict | None = None, **root_kw):
    """Real part of the rightmost characteristic root over operating points.

    Parameters
    ----------
    wd_rpm_grid, vd_mm_s_grid : array_like
        Table speeds [rpm] and feeds [mm/s].
    kmr_pct, cmr_pct : float
        Absorber setting [% of the 100 % values] (default rigid: 100 %/100 %).
    params : RigParams, optional
    verify : bool
        Argument-principle check of every point (about doubles the cost).
    return_all : bool
        Also return the rightmost root's imaginary part [rad/s] and the
        verification flags.
    lin_kw : dict, optional
        Keywords of :func:`linearize`; ``root_kw`` go to :func:`rightmost_roots`.

    Returns
    -------
    ndarray, shape (len(wd_rpm_grid), len(vd_mm_s_grid))
        ``max Re s`` [1/s] (> 0: unstable; NaN where the steady motion is off
        bottom); index ``[i, j]`` is ``(wd_i, vd_j)``.  With ``return_all``:
        ``(real, imag, verified)``.
    """
    wd = np.atleast_1d(np.asarray(wd_rpm_grid, dtype=float))
    vd = np.atleast_1d(np.asarray(vd_mm_s_grid, dtype=float))
    sc = (((i, j), Scenario.paper(wd_rpm=w, vd_mm_s=v, kmr_pct=kmr_pct, cmr_pct=cmr_pct,
                                  params=params))
          for i, w in enumerate(wd) for j, v in enumerate(vd))
    re, im, ok = _map(sc, (wd.size, vd.size), verify, lin_kw or {}, root_kw)
    return (re, im, ok) if return_all else re


def absorber_map(kmr_pct_grid, cmr_pct_grid, wd_rpm: float = 120.0, vd_mm_s: float = 7.0,
                 params=None, verify: bool = False, return_all: bool = False,
                 lin_kw: dict | None = None, **root_kw):
    """Real part of the rightmost characteristic root over absorber settings.

    Parameters
    ----------
    kmr_pct_grid, cmr_pct_grid : array_like
        Absorber stiffness and damping [% of 7.54e9 N/m and 5.13e4 N s/m].
    wd_rpm, vd_mm_s : float
        Operating point (default the paper's 120 rpm, 7 mm/s).

    Returns
    -------
    ndarray, shape (len(kmr_pct_grid), len(cmr_pct_grid))
        ``max Re s`` [1/s]; index ``[i, j]`` is ``(K_i, C_j)``.  With ``return_all``:
        ``(real, imag, verified)``.  Other parameters as :func:`stability_map`.
    """
    kg = np.atleast_1d(np.asarray(kmr_pct_grid, dtype=float))
    cg = np.atleast_1d(np.asarray(cmr_pct_grid, dtype=float))
    sc = (((i, j), Scenario.paper(wd_rpm=wd_rpm, vd_mm_s=vd_mm_s, kmr_pct=kp, cmr_pct=cp,
                                  params=params))
          for i, kp in enumerate(kg) for j, cp in enumerate(cg))
    re, im, ok = _map(sc, (kg.size, cg.size), verify, lin_kw or {}, root_kw)
    return (re, im, ok) if return_all else re
