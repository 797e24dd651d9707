"""Rotations and Euler-angle kinematics (eq. 2).

Convention: ZYX Euler angles, R = Rz(yaw) Ry(pitch) Rx(roll); the platform frame {M} is rotated
by R relative to {F}.  Angular velocities are in {F}.  All functions broadcast over leading batch
dimensions: ``eta`` has shape (..., 3) = (roll, pitch, yaw) in rad.
"""
import numpy as np


def rotation_matrix(eta):
    """R = Rz(yaw) Ry(pitch) Rx(roll) (eq. 2).

    eta : (..., 3) roll, pitch, yaw [rad]  ->  R : (..., 3, 3)
    """
    eta = np.asarray(eta, dtype=float)
    cf, sf = np.cos(eta[..., 0]), np.sin(eta[..., 0])   # roll  (phi)
    ct, st = np.cos(eta[..., 1]), np.sin(eta[..., 1])   # pitch (theta)
    cp, sp = np.cos(eta[..., 2]), np.sin(eta[..., 2])   # yaw   (psi)
    R = np.empty(eta.shape[:-1] + (3, 3))
    R[..., 0, 0] = cp * ct
    R[..., 0, 1] = cp * st * sf - sp * cf
    R[..., 0, 2] = cp * st * cf + sp * sf
    R[..., 1, 0] = sp * ct
    R[..., 1, 1] = sp * st * sf + cp * cf
    R[..., 1, 2] = sp * st * cf - cp * sf
    R[..., 2, 0] = -st
    R[..., 2, 1] = ct * sf
    R[..., 2, 2] = ct * cf
    return R


def euler_from_matrix(R, reference=None):
    """ZYX Euler angles of R; with ``reference`` (..., 3), each angle is the 2 pi-equivalent
    nearest to it (so yaw stays continuous along a motion).

    R : (..., 3, 3)  ->  eta : (..., 3) [rad]
    """
    R = np.asarray(R, dtype=float)
    pitch = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    eta = np.stack([roll, pitch, yaw], axis=-1)
    if reference is not None:
        eta = wrap_near(eta, reference)
    return eta


def wrap_near(angle, reference):
    """The 2 pi-equivalent of ``angle`` nearest to ``reference`` (broadcasting)."""
    return reference + (angle - reference + np.pi) % (2.0 * np.pi) - np.pi


def euler_rate_matrix(eta):
    """E(eta) with Omega = E(eta) eta_dot, Omega in {F}.

    Omega = yaw_dot e3 + pitch_dot Rz e2 + roll_dot Rz Ry e1, so the columns of E are
    Rz Ry e1, Rz e2 and e3.  Singular where cos(pitch) = 0.

    eta : (..., 3) [rad]  ->  E : (..., 3, 3)
    """
    eta = np.asarray(eta, dtype=float)
    ct, st = np.cos(eta[..., 1]), np.sin(eta[..., 1])
    cp, sp = np.cos(eta[..., 2]), np.sin(eta[..., 2])
    E = np.zeros(eta.shape[:-1] + (3, 3))
    E[..., 0, 0] = cp * ct
    E[..., 1, 0] = sp * ct
    E[..., 2, 0] = -st
    E[..., 0, 1] = -sp
    E[..., 1, 1] = cp
    E[..., 2, 2] = 1.0
    return E


def euler_rate_matrix_dot(eta, eta_dot):
    """dE/dt, so that Omega_dot = E eta_ddot + E_dot eta_dot.

    eta, eta_dot : (..., 3)  ->  (..., 3, 3)
    """
    eta = np.asarray(eta, dtype=float)
    eta_dot = np.asarray(eta_dot, dtype=float)
    ct, st = np.cos(eta[..., 1]), np.sin(eta[..., 1])
    cp, sp = np.cos(eta[..., 2]), np.sin(eta[..., 2])
    td, pd = eta_dot[..., 1], eta_dot[..., 2]
    shape = np.broadcast_shapes(eta.shape, eta_dot.shape)[:-1]
    Ed = np.zeros(shape + (3, 3))
    Ed[..., 0, 0] = -sp * pd * ct - cp * st * td
    Ed[..., 1, 0] = cp * pd * ct - sp * st * td
    Ed[..., 2, 0] = -ct * td
    Ed[..., 0, 1] = -cp * pd
    Ed[..., 1, 1] = -sp * pd
    return Ed


def omega_from_euler_rates(eta, eta_dot, eta_ddot=None):
    """Angular velocity (and acceleration) of the platform in {F} from Euler-angle rates.

    eta, eta_dot, eta_ddot : (..., 3) [rad, rad/s, rad/s^2]
    Returns Omega (..., 3) [rad/s], and Omega_dot (..., 3) [rad/s^2] if eta_ddot is given.
    """
    E = euler_rate_matrix(eta)
    Omega = np.einsum("...ij,...j->...i", E, eta_dot)
    if eta_ddot is None:
        return Omega
    Ed = euler_rate_matrix_dot(eta, eta_dot)
    Omega_dot = (np.einsum("...ij,...j->...i", E, eta_ddot)
                 + np.einsum("...ij,...j->...i", Ed, eta_dot))
    return Omega, Omega_dot


def euler_rates_from_omega(eta, Omega, Omega_dot=None):
    """Inverse of :func:`omega_from_euler_rates`, in closed form (E^-1 of eq. 2's rates):
    roll-dot = (c_yaw Omega_x + s_yaw Omega_y) / c_pitch, pitch-dot = -s_yaw Omega_x +
    c_yaw Omega_y, yaw-dot = Omega_z + s_pitch roll-dot.  Singular where cos(pitch) = 0.

    eta, Omega, Omega_dot : (..., 3)  ->  eta_dot (..., 3) [, eta_ddot (..., 3)]
    """
    eta = np.asarray(eta, dtype=float)
    ct, st = np.cos(eta[..., 1]), np.sin(eta[..., 1])
    cp, sp = np.cos(eta[..., 2]), np.sin(eta[..., 2])

    def solve(w):
        rolld = (cp * w[..., 0] + sp * w[..., 1]) / ct
        return np.stack([rolld, -sp * w[..., 0] + cp * w[..., 1], w[..., 2] + st * rolld],
                        axis=-1)
    eta_dot = solve(np.asarray(Omega, dtype=float))
    if Omega_dot is None:
        return eta_dot
    Ed = euler_rate_matrix_dot(eta, eta_dot)
    eta_ddot = solve(np.asarray(Omega_dot, dtype=float)
                     - np.einsum("...ij,...j->...i", Ed, eta_dot))
    return eta_dot, eta_ddot
