"""The platform-space constraints of motion cueing, in one object: :class:`Workspace`.

Every bound a cueing algorithm keeps enters through a Workspace: per-DOF excursions about the
home pose, bounds on the pose rates (Euler-angle rates) and accelerations, and a tilt limit (the
angle between R e3 and e3, the piston's S joint, ``cone_M`` of the limits tables).  Yaw has no
excursion bound (the coaxial rotary actuators give unlimited yaw).

Where the bounds come from:

- :meth:`Workspace.from_robot` for a robot file with ``[limits.*]`` tables (the default when it
  has any): every bound from the rig's limits, built to hold for combined motions
  (:func:`pp3rss.cueing.limits.workspace_from_limits`); the outputs are also checked by
  ``pp3rss.rig.check`` (:func:`pp3rss.cueing.limits.rig_check`).
- :meth:`Workspace.from_robot` for a robot without limits: x, y (default +-0.5 m), the rates and
  accelerations from the cueing
  configuration ([workspace] table), z, roll, pitch from the robot's geometry: the largest heave
  range at the home attitude, of which ``heave_fraction`` is used, then the largest tilt tau
  such that every pose of the box ``z in [z_lo, z_hi] x |roll|, |pitch| <= tau`` (any yaw: the
  closure does not depend on yaw) keeps the relative reach margin
  ``(sqrt(E1^2 + E2^2) - |E3|) / (2 a b)`` (eq. 8) and the singularity measures
  ``|n_i.(e3 x u_i)|``, ``|det W| / b^3`` above their margins, found by bisection on a grid that
  contains the box's faces, edges and corners.  Conservative by construction (a box inside the
  reachable set).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..names import DOF_NAMES as DOF
from ..rotation import rotation_matrix
from .limits import workspace_from_limits


@dataclass(frozen=True)
class Workspace:
    """Bounds of a cueing output motion.

    home : (6,) the neutral pose [m, rad]
    lower, upper : (6,) allowed ``pose - home`` per DOF [m, rad] (yaw: -inf, +inf)
    speed : (6,) largest |pose_dot| [m/s, rad/s]; accel : (6,) largest |pose_ddot|
    tilt : largest angle between R e3 and e3 [rad]
    source : where the numbers come from (reported in the metrics)
    """

    home: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    tilt: float
    source: str = "given"
    notes: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        for name in ("home", "lower", "upper", "speed", "accel"):
            object.__setattr__(self, name, np.array(getattr(self, name), dtype=float))
        if np.any(self.lower > 0) or np.any(self.upper < 0):
            raise ValueError("workspace must contain the home pose (lower <= 0 <= upper)")

    @classmethod
    def from_robot(cls, robot, cfg_workspace=None):
        """Conservative bounds from the robot's geometry and the configuration's [workspace]
        table (see the module docstring)."""
        from .config import defaults
        ws = defaults()["workspace"] if cfg_workspace is None else cfg_workspace
        p = robot.params
        if ws["limits"] and p.has_limits:
            return cls(**workspace_from_limits(robot, ws))
        home = np.array(p.home, dtype=float)
        notes = {}
        r_m, s_m = ws["reach_margin"], ws["singularity_margin"]

        def admissible(poses):
            poses = np.asarray(poses, dtype=float)
            margin = robot.reach_margin(poses) / (2 * p.a * p.b)
            ok = np.all(margin >= r_m, axis=-1)
            if not np.any(ok):
                return False
            m = robot.singularity_measures(poses[ok])
            return bool(np.all(ok) and np.all(np.abs(m["type1"]) >= s_m)
                        and np.all(np.abs(m["type2"]) >= s_m)
                        and np.all(np.abs(m["euler"]) >= s_m))

        if not admissible(home[None]):
            from ..errors import Pp3rssError
            raise Pp3rssError(f"{p.source}: the home pose is within the workspace margins "
                              f"(reach {r_m}, singularity {s_m}) of the cueing configuration")

        def poses_at(z_values, tau_r, tau_p, n=9):
            zz, rr, pp = np.meshgrid(z_values, np.linspace(-tau_r, tau_r, n),
                                     np.linspace(-tau_p, tau_p, n), indexing="ij")
            P = np.broadcast_to(home, zz.shape + (6,)).copy()
            P[..., 2] += zz
            P[..., 3] += rr
            P[..., 4] += pp
            return P.reshape(-1, 6)

        def largest(ok, hi, iters=40):
            """Largest x in [0, hi] with ok(x), assuming ok on an interval [0, x*]."""
            if ok(hi):
                return hi
            lo = 0.0
            for _ in range(iters):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if ok(mid) else (lo, mid)
            return lo

        z_range = ws["z"]
        if z_range is None:
            span = p.l + p.b
            up = largest(lambda d: admissible(poses_at(np.linspace(0, d, 41), 0, 0, 1)), span)
            down = largest(lambda d: admissible(poses_at(np.linspace(-d, 0, 41), 0, 0, 1)),
                           span)
            f = ws["heave_fraction"]
            z_range = np.array([-f * down, f * up])
            notes["z"] = (f"geometry: level heave range [{-down:.4g}, {up:.4g}] m about home, "
                          f"{f:g} of it used")
        zs = np.linspace(z_range[0], z_range[1], 5)
        if ws["roll"] is None or ws["pitch"] is None:
            tau = largest(lambda a: admissible(poses_at(zs, a, a)), ws["tilt_max"])
            if tau <= 0:
                from ..errors import Pp3rssError
                raise Pp3rssError(f"{p.source}: no tilt is admissible over the heave range "
                                  f"{z_range.tolist()} m (lower workspace.heave_fraction)")
            notes["tilt"] = (f"geometry: |roll|, |pitch| <= {tau:.4g} rad admissible over the "
                             f"heave range (cap tilt_max = {ws['tilt_max']:.4g} rad)")
        roll = ws["roll"] if ws["roll"] is not None else np.array([-tau, tau])
        pitch = ws["pitch"] if ws["pitch"] is not None else np.array([-tau, tau])
        if ws["roll"] is not None or ws["pitch"] is not None:
            # a given range: check the box it makes with the rest
            box = poses_at(zs, 0, 0, 1)
            rr, pp = np.meshgrid(np.linspace(roll[0], roll[1], 9), np.linspace(pitch[0],
                                                                                 pitch[1], 9))
            P = np.broadcast_to(home, (zs.size, 81, 6)).copy()
            P[..., 2] = box[:, None, 2]
            P[..., 3] += rr.ravel()
            P[..., 4] += pp.ravel()
            if not admissible(P.reshape(-1, 6)):
                notes["warning"] = ("the given z/roll/pitch ranges contain poses outside the "
                                    "reach or singularity margins; outputs are still checked")
        # the tilt is absolute (the angle between R e3 and e3): the largest over the corners
        tilt_box = max(float(np.arccos(np.clip(np.cos(home[3] + a) * np.cos(home[4] + b),
                                               -1, 1))) for a in roll for b in pitch)
        tilt = tilt_box if ws["tilt"] is None else min(float(ws["tilt"]), tilt_box)
        xr = np.array([-0.5, 0.5]) if ws["x"] is None else ws["x"]
        yr = np.array([-0.5, 0.5]) if ws["y"] is None else ws["y"]
        lower = np.array([xr[0], yr[0], z_range[0], roll[0], pitch[0], -np.inf])
        upper = np.array([xr[1], yr[1], z_range[1], roll[1], pitch[1], np.inf])
        return cls(home, lower, upper, ws["speed"], ws["accel"], tilt,
                   source="robot geometry + cueing configuration", notes=notes)

    def _tilt_toward_home(self, factor):
        """The tilt bound moved towards the home pose's own tilt by ``factor`` (the bound is
        absolute: it never drops below home's)."""
        th = float(self.tilt_of(self.home))
        return th + factor * max(self.tilt - th, 0.0)

    def shrunk(self, excursion=1.0, speed=1.0, accel=1.0, tilt=1.0):
        """A copy with the excursions, speeds, accelerations (scalars or (6,) per DOF)
        multiplied by the given factors, and the tilt bound's part beyond home's tilt."""
        return replace(self, lower=self.lower * excursion, upper=self.upper * excursion,
                       speed=self.speed * speed, accel=self.accel * accel,
                       tilt=self._tilt_toward_home(tilt), source=f"{self.source} (shrunk)")

    def window_utilisation(self, motion, t0, t1):
        """Fractions of the bounds used on t0 <= t <= t1: (excursion (6,), speed (6,),
        accel (6,), tilt), each the largest |value| / bound there (yaw excursion 0)."""
        k = (motion.t >= t0) & (motion.t <= t1)
        if not np.any(k):
            k = np.argmin(np.abs(motion.t - t0)) == np.arange(motion.t.size)
        d = motion.pose[k] - self.home
        with np.errstate(divide="ignore", invalid="ignore"):
            exc = np.where(d < 0, d / np.where(self.lower < 0, self.lower, -np.inf),
                           d / np.where(self.upper > 0, self.upper, np.inf))
        exc = np.nan_to_num(np.abs(exc), nan=0.0).max(axis=0)
        exc[5] = 0.0
        return (exc, np.abs(motion.pose_dot[k]).max(axis=0) / self.speed,
                np.abs(motion.pose_ddot[k]).max(axis=0) / self.accel,
                float(self.tilt_of(motion.pose[k]).max() / self.tilt))

    def scaled(self, factor):
        """A copy with every excursion, rate, acceleration times ``factor``, and the tilt bound's
        part beyond home's tilt."""
        return replace(self, lower=self.lower * factor, upper=self.upper * factor,
                       speed=self.speed * factor, accel=self.accel * factor,
                       tilt=self._tilt_toward_home(factor), source=f"{self.source} x {factor:.4g}")

    def tilt_of(self, pose):
        """Angle between R e3 and e3 (..., ) [rad] of poses (..., 6)."""
        R = rotation_matrix(np.asarray(pose, dtype=float)[..., 3:6])
        return np.arccos(np.clip(R[..., 2, 2], -1.0, 1.0))

    def utilisation(self, motion):
        """Largest fraction of each bound a motion uses: dict DOF -> {excursion, speed, accel},
        and 'tilt'.  1 is on the bound."""
        d = motion.pose - self.home
        out = {}
        for j, name in enumerate(DOF):
            lo, hi = self.lower[j], self.upper[j]
            exc = None
            if np.isfinite(lo) and np.isfinite(hi):
                e = np.maximum(np.where(d[:, j] < 0, d[:, j] / lo if lo < 0 else np.inf, 0),
                               np.where(d[:, j] > 0, d[:, j] / hi if hi > 0 else np.inf, 0))
                exc = float(e.max())
            out[name] = {"excursion": exc,
                         "speed": float(np.abs(motion.pose_dot[:, j]).max() / self.speed[j]),
                         "accel": float(np.abs(motion.pose_ddot[:, j]).max() / self.accel[j])}
        out["tilt"] = float(self.tilt_of(motion.pose).max() / self.tilt)
        return out

    def violations(self, motion, rtol=1e-9, details=False):
        """Every bound the motion leaves: sorted list of (first time [s], description, ratio),
        ratio = the largest |value| / |bound| (> 1) of the first episode outside the bound.
        With ``details`` each entry has a fourth element, the bound as a dict: kind
        ("excursion", "speed", "accel" or "tilt"), dof (index, None for the tilt), side (-1,
        +1 for an excursion, else 0) and sample (the first sample outside it); see
        :meth:`margin`."""
        t = motion.t
        d = motion.pose - self.home
        found = []

        def first(values, bound, what, kind, j=None, side=0):
            mask = values > bound * (1 + rtol) + 1e-300
            if np.any(mask):
                k = int(np.argmax(mask))
                inside = np.flatnonzero(~mask[k:])
                end = k + (int(inside[0]) if inside.size else mask.size - k)
                found.append((float(t[k]), what(k), float(values[k:end].max() / bound),
                              {"kind": kind, "dof": j, "side": side, "sample": k}))

        for j, name in enumerate(DOF):
            unit = "m" if j < 3 else "rad"
            lo, hi = self.lower[j], self.upper[j]
            if np.isfinite(lo) and lo < 0:
                first(-d[:, j], -lo, lambda k: f"{name} - home = {d[k, j]:.6g} {unit} below "
                                               f"{lo:.6g}", "excursion", j, -1)
            elif np.isfinite(lo):
                first(-d[:, j], 1e-300, lambda k: f"{name} - home = {d[k, j]:.6g} below 0",
                      "excursion", j, -1)
            if np.isfinite(hi) and hi > 0:
                first(d[:, j], hi, lambda k: f"{name} - home = {d[k, j]:.6g} {unit} above "
                                             f"{hi:.6g}", "excursion", j, 1)
            elif np.isfinite(hi):
                first(d[:, j], 1e-300, lambda k: f"{name} - home = {d[k, j]:.6g} above 0",
                      "excursion", j, 1)
            v = np.abs(motion.pose_dot[:, j])
            first(v, self.speed[j], lambda k: f"|{name}_dot| = {v[k]:.6g} above "
                                              f"{self.speed[j]:.6g}", "speed", j)
            a = np.abs(motion.pose_ddot[:, j])
            first(a, self.accel[j], lambda k: f"|{name}_ddot| = {a[k]:.6g} above "
                                              f"{self.accel[j]:.6g}", "accel", j)
        tl = self.tilt_of(motion.pose)
        first(tl, self.tilt, lambda k: f"tilt = {tl[k]:.6g} rad above {self.tilt:.6g}", "tilt")
        found.sort(key=lambda x: x[:3])
        return found if details else [x[:3] for x in found]

    def margin(self, bound, pose, pose_dot, pose_ddot):
        """1 - value / bound (M,) of one bound (a ``details`` dict of :meth:`violations`) at
        states (M, 6): 0 on the bound, negative beyond it."""
        j, kind = bound["dof"], bound["kind"]
        if kind == "tilt":
            return 1.0 - self.tilt_of(pose) / self.tilt
        if kind == "speed":
            return 1.0 - np.abs(pose_dot[:, j]) / self.speed[j]
        if kind == "accel":
            return 1.0 - np.abs(pose_ddot[:, j]) / self.accel[j]
        d = pose[:, j] - self.home[j]
        end = self.upper[j] if bound["side"] > 0 else self.lower[j]
        if end == 0:
            return -np.maximum(bound["side"] * d, 0.0)
        return 1.0 - d / end

    def to_dict(self):
        def lst(a):
            return [None if not np.isfinite(x) else float(x) for x in a]
        return {"source": self.source, "home": lst(self.home), "lower": lst(self.lower),
                "upper": lst(self.upper), "speed": lst(self.speed), "accel": lst(self.accel),
                "tilt": float(self.tilt), "notes": dict(self.notes)}


def robot_check(robot, time_tol=None):
    """A ``check(motion) -> (feasible, first violation time, reason)`` of the core's own
    admissibility: reachable (eq. 8) and not within the robot's singularity tolerance."""
    from ..errors import SingularityError, UnreachableError

    def check(motion):
        try:
            q = robot.inverse_kinematics(motion.pose, continuous=True, time=motion.t)
            robot.check_singularity(motion.pose, q=q, time=motion.t)
        except (UnreachableError, SingularityError) as exc:
            k = int(exc.samples[0][0]) if exc.samples is not None and len(exc.samples) else 0
            return False, float(motion.t[k]), str(exc)
        return True, None, ""
    return check
