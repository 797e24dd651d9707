"""The datasheet envelope of a rig (``pp3rss envelope``): excursion, velocity and acceleration
per degree of freedom, each number with the limit that binds it (robot-model.md, "Limits").

- Excursion: for each DOF x, y, z, roll, pitch, yaw, moving that coordinate alone from home,
  the largest and smallest value for which every pose on the way is admissible
  (:func:`pp3rss.admissibility.evaluate`), found by :func:`pp3rss.rig.paths.first_exits` (scan
  at 1e-3, bisection to 1e-10: accurate to 1e-5 and better).  Scanned ranges: z from home over
  2 (l + b) either way (beyond reach); roll and yaw one full turn either way (a DOF admissible on
  the whole turn is unlimited: null); pitch pi either way (cos pitch = 0 at +-pi/2 always binds).
  x and y move the XY table, which carries the parallel robot rigidly: no margin but the stroke
  depends on them (every other margin is computed relative to the base), so their excursion is
  the stroke, found by the same scan, or null without a stroke.
- Velocity: at home, the largest |rate| of the DOF alone (Euler-angle rate for angles) with
  every |q-dot_j| within its speed limit: q-dot = r c with c = q-dot at unit rate (eqs. 9-11),
  so r_max = min_j speed_j / |c_j|.
- Acceleration: at home, at rest, the largest positive and negative acceleration r of the DOF
  alone with every |Q_j| (gravity included) within its force/torque limit and every |q-ddot_j|
  within its accel limit.  At rest Q is affine in r: Q(r) = G + r D with G = Q at rest (gravity)
  and D = Q(unit acceleration) - G (eq. 16), and q-ddot = r c' (eq. 13 without velocity terms),
  so each limit bounds r to an interval and the answer is their intersection.

Every number comes with its binding ``{"limit": ..., "item": ...}`` (robot-model.md names), or
null where nothing limits it.  Where gravity alone exceeds a force/torque limit at home, the
acceleration interval is empty (none, not unlimited): its bounds are null, its bindings the
limit, and ``"empty"`` says why; ``pp3rss envelope`` then exits 3 as ``check`` does.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import Pp3rssError
from ..kinematics import state_from_task
from ..motions import DOF_NAMES
from ..params import ACTUATORS
from .paths import first_exits

#: scan step [m or rad] and bisection tolerance of the excursions
STEP = 1e-3
XTOL = 1e-10


def _binding(name):
    return None if name is None else {"limit": name[0], "item": name[1]}


@dataclass
class Envelope:
    """Excursion, velocity and acceleration per DOF (dicts keyed by x, y, z, roll, pitch, yaw).

    excursion[dof] = {"min", "max" [m or rad, absolute coordinate], "binding_min",
    "binding_max"}; velocity[dof] = {"max" [m/s or rad/s], "binding"}; acceleration[dof] =
    {"min" (<= 0), "max" (>= 0) [m/s^2 or rad/s^2], "binding_min", "binding_max", "empty"}.
    A value is None where nothing limits it (its binding then None); a binding is {"limit",
    "item"}.  An empty acceleration interval (the robot cannot hold its home pose at rest
    within a force/torque limit) has min = max = None, both bindings that limit, and "empty"
    the reason (a sentence naming the limit and the load); "empty" is None otherwise.  The
    table prints such an interval as "none" and the reason in :attr:`notes`.
    """

    excursion: dict
    velocity: dict
    acceleration: dict
    robot: str = ""
    notes: list = field(default_factory=list)

    def to_dict(self):
        """The JSON form of the issue: {"excursion": ..., "velocity": ..., "acceleration": ...}."""
        return {"excursion": self.excursion, "velocity": self.velocity,
                "acceleration": self.acceleration}

    def rows(self):
        """Table rows [dof, quantity, min, max, binding min, binding max] as text."""
        unit = {d: ("m", "m/s", "m/s^2") if d in ("x", "y", "z") else ("rad", "rad/s", "rad/s^2")
                for d in DOF_NAMES}

        def num(v, empty=None):
            return "none" if empty else "unlimited" if v is None else f"{v:.6g}"

        def bind(b, empty=None):
            return "-" if b is None else f"{'empty: ' if empty else ''}{b['limit']} {b['item']}"
        out = []
        for d in DOF_NAMES:
            e, v, a = self.excursion[d], self.velocity[d], self.acceleration[d]
            out.append([d, f"excursion [{unit[d][0]}]", num(e["min"]), num(e["max"]),
                        bind(e["binding_min"]), bind(e["binding_max"])])
            out.append(["", f"velocity [{unit[d][1]}]", num(None if v["max"] is None
                                                             else -v["max"]), num(v["max"]),
                        bind(v["binding"]), bind(v["binding"])])
            x = a.get("empty")
            out.append(["", f"acceleration [{unit[d][2]}]", num(a["min"], x), num(a["max"], x),
                        bind(a["binding_min"], x), bind(a["binding_max"], x)])
        return out

    @property
    def empty(self):
        """{dof: the reason} of the DOFs whose acceleration interval at rest is empty."""
        return {d: a["empty"] for d, a in self.acceleration.items() if a.get("empty")}

    HEADER = ["DOF", "quantity", "min", "max", "bound by (min)", "bound by (max)"]

    def table(self):
        """A readable text table of :meth:`rows`."""
        rows = [self.HEADER] + self.rows()
        w = [max(len(r[k]) for r in rows) for k in range(len(self.HEADER))]
        lines = [f"datasheet envelope at home, robot: {self.robot}"]
        for i, r in enumerate(rows):
            lines.append("  ".join(c.ljust(w[k]) if k < 2 or k > 3 else c.rjust(w[k])
                                   for k, c in enumerate(r)).rstrip())
            if i == 0:
                lines.append("-" * len(lines[-1]))
        lines += self.notes
        return "\n".join(lines)


def _scan_ranges(p):
    """For each DOF: the scan length either way from home [m or rad], or None (x, y without
    stroke: nothing else depends on them)."""
    out = {}
    for j, d in enumerate(DOF_NAMES):
        if d in ("x", "y"):
            st = p.limits[("q_x", "q_y")[j]].stroke
            out[d] = None if st is None else (float(st[1] - p.home[j]) + 2 * STEP,
                                              float(p.home[j] - st[0]) + 2 * STEP)
        elif d == "z":
            out[d] = (2 * (p.l + p.b),) * 2
        elif d == "pitch":
            out[d] = (np.pi,) * 2
        else:                                             # roll, yaw: one full turn
            out[d] = (2 * np.pi,) * 2
    return out


def excursions(robot, step=STEP, xtol=XTOL):
    """excursion dict of :class:`Envelope` (see the module doc)."""
    p = robot.params
    ranges = _scan_ranges(p)
    starts, dirs, ends, keys = [], [], [], []
    for j, d in enumerate(DOF_NAMES):
        if ranges[d] is None:
            continue
        for sign, length in zip((1.0, -1.0), ranges[d]):
            e = np.zeros(6)
            e[j] = sign
            starts.append(p.home)
            dirs.append(e)
            ends.append(length)
            keys.append((d, sign))
    s, bind, names = first_exits(p, np.array(starts), np.array(dirs), np.array(ends),
                                 robot.singularity_tol, step=step, xtol=xtol)
    out = {d: {"min": None, "max": None, "binding_min": None, "binding_max": None}
           for d in DOF_NAMES}
    for (d, sign), sk, bk in zip(keys, s, bind):
        j = DOF_NAMES.index(d)
        side = "max" if sign > 0 else "min"
        if np.isfinite(sk):
            out[d][side] = float(p.home[j] + sign * sk)
            out[d]["binding_" + side] = _binding(names[bk])
    return out


def _below(x, bound):
    """x < bound by more than round-off (1e-12 relative): equal actuators tie, the first one
    found stays the binding one."""
    return x < bound if not np.isfinite(bound) else x < bound - 1e-12 * abs(bound)


def _actuator_limit(p, j, kind):
    rec = p.limits.actuator(j)
    if kind == "effort":
        kind = "force" if j < 3 else "torque"
    return kind, (None if rec is None else rec[kind])


def velocities(robot):
    """velocity dict of :class:`Envelope`: r_max = min_j speed_j / |c_j|, c = q-dot at unit
    rate of the DOF at home (Euler-angle rate for angles)."""
    p = robot.params
    out = {}
    C = state_from_task(p, p.home, np.eye(6), np.zeros(6)).qd     # row j: DOF j at unit rate
    for j, d in enumerate(DOF_NAMES):
        c = C[j]
        best, who = None, None
        for k in range(6):
            _, lim = _actuator_limit(p, k, "speed")
            if lim is None or abs(c[k]) <= 1e-12 * np.abs(c).max():
                continue
            r = lim / abs(c[k])
            if best is None or _below(r, best):             # a tie keeps the first actuator
                best, who = r, ("speed", ACTUATORS[k])
        out[d] = {"max": None if best is None else float(best), "binding": _binding(who)}
    return out


def accelerations(robot):
    """acceleration dict of :class:`Envelope` and notes: the intersection over limits of the
    intervals of r with |G_j + r D_j| <= F_j and |r c_j| <= accel_j (module doc)."""
    p = robot.params
    zero = np.zeros(6)
    # at rest: row 0 gravity alone, row 1 + j the DOF j at unit acceleration (one batch each)
    A = np.concatenate([zero[None], np.eye(6)])
    QA = robot.inverse_dynamics(np.broadcast_to(p.home, (7, 6)), np.zeros((7, 6)), A,
                                check=False)
    G = QA[0]
    CA = state_from_task(p, p.home, zero, np.eye(6)).qdd
    out = {}
    for j, d in enumerate(DOF_NAMES):
        D = QA[1 + j] - G
        c = CA[j]
        lo, hi = -np.inf, np.inf
        b_lo = b_hi = None
        empty = None
        for k in range(6):
            for kind, slope, offset, scale in (("effort", D[k], G[k], np.abs(D).max()),
                                               ("accel", c[k], 0.0, np.abs(c).max())):
                name, lim = _actuator_limit(p, k, kind)
                if lim is None:
                    continue
                if abs(slope) <= 1e-12 * scale:
                    if abs(offset) > lim and empty is None:
                        empty = (name, ACTUATORS[k])
                    continue
                a, b = sorted(((-lim - offset) / slope, (lim - offset) / slope))
                if _below(b, hi):                              # a tie keeps the first one
                    hi, b_hi = b, (name, ACTUATORS[k])
                if _below(-a, -lo):
                    lo, b_lo = a, (name, ACTUATORS[k])
        if empty is None and not lo <= 0.0 <= hi:
            empty = b_hi if hi < 0 else b_lo
        if empty is not None:
            k = ACTUATORS.index(empty[1])
            unit = "N" if k < 3 else "N m"
            why = (f"the robot cannot hold its home pose at rest within the {empty[0]} limit "
                   f"of {empty[1]} (gravity alone needs {abs(G[k]):.6g} {unit} > "
                   f"{_actuator_limit(p, k, 'effort')[1]:.6g} {unit})")
            out[d] = {"min": None, "max": None, "binding_min": _binding(empty),
                      "binding_max": _binding(empty), "empty": why}
            continue
        out[d] = {"min": None if not np.isfinite(lo) else float(lo),
                  "max": None if not np.isfinite(hi) else float(hi),
                  "binding_min": _binding(b_lo), "binding_max": _binding(b_hi), "empty": None}
    reasons = {}
    for d in DOF_NAMES:
        if out[d]["empty"] is not None:
            reasons.setdefault(out[d]["empty"], []).append(d)
    notes = [f"none: acceleration of {', '.join(dofs)}: {why}" for why, dofs in reasons.items()]
    return out, notes


def check_home_admissible(robot):
    """Raise :class:`Pp3rssError` if the home pose is not admissible (e.g. with a singularity
    tolerance larger than the robot file's check used)."""
    from ..admissibility import evaluate
    ev = evaluate(robot.params, robot.home, tol=robot.singularity_tol)
    if not ev.admissible:
        bad = ", ".join(f"{lim} {it}" for lim, it in ev.violated())
        raise Pp3rssError(f"{robot.params.source}: the home pose is not admissible ({bad}; "
                          f"singularity tolerance {robot.singularity_tol:g})")


def envelope(robot) -> Envelope:
    """The datasheet envelope of a robot at its home pose (module doc)."""
    check_home_admissible(robot)
    acc, notes = accelerations(robot)
    return Envelope(excursions(robot), velocities(robot), acc, robot=robot.params.source,
                    notes=notes)


# --- the combined-envelope figure ----------------------------------------------------------------

def plot_envelope(robot, path, heights=5, n=121):
    """A figure of the combined envelope (PNG at ``path``): the admissible roll-pitch region at
    ``heights`` heights z (x, y, yaw at home), and the admissible z-roll and z-pitch regions
    (the other angle at home), each bounded by the zero contour of the smallest normalised
    margin, on grids of n x n poses.  (x and y enter no margin but their strokes, so an x-roll
    panel would be the rectangle of the excursions: it is left out.)"""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..admissibility import evaluate
    p, tol = robot.params, robot.singularity_tol
    env = excursions(robot)
    h = p.home

    def lim(d, pad):
        e = env[d]
        lo = e["min"] if e["min"] is not None else h[DOF_NAMES.index(d)] - np.pi
        hi = e["max"] if e["max"] is not None else h[DOF_NAMES.index(d)] + np.pi
        return lo - pad * (hi - lo), hi + pad * (hi - lo)

    zl, rl, pl = lim("z", 0.05), lim("roll", 0.25), lim("pitch", 0.25)
    zs = np.linspace(env["z"]["min"], env["z"]["max"], heights + 2)[1:-1]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8))
    R, Pt = np.meshgrid(np.linspace(*rl, n), np.linspace(*pl, n), indexing="ij")
    cmap = plt.get_cmap("viridis")
    for k, z in enumerate(zs):
        pose = np.broadcast_to(h, R.shape + (6,)).copy()
        pose[..., 2], pose[..., 3], pose[..., 4] = z, R, Pt
        w = evaluate(p, pose, tol=tol).worst
        axes[0].contour(np.degrees(R), np.degrees(Pt), w, levels=[0.0],
                        colors=[cmap(k / max(heights - 1, 1))], linewidths=1.8)
        axes[0].plot([], [], color=cmap(k / max(heights - 1, 1)), label=f"z = {z:.3f} m")
    axes[0].set_xlabel("roll [deg]")
    axes[0].set_ylabel("pitch [deg]")
    axes[0].set_title("admissible roll-pitch region at several heights")
    axes[0].legend(fontsize=8, loc="upper right")
    for ax, d, dl in ((axes[1], "roll", rl), (axes[2], "pitch", pl)):
        Z, A = np.meshgrid(np.linspace(*zl, n), np.linspace(*dl, n), indexing="ij")
        pose = np.broadcast_to(h, Z.shape + (6,)).copy()
        pose[..., 2] = Z
        pose[..., DOF_NAMES.index(d)] = A
        w = evaluate(p, pose, tol=tol).worst
        ax.contourf(np.degrees(A), Z, w, levels=[0.0, np.inf], colors=["#9ecae1"])
        ax.contour(np.degrees(A), Z, w, levels=[0.0], colors=["k"], linewidths=1.2)
        ax.plot(np.degrees(h[DOF_NAMES.index(d)]), h[2], "k+", ms=10, label="home")
        ax.set_xlabel(f"{d} [deg]")
        ax.set_ylabel("z [m]")
        ax.set_title(f"admissible z-{d} region (other angles at home)")
        ax.legend(fontsize=8)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"combined envelope, robot: {p.source}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
