"""The admissibility kernel's inputs (:mod:`pp3rss.fast.admissibility`): the robot's constants
vector, its layout declared once in :data:`ENTRIES` (the geometry, the branches and the limits, 0
where absent), and the list of the robot's columns (:func:`columns`).  This module does not
import numba, so that the entry points build them before any kernel is loaded.
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np

from ..names import LEG_ITEMS, PAIR_ITEMS, PISTON_ITEMS, STROKE_ITEMS, constraint_names


#: the constants vector of the kernel, in order: (name, size, meaning [unit])
ENTRIES = (
    ("a", 1, "rotary link length a [m]"),
    ("a2", 1, "a^2 [m^2]"),
    ("l2", 1, "l^2 [m^2]"),
    ("two_a", 1, "2 a [m]"),
    ("b3", 1, "b^3 [m^3]"),
    ("bvx", 3, "x components of b v'_i, leg i [m]"),
    ("bvy", 3, "y components of b v'_i [m]"),
    ("bvz", 3, "z components of b v'_i (0) [m]"),
    ("s", 3, "IK branches s_i (eq. 8)"),
    ("lo", 3, "lower ends of the strokes q_x, q_y, q_z [m] (0 where absent, as every limit)"),
    ("hi", 3, "upper ends of the strokes [m]"),
    ("cone_A", 1, "cone_A [rad]"),
    ("sA", 3, "unit socket axis at A_i in (u_i, t_i, e3)"),
    ("cone_B", 1, "cone_B [rad]"),
    ("lBx", 3, "x components of the socket axis at B_i of leg i in {M}"),
    ("lBy", 3, "y components of it"),
    ("lBz", 3, "z components of it"),
    ("cone_M", 1, "cone_M [rad]"),
    ("two_r", 1, "2 r [m]"),
    ("rr", 1, "r + r_p (r = 0 without middle_link_radius) [m]"),
)


def _offsets():
    off, k = {}, 0
    for name, size, _ in ENTRIES:
        off[name] = k
        k += size
    return off, k


_OFFSETS, SIZE = _offsets()
#: offset of each entry in the vector (``OFF.bvx``)
OFF = namedtuple("Offsets", [e[0] for e in ENTRIES])(**_OFFSETS)
_CACHE: dict = {}
_COLS: dict = {}


def constants(p) -> np.ndarray:
    """The kernel's constants vector (SIZE,) of RobotParams ``p`` (read-only), cached by
    identity (params are frozen).  Each value is computed by the same expression as in
    :func:`pp3rss.admissibility.evaluate_reference` (so the same bits)."""
    hit = _CACHE.get(id(p))
    if hit is not None and hit[0] is p:
        return hit[1]
    lim = p.limits
    c = np.zeros(SIZE)

    def put(name, value):
        k = _OFFSETS[name]
        v = np.ravel(np.asarray(value, dtype=float))
        c[k:k + v.size] = v

    put("a", p.a)
    put("a2", p.a ** 2)
    put("l2", p.l ** 2)
    put("two_a", 2.0 * p.a)
    put("b3", p.b ** 3)
    bv = p.b * p.v_prime
    put("bvx", bv[:, 0])
    put("bvy", bv[:, 1])
    put("bvz", bv[:, 2])
    put("s", p.branches)
    for j, it in enumerate(STROKE_ITEMS):
        stroke = lim[it].stroke
        if stroke is not None:
            c[OFF.lo + j], c[OFF.hi + j] = float(stroke[0]), float(stroke[1])
    jt = lim.joints
    if jt.cone_A is not None:
        s = np.asarray(jt.socket_axis_A, dtype=float)
        put("cone_A", jt.cone_A)
        put("sA", s / np.linalg.norm(s))
    if jt.cone_B is not None:
        s = np.asarray(jt.socket_axis_B, dtype=float)
        s = s / np.linalg.norm(s)
        vp = p.v_prime
        wp = np.cross(np.array([0.0, 0.0, 1.0]), vp)
        local = s[0] * vp + s[1] * wp + s[2] * np.array([0.0, 0.0, 1.0])
        put("cone_B", jt.cone_B)
        put("lBx", local[:, 0])
        put("lBy", local[:, 1])
        put("lBz", local[:, 2])
    if jt.cone_M is not None:
        put("cone_M", jt.cone_M)
    r = lim.clearance.middle_link_radius
    if r is not None:
        put("two_r", 2 * r)
    if lim.clearance.piston_radius is not None:
        put("rr", (0.0 if r is None else r) + lim.clearance.piston_radius)
    c.setflags(write=False)
    if len(_CACHE) > 64:
        _CACHE.clear()
    _CACHE[id(p)] = (p, c)
    return c


#: every column the kernel computes, in the order of
#: :func:`pp3rss.admissibility.constraint_names` for a robot with every limit; a robot's own
#: columns are a subsequence (:func:`columns`)
ALL = tuple([("reach", it) for it in LEG_ITEMS] + [("singularity", it) for it in LEG_ITEMS]
            + [("singularity", "platform")] + [("stroke", it) for it in STROKE_ITEMS]
            + [("cone_A", it) for it in LEG_ITEMS] + [("cone_B", it) for it in LEG_ITEMS]
            + [("cone_M", "platform")] + [("clearance", it) for it in PAIR_ITEMS + PISTON_ITEMS])
NCOL = len(ALL)
#: the index of each column in :data:`ALL`
COL = namedtuple("Columns", "reach1 reach2 reach3 sing1 sing2 sing3 sing_p stroke_x stroke_y "
                            "stroke_z cA1 cA2 cA3 cB1 cB2 cB3 cM d12 d13 d23 dp1 dp2 dp3")(
    *range(NCOL))


def columns(p) -> np.ndarray:
    """(K,) int64: the index in :data:`ALL` of each column of
    :func:`pp3rss.admissibility.constraint_names` of RobotParams ``p``, in its order (read-only,
    cached by identity)."""
    hit = _COLS.get(id(p))
    if hit is not None and hit[0] is p:
        return hit[1]
    cols = np.array([ALL.index(name) for name in constraint_names(p)], dtype=np.int64)
    cols.setflags(write=False)
    if len(_COLS) > 64:
        _COLS.clear()
    _COLS[id(p)] = (p, cols)
    return cols
