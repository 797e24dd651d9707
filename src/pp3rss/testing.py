"""Random seeded robots and motions for tests, validation and benchmarks.

``random_params(seed)`` gives a robot with random geometry and working mode, anisotropic platform
inertia with random principal axes, a platform centre of mass away from M, middle links with
different transverse and axial inertia, and gravity on; its home pose is reachable and at least
``margin`` away from the singularities.  ``smooth_motion`` gives a smooth 6-DOF motion about home
with exact rates.
"""
import numpy as np

from .kinematics import singularity_measures
from .params import RobotParams, verify
from .rotation import rotation_matrix


def random_inertia(rng, low=0.05, high=2.0):
    """Symmetric positive-definite inertia (3, 3) with random principal axes and moments that
    satisfy the triangle inequality strictly."""
    while True:
        lam = rng.uniform(low, high, 3)
        lam.sort()
        if lam[2] < 0.95 * (lam[0] + lam[1]):
            break
    Rm = rotation_matrix(rng.uniform(-np.pi, np.pi, 3))
    return Rm @ np.diag(lam) @ Rm.T


def random_params(seed, margin=0.1, gravity=True, isotropic=False) -> RobotParams:
    """A random valid robot (see module doc); ``seed`` int or numpy Generator.

    gravity : True (g = [0, 0, -9.81]), False (none) or a vector (3,) [m/s^2] (e.g. tilted
    gravity, as on a robot mounted on a slope); the other parameters do not depend on it.
    """
    rng = np.random.default_rng(seed)
    for _ in range(1000):
        a = rng.uniform(0.25, 0.5)
        b = rng.uniform(0.18, 0.35)
        l = rng.uniform(0.55, 0.9)
        beta = np.radians(np.array([0.0, 120.0, 240.0]) + rng.uniform(-15, 15, 3))
        zmin = np.sqrt(max(0.0, l ** 2 - (a + b) ** 2))
        zmax = np.sqrt(max(0.0, l ** 2 - (a - b) ** 2))
        if zmax - zmin < 0.05:
            continue
        z = rng.uniform(zmin + 0.3 * (zmax - zmin), zmin + 0.7 * (zmax - zmin))
        home = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), z,
                         *rng.uniform(-0.05, 0.05, 2), rng.uniform(-np.pi, np.pi)])
        branches = rng.choice([-1.0, 1.0], 3)
        m_a = rng.uniform(0.5, 3.0)
        c_a = rng.uniform(0.2, 0.8) * a
        I_lt = rng.uniform(0.01, 1.0)
        I_p = np.diag([1.0, 1.0, 1.0]) * rng.uniform(0.2, 3) if isotropic else random_inertia(
            rng, 0.05, 3.0)
        params = RobotParams(
            a=a, l=l, b=b, beta=beta,
            m_x=rng.uniform(0.5, 5), m_y=rng.uniform(0.5, 5), m_z=rng.uniform(0.2, 2),
            m_a=m_a, c_a=c_a, I_a=m_a * c_a ** 2 + rng.uniform(0.005, 0.3),
            m_l=rng.uniform(0.3, 3), c_l=rng.uniform(0.2, 0.8) * l,
            I_lt=I_lt, I_la=rng.uniform(0.05, 1.9) * I_lt,
            m_p=rng.uniform(2, 15),
            c_p=np.zeros(3) if isotropic else rng.uniform(-0.08, 0.08, 3),
            I_p=I_p,
            gravity=_gravity(gravity),
            branches=branches, home=home, source=f"random robot (seed {seed})")
        try:
            verify(params)
        except Exception:
            continue
        m = singularity_measures(params, home)
        if np.all(np.abs(m["type1"]) > margin) and abs(m["type2"]) > margin:
            return params
    raise RuntimeError("no valid random robot found")  # pragma: no cover


def _gravity(gravity):
    if gravity is True:
        return np.array([0.0, 0.0, -9.81])
    if gravity is False:
        return np.zeros(3)
    return np.asarray(gravity, dtype=float)


def random_states(params, n, seed, tilt=0.3, rate=3.0, margin=0.05):
    """n random reachable states about home, at least ``margin`` away from the type I and II
    singularities: pose, pose_dot, pose_ddot (n, 6) [m, rad; m/s, rad/s; m/s^2, rad/s^2].

    Poses: home + uniform in +-[0.1 m, 0.1 m, 0.05 m, tilt, tilt, pi] (roll, pitch up to
    ``tilt`` rad from home, any yaw); Euler-angle rates normal with standard deviations
    [0.3, 0.3, 0.2 m/s, rate, rate, rate rad/s]; accelerations [2, 2, 2 m/s^2, 10, 10, 10
    rad/s^2].
    """
    rng = np.random.default_rng(seed)
    pose = params.home + rng.uniform(-1, 1, (6 * n, 6)) * np.array([0.1, 0.1, 0.05, tilt, tilt,
                                                                     np.pi])
    from .kinematics import reach_margin
    pose = pose[np.all(reach_margin(params, pose) > 0.01, axis=-1)]
    m = singularity_measures(params, pose)
    ok = np.all(np.abs(m["type1"]) > margin, axis=-1) & (np.abs(m["type2"]) > margin)
    pose = pose[ok][:n]
    if len(pose) < n:
        raise RuntimeError(f"only {len(pose)} of {n} states found")  # pragma: no cover
    pd = rng.normal(size=pose.shape) * np.array([0.3, 0.3, 0.2, rate, rate, rate])
    pdd = rng.normal(size=pose.shape) * np.array([2.0, 2.0, 2.0, 10.0, 10.0, 10.0])
    return pose, pd, pdd


def smooth_motion(params, t, amplitude=(0.03, 0.03, 0.02, 0.05, 0.05, 0.3), seed=0):
    """A smooth 6-DOF motion about home: sums of sines with random phases and frequencies.

    t : (N,) [s]  ->  pose, pose_dot, pose_ddot : (N, 6), exact derivatives.
    """
    rng = np.random.default_rng(seed)
    t = np.asarray(t, dtype=float)[:, None]
    amp = np.asarray(amplitude, dtype=float)
    pose = np.broadcast_to(params.home, (t.shape[0], 6)).copy()
    pd = np.zeros_like(pose)
    pdd = np.zeros_like(pose)
    for _ in range(2):
        w = rng.uniform(1.0, 4.0, 6)
        ph = rng.uniform(0, 2 * np.pi, 6)
        pose += 0.5 * amp * np.sin(w * t + ph)
        pd += 0.5 * amp * w * np.cos(w * t + ph)
        pdd -= 0.5 * amp * w ** 2 * np.sin(w * t + ph)
    return pose, pd, pdd


def random_limits(params, seed, given=1.0) -> RobotParams:
    """``params`` with random ``[limits.*]`` tables (robot-model.md, "Limits") that keep its
    home pose admissible: strokes about home, random socket axes near the home links with cones
    0.1 to 0.6 rad wider than the home angle, cone_M above the home tilt, capsule radii below the
    home clearances, and rate / acceleration / force / torque / RMS / power limits of a small rig
    (force and torque limits above the gravity load at home).  Each key is given with
    probability ``given``; ``seed`` int or numpy Generator.
    """
    import dataclasses

    from .admissibility import angle_between, evaluate, segment_distance
    from .kinematics import leg_frames
    from .params import Record, default_value, freeze_value, keys_of
    rng = np.random.default_rng(seed)
    p = params
    home = p.home
    ev = evaluate(p, home)
    _, _, u, t, n = leg_frames(p, home, ev.q[3:6])
    R = rotation_matrix(home[3:6])
    e3 = np.array([0.0, 0.0, 1.0])
    nA = np.stack([[n[i] @ u[i], n[i] @ t[i], n[i, 2]] for i in range(3)])      # in (u, t, e3)
    vp = p.v_prime
    wp = np.cross(e3, vp)
    nl = -n @ R                                                                # -n_i in {M}
    nB = np.stack([[nl[i] @ vp[i], nl[i] @ wp[i], nl[i, 2]] for i in range(3)])
    from .dynamics import gravity_forces
    G = np.abs(gravity_forces(p, home, q=ev.q))
    A = p.a * u
    Bi = (R @ (p.b * vp).T).T + home[2] * e3                   # B_i - B, one row per leg
    pair_min = min(float(segment_distance(A[i], Bi[i], A[j], Bi[j]))
                   for i, j in ((0, 1), (0, 2), (1, 2)))
    piston_min = min(float(segment_distance(A[i], Bi[i], np.zeros(3), home[2] * e3))
                     for i in range(3))
    for _ in range(100):
        tables = {}

        def pick(value):
            return value if rng.uniform() < given else None

        for j, name in enumerate(("q_x", "q_y", "q_z")):
            half = (0.1, 0.5) if j < 2 else (0.03, 0.2)
            tables[name] = {
                "stroke": pick([float(home[j] - rng.uniform(*half)),
                                float(home[j] + rng.uniform(*half))]),
                "speed": pick(rng.uniform(0.2, 1.5)), "accel": pick(rng.uniform(1.0, 10.0)),
                "force": pick(G[j] + rng.uniform(20.0, 400.0)),
                "force_rms": pick(G[j] + rng.uniform(10.0, 200.0)),
                "power": pick(rng.uniform(20.0, 800.0))}
        tables["theta"] = {"speed": pick(rng.uniform(1.0, 8.0)),
                           "accel": pick(rng.uniform(5.0, 80.0)),
                           "torque": pick(G[3:].max() + rng.uniform(5.0, 100.0)),
                           "torque_rms": pick(G[3:].max() + rng.uniform(2.0, 50.0)),
                           "power": pick(rng.uniform(20.0, 500.0))}
        sA = nA.mean(axis=0) + rng.normal(0.0, 0.15, 3)
        sB = nB.mean(axis=0) + rng.normal(0.0, 0.15, 3)
        angA = max(float(angle_between(nA[i], sA)) for i in range(3))
        angB = max(float(angle_between(nB[i], sB)) for i in range(3))
        tilt = float(angle_between(R[:, 2], e3))
        tables["joints"] = {
            "cone_A": pick(min(angA + rng.uniform(0.1, 0.6), np.pi)), "socket_axis_A": list(sA),
            "cone_B": pick(min(angB + rng.uniform(0.1, 0.6), np.pi)), "socket_axis_B": list(sB),
            "cone_M": pick(min(tilt + rng.uniform(0.1, 0.6), np.pi))}
        r = pick(rng.uniform(0.1, 0.45) * pair_min / 2)
        rp = pick(rng.uniform(0.1, 0.6) * (piston_min - (r or 0.0)))
        tables["clearance"] = {"middle_link_radius": r, "piston_radius": rp}
        limits = {}
        for name, values in tables.items():
            table = f"limits.{name}"
            vals = {k.name: default_value(k) for k in keys_of(table)}
            vals.update({k: freeze_value(v) for k, v in values.items() if v is not None})
            limits[name] = Record(table, vals)
        q = dataclasses.replace(p, limits=limits, source=f"{p.source} + random limits ({seed})")
        try:
            verify(q)
        except Exception:
            continue
        if evaluate(q, home).admissible:
            return q
    raise RuntimeError("no random limits found that keep home admissible")  # pragma: no cover
