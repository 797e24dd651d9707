"""The compiled admissibility predicate (pp3rss.fast.admissibility, the default backend of
pp3rss.admissibility.evaluate) against the numpy reference (evaluate_reference) on random seeded
robots with every combination of limit tables, at random, unreachable, near-singular and
out-of-stroke poses, with and without given joint coordinates, for several batch shapes.

How close the two must be follows from where their arithmetic differs (the kernel's module doc):

* bitwise: everything computed from R, p_i, E1..E3 and hypot(E1, E2) (libm's sin, cos and
  hypot, numpy's too on this machine: checked, see ``_numpy_is_libm``), i.e. the reach margins,
  ``reachable``, the strokes and cos(pitch); with given q also cos/sin theta_i (libm), so n_i,
  both singularity measures and the clearances;
* the inverse kinematics' theta_i = atan2(E1, E2) + s_i acos(c), c = E3 / rho bitwise: numpy's
  SIMD atan2 and acos are within 1 ulp of libm, the kernel's polynomial ones (fast.trig) within
  1 and 2 ulp (test_atan2_acos_against_libm), so each differs by <= 2 and 3 ulp of pi
  (4 and 6 eps); the sum and the wrap (+pi, -pi) can round differently by one ulp of 2 pi each
  (3 x 4 eps): |d theta| <= 22 eps, DTHETA = 24 eps, modulo 2 pi (a theta at the wrap point
  -pi may come out as pi - 0);
* everything after theta is Lipschitz in it: cos, sin move by <= d theta + eps (the polynomial
  sincos is within 1 ulp of 1 of libm), A_i = a u_i by dA = 2 a (DTHETA + eps), n_i =
  (B_i - A_i) / |B_i - A_i| by dn_i = 2 dA / |B_i - A_i| + 4 eps; the type I measure n.t by
  dn + 2 (DTHETA + eps); det(W) / b^3 (rows p_i x n_i, |p_i| = b) by sum_i dn_i + 16 eps; a cone
  angle by (pi / 2) (dn + d axis) + 8 eps (the angle between unit vectors is at most pi / 2 times
  their chord; atan2 a few ulp; the axis at B_i, R times its {M} components, is bitwise R but
  summed in another order than np.einsum's: d axis 4 eps); a segment distance by 2 dA
  (1-Lipschitz in each end point) plus the rounding of its squared form,
  32 eps L^2 / max(d, sqrt(eps) L) (L the size of the points: the square root of a squared
  distance that carries ~eps L^2 of round-off; a conservative bound, the differences seen are
  below 1% of it);
* independent of theta: the tilt (cone_M) by 8 eps (sqrt vs hypot 1 ulp, two atan2 ulps of pi).
"""
import dataclasses
import functools
import math
import zlib

import numpy as np
import pytest

from pp3rss import kinematics
from pp3rss.admissibility import (Admissibility, constraint_names, evaluate,
                                  evaluate_reference)
from pp3rss.errors import InputError
from pp3rss.params import Group, Record
from pp3rss.rig import example_robot
from pp3rss.testing import random_limits, random_params

numba = pytest.importorskip("numba")

EPS = np.finfo(float).eps
DTHETA = 24 * EPS

#: the limit keys whose presence the tests vary, as (table, key)
LIMIT_KEYS = (("q_x", "stroke"), ("q_y", "stroke"), ("q_z", "stroke"), ("joints", "cone_A"),
              ("joints", "cone_B"), ("joints", "cone_M"), ("clearance", "middle_link_radius"),
              ("clearance", "piston_radius"))


def _without(p, drop):
    """Robot ``p`` with the limit keys ``drop`` (a set of (table, key)) absent."""
    records = {}
    for name, rec in p.limits.items():
        vals = dict(rec.items())
        for table, k in drop:
            if table == name:
                vals[k] = None
        records[name] = Record(rec.table, vals)
    return dataclasses.replace(p, limits=Group("limits", records))


#: the robots: the example rig; random robots with every limit (1), none (2), and each key
#: absent or present at random (3-8)
ROBOT_IDS = ["example rig"] + [f"random{seed}" for seed in range(1, 9)]


@functools.lru_cache(maxsize=None)
def _robot(name):
    if name == "example rig":
        return example_robot().params
    seed = int(name[6:])
    full = random_limits(random_params(seed), seed)
    if seed == 1:
        return full
    if seed == 2:
        return _without(full, set(LIMIT_KEYS))
    rng = np.random.default_rng(seed)
    return _without(full, {k for k in LIMIT_KEYS if rng.uniform() < 0.5})


def _poses(p, rng, n=3000):
    """Poses (n, 6) of every kind: about home, far (unreachable legs), beyond the strokes, at
    the reach boundary (found by bisection, where acos is steepest), near type I / type II
    singularities, at pitch = +-pi/2 (Euler singularity), many turns of yaw."""
    home = p.home
    k = n // 8
    near = home + rng.uniform(-1, 1, (k, 6)) * [0.05, 0.05, 0.05, 0.3, 0.3, np.pi]
    wide = home + rng.uniform(-1, 1, (k, 6)) * [0.5, 0.5, 0.6, 1.5, 1.5, np.pi]
    far = home + rng.uniform(-1, 1, (k, 6)) * [20.0, 20.0, 3.0 * p.l, 3.0, 3.0, 10.0]
    strokes = near.copy()
    strokes[:, 0:3] += rng.choice([-1.0, 1.0], (k, 3)) * rng.uniform(0.5, 5.0, (k, 3))
    # the reach boundary: bisection along rays from home in (z, roll, pitch)
    d = rng.normal(size=(k, 6)) * [0, 0, 0.3, 1.0, 1.0, 0]
    lo, hi = np.zeros(k), np.full(k, 4.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        ok = kinematics.reach_margin(p, home + mid[:, None] * d).min(axis=-1) >= 0
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    boundary = np.concatenate([home + lo[:, None] * d, home + hi[:, None] * d])
    # near-singular: the smallest measures of a wide pool
    pool = home + rng.uniform(-1, 1, (20 * k, 6)) * [0.3, 0.3, 0.4, 1.2, 1.2, np.pi]
    ref = evaluate_reference(p, pool)
    t1 = np.where(ref.reachable.all(-1), np.abs(ref.measures["type1"]).min(axis=-1), np.inf)
    t2 = np.abs(ref.measures["type2"])
    singular = np.concatenate([pool[np.argsort(t1)[:k // 2]], pool[np.argsort(t2)[:k // 2]]])
    euler = near[: k // 4].copy()
    euler[:, 4] = rng.choice([-np.pi / 2, np.pi / 2], len(euler))
    turns = near[: k // 4].copy()
    turns[:, 5] += 2 * np.pi * rng.integers(-10 ** 7, 10 ** 7, len(turns))
    turns[:, 3] += 2 * np.pi * rng.integers(-100, 100, len(turns))
    return np.concatenate([near, wide, far, strokes, boundary, singular, euler, turns])


@numba.njit(fastmath=False, error_model="numpy")
def _libm(x, y, o):
    for i in range(x.shape[0]):
        o[0, i], o[1, i], o[2, i] = math.sin(x[i]), math.cos(x[i]), math.hypot(x[i], y[i])


def _numpy_is_libm(x):
    """True if numpy's sin, cos and hypot give libm's bits (numba calls libm) on the values x:
    the condition for the bitwise parts of the comparison."""
    y = x[::-1].copy()
    o = np.empty((3, x.size))
    _libm(x, y, o)
    return (np.array_equal(o[0], np.sin(x)) and np.array_equal(o[1], np.cos(x))
            and np.array_equal(o[2], np.hypot(x, y)))


def _bounds(p, pose, ref, given_q):
    """Per-pose bounds (N, K) on |fast - reference| of margin and value, and of the measures:
    the module doc's derivation, evaluated with the reference's own geometry."""
    a, b, l = p.a, p.b, p.l
    n = pose.shape[0]
    theta = ref.q[:, 3:6]
    R, P = kinematics.platform_vectors(p, pose)
    A = p.a * np.stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)], axis=-1)
    Bi = P.copy()
    Bi[..., 2] += pose[:, 2, None]
    dlen = np.linalg.norm(Bi - A, axis=-1)                                    # (N, 3)
    size = a + l + b + np.abs(pose[:, 2:3]) + np.linalg.norm(Bi, axis=-1)    # (N, 3) [m]
    dth = 0.0 if given_q else DTHETA
    dA = 2 * a * (dth + EPS)
    with np.errstate(divide="ignore"):
        dn = np.minimum(2 * dA / dlen + 4 * EPS, 2.0)
    if given_q:
        dn = np.zeros_like(dn)
    d_axis_A = 2 * (dth + EPS)
    out = np.zeros((n, len(ref.names)))
    cols = {}
    for k, (limit, item) in enumerate(ref.names):
        cols.setdefault(limit, []).append(k)
        i = int(item[4]) - 1 if item.startswith("leg ") else None
        if limit in ("reach", "stroke"):
            bound = np.zeros(n)
        elif limit == "singularity" and i is not None:
            bound = 0.0 if given_q else dn[:, i] + 2 * (dth + EPS)
        elif limit == "singularity":
            bound = 0.0 if given_q else dn.sum(axis=-1) + 16 * EPS
        elif limit == "cone_A":
            bound = np.pi / 2 * (dn[:, i] + d_axis_A) + 8 * EPS
        elif limit == "cone_B":
            bound = np.pi / 2 * (dn[:, i] + 4 * EPS) + 8 * EPS
        elif limit == "cone_M":
            bound = np.full(n, 8 * EPS)
        else:                                                   # clearance
            v = ref.value[:, k]
            L = size.max(axis=-1)
            bound = 0.0 if given_q else (2 * dA + 32 * EPS * L ** 2
                                         / np.maximum(v, np.sqrt(EPS) * L))
        out[:, k] = bound
    # margin = +-(value - limit): one more rounding of the result
    out = out + 2 * np.spacing(np.abs(ref.value)) * (out > 0)
    t1 = 0.0 if given_q else dn + 2 * (dth + EPS)
    t2 = 0.0 if given_q else dn.sum(axis=-1) + 16 * EPS
    return out, t1, t2


def _wrap(x):
    return (x + np.pi) % (2 * np.pi) - np.pi


def _compare(p, pose, q=None):
    """The compiled result against the reference at poses (N, 6): the bounds of the module doc,
    bitwise where the arithmetic is the same; admissible, binding and worst equal but for ties
    within the bounds.  Returns the largest |difference| / bound (0 where bitwise)."""
    fa = evaluate(p, pose, q=q, backend="numba")
    ref = evaluate_reference(p, pose, q=q)
    assert isinstance(fa, Admissibility)
    assert fa.names == ref.names == constraint_names(p)
    np.testing.assert_array_equal(fa.scale, ref.scale)
    np.testing.assert_array_equal(fa.limit, ref.limit)
    assert fa.tol == ref.tol
    for x in (fa.margin, fa.value, fa.q, fa.measures["type1"], fa.measures["type2"]):
        assert np.all(np.isfinite(x))
    given = q is not None
    bound, bt1, bt2 = _bounds(p, pose, ref, given)
    angles = pose[:, 3:6].ravel() if q is None else np.concatenate(
        [pose[:, 3:6].ravel(), np.broadcast_to(q, pose.shape)[:, 3:6].ravel()])
    libm = _numpy_is_libm(angles)
    exact = bound == 0
    if not libm:                    # numpy's sin/cos/hypot are not libm's here: eps-level only
        pytest.skip("numpy's sin, cos or hypot differ from libm on this machine")
    np.testing.assert_array_equal(fa.reachable, ref.reachable)
    np.testing.assert_array_equal(fa.measures["euler"], ref.measures["euler"])
    worst = 0.0
    for name in ("margin", "value"):
        x, y = getattr(fa, name), getattr(ref, name)
        np.testing.assert_array_equal(x[exact], y[exact], err_msg=f"{name}: bitwise columns")
        diff = np.abs(x - y)
        bad = diff > bound
        assert not bad.any(), (
            f"{name}: {bad.sum()} entries beyond the bound, worst column "
            f"{ref.names[int(np.argmax(bad.any(axis=0)))]}: "
            f"{diff[bad][:3]} > {bound[bad][:3]}")
        with np.errstate(invalid="ignore", divide="ignore"):
            worst = max(worst, np.nanmax(np.where(exact, 0.0, diff / bound)))
    if given:
        np.testing.assert_array_equal(fa.q, ref.q)
        np.testing.assert_array_equal(fa.measures["type1"], ref.measures["type1"])
        np.testing.assert_array_equal(fa.measures["type2"], ref.measures["type2"])
    else:
        np.testing.assert_array_equal(fa.q[:, :3], ref.q[:, :3])
        assert np.all(np.abs(_wrap(fa.q[:, 3:] - ref.q[:, 3:])) <= DTHETA)
        assert np.all(fa.q[:, 3:] >= -np.pi) and np.all(fa.q[:, 3:] <= np.pi)
        assert np.all(np.abs(fa.measures["type1"] - ref.measures["type1"]) <= bt1)
        assert np.all(np.abs(fa.measures["type2"] - ref.measures["type2"]) <= bt2)
    # the predicate's verdicts: equal, but where a margin is within its bound of 0 (admissible)
    # or the two smallest normalised margins are within their bounds of each other (binding)
    tie_adm = np.any(np.abs(ref.margin) <= bound, axis=-1)
    assert np.array_equal(fa.admissible[~tie_adm], ref.admissible[~tie_adm])
    nb = bound / ref.scale
    srt = np.sort(ref.normalised, axis=-1)
    tie_bind = (srt[:, 1] - srt[:, 0]) <= 2 * nb.max(axis=-1)
    assert np.array_equal(fa.binding[~tie_bind], ref.binding[~tie_bind])
    assert np.all(np.abs(fa.worst - ref.worst) <= nb.max(axis=-1))
    return worst


@pytest.mark.parametrize("name", ROBOT_IDS)
def test_compiled_equals_reference(name):
    """Random robots (every limit table present or absent), poses of every kind, inverse
    kinematics in the kernel and given joint coordinates."""
    p = _robot(name)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    pose = _poses(p, rng)
    _compare(p, pose)
    # given q: the reference's own joint coordinates, and others (unrelated to the pose,
    # including angles of many turns)
    q = evaluate_reference(p, pose).q
    _compare(p, pose, q)
    q2 = q + rng.normal(0.0, 0.3, q.shape)
    q2[::5, 3:] += 2 * np.pi * rng.integers(-10 ** 6, 10 ** 6, (len(q2[::5]), 3))
    _compare(p, pose, q2)


def test_bounds_are_tight():
    """The bounds are not vacuous: the largest observed difference reaches a sizeable fraction
    of them on the example rig (so a column computed wrongly by much more than round-off, or
    swapped with another, fails)."""
    p = example_robot().params
    worst = _compare(p, _poses(p, np.random.default_rng(5), 6000))
    assert worst > 0.02


def test_a_swapped_column_is_caught():
    """The bounds are far below the differences between columns: two cone_A columns swapped
    fail the comparison (a cone axis in a wrong frame was checked to fail it too, by
    breaking the kernel once by hand)."""
    p = example_robot().params
    pose = _poses(p, np.random.default_rng(6), 800)
    fa = evaluate(p, pose, backend="numba")
    ref = evaluate_reference(p, pose)
    bound, _, _ = _bounds(p, pose, ref, False)
    kA, kB = ref.names.index(("cone_A", "leg 1")), ref.names.index(("cone_A", "leg 2"))
    swapped = fa.margin.copy()
    swapped[:, [kA, kB]] = swapped[:, [kB, kA]]
    assert np.any(np.abs(swapped - ref.margin) > bound)


@pytest.mark.parametrize("shape", [(6,), (2, 3, 6), (0, 6), (1, 6)])
def test_shapes_and_types_as_the_reference(shape):
    p = _robot("random3")
    rng = np.random.default_rng(7)
    n = int(np.prod(shape[:-1], dtype=int))
    pose = (p.home + rng.uniform(-1, 1, (n, 6)) * [0.1, 0.1, 0.1, 0.4, 0.4, 3]).reshape(shape)
    fa, ref = evaluate(p, pose), evaluate_reference(p, pose)
    for name in ("margin", "value", "limit", "reachable", "q", "scale"):
        x, y = getattr(fa, name), getattr(ref, name)
        assert x.shape == y.shape and x.dtype == y.dtype, name
    for k in ("type1", "type2", "euler"):
        x, y = fa.measures[k], ref.measures[k]
        assert np.shape(x) == np.shape(y) and type(x) is type(y), k
    assert np.shape(fa.admissible) == np.shape(ref.admissible) == shape[:-1]
    assert np.shape(fa.binding) == shape[:-1]
    if n:
        assert np.allclose(fa.margin, ref.margin, rtol=0, atol=1e-12)
        if shape == (6,):
            assert fa.binding_name() == ref.binding_name()
            assert fa.violated() == ref.violated()


def test_q_broadcasts_as_the_reference():
    p = _robot("random1")
    rng = np.random.default_rng(8)
    pose = p.home + rng.uniform(-1, 1, (4, 6)) * [0.1, 0.1, 0.1, 0.3, 0.3, 1]
    q = evaluate_reference(p, pose).q
    for x, y in ((pose[0], q), (pose, q[0]), (pose[:, None, :], q[None, :, :])):
        fa, ref = evaluate(p, x, q=y), evaluate_reference(p, x, q=y)
        assert fa.margin.shape == ref.margin.shape
        np.testing.assert_array_equal(fa.q, ref.q)
        k = [i for i, (lim, _) in enumerate(ref.names) if not lim.startswith("cone")]
        np.testing.assert_array_equal(fa.margin[..., k], ref.margin[..., k])
    for backend in ("auto", "numpy"):
        with pytest.raises(ValueError):
            evaluate(p, pose, q=q[:3], backend=backend)


def test_bad_input_gives_the_same_errors():
    p = _robot("example rig")
    for bad, match in ((np.zeros(5), r"shape \(\.\.\., 6\), got shape \(5,\)"),
                       (np.zeros((3, 7)), r"got shape \(3, 7\)"), (np.float64(1.0), "got shape"),
                       (np.array([0, 0, np.nan, 0, 0, 0]), r"not finite at index \(2,\)"),
                       (np.array([[0, 0, 0.5, 0, 0, 0], [0, np.inf, 0, 0, 0, 0]]),
                        r"not finite at index \(1, 1\)")):
        for backend in ("auto", "numpy"):
            with pytest.raises(InputError, match=match):
                evaluate(p, bad, backend=backend)
    with pytest.raises(ValueError, match="unknown backend"):
        evaluate(p, p.home, backend="fortran")


def test_numpy_backend_is_the_reference():
    p = _robot("random2")
    pose = _poses(p, np.random.default_rng(9), 400)
    a, b = evaluate(p, pose, backend="numpy"), evaluate_reference(p, pose)
    for name in ("margin", "value", "limit", "q"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_atan2_acos_against_libm():
    """The kernel's polynomial atan2 within 1 ulp and acos within 2 ulp of libm (the premise
    of DTHETA), with libm's signs of zero and +-pi; NaN propagates."""
    from pp3rss.fast import trig

    @numba.njit(fastmath=False, error_model="numpy")
    def run(y, x, c, o):
        for i in range(y.shape[0]):
            o[0, i], o[1, i] = trig.atan2(y[i], x[i]), math.atan2(y[i], x[i])
            o[2, i], o[3, i] = trig.acos(c[i]), math.acos(c[i])
    rng = np.random.default_rng(10)
    n = 400_000
    y = rng.normal(size=n) * 10.0 ** rng.integers(-8, 8, n)
    x = rng.normal(size=n) * 10.0 ** rng.integers(-8, 8, n)
    y[:50000] = x[:50000] * rng.uniform(0.4, 2.5, 50000)          # near the reductions
    y[50000:50100], x[50100:50200], x[50200:50300] = 0.0, 0.0, -0.0
    y[50300:50400] = -0.0
    c = np.concatenate([rng.uniform(-1, 1, n // 2), 1 - rng.uniform(0, 1e-7, n // 4),
                        -1 + rng.uniform(0, 1e-7, n - n // 2 - n // 4)])
    c[:4] = [1.0, -1.0, 0.0, -0.0]
    o = np.empty((4, n))
    run(y, x, c, o)
    for k, ulps in ((0, 1), (2, 2)):
        got, want = o[k], o[k + 1]
        assert np.all(np.abs(got - want) <= ulps * np.spacing(np.abs(want))), k
        assert np.array_equal(np.signbit(got), np.signbit(want))
    nan = np.empty((4, 3))
    run(np.array([np.nan, 1.0, np.nan]), np.array([1.0, np.nan, np.nan]),
        np.array([np.nan, 2.0, -2.0]), nan)
    assert np.isnan(nan[0]).all() and np.isnan(nan[2, 0])


def test_columns_of_the_kernel_are_constraint_names():
    """fast.admissibility.ALL is constraint_names of a robot with every limit, and each robot's
    columns are picked from it in order."""
    from pp3rss.fast import admissibility as fa
    full = _robot("random1")
    assert fa.ALL == constraint_names(full)
    for name in ROBOT_IDS:
        p = _robot(name)
        cols = fa.columns(p)
        assert tuple(fa.ALL[i] for i in cols) == constraint_names(p)
        assert np.all(np.diff(cols) > 0)


def _edge_poses(p, rng, n=200):
    """Pairs of poses on both sides of the admissible set's boundary, 1e-16 apart relative:
    bisection (60 halvings) on the reference's verdict between an admissible pose near home and
    an inadmissible one, so that every kind of limit is met where it binds."""
    ref = evaluate_reference
    pool = p.home + rng.uniform(-1, 1, (40 * n, 6)) * [0.3, 0.3, 0.4, 1.2, 1.2, np.pi]
    ok = ref(p, pool).admissible
    inside = np.concatenate([pool[ok], np.tile(p.home, (1, 1))])
    a = inside[rng.integers(0, len(inside), n)]
    b = pool[~ok][rng.integers(0, max(1, (~ok).sum()), n)]
    for _ in range(60):
        mid = 0.5 * (a + b)
        good = ref(p, mid).admissible
        a = np.where(good[:, None], mid, a)
        b = np.where(good[:, None], b, mid)
    return np.concatenate([a, b])


@pytest.mark.parametrize("name", ROBOT_IDS)
def test_verdict_is_the_reference(name):
    """pp3rss.admissibility.admissible (the verdict kernel, the reference for the poses it
    leaves UNSURE) gives the reference's verdict at every kind of pose, and at pairs of poses
    straddling the boundary 1e-16 apart; there the kernel leaves poses UNSURE (the band is
    used: a test of the fallback, not only of clear cases)."""
    from pp3rss import fast
    from pp3rss.admissibility import _columns, admissible
    from pp3rss.fast.admissibility_verdict import UNSURE
    p = _robot(name)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    pose = np.concatenate([_poses(p, rng, 800), _edge_poses(p, rng)])
    want = evaluate_reference(p, pose).admissible
    assert np.array_equal(admissible(p, pose), want)
    v = fast.admissibility_verdicts(p, pose, _columns(p)[1], kinematics.SINGULARITY_TOL)
    decided = v != UNSURE
    assert np.array_equal(v[decided] == 1, want[decided])
    assert np.sum(~decided[-400:]) > 0          # on the edge: some left to the reference
    assert decided[:-400].mean() > 0.9          # elsewhere nearly all decided by the kernel
    assert admissible(p, pose[:7]).shape == (7,) and admissible(p, p.home).shape == ()
    k = len(pose) - 400 + int(np.argmax(~decided[-400:]))        # one UNSURE pose, alone
    assert admissible(p, pose[k]) == want[k] and admissible(p, pose[k]).shape == ()
    assert np.array_equal(admissible(p, pose[-400:].reshape(20, 20, 6)),
                          want[-400:].reshape(20, 20))


def test_reused_trig_is_invisible():
    """The kernel reuses sin, cos and rho of the previous pose where its three angles are the
    same double (a grid): every output equals that of the pose evaluated alone, bitwise, also
    where +0 and -0 alternate (sin(-0) = -0) and where only x, y, z change; the reduction for
    grids (worst_margins) is the margins' reduction, bitwise."""
    from pp3rss.admissibility import worst_margins
    p = _robot("random1")
    rng = np.random.default_rng(3)
    base = p.home + rng.uniform(-1, 1, (6, 6)) * [0.05, 0.05, 0.05, 0.3, 0.3, np.pi]
    rows = []
    for b in base:
        for dz in (0.0, 0.01, -0.02):
            for sgn in (1.0, -1.0):
                x = b.copy()
                x[2] += dz
                x[3:6] = np.where(rng.uniform(size=3) < 0.5, sgn * 0.0, x[3:6])
                rows.append(x)
    pose = np.array(rows)
    assert np.any(np.signbit(pose[:, 3:6]) & (pose[:, 3:6] == 0))
    ev = evaluate(p, pose)
    for k in range(len(pose)):
        one = evaluate(p, pose[k:k + 1])
        for name in ("margin", "value", "limit", "q", "reachable"):
            assert np.array_equal(getattr(one, name)[0], getattr(ev, name)[k]), (k, name)
        for name in ("type1", "type2", "euler"):
            assert np.array_equal(one.measures[name][0], ev.measures[name][k]), (k, name)
    g = worst_margins(p, pose)
    assert np.array_equal(g["worst"], ev.worst) and np.array_equal(g["binding"], ev.binding)
    assert np.array_equal(g["admissible"], ev.admissible)
    assert np.array_equal(g["reachable"], ev.reachable)
    assert np.array_equal(g["theta"], ev.q[:, 3:6])
    assert np.array_equal(g["type1"], ev.measures["type1"])
    assert np.array_equal(g["type2"], ev.measures["type2"])
