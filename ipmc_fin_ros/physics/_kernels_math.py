"""Inline elementary functions for the compiled blade kernel (numba; see ``_kernels_numba``).

Why: in the blade kernel's loops over the elements, ``atan2``, ``sin``, ``cos`` and ``exp``
from libm are function calls and cost about two thirds of the kernel (glibc's ``atan2`` alone
~15-25 ns a call here).

Inline, they are also branch-free (selects, a table lookup), so the compiler vectorises the
element loops that use them; libm calls would keep those loops scalar.

Accuracy: each is within 2 ulp of ``math``'s value on its domain (tested on dense grids and edge
cases, ``test/physics/test_kernels_math.py``); numpy's SIMD variants, which the reference uses,
are themselves within a few ulp, so the kernel agrees with the reference to rounding. Domains:
``ksin``/``kcos``/``ksincos`` ``|x| < 1e5`` (the kernel's arguments are below 10);
``katan2q`` both arguments >= 0; ``kexp`` ``x <= 709`` (inf above). NaN propagates.

Methods (the textbook ones; Muller, *Elementary Functions: Algorithms and Implementation*,
3rd ed., Birkhaeuser 2016, ch. 11):

* ``sin``, ``cos``: the additive range reduction of Cody & Waite (*Software Manual for the
  Elementary Functions*, Prentice-Hall 1980) ``r = x - k pi/2`` with pi/2 split into
  a 33-bit head (so ``k * head`` is exact for ``|k| < 2^20``) and a tail, then the Taylor series
  on ``|r| <= pi/4`` to degree 17 (sin) / 16 (cos); truncation error < 1e-19.
* ``atan2`` in the first quadrant (both arguments >= 0): ``t = min/max`` in [0, 1], then
  ``atan t = atan c_j + atan((t - c_j) / (1 + t c_j))`` with ``c_j = j/16`` (a table of 17
  values in double-double), ``|z| <= 1/32``, and the Taylor series of ``atan z`` to ``z^13``;
  ``pi/2 - atan`` for ``t = max/min``.
* ``exp``: ``x = k ln 2 + r`` (ln 2 in a 32-bit head and a tail), ``|r| <= ln2/2``, Taylor to
  ``r^13`` (truncation < 5e-18), times ``2^k`` from a table of the powers of two.

The constants were derived with :mod:`decimal` at 60 digits (pi by Machin's formula, ln 2,
``atan(j/16)``); the tests re-derive them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

PIO2_HI = 1.5707963267341256  # pi/2 to 33 bits
PIO2_LO = 6.077100506506192e-11  # pi/2 - PIO2_HI
TWO_OVER_PI = 0.6366197723675814
PIO2 = 1.5707963267948966  # pi/2 rounded
PIO2_TAIL = 6.123233995736766e-17  # pi/2 - PIO2
LN2_HI = 0.6931471803691238  # ln 2 to 32 bits
LN2_LO = 1.9082149292705877e-10  # ln 2 - LN2_HI
INV_LN2 = 1.4426950408889634

ATAN_HI = np.array(
    [
        0.0,
        0.06241880999595735,
        0.12435499454676144,
        0.18534794999569476,
        0.24497866312686414,
        0.3028848683749714,
        0.35877067027057225,
        0.4124104415973873,
        0.4636476090008061,
        0.5123894603107377,
        0.5585993153435624,
        0.6022873461349642,
        0.6435011087932844,
        0.6823165548747481,
        0.7188299996216245,
        0.7531512809621944,
        0.7853981633974483,
    ]
)
ATAN_LO = np.array(
    [
        0.0,
        -1.5490756308295046e-18,
        -3.1253241424539383e-18,
        4.180692268843079e-18,
        1.0698755618734451e-17,
        -1.1010827903001369e-17,
        -2.4623815582638635e-17,
        -1.587652227770689e-17,
        2.2698777452961687e-17,
        -2.5462781472855804e-17,
        -5.4556305485916264e-18,
        2.950430737228402e-17,
        1.5834785051444286e-17,
        6.943223671560008e-18,
        -2.1478388444456983e-17,
        -2.4256934659182068e-17,
        3.061616997868383e-17,
    ]
)

# Taylor coefficients (each the double nearest the exact rational)
S3, S5, S7, S9 = -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0
S11, S13 = -1.0 / 39916800.0, 1.0 / 6227020800.0
S15, S17 = -1.0 / 1307674368000.0, 1.0 / 355687428096000.0
C4, C6, C8, C10 = 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40320.0, -1.0 / 3628800.0
C12, C14, C16 = 1.0 / 479001600.0, -1.0 / 87178291200.0, 1.0 / 20922789888000.0
A3, A5, A7, A9, A11, A13 = -1.0 / 3.0, 1.0 / 5.0, -1.0 / 7.0, 1.0 / 9.0, -1.0 / 11.0, 1.0 / 13.0
E2, E3, E4, E5, E6 = 1.0 / 2.0, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0, 1.0 / 720.0
E7, E8, E9, E10 = 1.0 / 5040.0, 1.0 / 40320.0, 1.0 / 362880.0, 1.0 / 3628800.0
E11, E12, E13 = 1.0 / 39916800.0, 1.0 / 479001600.0, 1.0 / 6227020800.0

_TABLE2 = np.array([math.ldexp(1.0, k) for k in range(-1075, 1024)])  # 2^k, k = -1075..1023
_EXP_LO, _EXP_HI = -745.2, 709.0  # below: 0; above: inf (the table ends at 2^1023)


@njit(inline="always", error_model="numpy")
def _sin_poly(r: float, z: float) -> float:
    p = S15 + z * S17
    p = S13 + z * p
    p = S11 + z * p
    p = S9 + z * p
    p = S7 + z * p
    p = S5 + z * p
    p = S3 + z * p
    s = r + (r * z) * p
    return r if z == 0.0 else s  # sin(-0) = -0; |r| < 1e-154: sin r = r


@njit(inline="always", error_model="numpy")
def _cos_poly(z: float) -> float:
    q = C14 + z * C16
    q = C12 + z * q
    q = C10 + z * q
    q = C8 + z * q
    q = C6 + z * q
    q = C4 + z * q
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * z) * q)


@njit(inline="always", error_model="numpy")
def ksincos(x: float) -> tuple[float, float]:
    """``(sin x, cos x)`` of ``x`` [rad], ``|x| < 1e5`` (within 2 ulp; branch-free).

    ``r = x - k pi/2`` (``k = 0`` and ``r = x`` exactly for ``|x| <= pi/4``), both Taylor
    polynomials, then the quadrant ``k mod 4`` selects and signs them.
    """
    k = math.floor(x * TWO_OVER_PI + 0.5)
    r = (x - k * PIO2_HI) - k * PIO2_LO
    z = r * r
    s = _sin_poly(r, z)
    c = _cos_poly(z)
    q = int(k) & 3
    odd = (q & 1) == 1
    sv = c if odd else s
    cv = s if odd else c
    sv = -sv if q >= 2 else sv
    cv = -cv if (q == 1 or q == 2) else cv
    return sv, cv


@njit(inline="always", error_model="numpy")
def ksin(x: float) -> float:
    """``sin x`` of ``x`` [rad], ``|x| < 1e5`` (within 2 ulp; branch-free)."""
    return ksincos(x)[0]


@njit(inline="always", error_model="numpy")
def kcos(x: float) -> float:
    """``cos x`` of ``x`` [rad], ``|x| < 1e5`` (within 2 ulp; branch-free)."""
    return ksincos(x)[1]


@njit(inline="always", error_model="numpy")
def katan2q(y: float, x: float) -> float:
    """``atan2(y, x)`` [rad] for ``y, x >= 0`` (first quadrant; within 2 ulp; branch-free).

    ``atan2(0, 0) = 0``, ``atan2(y > 0, 0) = pi/2``; NaN gives NaN.
    """
    mx = max(y, x)
    mn = min(y, x)
    t = mn / (mx if mx > 0.0 else 1.0)
    tj = np.floor(t * 16.0 + 0.5)  # a float (math.floor gives an integer: NaN undefined)
    tj = tj if tj >= 0.0 else 0.0  # NaN: index 0 (the result stays NaN)
    tj = tj if tj <= 16.0 else 16.0
    c = tj * 0.0625
    z = (t - c) / (1.0 + t * c)
    z2 = z * z
    p = A11 + z2 * A13
    p = A9 + z2 * p
    p = A7 + z2 * p
    p = A5 + z2 * p
    p = A3 + z2 * p
    j = int(tj)
    a = ATAN_HI[j] + (ATAN_LO[j] + (z + (z * z2) * p))
    b = (PIO2 - a) + PIO2_TAIL
    a = b if y > x else a
    return a if (x == x and y == y) else x + y  # NaN in, NaN out (max/min drop a NaN)


@njit(inline="always", error_model="numpy")
def kexp(x: float) -> float:
    """``exp x`` for ``x <= 709`` (within 2 ulp where the result is normal; branch-free).

    0 below -745.2, inf above 709 (not the exact overflow at 709.78), NaN for NaN.
    """
    xc = x if x >= _EXP_LO else _EXP_LO  # NaN: clamped here, returned as NaN below
    xc = xc if xc <= _EXP_HI else _EXP_HI
    k = math.floor(xc * INV_LN2 + 0.5)
    r = (xc - k * LN2_HI) - k * LN2_LO
    p = E12 + r * E13
    p = E11 + r * p
    p = E10 + r * p
    p = E9 + r * p
    p = E8 + r * p
    p = E7 + r * p
    p = E6 + r * p
    p = E5 + r * p
    p = E4 + r * p
    p = E3 + r * p
    p = E2 + r * p
    p = 1.0 + r * p
    e = (1.0 + r * p) * _TABLE2[int(k) + 1075]
    if x > _EXP_HI:
        e = math.inf
    return e if x == x else x
