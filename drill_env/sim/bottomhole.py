"""The bottom-hole profile in the angle domain: the regenerative delay as state.

The rock surface height ``S`` (axial position, positive down [m]) is stored on a
uniform grid of ``n_cells`` cells over one blade spacing ``P = 2 pi / n`` of bit
angle.  Cell ``m`` (unwrapped integer) has its centre at ``(m + 1/2) dphi`` and is
stored at ``m mod n_cells``.  The blade now at angle ``theta`` reads the surface
the previous blade left at the same angle (linear interpolation between the two
cell centres around ``theta``); the depth of cut is ``d = n (x_bit - S(theta))``.

After each integrator step the blade's path, linear in angle between the step's
end points, is written into the cells whose centres it swept.  The write of the
last swept cell is held back ("pending") until the blade has passed the next
centre, so that the interpolation always reads two values of the previous pass.

Choices (documented, tested in ``tests/sim/test_bottomhole.py``):

* Bit bounce keeps the deepest cut: a cell becomes ``max(old, path)``, so while
  the bit is off bottom (above the rock) the surface is unchanged.
* A stick sweeps no cell, so the depth of cut is constant while the bit and the
  surface do not move: the delay needs no root finding for ``t_n``.
* Backward rotation sweeps cells in reverse with the same rule: the blade rubs
  over the groove it cut itself (its depth of cut is measured to that groove).
* A step may sweep at most half a blade spacing; more means the state diverged.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

DEFAULT_CELLS = 2048


def new_profile(n_cells: int, surface: float) -> tuple[np.ndarray, np.ndarray]:
    """A flat profile at height ``surface`` [m] and an empty pending slot."""
    if n_cells < 8:
        raise ValueError(f"n_cells must be >= 8, got {n_cells}")
    prof = np.full(int(n_cells), float(surface))
    meta = np.array([-1.0, 0.0])  # pending cell index (-1: none), pending value
    return prof, meta


@nb.njit(cache=True, inline="always")
def read_surface(prof, th, period):
    """Surface height ``S`` [m] under the blade at unwrapped angle ``th`` [rad] and
    its slope ``dS/dtheta`` [m/rad]."""
    nc = prof.shape[0]
    dphi = period / nc
    u = th / dphi - 0.5
    jf = math.floor(u)
    frac = u - jf
    j0 = int(jf) % nc
    j1 = j0 + 1
    if j1 == nc:
        j1 = 0
    s0 = prof[j0]
    s1 = prof[j1]
    return s0 + frac * (s1 - s0), (s1 - s0) / dphi


@nb.njit(cache=True)
def _commit(prof, meta):
    k = int(meta[0])
    if k >= 0:
        if meta[1] > prof[k]:
            prof[k] = meta[1]
        meta[0] = -1.0


@nb.njit(cache=True)
def sweep(prof, meta, th0, x0, th1, x1, period):
    """Write the bit path from ``(th0, x0)`` to ``(th1, x1)`` into the swept cells.

    Returns ``False`` if the step swept more than half a blade spacing.
    """
    if abs(th1 - th0) > 0.5 * period:
        return False
    nc = prof.shape[0]
    dphi = period / nc
    m0 = int(math.floor(th0 / dphi - 0.5))
    m1 = int(math.floor(th1 / dphi - 0.5))
    if m1 == m0:
        return True
    step = 1 if m1 > m0 else -1
    first = m0 + 1 if step == 1 else m0
    last = m1 if step == 1 else m1 + 1
    m = first
    dth = th1 - th0
    while True:
        c = (m + 0.5) * dphi
        xc = x0 + (x1 - x0) * (c - th0) / dth
        _commit(prof, meta)
        meta[0] = float(m % nc)
        meta[1] = xc
        if m == last:
            break
        m += step
    return True


def flush(prof: np.ndarray, meta: np.ndarray) -> None:
    """Commit the pending cell (used when a saved state is inspected)."""
    _commit(prof, meta)
