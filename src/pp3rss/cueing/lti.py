"""The linear filters of motion cueing as continuous-time state-space systems, and their exact
simulation on a (possibly non-uniform) time grid.

Every filter is a :class:`scipy.signal.StateSpace` ``x' = A x + B u, y = C x + D u``.
Discretisation: **exact for a first-order-hold input** (``u`` linear between samples, the
"foh" method of :func:`scipy.signal.cont2discrete`, extended to a different step on every
interval).  On an interval of length h, with the augmented matrix

    M = [[A, B, 0], [0, 0, I], [0, 0, 0]],   expm(M h) = [[Phi, G1, G2], [0, I, h I], [0, 0, I]]

the state after the step is ``x1 = Phi x0 + G1 u0 + G2 (u1 - u0) / h`` (the augmented state
``[x; u; u']`` with constant ``u'`` integrates exactly).  The outputs at the samples are the
exact values of the continuous-time system driven by the piecewise-linear input, so outputs
that are a signal and its derivatives (position, velocity, acceleration) stay exact
derivatives of each other.

Filters (Laplace variable s; every one starts at rest, x = 0, for input 0):

- :func:`highpass3`, the translational washout and the rotational channel: input u, states
  xi = (z, z', z'') of ``den(s) z = u`` with ``den(s) = (s^2 + 2 zeta w s + w^2)(s + p)``;
  outputs ``[g z', g z'', g z''']``, i.e. ``y0(s)/u(s) = g s / den(s)``:

  * translational (Reid & Nahon 1985; third order so that a sustained acceleration returns the
    table to neutral): g = 1, p = w_b, ``y0 = [s^2 / (s^2 + 2 zeta w s + w^2)]
    [s / (s + w_b)] a / s^2`` is the position, y1 the velocity, y2 the acceleration;
  * rotational (roll/pitch rate high pass after a first-order low-pass prefilter of time
    constant tau): g = p = 1/tau, ``y0 = [1/(tau s + 1)] [s^2 / (s^2 + 2 zeta w s + w^2)]
    omega / s`` is the angle, y1 its rate, y2 its acceleration.

- :func:`integrator_lowpass`: yaw following the vehicle, ``y0 = omega / (s (tau s + 1))``
  (unlimited yaw); outputs angle, rate, acceleration.
- :func:`lowpass2`: tilt coordination, ``y0 = w^2 / (s^2 + 2 zeta w s + w^2) u``, outputs the
  low-passed signal and its derivative.
- :func:`otolith` and :func:`semicircular_canal`: the vestibular models of
  :mod:`pp3rss.cueing.perception`.
"""
from __future__ import annotations

import threading

import numpy as np


def _ss(A, B, C, D):
    from scipy.signal import StateSpace
    return StateSpace(np.atleast_2d(np.asarray(A, float)), np.asarray(B, float).reshape(-1, 1),
                      np.atleast_2d(np.asarray(C, float)), np.asarray(D, float).reshape(-1, 1))


def highpass3(omega, zeta, pole, gain=1.0):
    """``g s / ((s^2 + 2 zeta omega s + omega^2)(s + pole))`` and its first two derivatives.

    omega [rad/s], zeta [-], pole [1/s] > 0, gain g.  Returns a StateSpace with one input and
    three outputs (y0, y0', y0''); see the module docstring.
    """
    c2 = 2 * zeta * omega + pole
    c1 = omega ** 2 + 2 * zeta * omega * pole
    c0 = omega ** 2 * pole
    A = [[0, 1, 0], [0, 0, 1], [-c0, -c1, -c2]]
    B = [0, 0, 1]
    C = gain * np.array([[0, 1, 0], [0, 0, 1], [-c0, -c1, -c2]])
    D = gain * np.array([0, 0, 1.0])
    return _ss(A, B, C, D)


def translational_highpass(omega, zeta, omega_b):
    """Third-order translational washout: acceleration in, (position, velocity, acceleration)
    out; ``p(s)/a(s) = s / ((s^2 + 2 zeta omega s + omega^2)(s + omega_b))``."""
    return highpass3(omega, zeta, omega_b, 1.0)


def rotational_highpass(omega, zeta, tau):
    """Rate prefilter ``1/(tau s + 1)``, second-order high pass on the rate, integrated:
    angular rate in, (angle, rate, acceleration) out; ``angle(s)/omega(s) =
    s / ((s^2 + 2 zeta omega s + omega^2)(tau s + 1))``."""
    return highpass3(omega, zeta, 1.0 / tau, 1.0 / tau)


def integrator_lowpass(tau):
    """``angle(s)/omega(s) = 1 / (s (tau s + 1))``: states (angle, rate), outputs angle, rate,
    acceleration ``(omega - rate) / tau``."""
    A = [[0, 1], [0, -1.0 / tau]]
    B = [0, 1.0 / tau]
    C = [[1, 0], [0, 1], [0, -1.0 / tau]]
    D = [0, 0, 1.0 / tau]
    return _ss(A, B, C, D)


def lowpass2(omega, zeta):
    """``omega^2 / (s^2 + 2 zeta omega s + omega^2)``: outputs y and y' (the states)."""
    A = [[0, 1], [-omega ** 2, -2 * zeta * omega]]
    B = [0, omega ** 2]
    return _ss(A, B, np.eye(2), [0, 0])


def otolith(gain, tau_a, tau_l, tau_s):
    """Otolith model ``K (tau_a s + 1) / ((tau_l s + 1)(tau_s s + 1))`` (Young & Meiry 1968;
    parameters of Telban & Cardullo 2005), specific force in, afferent estimate out."""
    from scipy.signal import TransferFunction
    num = [gain * tau_a, gain]
    den = np.polymul([tau_l, 1.0], [tau_s, 1.0])
    return TransferFunction(num, den).to_ss()


def semicircular_canal(tau_l, tau_s, tau_a):
    """Semicircular-canal model ``tau_a tau_l s^2 / ((tau_a s + 1)(tau_l s + 1)(tau_s s + 1))``
    (Telban & Cardullo 2005, with adaptation), angular velocity in, estimate out."""
    from scipy.signal import TransferFunction
    den = np.polymul(np.polymul([tau_a, 1.0], [tau_l, 1.0]), [tau_s, 1.0])
    return TransferFunction([tau_a * tau_l, 0.0, 0.0], den).to_ss()


def transfer_function(sys, index=0):
    """(num, den) polynomial coefficients of output ``index`` of a single-input system."""
    from scipy.signal import ss2tf
    num, den = ss2tf(sys.A, sys.B, sys.C, sys.D)
    return np.atleast_2d(num)[index], den


# --- exact simulation ---------------------------------------------------------------------------

def foh_matrices(A, B, h):
    """(Phi, G0, G1) with ``x1 = Phi x0 + G0 u0 + G1 u1`` exact for u linear on [0, h]."""
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = A * h
    M[:n, n:n + m] = B * h
    M[n:n + m, n + m:] = np.eye(m)        # d(u)/d(tau) = u' h, with tau = t / h
    E = expm_small(M)
    Phi, G1, G2 = E[:n, :n], E[:n, n:n + m], E[:n, n + m:]
    # expm of [[A h, B h, 0], [0, 0, I], [0, 0, 0]] over unit "time": G1 multiplies u0 and G2
    # multiplies (u1 - u0)
    return Phi, G1 - G2, G2


def expm_small(M):
    """exp(M) of a small matrix by scaling and squaring of its Taylor series: M / 2^s with
    ||M / 2^s||_1 <= 1/4, 14 terms (truncation below 1e-20 relative), then s squarings.

    Plain numpy products: scipy.linalg.expm's LAPACK calls can take milliseconds each for a
    7 x 7 matrix when the BLAS threads compete for busy cores (seen here), and a drive with
    jittered sample times needs one per distinct step.  Checked against scipy's FOH in the
    tests.
    """
    norm = np.abs(M).sum(axis=0).max()
    s = max(0, int(np.ceil(np.log2(norm / 0.25)))) if norm > 0 else 0
    X = M / 2.0 ** s
    E = np.eye(M.shape[0])
    term = np.eye(M.shape[0])
    for k in range(1, 15):
        term = term @ X / k
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def _step_groups(h, t_scale=0.0):
    """Group the steps h (K,) that agree to 1e-12 relative: (unique steps, index per step).
    Steps within 4 ulp of the times' magnitude ``t_scale`` of each other are one step: the
    differences of a regular clock ``arange(n) / rate`` differ by that round-off of the times
    themselves (2e-11 of a 10 ms step at 600 s), which the 1e-12 test alone took for a jittered
    clock (a sort of every step)."""
    tol = max(1e-12 * h.max(), 4.0 * np.finfo(float).eps * t_scale)
    if h.max() - h.min() <= tol:                  # regular sampling: one group, no sort
        return h[:1], np.zeros(h.size, dtype=np.intp)
    key = np.round(h / h.max(), 12)
    uniq, inverse = np.unique(key, return_inverse=True)
    first = np.zeros(uniq.size, dtype=int)
    first[inverse[::-1]] = np.arange(h.size)[::-1]       # first step of each group
    return h[first], inverse


#: the discretisations of the last few (system, clock) pairs (:func:`_discretised`)
_CACHE = {}
_CACHE_SIZE = 8
_LOCK = threading.Lock()


def _discretised(A, B, t, h):
    """(Phi, G0, G1, group) of :func:`simulate` for the clock t (steps h), cached: the same
    filters on the same clock (the vestibular models of every axis, the vehicle's and the
    platform's signals; a feasibility loop's runs) are discretised once, which on a jittered
    clock (one exponential per step) was most of their time.  Keyed by the matrices and a
    digest of the times; the last :data:`_CACHE_SIZE` kept."""
    import hashlib
    key = (A.tobytes(), B.tobytes(), A.shape, B.shape,
           hashlib.blake2b(np.ascontiguousarray(t).tobytes(), digest_size=16).digest())
    with _LOCK:
        hit = _CACHE.pop(key, None)
    if hit is None:
        from ._loops import run_foh_steps
        steps, group = _step_groups(h, float(max(abs(t[0]), abs(t[-1]))))
        # one discretisation per distinct step, compiled (a jittered drive has one per sample)
        hit = (*run_foh_steps(A, B, steps), group)
    with _LOCK:
        while len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = hit                   # most recently used last
    return hit


def simulate(sys, t, u, x0=None, return_states=False):
    """Outputs of ``sys`` at the samples ``t`` for the input ``u`` held linearly between them.

    sys : StateSpace with m inputs; t : (N,) strictly increasing [s]; u : (N,) or (N, m);
    x0 : (n,) initial state (default 0, the rest state).  Returns y (N, p) (and x (N, n)).
    """
    A, B, C, D = (np.asarray(sys.A, float), np.asarray(sys.B, float), np.asarray(sys.C, float),
                  np.asarray(sys.D, float))
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if u.ndim == 1:
        u = u[:, None]
    n = A.shape[0]
    x = np.empty((t.size, n))
    x[0] = 0.0 if x0 is None else x0
    if t.size > 1:
        from ._loops import run_recurrence, run_recurrence_foh
        Phi, G0, G1, group = _discretised(A, B, t, np.diff(t))
        if Phi.shape[0] == 1:
            run_recurrence(Phi, group, u[:-1] @ G0[0].T + u[1:] @ G1[0].T, x)
        else:
            run_recurrence_foh(Phi, G0, G1, group, u, x)
    y = x @ C.T + u @ D.T
    return (y, x) if return_states else y


def simulate_fine(sys, t, u, parts):
    """Like :func:`simulate` on a refined grid: interval k of ``t`` split into ``parts[k]``
    equal parts.  Returns (tf, uf, yf, index): the refined times, the (linearly interpolated)
    input, the outputs there, and the positions of the original samples in the refined grid."""
    t = np.asarray(t, dtype=float)
    h = np.diff(t)
    parts = np.asarray(parts, dtype=int)
    index = np.concatenate([[0], np.cumsum(parts)])
    base = np.concatenate([np.repeat(np.arange(t.size - 1), parts), [t.size - 1]])
    # j / parts[k] for j = 0..parts[k]-1 on every interval (one Python step per sample was
    # a tenth of a long drive's cue)
    start = np.repeat(index[:-1], parts)
    frac = np.concatenate([(np.arange(index[-1]) - start) / np.repeat(parts, parts),
                           np.zeros(1)])
    tf = t[base] + frac * np.concatenate([h, [0.0]])[base]
    tf[index] = t                                   # the original samples exactly
    u = np.asarray(u, dtype=float)
    u2 = u if u.ndim > 1 else u[:, None]
    nxt = np.minimum(base + 1, t.size - 1)
    uf = u2[base] + frac[:, None] * (u2[nxt] - u2[base])
    yf = simulate(sys, tf, uf)
    return tf, (uf if u.ndim > 1 else uf[:, 0]), yf, index
