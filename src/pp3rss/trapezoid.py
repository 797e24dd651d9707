"""Integrals over time by the trapezoidal rule, for motions fed in consecutive pieces.

int y dt ~ sum_j (t_j+1 - t_j) (y_j + y_j+1) / 2 over the samples t (N,) [s] of a motion; an
RMS is sqrt(int y^2 dt / T), a mean int y dt / T, with T the length of the intervals counted.
:class:`Trapezoid` sums it over consecutive pieces of a long motion (bounded memory), the
interval between the last sample of one piece and the first of the next included, so that the
result does not depend on where the pieces are cut (but for round-off); it can leave out the
intervals that have an undefined end (``valid``).  :func:`trapezoid_weights` gives the weights
w (N,) of the same rule, sum_k w_k y_k, for weighted least squares over a whole motion.

Every RMS, mean and energy of pp3rss over a motion (sizing, motor sizing, the continuous
operating point, the RMS limits of ``check``, the perception metrics and the optimal cueing's
weights) is computed here.
"""
from __future__ import annotations

import numpy as np


def trapezoid_weights(t):
    """Weights w (N,) [s] with sum_k w_k y_k = int y dt by the trapezoidal rule over the
    samples t (N,) [s]: w_0 = h_0 / 2, w_k = (h_k-1 + h_k) / 2, w_N-1 = h_N-2 / 2."""
    t = np.asarray(t, dtype=float)
    w = np.zeros(t.size)
    h = np.diff(t)
    w[:-1] += 0.5 * h
    w[1:] += 0.5 * h
    return w


class Trapezoid:
    """int y dt (...) by the trapezoidal rule over consecutive pieces of a motion.

    ``add(t, y, valid=None)`` adds a piece: t (n,) [s] increasing and after the previous
    piece's, y (n, ...) the integrand (e.g. Q**2 for an RMS), valid (n,) bool (default all):
    intervals with an invalid end are left out (y there is never read, so NaN does no harm).
    ``integral`` (...) [y s] is the sum so far, ``span`` [s] the length of the intervals
    counted, :meth:`mean` integral / span (NaN before any interval), :meth:`rms` of an
    integrand y**2 sqrt(mean).  Each piece (with the last sample of the one before) is summed
    as np.trapezoid sums, so that one piece gives np.trapezoid's number bitwise.
    """

    def __init__(self, shape=()):
        self.integral = np.zeros(shape)
        self.span = 0.0
        self._last = None           # (t, y, valid) of the last sample fed

    def add(self, t, y, valid=None):
        """Add the piece t (n,), y (n, ...), valid (n,) (see the class doc)."""
        t = np.asarray(t, dtype=float)
        y = np.asarray(y, dtype=float)
        if t.size == 0:
            return self
        valid = np.ones(t.size, bool) if valid is None else np.asarray(valid, bool)
        col = (-1,) + (1,) * (y.ndim - 1)           # (n,) -> (n, 1, ...) against y
        y0 = y if valid.all() else np.where(valid.reshape(col), y, 0.0)
        if self._last is not None:          # the interval from the previous piece's last
            tl, yl, vl = self._last
            t, y0, valid = (np.concatenate([[tl], t]), np.concatenate([yl[None], y0]),
                            np.concatenate([[vl], valid]))
        if t.size > 1:
            dt = np.diff(t) * (valid[1:] & valid[:-1])
            self.integral += (0.5 * (y0[1:] + y0[:-1]) * dt.reshape(col)).sum(axis=0)
            self.span += float(dt.sum())
        self._last = (float(t[-1]), np.array(y0[-1], copy=True), bool(valid[-1]))
        return self

    def mean(self):
        """integral / span (...), NaN where no interval was counted."""
        if self.span > 0:
            return self.integral / self.span
        return np.full(np.shape(self.integral), np.nan)

    def rms(self):
        """sqrt(mean) (...): the RMS of x when the integrand fed was x**2."""
        return np.sqrt(self.mean())
