"""Kinematics of the PP-(3RSS-PS) robot (eqs. 2-14).

Notation (the paper's): for leg i = 1..3 (array axis -2 in every (..., 3, 3) array),

    u_i  = [cos theta_i, sin theta_i, 0]         rotary link direction (B -> A_i)
    t_i  = e3 x u_i                               direction of A_i's velocity for theta_i-dot > 0
    p_i  = R b v'_i                               M -> B_i in {F}
    n_i  = (z e3 + p_i - a u_i) / l               middle link direction (A_i -> B_i)
    k_i  = a n_i . t_i                            type I (serial) singularity where 0
    w_i  = p_i x n_i                              rows of the 3x3 matrix W, type II where singular

The loop closure |B_i - A_i| = l does not involve x, y: the XY table carries the parallel robot
rigidly, so only z, R and theta_i enter the parallel part.  Velocity closure (eqs. 9-11):

    k_i theta_i-dot = n_iz z-dot + w_i . Omega        (one row of J1 qdot = J2 Xdot)

All functions take the robot parameters first and broadcast over leading batch dimensions.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ConvergenceError, SingularityError, UnreachableError, describe_samples
from .rotation import (euler_rate_matrix, euler_rates_from_omega, omega_from_euler_rates,
                       rotation_matrix, wrap_near)

E3 = np.array([0.0, 0.0, 1.0])

#: Default closeness to a singularity below which dynamics refuses a state (dimensionless).
SINGULARITY_TOL = 1e-3


# --- small vectorised linear algebra ------------------------------------------------------------

def dot(a, b):
    """a . b over the last axis (..., n)."""
    return np.einsum("...i,...i->...", a, b)


def det3(A):
    """det A (...) of 3 x 3 matrices A (..., 3, 3), by the rule of Sarrus."""
    return (A[..., 0, 0] * (A[..., 1, 1] * A[..., 2, 2] - A[..., 1, 2] * A[..., 2, 1])
            - A[..., 0, 1] * (A[..., 1, 0] * A[..., 2, 2] - A[..., 1, 2] * A[..., 2, 0])
            + A[..., 0, 2] * (A[..., 1, 0] * A[..., 2, 1] - A[..., 1, 1] * A[..., 2, 0]))


def _solve3(A, b):
    """x with A x = b, A (..., 3, 3), b (..., 3), by the adjugate (A is checked non-singular)."""
    r0, r1, r2 = A[..., 0, :], A[..., 1, :], A[..., 2, :]
    c12, c20, c01 = np.cross(r1, r2), np.cross(r2, r0), np.cross(r0, r1)
    det = dot(r0, c12)
    # A^-1 has columns c12, c20, c01 divided by det
    x = (c12 * b[..., 0, None] + c20 * b[..., 1, None] + c01 * b[..., 2, None]) / det[..., None]
    return x


def solve3_transposed(A, b):
    """x with A^T x = b."""
    return _solve3(np.swapaxes(A, -1, -2), b)


# --- position level (eqs. 2-8) ------------------------------------------------------------------

def platform_vectors(p, pose):
    """R (..., 3, 3) and p_i = R b v'_i (..., 3, 3) [m] for poses (..., 6)."""
    pose = np.asarray(pose, dtype=float)
    R = rotation_matrix(pose[..., 3:6])
    P = np.einsum("...ij,kj->...ki", R, p.b * p.v_prime)
    return R, P


def ik_coefficients(p, pose):
    """E1, E2, E3 of eqs. 5-7 for each leg: E1 sin(theta_i) + E2 cos(theta_i) = E3.

    pose : (..., 6)  ->  E1, E2, E3 : (..., 3) [m^2]
    """
    pose = np.asarray(pose, dtype=float)
    _, P = platform_vectors(p, pose)
    return ik_coefficients_from(p, P, pose[..., 2])


def ik_coefficients_from(p, P, z):
    """E1, E2, E3 (..., 3) [m^2] of eqs. 5-7 from the platform vectors p_i = R b v'_i
    (..., 3, 3) [m] (:func:`platform_vectors`) and the height z (...) [m]."""
    E1 = 2.0 * p.a * P[..., 1]
    E2 = 2.0 * p.a * P[..., 0]
    E3 = (P[..., 0] ** 2 + P[..., 1] ** 2 + (P[..., 2] + z[..., None]) ** 2
          + p.a ** 2 - p.l ** 2)
    return E1, E2, E3


def reach_margin(p, pose):
    """sqrt(E1^2 + E2^2) - |E3| per leg [m^2]: > 0 reachable, < 0 the leg cannot close (eq. 8).

    pose : (..., 6)  ->  (..., 3)
    """
    E1, E2, E3 = ik_coefficients(p, pose)
    return np.hypot(E1, E2) - np.abs(E3)


def leg_reach(p, pose):
    """How far each middle link is from closing, in metres (eq. 3).

    With B_i at height h_i = z + p_iz above the base plane and at horizontal distance r_i from
    the rotary axis, |B_i - A_i| ranges over sqrt((r_i - a)^2 + h_i^2) .. sqrt((r_i + a)^2 +
    h_i^2) as theta_i turns; the leg closes iff l lies in that range (the same condition as
    |E3| <= sqrt(E1^2 + E2^2), eq. 8).

    pose : (..., 6)  ->  dict of (..., 3) arrays [m]: d_min, d_max (that range), h (h_i), r
    (r_i) and margin = min(l - d_min, d_max - l), > 0 reachable, < 0 by how much it misses.
    """
    pose = np.asarray(pose, dtype=float)
    _, P = platform_vectors(p, pose)
    h = P[..., 2] + pose[..., 2, None]
    r = np.hypot(P[..., 0], P[..., 1])
    dmin = np.hypot(r - p.a, h)
    dmax = np.hypot(r + p.a, h)
    return {"d_min": dmin, "d_max": dmax, "h": h, "r": r,
            "margin": np.minimum(p.l - dmin, dmax - p.l)}


def describe_miss(p, pose, leg):
    """One phrase saying in which direction and by how much leg ``leg`` (1-based) misses at
    the pose (6,): too high / too low [m of z], or too far out / in [m]."""
    g = {k: float(v[leg - 1]) for k, v in leg_reach(p, pose).items()}
    h, r, l, a = g["h"], g["r"], p.l, p.a
    if l < g["d_min"]:            # the link is too short: B_i too far from A_i's circle
        if abs(r - a) <= l and h > 0:
            return (f"leg {leg}: the pose is {h - np.sqrt(l * l - (r - a) ** 2):.4g} m too high "
                    f"(|B_{leg} - A_{leg}| >= {g['d_min']:.4g} m > l = {l:g} m)")
        return (f"leg {leg}: B_{leg} is {g['d_min'] - l:.4g} m out of reach of the middle link "
                f"(|B_{leg} - A_{leg}| >= {g['d_min']:.4g} m > l = {l:g} m)")
    # the link is too long: B_i too close to the base for the link to fit
    if abs(h) < l and r + a < l:
        return (f"leg {leg}: the pose is {np.sqrt(l * l - (r + a) ** 2) - abs(h):.4g} m too "
                f"{'low' if h >= 0 else 'high'} (|B_{leg} - A_{leg}| <= {g['d_max']:.4g} m < "
                f"l = {l:g} m)")
    return (f"leg {leg}: misses by {l - g['d_max']:.4g} m (|B_{leg} - A_{leg}| <= "
            f"{g['d_max']:.4g} m < l = {l:g} m)")


def _raise_unreachable(bad_leg, time=None, what="pose", p=None, pose=None):
    bad = bad_leg.any(axis=-1)
    idx = np.argwhere(bad) if bad.ndim else np.zeros((1, 0), dtype=int)
    legs = [list(np.flatnonzero(bad_leg[tuple(i)]) + 1) for i in idx]
    if bad.ndim == 0:
        where = "the " + what
    else:
        where = describe_samples(idx, time)
    leg_text = "leg " + ", ".join(str(i) for i in legs[0])
    miss = ""
    if p is not None and pose is not None:
        first = np.asarray(pose, dtype=float)[tuple(idx[0])]
        if np.all(np.isfinite(first)):
            miss = ("; " if bad.ndim == 0 else "; at the first: ") + "; ".join(
                describe_miss(p, first, leg) for leg in legs[0])
    raise UnreachableError(
        f"unreachable {what}: {where} ({leg_text}"
        f"{' at the first' if len(idx) > 1 else ''}): the middle link cannot close "
        f"(|E3| > sqrt(E1^2 + E2^2), eq. 8){miss}", samples=idx, legs=legs)


def _checked_pose(pose, time=None, name="pose", finite=True):
    """``pose`` as a float array of shape (..., 6) (with finite values if ``finite``), else
    InputError naming the argument, its shape, the sample and the component."""
    from .errors import InputError
    try:
        pose = np.asarray(pose, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be an array of shape (..., 6) of numbers") from None
    if pose.ndim == 0 or pose.shape[-1] != 6:
        raise InputError(f"{name} must have shape (..., 6) (x, y, z, roll, pitch, yaw), got "
                         f"shape {pose.shape}")
    if finite and not np.all(np.isfinite(pose)):
        _raise_nonfinite(pose, tuple(np.argwhere(~np.isfinite(pose))[0][:-1]), time, name)
    return pose


def _raise_nonfinite(pose, sample, time=None, name="pose"):
    """InputError for the non-finite pose at batch index ``sample`` (a tuple, () unbatched)."""
    from .errors import raise_nonfinite
    raise_nonfinite(name, pose, sample, time)


def inverse_kinematics(p, pose, branches=None, theta_ref=None, continuous=False, time=None):
    """Joint coordinates q = [q_x, q_y, q_z, theta_1, theta_2, theta_3] of poses (eqs. 4-8).

    theta_i = atan2(E1, E2) + s_i acos(E3 / sqrt(E1^2 + E2^2)),  s_i = ``branches[i]``.

    Parameters
    ----------
    pose : (..., 6) x, y, z [m], roll, pitch, yaw [rad]
    branches : (3,) or (..., 3) of +-1, default the robot's working mode
    theta_ref : (..., 3) [rad], optional: each theta_i is the 2 pi-equivalent nearest to it
    continuous : if True, axis 0 is time and theta_i is unwrapped along it (no 2 pi jumps, so
        unlimited yaw gives steadily growing theta_i); ``theta_ref`` then sets the first sample.
    time : (N,) optional sample times, only used to name samples in errors

    Returns
    -------
    q : (..., 6)

    Raises
    ------
    UnreachableError
        naming the samples and legs.
    """
    pose = _checked_pose(pose, time, finite=False)
    s = p.branches if branches is None else np.asarray(branches, dtype=float)
    _, P = platform_vectors(p, pose)
    E1, E2, E3 = ik_coefficients_from(p, P, pose[..., 2])
    rho = np.hypot(E1, E2)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = E3 / rho
    bad = ~(np.abs(c) <= 1.0)          # also catches rho = 0 and NaN
    if np.any(bad):
        # the first bad sample names the problem: a non-finite pose is bad input
        first = tuple(np.argwhere(bad.any(axis=-1))[0]) if bad.ndim > 1 else ()
        if not np.all(np.isfinite(pose[first])):
            _raise_nonfinite(pose, first, time)
        _raise_unreachable(bad, time, p=p, pose=pose)
    theta = np.arctan2(E1, E2) + s * np.arccos(c)
    if continuous and theta.ndim >= 2:
        theta = continuous_angles(theta, theta_ref)
    elif theta_ref is not None:
        theta = wrap_near(theta, np.asarray(theta_ref, dtype=float))
    else:
        theta = wrap_near(theta, 0.0)
    return np.concatenate([pose[..., 0:3], theta], axis=-1)


def continuous_angles(theta, theta_ref=None):
    """Angles theta (N, ..., 3) [rad] along a motion (axis 0 is time) without 2 pi jumps
    (as ``np.unwrap``: where a sample differs from the previous one by more than pi, the whole
    turns of that step are removed; here as an integer count of turns, which is exact and
    cheaper), shifted by a whole number of turns so that the first sample is the
    2 pi-equivalent nearest to ``theta_ref`` (..., 3) (default 0): unlimited yaw gives steadily
    growing theta_i."""
    theta = np.asarray(theta, dtype=float)
    if theta.shape[0] > 1:
        d = np.diff(theta, axis=0)
        jump = np.abs(d) > np.pi
        if np.any(jump):
            # the nearest whole number of turns, a half turn rounded towards zero (as
            # np.unwrap does; np.round would round it to even)
            n = np.sign(d) * np.ceil(np.abs(d) / (2.0 * np.pi) - 0.5)
            turns = np.cumsum(np.where(jump, n, 0.0), axis=0)
            theta = np.concatenate([theta[:1], theta[1:] - (2.0 * np.pi) * turns])
    ref = 0.0 if theta_ref is None else np.asarray(theta_ref, dtype=float)
    return theta + (wrap_near(theta[:1], ref) - theta[:1])


def leg_frames(p, pose, theta):
    """u_i, t_i = e3 x u_i, n_i (each (..., 3, 3)) and p_i for poses (..., 6), angles (..., 3)."""
    pose = np.asarray(pose, dtype=float)
    R, P = platform_vectors(p, pose)
    ct, st = np.cos(theta), np.sin(theta)
    zero = np.zeros_like(ct)
    u = np.stack([ct, st, zero], axis=-1)
    t = np.stack([-st, ct, zero], axis=-1)
    d = P - p.a * u
    d[..., 2] += pose[..., 2, None]
    n = d / p.l
    return R, P, u, t, n


def check_home_pose(p):
    """Raise :class:`RobotFileError` if the home pose is unreachable or singular."""
    from .errors import RobotFileError
    try:
        q = inverse_kinematics(p, p.home)
        m = singularity_measures(p, p.home, q)
    except UnreachableError as exc:
        raise RobotFileError(f"{p.source}: key 'assembly.home': home pose {p.home.tolist()} is "
                             f"unreachable for leg {', '.join(map(str, exc.legs[0]))} with "
                             f"these link lengths") from None
    if np.any(np.abs(m["type1"]) < SINGULARITY_TOL) or abs(m["type2"]) < SINGULARITY_TOL:
        raise RobotFileError(f"{p.source}: key 'assembly.home': home pose is singular "
                             f"(type I {m['type1'].tolist()}, type II {float(m['type2']):.3g})")


# --- velocity level (eqs. 9-12) -----------------------------------------------------------------

def jacobian_terms(p, pose, q=None):
    """k_i = a n_i . t_i (..., 3) and W with rows w_i = p_i x n_i (..., 3, 3), plus frames."""
    if q is None:
        q = inverse_kinematics(p, pose)
    R, P, u, t, n = leg_frames(p, pose, q[..., 3:6])
    k = p.a * dot(n, t)
    W = np.cross(P, n)
    return k, W, (R, P, u, t, n)


def jacobian(p, pose, q=None):
    """J = J2^-1 J1 with [x-dot, y-dot, z-dot, Omega] = J q-dot (eqs. 9-11), Omega in {F}.

    J1 = [[I3, 0], [0 0 -n_iz | diag(k_i)]] (3 + 3 rows), J2 = [[I3, 0], [0 | W]].
    pose : (..., 6)  ->  J, J1, J2 : (..., 6, 6)  [J has units 1, 1/m and m/m]
    """
    J1, J2 = jacobian_matrices(p, pose, q)
    J = np.linalg.solve(J2, J1)
    return J, J1, J2


def jacobian_matrices(p, pose, q=None):
    """J1, J2 (..., 6, 6) of :func:`jacobian` (J1 qdot = J2 Xdot), without the solve."""
    pose = np.asarray(pose, dtype=float)
    k, W, (_, _, _, _, n) = jacobian_terms(p, pose, q)
    shape = k.shape[:-1]
    J1 = np.zeros(shape + (6, 6))
    J2 = np.zeros(shape + (6, 6))
    J1[..., :3, :3] = np.eye(3)
    J2[..., :3, :3] = np.eye(3)
    J1[..., 3:, 2] = -n[..., 2]
    J1[..., 3:, 3:] = k[..., :, None] * np.eye(3)
    J2[..., 3:, 3:] = W
    return J1, J2


def singularity_measures(p, pose, q=None):
    """Distances to the singularities, all dimensionless.

    Returns a dict with
      type1 : (..., 3) n_i . (e3 x u_i) (serial singularity of leg i where 0, eq. 10)
      type2 : (...)    det(W) / b^3 (parallel singularity where 0, eq. 11; |type2| <= 1)
      cond  : (...)    condition number of W^-1 diag(k_i), the orientation part of the
                       Jacobian (theta-dot -> Omega at fixed z), not of J itself; inf at
                       either singularity
      euler : (...)    cos(pitch): the Euler-rate map of eq. 2 is singular where 0
    """
    pose = np.asarray(pose, dtype=float)
    k, W, _ = jacobian_terms(p, pose, q)
    type1 = k / p.a
    type2 = det3(W) / p.b ** 3
    # cond(W^-1 K) = cond(K^-1 W): a matrix and its inverse share the condition number
    safe_k = np.where(k == 0, 1.0, k)
    sv = np.linalg.svd(W / safe_k[..., :, None], compute_uv=False)
    with np.errstate(divide="ignore"):
        cond = sv[..., 0] / sv[..., -1]
    cond = np.where(np.any(k == 0, axis=-1) | (sv[..., -1] == 0), np.inf, cond)
    return {"type1": type1, "type2": type2, "cond": cond, "euler": np.cos(pose[..., 4])}


def check_singularity(p, pose, q=None, tol=SINGULARITY_TOL, time=None):
    """Raise :class:`SingularityError` naming the first samples within ``tol`` of a singularity."""
    m = singularity_measures(p, pose, q)
    bad1 = np.abs(m["type1"]) < tol
    bad2 = np.abs(m["type2"]) < tol
    bade = np.abs(m["euler"]) < tol
    bad = bad1.any(axis=-1) | bad2 | bade
    if not np.any(bad):
        return m
    idx = np.argwhere(bad) if bad.ndim else np.zeros((1, 0), dtype=int)
    where = "the state" if bad.ndim == 0 else describe_samples(idx, time)
    raise SingularityError(f"too close to a singularity at {where}: "
                           f"{singularity_kinds(m, tol, tuple(idx[0]))} (tolerance {tol:g})",
                           samples=idx)


def singularity_kinds(m, tol, index=()):
    """Text naming every kind of singularity within ``tol`` in the measures ``m``
    (:func:`singularity_measures`) of the sample ``index`` (a batch index tuple)."""
    type1, type2, euler = m["type1"][index], m["type2"][index], m["euler"][index]
    kinds = []
    legs = np.flatnonzero(np.abs(type1) < tol) + 1
    if legs.size:
        kinds.append(f"type I (serial) singularity of leg {', '.join(map(str, legs))}: "
                     f"|n_i . (e3 x u_i)| = {np.abs(type1).min():.3g}")
    if abs(type2) < tol:
        kinds.append(f"type II (parallel) singularity: |det W| / b^3 = {abs(type2):.3g}")
    if abs(euler) < tol:
        kinds.append(f"Euler-angle singularity: cos(pitch) = {euler:.3g}")
    return "; ".join(kinds)


# --- full state of every body (eqs. 12-14) ------------------------------------------------------

@dataclass
class State:
    """Positions, velocities and accelerations of every body, from one of the constructors.

    Shapes: (...) batch; (..., 3) vectors; (..., 3, 3) one vector per leg (leg axis -2).
    """

    pose: np.ndarray        # (..., 6) x y z roll pitch yaw
    q: np.ndarray           # (..., 6) joint coordinates
    qd: np.ndarray          # (..., 6) joint rates
    qdd: np.ndarray         # (..., 6) joint accelerations
    R: np.ndarray           # (..., 3, 3) platform orientation
    P: np.ndarray           # (..., 3, 3) p_i = R b v'_i
    u: np.ndarray           # (..., 3, 3)
    t: np.ndarray           # (..., 3, 3) e3 x u_i
    n: np.ndarray           # (..., 3, 3)
    k: np.ndarray           # (..., 3) a n_i . t_i
    W: np.ndarray           # (..., 3, 3) rows p_i x n_i
    Omega: np.ndarray       # (..., 3) platform angular velocity in {F}
    Omega_dot: np.ndarray   # (..., 3) platform angular acceleration in {F}
    omega_l: np.ndarray     # (..., 3, 3) middle link angular velocities omega_i (eq. 12)
    alpha_l: np.ndarray     # (..., 3, 3) middle link angular accelerations alpha_i (eq. 14)
    a_A: np.ndarray         # (..., 3, 3) acceleration of A_i
    a_B: np.ndarray         # (..., 3, 3) acceleration of B_i

    @property
    def v_M(self):
        return self.qd[..., 0:3]

    @property
    def a_M(self):
        return self.qdd[..., 0:3]


def _relative_velocity(p, zd, Omega, P, t, thd):
    """B_i-dot - A_i-dot = z-dot e3 + Omega x p_i - a theta_i-dot t_i = l n_i-dot  (..., 3, 3)."""
    dv = np.cross(Omega[..., None, :], P) - p.a * thd[..., None] * t
    dv[..., 2] += zd[..., None]
    return dv


def _acceleration_bias(p, P, u, n, Omega, thd, dv):
    """Velocity-only part of l n_i . n_i-ddot closure (eq. 13), and of a_B - a_A  (..., 3, 3)."""
    OxP = np.cross(Omega[..., None, :], P)
    cen = np.cross(Omega[..., None, :], OxP) + p.a * (thd ** 2)[..., None] * u
    # n . (B_i-ddot - A_i-ddot) = -|n-dot|^2 l = -|dv|^2 / l   (second derivative of |d|^2 = l^2)
    c = dot(n, cen) + dot(dv, dv) / p.l
    return cen, c


def _finish_state(p, pose, q, qd, qdd, R, P, u, t, n, k, W, Omega, Omega_dot, dv, cen):
    thdd = qdd[..., 3:6]
    # B_i-ddot - A_i-ddot = z-ddot e3 + Omega-dot x p_i + Omega x (Omega x p_i)
    #                       - a theta-ddot t_i + a theta-dot^2 u_i                 (eq. 13/14)
    a_B = np.cross(Omega_dot[..., None, :], P) + (cen - p.a * (qd[..., 3:6] ** 2)[..., None] * u)
    a_B = a_B + qdd[..., None, 0:3]
    a_base = qdd[..., 0:3].copy()
    a_base[..., 2] = 0.0
    a_A = (a_base[..., None, :] + p.a * thdd[..., None] * t
           - p.a * (qd[..., 3:6] ** 2)[..., None] * u)
    omega_l = np.cross(n, dv) / p.l
    alpha_l = np.cross(n, a_B - a_A) / p.l
    return State(pose=pose, q=q, qd=qd, qdd=qdd, R=R, P=P, u=u, t=t, n=n, k=k, W=W,
                 Omega=Omega, Omega_dot=Omega_dot, omega_l=omega_l, alpha_l=alpha_l,
                 a_A=a_A, a_B=a_B)


def state_from_task(p, pose, pose_dot, pose_ddot, q=None):
    """Every body's motion from the platform's pose and its Euler-angle rates (eqs. 12-14).

    pose, pose_dot, pose_ddot : (..., 6) [m, rad; m/s, rad/s; m/s^2, rad/s^2]
    q : (..., 6) optional joint coordinates (default: inverse kinematics, robot's branches)
    """
    pose, pose_dot, pose_ddot = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (pose, pose_dot, pose_ddot)))
    if q is None:
        q = inverse_kinematics(p, pose)
    R, P, u, t, n = leg_frames(p, pose, q[..., 3:6])
    k = p.a * dot(n, t)
    W = np.cross(P, n)
    Omega, Omega_dot = omega_from_euler_rates(pose[..., 3:6], pose_dot[..., 3:6],
                                              pose_ddot[..., 3:6])
    zd, zdd = pose_dot[..., 2], pose_ddot[..., 2]
    # eq. 9-11 row i: k_i theta_i-dot = n_iz z-dot + w_i . Omega
    thd = (n[..., 2] * zd[..., None] + np.einsum("...ij,...j->...i", W, Omega)) / k
    dv = _relative_velocity(p, zd, Omega, P, t, thd)
    cen, c = _acceleration_bias(p, P, u, n, Omega, thd, dv)
    # eq. 13: k_i theta_i-ddot = n_iz z-ddot + w_i . Omega-dot + n_i . (centripetal) + |dv|^2/l
    thdd = (n[..., 2] * zdd[..., None] + np.einsum("...ij,...j->...i", W, Omega_dot) + c) / k
    qd = np.concatenate([pose_dot[..., 0:3], thd], axis=-1)
    qdd = np.concatenate([pose_ddot[..., 0:3], thdd], axis=-1)
    return _finish_state(p, pose, q, qd, qdd, R, P, u, t, n, k, W, Omega, Omega_dot, dv, cen)


def state_from_joint(p, pose, qd, qdd, q=None):
    """Every body's motion from the configuration (given as the pose) and joint rates.

    The pose fixes the configuration uniquely (the joint coordinates alone leave the assembly
    mode open); use :func:`forward_kinematics` to get it from q.
    pose, qd, qdd : (..., 6)
    """
    pose, qd, qdd = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (pose, qd, qdd)))
    if q is None:
        q = inverse_kinematics(p, pose)
    R, P, u, t, n = leg_frames(p, pose, q[..., 3:6])
    k = p.a * dot(n, t)
    W = np.cross(P, n)
    zd, zdd = qd[..., 2], qdd[..., 2]
    thd, thdd = qd[..., 3:6], qdd[..., 3:6]
    Omega = _solve3(W, k * thd - n[..., 2] * zd[..., None])
    dv = _relative_velocity(p, zd, Omega, P, t, thd)
    cen, c = _acceleration_bias(p, P, u, n, Omega, thd, dv)
    Omega_dot = _solve3(W, k * thdd - n[..., 2] * zdd[..., None] - c)
    return _finish_state(p, pose, q, qd, qdd, R, P, u, t, n, k, W, Omega, Omega_dot, dv, cen)


def task_rates(state):
    """Euler-angle rates of a state: pose_dot, pose_ddot (..., 6) from Omega and Omega-dot."""
    etad, etadd = euler_rates_from_omega(state.pose[..., 3:6], state.Omega, state.Omega_dot)
    return (np.concatenate([state.qd[..., 0:3], etad], axis=-1),
            np.concatenate([state.qdd[..., 0:3], etadd], axis=-1))


# --- forward kinematics ---------------------------------------------------------------------------

_HOME_THETA: dict = {}


def _home_theta(p):
    """theta_i (3,) of the home pose (robot's branches), cached by identity (params are frozen)."""
    hit = _HOME_THETA.get(id(p))
    if hit is None or hit[0] is not p:
        if len(_HOME_THETA) > 64:
            _HOME_THETA.clear()
        hit = _HOME_THETA[id(p)] = (p, inverse_kinematics(p, p.home)[3:6])
    return hit[1]


def fk_guess(p, q):
    """A starting pose (..., 6) for the forward kinematics of q (..., 6): the home pose with
    x, y, z from q and the yaw turned by the angle that theta_i turned from home.

    A yaw rotation psi of the platform about the vertical axis through B turns the whole
    parallel mechanism about the rotary links' common axis, so it changes every theta_i by psi
    and nothing else: theta_i(home + psi) = theta_i(home) + psi.  The guess's yaw is home's
    plus the circular mean of d_i = theta_i - theta_i(home), taken as the 2 pi-equivalent
    nearest to their plain mean (so that angles given modulo 2 pi leg by leg give the yaw
    nearest home, and theta_i of many turns, as along a motion, a guess of as many turns).
    Exact for a yawed home pose; near for poses that also tilt or heave.
    """
    q = np.asarray(q, dtype=float)
    d = q[..., 3:6] - _home_theta(p)
    e = d - d[..., :1]
    circular = d[..., 0] + np.arctan2(np.sin(e).sum(axis=-1), np.cos(e).sum(axis=-1))
    yaw = wrap_near(circular, d.mean(axis=-1))
    guess = np.array(np.broadcast_to(p.home, q.shape), dtype=float)
    guess[..., 0:3] = q[..., 0:3]
    guess[..., 5] = p.home[5] + yaw
    return guess


def forward_kinematics(p, q, guess=None, branches=None, tol=1e-12, maxiter=50):
    """Pose from joint coordinates, by Newton's method on the orientation from ``guess``.

    x, y, z are q_x, q_y, q_z; the roll, pitch, yaw solve |z e3 + R b v'_i - a u_i| = l for the
    three legs (eq. 3), with the Newton matrix W E(eta) (velocity closure, eqs. 9-11).  The
    assembly mode is the one Newton converges to from the guess; the result is checked to give
    back q under the working mode ``branches`` (default the robot's).

    q : (..., 6); guess : (..., 6) or (..., 3) pose or orientation to start from (default
    :func:`fk_guess`: home, with the yaw read from theta_i).
    tol : closure residual | |d_i|^2 - l^2 | / (2 l) [m] to reach.
    Returns pose (..., 6).  Raises :class:`ConvergenceError` naming the samples that fail.
    """
    q = np.asarray(q, dtype=float)
    guess = np.asarray(fk_guess(p, q) if guess is None else guess, dtype=float)
    eta = np.array(np.broadcast_to(guess[..., -3:], q.shape[:-1] + (3,)), dtype=float)
    theta = q[..., 3:6]
    ct, st = np.cos(theta), np.sin(theta)
    u = np.stack([ct, st, np.zeros_like(ct)], axis=-1)
    pl = p.b * p.v_prime
    z = q[..., 2]
    base = -p.a * u
    base[..., 2] += z[..., None]
    for _ in range(maxiter):
        R = rotation_matrix(eta)
        P = np.einsum("...ij,kj->...ki", R, pl)
        d = base + P
        f = (dot(d, d) - p.l ** 2) / (2.0 * p.l)
        if np.all(np.abs(f) < tol):
            break
        W = np.cross(P, d / p.l)
        A = np.einsum("...ij,...jk->...ik", W, euler_rate_matrix(eta))
        with np.errstate(divide="ignore", invalid="ignore"):
            step = _solve3(A, f)
        step = np.where(np.isfinite(step), step, 0.0)
        # limit the step so that a poor guess cannot throw Newton into another assembly mode
        norm = np.linalg.norm(step, axis=-1, keepdims=True)
        step = np.where(norm > 0.5, step * (0.5 / np.maximum(norm, 1e-300)), step)
        eta = eta - step
    else:
        R = rotation_matrix(eta)
        P = np.einsum("...ij,kj->...ki", R, pl)
        d = base + P
        f = (dot(d, d) - p.l ** 2) / (2.0 * p.l)
    bad = ~np.all(np.abs(f) < tol, axis=-1)
    pose = np.concatenate([q[..., 0:3], eta], axis=-1)
    if not np.any(bad):
        # the working mode: inverse kinematics of the result must give back theta
        s = p.branches if branches is None else np.asarray(branches, dtype=float)
        try:
            q_back = inverse_kinematics(p, pose, branches=s, theta_ref=theta)
            bad = ~np.all(np.abs(q_back[..., 3:6] - theta) < 1e-6, axis=-1)
        except UnreachableError:  # pragma: no cover - the loop closes, so IK has a solution
            bad = np.ones(q.shape[:-1], dtype=bool)
    if np.any(bad):
        idx = np.argwhere(bad) if bad.ndim else np.zeros((1, 0), dtype=int)
        where = "the configuration" if bad.ndim == 0 else describe_samples(idx)
        raise ConvergenceError(
            f"forward kinematics failed at {where}: no pose of working mode "
            f"{[int(x) for x in (p.branches if branches is None else branches)]} "
            "found near the initial guess (joint values unreachable, or a singularity between "
            "the guess and the solution; a guess pose near the expected one may help: --guess "
            "on the command line)")
    return pose


def forward_kinematics_trajectory(p, q, guess=None, branches=None, tol=1e-12, time=None):
    """Forward kinematics along a motion: sample k starts from the extrapolation of k-1, k-2.

    q : (N, ..., 6) joint coordinates, axis 0 is time; guess : pose of sample 0 (default
    :func:`fk_guess` of sample 0); time : (N,) optional sample times [s], to name the failing
    sample.  Returns pose (N, ..., 6) with continuous Euler angles.
    """
    q = np.asarray(q, dtype=float)
    out = np.empty_like(q)
    if q.shape[0] == 0:
        return out
    g = np.asarray(fk_guess(p, q[0]) if guess is None else guess, dtype=float)
    prev = None
    for i in range(q.shape[0]):
        try:
            out[i] = forward_kinematics(p, q[i], g, branches=branches, tol=tol)
        except ConvergenceError as exc:
            when = "" if time is None else f" (t = {float(time[i]):.6g} s)"
            raise ConvergenceError(f"sample {i}{when}: {exc}") from None
        g = out[i] if prev is None else 2.0 * out[i] - prev
        prev = out[i]
    return out
