"""Admissibility of poses: the one vectorised predicate behind check, envelope and workspace.

robot-model.md ("Limits"): a pose is **admissible** when it is reachable, not within the
singularity tolerance (|n_i . (e3 x u_i)|, |det W| / b^3, |cos pitch|), and within every stroke,
cone and clearance of the robot file's ``[limits.*]`` tables.  :func:`evaluate` returns, for poses
(..., 6), the signed margin of every constraint, one column per (limit, item) with the names of
robot-model.md; every user (``pp3rss check``, ``envelope``, ``workspace``, the robot file's home
check) calls it, none re-implements a constraint.

Columns (present when the robot file gives the limit; reach and singularity always), each with
its margin (> 0 inside, 0 on the edge) and the scale that normalises it:

- ``reach``, ``leg 1..3``: sqrt(E1^2 + E2^2) - |E3| [m^2] (eq. 8, as
  :func:`pp3rss.kinematics.reach_margin`); scale 2 a b (the largest sqrt(E1^2 + E2^2)).
- ``singularity``, ``leg 1..3``: |n_i . (e3 x u_i)| - tol (type I); ``singularity``,
  ``platform``: min(|det W| / b^3, |cos pitch|) - tol (type II and Euler-angle); dimensionless,
  scale 1 (every measure is <= 1).
- ``stroke``, ``q_x`` / ``q_y`` / ``q_z``: min(q - min, max - q) [m]; scale half the stroke.
- ``cone_A``, ``leg 1..3``: cone_A - angle(n_i, socket axis) [rad]; ``cone_B``: cone_B -
  angle(-n_i, socket axis); ``cone_M``, ``platform``: cone_M - angle(R e3, e3) (the tilt);
  scale the cone.
- ``clearance``, ``legs 1-2`` / ``legs 1-3`` / ``legs 2-3``: dist(A_i B_i, A_j B_j) - 2 r [m];
  ``leg i-piston``: dist(A_i B_i, B M) - (r + r_p) (r = 0 if the file gives only r_p); scale l.

A pose is admissible when every margin is >= 0.  The normalised margin is margin / scale
(dimensionless, of order 1 inside: <= 1 for every column but clearance); the **binding**
constraint of a sample is the column with the smallest normalised margin.  Each column also carries the measured ``value``
(the angle, distance, |measure|, coordinate or reach margin) and the ``limit`` it is compared
with, in the same unit, so that a report can say "leg 2 at 1.05 rad > 1.0 rad".

Unreachable legs.  Where a leg cannot close (|E3| > sqrt(E1^2 + E2^2)), theta_i is the nearest
angle (the acos argument of eq. 8 clipped to +-1) and n_i = (B_i - A_i) / |B_i - A_i| (which is
(B_i - A_i) / l where the leg closes): every other margin is finite and describes that nearest
configuration, and the sample is inadmissible by its reach margin (``reachable`` says which
legs).  Nothing is NaN for finite poses.

Frames of the socket axes (robot-model.md): at A_i in the rotary link's frame (u_i, t_i, e3),
t_i = e3 x u_i; at B_i in leg i's platform frame (v'_i, e3 x v'_i, e3), turned by R.  Angles are
computed as atan2(|a x b|, a . b) (accurate near 0 and pi, unlike acos).  The capsules are the
segments A_i B_i (radius r, middle links) and B M (radius r_p, the piston: from the base origin
B at z = 0 to M); their distances are the exact segment-segment distances
(:func:`segment_distance`).

Backends: :func:`evaluate` runs the compiled kernel :mod:`pp3rss.fast.admissibility` where
numba is present (``backend="auto"``), and this module's numpy code, :func:`evaluate_reference`,
otherwise or with ``backend="numpy"``; the two agree bitwise where their arithmetic is the same
and to a few eps elsewhere (libm's atan2 and acos against numpy's; the kernel's module doc).

This module is on the core floor: it imports only kinematics, names, errors and
:mod:`pp3rss.backend` (which imports the compiled kernels on the first call that needs them).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .backend import backend_module
from .errors import InputError, RobotFileError
from .kinematics import SINGULARITY_TOL, det3, ik_coefficients_from, platform_vectors
from .names import (LEG_ITEMS, PAIR_ITEMS, PISTON_ITEMS, STROKE_ITEMS,  # noqa: F401 (API)
                    constraint_names)

PAIRS = ((0, 1), (0, 2), (1, 2))

#: The robot-file key of each limit name (for error messages); reach and singularity have none.
LIMIT_KEYS = {"stroke": "limits.{item}.stroke", "cone_A": "limits.joints.cone_A",
              "cone_B": "limits.joints.cone_B", "cone_M": "limits.joints.cone_M"}


# --- geometry ------------------------------------------------------------------------------------

def _dot(a, b):
    """a . b over the last axis (3 components; faster than einsum for small arrays)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _cross(a, b):
    """a x b over the last axis (..., 3)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def angle_between(a, b):
    """Angle [rad] between vectors a and b (..., 3), atan2(|a x b|, a . b), in [0, pi]."""
    c = _cross(a, b)
    return np.arctan2(np.sqrt(_dot(c, c)), _dot(a, b))


def _point_segment(x, p, d, dd):
    """Distance from points x to the segments p + t d, t in [0, 1] (dd = d . d)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dd > 0, _dot(x - p, d) / np.where(dd > 0, dd, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    r = x - p - t[..., None] * d
    return np.sqrt(_dot(r, r))


def segment_distance(p1, q1, p2, q2, backend="auto"):
    """Shortest distance [m] between the segments [p1, q1] and [p2, q2] (each (..., 3),
    broadcast); returns (...).  ``backend``: "auto" (the compiled kernel
    :func:`pp3rss.fast.geometry.segment_distances` where numba is present, bitwise equal to the
    reference), "numba" or "numpy" (:func:`segment_distance_reference`)."""
    fast = backend_module(backend)
    p1, q1, p2, q2 = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (p1, q1, p2, q2)))
    if fast is None or p1.shape[-1:] != (3,):
        return segment_distance_reference(p1, q1, p2, q2)
    shape = p1.shape[:-1]
    flat = [np.ascontiguousarray(x.reshape(-1, 3)) for x in (p1, q1, p2, q2)]
    out = np.empty(flat[0].shape[0])
    fast.geometry.segment_distances(*flat, out)
    return out.reshape(shape)


def segment_distance_reference(p1, q1, p2, q2):
    """Shortest distance [m] between the segments [p1, q1] and [p2, q2] (each (..., 3)): the
    numpy reference of :func:`segment_distance`.

    The squared distance |p1 + s d1 - p2 - t d2|^2 is convex on (s, t) in [0, 1]^2, so its
    minimum is the stationary point of the two lines where that lies inside the square, or else
    on an edge of the square: an end point of one segment against the other segment (a clamped
    projection).  The result is the smallest of the (valid) interior candidate and the four
    end-point distances; exact for parallel, crossing and point segments.  Broadcasts;
    returns (...).
    """
    p1, q1, p2, q2 = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (p1, q1, p2, q2)))
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e = _dot(d1, d1), _dot(d2, d2)
    b, c, f = _dot(d1, d2), _dot(d1, r), _dot(d2, r)
    dist = np.minimum(np.minimum(_point_segment(p1, p2, d2, e), _point_segment(q1, p2, d2, e)),
                      np.minimum(_point_segment(p2, p1, d1, a), _point_segment(q2, p1, d1, a)))
    denom = a * e - b * b
    ok = denom > 1e-14 * a * e                  # not parallel: one stationary point
    safe = np.where(ok, denom, 1.0)
    s = (b * f - c * e) / safe
    t = (a * f - b * c) / safe
    inside = ok & (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
    w = r + s[..., None] * d1 - t[..., None] * d2
    return np.where(inside, np.minimum(np.sqrt(_dot(w, w)), dist), dist)


# --- the predicate -------------------------------------------------------------------------------

@dataclass(frozen=True)
class Admissibility:
    """Margins of every constraint at poses (...): see the module doc for the columns.

    names : (K,) tuple of (limit, item); margin, value, limit : (..., K) in the constraint's own
    unit (margin > 0 inside); scale : (K,) normalisation (margin / scale is dimensionless);
    reachable : (..., 3) bool per leg; q : (..., 6) joint coordinates (theta_i in (-pi, pi],
    nearest angle where a leg is unreachable); measures : signed singularity measures type1
    (..., 3) = n_i . (e3 x u_i), type2 (...) = det(W) / b^3, euler (...) = cos(pitch); tol : the
    singularity tolerance used.
    """

    names: tuple
    margin: np.ndarray
    value: np.ndarray
    limit: np.ndarray
    scale: np.ndarray
    reachable: np.ndarray
    q: np.ndarray
    measures: dict
    tol: float

    @property
    def normalised(self):
        """margin / scale (..., K), dimensionless."""
        return self.margin / self.scale

    @property
    def admissible(self):
        """(...) bool: every margin >= 0."""
        return np.all(self.margin >= 0.0, axis=-1)

    @property
    def worst(self):
        """(...) the smallest normalised margin (>= 0 iff admissible)."""
        return self.normalised.min(axis=-1)

    @property
    def binding(self):
        """(...) int: column of the binding constraint (smallest normalised margin)."""
        return np.argmin(self.normalised, axis=-1)

    def binding_name(self, index=()):
        """(limit, item) of the binding constraint of one sample (``index`` into the batch)."""
        return self.names[int(np.asarray(self.binding)[index])]

    def column(self, limit, item):
        """Index of the column (limit, item); KeyError if the robot has no such constraint."""
        try:
            return self.names.index((limit, item))
        except ValueError:
            raise KeyError((limit, item)) from None

    def violated(self, index=()):
        """[(limit, item), ...] of the constraints violated at one sample."""
        m = np.asarray(self.margin)[index]
        return [self.names[k] for k in np.flatnonzero(m < 0.0)]


def _check_pose(pose):
    pose = np.asarray(pose, dtype=float)
    if pose.ndim == 0 or pose.shape[-1] != 6:
        raise InputError(f"pose must have shape (..., 6), got shape {pose.shape}")
    if not np.all(np.isfinite(pose)):
        idx = np.argwhere(~np.isfinite(pose))[0]
        raise InputError(f"pose is not finite at index {tuple(int(i) for i in idx)}")
    return pose


def evaluate(p, pose, q=None, tol=SINGULARITY_TOL, backend="auto") -> Admissibility:
    """Margins of every constraint of robot ``p`` at poses (..., 6) [m, rad].

    q : optional (..., 6) joint coordinates to use for theta_i (default: the inverse kinematics
    of the robot's working mode, eq. 8, with the nearest angle for an unreachable leg),
    broadcast with ``pose``; tol : singularity tolerance (dimensionless, as
    :func:`pp3rss.kinematics.check_singularity`); backend : "auto" (the compiled kernel
    :func:`pp3rss.fast.admissibility.evaluate` where numba is present), "numba" or "numpy"
    (:func:`evaluate_reference`).  The two agree bitwise where their arithmetic is the same and
    to a few eps of each column's scale where it is not (atan2, acos: see
    :mod:`pp3rss.fast.admissibility`).
    Returns an :class:`Admissibility` (never raises for finite poses; InputError otherwise).
    """
    fast = backend_module(backend)
    if fast is None:
        return evaluate_reference(p, pose, q=q, tol=tol, segments=backend)
    pose = _check_pose(pose)
    if q is not None:
        q = np.asarray(q, dtype=float)
        pose, q = np.broadcast_arrays(pose, q)
    r = fast.admissibility_arrays(p, pose, q, tol)
    names, scale = _columns(p)
    type2, euler = r["type2"], r["euler"]
    if pose.ndim == 1:                  # numpy scalars, as the reference's
        type2, euler = type2[()], euler[()]
    return Admissibility(names=names, margin=r["margin"], value=r["value"], limit=r["limit"],
                         scale=scale.copy(), reachable=r["reachable"], q=r["q"],
                         measures={"type1": r["type1"], "type2": type2, "euler": euler},
                         tol=tol)


_COLUMNS: dict = {}


def _columns(p):
    """(names, scales (K,)) of robot ``p``: :func:`constraint_names` and the scale of each
    column, as the module doc gives them (and :func:`evaluate_reference` computes them);
    cached by identity (params are frozen), the array read-only."""
    hit = _COLUMNS.get(id(p))
    if hit is not None and hit[0] is p:
        return hit[1], hit[2]
    names = constraint_names(p)
    lim, out = p.limits, []
    for limit, item in names:
        if limit == "reach":
            out.append(float(2 * p.a * p.b))
        elif limit == "singularity":
            out.append(1.0)
        elif limit == "stroke":
            lo, hi = float(lim[item].stroke[0]), float(lim[item].stroke[1])
            half = 0.5 * (hi - lo)
            out.append(float(half) if half > 0 else 1.0)
        elif limit == "clearance":
            out.append(float(p.l))
        else:
            out.append(float(getattr(lim.joints, limit)))
    scale = np.array(out)
    scale.setflags(write=False)
    if len(_COLUMNS) > 64:
        _COLUMNS.clear()
    _COLUMNS[id(p)] = (p, names, scale)
    return names, scale


def evaluate_reference(p, pose, q=None, tol=SINGULARITY_TOL, segments="auto") -> Admissibility:
    """The numpy reference of :func:`evaluate` (the same arguments but ``backend``), whole
    arrays at a time: the definition the compiled kernel is tested against.  ``segments``:
    the backend of its segment distances (:func:`segment_distance`: bitwise the same)."""
    pose = _check_pose(pose)
    if q is not None:
        q = np.asarray(q, dtype=float)
        pose, q = np.broadcast_arrays(pose, q)
    lim = p.limits
    R, P = platform_vectors(p, pose)
    z = pose[..., 2]
    E1, E2, E3 = ik_coefficients_from(p, P, z)
    rho = np.hypot(E1, E2)
    reach = rho - np.abs(E3)                      # kinematics.reach_margin, eq. 8
    reachable = reach >= 0.0
    if q is None:
        with np.errstate(divide="ignore", invalid="ignore"):
            c = np.where(rho > 0, E3 / np.where(rho > 0, rho, 1.0), 0.0)
        theta = np.arctan2(E1, E2) + p.branches * np.arccos(np.clip(c, -1.0, 1.0))
        theta = (theta + np.pi) % (2 * np.pi) - np.pi
        q = np.concatenate([pose[..., 0:3], theta], axis=-1)
    else:
        theta = q[..., 3:6]
    ct, st = np.cos(theta), np.sin(theta)
    zero = np.zeros_like(ct)
    u = np.stack([ct, st, zero], axis=-1)                     # (..., 3 legs, 3)
    t = np.stack([-st, ct, zero], axis=-1)
    A = p.a * u                                               # A_i - B
    Bi = P.copy()
    Bi[..., 2] += z[..., None]                                # B_i - B
    d = Bi - A
    dn = np.sqrt(_dot(d, d))
    n = d / np.where(dn > 0, dn, 1.0)[..., None]
    # singularity measures (kinematics.singularity_measures: k_i / a, det(W) / b^3, cos pitch)
    type1 = _dot(n, t)
    W = _cross(P, n)
    type2 = det3(W) / p.b ** 3
    euler = np.cos(pose[..., 4])

    names, margins, values, limits, scales = [], [], [], [], []

    def add(limit, items, margin, value, lim_value, scale):
        margin = np.asarray(margin, dtype=float)
        if margin.shape == z.shape:
            margin, value, lim_value = margin[..., None], np.asarray(value)[..., None], \
                np.asarray(lim_value)[..., None]
        for k, it in enumerate(items):
            names.append((limit, it))
            margins.append(margin[..., k])
            values.append(np.broadcast_to(np.asarray(value, dtype=float)[..., k], z.shape))
            limits.append(np.broadcast_to(np.asarray(lim_value, dtype=float)[..., k], z.shape))
            scales.append(float(scale))

    add("reach", LEG_ITEMS, reach, reach, np.zeros(3), 2 * p.a * p.b)
    a1 = np.abs(type1)
    add("singularity", LEG_ITEMS, a1 - tol, a1, np.full(3, tol), 1.0)
    ap = np.minimum(np.abs(type2), np.abs(euler))
    add("singularity", ("platform",), ap - tol, ap, tol, 1.0)
    for j, it in enumerate(STROKE_ITEMS):
        stroke = lim[it].stroke
        if stroke is None:
            continue
        lo, hi = float(stroke[0]), float(stroke[1])
        v = pose[..., j]
        below = v - lo <= hi - v
        half = 0.5 * (hi - lo)
        add("stroke", (it,), np.minimum(v - lo, hi - v), v, np.where(below, lo, hi),
            half if half > 0 else 1.0)
    jt = lim.joints
    if jt.cone_A is not None:
        s = np.asarray(jt.socket_axis_A, dtype=float)
        s = s / np.linalg.norm(s)
        axis = s[0] * u + s[1] * t + s[2] * np.array([0.0, 0.0, 1.0])
        ang = angle_between(n, axis)
        add("cone_A", LEG_ITEMS, jt.cone_A - ang, ang, np.full(3, jt.cone_A), jt.cone_A)
    if jt.cone_B is not None:
        s = np.asarray(jt.socket_axis_B, dtype=float)
        s = s / np.linalg.norm(s)
        vp = p.v_prime                                        # (3 legs, 3) in {M}
        wp = np.cross(np.array([0.0, 0.0, 1.0]), vp)          # e3 x v'_i
        local = s[0] * vp + s[1] * wp + s[2] * np.array([0.0, 0.0, 1.0])
        axis = np.einsum("...ij,kj->...ki", R, local)
        ang = angle_between(-n, axis)
        add("cone_B", LEG_ITEMS, jt.cone_B - ang, ang, np.full(3, jt.cone_B), jt.cone_B)
    if jt.cone_M is not None:
        tilt = np.arctan2(np.hypot(R[..., 0, 2], R[..., 1, 2]), R[..., 2, 2])
        add("cone_M", ("platform",), jt.cone_M - tilt, tilt, jt.cone_M, jt.cone_M)
    cl = lim.clearance
    r = cl.middle_link_radius
    if r is not None:
        dist = np.stack([segment_distance(A[..., i, :], Bi[..., i, :], A[..., j, :], Bi[..., j, :],
                                          segments)
                         for i, j in PAIRS], axis=-1)
        add("clearance", PAIR_ITEMS, dist - 2 * r, dist, np.full(3, 2 * r), p.l)
    if cl.piston_radius is not None:
        rr = (0.0 if r is None else r) + cl.piston_radius
        M = np.zeros(z.shape + (1, 3))
        M[..., 0, 2] = z
        dist = segment_distance(A, Bi, np.zeros(3), M, segments)
        add("clearance", PISTON_ITEMS, dist - rr, dist, np.full(3, rr), p.l)

    return Admissibility(names=tuple(names), margin=np.stack(margins, axis=-1),
                         value=np.stack(values, axis=-1), limit=np.stack(limits, axis=-1),
                         scale=np.array(scales), reachable=reachable, q=q,
                         measures={"type1": type1, "type2": type2, "euler": euler}, tol=tol)


def worst_margins(p, pose, tol=SINGULARITY_TOL, backend="auto") -> dict:
    """What a grid of poses needs from :func:`evaluate`, without its (..., K) arrays: for poses
    (..., 6) [m, rad] of robot ``p`` (theta_i from the inverse kinematics), a dict of
    worst (...) the smallest normalised margin (:attr:`Admissibility.worst`), binding (...)
    int16 its column (:attr:`Admissibility.binding`), admissible (...) bool, reachable
    (..., 3) bool, theta (..., 3) theta_i [rad] (``q[..., 3:6]``), type1 (..., 3) and type2
    (...) the signed singularity measures, and names
    (the columns).  Compiled (:func:`pp3rss.fast.admissibility.worst`: the same bits as
    :func:`evaluate`'s arrays reduced) or, with ``backend="numpy"`` or without numba, from
    :func:`evaluate_reference`."""
    fast = backend_module(backend)
    names, scale = _columns(p)
    if fast is None:
        ev = evaluate_reference(p, pose, tol=tol)
        return {"worst": ev.worst, "binding": ev.binding.astype(np.int16),
                "admissible": ev.admissible, "reachable": ev.reachable,
                "theta": ev.q[..., 3:6], "type1": ev.measures["type1"],
                "type2": np.asarray(ev.measures["type2"]),
                "names": ev.names}
    r = fast.admissibility_worst(p, _check_pose(pose), scale, tol)
    r["names"] = names
    return r


def admissible(p, pose, q=None, tol=SINGULARITY_TOL, backend="auto"):
    """(...) bool: poses (..., 6) [m, rad] admissible for robot ``p``: every margin of
    :func:`evaluate` >= 0, the numpy reference's verdict (:func:`evaluate_reference`).

    Compiled (``backend`` "auto" or "numba", ``q`` None): the verdict kernel
    :func:`pp3rss.fast.admissibility_verdict.admissible` decides every pose whose margins are
    all clear of zero (its module doc: surrogates within 1e-11 of the margins, a band of
    1e-9); the few it leaves undecided (within the band of a limit, or a leg about to lose
    closure) are evaluated by the numpy reference.  With ``q``, ``backend="numpy"`` or without
    numba: :func:`evaluate`'s margins."""
    fast = backend_module(backend)
    if fast is None or q is not None:
        return evaluate(p, pose, q=q, tol=tol, backend=backend).admissible
    pose = _check_pose(pose)
    v = fast.admissibility_verdicts(p, pose, _columns(p)[1], tol).reshape(-1)
    out = v == 1
    unsure = v == 2
    if unsure.any():
        out[unsure] = evaluate_reference(p, pose.reshape(-1, 6)[unsure], tol=tol).admissible
    return out.reshape(pose.shape[:-1])


# --- the robot file's home pose ------------------------------------------------------------------

def check_home_limits(p):
    """Raise :class:`RobotFileError` if the home pose violates its own cones or clearances,
    naming the key, the leg (or pair) and both numbers (strokes, reach and singularity are
    checked by :mod:`pp3rss.params` and :func:`pp3rss.kinematics.check_home_pose`)."""
    ev = evaluate(p, p.home, backend="numpy")     # one pose: no need to load numba
    for k, (limit, item) in enumerate(ev.names):
        if limit not in ("cone_A", "cone_B", "cone_M", "clearance") or ev.margin[k] >= 0:
            continue
        v, lv = float(ev.value[k]), float(ev.limit[k])
        if limit == "cone_M":
            what = f"has platform tilt {v:.6g} rad > {lv:.6g} rad"
        elif limit.startswith("cone"):
            what = f"has {item} at {v:.6g} rad > {lv:.6g} rad"
        elif "piston" in item:
            what = (f"has {item.replace('-piston', '')} {v:.6g} m from the piston < r + r_p = "
                    f"{lv:.6g} m")
        else:
            what = f"has {item} {v:.6g} m apart < 2 r = {lv:.6g} m"
        keyname = LIMIT_KEYS.get(limit) or (
            "limits.clearance.piston_radius" if "piston" in item
            else "limits.clearance.middle_link_radius")
        hint = ""
        if limit in ("cone_A", "cone_B"):
            hint = (f" (the socket axis limits.joints.socket_axis_{limit[-1]} does not suit this "
                    f"geometry: `pp3rss sockets --robot {p.source}` prints the socket axes "
                    "that centre the cones at home)")
        raise RobotFileError(f"{p.source}: key '{keyname}': home pose {what}{hint}")
