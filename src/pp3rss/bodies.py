"""Gibbs-Appell acceleration-energy partials, one function per body type (eqs. 15-53).

For a rigid body of mass m, inertia I_G about its centre of mass G (in {F}), angular velocity
omega and acceleration alpha, the acceleration energy is (eq. 15, taken about G)

    S = 1/2 m a_G . a_G + 1/2 alpha . I_G alpha + alpha . (omega x I_G omega) + (no accelerations)

so that  dS/d(qddot) = m a_G . d a_G/d qddot + (I_G alpha + omega x I_G omega) . d alpha/d qddot.

Erratum: eqs. 18-20, 26-29 and 31 of the paper carry 3/2 on the gyroscopic term; Euler's
equation gives 1, as used here (the paper's isotropic inertias make the term vanish).

Every body's accelerations depend on qddot only through the platform's a_M = [x, y, z]-ddot and
Omega-dot and the rotary links' theta-ddot.  Each function below therefore returns the partials of
its S with respect to these nine task-level accelerations, as a tuple

    (dS/d a_M (..., 3), dS/d Omega-dot (..., 3), dS/d theta-ddot (..., 3)),

and :func:`joint_partials` applies the chain rule through the Jacobian (eqs. 9-11, 21-23):
dS/d qddot = dS/d a_M . I + G^T dS/d Omega-dot + dS/d theta-ddot, with Omega-dot = G qddot + ...

With ``g`` the gravity vector, each function includes the body's gravity as m (a_G - g) (the
generalized force of gravity, which the paper's equations leave out); ``g = 0`` gives the pure
Gibbs-Appell partials.  All functions share the signature ``(p, s, g)``: robot parameters, a
:class:`pp3rss.kinematics.State`, gravity (3,) or per sample (..., 3) [m/s^2].
"""
import numpy as np

from .kinematics import dot, solve3_transposed


def _zeros(s):
    return np.zeros(s.Omega.shape)


def x_carriage(p, s, g):
    """X carriage, pure translation along e1 (eq. 49 with j = 1): a = [x-ddot, 0, 0]."""
    Fv = np.zeros(s.Omega.shape)
    Fv[..., 0] = p.m_x * (s.qdd[..., 0] - g[..., 0])
    return Fv, _zeros(s), _zeros(s)


def y_carriage(p, s, g):
    """Y carriage = base of the parallel robot (eqs. 49-53): a = [x-ddot, y-ddot, 0]."""
    Fv = np.zeros(s.Omega.shape)
    Fv[..., 0] = p.m_y * (s.qdd[..., 0] - g[..., 0])
    Fv[..., 1] = p.m_y * (s.qdd[..., 1] - g[..., 1])
    return Fv, _zeros(s), _zeros(s)


def piston(p, s, g):
    """Piston of the central PS leg, pure translation with M (eqs. 45-48): a = a_M."""
    return p.m_z * (s.a_M - g), _zeros(s), _zeros(s)


def rotary_links(p, s, g):
    """The three rotary links (eqs. 32-40), rotating about e3 through B.

    G_a = B + c_a u_i, a_G = a_B + c_a theta-ddot t_i - c_a theta-dot^2 u_i, alpha = theta-ddot e3.
    I_a is about the axis through B, so about G it is I_a - m_a c_a^2; a rotation about a fixed
    axis has no gyroscopic term along that axis.
    """
    thd, thdd = s.qd[..., 3:6], s.qdd[..., 3:6]
    a_base = np.zeros(s.Omega.shape)
    a_base[..., 0:2] = s.qdd[..., 0:2]
    a_G = (a_base[..., None, :] + p.c_a * thdd[..., None] * s.t
           - p.c_a * (thd ** 2)[..., None] * s.u)
    f = p.m_a * (a_G - g[..., None, :])                     # (..., 3 legs, 3)
    Fv = np.zeros(s.Omega.shape)
    Fv[..., 0:2] = f[..., 0:2].sum(axis=-2)
    Fth = p.c_a * dot(s.t, f) + (p.I_a - p.m_a * p.c_a ** 2) * thdd
    return Fv, _zeros(s), Fth


def middle_link_inertia(p, n):
    """I_G of the middle links in {F}: I_t (1 - n n^T) + I_ax n n^T, n (..., 3) -> (..., 3, 3)."""
    nn = n[..., :, None] * n[..., None, :]
    return p.I_lt * (np.eye(3) - nn) + p.I_la * nn


def middle_links(p, s, g):
    """The three middle links, S joints at A_i and B_i (eqs. 24-31).

    G_l = A_i + c_l n_i, so with lambda = c_l / l, a_G = (1 - lambda) a_A + lambda a_B;
    omega_i = n_i x (B_i-dot - A_i-dot) / l (eq. 12, no spin about n_i) and
    alpha_i = n_i x (B_i-ddot - A_i-ddot) / l (eq. 14).  The inertial wrench (f, tau) acts on the
    accelerations like the point forces F_B = lambda f + tau x n / l at B_i and
    F_A = (1 - lambda) f - tau x n / l at A_i.
    """
    lam = p.c_l / p.l
    a_G = (1.0 - lam) * s.a_A + lam * s.a_B
    f = p.m_l * (a_G - g[..., None, :])
    I = middle_link_inertia(p, s.n)
    Iw = np.einsum("...ij,...j->...i", I, s.omega_l)
    tau = np.einsum("...ij,...j->...i", I, s.alpha_l) + np.cross(s.omega_l, Iw)
    txn = np.cross(tau, s.n) / p.l
    F_B = lam * f + txn
    F_A = (1.0 - lam) * f - txn
    # B_i moves with the platform: v_B = v_M + Omega x p_i
    Fv = F_B.sum(axis=-2)
    FO = np.cross(s.P, F_B).sum(axis=-2)
    # A_i moves with the base and the rotary link: v_A = [x-dot, y-dot, 0] + a theta-dot t_i
    Fv[..., 0:2] += F_A[..., 0:2].sum(axis=-2)
    Fth = p.a * dot(s.t, F_A)
    return Fv, FO, Fth


def platform(p, s, g):
    """The moving platform (eqs. 18-23), generalised to a centre of mass c = R c_P away from M
    and a full inertia tensor I = R I_P R^T (the paper has c_P = 0 and I isotropic).

    a_G = a_M + Omega-dot x c + Omega x (Omega x c), alpha = Omega-dot.
    With a payload the body is the platform combined with it (:attr:`RobotParams.platform_body`).
    """
    body = p.platform_body
    c = np.einsum("...ij,j->...i", s.R, body.com)
    Oc = np.cross(s.Omega, c)
    a_G = s.a_M + np.cross(s.Omega_dot, c) + np.cross(s.Omega, Oc)
    f = body.mass * (a_G - g)
    I = np.einsum("...ij,jk,...lk->...il", s.R, body.inertia, s.R)
    IO = np.einsum("...ij,...j->...i", I, s.Omega)
    tau = np.einsum("...ij,...j->...i", I, s.Omega_dot) + np.cross(s.Omega, IO)
    return f, np.cross(c, f) + tau, _zeros(s)


#: The bodies of eq. 16, in the paper's order.
BODIES = {
    "x_carriage": x_carriage,
    "y_carriage": y_carriage,
    "piston": piston,
    "rotary_links": rotary_links,
    "middle_links": middle_links,
    "platform": platform,
}


def joint_partials(s, Fv, FO, Fth):
    """Chain rule to joint space: dS/d qddot (..., 6) from the task-level partials.

    Omega-dot depends on qddot through W Omega-dot = K theta-ddot - n_z z-ddot + ... (eq. 13),
    so G^T F_Omega = [0, 0, -n_z . mu, k_i mu_i] with mu = W^-T F_Omega.
    """
    mu = solve3_transposed(s.W, FO)
    Q = np.concatenate([Fv, Fth + s.k * mu], axis=-1)
    Q[..., 2] -= dot(s.n[..., 2], mu)
    return Q
