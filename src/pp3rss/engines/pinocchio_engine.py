"""Independent check of the Gibbs-Appell model with Pinocchio (rigid-body tree + loop closures).

The robot as a Pinocchio kinematic tree, built from a :class:`~pp3rss.params.RobotParams` only
(the paper's symbols a, l, b, beta_i, u_i, n_i, v'_i; SI units throughout):

    universe -PX-> X carriage (m_x) -PY-> Y carriage = base (m_y), origin B
      base -PZ-> piston (m_z), origin M  -S(M)-> platform (m_P, CoM c_P, inertia I_P, in {M})
      base -RZ(theta_i)-> rotary link i (m_a, CoM c_a u_i)  -S(A_i = B + a u_i)-> middle link i
                                        (m_l, CoM A_i + c_l n_i, I_lt transverse, I_la about n_i)

Joint order (velocity indices): X 0, Y 1, Z 2, platform S 3-5, then per leg i = 0..2 the rotary
joint 6 + 4 i and the middle link's S joint 7 + 4 i .. 9 + 4 i; nv = 18, nq = 22.

The rotary link's inertia about its CoM is I_a - m_a c_a^2 about the vertical axis; its two
transverse moments are free (they only load the revolute joint's bearings, never an actuator,
since the link turns about a fixed vertical axis of a translating base): by default they are
set equal to the axial one (``rotary_transverse_inertia`` of :func:`build_model` changes that;
the tests check that it does not change the actuator forces).

Loop closure.  Each leg is cut at B_i: the point (0, 0, l) of the middle link's frame must
coincide with the platform point b v'_i of {M} (3 scalar constraints per leg, 9 in all).  In
world coordinates, with Jacobians and classical accelerations of the two points from
Pinocchio (``getFrameJacobian`` / ``getFrameClassicalAcceleration``, LOCAL_WORLD_ALIGNED):

    Jc v = 0,       Jc a + c(q, v) = 0,     Jc = J_B(middle link) - J_B(platform)   (9 x 18)

Middle-link spin.  The S-S middle link has a free spin about n_i that the mechanism does not
determine; our model takes omega_i perpendicular to n_i (eq. 12).  The middle link's frame is
built with its z axis along n_i (its inertia is diag(I_lt, I_lt, I_la) there and its points
A_i, G_i, B_i lie on that axis), so the spin rate is the local z component of the link's angular
velocity and ``n_i . alpha_i`` the local z component of its angular acceleration (classical and
spatial angular accelerations coincide).  Three more rows prescribe zero for both:

    Js v = 0,       Js a + s(q, v) = 0,     Js = e_z^T J_local,angular(middle link i)   (3 x 18)

Zero spin rate makes the angular velocity exactly n_i x (v_B - v_A)/l, and n_i . alpha_i = 0
makes the angular acceleration exactly n_i x (a_B - a_A)/l (the part perpendicular to n_i is
fixed by the end points).  The choice is dynamically consistent: with axisymmetric inertia and
omega_i perpendicular to n_i, Euler's equation about n_i needs zero torque about n_i, and the
two S joints (points on the axis) and gravity (through G_i on the axis) apply none; the
multipliers of the spin rows must therefore come out zero (they are returned as a diagnostic),
and :func:`forward_check` runs the constraint dynamics *without* the spin rows and gets zero spin
acceleration back.  A consequence worth knowing: with omega_i and alpha_i perpendicular to n_i
the axial inertia I_la never enters the actuator forces (in either model; tested).  A universal
joint at A_i was not used: a U-S leg forces a spin rate omega_i . n_i that follows the rotary
link and the platform (so I_la would enter) and transmits a torque about n_i through the U
joint's cross; that is a different mechanism from the S-S leg with its idle spin.

Tree velocities and accelerations are not taken from our kinematics.  Only the configuration
uses it: theta_i from :func:`pp3rss.kinematics.inverse_kinematics`; every other joint value
(the platform's quaternion, the spherical joints at A_i, with the middle link's z axis along n_i
= (B_i - A_i)/l and zero spin about it relative to the minimal rotation e3 -> n_i) is computed
here from the geometry, and the loop closure is checked on Pinocchio's frame placements.  With
the six prescribed coordinates selected by S_p (6 x 18), the square system

    K v = [0; 0; v_p],    K a = [-c; -s; a_p],     K = [Jc; Js; S_p]   (18 x 18)

gives v and a of every joint.  For a platform motion (``actuator_forces``) S_p selects X, Y, Z
and the platform's spherical joint, v_p = [x-dot, y-dot, z-dot, R^T Omega],
a_p = [x-ddot, y-ddot, z-ddot, R^T Omega-dot] (Omega from the ZYX Euler rates, computed here);
for joint rates (``forward_dynamics``) S_p = S selects the six actuated joints
X, Y, Z, theta_1..3.

Actuator forces.  tau = rnea(q, v, a) (gravity ``params.gravity`` in ``model.gravity``) is what
the tree's joints would need; the closed mechanism has actuators only at S and constraint forces
at the cuts, so tau = S^T Q + Jc^T lambda + Js^T mu, i.e. K_S^T [lambda; mu; Q] = tau with
K_S = [Jc; Js; S], an exact square solve (18 x 18).

Forward check.  ``pinocchio.constraintDynamics`` with the 9 loop-closure rows only
(``RigidConstraintModel`` CONTACT_3D between the two B_i frames, LOCAL) and tau = S^T Q must give
back the prescribed tree accelerations (all 18, spins included).

Heavy imports are lazy: without Pinocchio every entry point raises
:class:`pp3rss.errors.MissingExtraError`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import MissingExtraError

#: velocity indices of the actuated joints X, Y, Z, theta_1..3 in the tree
ACTUATED_V = np.array([0, 1, 2, 6, 10, 14])
#: velocity indices of the platform-motion coordinates X, Y, Z and the platform's S joint
PLATFORM_V = np.array([0, 1, 2, 3, 4, 5])
NV = 18
NQ = 22


def _pin():
    try:
        import pinocchio
    except ImportError:
        raise MissingExtraError(
            "Pinocchio is not installed: pip install 'pp3rss[validate]'") from None
    return pinocchio


def available() -> bool:
    """True if Pinocchio can be imported."""
    try:
        _pin()
    except MissingExtraError:
        return False
    return True


def version() -> str:
    """Pinocchio's version string (raises :class:`MissingExtraError` if not installed)."""
    return _pin().__version__


# --- rotations and quaternions (x, y, z, w: Pinocchio's order), vectorised -----------------------

def _qmul(a, b):
    """Hamilton product of quaternions (..., 4) in (x, y, z, w) order."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def _qaxis(angle, k):
    """Quaternion (..., 4) of a rotation by ``angle`` (...) about axis e_k."""
    q = np.zeros(np.shape(angle) + (4,))
    q[..., k] = np.sin(0.5 * angle)
    q[..., 3] = np.cos(0.5 * angle)
    return q


def _qmat(q):
    """Rotation matrix (..., 3, 3) of unit quaternions (..., 4) (x, y, z, w)."""
    x, y, z, w = np.moveaxis(q, -1, 0)
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def _platform_angular(eta, etad, etadd):
    """Omega, Omega-dot (..., 3) in {F} from ZYX Euler angles (roll, pitch, yaw) and rates.

    R = Rz(yaw) Ry(pitch) Rx(roll), so Omega = yaw-dot e3 + pitch-dot c2 + roll-dot c1 with
    c2 = Rz e2, c1 = Rz Ry e1, and c2-dot = yaw-dot e3 x c2, c1-dot = (yaw-dot e3 + pitch-dot c2)
    x c1.
    """
    pitch, yaw = eta[..., 1], eta[..., 2]
    rd, pd, yd = etad[..., 0], etad[..., 1], etad[..., 2]
    cp, sp, cy, sy = np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    zero = np.zeros_like(cp)
    c1 = np.stack([cy * cp, sy * cp, -sp], axis=-1)
    c2 = np.stack([-sy, cy, zero], axis=-1)
    e3 = np.stack([zero, zero, np.ones_like(cp)], axis=-1)
    Om = rd[..., None] * c1 + pd[..., None] * c2 + yd[..., None] * e3
    w12 = yd[..., None] * e3 + pd[..., None] * c2
    Omd = (etadd[..., 0, None] * c1 + etadd[..., 1, None] * c2 + etadd[..., 2, None] * e3
           + rd[..., None] * np.cross(w12, c1) + (pd * yd)[..., None] * np.cross(e3, c2))
    return Om, Omd


# --- the model --------------------------------------------------------------------------------

@dataclass(eq=False)
class PinocchioRobot:
    """A Pinocchio model of one robot plus the bookkeeping of :mod:`pinocchio_engine`.

    Attributes
    ----------
    params : the :class:`~pp3rss.params.RobotParams` it was built from
    model, data : ``pinocchio.Model`` (nq = 22, nv = 18) and its ``pinocchio.Data``
    joint_x, joint_y, joint_z, joint_platform : joint ids
    joint_rotary, joint_middle : (3,) joint ids per leg
    B_middle, B_platform : per leg the ``SE3`` placement of B_i in the middle link's joint frame
        (0, 0, l) and in the platform's (b v'_i)
    constraint_models, constraint_datas : the 9 loop-closure rows as Pinocchio
        ``RigidConstraintModel`` (CONTACT_3D, LOCAL) for ``constraintDynamics``
    """

    params: object
    pin: object
    model: object
    data: object
    joint_x: int
    joint_y: int
    joint_z: int
    joint_platform: int
    joint_rotary: tuple
    joint_middle: tuple
    B_middle: tuple
    B_platform: tuple
    constraint_models: object
    constraint_datas: object
    prox: object

    def __post_init__(self):
        pin = self.pin
        self._LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self._LOCAL = pin.ReferenceFrame.LOCAL
        self._zero = np.zeros(NV)
        self._rhs = np.zeros(NV)
        from scipy.linalg import lapack
        self._getrf, self._getrs = lapack.dgetrf, lapack.dgetrs
        self.K = np.zeros((NV, NV))
        # [Jc; Js; S]: the last 6 rows select the actuated joints, set once
        self.KS = np.zeros((NV, NV))
        self.KS[12 + np.arange(6), ACTUATED_V] = 1.0

    # --- configuration ---------------------------------------------------------------------

    def configuration(self, pose, theta=None):
        """Tree configurations q (..., 22) [m, quaternion, rad] of poses (..., 6).

        theta (..., 3) [rad]: rotary angles; default our inverse kinematics (robot's branches).
        Also returns the platform rotation R (..., 3, 3) and the middle link axes n_i (..., 3, 3).
        """
        from ..kinematics import inverse_kinematics
        p = self.params
        pose = np.asarray(pose, dtype=float)
        if theta is None:
            theta = inverse_kinematics(p, pose)[..., 3:6]
        theta = np.asarray(theta, dtype=float)
        roll, pitch, yaw = pose[..., 3], pose[..., 4], pose[..., 5]
        qP = _qmul(_qaxis(yaw, 2), _qmul(_qaxis(pitch, 1), _qaxis(roll, 0)))
        R = _qmat(qP)
        # B_i - A_i = M + R b v'_i - (B + a u_i) = z e3 + R b v'_i - a u_i
        P = np.einsum("...ij,kj->...ki", R, p.b * p.v_prime)
        u = np.stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)], axis=-1)
        d = P - p.a * u
        d[..., 2] += pose[..., 2, None]
        n = d / np.linalg.norm(d, axis=-1, keepdims=True)
        # middle link orientation: minimal rotation e3 -> n_i (its z axis along n_i), i.e. the
        # quaternion [e3 x n, 1 + e3 . n] normalised; relative to the rotary link Rz(theta_i)
        # (n = -e3, a link pointing straight down, has no minimal rotation: turn about e1 then)
        qL = np.stack([-n[..., 1], n[..., 0], np.zeros_like(theta), 1.0 + n[..., 2]], axis=-1)
        norm = np.linalg.norm(qL, axis=-1, keepdims=True)
        qL = np.where(norm > 1e-9, qL / np.maximum(norm, 1e-300), np.array([1.0, 0, 0, 0]))
        qrel = _qmul(_qaxis(-theta, 2), qL)
        q = np.empty(pose.shape[:-1] + (NQ,))
        q[..., 0:3] = pose[..., 0:3]
        q[..., 3:7] = qP
        for i in range(3):
            q[..., 7 + 5 * i] = theta[..., i]
            q[..., 8 + 5 * i:12 + 5 * i] = qrel[..., i, :]
        return q, R, n

    def closure_error(self, q):
        """max |B_i(middle link) - B_i(platform)| [m] over the legs at one configuration q (22,)."""
        pin = self.pin
        pin.forwardKinematics(self.model, self.data, q)
        err = 0.0
        for i in range(3):
            p1 = self.data.oMi[self.joint_middle[i]].act(self.B_middle[i].translation)
            p2 = self.data.oMi[self.joint_platform].act(self.B_platform[i].translation)
            err = max(err, float(np.max(np.abs(p1 - p2))))
        return err

    # --- constraints -----------------------------------------------------------------------

    def _jacobians(self, q):
        """Fill rows 0..11 of ``self.K`` with Jc (9 x 18) and Js (3 x 18) at q (22,)."""
        pin, model, data, K, LWA = self.pin, self.model, self.data, self.K, self._LWA
        pin.computeJointJacobians(model, data, q)
        jp = self.joint_platform
        for i in range(3):
            jm = self.joint_middle[i]
            J1 = pin.getFrameJacobian(model, data, jm, self.B_middle[i], LWA)
            J2 = pin.getFrameJacobian(model, data, jp, self.B_platform[i], LWA)
            np.subtract(J1[0:3], J2[0:3], out=K[3 * i:3 * i + 3])
            K[9 + i] = pin.getJointJacobian(model, data, jm, self._LOCAL)[5]

    def _drift(self, q, v, out):
        """c (9,) and s (3,) into ``out[:12]``: acceleration rows at a = 0; q (22,), v (18,)."""
        pin, model, data, LWA = self.pin, self.model, self.data, self._LWA
        pin.forwardKinematics(model, data, q, v, self._zero)
        jp = self.joint_platform
        for i in range(3):
            jm = self.joint_middle[i]
            a1 = pin.getFrameClassicalAcceleration(model, data, jm, self.B_middle[i], LWA)
            a2 = pin.getFrameClassicalAcceleration(model, data, jp, self.B_platform[i], LWA)
            out[3 * i:3 * i + 3] = a1.linear - a2.linear
            out[9 + i] = data.a[jm].angular[2]
        return out

    def _set_selection(self, selected):
        K = self.K
        K[12:] = 0.0
        K[12 + np.arange(6), selected] = 1.0

    def _motion(self, q, v_p, a_p):
        """v, a (18,) for a configuration q (22,) and prescribed v_p, a_p (6,) of the selected
        joints (``_jacobians`` and ``_set_selection`` done): K v = [0; 0; v_p], then
        K a = [-c; -s; a_p] with the drift at that v."""
        lu, piv, info = self._getrf(self.K)
        if info != 0:
            raise np.linalg.LinAlgError("singular loop-closure system [Jc; Js; S_p] (a type I "
                                        "or II singularity, or a degenerate configuration)")
        rhs = self._rhs
        rhs[:12] = 0.0
        rhs[12:] = v_p
        v = self._getrs(lu, piv, rhs)[0]
        self._drift(q, v, rhs)
        np.negative(rhs[:12], out=rhs[:12])
        rhs[12:] = a_p
        a = self._getrs(lu, piv, rhs)[0]
        return v, a

    def inverse_loop(self, q, v_p, a_p, Q_out, mult_out):
        """The per-sample loop of :func:`actuator_forces`, inlined for speed.

        q (N, 22), v_p, a_p (N, 6) of the platform coordinates X, Y, Z, platform S joint;
        writes Q (N, 6) into Q_out and [lambda, mu] (N, 12) into mult_out.  Same steps as
        ``tree_motion`` + ``rnea`` + ``project``, with every lookup hoisted out of the loop.
        """
        pin, model, data = self.pin, self.model, self.data
        cjj, gfj, gjj = pin.computeJointJacobians, pin.getFrameJacobian, pin.getJointJacobian
        fk, gfca, rnea = pin.forwardKinematics, pin.getFrameClassicalAcceleration, pin.rnea
        getrf, getrs, sub = self._getrf, self._getrs, np.subtract
        LWA, LOCAL, zero = self._LWA, self._LOCAL, self._zero
        K, KS, rhs = self.K, self.KS, self._rhs
        self._set_selection(PLATFORM_V)
        jp = self.joint_platform
        legs = [(self.joint_middle[i], self.B_middle[i], self.B_platform[i], 3 * i, 3 * i + 3,
                 9 + i) for i in range(3)]
        data_a = data.a
        for k in range(q.shape[0]):
            qk = q[k]
            cjj(model, data, qk)
            for jm, Bm, Bp, r0, r1, rs in legs:
                sub(gfj(model, data, jm, Bm, LWA)[0:3], gfj(model, data, jp, Bp, LWA)[0:3],
                    out=K[r0:r1])
                K[rs] = gjj(model, data, jm, LOCAL)[5]
            lu, piv, info = getrf(K)
            if info != 0:
                raise np.linalg.LinAlgError(f"sample {k}: singular loop-closure system")
            rhs[:12] = 0.0
            rhs[12:] = v_p[k]
            v = getrs(lu, piv, rhs)[0]
            fk(model, data, qk, v, zero)
            for jm, Bm, Bp, r0, r1, rs in legs:
                rhs[r0:r1] = gfca(model, data, jp, Bp, LWA).linear - gfca(
                    model, data, jm, Bm, LWA).linear
                rhs[rs] = -data_a[jm].angular[2]
            rhs[12:] = a_p[k]
            a = getrs(lu, piv, rhs)[0]
            tau = rnea(model, data, qk, v, a)
            KS[:12] = K[:12]
            lu, piv, info = getrf(KS)
            if info != 0:
                raise np.linalg.LinAlgError(f"sample {k}: singular projection (type II)")
            y = getrs(lu, piv, tau, trans=1)[0]
            mult_out[k] = y[:12]
            Q_out[k] = y[12:]

    def tree_motion(self, q, v_p, a_p, selected):
        """v, a (18,) of every tree joint from prescribed rates v_p, a_p (6,) [m/s, rad/s;
        m/s^2, rad/s^2] of the joints with velocity indices ``selected`` (6,) (PLATFORM_V or
        ACTUATED_V), at a configuration q (22,) that closes the loops."""
        self._set_selection(selected)
        self._jacobians(q)
        return self._motion(q, v_p, a_p)

    def project(self, tau):
        """[lambda (9,), mu (3,), Q (6,)] with tau = Jc^T lambda + Js^T mu + S^T Q, at the
        configuration of the last ``_jacobians`` call; tau (18,) [N, N m]."""
        KS = self.KS
        KS[:12] = self.K[:12]
        lu, piv, info = self._getrf(KS)
        if info != 0:
            raise np.linalg.LinAlgError("singular projection [Jc; Js; S] (type II singularity)")
        return self._getrs(lu, piv, tau, trans=1)[0]


def build_model(params, rotary_transverse_inertia=None) -> PinocchioRobot:
    """The Pinocchio tree of a robot (see the module docstring) with its loop-closure rows.

    params : :class:`~pp3rss.params.RobotParams`
    rotary_transverse_inertia : [kg m^2] the rotary link's two moments about its CoM
        perpendicular to the rotation axis (default: equal to the axial one I_a - m_a c_a^2, or
        1e-6 if that is zero); they cannot change the actuator forces.
    """
    pin = _pin()
    p = params
    model = pin.Model()
    model.name = "pp3rss"
    model.gravity.linear = np.asarray(p.gravity, dtype=float)
    I3 = np.eye(3)
    Id = pin.SE3.Identity()
    zeros3 = np.zeros(3)

    jx = model.addJoint(0, pin.JointModelPX(), Id, "x_axis")
    model.appendBodyToJoint(jx, pin.Inertia(p.m_x, zeros3, np.zeros((3, 3))), Id)
    jy = model.addJoint(jx, pin.JointModelPY(), Id, "y_axis")
    model.appendBodyToJoint(jy, pin.Inertia(p.m_y, zeros3, np.zeros((3, 3))), Id)
    jz = model.addJoint(jy, pin.JointModelPZ(), Id, "piston")
    model.appendBodyToJoint(jz, pin.Inertia(p.m_z, zeros3, np.zeros((3, 3))), Id)
    jp = model.addJoint(jz, pin.JointModelSpherical(), Id, "platform")
    model.appendBodyToJoint(jp, pin.Inertia(p.m_p, np.asarray(p.c_p, dtype=float),
                                            np.asarray(p.I_p, dtype=float)), Id)
    if p.payload is not None:   # a second body on the platform joint: Pinocchio combines them
        model.appendBodyToJoint(jp, pin.Inertia(p.payload.mass,
                                                np.asarray(p.payload.com, dtype=float),
                                                np.asarray(p.payload.inertia, dtype=float)), Id)
    Ic = max(p.I_a - p.m_a * p.c_a ** 2, 0.0)
    It = (Ic if Ic > 0 else 1e-6) if rotary_transverse_inertia is None else float(
        rotary_transverse_inertia)
    rot, mid, Bm, Bp = [], [], [], []
    for i in range(3):
        jr = model.addJoint(jy, pin.JointModelRZ(), Id, f"rotary_{i + 1}")
        model.appendBodyToJoint(jr, pin.Inertia(p.m_a, np.array([p.c_a, 0.0, 0.0]),
                                                np.diag([It, It, Ic])), Id)
        jm = model.addJoint(jr, pin.JointModelSpherical(),
                            pin.SE3(I3, np.array([p.a, 0.0, 0.0])), f"middle_{i + 1}")
        model.appendBodyToJoint(jm, pin.Inertia(p.m_l, np.array([0.0, 0.0, p.c_l]),
                                                np.diag([p.I_lt, p.I_lt, p.I_la])), Id)
        rot.append(jr)
        mid.append(jm)
        Bm.append(pin.SE3(I3, np.array([0.0, 0.0, p.l])))
        Bp.append(pin.SE3(I3, p.b * np.asarray(p.v_prime[i], dtype=float)))
    assert model.nv == NV and model.nq == NQ
    data = model.createData()
    cms = pin.StdVec_RigidConstraintModel()
    for i in range(3):
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, mid[i], Bm[i], jp,
                                      Bp[i], pin.ReferenceFrame.LOCAL)
        cm.name = f"closure_B{i + 1}"
        cms.append(cm)
    cds = pin.StdVec_RigidConstraintData()
    for cm in cms:
        cds.append(cm.createData())
    pin.initConstraintDynamics(model, data, cms, cds)
    # mu = 0, one iteration: the exact KKT solve (Cholesky) of the constrained dynamics
    prox = pin.ProximalSettings(1e-14, 0.0, 1)
    return PinocchioRobot(params=p, pin=pin, model=model, data=data, joint_x=jx, joint_y=jy,
                          joint_z=jz, joint_platform=jp, joint_rotary=tuple(rot),
                          joint_middle=tuple(mid), B_middle=tuple(Bm), B_platform=tuple(Bp),
                          constraint_models=cms, constraint_datas=cds, prox=prox)


_CACHE = {"params": None, "robot": None}


def _robot(params) -> PinocchioRobot:
    """The model for ``params`` (a RobotParams or a PinocchioRobot), cached for the last one."""
    if isinstance(params, PinocchioRobot):
        return params
    if _CACHE["params"] is not params:      # RobotParams are frozen: identity is enough
        _CACHE["robot"] = build_model(params)
        _CACHE["params"] = params
    return _CACHE["robot"]


def _as_batch(*arrays):
    """Broadcast (..., 6) inputs and flatten them to (N, 6); returns the leading shape too."""
    arrs = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in arrays))
    for a in arrs:
        if a.ndim == 0 or a.shape[-1] != 6:
            raise ValueError(f"expected arrays of shape (N, 6) or (6,), got {a.shape}")
    lead = arrs[0].shape[:-1]
    return lead, [np.ascontiguousarray(a.reshape(-1, 6)) for a in arrs]


# --- public entry points ----------------------------------------------------------------------

def _platform_rates(R, pose, pose_dot, pose_ddot):
    """v_p, a_p (N, 6) of the platform coordinates: [x, y, z]-dot and R^T Omega (the spherical
    joint's velocity in {M}: its parent, the piston, does not rotate), and their derivatives
    [x, y, z]-ddot and R^T Omega-dot (d/dt R^T Omega = R^T Omega-dot - R^T (Omega x Omega))."""
    Om, Omd = _platform_angular(pose[:, 3:6], pose_dot[:, 3:6], pose_ddot[:, 3:6])
    vp = np.concatenate([pose_dot[:, 0:3], np.einsum("nji,nj->ni", R, Om)], axis=-1)
    ap = np.concatenate([pose_ddot[:, 0:3], np.einsum("nji,nj->ni", R, Omd)], axis=-1)
    return vp, ap


def tree_states(params, pose, pose_dot, pose_ddot):
    """Tree q (N, 22), v (N, 18), a (N, 18) of a platform motion, poses and Euler-angle rates
    (N, 6) [m, rad; m/s, rad/s; m/s^2, rad/s^2].

    v and a come from the loop-closure and zero-spin rows (module docstring), not from our
    kinematics.
    """
    rob = _robot(params)
    _, (pose, pd, pdd) = _as_batch(pose, pose_dot, pose_ddot)
    q, R, _ = rob.configuration(pose)
    vp, ap = _platform_rates(R, pose, pd, pdd)
    N = pose.shape[0]
    V = np.empty((N, NV))
    A = np.empty((N, NV))
    for k in range(N):
        V[k], A[k] = rob.tree_motion(q[k], vp[k], ap[k], PLATFORM_V)
    return q, V, A


def actuator_forces(params, pose, pose_dot, pose_ddot, return_multipliers=False):
    """Actuator forces Q = [F_x, F_y, F_z, tau_1, tau_2, tau_3] in [N, N, N, N m, N m, N m] to
    follow a platform motion, by RNEA on the tree projected through the loop closure:
    rnea(q, v, a) = S^T Q + Jc^T lambda + Js^T mu.

    params : RobotParams (or a :func:`build_model` result, to skip the model building)
    pose, pose_dot, pose_ddot : (N, 6) or (6,) [m, rad; m/s, rad/s; m/s^2, rad/s^2], Euler-angle
        rates (robot-model.md)
    Returns Q (N, 6) (or (6,)).  With ``return_multipliers`` also lambda (N, 9) [N], per leg the
    force of the platform on middle link i at B_i in {F}, and mu (N, 3) [N m], the multipliers
    of the zero-spin rows (torque about n_i needed to hold the spin at zero: it must vanish).
    """
    rob = _robot(params)
    lead, (pose, pd, pdd) = _as_batch(pose, pose_dot, pose_ddot)
    q, R, _ = rob.configuration(pose)
    vp, ap = _platform_rates(R, pose, pd, pdd)
    N = pose.shape[0]
    Q = np.empty((N, 6))
    mult = np.empty((N, 12))
    rob.inverse_loop(q, vp, ap, Q, mult)
    Q = Q.reshape(lead + (6,))
    if return_multipliers:
        return Q, mult[:, :9].reshape(lead + (9,)), mult[:, 9:].reshape(lead + (3,))
    return Q


def forward_check(params, pose, pose_dot, pose_ddot, Q):
    """max |a - a_prescribed| over all samples and all 18 tree joints [m/s^2, rad/s^2], where
    a = ``pinocchio.constraintDynamics`` (the 9 loop-closure rows only: no spin rows) under
    tau = S^T Q at the prescribed (q, v) of the tree, and a_prescribed is :func:`tree_states`.

    pose, pose_dot, pose_ddot, Q : (N, 6) or (6,) [m, rad, ...; N, N m].  Returns a float.
    """
    rob = _robot(params)
    _, (pose, pd, pdd, Q) = _as_batch(pose, pose_dot, pose_ddot, Q)
    q, V, A = tree_states(rob, pose, pd, pdd)
    pin = rob.pin
    tau = np.zeros(NV)
    err = 0.0
    for k in range(pose.shape[0]):
        tau[ACTUATED_V] = Q[k]
        a = pin.constraintDynamics(rob.model, rob.data, q[k], V[k], tau, rob.constraint_models,
                                   rob.constraint_datas, rob.prox)
        err = max(err, float(np.max(np.abs(a - A[k]))))
    return err


def forward_dynamics(params, pose, qdot, Q):
    """Joint accelerations qddot (N, 6) [m/s^2, rad/s^2] of q_x, q_y, q_z, theta_1..3 under
    actuator forces Q (N, 6) [N, N m].

    pose (N, 6) [m, rad] gives the configuration, qdot (N, 6) [m/s, rad/s] the actuated joint
    rates.  Tree velocities from [Jc; Js; S] v = [0; 0; qdot] (zero spin), then
    ``pinocchio.constraintDynamics`` with the 9 loop-closure rows.  (6,) inputs give (6,).
    """
    rob = _robot(params)
    lead, (pose, qd, Q) = _as_batch(pose, qdot, Q)
    pin = rob.pin
    q, _, _ = rob.configuration(pose)
    out = np.empty((pose.shape[0], 6))
    tau = np.zeros(NV)
    zero6 = np.zeros(6)
    for k in range(pose.shape[0]):
        v, _ = rob.tree_motion(q[k], qd[k], zero6, ACTUATED_V)
        tau[ACTUATED_V] = Q[k]
        a = pin.constraintDynamics(rob.model, rob.data, q[k], v, tau, rob.constraint_models,
                                   rob.constraint_datas, rob.prox)
        out[k] = a[ACTUATED_V]
    return out.reshape(lead + (6,))
