"""Besselink, van de Wouw & Nijmeijer 2011: RGD with axial stiffness and damping.

The BHA hangs on a string of axial stiffness ``K`` and torsional stiffness ``C`` whose top
moves down at ``V_0`` and turns at ``Omega_0``; the right-hand side is
:func:`drill_env.models.rgd.family_rhs` with ``kappa^2``, ``xi`` from
:class:`BesselinkParams` (the stretched-time numbers of the paper's axial analysis).
:func:`axial_P` and :func:`axial_roots` are its axial characteristic equation (the
paper's Eq. 21).  The derivation and the values the paper does not give are on the
documentation page "The Besselink model" (``docs/notes/besselink.rst``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .rgd import U_VTOP, U_WTOP, FamilyModel, _check, pack_family

__all__ = ["BesselinkParams", "BesselinkModel", "axial_P", "axial_roots", "axial_chart",
           "axial_unstable_count"]


@dataclass(frozen=True)
class BesselinkParams:
    """Parameters of the Besselink model: the paper's stretched axial numbers plus the
    RGD ones (dimensionless; origin of each value in the module docstring)."""

    n_blades: int = 3  #: blades ``n``
    psi: float = 200.0  #: system number ``psi = zeta eps a I / (M C)``
    xi_bar: float = 0.1  #: axial damping in stretched time ``D sqrt(I/C) / (M sqrt(n psi))``
    kappa2_bar: float = 0.1  #: axial stiffness in stretched time ``K I / (M C n psi)``
    beta: float = 0.31  #: bit geometry number ``mu gamma zeta``
    lam: float = 1.74  #: wear number ``lambda``
    delta_star: float = 1.10  #: depth of cut (all blades) where the contact saturates
    w0: float = 4.77  #: top speed set-point ``omega_0`` [1/t*]
    v0: float = 3.09  #: top feed set-point ``v_0`` [L*/t*]
    k_q: float = 1600.0  #: steepness of the contact step in the trajectory slope [rad/L*]
    k_w: float = 1e4  #: steepness of the rotation sign ``tanh(k_w w)`` [t*]
    w_eps: float = 1e-2  #: regularisation speed of the trajectory slope [1/t*]
    eta: float = 0.0  #: torsional viscous damping (the paper has none)
    torsion: bool = True  #: False: the bit speed is held (the paper's axial analysis)

    def __post_init__(self):
        _check(self, ("psi", "kappa2_bar", "lam", "delta_star", "w0", "v0", "k_q", "k_w",
                      "w_eps"), ("xi_bar", "beta", "eta"))
        if not isinstance(self.torsion, (bool, np.bool_)):
            raise ValueError(f"BesselinkParams.torsion must be True or False, got "
                             f"{self.torsion!r}")

    @property
    def stretch(self) -> float:
        """``sqrt(n psi)``: stretched time per ``t*`` (the axial time scale)."""
        return math.sqrt(self.n_blades * self.psi)

    def kappa2(self) -> float:
        """Axial stiffness ``kappa^2 = kappa_bar^2 n psi`` in ``t*`` units."""
        return self.kappa2_bar * self.n_blades * self.psi

    def xi(self) -> float:
        """Axial damping ``xi = xi_bar sqrt(n psi)`` in ``t*`` units."""
        return self.xi_bar * self.stretch

    def tau_bar(self, w: float | None = None) -> float:
        """The delay in stretched time at bit speed ``w`` (default ``w0``)."""
        w = self.w0 if w is None else w
        return self.stretch * 2.0 * math.pi / (self.n_blades * w)

    def to_array(self) -> np.ndarray:
        return pack_family(self.n_blades, self.psi, self.beta, self.lam, self.delta_star,
                           self.k_q, 0.0, self.k_w, True, self.w_eps, self.w0, self.v0,
                           kappa2=self.kappa2(), xi=self.xi(), eta=self.eta,
                           torsion=bool(self.torsion))


class BesselinkModel(FamilyModel):
    """The Besselink-van de Wouw-Nijmeijer model (module docstring): the top's speed
    ``w_top`` and feed ``v_top`` are the inputs (``w_hook = 0``)."""

    name = "besselink"
    params_class = BesselinkParams
    default_h_max = 0.01  # the axial cycle lasts ~t_n = 0.44 t*
    default_tol = 1e-4
    control_dt = 0.05  # ~9 control steps per axial stick-slip cycle
    settle_time = 60.0
    action_inputs = (U_WTOP, U_VTOP)
    hook_load = 0.0

    def sym_vectors(self) -> np.ndarray:
        if self.params.torsion:
            return super().sym_vectors()
        # the bit speed held: the bit angle and the top angle are each free (neither acts
        # on the other), and the speed is a constant of motion (a Jordan pair with the
        # angle): four structural zero roots with the translation
        sym = np.zeros((6, 4))
        sym[2, 0] = sym[5, 1] = sym[3, 3] = 1.0
        sym[0, 2] = sym[4, 2] = 1.0
        return sym


def axial_P(s, xi_bar: float, kappa2_bar: float, tau_bar: float):
    """The paper's axial characteristic function (Eq. 21) at stretched ``s``."""
    s = np.asarray(s, dtype=complex)
    return s * s + xi_bar * s + kappa2_bar + 1.0 - np.exp(-s * tau_bar)


def axial_roots(xi_bar: float, kappa2_bar: float, tau_bar: float, k: int = 3) -> np.ndarray:
    """The ``k`` rightmost roots (stretched time, ``Im >= 0``) of :func:`axial_P`, by
    :func:`drill_env.analysis.linear.rightmost_roots` on the equivalent delay system ``x'' +
    xi_bar x' + (kappa_bar^2 + 1) x = x(t - tau_bar)`` (collocation, Newton refinement,
    argument-principle check)."""
    from ..analysis.linear import LinearModel, rightmost_roots

    A0 = np.array([[0.0, 1.0], [-(kappa2_bar + 1.0), -xi_bar]])
    b1 = np.array([0.0, 1.0])
    c = np.array([1.0, 0.0])
    lm = LinearModel(scenario=None, op=None, tau=float(tau_bar), A0=A0, A1=np.outer(b1, c),
                     B=np.zeros((2, 0)), C=np.eye(2), C1=np.zeros((2, 2)), D=np.zeros((2, 0)),
                     b1=b1, c=c, cd=np.zeros(2), y_eq=np.zeros(2), u_eq=np.zeros(0),
                     sym_vectors=np.zeros((2, 0)), residual=np.zeros(2), kmr_law="n/a",
                     freeze_line=False, state_names=("x", "v"), input_names=(),
                     output_names=("x", "v"))
    n_cheb = int(min(512, max(32, 4 * tau_bar * math.sqrt(2.0 + kappa2_bar))))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return rightmost_roots(lm, k=k, n_cheb=n_cheb).roots


def axial_unstable_count(xi_bar: float, kappa2_bar: float, tau_bar: float) -> int:
    """Number of roots of :func:`axial_P` with ``Re s > 0`` (conjugates counted), by the
    argument principle on the imaginary axis: ``Z = 1 - Delta arg P(i omega) / pi`` over
    ``omega`` from 0 to infinity (``P ~ s^2``, retarded), sampled at a spacing of
    ``pi / (16 tau_bar)`` up to where ``|s^2|`` dominates the other terms 100 times."""
    w_end = 10.0 * (math.sqrt(kappa2_bar + 2.0) + xi_bar) + 10.0
    nw = int(min(4e6, max(2000, 16.0 * w_end * tau_bar / math.pi)))
    w = np.linspace(0.0, w_end, nw)
    ph = np.unwrap(np.angle(axial_P(1j * w, xi_bar, kappa2_bar, tau_bar)))
    # beyond w_end the phase goes to pi (P ~ -w^2) within 1/100 rad
    dphi = (ph[-1] - ph[0]) + (math.pi - ph[-1]) % (2 * math.pi)
    dphi -= 2 * math.pi * round((dphi - (ph[-1] - ph[0])) / (2 * math.pi))
    return int(round(1.0 - dphi / math.pi))


def axial_chart(kappa2_bar_grid, tau_bar_grid, xi_bar: float) -> np.ndarray:
    """Number of unstable roots of :func:`axial_P` over ``kappa_bar^2 x tau_bar_n`` (the
    paper's Fig. 3; 0: the axial equilibrium is stable), shape ``(len(tau), len(kappa2))``."""
    out = np.empty((len(tau_bar_grid), len(kappa2_bar_grid)), dtype=np.int64)
    for i, tb in enumerate(tau_bar_grid):
        for j, k2 in enumerate(kappa2_bar_grid):
            out[i, j] = axial_unstable_count(xi_bar, k2, tb)
    return out
