r"""Liu, Vlajic, Long, Meng & Balachandran 2013: the 8-DOF axial-torsional-lateral model.

Two disks (the pipe lumped at ``L_p/2``, the BHA with the bit at ``L_p``) move laterally,
axially and in rotation under a prescribed top speed ``Omega_0`` and hook load ``H_0``.
The derivation, the choices beyond the paper and the parameter table are on the
documentation page "The Liu 8-DOF model" (``docs/notes/liu8dof.rst``).

State (19, SI) and inputs::

    0-7   x1 y1 z1 phi1 x2 y2 z2 phi2      positions [m], angles [rad]
    8-15  their rates                       [m/s], [rad/s]
    16    th0   top-drive angle [rad]
    17-18 xw yw the side wall the previous blade left at the bit
    u = (Omega_0 [rad/s], H_0 [N])

Use
---
``Liu8DOFModel(**changes)`` takes any field of any group (:meth:`Liu8DOFParams.replace`);
``ModelSimulator(model)`` integrates it on the shared kernel; ``DrillString-Liu8DOF-v0``
(:class:`drill_env.envs.drill_string.DrillStringEnv` with ``model="liu8dof"``) observes,
beside the default entries, the pipe speed, the whirl radii over the clearances (> 1:
contact) and the whirl rates.  :meth:`Liu8DOFModel.whirl_state` reads any state,
:meth:`Liu8DOFModel.signals` a recording, :func:`whirl_summary` counts contact events and
whirl turns over a record.

>>> m = Liu8DOFModel(omega_0=120 * math.pi / 30)
>>> round(m.params.k_t), round(m.setpoints()[1] * 1e3, 2)   # N m/rad, mm/s
(1885, 6.15)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields

import numba as nb
import numpy as np

from ..sim.bitrock import (F_DTOB_DD, F_DTOB_DV, F_DTOB_DW, F_DWOB_DD, F_DWOB_DV, F_PHASE, F_TOB,
                           F_WOB, NF, bit_forces)
from .._support import fixedmath as fm
from ..sim.dynamics import STICK_THRESHOLD
from .._support.fixedla import solve as _fixed_solve
from ..sim.params import NP, P_N, Bit, Friction, RigParams, Rock, check_fields
from ..sim.bottomhole import DEFAULT_CELLS
from .base import Model, ModelState, helix_profile

__all__ = ["Liu8DOFModel", "Liu8DOFParams", "Pipe", "BHA", "Damping", "Borehole",
           "LateralCutting", "Operation", "rhs", "integrand", "energy", "whirl",
           "whirl_summary", "STATE_NAMES", "INPUT_NAMES"]

# ----------------------------------------------------------------------------- state layout
NQ = 8  #: generalised coordinates (x1, y1, z1, phi1, x2, y2, z2, phi2)
NX = 19  #: continuous states: q, dq/dt, the top-drive angle and the lateral wall memory
(X1, Y1, Z1, P1, X2, Y2, Z2, P2) = range(NQ)
(VX1, VY1, VZ1, W1, VX2, VY2, VZ2, W2) = range(NQ, 2 * NQ)
TH0, XW, YW = 16, 17, 18
STATE_NAMES = ("x1", "y1", "z1", "phi1", "x2", "y2", "z2", "phi2",
               "vx1", "vy1", "vz1", "w1", "vx2", "vy2", "vz2", "w2", "th0", "xw", "yw")
BIT_ANGLE = P2  #: state index of the bit angle (read by the profile)
BIT_AXIAL = Z2  #: state index of the bit axial position (written into the profile)

# inputs u
U_OMEGA, U_HOOK = 0, 1  #: top-drive speed [rad/s], hook load H_0 [N]
NU = 2

# model slots of the parameter array (after the NP slots of a RigParams array, whose
# bit/rock/friction entries are what drill_env.sim.bitrock.bit_forces reads)
(Q_M1, Q_M2, Q_J1, Q_J2, Q_E1, Q_E2, Q_KA, Q_KT, Q_KB, Q_L, Q_CA, Q_CT, Q_CB, Q_C1, Q_C2,
 Q_R1, Q_R2, Q_KW, Q_CW, Q_MUK1, Q_MUS1, Q_MUK2, Q_MUS2, Q_VST, Q_VF, Q_KLC, Q_G, Q_GEO,
 Q_INCL1, Q_INCL2, Q_WD, Q_VD) = range(NP, NP + 32)
NPAR = NP + 32


# ----------------------------------------------------------------------------- kernels
@nb.njit(cache=True)
def _wall(x, y, vx, vy, w, vz, R, c, k_w, c_w, mu_k, mu_s, v_st, v_f, out, g):
    """Wall contact of one disk: a spring-damper normal force beyond the clearance ``c``
    and dry friction at the contact point (radius ``R``) against the slip velocity
    ``(v_t + R w, v_z)`` (tangential and axial), with the static-to-kinetic (Stribeck)
    coefficient ``mu(v) = mu_k + (mu_s - mu_k) exp(-v / v_st)`` and the direction
    regularised over ``v_f``.

    Writes ``(F_x, F_y, F_z, T, contact, F_n)`` into ``out`` and, into ``g`` (4 x 6), the
    gradients of ``F_x, F_y, F_z, T`` over ``(x, y, vx, vy, w, vz)``.
    """
    for i in range(4):
        out[i] = 0.0
        for j in range(6):
            g[i, j] = 0.0
    out[4] = 0.0
    out[5] = 0.0
    r = math.sqrt(x * x + y * y)
    if not r > c:
        return
    nx = x / r
    ny = y / r
    rdot = nx * vx + ny * vy
    fn = k_w * (r - c) + c_w * rdot
    out[4] = 1.0
    if not fn > 0.0:
        return
    vt = nx * vy - ny * vx
    vs = vt + R * w
    nu = math.sqrt(vs * vs + vz * vz + v_f * v_f)
    ex = fm.exp(-nu / v_st)
    mu = mu_k + (mu_s - mu_k) * ex
    dmu = -(mu_s - mu_k) * ex / v_st
    phi = mu * fn / nu
    ft = -phi * vs
    fz = -phi * vz
    out[0] = -fn * nx - ft * ny
    out[1] = -fn * ny + ft * nx
    out[2] = fz
    out[3] = R * ft
    out[5] = fn
    # gradients over (x, y, vx, vy, w, vz)
    dnx = (ny * ny / r, -nx * ny / r, 0.0, 0.0, 0.0, 0.0)
    dny = (-nx * ny / r, nx * nx / r, 0.0, 0.0, 0.0, 0.0)
    dfn = (k_w * nx - c_w * ny * vt / r, k_w * ny + c_w * nx * vt / r, c_w * nx, c_w * ny,
           0.0, 0.0)
    dvs = (ny * rdot / r, -nx * rdot / r, -ny, nx, R, 0.0)
    dvz = (0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    a_nu = (dmu * fn / nu - mu * fn / (nu * nu)) / nu
    for j in range(6):
        dphi = a_nu * (vs * dvs[j] + vz * dvz[j]) + mu / nu * dfn[j]
        dft = -(dphi * vs + phi * dvs[j])
        g[0, j] = -dfn[j] * nx - fn * dnx[j] - dft * ny - ft * dny[j]
        g[1, j] = -dfn[j] * ny - fn * dny[j] + dft * nx + ft * dnx[j]
        g[2, j] = -(dphi * vz + phi * dvz[j])
        g[3, j] = R * dft


@nb.njit(cache=True)
def rhs(y, t, u, S, Sp, p, f, jac, frc, want_jac):
    """Right-hand side of the 8-DOF model (see the module docstring for the equations).

    Parameters
    ----------
    y : (19,) state (SI, see :data:`STATE_NAMES`); ``t`` time [s] (unused: autonomous).
    u : (2,) inputs: top-drive speed ``Omega_0`` [rad/s], hook load ``H_0`` [N].
    S, Sp : rock surface height [m] (positive down) and slope ``dS/dphi`` [m/rad] under
        the bit (the regenerative delay, :mod:`drill_env.sim.bottomhole`).
    p : packed parameters (:meth:`Liu8DOFParams.to_array`).
    f : (19,) output ``dy/dt``; ``jac`` (19, 19) output ``df/dy`` if ``want_jac``.
    frc : (NF,) output, the bit forces of :func:`drill_env.sim.bitrock.bit_forces`.

    Returns
    -------
    float
        The depth of cut ``d = n (z2 - S)`` [m].
    """
    Om = u[U_OMEGA]
    H0 = u[U_HOOK]
    m1 = p[Q_M1]
    m2 = p[Q_M2]
    ka = p[Q_KA]
    kt = p[Q_KT]
    kb = p[Q_KB]
    L = p[Q_L]
    ca = p[Q_CA]
    ct = p[Q_CT]
    cb = p[Q_CB]
    g = p[Q_G]
    sa1 = fm.sin(p[Q_INCL1])
    ca1 = fm.cos(p[Q_INCL1])
    sa2 = fm.sin(p[Q_INCL2])
    ca2 = fm.cos(p[Q_INCL2])
    geo = p[Q_GEO]
    klc = p[Q_KLC]
    n = p[P_N]
    period = 2.0 * math.pi / n
    x1, y1, z1, p1 = y[X1], y[Y1], y[Z1], y[P1]
    x2, y2, z2, p2 = y[X2], y[Y2], y[Z2], y[P2]
    vx1, vy1, vz1, w1 = y[VX1], y[VY1], y[VZ1], y[W1]
    vx2, vy2, vz2, w2 = y[VX2], y[VY2], y[VZ2], y[W2]
    th0, xw, yw = y[TH0], y[XW], y[YW]

    # lateral stiffness: bending (the paper's Eq. 39-41) + geometric stiffness of the axial
    # tension (H_0 above disk 1, N_b = k_a (z2 - z1) below it), V = 1/2 q^T K q
    Nb = geo * ka * (z2 - z1)
    Hg = geo * H0
    K11 = kb + 2.4 * (Hg + Nb) / L
    K12 = -0.5 * kb + (-0.2 * Hg - 2.2 * Nb) / L
    K22 = 0.25 * kb + (0.1 * Hg + 2.1 * Nb) / L
    gbx = (2.4 * x1 * x1 - 4.4 * x1 * x2 + 2.1 * x2 * x2) / L
    gby = (2.4 * y1 * y1 - 4.4 * y1 * y2 + 2.1 * y2 * y2) / L
    fgeo = 0.5 * geo * ka * (gbx + gby)  # axial pull of the lateral deflection
    Fx1 = m1 * g * sa1 - K11 * x1 - K12 * x2 - cb * vx1
    Fy1 = -K11 * y1 - K12 * y2 - cb * vy1
    Fx2 = m2 * g * sa2 - K12 * x1 - K22 * x2 - cb * vx2 - klc * (x2 - xw)
    Fy2 = -K12 * y1 - K22 * y2 - cb * vy2 - klc * (y2 - yw)
    # axial (the hook load H_0 holds the top: the paper's Eq. 32-33)
    Fz1 = m1 * g * ca1 - H0 + ka * (z2 - z1) + fgeo - ca * vz1
    Fz2 = m2 * g * ca2 - ka * (z2 - z1) - fgeo - ca * vz2
    # torsion (the top turns at Omega_0: the paper's Eq. 35-36)
    T1 = -kt * (p1 - th0) + kt * (p2 - p1) - ct * w1
    T2 = -kt * (p2 - p1) - ct * w2
    # bit-rock (shared law, shared profile)
    d = n * (z2 - S)
    bit_forces(d, vz2, w2, p, frc)
    Fz2 -= frc[F_WOB]
    T2 -= frc[F_TOB]
    # wall contact of both disks
    wo1 = np.empty(6)
    wo2 = np.empty(6)
    wg1 = np.empty((4, 6))
    wg2 = np.empty((4, 6))
    _wall(x1, y1, vx1, vy1, w1, vz1, p[Q_R1], p[Q_C1], p[Q_KW], p[Q_CW], p[Q_MUK1], p[Q_MUS1],
          p[Q_VST], p[Q_VF], wo1, wg1)
    _wall(x2, y2, vx2, vy2, w2, vz2, p[Q_R2], p[Q_C2], p[Q_KW], p[Q_CW], p[Q_MUK2], p[Q_MUS2],
          p[Q_VST], p[Q_VF], wo2, wg2)
    Fx1 += wo1[0]
    Fy1 += wo1[1]
    Fz1 += wo1[2]
    T1 += wo1[3]
    Fx2 += wo2[0]
    Fy2 += wo2[1]
    Fz2 += wo2[2]
    T2 += wo2[3]

    # eccentric-mass inertia: J phi'' = T + e (sin phi F_x - cos phi F_y), then
    # x'' = F_x/m + e (sin phi phi'' + cos phi w^2), y'' = F_y/m + e (-cos phi phi'' + sin phi w^2)
    e1 = p[Q_E1]
    e2 = p[Q_E2]
    J1 = p[Q_J1]
    J2 = p[Q_J2]
    s1 = fm.sin(p1)
    c1 = fm.cos(p1)
    s2 = fm.sin(p2)
    c2 = fm.cos(p2)
    a1 = (T1 + e1 * (s1 * Fx1 - c1 * Fy1)) / J1
    a2 = (T2 + e2 * (s2 * Fx2 - c2 * Fy2)) / J2
    for i in range(NQ):
        f[i] = y[NQ + i]
    f[VX1] = Fx1 / m1 + e1 * (s1 * a1 + c1 * w1 * w1)
    f[VY1] = Fy1 / m1 + e1 * (-c1 * a1 + s1 * w1 * w1)
    f[VZ1] = Fz1 / m1
    f[W1] = a1
    f[VX2] = Fx2 / m2 + e2 * (s2 * a2 + c2 * w2 * w2)
    f[VY2] = Fy2 / m2 + e2 * (-c2 * a2 + s2 * w2 * w2)
    f[VZ2] = Fz2 / m2
    f[W2] = a2
    f[TH0] = Om
    # lateral wall memory: d(r_w)/d(phi2) = (r_2 - r_w) / P (first-order angle-domain delay)
    rate = abs(w2) / period
    f[XW] = rate * (x2 - xw)
    f[YW] = rate * (y2 - yw)
    if not want_jac:
        return d

    for i in range(NX):
        for j in range(NX):
            jac[i, j] = 0.0
    for i in range(NQ):
        jac[i, NQ + i] = 1.0
    # rows NQ.. first hold the generalised-force gradients dF/dy, transformed below
    # lateral elastic + damping + side cutting
    dK11 = 2.4 * geo * ka / L  # d K11 / d z2 (= -d/d z1)
    dK12 = -2.2 * geo * ka / L
    dK22 = 2.1 * geo * ka / L
    for (rq1, rq2, q1, q2, rv1, rv2) in ((VX1, VX2, x1, x2, X1, X2), (VY1, VY2, y1, y2, Y1, Y2)):
        jac[rq1, rv1] = -K11
        jac[rq1, rv2] = -K12
        jac[rq2, rv1] = -K12
        jac[rq2, rv2] = -K22
        jac[rq1, NQ + rv1] = -cb
        jac[rq2, NQ + rv2] = -cb
        gz1 = -(dK11 * q1 + dK12 * q2)
        gz2 = -(dK12 * q1 + dK22 * q2)
        jac[rq1, Z2] = gz1
        jac[rq1, Z1] = -gz1
        jac[rq2, Z2] = gz2
        jac[rq2, Z1] = -gz2
        # axial rows: F_z1 += fgeo, F_z2 -= fgeo; d fgeo / d q = -(the lateral z-gradients)
        jac[VZ1, rv1] += -gz1
        jac[VZ1, rv2] += -gz2
        jac[VZ2, rv1] += gz1
        jac[VZ2, rv2] += gz2
    jac[VX2, X2] -= klc
    jac[VX2, XW] = klc
    jac[VY2, Y2] -= klc
    jac[VY2, YW] = klc
    # axial
    jac[VZ1, Z1] = -ka
    jac[VZ1, Z2] = ka
    jac[VZ1, VZ1] = -ca
    jac[VZ2, Z1] = ka
    jac[VZ2, Z2] = -ka - frc[F_DWOB_DD] * n
    jac[VZ2, VZ2] = -ca - frc[F_DWOB_DV]
    jac[VZ2, P2] = frc[F_DWOB_DD] * n * Sp
    # torsion
    jac[W1, P1] = -2.0 * kt
    jac[W1, P2] = kt
    jac[W1, TH0] = kt
    jac[W1, W1] = -ct
    jac[W2, P1] = kt
    jac[W2, P2] = -kt + frc[F_DTOB_DD] * n * Sp
    jac[W2, Z2] = -frc[F_DTOB_DD] * n
    jac[W2, VZ2] = -frc[F_DTOB_DV]
    jac[W2, W2] = -ct - frc[F_DTOB_DW]
    # wall contact
    for (wg, ix, iy, ivx, ivy, iw, ivz) in ((wg1, X1, Y1, VX1, VY1, W1, VZ1),
                                            (wg2, X2, Y2, VX2, VY2, W2, VZ2)):
        cols = (ix, iy, ivx, ivy, iw, ivz)
        for j in range(6):
            jac[ivx, cols[j]] += wg[0, j]
            jac[ivy, cols[j]] += wg[1, j]
            jac[ivz, cols[j]] += wg[2, j]
            jac[iw, cols[j]] += wg[3, j]
    # eccentric-mass transformation of the force rows into acceleration rows
    tmp = np.empty(NX)
    for (ix, iy, iz, ip, m, e, J, s, c, a, w, Fx, Fy) in (
            (VX1, VY1, VZ1, W1, m1, e1, J1, s1, c1, a1, w1, Fx1, Fy1),
            (VX2, VY2, VZ2, W2, m2, e2, J2, s2, c2, a2, w2, Fx2, Fy2)):
        pos = ip - NQ  # the angle's column
        for j in range(NX):
            tmp[j] = (jac[ip, j] + e * (s * jac[ix, j] - c * jac[iy, j])) / J
        tmp[pos] += e * (c * Fx + s * Fy) / J
        for j in range(NX):
            jac[ix, j] = jac[ix, j] / m + e * s * tmp[j]
            jac[iy, j] = jac[iy, j] / m - e * c * tmp[j]
            jac[iz, j] = jac[iz, j] / m
            jac[ip, j] = tmp[j]
        jac[ix, pos] += e * (c * a - s * w * w)
        jac[ix, ip] += 2.0 * e * c * w
        jac[iy, pos] += e * (s * a + c * w * w)
        jac[iy, ip] += 2.0 * e * s * w
    sg = 1.0 if w2 > 0.0 else (-1.0 if w2 < 0.0 else 0.0)
    jac[XW, X2] = rate
    jac[XW, XW] = -rate
    jac[XW, W2] = sg * (x2 - xw) / period
    jac[YW, Y2] = rate
    jac[YW, YW] = -rate
    jac[YW, W2] = sg * (y2 - yw) / period
    return d


def energy(y, u, p) -> float:
    """Mechanical energy ``T + V`` [J] of state ``y`` (the Lagrangian's parts, module
    docstring): kinetic energy of the eccentric disks, bending + geometric, axial and
    torsional strain energy, gravity, the hook load's potential ``H_0 z_1`` and the wall
    springs.  Without drive (``Omega_0 = 0``), bit forces (off bottom) and side cutting
    (``k_lc = 0``) it can only decrease (tested)."""
    y = np.asarray(y, dtype=np.float64)
    H0 = float(u[U_HOOK])
    m = (p[Q_M1], p[Q_M2])
    J = (p[Q_J1], p[Q_J2])
    e = (p[Q_E1], p[Q_E2])
    T = 0.0
    for k, (ix, iy, iz, ip) in enumerate(((X1, Y1, Z1, P1), (X2, Y2, Z2, P2))):
        vx, vy, vz, w, ph = y[NQ + ix], y[NQ + iy], y[NQ + iz], y[NQ + ip], y[ip]
        gx = vx - e[k] * fm.sin(ph) * w
        gy = vy + e[k] * fm.cos(ph) * w
        T += 0.5 * m[k] * (gx * gx + gy * gy + vz * vz) + 0.5 * J[k] * w * w
    ka, kt, kb, L, geo = p[Q_KA], p[Q_KT], p[Q_KB], p[Q_L], p[Q_GEO]
    Nb = geo * ka * (y[Z2] - y[Z1])
    Hg = geo * H0
    K11 = kb + 2.4 * (Hg + Nb) / L
    K12 = -0.5 * kb + (-0.2 * Hg - 2.2 * Nb) / L
    K22 = 0.25 * kb + (0.1 * Hg + 2.1 * Nb) / L
    V = 0.0
    for q1, q2 in ((y[X1], y[X2]), (y[Y1], y[Y2])):
        V += 0.5 * K11 * q1 * q1 + K12 * q1 * q2 + 0.5 * K22 * q2 * q2
    V += 0.5 * ka * (y[Z2] - y[Z1]) ** 2
    V += 0.5 * kt * (y[P1] - y[TH0]) ** 2 + 0.5 * kt * (y[P2] - y[P1]) ** 2
    g = p[Q_G]
    V -= m[0] * g * (y[Z1] * fm.cos(p[Q_INCL1]) + y[X1] * fm.sin(p[Q_INCL1]))
    V -= m[1] * g * (y[Z2] * fm.cos(p[Q_INCL2]) + y[X2] * fm.sin(p[Q_INCL2]))
    V += H0 * y[Z1]
    for ix, iy, ic in ((X1, Y1, Q_C1), (X2, Y2, Q_C2)):
        pen = math.hypot(y[ix], y[iy]) - p[ic]
        if pen > 0.0:
            V += 0.5 * p[Q_KW] * pen * pen
    return T + V


# ----------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class Pipe:
    """Drill pipe between the top drive and the BHA (the paper's Eq. 30, 43)."""

    L_p: float = 1000.0  #: drill-pipe length [m]
    D_p1: float = 0.127  #: outer diameter [m] (5 in drill pipe)
    D_p2: float = 0.1086  #: inner diameter [m] (5 in, 19.5 lb/ft: 4.276 in)
    E: float = 207e9  #: Young's modulus [Pa] (steel)
    G: float = 79.3e9  #: shear modulus [Pa] (steel, nu = 0.305)
    rho: float = 7850.0  #: density [kg/m^3] (steel)
    R_tj: float = 0.0841  #: contact radius of disk 1 [m] (6 5/8 in tool joint)
    e_1: float = 5e-3  #: mass eccentricity of disk 1 [m]

    def __post_init__(self):
        check_fields(self, ("L_p", "D_p1", "E", "G", "rho", "R_tj"), ("D_p2", "e_1"))
        if not self.D_p2 < self.D_p1:
            raise ValueError(f"Pipe.D_p2 (inner) must be < D_p1 (outer), got {self.D_p2!r} "
                             f">= {self.D_p1!r}")

    @property
    def A(self) -> float:
        """Cross-section ``pi/4 (D_p1^2 - D_p2^2)`` [m^2] (the paper's Eq. 30)."""
        return math.pi / 4.0 * (self.D_p1**2 - self.D_p2**2)

    @property
    def I_0(self) -> float:
        """Polar moment of area ``pi/32 (D_p1^4 - D_p2^4)`` [m^4] (the paper's Eq. 30)."""
        return math.pi / 32.0 * (self.D_p1**4 - self.D_p2**4)

    @property
    def I_x(self) -> float:
        """Second moment of area ``pi/64 (D_p1^4 - D_p2^4)`` [m^4] (the paper's Eq. 30)."""
        return math.pi / 64.0 * (self.D_p1**4 - self.D_p2**4)


@dataclass(frozen=True)
class BHA:
    """Bottom-hole assembly (drill collars) lumped with the bit into disk 2."""

    L_b: float = 100.0  #: collar length [m]
    D_c1: float = 0.2413  #: collar outer diameter [m] (9 1/2 in)
    D_c2: float = 0.0762  #: collar inner diameter [m] (3 in)
    e_2: float = 2e-3  #: mass eccentricity of disk 2 [m]

    def __post_init__(self):
        check_fields(self, ("L_b", "D_c1"), ("D_c2", "e_2"))
        if not self.D_c2 < self.D_c1:
            raise ValueError(f"BHA.D_c2 (inner) must be < D_c1 (outer), got {self.D_c2!r} "
                             f">= {self.D_c1!r}")


@dataclass(frozen=True)
class Damping:
    """Viscous mud damping on each disk (the paper's Eq. 28: one coefficient per motion)."""

    c_a: float = 2.0e4  #: axial [N s/m]
    c_t: float = 20.0  #: torsional [N m s]
    c_b: float = 2.0e4  #: lateral (bending) [N s/m]

    def __post_init__(self):
        check_fields(self, (), ("c_a", "c_t", "c_b"))


@dataclass(frozen=True)
class Borehole:
    """Borehole wall: clearance, contact stiffness and damping, dry friction."""

    incl_1_deg: float = 0.0  #: hole inclination at disk 1 from the vertical [deg]
    incl_2_deg: float = 30.0  #: hole inclination at disk 2 from the vertical [deg]
    R_w1: float = 0.2429  #: wall radius at disk 1 [m] (20 in casing, ID 19.124 in)
    k_w: float = 1.0e8  #: wall contact stiffness [N/m]
    c_w: float = 3.0e5  #: wall contact damping [N s/m]
    mu_k1: float = 0.25  #: kinetic friction, tool joint on casing [-]
    mu_s1: float = 0.35  #: static friction, tool joint on casing [-]
    mu_k2: float = 0.30  #: kinetic friction, collars on open hole [-]
    mu_s2: float = 0.45  #: static friction, collars on open hole [-]
    v_st: float = 0.3  #: Stribeck velocity of the static-to-kinetic decay [m/s]
    v_f: float = 1e-3  #: friction direction regularisation speed [m/s]

    def __post_init__(self):
        check_fields(self, ("R_w1", "k_w", "v_st", "v_f"), ("c_w", "mu_k1", "mu_s1", "mu_k2",
                                                            "mu_s2", "incl_1_deg", "incl_2_deg"))
        for name in ("incl_1_deg", "incl_2_deg"):
            if getattr(self, name) >= 90.0:
                raise ValueError(f"Borehole.{name} must be in [0, 90) deg, got "
                                 f"{getattr(self, name)!r}")


@dataclass(frozen=True)
class LateralCutting:
    """Side cutting of the bit gauge (regenerative, first-order angle-domain delay)."""

    h_g: float = 0.05  #: effective gauge height [m]: k_lc = eps h_g

    def __post_init__(self):
        check_fields(self, (), ("h_g",))


@dataclass(frozen=True)
class Operation:
    """The operating point: top-drive speed and weight on bit of the stationary motion."""

    omega_0: float = 60.0 * math.pi / 30.0  #: top-drive speed set-point [rad/s] (60 rpm)
    wob_0: float = 60e3  #: weight on bit of the stationary motion [N]

    def __post_init__(self):
        check_fields(self, ("omega_0", "wob_0"))


_GROUPS = ("pipe", "bha", "damping", "borehole", "lateral", "operation", "bit", "rock",
           "friction")


@dataclass(frozen=True)
class Liu8DOFParams:
    """All parameters of the 8-DOF model, with the paper's derived quantities.

    ``replace(**changes)`` takes any field name of any group, e.g.
    ``Liu8DOFParams().replace(L_p=2000.0, e_2=0.05, mu_k2=0.2)``.
    """

    pipe: Pipe = field(default_factory=Pipe)
    bha: BHA = field(default_factory=BHA)
    damping: Damping = field(default_factory=Damping)
    borehole: Borehole = field(default_factory=Borehole)
    lateral: LateralCutting = field(default_factory=LateralCutting)
    operation: Operation = field(default_factory=Operation)
    bit: Bit = field(default_factory=Bit)
    rock: Rock = field(default_factory=Rock)
    friction: Friction = field(default_factory=Friction)
    g: float = 9.8  #: gravity [m/s^2] (the paper's value)
    geometric_stiffness: bool = True  #: the axial-tension (geometric) lateral stiffness

    def __post_init__(self):
        check_fields(self, ("g",))
        for gname, cls in zip(_GROUPS, (Pipe, BHA, Damping, Borehole, LateralCutting,
                                         Operation, Bit, Rock, Friction)):
            if not isinstance(getattr(self, gname), cls):
                raise ValueError(f"Liu8DOFParams.{gname} must be a {cls.__name__}, got "
                                 f"{type(getattr(self, gname)).__name__}")
        if not isinstance(self.geometric_stiffness, (bool, np.bool_)):
            raise ValueError(f"Liu8DOFParams.geometric_stiffness must be True or False, got "
                             f"{self.geometric_stiffness!r}")
        if self.bha.D_c1 / 2.0 >= self.bit.R_b:
            raise ValueError(f"the collars (radius {self.bha.D_c1 / 2:.4g} m) must be smaller "
                             f"than the hole (bit radius R_b = {self.bit.R_b:.4g} m)")
        if self.pipe.R_tj >= self.borehole.R_w1:
            raise ValueError(f"the tool joint (R_tj = {self.pipe.R_tj:.4g} m) must be smaller "
                             f"than the wall radius at disk 1 (R_w1 = {self.borehole.R_w1:.4g} m)")

    def replace(self, **changes) -> "Liu8DOFParams":
        """A copy with fields of any group replaced (validated)."""
        owner = {f.name: g for g in _GROUPS for f in fields(getattr(self, g))}
        own = {f.name for f in fields(self)}
        per_group: dict = {}
        for key, val in changes.items():
            if key in own:
                continue
            if key not in owner:
                raise ValueError(f"unknown Liu8DOF parameter {key!r}")
            per_group.setdefault(owner[key], {})[key] = val
        top = {k: v for k, v in changes.items() if k in own}
        top.update({g: dataclasses.replace(getattr(self, g), **kw)
                    for g, kw in per_group.items()})
        return dataclasses.replace(self, **top)

    # -- seed quantities (Eq. 29, 30, 43) -----------------------------------------------
    @property
    def k_a(self) -> float:
        """Axial stiffness of each pipe half ``2 E A / L_p`` [N/m] (the paper's Eq. 43)."""
        return 2.0 * self.pipe.E * self.pipe.A / self.pipe.L_p

    @property
    def k_t(self) -> float:
        """Torsional stiffness of each pipe half ``2 G I_0 / L_p`` [N m/rad] (the paper's Eq. 43)."""
        return 2.0 * self.pipe.G * self.pipe.I_0 / self.pipe.L_p

    @property
    def k_b(self) -> float:
        """Bending stiffness ``48 E I_x / L_p^3`` [N/m] (the paper's Eq. 43)."""
        return 48.0 * self.pipe.E * self.pipe.I_x / self.pipe.L_p**3

    @property
    def m_bha(self) -> float:
        """Collar mass ``rho pi/4 (D_c1^2 - D_c2^2) L_b`` [kg]."""
        b = self.bha
        return self.pipe.rho * math.pi / 4.0 * (b.D_c1**2 - b.D_c2**2) * b.L_b

    @property
    def J_bha(self) -> float:
        """Collar polar inertia ``rho pi/32 (D_c1^4 - D_c2^4) L_b`` [kg m^2]."""
        b = self.bha
        return self.pipe.rho * math.pi / 32.0 * (b.D_c1**4 - b.D_c2**4) * b.L_b

    @property
    def m_1(self) -> float:
        """Disk 1 mass: half the pipe ``rho A L_p / 2`` [kg]."""
        return self.pipe.rho * self.pipe.A * self.pipe.L_p / 2.0

    @property
    def m_2(self) -> float:
        """Disk 2 mass: the collars and a quarter of the pipe [kg]."""
        return self.m_bha + self.pipe.rho * self.pipe.A * self.pipe.L_p / 4.0

    @property
    def J_1(self) -> float:
        """Disk 1 polar inertia ``rho I_0 L_p / 2`` [kg m^2]."""
        return self.pipe.rho * self.pipe.I_0 * self.pipe.L_p / 2.0

    @property
    def J_2(self) -> float:
        """Disk 2 polar inertia: the collars and a quarter of the pipe [kg m^2]."""
        return self.J_bha + self.pipe.rho * self.pipe.I_0 * self.pipe.L_p / 4.0

    @property
    def clearance_1(self) -> float:
        """Radial clearance of disk 1 (tool joint to casing) [m]."""
        return self.borehole.R_w1 - self.pipe.R_tj

    @property
    def clearance_2(self) -> float:
        """Radial clearance of disk 2 (collar to the hole of bit radius ``R_b``) [m]."""
        return self.bit.R_b - self.bha.D_c1 / 2.0

    @property
    def k_lc(self) -> float:
        """Lateral cutting stiffness ``eps h_g`` [N/m]."""
        return self.rock.eps * self.lateral.h_g

    @property
    def weight(self) -> float:
        """Weight of the two disks along the hole ``(m_1 + m_2) g cos(alpha)`` [N] (the hook
        load when hanging, friction aside)."""
        b = self.borehole
        return self.g * (self.m_1 * fm.cos(math.radians(b.incl_1_deg))
                         + self.m_2 * fm.cos(math.radians(b.incl_2_deg)))

    @property
    def blade_angle(self) -> float:
        """Blade spacing ``2 pi / n`` [rad] (the regenerative delay, in bit angle)."""
        return 2.0 * math.pi / self.bit.n_blades

    def hook_for_wob(self, wob: float) -> float:
        """Hook load [N] that puts ``wob`` [N] on the bit in static equilibrium (wall
        friction aside)."""
        return self.weight - wob

    def _bit_array(self) -> np.ndarray:
        return RigParams(bit=self.bit, rock=self.rock, friction=self.friction).to_array()

    def depth_for_wob(self, wob: float, omega: float) -> float:
        """Depth of cut per revolution ``d`` [m] at which the shared bit-rock law gives
        ``wob`` [N] while drilling steadily at ``omega`` [rad/s] (the feed ``d omega /
        2 pi``); Newton on :func:`drill_env.sim.bitrock.bit_forces` (phase I or II)."""
        pa = self._bit_array()
        out = np.empty(NF)
        c_w = self.bit.zeta * self.rock.eps * self.bit.R_b
        d = wob / (c_w + self.rock.k_c)
        for _ in range(100):
            bit_forces(d, d * omega / (2.0 * math.pi), omega, pa, out)
            slope = out[F_DWOB_DD] + out[F_DWOB_DV] * omega / (2.0 * math.pi)
            step = (wob - out[F_WOB]) / slope
            d = max(d + step, 0.5 * d)
            if abs(step) < 1e-15:
                break
        bit_forces(d, d * omega / (2.0 * math.pi), omega, pa, out)
        if not abs(out[F_WOB] - wob) <= 1e-6 * wob:
            raise ValueError(f"no steady depth of cut gives WOB = {wob!r} N at "
                             f"{omega!r} rad/s")
        return d

    @property
    def v_0(self) -> float:
        """Rate of penetration of the stationary motion ``d omega_0 / 2 pi`` [m/s]."""
        op = self.operation
        return self.depth_for_wob(op.wob_0, op.omega_0) * op.omega_0 / (2.0 * math.pi)

    def to_array(self) -> np.ndarray:
        """The flat float64 vector :func:`rhs` reads: the bit/rock/friction slots of
        :meth:`drill_env.sim.params.RigParams.to_array` (read by the shared bit-rock law),
        then the model slots ``Q_*``."""
        a = np.zeros(NPAR)
        a[:NP] = self._bit_array()
        a[Q_M1], a[Q_M2], a[Q_J1], a[Q_J2] = self.m_1, self.m_2, self.J_1, self.J_2
        a[Q_E1], a[Q_E2] = self.pipe.e_1, self.bha.e_2
        a[Q_KA], a[Q_KT], a[Q_KB], a[Q_L] = self.k_a, self.k_t, self.k_b, self.pipe.L_p
        a[Q_CA], a[Q_CT], a[Q_CB] = self.damping.c_a, self.damping.c_t, self.damping.c_b
        a[Q_C1], a[Q_C2] = self.clearance_1, self.clearance_2
        a[Q_R1], a[Q_R2] = self.pipe.R_tj, self.bha.D_c1 / 2.0
        w = self.borehole
        a[Q_KW], a[Q_CW], a[Q_VST], a[Q_VF] = w.k_w, w.c_w, w.v_st, w.v_f
        a[Q_MUK1], a[Q_MUS1], a[Q_MUK2], a[Q_MUS2] = w.mu_k1, w.mu_s1, w.mu_k2, w.mu_s2
        a[Q_INCL1] = math.radians(w.incl_1_deg)
        a[Q_INCL2] = math.radians(w.incl_2_deg)
        a[Q_KLC], a[Q_G] = self.k_lc, self.g
        a[Q_GEO] = 1.0 if self.geometric_stiffness else 0.0
        a[Q_WD], a[Q_VD] = self.operation.omega_0, self.v_0
        return a


# ----------------------------------------------------------------------------- integrand
@nb.njit(cache=True)
def integrand(y, u, frc, p, out):
    """Episode integrands (the contract of :mod:`drill_env.models.base`): disk 2 is the
    BHA and the bit, so slots 1 and 2 are both ``(1 - v_bit/v_d)^2``."""
    w = y[W2]
    ew = 1.0 - w / p[Q_WD]
    ev = 1.0 - y[VZ2] / p[Q_VD]
    out[0] = ew * ew
    out[1] = ev * ev
    out[2] = ev * ev
    out[3] = frc[F_TOB] * w
    out[4] = frc[F_WOB] * y[VZ2]
    out[5] = 1.0 if w < STICK_THRESHOLD * p[Q_WD] else 0.0
    out[6] = 1.0 if frc[F_PHASE] == 0.0 else 0.0
    out[7] = w


# ----------------------------------------------------------------------------- whirl
#: a disk "whirls" (instantaneously) when its centre circles the hole axis faster than
#: this fraction of the drive speed (a disk rocking on the wall in stick-slip stays
#: below it; backward rolling is ~0.5, synchronous whirl 1), off the axis by more than
#: WHIRL_MIN_R of its clearance; :func:`whirl_summary` classifies a record by its net turns
WHIRL_MIN_RATE = 0.25
WHIRL_MIN_R = 0.25


def whirl(x, y, vx, vy, w, clearance, omega_0):
    """Whirl and wall-contact diagnostics of one disk (arrays or scalars, SI).

    Parameters
    ----------
    x, y, vx, vy : lateral position [m] and velocity [m/s] of the disk centre.
    w : the disk's rotation speed [rad/s] (sets what "forward" means).
    clearance : radial clearance to the wall [m].
    omega_0 : drive speed set-point [rad/s] (scales the whirl-rate threshold).

    Returns
    -------
    dict
        ``r`` whirl radius (distance from the hole axis) [m], ``contact`` (True beyond
        the clearance), ``rate`` whirl rate ``(x vy - y vx) / r^2`` [rad/s] (the angular
        speed of the centre about the hole axis), ``direction``: +1 forward whirl (the
        centre circles the way the disk turns), -1 backward, 0 none (``|rate| <
        WHIRL_MIN_RATE omega_0`` or ``r < WHIRL_MIN_R clearance``).
    """
    x, y, vx, vy, w = (np.asarray(a, dtype=np.float64) for a in (x, y, vx, vy, w))
    r = np.hypot(x, y)
    rate = np.where(r > 0.0, (x * vy - y * vx) / np.maximum(r * r, 1e-300), 0.0)
    moving = (np.abs(rate) > WHIRL_MIN_RATE * omega_0) & (r > WHIRL_MIN_R * clearance)
    sense = np.where(w < 0.0, -1.0, 1.0)
    direction = np.where(moving, np.sign(rate) * sense, 0.0).astype(np.int64)
    return {"r": r, "contact": r > clearance, "rate": rate, "direction": direction}


def whirl_summary(t, x, y, clearance, w=None):
    """Whirl and contact events of one disk over a record (``t`` [s], positions [m]).

    Returns ``contact_fraction``, ``contact_events`` (rising edges of the contact flag;
    contact at the first sample counts as one),
    ``whirl_turns`` (net revolutions of the centre about the hole axis, signed in the
    sense of the disk's mean rotation ``w``; > 0 forward, < 0 backward), ``whirl_rate``
    (mean [rad/s], same sign), ``direction`` ("forward", "backward" or "none": at least
    one net revolution, or less) and ``r_mean``, ``r_max`` [m].
    """
    t, x, y = (np.asarray(a, dtype=np.float64) for a in (t, x, y))
    if t.size < 2:
        raise ValueError("whirl_summary needs at least two samples")
    r = np.hypot(x, y)
    c = r > clearance
    ang = np.unwrap(np.arctan2(y, x))
    sense = 1.0 if w is None or np.mean(w) >= 0 else -1.0
    turns = sense * (ang[-1] - ang[0]) / (2.0 * math.pi)
    span = t[-1] - t[0]
    direction = "forward" if turns >= 1.0 else ("backward" if turns <= -1.0 else "none")
    return {"contact_fraction": float(np.mean(c)),
            "contact_events": int(np.count_nonzero(c[1:] & ~c[:-1]) + int(c[0])),
            "whirl_turns": float(turns),
            "whirl_rate": float(2.0 * math.pi * turns / span) if span > 0 else 0.0,
            "direction": direction, "r_mean": float(np.mean(r)), "r_max": float(np.max(r))}


# ----------------------------------------------------------------------------- model
STATE_UNITS = ("m", "m", "m", "rad", "m", "m", "m", "rad", "m/s", "m/s", "m/s", "rad/s", "m/s",
               "m/s", "m/s", "rad/s", "rad", "m", "m")
INPUT_NAMES = ("omega_top", "hook_load")
INPUT_UNITS = ("rad/s", "N")


class Liu8DOFModel(Model):
    """The Liu et al. 2013 8-DOF model (module docstring) on the shared machinery.

    Parameters
    ----------
    params : Liu8DOFParams, optional
    **changes
        Any field of any parameter group (:meth:`Liu8DOFParams.replace`), e.g.
        ``Liu8DOFModel(omega_0=20.0, incl_2_deg=10.0)``.
    """

    name = "liu8dof"
    params_class = Liu8DOFParams
    state_names = STATE_NAMES
    state_units = STATE_UNITS
    input_names = INPUT_NAMES
    input_units = INPUT_UNITS
    i_theta, i_xbit, i_w, i_v = P2, Z2, W2, VZ2
    time_unit = "s"
    default_h_max = 2e-3
    default_tol = 1e-4
    control_dt = 0.05
    settle_time = 60.0
    rhs = staticmethod(rhs)
    integrand = staticmethod(integrand)

    def __init__(self, params=None, **changes):
        if params is None:
            params = Liu8DOFParams()
        elif not isinstance(params, Liu8DOFParams):
            raise ValueError(f"params must be a Liu8DOFParams, got {type(params).__name__}")
        if changes:
            params = params.replace(**changes)
        super().__init__(params)
        self._stationary_cache = None

    @property
    def n_blades(self) -> int:
        return int(self.params.bit.n_blades)

    def setpoints(self) -> tuple[float, float]:
        """``(omega_0, v_0)``: drive speed and the stationary rate of penetration."""
        return float(self.p[Q_WD]), float(self.p[Q_VD])

    def nominal_inputs(self) -> np.ndarray:
        """``(omega_0, H_0)`` with the hook load of the stationary motion."""
        return self._stationary_solution()[1].copy()

    def input_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Drive speed ``0 .. 4 omega_0``; hook load from ``weight - 2 WOB_0`` (twice the
        weight on bit; not below 0: a hook cannot push) to the whole weight (bit off
        bottom)."""
        om, hook = self.nominal_inputs()
        wob = self.params.operation.wob_0
        lo = np.array([0.0, max(min(hook, self.params.weight) - wob, 0.0)])
        hi = np.array([4.0 * om, max(hook + wob, self.params.weight)])
        return lo, hi

    def _stationary_solution(self):
        """The stationary motion of the balanced string (eccentricities 0): Newton on the
        accelerations over the lateral positions, the pipe stretch and twists and the
        hook load, for the WOB set-point (the Newton steps solved by
        :func:`drill_env._support.fixedla.solve`: the same bits on every machine).  Returns
        ``(y, u, d)`` (``phi2 = 0``)."""
        if self._stationary_cache is not None:
            return self._stationary_cache
        P = self.params
        om = P.operation.omega_0
        d = P.depth_for_wob(P.operation.wob_0, om)
        v = d * om / (2.0 * math.pi)
        p = self.p.copy()
        p[Q_E1] = p[Q_E2] = 0.0
        n = float(self.n_blades)
        y = np.zeros(NX)
        y[VZ1] = y[VZ2] = v
        y[W1] = y[W2] = om
        rows = np.array([VX1, VY1, VX2, VY2, VZ1, VZ2, W1, W2])
        c2 = P.clearance_2
        k_w = P.borehole.k_w
        sa1, sa2 = (fm.sin(math.radians(a)) for a in (P.borehole.incl_1_deg,
                                                        P.borehole.incl_2_deg))
        x2 = c2 + P.m_2 * P.g * sa2 / k_w if sa2 > 0 else 0.0
        x1 = P.clearance_1 + P.m_1 * P.g * sa1 / k_w if sa1 > 0 else 0.43 * x2
        hook = P.hook_for_wob(P.operation.wob_0)
        q = np.array([x1, 0.0, x2, 0.0, (P.m_2 * P.g - P.operation.wob_0) / P.k_a,
                      (P.operation.wob_0 * P.bit.R_b / 2.0) / P.k_t, 0.0, hook])
        scale = np.array([1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-2, 1e-2, 1e2])
        f = np.empty(NX)
        jac = np.zeros((NX, NX))
        frc = np.empty(NF)
        u = np.empty(NU)

        def resid(q):
            y[X1], y[Y1], y[X2], y[Y2], y[Z2] = q[0], q[1], q[2], q[3], q[4]
            y[XW], y[YW] = q[2], q[3]
            y[P1], y[TH0] = q[5], q[6]
            u[U_OMEGA], u[U_HOOK] = om, q[7]
            rhs(y, 0.0, u, q[4] - d / n, v / om, p, f, jac, frc, False)
            return f[rows] * np.array([P.m_1, P.m_1, P.m_2, P.m_2, P.m_1, P.m_2, P.J_1, P.J_2])

        for _ in range(60):
            r0 = resid(q)
            J = np.empty((8, 8))
            for j in range(8):
                h = 1e-6 * scale[j]
                qp, qm = q.copy(), q.copy()
                qp[j] += h
                qm[j] -= h
                J[:, j] = (resid(qp) - resid(qm)) / (2.0 * h)
            # fixed-order LU, not LAPACK's lstsq: the stationary motion is the start of
            # every episode, and LAPACK's last bits depend on the BLAS kernel
            step = _fixed_solve(J, -r0)
            lim = np.max(np.abs(step[:4])) / (0.02 * max(c2, 1e-3))
            q = q + step / max(1.0, lim)
            if np.all(np.abs(step) < 1e-12 * (scale * 1e3)):
                break
        r = resid(q)
        if not np.all(np.abs(r) < 1e-6 * (P.weight + P.k_t)):
            raise ValueError(f"no stationary motion found for these parameters (residual "
                             f"{np.max(np.abs(r)):.3g})")
        y_s = y.copy()
        u_s = u.copy()
        self._stationary_cache = (y_s, u_s, d)
        return self._stationary_cache

    def stationary(self, n_cells: int = DEFAULT_CELLS) -> ModelState:
        """The stationary (steady drilling) motion at ``t = 0``: both disks turning at
        ``omega_0`` and sinking at ``v_0``, the bit on the helix it cut, the disks at their
        quasi-static lateral positions (resting on the low side of an inclined hole,
        displaced sideways by the wall friction).  It is exact for balanced disks
        (``e_1 = e_2 = 0``); the eccentric masses whirl synchronously from it."""
        y0, u0, _ = self._stationary_solution()
        om, v = y0[W2], y0[VZ2]
        th, prof, meta = helix_profile(n_cells, self.period, y0[Z2], v, om)
        y = y0.copy()
        y[P1] += th
        y[TH0] += th
        y[P2] = th
        return ModelState(0.0, y, prof, meta, u0.copy())

    def err_scale(self) -> np.ndarray:
        s = np.empty(NX)
        s[[X1, Y1, X2, Y2, Z1, Z2, XW, YW]] = 1e-3
        s[[P1, P2, TH0]] = 1.0
        s[[VX1, VY1, VX2, VY2, VZ1, VZ2]] = 1e-2
        s[[W1, W2]] = 10.0
        return s

    def err_rel(self) -> np.ndarray:
        r = np.zeros(NX)
        r[NQ:2 * NQ] = 1.0
        return r

    def bounds(self) -> np.ndarray:
        b = np.full(NX, np.inf)
        b[[X1, Y1, X2, Y2, XW, YW]] = 10.0
        b[[VX1, VY1, VX2, VY2, VZ1, VZ2]] = 50.0
        b[[W1, W2]] = 2000.0
        return b

    def position_states(self) -> tuple:
        return (Z1, Z2, P1, P2, TH0)

    def sym_vectors(self) -> np.ndarray:
        rot = np.zeros(NX)
        rot[[P1, P2, TH0]] = 1.0
        tr = np.zeros(NX)
        tr[[Z1, Z2]] = 1.0
        return np.stack([rot, tr], axis=1)

    # -- signals and observations ---------------------------------------------------
    def whirl_state(self, y) -> dict:
        """:func:`whirl` of both disks for a state (or a stack of states, last axis the
        19 states): keys ``r1, contact1, rate1, direction1, r2, ...``."""
        y = np.asarray(y, dtype=np.float64)
        om = self.params.operation.omega_0
        out = {}
        for k, (ix, iy, ivx, ivy, iw, c) in enumerate(
                ((X1, Y1, VX1, VY1, W1, self.params.clearance_1),
                 (X2, Y2, VX2, VY2, W2, self.params.clearance_2)), start=1):
            wd = whirl(y[..., ix], y[..., iy], y[..., ivx], y[..., ivy], y[..., iw], c, om)
            for key, val in wd.items():
                out[f"{key}{k}"] = val
        return out

    def info(self, y) -> dict:
        """The env's whirl/contact entries: :meth:`whirl_state` of both disks now
        (``r1, contact1, rate1, direction1, r2, ...``) as Python scalars."""
        return {k: (bool(v) if k.startswith("contact") else float(v))
                for k, v in self.whirl_state(y).items()}

    def signals(self, rec) -> dict:
        """States, bit forces and the whirl/contact diagnostics of both disks
        (:meth:`whirl_state`), plus ``pipe_torque`` (at the top drive) [N m]."""
        out = {name: getattr(rec, name) for name in rec.names}
        ys = rec.data[:, 1:1 + NX]
        out.update(self.whirl_state(ys))
        out["pipe_torque"] = self.params.k_t * (rec.th0 - rec.phi1)
        return out

    @property
    def obs_spec(self) -> tuple:
        spec = list(super().obs_spec)
        spec += [("pipe_speed", "w1 / w_op - 1 (disk 1, the drill pipe)"),
                 ("whirl_r1", "r1 / clearance_1 (> 1: wall contact)"),
                 ("whirl_r2", "r2 / clearance_2 (> 1: wall contact)"),
                 ("whirl_rate1", "whirl rate of disk 1 / omega_0 (< 0: backward)"),
                 ("whirl_rate2", "whirl rate of disk 2 / omega_0 (< 0: backward)")]
        return tuple(spec)

    def observe(self, row: np.ndarray, u: np.ndarray) -> np.ndarray:
        base = super().observe(row, u)
        y = row[1:1 + NX]
        wd = self.whirl_state(y)
        om = self.params.operation.omega_0
        extra = [y[W1] / self._op_row()[1 + W1] - 1.0,
                 float(wd["r1"]) / self.params.clearance_1,
                 float(wd["r2"]) / self.params.clearance_2,
                 float(wd["rate1"]) / om, float(wd["rate2"]) / om]
        return np.concatenate([base, extra])
