"""The paper's test motions (Table 1) and rest-to-rest motion profiles.

Each Table 1 motion moves one degree of freedom about the robot's home pose: home -> +A -> home
-> -A -> home, each of the four moves rest-to-rest, all other DOFs held.  The default profile is
the paper's trapezoidal velocity (bang-coast-bang acceleration) reaching v_max and a_max; the
jerk-limited S-curve (``profile="scurve"``, jerk ``j_max``) is an option.  Positions, rates and
accelerations are exact (piecewise polynomials), not differentiated samples.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import Pp3rssError
from .names import DOF_NAMES  # noqa: F401 (motions.DOF_NAMES: rig and the tests import it here)
from .trajectory import Motion, check_size


@dataclass(frozen=True)
class Spec:
    """One Table 1 row: degree of freedom (index into the pose), amplitude A, v_max, a_max (SI)."""

    dof: int
    A: float
    v_max: float
    a_max: float


_d = math.radians
#: Table 1 of the paper (SI: m, m/s, m/s^2; rad, rad/s, rad/s^2).
TABLE1 = {
    "surge": Spec(0, 0.09, 0.15, 1.00),
    "sway": Spec(1, 0.09, 0.15, 1.00),
    "heave": Spec(2, 0.04, 0.06, 0.40),
    "roll": Spec(3, _d(8.0), _d(13.0), _d(88.0)),
    "pitch": Spec(4, _d(8.0), _d(13.0), _d(88.0)),
    "yaw": Spec(5, _d(24.0), _d(42.0), _d(280.0)),
}


# --- piecewise-constant-jerk profiles ---------------------------------------------------------

def _segments_trapezoid(D, v, a):
    """(duration, start acceleration, jerk) segments of a rest-to-rest move of length D > 0."""
    if D >= v * v / a:
        ta, tc, ap = v / a, D / v - v / a, a
    else:                      # too short to reach v_max: triangular profile
        ta, tc, ap = math.sqrt(D / a), 0.0, a
    return [(ta, ap, 0.0), (tc, 0.0, 0.0), (ta, -ap, 0.0)]


def _segments_scurve(D, v, a, j):
    """Jerk-limited rest-to-rest move (7 segments); peak velocity lowered if D is too short."""
    def accel_phase(vp):
        tj = min(a / j, math.sqrt(vp / j))       # jerk ramp duration
        ap = j * tj                               # peak acceleration reached
        return tj, ap, vp / ap + tj               # duration of the accel phase

    def dist(vp):
        return vp * accel_phase(vp)[2]           # accel + decel phase distance (symmetric)

    vp = v
    if dist(v) > D:
        from scipy.optimize import brentq
        vp = brentq(lambda x: dist(x) - D, 1e-12 * v, v, xtol=1e-15 * v, rtol=1e-15)
    tj, ap, Ta = accel_phase(vp)
    tc = max(D - dist(vp), 0.0) / vp
    tk = Ta - 2 * tj
    return [(tj, 0.0, j), (tk, ap, 0.0), (tj, ap, -j), (tc, 0.0, 0.0),
            (tj, 0.0, -j), (tk, -ap, 0.0), (tj, -ap, j)]


def _evaluate(segments, t, sign):
    """Displacement, rate and acceleration (each (N,)) of a move at times t from its start."""
    s = np.zeros_like(t)
    v = np.zeros_like(t)
    acc = np.zeros_like(t)
    t0 = 0.0
    s0 = v0 = 0.0
    for k, (dur, a0, jk) in enumerate(segments):
        last = k == len(segments) - 1
        m = (t >= t0) & ((t < t0 + dur) | last)
        tau = np.minimum(t[m] - t0, dur)
        acc[m] = a0 + jk * tau
        v[m] = v0 + a0 * tau + jk * tau ** 2 / 2
        s[m] = s0 + v0 * tau + a0 * tau ** 2 / 2 + jk * tau ** 3 / 6
        s0 += v0 * dur + a0 * dur ** 2 / 2 + jk * dur ** 3 / 6
        v0 += a0 * dur + jk * dur ** 2 / 2
        t0 += dur
    return sign * s, sign * v, sign * acc


def move_segments(D, v_max, a_max, profile="trapezoid", j_max=None):
    """Segments of one rest-to-rest move of length |D| (see :func:`_evaluate`)."""
    D = abs(D)
    for name, value in (("v_max", v_max), ("a_max", a_max)):
        if not (math.isfinite(value) and value > 0):
            raise Pp3rssError(f"{name} must be a positive finite number, got {value!r}")
    if profile == "trapezoid":
        if j_max is not None:
            raise Pp3rssError("a jerk limit applies to the scurve profile only")
        return _segments_trapezoid(D, v_max, a_max)
    if profile == "scurve":
        if j_max is None:
            raise Pp3rssError("the S-curve profile needs a jerk limit (j_max; --jerk J on "
                              "the command line) [m/s^3 or rad/s^3]")
        if not (math.isfinite(j_max) and j_max > 0):
            raise Pp3rssError(f"the S-curve profile needs a finite jerk limit j_max > 0, "
                              f"got {j_max!r}")
        return _segments_scurve(D, v_max, a_max, j_max)
    raise Pp3rssError(f"unknown profile '{profile}' (expected trapezoid or scurve)")


def waypoint_profile(t, waypoints, v_max, a_max, profile="trapezoid", j_max=None):
    """Rest-to-rest moves through ``waypoints`` (values of one coordinate), back to back.

    t : (N,) [s] from the start.  Returns value, rate, acceleration, each (N,), and the total
    duration [s].
    """
    t = np.asarray(t, dtype=float)
    val = np.full_like(t, float(waypoints[0]))
    rate = np.zeros_like(t)
    acc = np.zeros_like(t)
    start = 0.0
    for w0, w1 in zip(waypoints[:-1], waypoints[1:]):
        segs = move_segments(w1 - w0, v_max, a_max, profile, j_max)
        dur = sum(d for d, _, _ in segs)
        m = t >= start
        s, v, a = _evaluate(segs, t[m] - start, 1.0 if w1 >= w0 else -1.0)
        inside = (t[m] - start) <= dur
        val[m] = np.where(inside, w0 + s, w1)
        rate[m] = np.where(inside, v, 0.0)
        acc[m] = np.where(inside, a, 0.0)
        start += dur
    return val, rate, acc, start


def test_motion(name, home, rate=1000.0, profile="trapezoid", j_max=None) -> Motion:
    """A Table 1 motion about the pose ``home`` (6,), sampled at ``rate`` [Hz].

    Samples are at k / rate, k = 0 .. ceil(T rate): the motion ends on the sample grid, at
    rest at home (held from the end time T of the last move to the last sample), so that a
    fixed-rate controller can play it.  For ``profile="scurve"``, ``j_max`` is the jerk limit
    [m/s^3 or rad/s^3].
    """
    key = name.lower()
    if key not in TABLE1:
        raise Pp3rssError(f"unknown motion '{name}' (expected one of {', '.join(TABLE1)})")
    if not (rate > 0 and math.isfinite(rate)):
        raise Pp3rssError(f"sample rate must be a positive number of Hz, got {rate!r}")
    spec = TABLE1[key]
    m = custom_motion(home, moves=[Move(spec.dof, spec.A, spec.v_max, spec.a_max)], rate=rate,
                      profile=profile, j_max=j_max)
    m.name = key
    return m


test_motion.__test__ = False  # not a pytest test


# --- custom motions -------------------------------------------------------------------------------

#: names of the degrees of freedom a custom motion may move (index into the pose)
DOF_INDEX = {"x": 0, "y": 1, "z": 2, "roll": 3, "pitch": 4, "yaw": 5,
             "surge": 0, "sway": 1, "heave": 2}

#: waypoints (in units of the amplitude A) of each move pattern
PATTERNS = {"table1": (0.0, 1.0, 0.0, -1.0, 0.0),      # home -> +A -> home -> -A -> home
            "step": (0.0, 1.0)}                       # home -> +A, then held


@dataclass(frozen=True)
class Move:
    """Rest-to-rest moves of one DOF through ``pattern`` (:data:`PATTERNS`) times the
    amplitude A, each with v_max and a_max (SI: m, m/s, m/s^2 or rad, rad/s, rad/s^2)."""

    dof: int
    A: float
    v_max: float
    a_max: float
    pattern: str = "table1"


@dataclass(frozen=True)
class Sine:
    """A g(t) sin(2 pi f t + phase) added to one DOF: A [m or rad], f [Hz], phase [rad].

    The amplitude fades in over ``fade`` [s] (default None: one period, 1 / f) so that the
    motion starts at rest: g(t) = 10 s^3 - 15 s^4 + 6 s^5 with s = t / fade (quintic
    smoothstep, g = 1 from t = fade on), so g(0) = g'(0) = g''(0) = 0 and the sine adds
    nothing to the pose, rate or acceleration at t = 0; rates and accelerations are the exact
    derivatives of the product.  ``fade=0``: the plain sine from t = 0 (at A sin(phase), rate
    A 2 pi f cos(phase))."""

    dof: int
    A: float
    f: float
    phase: float = 0.0
    fade: float | None = None

    @property
    def fade_time(self):
        """The fade-in time [s]: ``fade``, or one period 1 / f by default."""
        return 1.0 / self.f if self.fade is None else float(self.fade)

    def evaluate(self, t):
        """Value, rate and acceleration (N,) each of the sine at times t (N,) [s]."""
        w = 2 * math.pi * self.f
        arg = w * t + self.phase
        S, C = np.sin(arg), np.cos(arg)
        Tf = self.fade_time
        if Tf > 0:
            u = np.clip(t / Tf, 0.0, 1.0)
            g = u ** 3 * (10 - 15 * u + 6 * u ** 2)
            g1 = 30 * u ** 2 * (1 - u) ** 2 / Tf
            g2 = 60 * u * (1 - u) * (1 - 2 * u) / Tf ** 2
        else:
            g, g1, g2 = np.ones_like(t), np.zeros_like(t), np.zeros_like(t)
        A = self.A
        return (A * g * S, A * (g1 * S + g * w * C),
                A * (g2 * S + 2 * g1 * w * C - g * w * w * S))


def dof_index(dof):
    """Pose index 0..5 of a DOF given by index or name (x, y, z, roll, pitch, yaw, or the
    aliases surge, sway, heave of x, y, z)."""
    if isinstance(dof, (int, np.integer)) and 0 <= int(dof) < 6:
        return int(dof)
    key = str(dof).lower()
    if key not in DOF_INDEX:
        raise Pp3rssError(f"unknown degree of freedom '{dof}' (expected x, y, z, roll, pitch "
                          "or yaw, or surge, sway, heave for x, y, z)")
    return DOF_INDEX[key]


def _finite(name, value, positive=False):
    if not math.isfinite(value) or (positive and not value > 0):
        raise Pp3rssError(f"{name} must be a {'positive ' if positive else ''}finite number, "
                          f"got {value!r}")


def custom_motion(home, moves=(), sines=(), duration=None, rate=1000.0, profile="trapezoid",
                  j_max=None, name="custom") -> Motion:
    """A motion about the pose ``home`` (6,): the sum of rest-to-rest ``moves`` and ``sines``
    (several DOFs at once, all starting at t = 0), with exact rates and accelerations.

    moves : :class:`Move` list (trapezoidal velocity, or jerk-limited S-curve with ``j_max``);
    a DOF holds its end value once its moves are done.  sines : :class:`Sine` list (each fades
    in from rest, over one period by default).  The motion starts at rest at ``home`` unless a
    sine has ``fade=0``; it ends at rest only if the sines do.
    duration : length [s]; default (and at least) the longest move's; required with sines only.
    Samples at k / rate for k = 0 .. ceil(T rate): the motion ends on the sample grid, holding
    the final pose after the end of the moves.
    """
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise Pp3rssError(f"sample rate must be a positive number of Hz, got {rate!r}")
    if not moves and not sines:
        raise Pp3rssError("a custom motion needs at least one move or sine")
    T = 0.0
    plans = []
    for mv in moves:
        _finite("amplitude", mv.A)
        if mv.pattern not in PATTERNS:
            raise Pp3rssError(f"unknown move pattern '{mv.pattern}' (expected "
                              f"{', '.join(PATTERNS)})")
        way = [w * mv.A for w in PATTERNS[mv.pattern]]
        _, _, _, Tm = waypoint_profile(np.zeros(1), way, mv.v_max, mv.a_max, profile, j_max)
        plans.append((dof_index(mv.dof), way, mv))
        T = max(T, Tm)
    for sn in sines:
        _finite("sine amplitude", sn.A)
        _finite("sine frequency", sn.f, positive=True)
        _finite("sine phase", sn.phase)
        if sn.fade is not None and not (math.isfinite(sn.fade) and sn.fade >= 0):
            raise Pp3rssError(f"sine fade-in time must be a finite number of seconds >= 0, "
                              f"got {sn.fade!r}")
        dof_index(sn.dof)
    if duration is not None:
        _finite("duration", duration, positive=True)
        T = max(T, float(duration))
    elif not moves:
        raise Pp3rssError("a motion of sines only needs a duration")
    check_size(math.ceil(T * rate - 1e-9) + 1, f"a sample rate of {rate:g} Hz over {T:.4g} s")
    n = int(math.ceil(T * rate - 1e-9))
    t = np.arange(n + 1) / rate
    pose = np.tile(np.asarray(home, dtype=float), (t.size, 1))
    pd = np.zeros_like(pose)
    pdd = np.zeros_like(pose)
    for j, way, mv in plans:
        val, vel, acc, _ = waypoint_profile(t, way, mv.v_max, mv.a_max, profile, j_max)
        pose[:, j] += val
        pd[:, j] += vel
        pdd[:, j] += acc
    for sn in sines:
        j = dof_index(sn.dof)
        val, vel, acc = sn.evaluate(t)
        pose[:, j] += val
        pd[:, j] += vel
        pdd[:, j] += acc
    return Motion(t, pose, pd, pdd, name=name)


def motions_named(names, home, rate=1000.0):
    """Motions from a list of Table 1 names and motion-file paths (default: all six)."""
    from .io import read_motion
    if not names:
        return [test_motion(n, home, rate=rate) for n in TABLE1]
    return [test_motion(n, home, rate=rate) if n.lower() in TABLE1 else read_motion(n)
            for n in names]
