"""The admissibility predicate (pp3rss.admissibility) against explicit geometry: segment
distances by a 1-D convex search, dense sampling and a bounded QP, cone angles and clearances
from the points A_i, B_i built one by one, singularity and reach measures from
pp3rss.kinematics; the home-pose check of the robot file; bad limit tables fuzzed."""
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers import explicit_geometry, search_segment_distance
from pp3rss import RobotFileError, kinematics
from pp3rss.admissibility import constraint_names, evaluate, segment_distance
from pp3rss.params import SCHEMA, from_mapping, paper_params
from pp3rss.testing import random_limits, random_params


def _segments(rng, n):
    """Random segment pairs, with parallel, crossing, touching and point cases mixed in."""
    P = rng.normal(size=(n, 4, 3))
    k = n // 6
    P[:k, 3] = P[:k, 2] + (P[:k, 1] - P[:k, 0]) * rng.uniform(-2, 2, (k, 1))      # parallel
    P[k:2 * k, 3] = P[k:2 * k, 2] + rng.normal(scale=1e-9, size=(k, 3)) + (
        P[k:2 * k, 1] - P[k:2 * k, 0])                                            # almost
    mid = 0.5 * (P[2 * k:3 * k, 0] + P[2 * k:3 * k, 1])
    P[2 * k:3 * k, 2] = mid - P[2 * k:3 * k, 3] + mid                             # crossing
    P[3 * k:4 * k, 1] = P[3 * k:4 * k, 0]                                         # a point
    P[4 * k:4 * k + 3, 2] = P[4 * k:4 * k + 3, 1]                                 # touching
    return P


@pytest.mark.parametrize("backend", ["numpy", "auto"])
def test_segment_distance_against_a_convex_search(backend):
    """The numpy reference and the default (compiled where numba is present)."""
    rng = np.random.default_rng(11)
    P = _segments(rng, 600)
    d = segment_distance(P[:, 0], P[:, 1], P[:, 2], P[:, 3], backend=backend)
    ref = np.array([search_segment_distance(*x) for x in P])
    # the search is exact to its xatol 1e-12 times |d1| (~1), then the sqrt's round-off
    np.testing.assert_allclose(d, ref, rtol=0, atol=1e-9)
    assert np.all(d[[4 * 100, 4 * 100 + 1, 4 * 100 + 2]] < 1e-12)          # touching: 0


def test_compiled_segment_distance_is_the_reference_bitwise():
    """Same operations in the same order: equal bits on random, point, parallel and identical
    segments, and NaN exactly where the reference gives NaN (NaN or inf end points)."""
    pytest.importorskip("numba")
    from pp3rss.admissibility import segment_distance_reference
    rng = np.random.default_rng(3)
    P = [rng.normal(size=(5000, 3)) * 10.0 ** rng.integers(-3, 3, (5000, 1)) for _ in range(4)]
    P[1][:500] = P[0][:500]
    P[3][500:1000] = P[2][500:1000] + 0.5 * (P[1][500:1000] - P[0][500:1000])
    P[2][1000:1500], P[3][1000:1500] = P[0][1000:1500], P[1][1000:1500]
    P[0][1500:1510] = np.nan
    P[2][1510:1520, 1] = np.inf
    a = segment_distance(*P, backend="numba")
    with np.errstate(invalid="ignore"):
        b = segment_distance_reference(*P)
    assert np.isnan(b).sum() == 20
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    ok = ~np.isnan(b)
    np.testing.assert_array_equal(a[ok].view(np.int64), b[ok].view(np.int64))
    # broadcasting: one segment against many, shape kept
    c = segment_distance(np.zeros(3), np.array([0.0, 0.0, 1.0]), P[2][:7].reshape(7, 1, 3),
                         P[3][:7].reshape(7, 1, 3), backend="numba")
    assert c.shape == (7, 1)
    np.testing.assert_array_equal(c, segment_distance_reference(
        np.zeros(3), np.array([0.0, 0.0, 1.0]), P[2][:7].reshape(7, 1, 3),
        P[3][:7].reshape(7, 1, 3)))


def test_segment_distance_against_dense_sampling():
    """Dense parametric sampling (1001 x 1001 points) bounds the true distance from above, and
    exceeds it by at most half the sampling step times |d1| + |d2| (triangle inequality)."""
    rng = np.random.default_rng(12)
    P = _segments(rng, 24)
    s = np.linspace(0, 1, 1001)
    for p1, q1, p2, q2 in P:
        a = p1 + s[:, None] * (q1 - p1)
        b = p2 + s[:, None] * (q2 - p2)
        dense = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)).min()
        d = float(segment_distance(p1, q1, p2, q2))
        slack = 0.5 * 1e-3 * (np.linalg.norm(q1 - p1) + np.linalg.norm(q2 - p2))
        assert d <= dense + 1e-12
        assert dense - d <= slack + 1e-12


def test_segment_distance_against_scipy_qp():
    """A bounded quasi-Newton minimisation of the squared distance (scipy L-BFGS-B, gradient
    tolerance 1e-12) as a third route."""
    from scipy.optimize import minimize
    rng = np.random.default_rng(13)
    for p1, q1, p2, q2 in rng.normal(size=(20, 4, 3)):
        d1, d2 = q1 - p1, q2 - p2

        def f(x):
            r = p1 + x[0] * d1 - p2 - x[1] * d2
            return r @ r, np.array([2 * r @ d1, -2 * r @ d2])
        best = min((minimize(f, x0, jac=True, bounds=[(0, 1), (0, 1)], method="L-BFGS-B",
                             options={"gtol": 1e-12, "ftol": 1e-15}) for x0 in
                    ([0.5, 0.5], [0, 0], [1, 1])), key=lambda r: r.fun)
        assert float(segment_distance(p1, q1, p2, q2)) == pytest.approx(
            math.sqrt(max(best.fun, 0.0)), abs=1e-7)


def _near_home(p, rng, n, spread=(0.02, 0.02, 0.03, 0.15, 0.15, 1.0)):
    pose = p.home + rng.uniform(-1, 1, (n, 6)) * np.array(spread)
    m = kinematics.reach_margin(p, pose).min(axis=-1)
    return pose[m > 1e-3]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_margins_against_explicit_geometry(seed):
    """Cones, tilt and clearances against points built one by one; singularity measures and
    reach against pp3rss.kinematics; margins = limit - value (cones) or value - limit."""
    p = random_limits(random_params(seed), seed)
    rng = np.random.default_rng(seed)
    pose = _near_home(p, rng, 60)
    ev = evaluate(p, pose)
    q = kinematics.inverse_kinematics(p, pose)
    m = kinematics.singularity_measures(p, pose, q)
    np.testing.assert_allclose(ev.measures["type1"], m["type1"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ev.measures["type2"], m["type2"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ev.q[:, 3:], kinematics.wrap_near(q[:, 3:], ev.q[:, 3:]),
                               atol=1e-12)
    reach = kinematics.reach_margin(p, pose)
    for i in range(3):
        np.testing.assert_array_equal(ev.margin[:, ev.column("reach", f"leg {i + 1}")],
                                      reach[:, i])
    for k in range(len(pose)):
        geo = explicit_geometry(p, pose[k], q[k, 3:])
        for key_, v in geo.items():
            if key_ not in ev.names:
                continue
            c = ev.column(*key_)
            # arccos loses accuracy near 0 (error ~ eps / sin angle): 1e-7 rad covers it
            assert ev.value[k, c] == pytest.approx(v, abs=1e-7), key_
            sign = -1.0 if key_[0].startswith("cone") else 1.0
            assert ev.margin[k, c] == pytest.approx(sign * (v - ev.limit[k, c]), abs=1e-7)
    assert np.array_equal(ev.admissible, np.all(ev.margin >= 0, axis=-1))
    assert ev.names == constraint_names(p)


def test_binding_is_the_smallest_normalised_margin_and_batch_equals_single():
    p = random_limits(random_params(4), 4)
    pose = _near_home(p, np.random.default_rng(4), 30, spread=(0.3, 0.3, 0.2, 0.6, 0.6, 3))
    ev = evaluate(p, pose)
    for k in range(len(pose)):
        one = evaluate(p, pose[k])
        np.testing.assert_array_equal(one.margin, ev.margin[k])
        nm = one.margin / one.scale
        assert one.binding_name() == one.names[int(np.argmin(nm))] == ev.binding_name(k)
        assert nm.min() == pytest.approx(ev.worst[k], abs=0)
    n = len(pose) // 2 * 2
    grid = evaluate(p, pose[:n].reshape(2, n // 2, 6))
    np.testing.assert_array_equal(grid.margin.reshape(n, -1), ev.margin[:n])


def test_yaw_is_a_symmetry_and_xy_only_move_the_strokes():
    """The claims behind the workspace (yaw = 0) and the envelope (x, y: stroke only)."""
    p = random_limits(random_params(5), 5)
    pose = _near_home(p, np.random.default_rng(5), 40, spread=(0, 0, 0.05, 0.3, 0.3, 0))
    ev = evaluate(p, pose)
    moved = pose.copy()
    moved[:, 5] += np.random.default_rng(1).uniform(-4, 4, len(pose))
    moved[:, 0:2] += 0.37
    em = evaluate(p, moved)
    keep = [k for k, (lim, it) in enumerate(ev.names) if not (lim == "stroke" and
                                                               it in ("q_x", "q_y"))]
    np.testing.assert_allclose(em.margin[:, keep], ev.margin[:, keep], rtol=0, atol=1e-11)


def test_unreachable_poses_have_finite_margins_and_are_flagged():
    p = random_limits(random_params(6), 6)
    pose = np.tile(p.home, (5, 1))
    pose[:, 2] = [p.home[2], 2.5 * p.l, -0.01, 0.0, p.home[2]]
    pose[4, 3] = 1.2
    ev = evaluate(p, pose)
    assert np.all(np.isfinite(ev.margin)) and np.all(np.isfinite(ev.value))
    assert ev.admissible[0] and not ev.admissible[1]
    assert not ev.reachable[1].any()
    assert ("reach", "leg 1") in ev.violated(1)
    with pytest.raises(Exception, match="pose is not finite"):
        evaluate(p, np.full(6, np.nan))


# --- the robot file's home pose ------------------------------------------------------------------

def _with_limits(p, **tables):
    d = p.to_mapping()
    d["limits"] = tables
    return d


def test_home_outside_its_cones_and_clearances_names_the_key():
    p = paper_params()
    home_angle = float(evaluate(from_mapping(_with_limits(p, joints={"cone_A": 3.0}), "r"),
                                p.home).value[-1])
    bad = [({"joints": {"cone_A": 0.9 * home_angle}},
            r"^r.toml: key 'limits.joints.cone_A': home pose has leg 1 at [0-9.]+ rad > "
            r"[0-9.]+ rad \(the socket axis limits.joints.socket_axis_A does not suit this "
            r"geometry: `pp3rss sockets --robot r.toml` prints the socket axes that centre the "
            r"cones at home\)$"),
           ({"joints": {"cone_B": 0.1}}, r"key 'limits.joints.cone_B': home pose has leg 1"),
           ({"clearance": {"middle_link_radius": 0.2}},
            r"key 'limits.clearance.middle_link_radius': home pose has legs 1-2 [0-9.]+ m "
            r"apart < 2 r = 0.4 m"),
           ({"clearance": {"piston_radius": 0.3}},
            r"key 'limits.clearance.piston_radius': home pose has leg 1 [0-9.]+ m from the "
            r"piston < r \+ r_p = 0.3 m")]
    for tables, match in bad:
        with pytest.raises(RobotFileError, match=match):
            from_mapping(_with_limits(p, **tables), "r.toml")
    tilted = dataclasses.replace(p, home=np.array([0, 0, 0.5, 0.2, 0.0, 0.0]))
    with pytest.raises(RobotFileError, match=r"cone_M': home pose has platform tilt 0.2 rad > "
                                             r"0.1 rad"):
        from_mapping(_with_limits(tilted, joints={"cone_M": 0.1}), "r.toml")
    # the same limits with room for the home pose load
    from_mapping(_with_limits(p, joints={"cone_A": 1.1 * home_angle, "cone_M": 0.1},
                              clearance={"middle_link_radius": 0.05}), "r.toml")


# --- fuzzing the limit tables --------------------------------------------------------------------

_LIMIT_KEYS = {}
for _k in SCHEMA:
    if _k.table.startswith("limits."):
        _LIMIT_KEYS.setdefault(_k.table.split(".", 1)[1], []).append(_k.name)

_numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                     st.integers(-10 ** 20, 10 ** 20), st.floats(-2.0, 4.0))
_values = st.one_of(_numbers, st.booleans(), st.text(max_size=4),
                    st.lists(_numbers, max_size=4),
                    st.lists(st.lists(_numbers, max_size=3), max_size=3),
                    st.dictionaries(st.text(max_size=3), _numbers, max_size=2))
_tables = st.dictionaries(
    st.sampled_from(sorted(_LIMIT_KEYS) + ["q_w", "theta1"]),
    st.one_of(st.dictionaries(st.sampled_from(sorted({n for v in _LIMIT_KEYS.values()
                                                      for n in v}) + ["colour"]),
                              _values, max_size=4), _numbers),
    max_size=4)

_KIND = {(k.table.split(".", 1)[1], k.name): k.kind for k in SCHEMA
         if k.table.startswith("limits.")}
_small = st.floats(-0.2, 3.5)


@st.composite
def _typed_tables(draw):
    """Tables of the right shape with values around the valid ranges: these reach the value
    checks and the home-pose checks (cones and clearances around the home values)."""
    out = {}
    for table in draw(st.lists(st.sampled_from(sorted(_LIMIT_KEYS)), max_size=4, unique=True)):
        names = draw(st.lists(st.sampled_from(_LIMIT_KEYS[table]), max_size=4, unique=True))
        t = {}
        for n in names:
            kind = _KIND[(table, n)]
            if kind == "range2":
                t[n] = draw(st.lists(st.floats(-1.0, 1.5), min_size=2, max_size=2))
            elif kind == "unit3":
                t[n] = draw(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3))
            elif n.endswith("radius"):
                t[n] = draw(st.floats(-0.01, 0.4))
            else:
                t[n] = draw(_small)
        out[table] = t
    return out


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(_tables, _typed_tables()))
def test_fuzzed_limit_tables_give_only_robot_file_errors(tables):
    d = paper_params().to_mapping()
    d["limits"] = tables
    try:
        p = from_mapping(d, "fuzz.toml")
    except RobotFileError as exc:
        assert str(exc).startswith("fuzz.toml: ") and "\n" not in str(exc)
        return
    ev = evaluate(p, p.home)                 # what loads is usable and its home admissible
    assert ev.admissible
