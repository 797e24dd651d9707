"""Control laws in joint space, compiled: computed torque and independent joint PD.

q = [q_x, q_y, q_z, theta_1..3] in [m, rad]; the reference r(t) = (q_r, q_r-dot, q_r-ddot) is the
desired joint motion; e = q_r - q, e-dot = q_r-dot - q-dot from the measured state (q, q-dot).

Computed-torque control (CTC, inverse dynamics of the desired acceleration plus PD correction;
Spong, Hutchinson & Vidyasagar, *Robot Modeling and Control*, 2006, sec. 8.3; Siciliano et al.,
*Robotics*, 2009, sec. 8.5.2):

    u = M(q) (q_r-ddot + K_d e-dot + K_p e) + h(q, q-dot)

with the model's M and h (Q = M q-ddot + h, eq. 16 in joint space, gravity in h; M includes the
drives' reflected rotor inertia when the model has drives).  With a perfect model the error
obeys e-ddot + K_d e-dot + K_p e = 0 per joint (K_p [1/s^2], K_d [1/s]).

Independent joint PD with gravity compensation (Spong et al. sec. 6.3, 8.2): each joint a
decoupled unit of the model's effective inertia D_j at home (rotor included),

    u = D (K_p e + K_d e-dot) + G(q),        D_j = 1 / (M(q_home)^-1)_jj

G the model's gravity forces at the measured configuration.  D_j is the inertia joint j feels
when the other actuators exert no force; with it M^-1 D has a unit diagonal.  (The other usual
choice, D_j = M_jj, the inertia with the other joints locked, is unstable on this mechanism at
kHz rates: the coaxial rotary axes share the platform's yaw inertia, M^-1 diag(M) has an
eigenvalue of 45 on the paper robot, and K_d 45 times too large destabilises the sampled loop.)
With the same K_p, K_d both laws place the same poles on a decoupled joint of inertia D_j; PD
has no model of the coupling, the velocity terms and the reference's acceleration, which the
CTC feeds forward.

Each kernel finds the configuration's pose by forward kinematics from ``pose`` (warm start,
updated) and returns 0 or NO_FK.
"""
from __future__ import annotations

import numpy as np

from ..fast.jit import jit
from ..fast.joint import mass_bias


@jit()
def ctc(cst, q, qd, qr, qdr, qddr, kp, kd, pose, u, M, h):
    """Computed torque u (6,) [N, N m] (module doc) into ``u``; M (6, 6), h (6,) work arrays
    (left holding M(q) and h(q, q-dot)).  q, qd measured (6,); qr, qdr, qddr the reference (6,);
    kp, kd (6,) [1/s^2, 1/s]."""
    st = mass_bias(cst, q, qd, pose, M, h)
    if st != 0:
        return st
    a = np.empty(6)
    for i in range(6):
        a[i] = qddr[i] + kd[i] * (qdr[i] - qd[i]) + kp[i] * (qr[i] - q[i])
    for i in range(6):
        s = h[i]
        for j in range(6):
            s += M[i, j] * a[j]
        u[i] = s
    return 0


@jit()
def pd(cst, q, qd, qr, qdr, kp, kd, D, pose, u, M, h):
    """Independent joint PD with gravity compensation u (6,) [N, N m] (module doc) into ``u``;
    D (6,) the decoupled inertias [kg, kg m^2]; M, h work arrays (h left holding G(q))."""
    zero = np.zeros(6)
    st = mass_bias(cst, q, zero, pose, M, h)
    if st != 0:
        return st
    for i in range(6):
        u[i] = D[i] * (kp[i] * (qr[i] - q[i]) + kd[i] * (qdr[i] - qd[i])) + h[i]
    return 0
