"""Joint loads: the reaction force at every joint along a motion, by Newton-Euler on each body.

The Gibbs-Appell method (:mod:`pp3rss.bodies`) eliminates the joint reactions; a builder needs
them to choose ball joints, link tubes, the rotary links' bearings, the piston's guide and the
XY rails.  They follow exactly from the motion (every body's acceleration, eqs. 12-14) by the
Newton-Euler equations of each body, solved from the platform down (all vectors in {F}, gravity
g included, the platform combined with its payload, :attr:`RobotParams.platform_body`):

1. **Middle link i** (S joints at A_i and B_i, mass m_l at G = A_i + c_l n_i, lambda = c_l / l):
   F_A + F_Bl = f := m_l (a_G - g) and, about G, (B_i - G) x F_Bl + (A_i - G) x F_A = tau :=
   I_G alpha_i + omega_i x I_G omega_i.  With the model's zero spin about n_i (eq. 12: omega_i
   and alpha_i = n_i x (a_B - a_A) / l are perpendicular to n_i, see below) tau is perpendicular
   to n_i, and the solutions are the one-parameter family
   F_Bl = lambda f + tau x n_i / l + s_i n_i,  F_A = (1 - lambda) f - tau x n_i / l - s_i n_i:
   the link alone does not fix how the axial force s_i is shared.
2. **Platform** (S joints at B_i and M): sum F_B,i + F_M = f_P := m_P (a_G - g) and, about M,
   sum p_i x F_B,i = c x f_P + tau_P, with F_B,i = -F_Bl,i.  The moment equation is
   sum s_i w_i = -F_Omega with w_i = p_i x n_i (the rows of W, eq. 11) and F_Omega the
   Gibbs-Appell partial dS/d Omega-dot of the platform and the middle links: s = -W^-T F_Omega
   (= -mu of :func:`pp3rss.bodies.joint_partials`; regular away from type II singularities).
   Then F_M = f_P - sum F_B,i.
3. **Rotary link i** (revolute about e3 through B, mass m_a at B + c_a u_i): the base's axis
   bearing applies F_R = m_a (a_G - g) + F_A and, about B, the moment
   M_R + tau_i e3 = I_aG theta_i-ddot e3 + c_a u_i x m_a (a_G - g) + a u_i x F_A; its axial
   component is the actuator torque tau_i, the other two are what the bearing carries
   (I_aG = I_a - m_a c_a^2; e3 is taken as a principal axis of the link: the model gives only
   I_a, as the Exudyn model's diag(J, J, I_aG) does).
4. **Piston** (moves with M, prismatic along e3 on the base): the base applies
   F_b = m_z (a_M - g) + F_M, whose e3 component is F_z and whose e1, e2 components the guide
   carries, and the moment about B, M_P = (M - B) x F_b = z e3 x F_b (M is z above B; the
   moment about e3 is 0: no S joint passes one).
5. **Y carriage** (the base, at B, translating): the X carriage's rails and the Y actuator apply
   F_XY = m_y (a_Y - g) + sum F_R,i + F_b (F_y its e2 component, the rails carry e1, e3) and
   the moment about B M_XY = sum (M_R,i + tau_i e3) + M_P.
6. **X carriage**: the ground's rails and the X actuator apply F_GX = m_x (a_X - g) + F_XY
   (F_x its e1 component, the rails carry e2, e3) and M_GX = M_XY about B.  (The model gives the
   carriages and the piston as point masses; they are taken at B and M.  A rail or guide whose
   bearing blocks sit elsewhere carries the same force and the moment about B plus r x F.)

The recovered actuator forces [F_x, F_y, F_z, tau_1, tau_2, tau_3] equal Q of the Gibbs-Appell
inverse dynamics (the virtual-power identity; tests/test_loads.py checks it), so Q is an output
here, not an input: every reaction is determined by the motion.

**The spin of the middle links.**  An S-S link has an idle spin about its own axis n_i.  The
model sets it to zero (eq. 12, omega_i = n_i x (B_i-dot - A_i-dot) / l): both joint forces and
gravity act on the axis (the centre of mass lies on it), so they exert no moment about n_i,
and with the axisymmetric inertia Euler's equation about n_i reads I_la d(omega . n)/dt = 0: a
link that starts without spin keeps none, exactly (the Exudyn model checks it).  So
I_G omega_i = I_lt omega_i, omega_i x I_G omega_i = 0 and tau = I_lt alpha_i: the axial
inertia I_la enters no reaction, as it enters no Q.

**Axial force.**  N_i (tension positive) at the link's centre of mass: with the mass lumped at G
the tension is F_Bl . n_i just on the B side of G and -F_A . n_i on the A side (they differ by
f . n_i); N_i is their mean, s_i + (lambda - 1/2) f . n_i.

Columns (:data:`COLUMNS`, robot-model.md "Joint loads", world frame {F}, N and N m): ``t``;
``F_A1_x`` .. ``F_A3_z`` the force on middle link i at A_i from rotary link i; ``F_B1_x`` ..
``F_B3_z`` the force on the platform (payload included) at B_i from middle link i; ``F_M_x``
.. ``F_M_z`` the force on the platform at M from the piston; ``N1`` .. ``N3``; then
(:data:`EXTRA_COLUMNS`) ``F_R1_x`` .. ``F_R1_z`` the force of rotary link i's axis bearing on
the link and ``M_R1_x``, ``M_R1_y`` its moment about B (the axial one is tau_i); ``F_P_x``,
``F_P_y`` the lateral force of the piston's guide on the piston and ``M_P_x``, ``M_P_y`` its
moment about B; ``F_Y_x``, ``F_Y_z``, ``M_Y_x`` .. ``M_Y_z`` what the Y carriage's rails (on the
X carriage) apply to it, moment about B (``M_Y_z`` holds the rotary actuators' reaction
tau_1 + tau_2 + tau_3); ``F_X_y``, ``F_X_z``, ``M_X_x`` .. ``M_X_z`` the same for the X
carriage's rails on the ground.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .backend import backend_module
from .kinematics import State, dot, solve3_transposed
from .trapezoid import Trapezoid

_XYZ = ("x", "y", "z")
#: the columns of robot-model.md "Joint loads" (after ``t``)
CONTRACT_COLUMNS = tuple(
    [f"F_A{i}_{c}" for i in (1, 2, 3) for c in _XYZ]
    + [f"F_B{i}_{c}" for i in (1, 2, 3) for c in _XYZ]
    + [f"F_M_{c}" for c in _XYZ] + ["N1", "N2", "N3"])
#: the further columns: bearings, piston guide, carriages' rails (module doc)
EXTRA_COLUMNS = tuple(
    [f"{k}_R{i}_{c}" for i in (1, 2, 3) for k, cs in (("F", _XYZ), ("M", "xy")) for c in cs]
    + ["F_P_x", "F_P_y", "M_P_x", "M_P_y"]
    + ["F_Y_x", "F_Y_z", "M_Y_x", "M_Y_y", "M_Y_z"]
    + ["F_X_y", "F_X_z", "M_X_x", "M_X_y", "M_X_z"])
#: every column of a joint-loads file
COLUMNS = ("t",) + CONTRACT_COLUMNS + EXTRA_COLUMNS
#: the value columns (without ``t``), the layout of :func:`table` and the compiled kernel
VALUES = CONTRACT_COLUMNS + EXTRA_COLUMNS
_COL = {c: k for k, c in enumerate(VALUES)}


def _cols(*names):
    return [_COL[c] for c in names]


#: the items of the summary: name -> (value columns whose Euclidean norm is the load, unit)
ITEMS = {
    **{f"A{i}": (_cols(*(f"F_A{i}_{c}" for c in _XYZ)), "N") for i in (1, 2, 3)},
    **{f"B{i}": (_cols(*(f"F_B{i}_{c}" for c in _XYZ)), "N") for i in (1, 2, 3)},
    "M": (_cols("F_M_x", "F_M_y", "F_M_z"), "N"),
    **{f"N{i}": (_cols(f"N{i}"), "N") for i in (1, 2, 3)},
    **{f"bearing{i} force": (_cols(*(f"F_R{i}_{c}" for c in _XYZ)), "N") for i in (1, 2, 3)},
    **{f"bearing{i} moment": (_cols(f"M_R{i}_x", f"M_R{i}_y"), "N m") for i in (1, 2, 3)},
    "guide force": (_cols("F_P_x", "F_P_y"), "N"),
    "guide moment": (_cols("M_P_x", "M_P_y"), "N m"),
    "Y rails force": (_cols("F_Y_x", "F_Y_z"), "N"),
    "Y rails moment": (_cols("M_Y_x", "M_Y_y", "M_Y_z"), "N m"),
    "X rails force": (_cols("F_X_y", "F_X_z"), "N"),
    "X rails moment": (_cols("M_X_x", "M_X_y", "M_X_z"), "N m"),
}


@dataclass
class Reactions:
    """Every joint reaction of a state (..., batch), world frame {F} [N, N m] (module doc).

    F_A (..., 3, 3): on middle link i at A_i from rotary link i (row i); F_B (..., 3, 3): on the
    platform at B_i from middle link i; F_M (..., 3): on the platform at M from the piston;
    N (..., 3): axial force of the middle links at G (tension positive); F_R (..., 3, 3): on
    rotary link i from its axis bearing; M_R (..., 3, 3): the base's whole moment on rotary
    link i about B (bearing moment in x, y; z = tau_i); F_b (..., 3): the base's force on the
    piston (guide in x, y; z = F_z); M_P (..., 3): its moment about B; F_XY, M_XY (..., 3): on
    the Y carriage from the X carriage (rails and actuator), moment about B; F_GX, M_GX (..., 3):
    on the X carriage from the ground.
    """

    F_A: np.ndarray
    F_B: np.ndarray
    F_M: np.ndarray
    N: np.ndarray
    F_R: np.ndarray
    M_R: np.ndarray
    F_b: np.ndarray
    M_P: np.ndarray
    F_XY: np.ndarray
    M_XY: np.ndarray
    F_GX: np.ndarray
    M_GX: np.ndarray

    @property
    def actuator_forces(self):
        """[F_x, F_y, F_z, tau_1, tau_2, tau_3] (..., 6) [N, N m] recovered from the reactions:
        the actuator components of the X, Y carriages', piston's and rotary links' wrenches."""
        return np.concatenate([self.F_GX[..., 0:1], self.F_XY[..., 1:2], self.F_b[..., 2:3],
                               self.M_R[..., 2]], axis=-1)


def reactions(p, s: State, gravity=None) -> Reactions:
    """The joint reactions (:class:`Reactions`) of a state ``s`` (:class:`pp3rss.kinematics.
    State`, batch (...)): the numpy reference of the module doc's steps 1-6.

    p : RobotParams; gravity : (3,) [m/s^2] (default ``p.gravity``).
    """
    g = p.gravity if gravity is None else np.asarray(gravity, dtype=float)
    e3 = np.array([0.0, 0.0, 1.0])
    # 1. middle links: f, tau and the particular solution F0 (s_i = 0) at B_i, on the link
    lam = p.c_l / p.l
    a_G = (1.0 - lam) * s.a_A + lam * s.a_B
    f = p.m_l * (a_G - g)
    # zero spin: I_G omega = I_lt omega (omega perpendicular to n), omega x I_G omega = 0
    nn = dot(s.n, s.alpha_l)[..., None] * s.n
    tau = p.I_lt * (s.alpha_l - nn) + p.I_la * nn          # I_G alpha (nn = 0 to round-off)
    F0 = lam * f + np.cross(tau, s.n) / p.l
    # 2. platform: s_i from the moment equation about M, then F_M
    body = p.platform_body
    c = np.einsum("...ij,j->...i", s.R, body.com)
    a_P = s.a_M + np.cross(s.Omega_dot, c) + np.cross(s.Omega, np.cross(s.Omega, c))
    f_P = body.mass * (a_P - g)
    I = np.einsum("...ij,jk,...lk->...il", s.R, body.inertia, s.R)
    tau_P = (np.einsum("...ij,...j->...i", I, s.Omega_dot)
             + np.cross(s.Omega, np.einsum("...ij,...j->...i", I, s.Omega)))
    F_Omega = np.cross(c, f_P) + tau_P + np.cross(s.P, F0).sum(axis=-2)
    s_ax = -solve3_transposed(s.W, F_Omega)                # W^T s = -F_Omega
    F_Bl = F0 + s_ax[..., None] * s.n                      # on the link at B_i
    F_A = f - F_Bl
    F_B = -F_Bl
    F_M = f_P - F_B.sum(axis=-2)
    N = 0.5 * (dot(F_Bl, s.n) - dot(F_A, s.n))
    # 3. rotary links
    thd, thdd = s.qd[..., 3:6], s.qdd[..., 3:6]
    a_base = np.zeros(s.Omega.shape)
    a_base[..., 0:2] = s.qdd[..., 0:2]
    a_Ga = (a_base[..., None, :] + p.c_a * thdd[..., None] * s.t
            - p.c_a * (thd ** 2)[..., None] * s.u)
    f_a = p.m_a * (a_Ga - g)
    F_R = f_a + F_A
    M_R = ((p.I_a - p.m_a * p.c_a ** 2) * thdd[..., None] * e3
           + np.cross(p.c_a * s.u, f_a) + np.cross(p.a * s.u, F_A))
    # 4. piston
    F_b = p.m_z * (s.a_M - g) + F_M
    M_P = np.cross(s.q[..., 2:3] * e3, F_b)
    # 5., 6. carriages (point masses at B)
    a_Y = a_base
    F_XY = p.m_y * (a_Y - g) + F_R.sum(axis=-2) + F_b
    M_XY = M_R.sum(axis=-2) + M_P
    a_X = np.zeros(s.Omega.shape)
    a_X[..., 0] = s.qdd[..., 0]
    F_GX = p.m_x * (a_X - g) + F_XY
    return Reactions(F_A, F_B, F_M, N, F_R, M_R, F_b, M_P, F_XY, M_XY, F_GX, M_XY.copy())


def table(r: Reactions):
    """The value columns (..., len(VALUES)) of :data:`VALUES` from :class:`Reactions`."""
    sh = r.F_M.shape[:-1]
    flat = lambda x: x.reshape(sh + (-1,))      # noqa: E731
    parts = [flat(r.F_A), flat(r.F_B), r.F_M, r.N]
    for i in range(3):
        parts += [r.F_R[..., i, :], r.M_R[..., i, 0:2]]
    parts += [r.F_b[..., 0:2], r.M_P[..., 0:2], r.F_XY[..., 0:1], r.F_XY[..., 2:3], r.M_XY,
              r.F_GX[..., 1:3], r.M_GX]
    return np.concatenate(parts, axis=-1)


def joint_loads(robot, motion, backend=None):
    """Joint loads (N, len(VALUES)) [N, N m] along a motion (:class:`pp3rss.trajectory.Motion`,
    N samples), in the columns :data:`VALUES`, and the recovered actuator forces Q (N, 6).

    The compiled kernel (:func:`pp3rss.fast.loads.batch`) where numba is present (``backend``
    as :meth:`pp3rss.robot.Robot.inverse_dynamics`); a sample it flags (unreachable, within the
    robot's singularity tolerance, not finite) goes through the numpy reference
    (:func:`reactions` of :meth:`pp3rss.robot.Robot.state`), which raises the located error.
    """
    fast = backend_module(robot.backend if backend is None else backend)
    if fast is not None:
        from .fast import loads as kernel
        out = kernel.joint_loads(robot.params, motion.pose, motion.pose_dot, motion.pose_ddot,
                                 tol=robot.singularity_tol)
        if out is not None:
            return out
    s = robot.state(motion.pose, motion.pose_dot, motion.pose_ddot, time=motion.t)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        r = reactions(robot.params, s)
    return table(r), r.actuator_forces


# --- summary: peaks and RMS per item ---------------------------------------------------------------

class LoadsAccumulator:
    """Peak and RMS of each item's load magnitude (:data:`ITEMS`: the Euclidean norm of its
    columns; |N_i| for the axial forces) over a motion fed in consecutive pieces
    (:meth:`update`), each peak with its time; RMS by the trapezoidal rule in time."""

    def __init__(self):
        self.peak = {k: (-1.0, None) for k in ITEMS}
        self.sq = Trapezoid(len(ITEMS))
        self.n = 0
        self.first = None

    def update(self, t, values):
        """Add a piece: t (n,) [s], values (n, len(VALUES))."""
        t = np.asarray(t, dtype=float)
        mags = np.stack([np.linalg.norm(values[:, cols], axis=1)
                         for cols, _ in ITEMS.values()], axis=1)
        for j, k in enumerate(ITEMS):
            i = int(np.argmax(mags[:, j]))
            if mags[i, j] > self.peak[k][0]:
                self.peak[k] = (float(mags[i, j]), float(t[i]))
        self.sq.add(t, mags ** 2)
        if self.first is None and t.size:
            self.first = mags[0]
        self.n += t.size

    def result(self):
        """{"samples", "peak": {item: {"value", "t", "unit"}}, "rms": {item: {"value",
        "unit"}}} (N, N m; t [s])."""
        rms = self.sq.rms() if self.n > 1 else self.first
        return {"samples": self.n,
                "peak": {k: {"value": v, "t": tt, "unit": ITEMS[k][1]}
                         for k, (v, tt) in self.peak.items()},
                "rms": {k: {"value": float(x), "unit": ITEMS[k][1]}
                        for k, x in zip(ITEMS, rms)}}


def summary_table(name, s):
    """Readable text of a summary (:meth:`LoadsAccumulator.result`): per item the peak with its
    time and the RMS."""
    lines = [f"{name}: {s['samples']} samples; joint loads (peak |load| at time t, RMS):"]
    for k, v in s["peak"].items():
        u = v["unit"]
        lines.append(f"  {k:16s} peak {v['value']:12.5g} {u:3s} (t = {v['t']:.6g} s)   "
                     f"RMS {s['rms'][k]['value']:12.5g} {u}")
    return "\n".join(lines)


# --- ratings and usage --------------------------------------------------------------------------

#: the joint-load ratings of ``[limits.joints]`` (robot-model.md) and the items each rates
RATED = {"load_A": ("A1", "A2", "A3"), "load_B": ("B1", "B2", "B3"), "load_M": ("M",)}


def ratings(p):
    """The joint-load ratings {limit: rating [N]} the robot file gives (``[limits.joints]``
    load_A, load_B, load_M; absent ones left out)."""
    jt = p.limits.joints
    return {k: float(getattr(jt, k)) for k in RATED if getattr(jt, k, None) is not None}


def usage(summary, rates):
    """Rows {"limit", "item", "value" [N], "rating" [N], "used" (fraction), "t" [s]} of each
    rated joint: its peak load (``summary``: :meth:`LoadsAccumulator.result`) against its
    rating (``rates``: :func:`ratings`); used > 1 is a violation."""
    rows = []
    for limit, rating in rates.items():
        for item in RATED[limit]:
            pk = summary["peak"][item]
            rows.append({"limit": limit, "item": item, "value": pk["value"], "rating": rating,
                         "used": pk["value"] / rating, "t": pk["t"]})
    return rows


def usage_table(rows):
    """Readable text of :func:`usage` rows; violations marked."""
    lines = ["joint-load ratings (peak |F| against [limits.joints]):"]
    for r in rows:
        mark = "  EXCEEDED" if r["used"] > 1.0 else ""
        lines.append(f"  {r['limit']:7s} {r['item']:3s} peak {r['value']:10.5g} N of "
                     f"{r['rating']:.5g} N ({100 * r['used']:.1f} %) at t = {r['t']:.6g} s"
                     f"{mark}")
    return "\n".join(lines)


def violations(rows):
    """The :func:`usage` rows whose rating is exceeded (used > 1), each as one line naming the
    limit, the joint, the peak value and its time."""
    return [f"{r['limit']} {r['item']}: peak |F| {r['value']:.5g} N at t = {r['t']:.6g} s "
            f"exceeds the rating {r['rating']:.5g} N ({100 * r['used']:.1f} %)"
            for r in rows if r["used"] > 1.0]


def rated_summary(robot, summary):
    """{"usage": :func:`usage` rows, "violations": :func:`violations`} of a summary against
    the robot's ratings (:func:`ratings`; empty lists when it gives none)."""
    rows = usage(summary, ratings(robot.params))
    return {"usage": rows, "violations": violations(rows)}
