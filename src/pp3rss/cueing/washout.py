"""Classical washout (Reid & Nahon 1985; Nahon & Reid 1990), done for this robot.

Input: a vehicle motion (specific force f and angular velocity omega at the head, body frame).
Output: a platform motion (pose, Euler-angle rates and accelerations) whose rates and
accelerations are the exact derivatives of its poses: every channel is a state-space system
whose outputs are a signal and its first two derivatives (:mod:`pp3rss.cueing.lti`), simulated
exactly for the piecewise-linear input; the one nonlinear element (the tilt rate limiter) is an
ODE integrated with RK4 whose derivatives are known in closed form.

Channels (s the Laplace variable; a ^ marks a scaled and limited cue):

1. Scaling and limiting, per body axis, of the deviation from rest:
   ``f^ = clip(k_f (f - (0, 0, 9.81)), +-L_f)``, ``omega^ = clip(k_w omega, +-L_w)``; then the
   adaptive gains gamma_c(t) of :func:`pp3rss.cueing.cue`, one per channel c of
   :data:`CHANNELS` (1 unless the feasibility loop lowered them), each on the input of the
   channel that drives the platform DOF c:

   ====== ==============================================================================
   x y z  the translational high pass of world axis x, y, z (its input a_I, step 5)
   roll   the tilt coordination of f^_y and the rotational high pass of omega^_x
   pitch  the tilt coordination of f^_x and the rotational high pass of omega^_y
   yaw    the yaw channel (omega^_z)
   ====== ==============================================================================

   so that a translational limit cuts the translational cue of its axis and leaves the tilt
   and the yaw alone, and so on (:mod:`pp3rss.cueing.channels` decides which channels a
   violated limit cuts).  A gain multiplies the scaled and limited cue (after the clip, so
   that every cut acts at once).
2. Yaw: ``psi = omega^_z / (s (tau s + 1))`` (follows the vehicle: unlimited yaw), or with
   ``yaw.washout`` the rotational high pass below.  tau is the rate prefilter.
3. Rotational high pass on roll and pitch rates: ``phi_hp = s / ((s^2 + 2 zeta w s + w^2)
   (tau s + 1)) omega^_x`` and likewise theta_hp from omega^_y (body rates taken as Euler
   rates: the small-angle form of Reid & Nahon's T_s; the felt angular velocity of the
   metrics is the exact one).
4. Tilt coordination: ``f_lp = w^2 / (s^2 + 2 zeta w s + w^2) f^_{x,y}``; target angles from
   the platform frame's view of gravity, ``f_x = -g sin(theta)``, ``f_y = g cos(theta)
   sin(phi)`` (R = Rz Ry Rx): ``theta_d = -asin(f_lp,x / g)``, ``phi_d = asin(f_lp,y / (g
   cos theta_d))``, limited to the angle limit by a C2 soft limit (:func:`soft_limit`: the
   identity up to 80 % of it), and, given a workspace, on each side to 0.8 of its roll and
   pitch range about home and, turning about the head (step 6), to the angle whose shift of M,
   h_z sin(angle), is half the XY range on that side (a rig that can hardly roll one way gets
   no tilt cue that way, rather than a gain cut of the whole drive); then the smooth rate
   limiter

       theta_t' = r tanh((theta_d - theta_t) / (r tau_t)),
       theta_t'' = sech^2((theta_d - theta_t) / (r tau_t)) (theta_d' - theta_t') / tau_t,

   a first-order approach with time constant tau_t whose rate never exceeds r (default
   3 deg/s, below the rotation threshold).  RK4 with steps <= ``tilt.substep`` on the exact
   low-pass solution (evaluated at the RK stages by the same exact discretisation).
5. Translational washout in the world frame {F}: the head acceleration that would give the
   scaled cue on the tilted platform, ``a_I = R f^ + g`` with ``f^ = R_home^T (-g) + cue`` (the
   platform's rest specific force plus the cue, ungained, so that rest gives exactly zero, and
   so does any yaw of a tilted home pose), times the gains gamma_x, gamma_y, gamma_z of the
   world axes, through the third-order high pass per axis
   ``p_h = s / ((s^2 + 2 zeta w s + w^2)(s + w_b)) gamma a_I``: position, velocity and
   acceleration of the head's displacement.
6. Centre of rotation ``centre = "head"``: roll and pitch turn about the head (no linear cue
   from tilting), yaw about the vertical through M (so that unlimited yaw, following the
   vehicle, never drags the XY table round a circle when the home pose is tilted or the head
   is off the axis): with w = Rz(psi - psi_home) R_home h, the head's offset once yawed,
   ``M = home + p_h - (R h - w)``; velocity and acceleration by rigid-body kinematics,
   ``v_M = v_h - (Omega x R h - psi' e3 x w)``, ``a_M = a_h - (Omega' x R h + Omega x (Omega
   x R h) - psi'' e3 x w - psi'^2 e3 x (e3 x w))``.  With ``centre = "platform"`` the
   translational channel moves M.

Rest (f = (0, 0, 9.81), omega = 0) gives exactly the home pose with zero rates from the first
sample: every filter starts in its rest state and sees exact zeros.
"""
from __future__ import annotations

import numpy as np

from ..errors import Pp3rssError
from ..names import DOF_NAMES
from ..rotation import omega_from_euler_rates, rotation_matrix
from ..trajectory import Motion
from . import lti


def robot_gravity(robot):
    """|g| [m/s^2] of a robot whose gravity points along -z; anything else is an error."""
    g = np.asarray(robot.params.gravity, dtype=float)
    if not (g[2] < 0 and np.hypot(g[0], g[1]) <= 1e-12 * abs(g[2])):
        raise Pp3rssError(f"{robot.params.source}: motion cueing needs gravity along -z "
                          f"(tilt coordination), got {g.tolist()}")
    return float(-g[2])


#: the channels of the classical washout, each named by the platform DOF it drives (step 1)
CHANNELS = DOF_NAMES


def channel_gains(gain, n):
    """The adaptive gains as an (n, 6) array over :data:`CHANNELS`: from None (all 1), an (n,)
    gain common to every channel, or an (n, 6) array."""
    if gain is None:
        return np.ones((n, 6))
    gain = np.asarray(gain, dtype=float)
    if gain.ndim == 1:
        gain = gain[:, None]
    return np.broadcast_to(gain, (n, 6))


def scaled_cues(vehicle, cfg, gain=None):
    """(f^ cue (N, 3), omega^ (N, 3)) after scaling and limiting, times the adaptive gains
    (step 1): f^_x by the pitch channel's (its tilt), f^_y by the roll channel's, f^_z by the z
    channel's; omega^ by the roll, pitch and yaw channels'.  gain : None, (N,) or (N, 6) over
    :data:`CHANNELS`.  (The translational channels take the ungained f^ and apply their gains
    in the world frame: :func:`classical`.)"""
    G = channel_gains(gain, vehicle.t.size)
    f = np.clip(vehicle.cue * cfg["scale"]["f"], -cfg["limit"]["f"], cfg["limit"]["f"])
    w = np.clip(vehicle.omega * cfg["scale"]["omega"], -cfg["limit"]["omega"],
                cfg["limit"]["omega"])
    return f * G[:, [4, 3, 2]], w * G[:, 3:6]


def yaw_channel(t, omega_z, cfg):
    """(psi, psi_dot, psi_ddot) (N, 3) from the scaled yaw rate (step 2)."""
    tau = cfg["rotational"]["prefilter"]
    if cfg["yaw"]["washout"]:
        sys = lti.rotational_highpass(cfg["yaw"]["omega"], cfg["yaw"]["zeta"], tau)
    else:
        sys = lti.integrator_lowpass(tau)
    return lti.simulate(sys, t, omega_z)


#: part of a workspace's roll and pitch range (each side) the tilt coordination may use
TILT_RANGE_FRACTION = 0.8
#: part of the XY range (each side) the tilt coordination may use when turning about the head
TILT_STROKE_FRACTION = 0.5


def tilt_channel(t, f_cue, g, cfg, workspace=None):
    """Tilt coordination (step 4): (roll, pitch) angles, rates, accelerations, each (N, 2),
    from the scaled specific-force cue f_cue (N, 3).  workspace : optional
    :class:`~pp3rss.cueing.workspace.Workspace` whose roll and pitch ranges (each side, times
    :data:`TILT_RANGE_FRACTION`) further limit the target angles."""
    tc = cfg["tilt"]
    r, tau_t, lim = tc["rate_limit"], tc["tracking"], tc["angle_limit"]
    lim = (np.full(2, lim), np.full(2, lim))           # (below, above) for (roll, pitch)
    if workspace is not None:
        k = TILT_RANGE_FRACTION
        lim = (np.minimum(lim[0], -k * workspace.lower[3:5]),
               np.minimum(lim[1], k * workspace.upper[3:5]))
        hz = float(cfg[""]["head"][2])
        if cfg[""]["centre"] == "head" and hz > 0:
            # turning about the head moves M by -(omega x h): roll phi shifts M_y by
            # +h_z sin(phi), pitch theta shifts M_x by -h_z sin(theta); give the tilt at most
            # TILT_STROKE_FRACTION of the XY range on that side
            def ang(d):
                return np.arcsin(np.clip(TILT_STROKE_FRACTION * np.abs(d) / hz, 0.0, 1.0))
            lo, hi = workspace.lower, workspace.upper
            lim = (np.minimum(lim[0], [ang(lo[1]), ang(hi[0])]),
                   np.minimum(lim[1], [ang(hi[1]), ang(lo[0])]))
    h = np.diff(t)
    n_rk = np.maximum(1, np.ceil(h / tc["substep"] - 1e-9).astype(int))
    lp = lti.lowpass2(tc["omega"], tc["zeta"])
    # exact low pass at every RK stage time: 2 n_rk parts per sample interval
    tf, _, yx, index = lti.simulate_fine(lp, t, f_cue[:, 0], 2 * n_rk)
    _, _, yy, _ = lti.simulate_fine(lp, t, f_cue[:, 1], 2 * n_rk)
    target, target_dot = _target_angles(yx, yy, g, lim)
    # RK4 on theta' = r tanh((theta_d(t) - theta) / (r tau_t)), steps between fine points 2i, 2i+2
    from ._loops import compiled
    c = 1.0 / (r * tau_t)
    n = (tf.size - 1) // 2
    ang = np.zeros((n + 1, 2))
    compiled()[1](np.ascontiguousarray(target), np.ascontiguousarray(tf[2::2] - tf[:-2:2]),
                  float(r), float(c), ang)
    a = ang[index // 2]
    e = target[index] - a
    rate = r * np.tanh(c * e)
    acc = (1.0 - np.tanh(c * e) ** 2) * (target_dot[index] - rate) / tau_t
    return a, rate, acc, target[index]


def _target_angles(yx, yy, g, lim):
    """(phi_d, theta_d) (M, 2) and their time derivatives from the low-passed cue and its rate
    (yx, yy: (M, 2) columns value, derivative); lim = (below, above) limits, each (2,) for
    (roll, pitch)."""
    u = np.clip(yx[:, 0] / g, -0.999, 0.999)
    ud = yx[:, 1] / g
    theta = -np.arcsin(u)
    theta_d = -ud / np.sqrt(1 - u ** 2)
    ct, st = np.cos(theta), np.sin(theta)
    w = np.clip(yy[:, 0] / (g * ct), -0.999, 0.999)
    wd = yy[:, 1] / (g * ct) + yy[:, 0] * st * theta_d / (g * ct ** 2)
    phi = np.arcsin(w)
    phi_d = wd / np.sqrt(1 - w ** 2)
    ang = np.stack([phi, theta], axis=-1)
    rate = np.stack([phi_d, theta_d], axis=-1)
    val, slope = soft_limit(ang, lim[0], upper=lim[1])
    return val, slope * rate


def soft_limit(x, limit, knee=0.8, upper=None):
    """Identity up to knee * limit, then a + b tanh((|x| - a) / b) towards the limit
    (a = knee limit, b = limit - a): twice continuously differentiable, so the tilt's
    acceleration stays continuous when the target saturates.  ``upper`` : a different limit
    for x > 0 (``limit`` then holds for x < 0); a zero limit gives 0.  Returns (value,
    derivative); limits broadcast against x."""
    limit = np.broadcast_to(np.asarray(limit, dtype=float), np.shape(x))
    if upper is not None:
        limit = np.where(np.asarray(x) > 0, np.asarray(upper, dtype=float), limit)
    a = knee * limit
    b = limit - a
    live = b > 0
    bs = np.where(live, b, 1.0)
    ax = np.abs(x)
    th = np.tanh((ax - a) / bs)
    over = ax > a
    return (np.where(over, np.sign(x) * (a + b * th), x),
            np.where(over, np.where(live, 1.0 - th ** 2, 0.0), 1.0))


def platform_state(home, head, centre, head_state, euler_state):
    """The platform's pose, rate and acceleration (each (..., 6)) from the translational
    channels' head displacement ``head_state`` = (p_h, v_h, a_h) and the rotational channels'
    Euler-angle deviation ``euler_state`` = (d_eta, d_eta_dot, d_eta_ddot), each (..., 3) in
    the world frame and about home (step 6): with ``centre`` "head" roll and pitch turn about
    the head, yaw about the vertical through M; with "platform" the head displacement moves M.
    home : (6,); head : (3,) the head in {M} [m]."""
    p_h, v_h, a_h = (np.asarray(x, dtype=float) for x in head_state)
    d_eta, d_eta_dot, d_eta_ddot = (np.asarray(x, dtype=float) for x in euler_state)
    home = np.asarray(home, dtype=float)
    eta = home[3:6] + d_eta
    if centre == "head":
        R = rotation_matrix(eta)
        Omega, Omega_dot = omega_from_euler_rates(eta, d_eta_dot, d_eta_ddot)
        r = R @ head
        e3 = np.array([0.0, 0.0, 1.0])
        yaw_only = np.zeros_like(d_eta)
        yaw_only[..., 2] = d_eta[..., 2]
        w = rotation_matrix(yaw_only) @ (rotation_matrix(home[3:6]) @ head)
        psi_d, psi_dd = d_eta_dot[..., 2:3], d_eta_ddot[..., 2:3]
        e3w = np.cross(e3, w)
        p_M = home[:3] + p_h - (r - w)
        v_M = v_h - (np.cross(Omega, r) - psi_d * e3w)
        a_M = a_h - (np.cross(Omega_dot, r) + np.cross(Omega, np.cross(Omega, r))
                     - psi_dd * e3w - psi_d ** 2 * np.cross(e3, e3w))
    else:
        p_M, v_M, a_M = home[:3] + p_h, v_h, a_h
    return (np.concatenate([p_M, eta], axis=-1), np.concatenate([v_M, d_eta_dot], axis=-1),
            np.concatenate([a_M, d_eta_ddot], axis=-1))


def yaw_frame_to_world(state, psi, psi_dot, psi_ddot):
    """(p, v, a) (N, 3) in the world frame of a point whose (p_Y, v_Y, a_Y) (N, 3) are given
    in the frame Rz(psi) turning about z (psi, psi_dot, psi_ddot (N,)):
    p = Rz p_Y, v = Rz (v_Y + psi' e3 x p_Y), a = Rz (a_Y + 2 psi' e3 x v_Y + psi'' e3 x p_Y
    - psi'^2 (p_Y,x, p_Y,y, 0))."""
    p, v, a = (np.asarray(x, dtype=float) for x in state)
    w, wd = psi_dot[:, None], psi_ddot[:, None]

    def ez(x):                      # e3 x x
        return np.stack([-x[:, 1], x[:, 0], np.zeros(x.shape[0])], axis=-1)
    flat = np.concatenate([p[:, :2], np.zeros((p.shape[0], 1))], axis=-1)
    v_r = v + w * ez(p)
    a_r = a + 2.0 * w * ez(v) + wd * ez(p) - w ** 2 * flat
    c, s = np.cos(psi), np.sin(psi)

    def rot(x):
        return np.stack([c * x[:, 0] - s * x[:, 1], s * x[:, 0] + c * x[:, 1], x[:, 2]],
                        axis=-1)
    return rot(p), rot(v_r), rot(a_r)


def classical(vehicle, robot, cfg, gain=None, workspace=None):
    """Classical washout of ``vehicle`` for ``robot`` (see the module docstring).

    vehicle : :class:`~pp3rss.cueing.vehicle.VehicleMotion`; cfg : configuration
    (:mod:`pp3rss.cueing.config`); gain : adaptive input gains, None (1), (N,) common to every
    channel or (N, 6) per channel of :data:`CHANNELS`; workspace : optional
    :class:`~pp3rss.cueing.workspace.Workspace` limiting the tilt targets.
    Returns (Motion at the vehicle's sample times, dict of channel signals; its "parts" =
    ((p_h, v_h, a_h), (d_eta, d_eta_dot, d_eta_ddot)), each (N, 3): the translational
    channels' head displacement and the rotational channels' Euler-angle deviation, from
    which, with "assembly" = (home, head, centre), :func:`platform_state` makes the motion).
    """
    t = vehicle.t
    g_vec = np.asarray(robot.params.gravity, dtype=float)
    g = robot_gravity(robot)
    home = np.asarray(robot.home, dtype=float)
    head = cfg[""]["head"]
    tau = cfg["rotational"]["prefilter"]
    G = channel_gains(gain, t.size)
    f_cue, w_cue = scaled_cues(vehicle, cfg, G)       # the tilt's and the rotations' inputs
    f_lin = scaled_cues(vehicle, cfg)[0]              # the translational channels' (ungained)

    yaw = yaw_channel(t, w_cue[:, 2], cfg)
    hp = [lti.simulate(lti.rotational_highpass(cfg["rotational"]["omega"][j],
                                               cfg["rotational"]["zeta"][j], tau), t,
                       w_cue[:, j]) for j in range(2)]
    tilt, tilt_rate, tilt_acc, tilt_target = tilt_channel(t, f_cue, g, cfg, workspace)

    d_eta = np.stack([hp[0][:, 0] + tilt[:, 0], hp[1][:, 0] + tilt[:, 1], yaw[:, 0]], axis=-1)
    d_eta_dot = np.stack([hp[0][:, 1] + tilt_rate[:, 0], hp[1][:, 1] + tilt_rate[:, 1],
                          yaw[:, 1]], axis=-1)
    d_eta_ddot = np.stack([hp[0][:, 2] + tilt_acc[:, 0], hp[1][:, 2] + tilt_acc[:, 1],
                           yaw[:, 2]], axis=-1)
    R = rotation_matrix(home[3:6] + d_eta)
    R_home = rotation_matrix(home[3:6])

    # the platform's own rest specific force R_home^T (-g) plus the cue: at rest, at any yaw,
    # a_I = R R_home^T (-g) + g = 0 (R = Rz(dpsi) R_home), also for a tilted home pose
    # a_I = R (f_rest + cue) + g - (R_home f_rest + g), f_rest = R_home^T (-g): the rest value
    # (zero up to round-off) subtracted by the same operation, so that rest gives exact zeros
    f_rest = np.broadcast_to(R_home.T @ (-g_vec), f_cue.shape)
    R_rest = np.broadcast_to(R_home, R.shape)
    a_I = (np.einsum("nij,nj->ni", R, f_lin) + np.einsum("nij,nj->ni", R, f_rest)
           - np.einsum("nij,nj->ni", R_rest, f_rest))
    a_I = a_I * G[:, :3]                              # the gains of the world axes x, y, z
    tr = cfg["translational"]
    yawed = tr["frame"] == "yaw"
    if yawed:
        # filter in the frame that turns with the platform's yaw (psi about home), so that a
        # sustained force in the platform's frame (cornering) washes out there instead of
        # rotating in the world frame at the yaw rate
        c, s = np.cos(d_eta[:, 2]), np.sin(d_eta[:, 2])
        a_I = np.stack([c * a_I[:, 0] + s * a_I[:, 1], -s * a_I[:, 0] + c * a_I[:, 1],
                        a_I[:, 2]], axis=-1)
    ph = [lti.simulate(lti.translational_highpass(tr["omega"][i], tr["zeta"][i],
                                                  tr["omega_b"][i]), t, a_I[:, i])
          for i in range(3)]
    p_h = np.stack([ph[i][:, 0] for i in range(3)], axis=-1)
    v_h = np.stack([ph[i][:, 1] for i in range(3)], axis=-1)
    a_h = np.stack([ph[i][:, 2] for i in range(3)], axis=-1)
    if yawed:
        p_h, v_h, a_h = yaw_frame_to_world((p_h, v_h, a_h), d_eta[:, 2], d_eta_dot[:, 2],
                                           d_eta_ddot[:, 2])

    pose, rate, acc = platform_state(home, head, cfg[""]["centre"], (p_h, v_h, a_h),
                                     (d_eta, d_eta_dot, d_eta_ddot))
    motion = Motion(t, pose, rate, acc,
                    name=f"{vehicle.name} (classical washout)" if vehicle.name else "classical",
                    source=vehicle.source)
    channels = {"tilt": tilt, "tilt_rate": tilt_rate, "tilt_target": tilt_target,
                "roll_hp": hp[0][:, 0], "pitch_hp": hp[1][:, 0], "head_displacement": p_h,
                "f_cue": f_cue, "omega_cue": w_cue, "gain": np.array(G),
                "parts": ((p_h, v_h, a_h), (d_eta, d_eta_dot, d_eta_ddot)),
                "assembly": (home, head, cfg[""]["centre"])}
    return motion, channels
