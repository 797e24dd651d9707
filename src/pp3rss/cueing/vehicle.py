"""Vehicle motion files (the input of motion cueing) and standard cueing test drives.

Vehicle motion file (robot-model.md): CSV ``t, f_x, f_y, f_z, omega_x, omega_y, omega_z``:
the specific force at the driver's head (acceleration minus gravity) [m/s^2] and the angular
velocity [rad/s], both in the vehicle's body frame (x forward, y left, z up); a vehicle at rest
on level ground reads f = (0, 0, 9.81).  Time strictly increasing, at least two rows.

Test drives (``pp3rss vehicle NAME``) are planar: a point moving along a path with speed v(t)
and curvature kappa(t) (no sideslip, no body roll or pitch) has, in its body frame,

    f = (v', v^2 kappa, g),    omega = (0, 0, v kappa),

since its acceleration is v' along the path and v^2 kappa towards the centre of curvature (to
the left for kappa > 0).  Onsets are quintic smooth steps (continuous up to the second
derivative), so every drive starts at rest (f = (0, 0, g), omega = 0) and is smooth.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataFileError, Pp3rssError

#: the vehicle file's constant of gravity: f = (0, 0, G_VEHICLE) at rest [m/s^2]
G_VEHICLE = 9.81
F_COLUMNS = ["f_x", "f_y", "f_z"]
OMEGA_COLUMNS = ["omega_x", "omega_y", "omega_z"]
VEHICLE_COLUMNS = ["t"] + F_COLUMNS + OMEGA_COLUMNS


@dataclass
class VehicleMotion:
    """A vehicle's motion at the driver's head: t (N,) [s], f (N, 3) specific force [m/s^2],
    omega (N, 3) angular velocity [rad/s], both in the body frame (x forward, y left, z up)."""

    t: np.ndarray
    f: np.ndarray
    omega: np.ndarray
    name: str = ""
    source: str = ""

    @property
    def cue(self):
        """The specific-force cue f - (0, 0, 9.81) (N, 3): zero for a vehicle at rest."""
        return self.f - np.array([0.0, 0.0, G_VEHICLE])


def read_vehicle(path) -> VehicleMotion:
    """Read a vehicle motion file; malformed input raises :class:`DataFileError` naming the
    file, line, time and column (missing column, non-numeric or non-finite cell, time not
    strictly increasing, fewer than two rows)."""
    from ..io import read_table
    cols = read_table(path, [["t"], F_COLUMNS, OMEGA_COLUMNS])
    t = cols["t"]
    if t.size < 2:
        raise DataFileError(f"{path}: {t.size} data row; a vehicle motion needs at least two")
    return VehicleMotion(t, np.stack([cols[c] for c in F_COLUMNS], axis=-1),
                         np.stack([cols[c] for c in OMEGA_COLUMNS], axis=-1),
                         name="stdin" if str(path) == "-" else Path(path).stem, source=str(path))


#: largest plausible |angular rate| of a driven vehicle [rad/s] (above: deg/s?)
OMEGA_PLAUSIBLE = 5.0


def plausibility(v: VehicleMotion):
    """Warnings (list of str) about a vehicle motion in the wrong units or convention, each
    naming the column, the value, its time and the likely cause: f_z far from +9.81 where the
    vehicle is otherwise still ("acceleration instead of specific force?"), a specific force
    that looks like g (f_z near 1), f_z near -9.81 (z down?), angular rates that look like
    deg/s (|omega| above :data:`OMEGA_PLAUSIBLE` rad/s)."""
    out = []
    fz = v.f[:, 2]
    k = int(np.argmin(np.abs(fz - np.median(fz))))
    med = float(np.median(fz))
    at = f"(median of {fz.size} samples; e.g. t = {v.t[k]:.6g} s)"
    if 0.7 <= med <= 1.3:
        out.append(f"f_z = {med:.4g} {at}: specific force in g? (at rest f_z = +9.81 m/s^2; "
                   "pp3rss cue --units g converts)")
    elif -11.0 <= med <= -8.5:
        out.append(f"f_z = {med:.4g} {at}: z axis down? (the body frame is z up: at rest "
                   "f_z = +9.81 m/s^2)")
    elif abs(med) < 3.0:
        out.append(f"f_z = {med:.4g} {at}: acceleration instead of specific force? (the "
                   "specific force is acceleration minus gravity: at rest f_z = +9.81 m/s^2)")
    w = np.abs(v.omega)
    j = int(np.argmax(w.max(axis=0)))
    if w[:, j].max() > OMEGA_PLAUSIBLE:
        kk = int(np.argmax(w[:, j]))
        out.append(f"{OMEGA_COLUMNS[j]} = {v.omega[kk, j]:.4g} rad/s at t = {v.t[kk]:.6g} s: "
                   f"deg/s? (a car rarely turns faster than {OMEGA_PLAUSIBLE:g} rad/s; "
                   "pp3rss cue --deg converts)")
    return out


def converted(v: VehicleMotion, units="SI", deg=False):
    """The vehicle motion with its specific force from g to m/s^2 (units "g") and its angular
    rates from deg/s to rad/s (deg True)."""
    f = v.f * G_VEHICLE if units == "g" else v.f
    w = np.radians(v.omega) if deg else v.omega
    return VehicleMotion(v.t, f, w, v.name, v.source)


def write_vehicle(path, v: VehicleMotion):
    """Write a vehicle motion file atomically (full precision)."""
    from ..io import write_table
    write_table(path, VEHICLE_COLUMNS, np.column_stack([v.t, v.f, v.omega]))


# --- test drives ---------------------------------------------------------------------------------

def smoothstep(t, t0, duration):
    """Quintic smooth step 0 -> 1 on [t0, t0 + duration] (C2), and its first derivative."""
    s = np.clip((np.asarray(t, float) - t0) / duration, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s ** 2), 30 * s ** 2 * (1 - s) ** 2 / duration


def planar(t, v, v_dot, kappa, name):
    """Vehicle motion of a point on a planar path: f = (v', v^2 kappa, g), omega = (0, 0, v kappa).

    t, v [m/s], v_dot [m/s^2], kappa [1/m] : (N,)
    """
    f = np.column_stack([v_dot, v ** 2 * kappa, np.full(t.size, G_VEHICLE)])
    omega = np.column_stack([np.zeros(t.size), np.zeros(t.size), v * kappa])
    return VehicleMotion(np.asarray(t, float), f, omega, name=name, source=f"pp3rss vehicle {name}")


#: name -> (description, defaults); every drive accepts duration [s] and rate [Hz]
DRIVES = {
    "rest": ("at rest: f = (0, 0, 9.81), omega = 0", {"duration": 10.0}),
    "surge-step": ("a sustained forward acceleration (amplitude m/s^2) from t = start, "
                   "reached over ramp s", {"duration": 30.0, "amplitude": 2.0, "start": 1.0,
                                           "ramp": 0.5}),
    "braking": ("from speed m/s, brake at amplitude m/s^2 from t = start until the vehicle stops",
                {"duration": 12.0, "speed": 20.0, "amplitude": 5.0, "start": 1.0, "ramp": 0.4}),
    "lane-change": ("at speed m/s, one period (period s) of a sine of lateral acceleration "
                    "(amplitude m/s^2) from t = start", {"duration": 10.0, "speed": 20.0,
                                                         "amplitude": 1.5, "period": 4.0,
                                                         "start": 2.0}),
    "turn": ("a constant-radius turn (radius m, to the left; negative: right) at speed m/s, "
             "entered and left over ramp s, held for period s",
             {"duration": 16.0, "speed": 15.0, "radius": 50.0, "start": 2.0, "ramp": 1.5,
              "period": 8.0}),
    "brake-turn": ("braking (amplitude m/s^2) from speed m/s to half of it while turning into a "
                   "curve of radius m, then holding the curve for period s",
                   {"duration": 14.0, "speed": 25.0, "amplitude": 5.0, "radius": 40.0,
                    "start": 2.0, "ramp": 0.5, "period": 4.0}),
    "sine-sweep": ("a linear chirp from f0 to f1 Hz of amplitude (m/s^2 or rad/s) on one "
                   "axis (f_x ... omega_z), faded in and out over ramp s",
                   {"duration": 60.0, "amplitude": 1.0, "axis": "f_x", "f0": 0.05, "f1": 2.0,
                    "ramp": 2.0}),
}
OPTIONS = ("duration", "rate", "amplitude", "speed", "radius", "start", "ramp", "period",
           "axis", "f0", "f1")


def test_drive(name, **options) -> VehicleMotion:
    """A standard cueing test drive (see :data:`DRIVES`); options override its defaults:
    duration [s], rate [Hz] (default 100), amplitude, speed [m/s], radius [m], start [s],
    ramp [s], period [s], axis, f0, f1 [Hz].  Unknown names, options that the drive does not
    take, and non-positive values raise :class:`Pp3rssError`."""
    if name not in DRIVES:
        raise Pp3rssError(f"unknown vehicle drive {name!r} (expected one of {', '.join(DRIVES)})")
    desc, defaults = DRIVES[name]
    o = dict(defaults, rate=100.0)
    for key, value in options.items():
        if value is None:
            continue
        if key not in o:
            raise Pp3rssError(f"vehicle drive {name!r} takes no option '{key}' (it takes "
                              f"{', '.join(sorted(o))})")
        if key != "axis":
            value = float(value)
            if not np.isfinite(value):
                raise Pp3rssError(f"vehicle drive option '{key}' must be finite, got {value!r}")
            if value <= 0 and key not in ("radius", "amplitude", "start"):
                raise Pp3rssError(f"vehicle drive option '{key}' must be > 0, got {value!r}")
            if key == "start" and value < 0:
                raise Pp3rssError(f"vehicle drive option 'start' must be >= 0, got {value!r}")
        o[key] = value
    n = int(round(o["duration"] * o["rate"])) + 1
    if n < 2:
        raise Pp3rssError("vehicle drive: duration x rate gives fewer than two samples")
    t = np.arange(n) / o["rate"]
    zero = np.zeros(n)
    if name == "rest":
        return planar(t, zero, zero, zero, name)
    if name == "surge-step":
        s, _ = smoothstep(t, o["start"], o["ramp"])
        return planar(t, zero, o["amplitude"] * s, zero, name)
    if name == "braking":
        A, v0 = o["amplitude"], o["speed"]
        if A <= 0:
            raise Pp3rssError("vehicle drive option 'amplitude' (deceleration) must be > 0")
        t2 = o["start"] + v0 / A            # symmetric ramps: the speed reaches 0 after the release
        s1, _ = smoothstep(t, o["start"], o["ramp"])
        s2, _ = smoothstep(t, t2, o["ramp"])
        v_dot = -A * (s1 - s2)
        v = v0 - A * _smoothstep_integral(t, o["start"], o["ramp"]) \
            + A * _smoothstep_integral(t, t2, o["ramp"])
        return planar(t, np.maximum(v, 0.0), v_dot, zero, name)
    if name == "lane-change":
        v = np.full(n, o["speed"])
        tau = (t - o["start"]) / o["period"]
        inside = (tau >= 0) & (tau <= 1)
        kappa = np.where(inside, o["amplitude"] / o["speed"] ** 2 * np.sin(2 * np.pi * tau), 0.0)
        return planar(t, v, zero, kappa, name)
    if name == "turn":
        if o["radius"] == 0:
            raise Pp3rssError("vehicle drive option 'radius' must not be 0")
        s_in, _ = smoothstep(t, o["start"], o["ramp"])
        s_out, _ = smoothstep(t, o["start"] + o["ramp"] + o["period"], o["ramp"])
        return planar(t, np.full(n, o["speed"]), zero, (s_in - s_out) / o["radius"], name)
    if name == "brake-turn":
        if o["radius"] == 0 or o["amplitude"] <= 0:
            raise Pp3rssError("vehicle drive: 'radius' must not be 0 and 'amplitude' must be > 0")
        A, v0 = o["amplitude"], o["speed"]
        t2 = o["start"] + 0.5 * v0 / A
        s1, _ = smoothstep(t, o["start"], o["ramp"])
        s2, _ = smoothstep(t, t2, o["ramp"])
        v_dot = -A * (s1 - s2)
        v = v0 - A * _smoothstep_integral(t, o["start"], o["ramp"]) \
            + A * _smoothstep_integral(t, t2, o["ramp"])
        k_in, _ = smoothstep(t, o["start"] + 0.5 * (t2 - o["start"]), t2 - o["start"])
        k_out, _ = smoothstep(t, t2 + o["ramp"] + o["period"], 2 * o["ramp"])
        return planar(t, v, v_dot, (k_in - k_out) / o["radius"], name)
    # sine sweep
    axes = ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")
    if o["axis"] not in axes:
        raise Pp3rssError(f"vehicle drive option 'axis' must be one of {', '.join(axes)}, "
                          f"got {o['axis']!r}")
    T = o["duration"]
    phase = 2 * np.pi * (o["f0"] * t + 0.5 * (o["f1"] - o["f0"]) * t ** 2 / T)
    fade = smoothstep(t, 0.0, o["ramp"])[0] * (1 - smoothstep(t, T - o["ramp"], o["ramp"])[0])
    signal = o["amplitude"] * fade * np.sin(phase)
    v = planar(t, zero, zero, zero, name)
    j = axes.index(o["axis"])
    (v.f if j < 3 else v.omega)[:, j % 3] += signal
    return v


def _smoothstep_integral(t, t0, duration):
    """Integral of :func:`smoothstep` from -inf to t (exact)."""
    s = np.clip((np.asarray(t, float) - t0) / duration, 0.0, 1.0)
    inside = duration * (2.5 * s ** 4 - 3 * s ** 5 + s ** 6)
    return np.where(t > t0 + duration, 0.5 * duration + (t - t0 - duration), inside)
test_drive.__test__ = False  # not a pytest test
