"""Shared pieces of the independent test-side formulations."""
import dataclasses

import numpy as np

from pp3rss.params import Record, verify
from pp3rss.testing import random_inertia, random_params


def explicit_R(eta):
    """Rz(yaw) Ry(pitch) Rx(roll) as a product of the three elementary rotations."""
    r, p, y = eta
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def search_segment_distance(p1, q1, p2, q2):
    """Distance between segments by a 1-D convex search: phi(s) = distance from p1 + s d1 to
    the segment [p2, q2] (a point-to-segment projection) is convex in s, minimised over [0, 1]
    by Brent's bounded method to xatol 1e-12 (distance error <= |d1| 1e-12 and round-off);
    independent of the library's candidate enumeration."""
    from scipy.optimize import minimize_scalar
    p1, q1, p2, q2 = (np.asarray(x, dtype=float) for x in (p1, q1, p2, q2))
    d1, d2 = q1 - p1, q2 - p2
    e = d2 @ d2

    def phi(s):
        x = p1 + s * d1
        t = 0.0 if e == 0 else min(max((x - p2) @ d2 / e, 0.0), 1.0)
        return float(np.linalg.norm(x - p2 - t * d2))
    res = minimize_scalar(phi, bounds=(0.0, 1.0), method="bounded",
                          options={"xatol": 1e-12, "maxiter": 500})
    return min(res.fun, phi(0.0), phi(1.0))


def explicit_geometry(p, pose, theta):
    """Cone angles, tilt and clearance distances of one pose, from the points A_i, B_i built
    one by one (arccos of normalised dot products; KKT segment distances): an independent route
    for pp3rss.admissibility.  Returns a dict keyed by (limit, item) of the measured values."""
    x, y, z = pose[0:3]
    R = explicit_R(pose[3:6])
    B = np.array([x, y, 0.0])
    M = np.array([x, y, z])
    e3 = np.array([0.0, 0.0, 1.0])
    out = {}
    A, Bp, n = [], [], []
    for i in range(3):
        u = np.array([np.cos(theta[i]), np.sin(theta[i]), 0.0])
        t = np.array([-np.sin(theta[i]), np.cos(theta[i]), 0.0])
        v = np.array([np.cos(p.beta[i]), np.sin(p.beta[i]), 0.0])
        w = np.array([-np.sin(p.beta[i]), np.cos(p.beta[i]), 0.0])
        Ai = B + p.a * u
        Bi = M + R @ (p.b * v)
        ni = (Bi - Ai) / np.linalg.norm(Bi - Ai)
        A.append(Ai), Bp.append(Bi), n.append(ni)
        lj = p.limits.joints
        sA = np.column_stack([u, t, e3]) @ lj.socket_axis_A
        sB = R @ np.column_stack([v, w, e3]) @ lj.socket_axis_B
        out[("cone_A", f"leg {i + 1}")] = np.arccos(np.clip(ni @ sA / np.linalg.norm(sA), -1, 1))
        out[("cone_B", f"leg {i + 1}")] = np.arccos(np.clip(-ni @ sB / np.linalg.norm(sB), -1, 1))
        out[("clearance", f"leg {i + 1}-piston")] = search_segment_distance(Ai, Bi, B, M)
    out[("cone_M", "platform")] = np.arccos(np.clip(R[2, 2], -1, 1))
    for i, j in ((0, 1), (0, 2), (1, 2)):
        out[("clearance", f"legs {i + 1}-{j + 1}")] = search_segment_distance(A[i], Bp[i], A[j],
                                                                           Bp[j])
    return out


def rig_with(**tables):
    """The example rig with some [limits.*] keys replaced: rig_with(q_z={"force_rms": 160})."""
    import tomllib
    from importlib import resources

    from pp3rss import Robot
    from pp3rss.params import from_mapping
    data = tomllib.loads(resources.files("pp3rss").joinpath("data/example_rig.toml")
                        .read_text())
    for table, keys in tables.items():
        data["limits"][table].update(keys)
    return Robot(from_mapping(data, source="example rig, modified"))


def with_payload(seed, offset=100):
    """Random robot ``seed`` of :func:`pp3rss.testing.random_params` carrying a seat-like
    payload of 20-80 kg (anisotropic inertia, centre of mass off the axis), drawn from the
    generator seeded ``offset + seed``: the robots the joint-load and MuJoCo tests share."""
    rng = np.random.default_rng(offset + seed)
    p = random_params(seed)
    com = np.array([*rng.uniform(-0.1, 0.1, 2), rng.uniform(0.2, 0.5)])
    pay = Record("payload", {"mass": float(rng.uniform(20, 80)), "com": com,
                             "inertia": random_inertia(rng, 1.0, 8.0)})
    p = verify(dataclasses.replace(p, payload=pay))
    assert np.linalg.norm(p.c_p) > 0 and abs(p.I_p[0, 1]) > 0
    return p
