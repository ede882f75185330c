"""The compiled kernel's inline elementary functions (``physics._kernels_math``) against ``math``.

Within 1 ulp (sin, cos, exp) or 2 ulp (atan2) of ``math`` (glibc, itself within 1 ulp of the
exact value) on dense grids of the kernel's domains and on the edge cases; the constants
re-derived with 60-digit decimals.
"""

from __future__ import annotations

import math
from decimal import Decimal, getcontext

import numpy as np
import pytest

numba = pytest.importorskip("numba")

from ipmc_fin_ros.physics import _kernels_math as km  # noqa: E402

ULP = 1.0  # sin, cos, exp
ULP_ATAN = 2.0


@numba.njit(error_model="numpy")
def _apply(kind: int, y: np.ndarray, x: np.ndarray) -> np.ndarray:
    out = np.empty(y.size)
    for i in range(y.size):
        if kind == 0:
            out[i] = km.ksin(y[i])
        elif kind == 1:
            out[i] = km.kcos(y[i])
        elif kind == 2:
            out[i] = km.ksincos(y[i])[0] - km.ksincos(y[i])[1]
        elif kind == 3:
            out[i] = km.katan2q(y[i], x[i])
        else:
            out[i] = km.kexp(y[i])
    return out


def _ulps(got: np.ndarray, want: np.ndarray) -> float:
    tiny = np.finfo(float).tiny
    return float(np.max(np.abs(got - want) / np.spacing(np.maximum(np.abs(want), tiny))))


def _ref(fn, *args: np.ndarray) -> np.ndarray:
    return np.array([fn(*a) for a in zip(*args)])


RNG = np.random.default_rng(1)


def test_sin_cos() -> None:
    x = np.concatenate([np.linspace(-7.0, 7.0, 200_001), RNG.uniform(-0.5, 4.0, 100_000),
                        RNG.uniform(-1e4, 1e4, 50_000), [0.0, -0.0, 1e-300, -1e-300,
                                                         math.pi / 4, 3.0]])
    assert _ulps(_apply(0, x, x), _ref(math.sin, x)) <= ULP
    assert _ulps(_apply(1, x, x), _ref(math.cos, x)) <= ULP
    # next to a zero of sin or cos (x = k pi/2 + eps) the result is eps - (k pi/2 - fl(k pi/2)):
    # the reduction carries pi/2 to 86 bits, so the error is absolute, < 2^-85 |x| (the
    # relative error of sin(fl(pi)) = 1.2e-16 is 6e-11)
    near = np.concatenate([k * math.pi / 2 + np.linspace(-1e-9, 1e-9, 2001) for k in range(1, 7)])
    for kind, fn in ((0, math.sin), (1, math.cos)):
        err = np.abs(_apply(kind, near, near) - _ref(fn, near))
        assert np.all(err <= 2.0**-85 * np.abs(near))
    both = _apply(2, x[:1000], x[:1000])
    np.testing.assert_allclose(both, np.sin(x[:1000]) - np.cos(x[:1000]), rtol=0, atol=1e-15)
    assert math.copysign(1.0, km.ksin(-0.0)) == -1.0 and km.kcos(0.0) == 1.0
    assert math.isnan(km.ksin(math.nan)) and math.isnan(km.kcos(math.nan))


def test_atan2_first_quadrant() -> None:
    y = np.concatenate([RNG.uniform(0.0, 1.0, 200_000), 10.0 ** RNG.uniform(-300, 300, 100_000),
                        np.linspace(0.0, 1.0, 100_001), np.ones(100_001)])
    x = np.concatenate([RNG.uniform(0.0, 1.0, 200_000), 10.0 ** RNG.uniform(-300, 300, 100_000),
                        np.ones(100_001), np.linspace(0.0, 1.0, 100_001)])
    assert _ulps(_apply(3, y, x), _ref(math.atan2, y, x)) <= ULP_ATAN
    assert km.katan2q(0.0, 0.0) == 0.0 and km.katan2q(0.0, 3.0) == 0.0
    assert km.katan2q(3.0, 0.0) == math.atan2(3.0, 0.0)
    assert km.katan2q(1.0, 1.0) == math.atan2(1.0, 1.0)
    assert math.isnan(km.katan2q(math.nan, 1.0)) and math.isnan(km.katan2q(1.0, math.nan))


def test_exp() -> None:
    x = np.concatenate([RNG.uniform(-60.0, 0.0, 200_000), RNG.uniform(-1.0, 1.0, 100_000),
                        RNG.uniform(-708.0, 709.0, 100_000), [0.0, -0.0, -1e-300, 1e-300]])
    assert _ulps(_apply(4, x, x), _ref(math.exp, x)) <= ULP
    assert km.kexp(0.0) == 1.0 and km.kexp(-800.0) == 0.0 and km.kexp(-math.inf) == 0.0
    assert math.isnan(km.kexp(math.nan))
    sub = np.linspace(-745.0, -709.0, 1001)  # subnormal results: absolute error < 2e-308
    assert float(np.max(np.abs(_apply(4, sub, sub) - _ref(math.exp, sub)))) < 2e-308


def _d_atan(x: Decimal) -> Decimal:
    for _ in range(3):  # atan x = 2 atan(x / (1 + sqrt(1 + x^2)))
        x = x / (1 + (1 + x * x).sqrt())
    s, p, n = Decimal(0), x, 0
    while abs(p) > Decimal(10) ** -62:
        s += p / (2 * n + 1) * (-1) ** n
        p *= x * x
        n += 1
    return 8 * s


def _head(v: Decimal, bits: int) -> float:
    m, e = math.frexp(float(v))
    return math.ldexp(math.floor(m * 2**bits) / 2**bits, e)


def test_constants() -> None:
    getcontext().prec = 60
    pi = 4 * _d_atan(Decimal(1))
    assert float(pi) == math.pi
    assert km.PIO2_HI == _head(pi / 2, 33) and km.PIO2_LO == float(pi / 2 - Decimal(km.PIO2_HI))
    assert km.PIO2 == float(pi / 2) and km.PIO2_TAIL == float(pi / 2 - Decimal(km.PIO2))
    assert km.TWO_OVER_PI == float(2 / pi)
    ln2 = Decimal(2).ln()
    assert km.LN2_HI == _head(ln2, 32) and km.LN2_LO == float(ln2 - Decimal(km.LN2_HI))
    assert km.INV_LN2 == float(1 / ln2)
    for j in range(17):
        a = _d_atan(Decimal(j) / 16)
        assert km.ATAN_HI[j] == float(a)
        assert km.ATAN_LO[j] == float(a - Decimal(km.ATAN_HI[j]))
    # heads short enough that k * head is exact for the reductions' k
    assert math.frexp(km.PIO2_HI)[0] * 2**33 == int(math.frexp(km.PIO2_HI)[0] * 2**33)
    assert math.frexp(km.LN2_HI)[0] * 2**32 == int(math.frexp(km.LN2_HI)[0] * 2**32)
