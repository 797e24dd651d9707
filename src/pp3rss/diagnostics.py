"""Plausibility of user input: unit mistakes that would otherwise pass silently.

A motion file in the wrong units is still a valid file: yaw written in degrees into a radians
column gives a 24 rad yaw and 42 rad/s rates, and `pp3rss dynamics` answers 49 kN without a word.
:class:`MotionChecker` warns (:class:`~pp3rss.errors.PlausibilityWarning`; the CLI prints
``pp3rss: warning: ...``) where a motion goes far beyond what a motion platform can do.  The
thresholds are deliberately loose (a factor of several beyond any real platform), so that a
warning almost always means a unit mistake:

============================  =========  ===================================================
quantity                      threshold  why
============================  =========  ===================================================
|roll|, |pitch|               pi/2 rad   beyond 90 deg the platform is on its side (the
                                         Euler rates are singular at |pitch| = pi/2);
                                         motion platforms tilt 20-35 deg; 8 deg written in
                                         a radians column reads 8 rad
|x|, |y|, |z|                 10 m       travels of motion platforms are metres at most;
                                         millimetres in a metres column read 1000x
Euler-angle rates             20 rad/s   ~3 turns/s (190 rpm); platforms turn a few rad/s;
                                         the paper's 42 deg/s written as rad/s reads 42
linear rates                  10 m/s     motion platforms move at ~1 m/s
Euler-angle accelerations     1000 rad/s^2
linear accelerations          100 m/s^2  ~10 g, beyond any motion platform
median time step              >= 0.5 s   a motion sampled below 2 Hz is implausible; a t
                                         column in milliseconds (1 kHz log) reads dt = 1 s
============================  =========  ===================================================

Yaw itself has no threshold: the coaxial rotary actuators give unlimited yaw.
"""
from __future__ import annotations

import warnings

import numpy as np

from .errors import PlausibilityWarning
from .names import DOF_NAMES

#: thresholds of :class:`MotionChecker` (SI), see the module doc
LIMITS = {"tilt": np.pi / 2, "position": 10.0, "angular_rate": 20.0, "linear_rate": 10.0,
          "angular_accel": 1000.0, "linear_accel": 100.0, "time_step": 0.5}


class MotionChecker:
    """Warn once per kind about implausible values of a motion read in pieces.

    source : the file name for the messages.  Call :meth:`update` with each consecutive
    :class:`~pp3rss.trajectory.Motion` piece; warnings are issued at the first piece that shows
    the problem (before any long computation on the motion).
    """

    def __init__(self, source):
        self.source = source
        self.warned = set()
        self.steps_checked = False
        self.t_prev = None

    def _warn(self, kind, text):
        if kind not in self.warned:
            self.warned.add(kind)
            warnings.warn(f"{self.source}: {text}", PlausibilityWarning, stacklevel=4)

    def _first_over(self, values, columns, limit):
        """(column index, sample index) of the largest |value| over ``limit``, or None."""
        a = np.abs(values[:, columns])
        if not np.any(a > limit):
            return None
        k, j = np.unravel_index(np.argmax(a), a.shape)
        return columns[j], k

    def update(self, m):
        t = m.t
        if not self.steps_checked:
            tt = t if self.t_prev is None else np.concatenate([[self.t_prev], t])
            if tt.size >= 2:
                self.steps_checked = tt.size >= 11 or self.steps_checked
                dt = float(np.median(np.diff(tt)))
                if dt >= LIMITS["time_step"]:
                    integral = bool(np.allclose(tt, np.round(tt), rtol=0,
                                                atol=1e-9 * max(1.0, abs(float(tt[-1])))))
                    self._warn("time", f"median time step {dt:g} s ({1 / dt:.3g} Hz): "
                                       f"{'is the t column in milliseconds? ' if integral else ''}"
                                       "t must be in seconds (motion platforms are driven at "
                                       "tens to thousands of Hz)")
            self.t_prev = float(t[-1])
        for kind, arr, cols, limit, unit, hint in (
                ("tilt", m.pose, [3, 4], LIMITS["tilt"], "rad",
                 "beyond +-pi/2 the platform would be on its side; degrees in a radians "
                 "column?"),
                ("position", m.pose, [0, 1, 2], LIMITS["position"], "m",
                 "far beyond a motion platform's travel; millimetres in a metres column?"),
                ("angular_rate", m.pose_dot, [3, 4, 5], LIMITS["angular_rate"], "rad/s",
                 f"beyond {LIMITS['angular_rate']:g} rad/s (3 turns/s); degrees in a radians "
                 "column?"),
                ("linear_rate", m.pose_dot, [0, 1, 2], LIMITS["linear_rate"], "m/s",
                 f"beyond {LIMITS['linear_rate']:g} m/s; millimetres in a metres column?"),
                ("angular_accel", m.pose_ddot, [3, 4, 5], LIMITS["angular_accel"], "rad/s^2",
                 "degrees in a radians column?"),
                ("linear_accel", m.pose_ddot, [0, 1, 2], LIMITS["linear_accel"], "m/s^2",
                 "beyond 10 g; millimetres in a metres column?")):
            if kind in self.warned:
                continue
            hit = self._first_over(arr, cols, limit)
            if hit is None:
                continue
            j, k = hit
            name = DOF_NAMES[j] + {0: "", 1: "_dot", 2: "_ddot"}[0 if arr is m.pose else
                                                              1 if arr is m.pose_dot else 2]
            v = float(arr[k, j])
            extra = f" ({np.degrees(v):.4g} deg)" if unit == "rad" else ""
            self._warn(kind, f"{name} reaches {v:.4g} {unit}{extra} at t = {float(t[k]):.6g} s: "
                             f"{hint} (warning threshold {limit:.4g} {unit})")

    def finish(self):
        """End of the motion (nothing more to check)."""
