"""sin, cos, atan2 and acos without calls or branches, so that LLVM vectorises the kernels across
samples.

Cody-Waite reduction x = q pi/2 + r, |r| <= pi/4, with pi/2 in three parts (Cephes' DP1..DP3
doubled; the first two have 23 and 21 significant bits, so q DP1 and q DP2 are exact for
|q| < 2^30, here |q| < 2^20), then the minimax polynomials of Cephes' sin.c on |r| <= pi/4.
Against glibc's sin and cos: at most 1 ulp of 1 (2.2e-16) apart for |x| <= :data:`SINCOS_MAX`
(checked in the tests); beyond it :func:`sincos_any` uses libm.

atan2 (:func:`atan2`): Cephes' atan.c (a rational approximation on |u| <= 0.66 after its range
reduction) of min(|x|, |y|) / max(|x|, |y|), then the octant; acos(c) as atan2(sqrt((1 - c)
(1 + c)), c).  Against glibc: within 1 and 2 ulp (tests/test_fast_admissibility.py).
"""
from __future__ import annotations

from math import copysign, cos, floor, sin, sqrt

from .jit import jit

_DP1 = 2.0 * 7.85398125648498535156e-1
_DP2 = 2.0 * 3.77489470793079817668e-8
_DP3 = 2.0 * 2.69515142907905952645e-15
_TWO_OVER_PI = 0.63661977236758134308
_S0, _S1, _S2 = 1.58962301576546568060e-10, -2.50507477628578072866e-8, 2.75573136213857245213e-6
_S3, _S4, _S5 = -1.98412698295895385996e-4, 8.33333333332211858878e-3, -1.66666666666666307295e-1
_C0, _C1, _C2 = -1.13585365213876817300e-11, 2.08757008419747316778e-9, -2.75573141792967388112e-7
_C3, _C4, _C5 = 2.48015872888517045348e-5, -1.38888888888730564116e-3, 4.16666666666665929218e-2
#: largest |angle| [rad] for :func:`sincos` (beyond: libm)
SINCOS_MAX = 1.0e6


@jit(inline="always")
def sincos(x):
    """(sin x, cos x) for |x| <= SINCOS_MAX [rad], straight-line code."""
    q = floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - q * _DP1) - q * _DP2) - q * _DP3
    rr = r * r
    s = r + r * rr * (((((_S0 * rr + _S1) * rr + _S2) * rr + _S3) * rr + _S4) * rr + _S5)
    c = (1.0 - 0.5 * rr) + rr * rr * (((((_C0 * rr + _C1) * rr + _C2) * rr + _C3) * rr + _C4)
                                       * rr + _C5)
    n = q - 4.0 * floor(0.25 * q)                 # quadrant q mod 4
    sn = s if n == 0.0 else (c if n == 1.0 else (-s if n == 2.0 else -c))
    cn = c if n == 0.0 else (-s if n == 1.0 else (-c if n == 2.0 else s))
    return sn, cn


@jit(inline="always")
def sincos_any(x):
    """(sin x, cos x) for any x: :func:`sincos`, or libm beyond SINCOS_MAX (and inf, NaN)."""
    if abs(x) <= SINCOS_MAX:
        return sincos(x)
    return sin(x), cos(x)


# Cephes' atan.c: atan(u) = u + u z P(z) / Q(z), z = u^2, for |u| <= 0.66 (its range
# reduction keeps u there), and the constants of that reduction; the accuracy against libm is
# measured in tests/test_fast_admissibility.py
_AP0, _AP1 = -8.750608600031904122785e-1, -1.615753718733365076637e1
_AP2, _AP3 = -7.500855792314704667340e1, -1.228866684490136173410e2
_AP4 = -6.485021904942025371773e1
_AQ0, _AQ1, _AQ2 = 2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2
_AQ3, _AQ4 = 4.853903996359136964868e2, 1.945506571482613964425e2
_PIO4, _PIO2, _PI = 7.85398163397448309616e-1, 1.57079632679489661923, 3.14159265358979323846
_MOREBITS = 6.123233995736765886130e-17         # pi/2 - _PIO2 (the part a double drops)


@jit(inline="always")
def atan2(y, x):
    """atan2(y, x) [rad] in [-pi, pi] for finite y, x (NaN propagates), straight-line code.

    Cephes' atan of the ratio t = min(|x|, |y|) / max(|x|, |y|) in [0, 1] (reduced to
    (t - 1) / (t + 1) above 0.66, plus pi/4), then the octant: pi/2 - . where |y| > |x|,
    pi - . where x < 0 (x = -0 too), the sign of y; the dropped bits of pi/4, pi/2 and pi added
    back as Cephes does.  atan2(+-0, +0) = +-0, atan2(+-0, -0) = +-pi, as libm.  Within 2 ulp
    of libm (checked in the tests).
    """
    ax, ay = abs(x), abs(y)
    swap = ay > ax
    num = ax if swap else ay
    den = ay if swap else ax
    # t = num / den; above 0.66 Cephes takes (t - 1) / (t + 1) = (num - den) / (num + den)
    # (num - den exact there, Sterbenz): one division
    big = num > 0.66 * den
    un = num - den if big else num
    ud = num + den if big else den
    u = un / ud if den > 0.0 else 0.0
    z = u * u
    p = (((_AP0 * z + _AP1) * z + _AP2) * z + _AP3) * z + _AP4
    q = ((((z + _AQ0) * z + _AQ1) * z + _AQ2) * z + _AQ3) * z + _AQ4
    r = u * (z * p / q) + u
    r = _PIO4 + (r + 0.5 * _MOREBITS) if big else r
    r = _PIO2 - (r - _MOREBITS) if swap else r
    r = _PI - (r - 2.0 * _MOREBITS) if copysign(1.0, x) < 0.0 else r
    r = copysign(r, y)
    return x + y if (x != x or y != y) else r


@jit(inline="always")
def acos(c):
    """acos(c) [rad] in [0, pi] for c in [-1, 1], straight-line code:
    atan2(sqrt((1 - c) (1 + c)), c) (:func:`atan2`; accurate near c = +-1, where 1 - c and
    1 + c are exact).  (The guard changes no value in [-1, 1]; it lets LLVM see that the square
    root needs no libm call, which would stop the vectorisation; NaN still propagates through
    :func:`atan2`.)"""
    s2 = (1.0 - c) * (1.0 + c)
    return atan2(sqrt(s2 if s2 >= 0.0 else 0.0), c)
