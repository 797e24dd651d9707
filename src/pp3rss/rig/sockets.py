"""Socket axes of the S joints: the axes that centre each cone at home, and the cone use of
motions with the robot file's axes and with those (``pp3rss sockets``).

robot-model.md ("Limits"): ``cone_A`` bounds the angle between n_i and ``socket_axis_A`` (in
the rotary link's frame (u_i, t_i, e3)), ``cone_B`` the angle between -n_i and
``socket_axis_B`` (in leg i's platform frame (v'_i, e3 x v'_i, e3), turned by R); one axis of
each kind serves the three legs.  The defaults (e3 and -e3) suit the paper's proportions; on
another geometry the links at home may lie outside them, and the robot file's home check
refuses it.  :func:`home_socket_axes` gives the axes along the links at home (the sweep's
``sockets = "home"`` uses the same), :func:`socket_report` the cone use (largest angle / cone,
and when) of motions with both.

The angles are those of :func:`pp3rss.admissibility.evaluate` (the one predicate): a cone the
file does not give is evaluated as pi (every angle within it) to measure the angle, and its
use is then None.  Samples where a leg cannot close have no configuration and are left out.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..names import LEG_ITEMS

#: the cone limits the socket axes move (cone_M is the platform tilt: no socket axis)
SOCKET_CONES = ("cone_A", "cone_B")


def home_socket_axes(p):
    """The S-joint socket axes along the middle links at the home pose (socket_axis_A (3,) in
    the rotary link's frame (u_i, t_i, e3), socket_axis_B (3,) in leg i's platform frame
    (v'_i, e3 x v'_i, e3) turned by R; robot-model.md, "Limits"), so that the home pose sits
    in the middle of every cone: at A_i the direction n_i, at B_i the direction -n_i (eq. 3).
    One axis serves all three legs: the normalised mean over the legs (exact for a symmetric
    design at a level home, where the three are equal).  Raises UnreachableError (a
    Pp3rssError) if the home is unreachable."""
    from ..kinematics import inverse_kinematics, leg_frames
    q = inverse_kinematics(p, p.home)
    R, _, u, t, n = leg_frames(p, p.home, q[3:6])
    e3 = np.array([0.0, 0.0, 1.0])
    a = np.stack([np.array([n[i] @ u[i], n[i] @ t[i], n[i] @ e3]) for i in range(3)])
    v = p.v_prime
    w = np.cross(e3, v)
    b = np.stack([np.array([v[i] @ (R.T @ -n[i]), w[i] @ (R.T @ -n[i]), e3 @ (R.T @ -n[i])])
                  for i in range(3)])
    sa, sb = a.mean(axis=0), b.mean(axis=0)
    return sa / np.linalg.norm(sa), sb / np.linalg.norm(sb)


def centre_sockets(mapping, p):
    """Set ``limits.joints.socket_axis_A`` / ``_B`` of a robot file's mapping to
    :func:`home_socket_axes` of its parameters ``p`` (the sweep's ``sockets = "home"``); a
    home that is unreachable leaves them as they are (the robot file's check then reports
    it)."""
    from ..errors import UnreachableError
    try:
        sa, sb = home_socket_axes(p)
    except UnreachableError:
        return
    joints = mapping.setdefault("limits", {}).setdefault("joints", {})
    joints["socket_axis_A"] = [float(x) for x in sa]
    joints["socket_axis_B"] = [float(x) for x in sb]


def _with_joints(p, **keys):
    """``p`` with some [limits.joints] keys set (the home limits not checked)."""
    from ..params import from_mapping
    mapping = p.to_mapping()
    mapping.setdefault("limits", {}).setdefault("joints", {}).update(keys)
    return from_mapping(mapping, source=p.source, check_home=False)


def cone_angles(p, pose, tol=None):
    """The angles [rad] of the socket cones at poses (N, 6): {(cone, leg): (N,)} for cone_A and
    cone_B of legs 1..3 with the socket axes of ``p``, NaN where a leg cannot close; the
    angle whether or not the file gives the cone (an absent one is evaluated as pi)."""
    from ..admissibility import evaluate
    from ..kinematics import SINGULARITY_TOL
    jt = p.limits.joints
    wide = {c: float(np.pi) for c in SOCKET_CONES if jt[c] is None}
    q = _with_joints(p, **wide) if wide else p
    ev = evaluate(q, np.atleast_2d(np.asarray(pose, dtype=float)),
                  tol=SINGULARITY_TOL if tol is None else tol)
    closed = ev.reachable.all(axis=-1)
    return {(c, leg): np.where(closed, ev.value[:, ev.column(c, leg)], np.nan)
            for c in SOCKET_CONES for leg in LEG_ITEMS}


@dataclass
class SocketReport:
    """What :func:`socket_report` found.

    robot : the robot file; current, proposed : {"socket_axis_A": (3,), "socket_axis_B": (3,)}
    (the file's, and :func:`home_socket_axes`); cones : {"cone_A": rad or None, "cone_B": ...};
    home : {(cone, leg): (current angle, proposed angle)} [rad] at the home pose; motions : list
    of {"motion", "limit", "item", "current": use, "proposed": use} with use = {"angle" (the
    largest [rad]), "t" [s], "used" (angle / cone, None without the cone)}."""

    robot: str
    current: dict
    proposed: dict
    cones: dict
    home: dict
    motions: list = field(default_factory=list)

    def toml(self):
        """The proposed axes in the robot file's syntax, to paste into its [limits.joints]."""
        def vec(v):
            return "[" + ", ".join(f"{float(x):.12g}" for x in v) + "]"
        return ("[limits.joints]\n"
                f"socket_axis_A = {vec(self.proposed['socket_axis_A'])}\n"
                f"socket_axis_B = {vec(self.proposed['socket_axis_B'])}")

    def to_dict(self):
        lst = lambda v: [float(x) for x in v]              # noqa: E731
        return {"robot": self.robot,
                "current": {k: lst(v) for k, v in self.current.items()},
                "proposed": {k: lst(v) for k, v in self.proposed.items()},
                "cones": self.cones,
                "home": [{"limit": c, "item": leg, "current": a, "proposed": b}
                         for (c, leg), (a, b) in self.home.items()],
                "motions": self.motions}

    def table(self):
        """The report as text: the TOML to paste, the home angles, the motions' cone use."""
        lines = [f"socket axes that centre the cones at home ({self.robot}); to paste into "
                 "the robot file:", "", self.toml(), ""]
        cones = ", ".join(f"{c} {'not given' if v is None else f'{v:.6g} rad'}"
                          for c, v in self.cones.items())
        lines.append(f"angles at home [rad], the file's axes -> the proposed ({cones}):")
        for c in SOCKET_CONES:
            lines.append(f"  {c}  " + "  ".join(f"{leg} {a:.4g} -> {b:.4g}"
                                             for (cc, leg), (a, b) in self.home.items()
                                             if cc == c))
        if self.motions:
            lines += ["", "cone use of the motions (largest angle / cone, angle [rad], at t "
                      "[s]): the file's axes | the proposed"]

            def use(u):
                if u["angle"] is None:
                    return f"{'(no configuration)':>30s}"
                used = "-" if u["used"] is None else f"{u['used']:.4g}"
                return f"{used:>10s}{u['angle']:>10.4g}{u['t']:>10.6g}"
            cols = f"{'used':>10s}{'angle':>10s}{'t':>10s}"
            lines.append(f"  {'motion':12s}{'limit':8s}{'item':6s}{cols} |{cols}")
            for r in self.motions:
                lines.append(f"  {r['motion']:12s}{r['limit']:8s}{r['item']:6s}"
                             f"{use(r['current'])} |{use(r['proposed'])}")
        return "\n".join(lines)


def _use(angle, t, cone):
    """{"angle", "t", "used"} of the largest of the angles (N,) (NaN where undefined)."""
    if not np.any(np.isfinite(angle)):
        return {"angle": None, "t": None, "used": None}
    k = int(np.nanargmax(angle))
    a = float(angle[k])
    return {"angle": a, "t": float(t[k]), "used": None if cone is None else a / float(cone)}


def socket_report(p, motions=(), tol=None) -> SocketReport:
    """The socket axes that centre the cones at home (:func:`home_socket_axes`) and, for each
    of ``motions`` (a list of (name, :class:`~pp3rss.trajectory.Motion`)), the cone use of
    cone_A and cone_B per leg with the file's axes and with those (module doc).  ``p``: robot
    parameters (their home cones need not hold: this is how one finds axes for which they
    do); raises UnreachableError if the home pose is unreachable."""
    jt = p.limits.joints
    sa, sb = home_socket_axes(p)
    current = {"socket_axis_A": np.asarray(jt.socket_axis_A, float),
               "socket_axis_B": np.asarray(jt.socket_axis_B, float)}
    proposed = {"socket_axis_A": sa, "socket_axis_B": sb}
    q = _with_joints(p, socket_axis_A=[float(x) for x in sa],
                     socket_axis_B=[float(x) for x in sb])
    cones = {c: None if jt[c] is None else float(jt[c]) for c in SOCKET_CONES}
    h0, h1 = cone_angles(p, p.home, tol), cone_angles(q, p.home, tol)
    home = {k: (float(h0[k][0]), float(h1[k][0])) for k in h0}
    rows = []
    for name, m in motions:
        a0, a1 = cone_angles(p, m.pose, tol), cone_angles(q, m.pose, tol)
        for key in a0:
            rows.append({"motion": name, "limit": key[0], "item": key[1],
                         "current": _use(a0[key], m.t, cones[key[0]]),
                         "proposed": _use(a1[key], m.t, cones[key[0]])})
    return SocketReport(p.source, current, proposed, cones, home, rows)


def load_for_sockets(path):
    """The robot file ``path`` with every check but its home cones and clearances (the
    reason to ask for socket axes is that its home is outside them): its parameters."""
    from ..kinematics import check_home_pose
    from ..params import from_mapping, read_toml
    p = from_mapping(read_toml(path), source=str(path), check_home=False)
    check_home_pose(p)
    return p
