"""Table 1 motions: amplitude, v_max, a_max reached exactly, rest at home at both ends."""
import math

import numpy as np
import pytest

from pp3rss import Pp3rssError
from pp3rss.motions import TABLE1, move_segments, test_motion, waypoint_profile

HOME = np.array([0.01, -0.02, 0.5, 0.0, 0.0, 0.3])


@pytest.mark.parametrize("name", list(TABLE1))
@pytest.mark.parametrize("profile", ["trapezoid", "scurve"])
def test_table1_motion_reaches_A_vmax_amax(name, profile):
    spec = TABLE1[name]
    j = 50 * spec.a_max if profile == "scurve" else None
    m = test_motion(name, HOME, rate=1000.0, profile=profile, j_max=j)
    d = spec.dof
    # exact extremes: evaluate the profile at the end of each move
    segs = move_segments(spec.A, spec.v_max, spec.a_max, profile, j)
    T = sum(s[0] for s in segs)
    way = [0.0, spec.A, 0.0, -spec.A, 0.0]
    val, vel, acc, total = waypoint_profile(np.array([T, 3 * T, 4 * T]), way, spec.v_max,
                                            spec.a_max, profile, j)
    assert total == pytest.approx(4 * T, rel=1e-14)
    np.testing.assert_allclose(val, [spec.A, -spec.A, 0.0], rtol=0, atol=1e-14 * spec.A)
    np.testing.assert_allclose(vel, 0.0, atol=1e-13 * spec.v_max)
    # v_max and a_max are reached (on the sample grid: trapezoid plateaus last many samples)
    assert np.abs(m.pose_dot[:, d]).max() == pytest.approx(spec.v_max, rel=1e-12)
    assert np.abs(m.pose_ddot[:, d]).max() == pytest.approx(spec.a_max, rel=1e-12)
    assert np.abs(m.pose_dot[:, d]).max() <= spec.v_max * (1 + 1e-12)
    # start and end at rest at home, other DOFs held
    np.testing.assert_allclose(m.pose[[0, -1]], [HOME, HOME], atol=1e-14)
    np.testing.assert_allclose(m.pose_dot[[0, -1]], 0.0, atol=1e-12 * spec.v_max)
    others = [k for k in range(6) if k != d]
    np.testing.assert_array_equal(m.pose[:, others], np.tile(HOME[others], (m.t.size, 1)))
    assert np.all(m.pose_dot[:, others] == 0) and np.all(m.pose_ddot[:, others] == 0)
    # every sample is on the rate grid (issue 9: fixed-rate controllers), the last one is the
    # first grid point at or after the end time 4 T, and the pose is held there
    np.testing.assert_array_equal(m.t, np.arange(m.t.size) / 1000.0)
    assert 4 * T - 1e-12 <= m.t[-1] < 4 * T + 1e-3


@pytest.mark.parametrize("name", list(TABLE1))
def test_rates_are_derivatives(name):
    """pose_dot and pose_ddot are the derivatives of pose (central differences, fine grid)."""
    m = test_motion(name, HOME, rate=20000.0)
    d = TABLE1[name].dof
    dt = 1 / 20000.0
    pose, rate, acc = m.pose[:-1, d], m.pose_dot[:-1, d], m.pose_ddot[:-1, d]  # uniform grid
    num = (pose[2:] - pose[:-2]) / (2 * dt)
    # away from acceleration jumps, the central difference of a quadratic is exact
    # (round-off: eps * A / dt ~ 1e-12 of v_max)
    smooth = np.abs(np.diff(acc, n=2)) == 0
    np.testing.assert_allclose(num[smooth], rate[1:-1][smooth], rtol=0,
                               atol=1e-9 * TABLE1[name].v_max)
    num2 = (rate[2:] - rate[:-2]) / (2 * dt)
    np.testing.assert_allclose(num2[smooth], acc[1:-1][smooth], rtol=0,
                               atol=1e-9 * TABLE1[name].a_max)


def test_trapezoid_durations():
    spec = TABLE1["surge"]
    segs = move_segments(0.09, spec.v_max, spec.a_max)
    assert [s[0] for s in segs] == pytest.approx([0.15, 0.09 / 0.15 - 0.15, 0.15])
    # a move too short to reach v_max becomes triangular, still rest-to-rest
    segs = move_segments(0.01, 0.15, 1.0)
    assert segs[1][0] == 0 and segs[0][0] == pytest.approx(math.sqrt(0.01))


def test_bad_motion_requests():
    with pytest.raises(Pp3rssError, match="unknown motion 'spin'"):
        test_motion("spin", HOME)
    with pytest.raises(Pp3rssError, match="sample rate must be a positive"):
        test_motion("yaw", HOME, rate=0)
    with pytest.raises(Pp3rssError, match="jerk limit"):
        test_motion("yaw", HOME, profile="scurve")


@pytest.mark.parametrize("name", list(TABLE1))
def test_scurve_rates_are_derivatives(name):
    """S-curve (jerk-limited) profiles: rates are the derivatives of positions and accelerations
    of rates, by central differences with step h, to tolerances that follow from the step.

    Within a segment the position is a cubic with jerk J, the rate a quadratic, the
    acceleration linear.  A central difference of a cubic is its derivative plus J h^2 / 6
    exactly, of a quadratic or a line the derivative exactly; so, away from the segment
    junctions (the stencil must not straddle one):
        D(acc) = J (0 or +-j_max),   D(rate) = acc,   D(pose) = rate + D(acc) h^2 / 6,
    up to rounding.  Each value is a polynomial in the time from its segment's start, and the
    sample times t (up to T_end) and segment starts carry rounding ~eps T_end, so a value f
    is off by ~eps (|f| + T_end |f'|); differenced over 2 h that gives ~eps (F + T_end F') / h
    (allowed 16 eps (F + T_end F') / h, F and F' the largest |value| and |derivative|).
    """
    spec = TABLE1[name]
    j = 50 * spec.a_max
    rate = 20000.0
    h = 1.0 / rate
    m = test_motion(name, HOME, rate=rate, profile="scurve", j_max=j)
    d = spec.dof
    pose, vel, acc = m.pose[:-1, d], m.pose_dot[:-1, d], m.pose_ddot[:-1, d]  # uniform grid
    t = m.t[:-1]
    # junctions of the 7 segments of each of the 4 moves
    segs = move_segments(spec.A, spec.v_max, spec.a_max, "scurve", j)
    T = sum(s[0] for s in segs)
    ends = np.cumsum([0.0] + [s[0] for s in segs])
    junctions = np.concatenate([k * T + ends for k in range(4)])
    inner = t[1:-1]
    away = np.min(np.abs(inner[:, None] - junctions[None, :]), axis=1) > h * (1 + 1e-6)
    assert away.mean() > 0.95
    eps = np.finfo(float).eps

    def D(f):
        return (f[2:] - f[:-2]) / (2 * h)

    def tol(f, df):
        return 16 * eps * (np.abs(f).max() + t[-1] * df) / h

    jerk = D(acc)[away]
    assert np.all(np.minimum(np.abs(jerk), np.abs(np.abs(jerk) - j)) <= tol(acc, j))
    assert np.abs(jerk).max() == pytest.approx(j, rel=1e-6)      # the jerk limit is reached
    np.testing.assert_allclose(D(vel)[away], acc[1:-1][away], rtol=0,
                               atol=tol(vel, spec.a_max))
    tol1 = tol(pose, spec.v_max)
    np.testing.assert_allclose(D(pose)[away], vel[1:-1][away] + jerk * h ** 2 / 6, rtol=0,
                               atol=tol1)
    # the h^2 / 6 term matters (j h^2 / 6 is 10x the tolerance at least): without it the
    # positions' check fails where the jerk is on
    assert j * h ** 2 / 6 > 10 * tol1
    assert np.abs(D(pose)[away] - vel[1:-1][away]).max() > tol1


@pytest.mark.parametrize("fade", [None, 0.4])
def test_a_sine_starts_at_rest_with_exact_rates(fade):
    """Issue 21, item 11: a sine of a custom motion fades in (quintic smoothstep over one period
    by default, or ``fade`` s), so the motion starts at home at rest: pose, rate and
    acceleration of the sine are 0 at t = 0 (the plain sine started heave at A 2 pi f = 0.314
    m/s); from the fade time on it is A sin(2 pi f t + phase).  Rates and accelerations are
    the exact derivatives: central differences at h = 1e-5 s agree within h^2 / 6 times a
    bound of the next derivative of g(t) sin (Leibniz, with max |g'| = 1.875 / T_f,
    |g''| = 5.774 / T_f^2, |g'''| = 60 / T_f^3, |g''''| = 360 / T_f^4), away from t = T_f where
    g''' jumps."""
    from pp3rss.motions import Sine, custom_motion
    A, f, phase = 0.05, 1.0, 0.7
    sn = Sine("heave", A, f, phase, fade)
    Tf = sn.fade_time
    assert Tf == (1.0 if fade is None else fade)
    h = 1e-5
    m = custom_motion(HOME, sines=[sn], duration=2.0, rate=1 / h)
    assert m.pose[0, 2] == HOME[2] and m.pose_dot[0, 2] == 0.0 and m.pose_ddot[0, 2] == 0.0
    np.testing.assert_array_equal(m.pose[:, [0, 1, 3, 4, 5]], np.tile(HOME[[0, 1, 3, 4, 5]],
                                                                       (m.t.size, 1)))
    w = 2 * np.pi * f
    after = m.t >= Tf
    np.testing.assert_allclose(m.pose[after, 2], HOME[2] + A * np.sin(w * m.t[after] + phase),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(m.pose_dot[after, 2], A * w * np.cos(w * m.t[after] + phase),
                               rtol=0, atol=1e-14)
    g = [1.0, 1.875 / Tf, 5.774 / Tf ** 2, 60 / Tf ** 3, 360 / Tf ** 4]
    m3 = A * sum(c * g[k] * w ** (3 - k) for k, c in enumerate((1, 3, 3, 1)))
    m4 = A * sum(c * g[k] * w ** (4 - k) for k, c in enumerate((1, 4, 6, 4, 1)))
    ok = np.abs(m.t[1:-1] - Tf) > 2 * h
    d1 = (m.pose[2:, 2] - m.pose[:-2, 2]) / (2 * h) - m.pose_dot[1:-1, 2]
    d2 = (m.pose_dot[2:, 2] - m.pose_dot[:-2, 2]) / (2 * h) - m.pose_ddot[1:-1, 2]
    # round-off: eps |pose| / h for the position, eps |rate| / h for the rate
    assert np.abs(d1[ok]).max() <= h ** 2 / 6 * m3 + 4e-16 * 0.6 / h
    assert np.abs(d2[ok]).max() <= h ** 2 / 6 * m4 + 4e-16 * A * w / h * 4
    # fade=0: the plain sine, which starts moving
    plain = custom_motion(HOME, sines=[Sine("z", A, f, 0.0, 0.0)], duration=1.0, rate=100.0)
    assert plain.pose_dot[0, 2] == pytest.approx(A * w, rel=1e-15)
    with pytest.raises(Pp3rssError, match="fade-in time must be a finite number of seconds"):
        custom_motion(HOME, sines=[Sine("z", A, f, 0.0, -1.0)], duration=1.0)
