"""The classical washout one sample at a time, with state: the live loop's cueing step.

:class:`OnlineClassical` runs the filters of :func:`pp3rss.cueing.washout.classical` (same
configuration, same channels, same discretisation) causally: each call of :meth:`step` takes
the vehicle's specific force and angular velocity at one time and returns the desired platform
state there.  Every linear filter advances by the exact first-order-hold step of
:mod:`pp3rss.cueing.lti` (the input linear between two calls, ``x1 = Phi x0 + G0 u0 + G1 u1``,
its matrices by the same compiled discretisation, cached per step length), and the tilt's rate
limiter by the same RK4 on the same refined grid (``2 ceil(h / tilt.substep)`` parts per
interval, the low pass exact at every stage time).  So on a vehicle's own sample times the
output equals the batch filters' desired platform motion to round-off (tested), without the
batch's look at the whole drive: no prescale, no adaptive gains (all 1), no move home at the
end (the live loop has its own states for that).  The arithmetic of one sample is one compiled
loop (:mod:`pp3rss.cueing._online_kernels`): a few tens of microseconds a sample, most of it
the call.
"""
from __future__ import annotations

import math

import numpy as np

from ..rotation import rotation_matrix
from . import lti
from .washout import TILT_RANGE_FRACTION, TILT_STROKE_FRACTION, robot_gravity


def _blocks(systems, inputs, n_in):
    """The single-input systems stacked block-diagonally: (A, B (n, n_in), C, D (p, n_in)),
    system k driven by input ``inputs[k]``."""
    A = [np.asarray(x.A, float) for x in systems]
    n = sum(a.shape[0] for a in A)
    p = sum(np.asarray(x.C).shape[0] for x in systems)
    AA, BB = np.zeros((n, n)), np.zeros((n, n_in))
    CC, DD = np.zeros((p, n)), np.zeros((p, n_in))
    i = o = 0
    for x, k in zip(systems, inputs):
        m, q = x.A.shape[0], x.C.shape[0]
        AA[i:i + m, i:i + m] = x.A
        BB[i:i + m, k] = np.asarray(x.B, float)[:, 0]
        CC[o:o + q, i:i + m] = x.C
        DD[o:o + q, k] = np.asarray(x.D, float)[:, 0]
        i += m
        o += q
    return AA, BB, CC, DD


def _foh(A, B, h):
    """(Phi, G0, G1) of a stacked system for a step h, by the compiled discretisation of
    :func:`pp3rss.cueing.lti.simulate` (block-diagonal in, block-diagonal out)."""
    from ._loops import run_foh_steps
    Phi, G0, G1 = run_foh_steps(A, B, np.array([float(h)]))
    return np.ascontiguousarray(Phi[0]), np.ascontiguousarray(G0[0]), np.ascontiguousarray(G1[0])


class OnlineClassical:
    """Classical washout of :func:`pp3rss.cueing.washout.classical`, causal and stateful.

    robot : :class:`~pp3rss.Robot`; cfg : cueing configuration (:mod:`pp3rss.cueing.config`);
    workspace : the :class:`~pp3rss.cueing.workspace.Workspace` that limits the tilt targets
    (as ``cue`` passes it; None: the configuration's angle limit alone).

    :meth:`step` (t [s], f (3,) [m/s^2], omega (3,) [rad/s]) -> (pose, pose_dot, pose_ddot),
    each (6,), the desired platform state at t (Euler-angle rates); times must increase.
    :meth:`reset` returns every filter to its rest state (the next step is a first sample).
    """

    def __init__(self, robot, cfg, workspace=None):
        self.cfg = cfg
        self.g_vec = np.asarray(robot.params.gravity, dtype=float)
        self.g = robot_gravity(robot)
        self.home = np.asarray(robot.home, dtype=float)
        self.head = np.asarray(cfg[""]["head"], dtype=float)
        self.centre = cfg[""]["centre"]
        tau = cfg["rotational"]["prefilter"]
        yc = cfg["yaw"]
        rc = cfg["rotational"]
        tc = cfg["tilt"]
        tr = cfg["translational"]
        # yaw (input omega^_z) and the roll and pitch high passes (omega^_x, omega^_y)
        self._rot = _blocks([lti.rotational_highpass(yc["omega"], yc["zeta"], tau)
                             if yc["washout"] else lti.integrator_lowpass(tau)]
                            + [lti.rotational_highpass(rc["omega"][j], rc["zeta"][j], tau)
                               for j in range(2)], [2, 0, 1], 3)
        self._lp = _blocks([lti.lowpass2(tc["omega"], tc["zeta"])] * 2, [0, 1], 2)
        self._tr = _blocks([lti.translational_highpass(tr["omega"][i], tr["zeta"][i],
                                                       tr["omega_b"][i]) for i in range(3)],
                           [0, 1, 2], 3)
        self._cache = {}
        self.yawed = tr["frame"] == "yaw"
        self.r, self.tau_t, self.substep = tc["rate_limit"], tc["tracking"], tc["substep"]
        self.c = 1.0 / (self.r * self.tau_t)
        self.lim = self._tilt_limits(workspace)
        self.f_scale, self.f_limit = cfg["scale"]["f"], cfg["limit"]["f"]
        self.w_scale, self.w_limit = cfg["scale"]["omega"], cfg["limit"]["omega"]
        R_home = rotation_matrix(self.home[3:6])
        self.R_home = R_home
        self.f_rest = R_home.T @ (-self.g_vec)
        self.rest_term = R_home @ self.f_rest
        w0 = R_home @ self.head          # the head's offset at home (before the yaw)
        self._K = np.concatenate([self.home, self.head, w0, self.rest_term, self.f_rest,
                                  [self.g, self.r, self.c, self.tau_t,
                                   (1 if self.yawed else 0) + (2 if self.centre == "head"
                                                               else 0)]])
        self._lim = np.concatenate([self.lim[0], self.lim[1]]).astype(float)
        self._out = np.zeros((3, 6))
        self._fv = np.zeros((2, 3))
        from ._online_kernels import step          # imports numba: on first use
        self._kernel = step
        self._scale = np.concatenate([self.f_scale, self.f_limit, self.w_scale,
                                      self.w_limit]).astype(float)
        self.reset()

    def _tilt_limits(self, workspace):
        """(below, above) limits of the tilt targets, each (2,) for (roll, pitch): the same
        rule as :func:`pp3rss.cueing.washout.tilt_channel`."""
        lim = self.cfg["tilt"]["angle_limit"]
        lim = (np.full(2, lim), np.full(2, lim))
        if workspace is not None:
            k = TILT_RANGE_FRACTION
            lim = (np.minimum(lim[0], -k * workspace.lower[3:5]),
                   np.minimum(lim[1], k * workspace.upper[3:5]))
            hz = float(self.head[2])
            if self.centre == "head" and hz > 0:
                def ang(d):
                    return np.arcsin(np.clip(TILT_STROKE_FRACTION * np.abs(d) / hz, 0.0, 1.0))
                lo, hi = workspace.lower, workspace.upper
                lim = (np.minimum(lim[0], [ang(lo[1]), ang(hi[0])]),
                       np.minimum(lim[1], [ang(hi[1]), ang(lo[0])]))
        return lim

    def reset(self):
        """Every filter at rest; the next :meth:`step` is a first sample."""
        self._x = [np.zeros(self._rot[0].shape[0]), np.zeros(4), np.zeros(9)]
        self.t = None
        # fc, wc, a_I of the last sample, the tilt (roll, pitch) of the rate limiter, its
        # target and the target's rate (0 at a first sample: the low pass at rest has no
        # feedthrough)
        self._S = np.zeros(16)

    def _matrices(self, h, n_rk):
        key = (round(h, 13), n_rk)
        m = self._cache.get(key)
        if m is None:
            if len(self._cache) > 64:          # a jittered input: keep the cache bounded
                self._cache.clear()
            m = (_foh(self._rot[0], self._rot[1], h), _foh(self._lp[0], self._lp[1],
                                                            h / (2 * n_rk)),
                 _foh(self._tr[0], self._tr[1], h))
            self._cache[key] = m
        return m

    def step(self, t, f, omega, h=None):
        """The desired platform state (pose, pose_dot, pose_ddot) (6,) each at time t [s] for
        the vehicle's specific force f (3,) [m/s^2] and angular velocity omega (3,) [rad/s]
        (body frame), the input taken linear since the previous call.  h : the step since the
        previous call [s] (default t minus its time; a fixed-rate caller gives its period, so
        that one discretisation serves every step)."""
        first = self.t is None
        if h is None:
            h = 0.0 if first else float(t) - self.t
        if not first and not h > 0:
            raise ValueError(f"online cueing: time {t!r} does not increase (last {self.t!r})")
        n_rk = 1 if first else max(1, math.ceil(h / self.substep - 1e-9))
        if first:
            rot = (np.eye(self._x[0].size), np.zeros((self._x[0].size, 3)),
                   np.zeros((self._x[0].size, 3)))
            lp = (np.eye(4), np.zeros((4, 2)), np.zeros((4, 2)))
            tr = (np.eye(9), np.zeros((9, 3)), np.zeros((9, 3)))
        else:
            rot, lp, tr = self._matrices(h, n_rk)
        step = self._kernel
        fv = self._fv
        fv[0, :] = f
        fv[1, :] = omega
        out = step(first, float(h), n_rk, fv[0], fv[1], self._scale,
                   *rot, self._rot[2], self._rot[3], self._x[0],
                   *lp, self._x[1], *tr, self._tr[2], self._tr[3], self._x[2],
                   self._S, self._K, self._lim, self._out)
        self.t = float(t)
        return out[0].copy(), out[1].copy(), out[2].copy()

    @property
    def tilt(self):
        """(roll, pitch) [rad] of the tilt coordination's rate limiter."""
        return self._S[9:11].copy()
