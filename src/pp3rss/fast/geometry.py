"""Compiled geometry of the admissibility predicate: the shortest distance between segments
(the link clearances of :mod:`pp3rss.admissibility`).

:func:`distance` (one pair of segments; inlined into the kernel of
:mod:`pp3rss.fast.admissibility`) and its loop :func:`segment_distances` are
:func:`pp3rss.admissibility.segment_distance_reference` (the numpy reference, whose docstring
gives the method) written out scalar by scalar in the same order of operations, so that the two
agree bitwise, NaN propagation included (a NaN end point gives a NaN distance, as
``np.minimum`` does).
"""
from __future__ import annotations

from math import sqrt

from .jit import jit


@jit(inline="always")
def _dot(ax, ay, az, bx, by, bz):
    return ax * bx + ay * by + az * bz


@jit(inline="always")
def nan_min(a, b):
    """np.minimum of two floats: NaN if either is NaN."""
    if a != a or b != b:
        return a + b
    return a if a < b else b


@jit(inline="always")
def _point_segment2(xx, xy, xz, px, py, pz, dx, dy, dz, dd):
    """Squared distance [m^2] from the point x to the segment p + t d, t in [0, 1]
    (dd = d . d)."""
    rx, ry, rz = xx - px, xy - py, xz - pz
    t = _dot(rx, ry, rz, dx, dy, dz) / dd if dd > 0 else 0.0
    if t < 0.0:
        t = 0.0
    elif t > 1.0:
        t = 1.0
    rx, ry, rz = rx - t * dx, ry - t * dy, rz - t * dz
    return _dot(rx, ry, rz, rx, ry, rz)


@jit(inline="always")
def distance(p1x, p1y, p1z, q1x, q1y, q1z, p2x, p2y, p2z, q2x, q2y, q2z):
    """Shortest distance [m] between the segments [p1, q1] and [p2, q2], given by their
    coordinates [m]: one pair, scalar by scalar (inlined into the kernels that use it).

    The minimum is taken over the squared candidates and the square root once: sqrt is
    correctly rounded and monotone, so sqrt(min(x, y)) = min(sqrt(x), sqrt(y)) exactly (NaN
    included), the reference's result with one square root instead of five."""
    d1x, d1y, d1z = q1x - p1x, q1y - p1y, q1z - p1z
    d2x, d2y, d2z = q2x - p2x, q2y - p2y, q2z - p2z
    rx, ry, rz = p1x - p2x, p1y - p2y, p1z - p2z
    a = _dot(d1x, d1y, d1z, d1x, d1y, d1z)
    e = _dot(d2x, d2y, d2z, d2x, d2y, d2z)
    b = _dot(d1x, d1y, d1z, d2x, d2y, d2z)
    c = _dot(d1x, d1y, d1z, rx, ry, rz)
    f = _dot(d2x, d2y, d2z, rx, ry, rz)
    dist2 = nan_min(nan_min(_point_segment2(p1x, p1y, p1z, p2x, p2y, p2z, d2x, d2y, d2z, e),
                      _point_segment2(q1x, q1y, q1z, p2x, p2y, p2z, d2x, d2y, d2z, e)),
                 nan_min(_point_segment2(p2x, p2y, p2z, p1x, p1y, p1z, d1x, d1y, d1z, a),
                      _point_segment2(q2x, q2y, q2z, p1x, p1y, p1z, d1x, d1y, d1z, a)))
    denom = a * e - b * b
    if denom > 1e-14 * a * e:              # not parallel: one stationary point
        s = (b * f - c * e) / denom
        t = (a * f - b * c) / denom
        if s >= 0 and s <= 1 and t >= 0 and t <= 1:
            wx = rx + s * d1x - t * d2x
            wy = ry + s * d1y - t * d2y
            wz = rz + s * d1z - t * d2z
            dist2 = nan_min(_dot(wx, wy, wz, wx, wy, wz), dist2)
    return sqrt(dist2)


@jit()
def segment_distances(p1, q1, p2, q2, out):
    """Shortest distance [m] between the segments [p1[n], q1[n]] and [p2[n], q2[n]]: p1, q1,
    p2, q2 (N, 3) C-contiguous float64 [m]; written to out (N,)."""
    for n in range(p1.shape[0]):
        out[n] = distance(p1[n, 0], p1[n, 1], p1[n, 2], q1[n, 0], q1[n, 1], q1[n, 2],
                          p2[n, 0], p2[n, 1], p2[n, 2], q2[n, 0], q2[n, 1], q2[n, 2])
