"""Cueing filters against their transfer functions: exact step responses (residues of the
analytic transfer function, written here from the formulas, not from the module's matrices),
sine responses within the first-order-hold interpolation bound, and the discretisation
against scipy's own FOH on a uniform grid."""
import numpy as np
import pytest
from scipy import signal

from pp3rss.cueing import lti


def residue_response(num, den, t, u="step", w=None):
    """Response from rest of num/den (distinct poles, strictly proper or biproper) to a unit
    step at t = 0, or to sin(w t); by residues of the analytic Laplace transform."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    poles = np.roots(den)
    dden = np.polyder(den)
    y = np.zeros(t.size, dtype=complex)
    if u == "step":
        y += np.polyval(num, 0) / np.polyval(den, 0)
        for p in poles:
            y += np.polyval(num, p) / (p * np.polyval(dden, p)) * np.exp(p * t)
    else:
        H = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
        y += np.imag(H * np.exp(1j * w * t))
        for p in poles:
            y += np.polyval(num, p) * w / (np.polyval(dden, p) * (p ** 2 + w ** 2)) * np.exp(p * t)
    return y.real


def l1_bound(num, den):
    """||impulse response||_1 <= sum |r_i| / |Re p_i| + |D| (D the direct feedthrough)."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    D = num[0] / den[0] if num.size == den.size else 0.0
    rnum = np.polysub(num, D * den) if D else num
    poles = np.roots(den)
    dden = np.polyder(den)
    return sum(abs(np.polyval(rnum, p) / np.polyval(dden, p)) / abs(p.real) for p in poles) \
        + abs(D)


W, Z, WB, TAU = 1.3, 0.6, 0.35, 0.05

# (system, output index, analytic numerator, denominator), written from the docstrings
HP_DEN = np.polymul([1, 2 * Z * W, W ** 2], [1, WB])
ROT_DEN = np.polymul([1, 2 * Z * W, W ** 2], [TAU, 1])
CASES = {
    "translational position": (lti.translational_highpass(W, Z, WB), 0, [1, 0], HP_DEN),
    "translational velocity": (lti.translational_highpass(W, Z, WB), 1, [1, 0, 0], HP_DEN),
    "translational acceleration": (lti.translational_highpass(W, Z, WB), 2, [1, 0, 0, 0],
                                   HP_DEN),
    "rotational angle": (lti.rotational_highpass(W, Z, TAU), 0, [1, 0], ROT_DEN),
    "rotational rate": (lti.rotational_highpass(W, Z, TAU), 1, [1, 0, 0], ROT_DEN),
    "rotational acceleration": (lti.rotational_highpass(W, Z, TAU), 2, [1, 0, 0, 0], ROT_DEN),
    "tilt low pass": (lti.lowpass2(W, Z), 0, [W ** 2], [1, 2 * Z * W, W ** 2]),
    "tilt low pass rate": (lti.lowpass2(W, Z), 1, [W ** 2, 0], [1, 2 * Z * W, W ** 2]),
    "otolith": (lti.otolith(0.4, 13.2, 5.33, 0.66), 0, [0.4 * 13.2, 0.4],
                np.polymul([5.33, 1], [0.66, 1])),
    "semicircular canal": (lti.semicircular_canal(5.73, 0.005, 80.0), 0, [80 * 5.73, 0, 0],
                           np.polymul(np.polymul([80, 1], [5.73, 1]), [0.005, 1])),
}


@pytest.mark.parametrize("name", list(CASES))
def test_step_response_is_the_analytic_one(name):
    sys, out, num, den = CASES[name]
    rng = np.random.default_rng(1)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.002, 0.05, 250))])   # non-uniform
    y = lti.simulate(sys, t, np.ones(t.size))[:, out]
    ref = residue_response(num, den, t)
    # exact discretisation of a constant input: only round-off (expm, the recursion)
    assert np.abs(y - ref).max() <= 1e-10 * max(1.0, np.abs(ref).max())


@pytest.mark.parametrize("name", list(CASES))
def test_sine_response_within_the_interpolation_bound(name):
    sys, out, num, den = CASES[name]
    w, h = 2.1, 0.01
    t = np.arange(0, 12, h)
    y = lti.simulate(sys, t, np.sin(w * t))[:, out]
    ref = residue_response(num, den, t, u="sine", w=w)
    # the input is held linearly between samples: |sin - its interpolant| <= (w h)^2 / 8, and
    # the output error is at most the impulse response's L1 norm times that
    tol = l1_bound(num, den) * (w * h) ** 2 / 8
    err = np.abs(y - ref).max()
    assert err <= tol
    assert err > 1e-3 * tol          # not trivially zero: the bound is the right size


def test_steady_state_gain_and_phase():
    """After the transient, the translational position lags/leads as |H(jw)|, arg H(jw)."""
    sys = lti.translational_highpass(W, Z, WB)
    w, h = 0.9, 0.002
    t = np.arange(0, 80, h)
    y = lti.simulate(sys, t, np.sin(w * t))[:, 0]
    H = 1j * w / np.polyval(HP_DEN, 1j * w)
    late = t > 60
    ref = np.abs(H) * np.sin(w * t[late] + np.angle(H))
    assert np.abs(y[late] - ref).max() <= 1e-5 * np.abs(H)


def test_foh_matches_scipy_cont2discrete_on_a_uniform_grid():
    sys = lti.rotational_highpass(0.8, 0.9, 0.03)
    h = 0.01
    t = np.arange(0, 8, h)
    u = np.sin(1.7 * t) + 0.3 * np.sin(5 * t) + 0.1 * t     # u(0) = 0: scipy's FOH state
    # realisation starts from its own zero state, which is the rest state only for u(0) = 0
    y = lti.simulate(sys, t, u)
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((sys.A, sys.B, sys.C, sys.D), h, method="foh")
    _, yd, _ = signal.dlsim((Ad, Bd, Cd, Dd, h), u, t)
    assert np.abs(y - yd).max() <= 1e-12 * np.abs(yd).max()


def test_outputs_are_the_derivatives_of_each_other():
    """Position, velocity, acceleration outputs: the same state trajectory, exactly (the
    velocity integrates to the position between samples, by the trapezoid-with-correction
    rule of a cubic: p1 - p0 = h (v0 + v1) / 2 - h^2 (a1 - a0) / 12 + O(h^5))."""
    sys = lti.translational_highpass(W, Z, WB)
    h = 0.005
    t = np.arange(0, 10, h)
    y = lti.simulate(sys, t, np.sin(1.1 * t) ** 2)
    p, v, a = y.T
    res = p[1:] - p[:-1] - h * (v[1:] + v[:-1]) / 2 + h ** 2 * (a[1:] - a[:-1]) / 12
    assert np.abs(res).max() <= 1e-9 * np.abs(p).max()


def test_compiled_foh_steps_equal_the_numpy_discretisation_on_jittered_steps():
    """The compiled per-step FOH (direct series for small ||A h||, scaling and squaring of the
    augmented matrix for large) equals lti.foh_matrices to round-off, so a jittered grid (one
    discretisation per sample) gives the exact response."""
    from pp3rss.cueing._loops import run_foh_steps
    rng = np.random.default_rng(7)
    steps = np.concatenate([rng.uniform(1e-4, 0.03, 30), [0.5, 3.0, 40.0]])
    for sys in (lti.translational_highpass(W, Z, WB), lti.rotational_highpass(0.8, 0.9, 0.03),
                lti.integrator_lowpass(0.3), lti.lowpass2(2.0, 0.7),
                lti.otolith(1.0, 10.0, 5.0, 0.016)):
        A, B = np.asarray(sys.A, float), np.asarray(sys.B, float)
        Phi, G0, G1 = run_foh_steps(A, B, steps)
        for k, h in enumerate(steps):
            ref = lti.foh_matrices(A, B, h)
            for got, want in zip((Phi[k], G0[k], G1[k]), ref):
                assert np.abs(got - want).max() <= 1e-13 * (1.0 + np.abs(want).max())
