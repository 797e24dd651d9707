"""The one trapezoidal accumulator (pp3rss.trapezoid) against numpy's trapezoidal rule."""
import numpy as np
import pytest

from pp3rss.trapezoid import Trapezoid, trapezoid_weights

EPS = np.finfo(float).eps


def _motion(seed, n=3001, k=4):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.2e-3, 2e-3, n))
    return rng, t, rng.normal(size=(n, k)) * rng.uniform(0.1, 100.0, k)


def _bound(t, y):
    """Round-off of two summation orders of sum_j dt_j (y_j + y_j+1) / 2: a few eps per term
    of the sum of |terms|."""
    terms = np.abs(np.diff(t))[:, None] * (np.abs(y[1:]) + np.abs(y[:-1])) / 2
    return 4 * y.shape[0] * EPS * terms.sum(axis=0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pieces_match_numpy(seed):
    """Fed in random pieces (one of a single sample), the integral is np.trapezoid's over the
    whole motion, the span its duration, rms and mean follow."""
    rng, t, x = _motion(seed)
    cuts = np.sort(rng.choice(np.arange(1, t.size), 9, replace=False))
    cuts = np.append(cuts, cuts[-1] + 1)              # a piece of one sample
    acc = Trapezoid(x.shape[1])
    for idx in np.split(np.arange(t.size), cuts):
        acc.add(t[idx], x[idx] ** 2)
    ref = np.trapezoid(x ** 2, t, axis=0)
    assert np.all(np.abs(acc.integral - ref) <= _bound(t, x ** 2))
    T = t[-1] - t[0]
    assert abs(acc.span - T) <= t.size * EPS * t[-1]
    np.testing.assert_allclose(acc.rms(), np.sqrt(ref / T), rtol=1e-12)
    np.testing.assert_allclose(acc.mean(), ref / T, rtol=1e-12)


def test_one_piece_is_numpy_bitwise():
    """One piece is summed as np.trapezoid sums it: the same number, bitwise."""
    _, t, x = _motion(5)
    assert np.array_equal(Trapezoid(x.shape[1]).add(t, x).integral,
                          np.trapezoid(x, t, axis=0))


def test_invalid_samples_are_left_out():
    """Intervals with an invalid end do not count (NaN there does no harm): the same as
    np.trapezoid over each run of valid samples, summed."""
    rng, t, x = _motion(3, n=500)
    valid = rng.uniform(size=t.size) > 0.1
    y = np.where(valid[:, None], x, np.nan)
    acc = Trapezoid(x.shape[1])
    for idx in np.array_split(np.arange(t.size), 7):
        acc.add(t[idx], y[idx], valid[idx])
    ref, span = np.zeros(x.shape[1]), 0.0
    edges = np.flatnonzero(np.diff(np.r_[0, valid.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2]):     # runs [a, b) of valid samples
        ref += np.trapezoid(x[a:b], t[a:b], axis=0)
        span += t[b - 1] - t[a]
    assert np.all(np.abs(acc.integral - ref) <= _bound(t, x))
    assert abs(acc.span - span) <= t.size * EPS * t[-1]


def test_weights_and_empty():
    """trapezoid_weights gives the same rule as a weighted sum; no interval: NaN mean."""
    _, t, x = _motion(4, n=200)
    w = trapezoid_weights(t)
    assert np.all(np.abs(w @ x - np.trapezoid(x, t, axis=0)) <= _bound(t, x))
    assert np.isclose(w.sum(), t[-1] - t[0], rtol=1e-13)
    acc = Trapezoid(2).add(t[:1], x[:1, :2])
    assert acc.span == 0 and np.all(np.isnan(acc.mean()))
    assert np.all(acc.integral == 0)
