"""Bit-rock interaction: the Detournay-Defourny law as used by Kamel & Yigit.

With ``d`` the depth of cut of all blades together (``d = n (x_bit - S(theta))``)::

    WOB_f = 0                    d <= 0        off bottom (bit bounce): all bit forces zero
          = k_c d                0 < d < d*    phase I, indentation
          = R_b sigma l f(v_bit) d >= d*       phase II, wear flats fully engaged
    TOB_f = gamma mu R_b WOB_f f_w(w) / 2
    WOB_c = zeta eps R_b d,   TOB_c = eps R_b^2 d / 2
    WOB = WOB_c + WOB_f,      TOB = TOB_c + TOB_f,      l = n l_n,  d* = R_b sigma l / k_c

``f(v) = 1/(1 + exp(-(kv v + bv)))`` and ``f_w(w) = tanh(kw w + bw)`` are the
paper's smoothed step and sign (constants in :class:`drill_env.sim.params.Friction`).
The law is taken as printed with one repair the physics demands: a blade that
moves backward does not cut, so the cutting torque is engaged by
``h(w) = (1 + f_w(w)) / 2``::

    TOB = h(w) eps R_b^2 d / 2 + TOB_f

``h = 1`` to within 2 % at ``w = 0`` and to 1e-7 for any forward speed above
2e-5 rad/s, so the law is the paper's wherever the bit turns forward (all the
paper reports); while stuck the static torque band becomes
``[-TOB_f*, TOB_c + TOB_f*]`` as for Coulomb friction, instead of the printed
law's ``[TOB_c - TOB_f*, TOB_c + TOB_f*]``, which drives the bit backward at up
to ``-w_d`` after each slip (cutting torque pushing a stopped bit in reverse).
``Friction.gate_cutting = 0`` restores the printed law.  The phase-I/phase-II
switch stays discontinuous when ``f(v) < 1`` (the paper's choice).

:func:`bit_forces` returns the forces and their partial derivatives (used by the
implicit integrator and the linearisation).  It is a numba function; a plain
Python call works too (numba compiles on first use).
"""

from __future__ import annotations

import math

import numba as nb

from .._support import fixedmath as fm
import numpy as np

from .params import (P_BV, P_BW, P_EPS, P_GAMMA, P_GATE, P_KC, P_KV, P_KW, P_MU, P_RB, P_SIGMA,
                     P_WL, P_ZETA)

OFF_BOTTOM, PHASE_I, PHASE_II = 0, 1, 2

# Output slots of bit_forces' ``out`` vector.
F_WOB, F_TOB, F_DWOB_DD, F_DWOB_DV, F_DTOB_DD, F_DTOB_DV, F_DTOB_DW, F_PHASE = range(8)
NF = 8


@nb.njit(cache=True, inline="always")
def _logistic(z):
    if z >= 0.0:
        return 1.0 / (1.0 + fm.exp(-z))
    ez = fm.exp(z)
    return ez / (1.0 + ez)


@nb.njit(cache=True, inline="always")
def bit_forces(d, v_bit, w, p, out):
    """Weight and torque on bit for depth of cut ``d`` [m], bit velocity ``v_bit`` [m/s]
    (positive down) and bit speed ``w`` [rad/s]; ``p`` is ``RigParams.to_array()``.

    Writes into ``out`` (length :data:`NF`): WOB [N], TOB [N m], dWOB/dd, dWOB/dv,
    dTOB/dd, dTOB/dv, dTOB/dw and the phase (0 off bottom, 1 phase I, 2 phase II).
    """
    if d <= 0.0:
        for i in range(NF):
            out[i] = 0.0
        out[F_PHASE] = OFF_BOTTOM
        return
    R_b = p[P_RB]
    kf = 0.5 * p[P_GAMMA] * p[P_MU] * R_b
    fw = fm.tanh(p[P_KW] * w + p[P_BW])
    w_contact = R_b * p[P_SIGMA] * p[P_WL]
    d_star = w_contact / p[P_KC]
    if d < d_star:
        wob_f = p[P_KC] * d
        dwf_dd = p[P_KC]
        dwf_dv = 0.0
        out[F_PHASE] = PHASE_I
    else:
        fv = _logistic(p[P_KV] * v_bit + p[P_BV])
        wob_f = w_contact * fv
        dwf_dd = 0.0
        dwf_dv = w_contact * fv * (1.0 - fv) * p[P_KV]
        out[F_PHASE] = PHASE_II
    c_w = p[P_ZETA] * p[P_EPS] * R_b
    gate = p[P_GATE]
    hw = 1.0 - gate * 0.5 * (1.0 - fw)
    c_t = 0.5 * p[P_EPS] * R_b * R_b
    dfw = p[P_KW] * (1.0 - fw * fw)
    out[F_WOB] = c_w * d + wob_f
    out[F_TOB] = hw * c_t * d + kf * wob_f * fw
    out[F_DWOB_DD] = c_w + dwf_dd
    out[F_DWOB_DV] = dwf_dv
    out[F_DTOB_DD] = hw * c_t + kf * fw * dwf_dd
    out[F_DTOB_DV] = kf * fw * dwf_dv
    out[F_DTOB_DW] = (kf * wob_f + gate * 0.5 * c_t * d) * dfw


def bit_forces_py(d: float, v_bit: float, w: float, p: np.ndarray) -> dict:
    """Python convenience wrapper of :func:`bit_forces` returning a dict."""
    out = np.empty(NF)
    bit_forces(float(d), float(v_bit), float(w), p, out)
    return {"wob": out[F_WOB], "tob": out[F_TOB], "phase": int(out[F_PHASE]),
            "dwob_dd": out[F_DWOB_DD], "dwob_dv": out[F_DWOB_DV], "dtob_dd": out[F_DTOB_DD],
            "dtob_dv": out[F_DTOB_DV], "dtob_dw": out[F_DTOB_DW]}
