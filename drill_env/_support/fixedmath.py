"""Elementary functions of fixed arithmetic: the same bits on every machine.

The C library's ``exp``, ``expm1``, ``tanh``, ``sin``, ``cos``, ``log``, ``pow`` are not
one function across machines: glibc selects at load time among variants compiled for
the CPU (``*-fma`` ifuncs on x86-64 with FMA, others without; other code again on
aarch64), which differ in the last bit on a fraction of the arguments.  A chaotic
stick-slip episode grows one such bit into another trajectory, so the kernels and every
per-step path call these instead: each is a fixed sequence of IEEE-754 additions,
multiplications and divisions (and the exact ``floor``, ``ldexp``, ``frexp``), which
every conforming machine rounds the same way (numba emits no fused multiply-add
without ``fastmath``).

The algorithms and coefficients are those of fdlibm (Sun Microsystems, 1993; the
basis of the BSD and musl libms): ``exp`` (e_exp.c: reduction by ``ln 2`` in two parts,
a degree-5 rational approximation), ``log`` (e_log.c), the ``sin``/``cos`` kernels on
``[-pi/4, pi/4]`` (k_sin.c, k_cos.c) after a Cody-Waite reduction by ``pi/2`` in three
33-bit parts (exact for ``|x| < 2^20 pi/2``, beyond which the reduction loses accuracy
gracefully), ``tanh`` from ``expm1`` (s_tanh.c); ``log10`` and ``10^x`` carry the
product by ``ln 10`` in two parts (Dekker's exact product) and are exact at the powers of
ten.  Accuracy against the C library (``tests/support/test_fixedmath.py``, ~3 x 10^4 arguments
each): within 1 ulp for ``exp``, ``log``, ``exp10``; 2 ulp for ``sin``, ``cos``,
``cosh``, ``log10``, ``expm1``; 4 ulp for ``tanh`` (3 measured).

Every function is a numba ``njit`` function of one float, callable from kernels and
from Python alike; :func:`log10_each` and :func:`exp10_each` apply one elementwise.
"""

from __future__ import annotations

import math
import struct
from decimal import Decimal, localcontext

import numba as nb
import numpy as np

__all__ = ["exp", "expm1", "log", "log10", "exp10", "powr", "tanh", "cosh", "sin", "cos",
           "log10_each", "exp10_each"]

_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e+00
_P1 = 1.66666666666666019037e-01
_P2 = -2.77777777770155933842e-03
_P3 = 6.61375632143793436117e-05
_P4 = -1.65339022054652515390e-06
_P5 = 4.13813679705723846039e-08
_EXP_MAX = 7.09782712893383973096e+02
_EXP_MIN = -7.45133219101941108420e+02

_LG1 = 6.666666666666735130e-01
_LG2 = 3.999999999940941908e-01
_LG3 = 2.857142874366239149e-01
_LG4 = 2.222219843214978396e-01
_LG5 = 1.818357216161805012e-01
_LG6 = 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01
_SQRT2 = 1.41421356237309514547e+00


def _split(exact: Decimal) -> tuple[float, float, float]:
    """``(x, hi, lo)``: the double nearest ``exact``, its first 27 significant bits, and
    the double nearest the rest ``exact - hi``."""
    x = float(exact)
    bits = struct.unpack("<q", struct.pack("<d", x))[0] & ~((1 << 26) - 1)
    hi = struct.unpack("<d", struct.pack("<q", bits))[0]
    return x, hi, float(exact - Decimal(hi))


with localcontext() as _ctx:  # not the process's decimal context
    _ctx.prec = 60
    _INV_LN10, _INV_LN10_HI, _INV_LN10_LO = _split(1 / Decimal(10).ln())
    _, _LN10_HI, _LN10_LO = _split(Decimal(10).ln())

_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11
_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e+00  # first 33 bits of pi/2
_PIO2_2 = 6.07710050630396597660e-11  # next 33 bits
_PIO2_2T = 2.02226624879595063154e-21  # pi/2 - _PIO2_1 - _PIO2_2
_SPLIT = 134217729.0  # 2^27 + 1 (Veltkamp)


@nb.njit(cache=True)
def _exp_reduced(r_hi, r_lo, k):
    """``exp(r_hi - r_lo) * 2^k`` for a reduced ``|r_hi - r_lo| <= ln(2)/2``."""
    r = r_hi - r_lo
    t = r * r
    c = r - t * (_P1 + t * (_P2 + t * (_P3 + t * (_P4 + t * _P5))))
    y = 1.0 - ((r_lo - (r * c) / (2.0 - c)) - r_hi)
    return math.ldexp(y, k)


@nb.njit(cache=True)
def exp(x):
    """``e^x``."""
    if x != x:
        return x
    if x > _EXP_MAX:
        return math.inf
    if x < _EXP_MIN:
        return 0.0
    k = int(math.floor(x * _INV_LN2 + 0.5))
    hi = x - k * _LN2_HI  # exact: _LN2_HI has 32 bits, |k| < 2^11
    lo = k * _LN2_LO
    return _exp_reduced(hi, lo, k)


@nb.njit(cache=True)
def _expm1_small(x):
    """``e^x - 1`` for ``|x| <= ln(2)/2`` (fdlibm's ``exp(r) = 1 + r + r c / (2 - c)``
    without the 1)."""
    t = x * x
    c = x - t * (_P1 + t * (_P2 + t * (_P3 + t * (_P4 + t * _P5))))
    return x + (x * c) / (2.0 - c)


@nb.njit(cache=True)
def expm1(x):
    """``e^x - 1``, accurate for small ``|x|``."""
    if x != x:
        return x
    a = abs(x)
    if a < 1.0e-300:
        return x
    if a < 3.46573590279972643e-01:  # ln(2)/2: no reduction
        return _expm1_small(x)
    if a < 6.93147180559945286e-01:  # e^x - 1 = u (u + 2), u = e^(x/2) - 1
        u = _expm1_small(0.5 * x)
        return u * (u + 2.0)
    if x < -40.0:
        return -1.0
    return exp(x) - 1.0


@nb.njit(cache=True)
def tanh(x):
    """Hyperbolic tangent."""
    if x != x:
        return x
    a = abs(x)
    if a > 22.0:
        z = 1.0
    elif a >= 1.0:
        t = expm1(2.0 * a)
        z = 1.0 - 2.0 / (t + 2.0)
    elif a < 2.0 ** -55:
        return x
    else:
        t = expm1(-2.0 * a)
        z = -t / (t + 2.0)
    return z if x >= 0.0 else -z


@nb.njit(cache=True)
def cosh(x):
    """Hyperbolic cosine."""
    if x != x:
        return x
    a = abs(x)
    if a > _EXP_MAX:
        return math.inf
    if a < 3.46573590279972643e-01:
        t = expm1(a)
        w = 1.0 + t
        return 1.0 + (t * t) / (w + w)
    e = exp(a)
    return 0.5 * e + 0.5 / e


@nb.njit(cache=True)
def _log_parts(x):
    """``(k, f, hfsq, R)`` of fdlibm's ``log``: ``log(x) = k ln2 + f - hfsq + s (hfsq + R)``
    with ``f = m - 1``, ``m`` in ``[sqrt(2)/2, sqrt(2))``."""
    m, e = math.frexp(x)  # x = m 2^e, m in [0.5, 1)
    m = m * 2.0
    k = e - 1
    if m > _SQRT2:
        m = m * 0.5
        k += 1
    f = m - 1.0
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    R = t2 + t1
    hfsq = 0.5 * f * f
    return k, f, hfsq, s * (hfsq + R)


@nb.njit(cache=True)
def _log_edge(x):
    """A logarithm's value off ``(0, inf)``: ``-inf`` at 0, ``inf`` at ``inf``, else NaN."""
    if x == 0.0:
        return -math.inf
    if x == math.inf:
        return x
    return math.nan


@nb.njit(cache=True)
def log(x):
    """Natural logarithm (``-inf`` at 0, NaN below)."""
    if not 0.0 < x < math.inf:
        return _log_edge(x)
    k, f, hfsq, sr = _log_parts(x)
    return k * _LN2_HI - ((hfsq - (sr + k * _LN2_LO)) - f)


@nb.njit(cache=True)
def powr(x, y):
    """``x^y`` for ``x > 0`` as ``exp(y log x)`` (a few ulp; the step-size controller's
    ``err^(-1/3)``)."""
    return exp(y * log(x))


@nb.njit(cache=True)
def _two_prod(a, b):
    """``(p, e)`` with ``p = fl(a b)`` and ``a b = p + e`` exactly (Dekker, Veltkamp
    splitting: no fused multiply-add needed)."""
    p = a * b
    t = _SPLIT * a
    a_hi = t - (t - a)
    a_lo = a - a_hi
    t = _SPLIT * b
    b_hi = t - (t - b)
    b_lo = b - b_hi
    e = ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo
    return p, e


@nb.njit(cache=True)
def log10(x):
    """Base-10 logarithm; exact at the powers of ten ``10^-22 .. 10^22``."""
    if not 0.0 < x < math.inf:
        return _log_edge(x)
    # log(x) as hi + lo (fdlibm's terms kept apart), times 1/ln10 in two parts
    k, f, hfsq, sr = _log_parts(x)
    hi = f - hfsq
    lo = (f - hi) - hfsq + sr
    lk_hi = k * _LN2_HI
    lk_lo = k * _LN2_LO
    s_hi = lk_hi + hi
    s_lo = ((lk_hi - s_hi) + hi) + lo + lk_lo
    y = s_hi * _INV_LN10_HI + (s_lo * _INV_LN10 + s_hi * _INV_LN10_LO)
    r = math.floor(y + 0.5)
    if abs(y - r) < 1e-13 and abs(r) <= 22.0 and exp10(r) == x:
        return r
    return y


@nb.njit(cache=True)
def exp10(x):
    """``10^x``; exact at the integers ``-22 .. 22``."""
    if x != x:
        return x
    if x == math.floor(x) and abs(x) <= 22.0:
        n = int(abs(x))
        p = 1.0
        for _ in range(n):
            p *= 10.0  # exact up to 10^22
        return p if x >= 0.0 else 1.0 / p
    if x > 308.5:
        return math.inf
    if x < -324.0:
        return 0.0
    # x ln10 = a + b exactly-ish (two products), then reduce by ln2
    p1, e1 = _two_prod(x, _LN10_HI)
    a = p1
    b = e1 + x * _LN10_LO
    k = int(math.floor(a * _INV_LN2 + 0.5))
    hi = a - k * _LN2_HI
    lo = k * _LN2_LO - b
    return _exp_reduced(hi, lo, k)


@nb.njit(cache=True)
def _reduce_pio2(x):
    """``(n, r)``: ``x = n pi/2 + r``, ``|r| <~ pi/4``, ``n`` mod 4 as an int."""
    fn = math.floor(x * _INV_PIO2 + 0.5)
    r = (x - fn * _PIO2_1) - fn * _PIO2_2  # both products exact for |fn| < 2^20
    r = r - fn * _PIO2_2T
    n = int(fn - 4.0 * math.floor(fn * 0.25))
    return n, r


@nb.njit(cache=True)
def _ksin(x):
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    return x + v * (_S1 + z * r)


@nb.njit(cache=True)
def _kcos(x):
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + z * r)


@nb.njit(cache=True)
def _trig(x, q):
    """``sin(x + q pi/2)``: the kernel of the quadrant."""
    if x != x or abs(x) == math.inf:
        return math.nan
    if abs(x) <= 7.85398163397448278999e-01:
        n, r = 0, x
    else:
        n, r = _reduce_pio2(x)
    m = (n + q) % 4
    if m == 0:
        return _ksin(r)
    if m == 1:
        return _kcos(r)
    if m == 2:
        return -_ksin(r)
    return -_kcos(r)


@nb.njit(cache=True)
def sin(x):
    """Sine."""
    return _trig(x, 0)


@nb.njit(cache=True)
def cos(x):
    """Cosine."""
    return _trig(x, 1)


@nb.njit(cache=True)
def _log10_array(a, out):
    for i in range(a.size):
        out[i] = log10(a[i])


@nb.njit(cache=True)
def _exp10_array(a, out):
    for i in range(a.size):
        out[i] = exp10(a[i])


def log10_each(a) -> np.ndarray:
    """:func:`log10` of every element (``a <= 0``: ``-inf``/``nan`` as numpy gives)."""
    a = np.asarray(a, dtype=np.float64)
    out = np.empty(a.shape)
    _log10_array(np.ascontiguousarray(a).reshape(-1), out.reshape(-1))
    return out


def exp10_each(a) -> np.ndarray:
    """:func:`exp10` of every element."""
    a = np.asarray(a, dtype=np.float64)
    out = np.empty(a.shape)
    _exp10_array(np.ascontiguousarray(a).reshape(-1), out.reshape(-1))
    return out
