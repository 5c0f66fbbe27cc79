"""Fixed-order linear algebra and machine-independent numbers: no BLAS, no LAPACK.

Why: numpy's ``@``/``np.dot``/``np.linalg`` (and numba's, which call the same
libraries) go to OpenBLAS, whose kernel is chosen at run time for the CPU
(``OPENBLAS_CORETYPE``: Prescott, Haswell, SkylakeX, ...).  The kernels add in
different orders and with or without FMA, so the last bit of a result depends on
the machine, and a chaotic (stick-slip) episode grows that bit into a different
trajectory.  Everything that feeds a trajectory therefore uses the pieces here:

* **per-step paths** (integrator kernels, env steps, the controllers' ``act``):
  :func:`matvec`, :func:`dot`, :func:`lu_factor`/:func:`lu_solve` -- explicit loops
  in a fixed order, no FMA contraction (numba compiles without fast-math), the same
  bits on every x86-64 machine and under ``NUMBA_CPU_NAME=generic``;
  the elementary functions of :mod:`drill_env._support.fixedmath` (``exp``, ``tanh``,
  ``log10``, ``10 ** x``, ``sin``, ...), neither the C library's (glibc picks FMA or
  plain variants per CPU) nor numpy's SIMD loops (dispatched per CPU: AVX-512
  machines use other log/power kernels than AVX2 ones);
* **design-time linear algebra** (LQR/Kalman gains, ``expm``, transfer functions,
  eigenvalues) may use LAPACK, but its outputs go through :func:`round_design`
  before they drive an episode: rounded to :data:`DESIGN_DIGITS` significant
  decimal digits, so a difference in the last bits of the LAPACK result does not
  reach the trajectory (it could only where a value lies within ~1e-16 relative of
  a rounding boundary, a chance of ~1e-6 per number);
* :func:`solve`: a small dense system by :func:`lu_factor` (partial pivoting), for
  design-time solves whose result is a start state (e.g. an equilibrium Newton),
  so that no rounding is needed at all.

Design-time scalar code (parameter derivations, the controllers' designs) still calls
Python's ``math`` (the C library) in places; its results enter a trajectory only as
start values and gains, and ``tests/support/test_reproducible.py`` checks the hashes with
glibc's FMA variants hidden.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["DESIGN_DIGITS", "round_design", "matvec", "dot", "lu_factor", "lu_solve",
           "solve", "matmul", "lower_inverse", "rosenbrock_tableau"]

#: significant decimal digits kept of a design-time (LAPACK) result
DESIGN_DIGITS = 10


def _round_real(v: float, digits: int) -> float:
    return float(f"{float(v):.{digits}g}")  # correctly rounded both ways: any machine


def round_design(x, digits: int = DESIGN_DIGITS):
    """``x`` (a number, a complex number or an array of either) rounded to ``digits``
    significant decimal digits: the design-time outputs of LAPACK made independent
    of the BLAS kernel that computed them.  NaN and inf pass unchanged; a Python
    number stays a Python number, an array an array of the same shape and dtype."""
    if isinstance(x, (complex, np.complexfloating)):
        return complex(_round_real(x.real, digits), _round_real(x.imag, digits))
    if np.isscalar(x):
        return _round_real(x, digits)
    a = np.asarray(x)
    if np.iscomplexobj(a):
        return (round_design(a.real, digits) + 1j * round_design(a.imag, digits)).astype(
            a.dtype)
    flat = [_round_real(v, digits) for v in a.astype(np.float64).ravel()]
    return np.array(flat, dtype=np.float64).reshape(a.shape).astype(a.dtype, copy=False)


@nb.njit(cache=True)
def matvec(A, x, out):
    """``out = A x`` (``A`` of shape ``(m, n)``), each row summed in the order
    ``j = 0 .. n-1``; returns ``out``."""
    m, n = A.shape
    for i in range(m):
        s = 0.0
        for j in range(n):
            s += A[i, j] * x[j]
        out[i] = s
    return out


@nb.njit(cache=True)
def dot(a, b):
    """``sum_i a[i] b[i]`` in the order ``i = 0 .. n-1``."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@nb.njit(cache=True)
def lu_factor(a, piv):
    """LU factorisation with partial (row) pivoting of the square ``a``, in place
    (``L`` unit lower below the diagonal, ``U`` on and above); ``piv[k]`` is the row
    swapped with row ``k``.  Returns False on a pivot below ``1e-300`` (singular)."""
    n = a.shape[0]
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            v = abs(a[i, k])
            if v > big:
                big = v
                p = i
        piv[k] = p
        if not big > 1e-300:
            return False
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            lik = a[i, k] * inv
            a[i, k] = lik
            if lik != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= lik * a[k, j]
    return True


@nb.njit(cache=True)
def lu_solve(a, piv, b):
    """Solve ``A x = b`` in place in ``b`` with the factors of :func:`lu_factor`."""
    n = a.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(1, n):
        s = b[i]
        for j in range(i):
            s -= a[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= a[i, j] * b[j]
        b[i] = s / a[i, i]


def solve(A, b) -> np.ndarray:
    """``x`` with ``A x = b`` (square ``A``, vector ``b``) by :func:`lu_factor` and
    :func:`lu_solve`; the inputs are not modified.  Raises
    ``numpy.linalg.LinAlgError`` when a pivot falls below ``1e-300``."""
    a = np.array(A, dtype=np.float64, order="C")
    x = np.array(b, dtype=np.float64).reshape(-1).copy()
    if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] != x.shape[0]:
        raise ValueError(f"solve needs a square matrix and a matching vector, got "
                         f"{a.shape} and {x.shape}")
    piv = np.zeros(a.shape[0], dtype=np.int64)
    if not lu_factor(a, piv):
        raise np.linalg.LinAlgError("singular matrix (pivot below 1e-300)")
    lu_solve(a, piv, x)
    return x


def matmul(A, B) -> np.ndarray:
    """``A B`` of two small matrices (or ``A`` a vector: ``a B``), every entry summed
    in the order ``k = 0 .. n-1`` (Python floats: the same bits everywhere)."""
    A = np.asarray(A, dtype=np.float64)
    B = np.asarray(B, dtype=np.float64)
    if A.ndim == 1:
        return matmul(A[None, :], B)[0]
    m, n = A.shape
    if B.shape[0] != n:
        raise ValueError(f"matmul: shapes {A.shape} and {B.shape} do not match")
    out = np.empty((m, B.shape[1]))
    a, b = A.tolist(), B.tolist()
    for i in range(m):
        for j in range(B.shape[1]):
            s = 0.0
            for k in range(n):
                s += a[i][k] * b[k][j]
            out[i, j] = s
    return out


def lower_inverse(L) -> np.ndarray:
    """The inverse of a lower-triangular matrix by forward substitution (fixed order;
    exact zeros above the diagonal).  Raises ``ZeroDivisionError`` on a zero pivot."""
    L = np.asarray(L, dtype=np.float64)
    n = L.shape[0]
    a = L.tolist()
    inv = [[0.0] * n for _ in range(n)]
    for j in range(n):  # column j of the inverse: L x = e_j
        for i in range(j, n):
            s = 1.0 if i == j else 0.0
            for k in range(j, i):
                s -= a[i][k] * inv[k][j]
            inv[i][j] = s / a[i][i]
    return np.array(inv)


def rosenbrock_tableau(alpha, gam, b, bhat):
    """The Hairer-Wanner coefficients of a Rosenbrock method (the form without
    Jacobian-vector products; ``gam`` lower triangular): ``A = alpha gam^-1``, ``C =
    diag(gam^-1) - gam^-1``, ``m = b gam^-1``, ``e = m - bhat gam^-1``, the row sums of
    ``alpha`` and ``gam``, and ``gam[0, 0]``; every product in a fixed order
    (:func:`lower_inverse`, :func:`matmul`), so the tableau -- which every integrator
    step uses -- has the same bits on every machine (``np.linalg.inv`` and ``@`` do
    not: they go to the BLAS kernel of the CPU).  A drop-in for
    ``drill_env.sim.dynamics._tableau``."""
    alpha, gam = np.asarray(alpha, float), np.asarray(gam, float)
    ginv = lower_inverse(gam)
    A = matmul(alpha, ginv)
    C = np.diag(np.diag(ginv)) - ginv
    m = matmul(np.asarray(b, float), ginv)
    e = m - matmul(np.asarray(bhat, float), ginv)
    rows = lambda M: np.array([math.fsum(r) for r in M.tolist()])  # noqa: E731
    return A, C, m, e, rows(alpha), rows(gam), float(gam[0, 0])
