"""Inverse and forward dynamics by the Gibbs-Appell method (eq. 16), and energies.

    Q_i = sum over bodies of dS_body / d qddot_i   (gravity included, see :mod:`pp3rss.bodies`)

Q = [F_x, F_y, F_z, tau_1, tau_2, tau_3] in [N, N, N, N m, N m, N m] is what the actuators apply:
Q . qdot = d(T + V)/dt.  The joint-space form Q = M(q) qddot + h(q, qdot) is built from the same
body functions: column j of M is Q at qddot = e_j with no velocity and no gravity (as
ModernRobotics builds MassMatrix from InverseDynamics), h is Q at qddot = 0.
"""
import numpy as np

from . import bodies
from .kinematics import State, dot, inverse_kinematics, state_from_joint, state_from_task

_ZERO_G = np.zeros(3)


def generalized_forces(p, s: State, gravity=None, which=None):
    """Q (..., 6) of a state: the sum over bodies of eq. 16 (``which``: subset of body names)."""
    g = p.gravity if gravity is None else np.asarray(gravity, dtype=float)
    Fv = np.zeros(s.Omega.shape)
    FO = np.zeros(s.Omega.shape)
    Fth = np.zeros(s.Omega.shape)
    for name, body in bodies.BODIES.items():
        if which is not None and name not in which:
            continue
        a, b, c = body(p, s, g)
        Fv = Fv + a
        FO = FO + b
        Fth = Fth + c
    return bodies.joint_partials(s, Fv, FO, Fth)


def body_partials(p, s: State, gravity=None):
    """dS/d qddot (..., 6) of each body type, as a dict name -> array (gravity off by default)."""
    g = _ZERO_G if gravity is None else np.asarray(gravity, dtype=float)
    return {name: bodies.joint_partials(s, *body(p, s, g)) for name, body in bodies.BODIES.items()}


def inverse_dynamics(p, pose, pose_dot, pose_ddot, q=None):
    """Q (..., 6) to follow a platform motion given in task space (Euler-angle rates)."""
    return generalized_forces(p, state_from_task(p, pose, pose_dot, pose_ddot, q=q))


def inverse_dynamics_joint(p, pose, qdot, qddot, q=None, gravity=None):
    """Q (..., 6) from the configuration (as pose (..., 6)) and joint rates qdot, qddot (..., 6)."""
    return generalized_forces(p, state_from_joint(p, pose, qdot, qddot, q=q), gravity=gravity)


def _stacked_forces(p, pose, q, qdot_rows, qddot_rows, gravity_rows, batch=()):
    """Q (..., K, 6) of one configuration per sample at K rows of (qdot, qddot, gravity).

    The configuration (pose, q) gets a row axis; qdot_rows (..., K, 6) or (K, 6), qddot_rows
    (K, 6), gravity_rows (K, 3).  ``batch`` adds leading batch dimensions of other arguments.
    """
    pose = np.asarray(pose, dtype=float)
    if q is None:
        # IK before the rows are stacked, so errors name the caller's samples
        q = inverse_kinematics(p, pose)
    K = np.shape(qddot_rows)[-2]
    shape = np.broadcast_shapes(pose.shape[:-1], np.shape(q)[:-1], np.shape(qdot_rows)[:-2],
                                tuple(batch)) + (K, 6)
    stack = lambda x: np.broadcast_to(np.asarray(x, dtype=float)[..., None, :], shape)  # noqa
    return inverse_dynamics_joint(p, stack(pose), np.broadcast_to(qdot_rows, shape), qddot_rows,
                                  q=stack(q), gravity=gravity_rows)


def mass_matrix(p, pose, q=None):
    """M(q) (..., 6, 6): column j is Q at qddot = e_j, qdot = 0, g = 0."""
    cols = _stacked_forces(p, pose, q, np.zeros((6, 6)), np.eye(6), np.zeros((6, 3)))
    return np.swapaxes(cols, -1, -2)


def bias_forces(p, pose, qdot, q=None):
    """h(q, qdot) (..., 6): Coriolis, centrifugal and gravity forces, Q at qddot = 0."""
    return inverse_dynamics_joint(p, pose, qdot, np.zeros(6), q=q)


def gravity_forces(p, pose, q=None):
    """Generalized force of gravity that the actuators must hold (..., 6): Q at rest."""
    return inverse_dynamics_joint(p, pose, np.zeros(6), np.zeros(6), q=q)


def forward_dynamics(p, pose, qdot, Q, q=None, added_inertia=None):
    """qddot (..., 6) = M^-1 (Q - h): joint accelerations under actuator forces Q (..., 6).

    M and h come from one batched evaluation of the body functions: h at qddot = 0, and the
    columns of M at the unit accelerations with no velocity and no gravity.  ``added_inertia``
    (6,) [kg, kg m^2], optional: added to the diagonal of M (e.g. reflected rotor inertia).
    """
    Q = np.asarray(Q, dtype=float)
    qdot = np.asarray(qdot, dtype=float)
    qd7 = np.zeros(qdot.shape[:-1] + (7, 6))
    qd7[..., 0, :] = qdot
    g7 = np.zeros((7, 3))
    g7[0] = p.gravity
    cols = _stacked_forces(p, pose, q, qd7, np.concatenate([np.zeros((1, 6)), np.eye(6)]), g7,
                           batch=Q.shape[:-1])
    M = np.swapaxes(cols[..., 1:, :], -1, -2)
    if added_inertia is not None:
        M = M + np.diag(np.asarray(added_inertia, dtype=float))
    h = cols[..., 0, :]
    return np.linalg.solve(M, (Q - h)[..., None])[..., 0]


# --- energies -------------------------------------------------------------------------------------

def body_velocities(p, s: State):
    """Velocities of the points of each leg: v_A (..., 3, 3), v_B (..., 3, 3) (eq. 12)."""
    v_base = np.zeros(s.Omega.shape)
    v_base[..., 0:2] = s.qd[..., 0:2]
    v_A = v_base[..., None, :] + p.a * s.qd[..., 3:6, None] * s.t
    v_B = s.qd[..., None, 0:3] + np.cross(s.Omega[..., None, :], s.P)
    return v_A, v_B


def kinetic_energy(p, s: State):
    """T (...) [J] of all bodies."""
    xd, yd, zd = s.qd[..., 0], s.qd[..., 1], s.qd[..., 2]
    thd = s.qd[..., 3:6]
    T = 0.5 * p.m_x * xd ** 2 + 0.5 * p.m_y * (xd ** 2 + yd ** 2)
    T = T + 0.5 * p.m_z * (xd ** 2 + yd ** 2 + zd ** 2)
    # rotary links: v_G = v_base + c_a theta-dot t_i, omega = theta-dot e3
    v_base = np.zeros(s.Omega.shape)
    v_base[..., 0:2] = s.qd[..., 0:2]
    vG = v_base[..., None, :] + p.c_a * thd[..., None] * s.t
    T = T + 0.5 * p.m_a * dot(vG, vG).sum(-1) + 0.5 * (p.I_a - p.m_a * p.c_a ** 2) * (
        thd ** 2).sum(-1)
    v_A, v_B = body_velocities(p, s)
    lam = p.c_l / p.l
    vG = (1 - lam) * v_A + lam * v_B
    I = bodies.middle_link_inertia(p, s.n)
    T = T + 0.5 * p.m_l * dot(vG, vG).sum(-1) + 0.5 * np.einsum(
        "...i,...ij,...j->...", s.omega_l, I, s.omega_l).sum(-1)
    body = p.platform_body                 # the platform with its payload
    c = np.einsum("...ij,j->...i", s.R, body.com)
    vG = s.qd[..., 0:3] + np.cross(s.Omega, c)
    Ip = np.einsum("...ij,jk,...lk->...il", s.R, body.inertia, s.R)
    T = T + 0.5 * body.mass * dot(vG, vG) + 0.5 * np.einsum("...i,...ij,...j->...", s.Omega, Ip,
                                                         s.Omega)
    return T


def potential_energy(p, s: State):
    """V (...) [J] = -sum m g . r_G, with r_G relative to {F} (constant offsets dropped)."""
    g = p.gravity
    x, y, z = s.q[..., 0], s.q[..., 1], s.q[..., 2]
    base = np.stack([x, y, np.zeros_like(x)], axis=-1)
    M = np.stack([x, y, z], axis=-1)
    V = -p.m_x * g[0] * x - p.m_y * (g[0] * x + g[1] * y) - p.m_z * dot(g, M)
    V = V - p.m_a * dot(base[..., None, :] + p.c_a * s.u, g).sum(-1)
    A = base[..., None, :] + p.a * s.u
    V = V - p.m_l * dot(A + p.c_l * s.n, g).sum(-1)
    body = p.platform_body
    c = np.einsum("...ij,j->...i", s.R, body.com)
    V = V - body.mass * dot(M + c, g)
    return V
