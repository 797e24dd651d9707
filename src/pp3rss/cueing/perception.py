"""What the driver feels on the platform, what the vestibular organs make of it, and how close
both come to the vehicle.

Felt (robot-model.md, vehicle motion file): the specific force at the head and the angular
velocity, both in the platform frame {M},

    f = R^T (a_h - g),   a_h = x_M'' + Omega' x (R h) + Omega x (Omega x (R h)),
    omega = R^T Omega,

with Omega, Omega' from the Euler-angle rates (eq. 2), h the head in {M} and g the robot's
gravity.  The driver faces +x of {M}, so these compare directly with the vehicle's body-frame
f and omega.

Vestibular model (linear, per axis, applied to the deviation from rest):

- otoliths, specific force: ``K (tau_a s + 1) / ((tau_L s + 1)(tau_S s + 1))`` with K = 0.4,
  tau_a = 13.2 s, tau_L = 5.33 s, tau_S = 0.66 s (Young & Meiry 1968, "A revised dynamic
  otolith model", Aerospace Medicine 39; the form and numbers used by Telban & Cardullo 2005,
  "Motion cueing algorithm development: human-centered linear and nonlinear approaches",
  NASA CR-2005-213747);
- semicircular canals, angular velocity: ``tau_a tau_L s^2 / ((tau_a s + 1)(tau_L s + 1)
  (tau_S s + 1))`` with tau_L = 5.73 s, tau_S = 0.005 s, tau_a = 80 s (Telban & Cardullo 2005);
- perception thresholds: 0.17, 0.17, 0.28 m/s^2 for f_x, f_y, f_z and 3.0, 3.6, 2.6 deg/s for
  roll, pitch, yaw rate (Reid & Nahon 1985, "Flight simulation motion-base drive algorithms:
  part 1", UTIAS Report 296).

Every parameter is a key of the [perception] table of the cueing configuration.

Metrics per axis (platform against vehicle, time-weighted by the trapezoidal rule):
RMSE; Pearson correlation (None where a signal is constant); delay, the lag in [-max_delay,
max_delay] that maximises the cross-correlation normalised over the overlap (positive: the
platform lags), refined by a
parabola through the peak (``delay_at_limit`` says the peak is at the end of the range: no
meaningful delay); false cues, the time during which the platform's cue exceeds the
threshold with the opposite sign to the vehicle's (a sign reversal), with the number of episodes
and the largest such cue; spurious cues, the platform's cue above the threshold while the
vehicle's is below it; for the felt signals also the RMSE against the scaled target
(``rmse_target``: the cue the washout was asked for, [scale] and [limit]).
"""
from __future__ import annotations

import numpy as np

from ..rotation import omega_from_euler_rates, rotation_matrix
from ..trapezoid import trapezoid_weights
from . import lti

AXES = ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")


def felt(motion, head, gravity):
    """Specific force at the head and angular velocity, both in {M}, of a platform motion.

    motion : :class:`~pp3rss.trajectory.Motion` (pose, Euler rates and accelerations (N, 6));
    head : (3,) [m] in {M}; gravity : (3,) [m/s^2] in {F}.
    Returns f (N, 3) [m/s^2], omega (N, 3) [rad/s].
    """
    eta = motion.pose[..., 3:6]
    R = rotation_matrix(eta)
    Omega, Omega_dot = omega_from_euler_rates(eta, motion.pose_dot[..., 3:6],
                                              motion.pose_ddot[..., 3:6])
    r = R @ np.asarray(head, dtype=float)
    a_h = (motion.pose_ddot[..., 0:3] + np.cross(Omega_dot, r)
           + np.cross(Omega, np.cross(Omega, r)))
    f = np.einsum("...ji,...j->...i", R, a_h - np.asarray(gravity, dtype=float))
    omega = np.einsum("...ji,...j->...i", R, Omega)
    return f, omega


def perceive(t, signals, cfg_perception):
    """Vestibular estimates (N, 6) of deviations (N, 6) = [f - rest, omega] (see module doc)."""
    c = cfg_perception
    oto = lti.otolith(c["otolith_gain"], c["otolith_tau_a"], c["otolith_tau_l"],
                      c["otolith_tau_s"])
    scc = lti.semicircular_canal(c["canal_tau_l"], c["canal_tau_s"], c["canal_tau_a"])
    out = np.empty_like(signals)
    for j in range(6):
        out[:, j] = lti.simulate(oto if j < 3 else scc, t, signals[:, j])[:, 0]
    return out


def delay(t, platform, vehicle, max_delay):
    """Lag [s] of ``platform`` behind ``vehicle`` at the cross-correlation peak, or None."""
    h = float(np.median(np.diff(t)))
    if not np.allclose(np.diff(t), h, rtol=1e-6, atol=0):
        tu = np.arange(t[0], t[-1] + 0.5 * h, h)
        platform, vehicle = np.interp(tu, t, platform), np.interp(tu, t, vehicle)
    a, b = platform, vehicle              # deviations from rest: no mean removed
    if np.std(a) < 1e-12 or np.std(b) < 1e-12:
        return None
    L = int(min(max_delay / h, a.size - 1))
    # normalised over the overlap, for |lag| <= L: 1 at an exact shift.  The sums
    # sum_i a[i + lag] b[i] of every lag by FFT (scipy.signal.correlate), those of a^2 and b^2
    # over each overlap by cumulative sums
    from scipy.signal import correlate
    n = a.size
    lags = np.arange(-L, L + 1)
    num = correlate(a, b, mode="full", method="fft")[n - 1 - L:n + L]
    ca = np.concatenate([[0.0], np.cumsum(a * a)])
    cb = np.concatenate([[0.0], np.cumsum(b * b)])
    # lag >= 0: a[lag:], b[:n - lag]; lag < 0: a[:n + lag], b[-lag:]
    sa = np.where(lags >= 0, ca[n] - ca[np.clip(lags, 0, n)], ca[np.clip(n + lags, 0, n)])
    sb = np.where(lags >= 0, cb[np.clip(n - lags, 0, n)], cb[n] - cb[np.clip(-lags, 0, n)])
    den = np.sqrt(np.maximum(sa, 0.0) * np.maximum(sb, 0.0))
    c = np.where(den > 1e-300, num / np.where(den > 1e-300, den, 1.0), 0.0)
    k = int(np.argmax(c))
    lag = float(k - L)
    if 0 < k < c.size - 1:
        den = c[k - 1] - 2 * c[k] + c[k + 1]
        if den < 0:
            lag += 0.5 * (c[k - 1] - c[k + 1]) / den
    return lag * h


def _episodes(mask, w, p, thr):
    """{"duration", "episodes", "largest", "threshold"} of the samples in ``mask``."""
    episodes = int(np.count_nonzero(mask[1:] & ~mask[:-1]) + (1 if mask[0] else 0))
    return {"duration": float(np.sum(w[mask])), "episodes": episodes,
            "largest": float(np.abs(p[mask]).max()) if np.any(mask) else 0.0,
            "threshold": float(thr)}


def compare(t, platform, vehicle, thresholds, max_delay, target=None):
    """Per-axis metrics (list of dicts) of platform against vehicle signals (N, 6) that are
    deviations from rest (so that their sign is the direction of the cue).  target : optional
    (N, 6) the scaled cue the washout was asked for (``rmse_target``: the RMSE against it,
    which does not count the scale as an error)."""
    w = trapezoid_weights(t)
    W = w.sum()
    out = {}
    for j, name in enumerate(AXES):
        p, v = platform[:, j], vehicle[:, j]
        rmse = float(np.sqrt(np.sum(w * (p - v) ** 2) / W))
        pm, vm = np.sum(w * p) / W, np.sum(w * v) / W
        sp, sv = np.sqrt(np.sum(w * (p - pm) ** 2) / W), np.sqrt(np.sum(w * (v - vm) ** 2) / W)
        corr = (float(np.sum(w * (p - pm) * (v - vm)) / W / (sp * sv))
                if sp > 1e-12 and sv > 1e-12 else None)
        false = (p * v < 0) & (np.abs(p) > thresholds[j])
        episodes = int(np.count_nonzero(false[1:] & ~false[:-1]) + (1 if false[0] else 0))
        # spurious: felt above threshold while the vehicle's is below it
        spurious = (np.abs(p) > thresholds[j]) & (np.abs(v) <= thresholds[j])
        lag = delay(t, p, v, max_delay)
        out[name] = {
            "rmse": rmse, "correlation": corr, "delay": lag,
            "delay_at_limit": bool(lag is not None and abs(lag) >= max_delay - 1.5 * float(
                np.median(np.diff(t)))),
            "false_cues": {"duration": float(np.sum(w[false])), "episodes": episodes,
                           "largest": float(np.abs(p[false]).max()) if np.any(false) else 0.0,
                           "threshold": float(thresholds[j])},
            "spurious_cues": _episodes(spurious, w, p, thresholds[j]),
            "peak_platform": float(np.abs(p).max()), "peak_vehicle": float(np.abs(v).max()),
        }
        if target is not None:
            out[name]["rmse_target"] = float(np.sqrt(np.sum(w * (p - target[:, j]) ** 2) / W))
    return out


def evaluate(vehicle, motion, cfg, gravity, home):
    """Felt and perceived metrics of a platform motion against the vehicle.

    Returns (metrics dict {"felt": ..., "perceived": ...}, signals dict with the arrays
    felt_vehicle, felt_platform, perceived_vehicle, perceived_platform (N, 6) deviations from
    rest).  The platform's rest is the felt specific force at the home pose,
    R_home^T (-g); the vehicle's is (0, 0, 9.81).
    """
    plat = felt_deviation(motion, cfg, gravity, home)
    return evaluate_signals(vehicle.t, plat, vehicle_deviation(vehicle), cfg)


def felt_deviation(motion, cfg, gravity, home):
    """The felt signals of a platform motion (piece) as deviations from its rest (N, 6):
    [f - R_home^T (-g), omega] (sample by sample: a piece gives the rows of the whole)."""
    f_p, w_p = felt(motion, cfg[""]["head"], gravity)
    R_home = rotation_matrix(np.asarray(home, float)[3:6])
    rest_p = R_home.T @ (-np.asarray(gravity, dtype=float))
    return np.concatenate([f_p - rest_p, w_p], axis=-1)


def vehicle_deviation(vehicle):
    """The vehicle's felt signals as deviations from rest (N, 6): [f - (0, 0, 9.81), omega]."""
    from .vehicle import G_VEHICLE
    return np.concatenate([vehicle.f - np.array([0.0, 0.0, G_VEHICLE]), vehicle.omega],
                          axis=-1)


def evaluate_signals(t, plat, veh, cfg):
    """:func:`evaluate` from the felt signals (N, 6) of the platform and the vehicle
    (:func:`felt_deviation`, :func:`vehicle_deviation`) at the times t (N,): the metrics need
    the whole signals (the delay's cross-correlation, the means of the correlation)."""
    pc = cfg["perception"]
    thr = np.concatenate([pc["f_threshold"], pc["omega_threshold"]])
    md = cfg["metrics"]["max_delay"]
    perc_p = perceive(t, plat, pc)
    perc_v = perceive(t, veh, pc)
    # the scaled cue the washout is asked for (cfg [scale] and [limit], body frame)
    target = np.concatenate([np.clip(veh[:, :3] * cfg["scale"]["f"], -cfg["limit"]["f"],
                                     cfg["limit"]["f"]),
                             np.clip(veh[:, 3:] * cfg["scale"]["omega"], -cfg["limit"]["omega"],
                                     cfg["limit"]["omega"])], axis=-1)
    metrics = {"felt": compare(t, plat, veh, thr, md, target=target),
               "perceived": compare(t, perc_p, perc_v, thr, md)}
    signals = {"felt_vehicle": veh, "felt_platform": plat, "perceived_vehicle": perc_v,
               "perceived_platform": perc_p}
    return metrics, signals
