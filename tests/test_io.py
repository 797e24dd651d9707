"""CSV readers and writers: every malformed input gives its located message."""
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pp3rss import DataFileError
from pp3rss.io import (ACTUATOR_COLUMNS, MOTION_COLUMNS, POSE_COLUMNS, DerivedRatesWarning,
                       read_actuators, read_motion, write_motion, write_table)
from pp3rss.motions import test_motion

HOME = np.array([0, 0, 0.5, 0, 0, 0.0])


def write(tmp_path, text, name="m.csv"):
    f = tmp_path / name
    f.write_text(text)
    return f


def test_motion_round_trip_is_exact(tmp_path):
    m = test_motion("roll", HOME, rate=200)
    f = tmp_path / "m.csv"
    write_motion(f, m)
    back = read_motion(f)
    for a in ("t", "pose", "pose_dot", "pose_ddot"):
        np.testing.assert_array_equal(getattr(back, a), getattr(m, a))


def test_motion_without_rates_is_differentiated_with_warning(tmp_path):
    t = np.linspace(0, 1, 2001)
    pose = np.tile(HOME, (t.size, 1))
    pose[:, 0] = 0.01 * np.sin(3 * t)
    # yaw written modulo 2 pi: unwrapped before differentiation
    pose[:, 5] = (4.0 * t + np.pi) % (2 * np.pi) - np.pi
    f = tmp_path / "m.csv"
    write_table(f, ["t"] + POSE_COLUMNS, np.column_stack([t, pose]))
    with pytest.warns(DerivedRatesWarning, match="no rate columns"):
        m = read_motion(f)
    h = t[1] - t[0]
    np.testing.assert_allclose(m.pose_dot[:, 0], 0.03 * np.cos(3 * t), atol=2e-6)
    np.testing.assert_allclose(m.pose_dot[:, 5], 4.0, atol=1e-9)
    # interior: the twice-applied central difference has error (2h)^2/12 |f''''| = h^2/3 * 0.81;
    # the two samples at each end use one-sided stencils and are left out
    np.testing.assert_allclose(m.pose_ddot[2:-2, 0], -0.09 * np.sin(3 * t[2:-2]),
                               atol=0.81 * h ** 2)


HEADER = ",".join(MOTION_COLUMNS[:7])


@pytest.mark.parametrize("text, match", [
    ("", r"m.csv: empty file"),
    (HEADER + "\n", r"m.csv: no data rows"),
    ("t,x,y,z,roll,pitch\n0,0,0,0.5,0,0\n", r"m.csv: line 1: missing column 'yaw'"),
    (HEADER + ",colour\n0,0,0,0.5,0,0,0,1\n", r"m.csv: line 1: unknown column 'colour'"),
    ("t,x,x,z,roll,pitch,yaw\n0,0,0,0.5,0,0,0\n", r"column 'x' appears twice"),
    (HEADER + ",x_dot\n0,0,0,0.5,0,0,0,0\n", r"column 'x_dot' given without 'y_dot'"),
    (HEADER + "\n0,0,0,0.5,0,0,0\n0.1,0,abc,0.5,0,0,0\n",
     r"m.csv: line 3 \(t = 0.1 s\), column 'y': not a number: 'abc'"),
    (HEADER + "\n0,0,0,0.5,0,0,0\n0.1,0,0,nan,0,0,0\n",
     r"m.csv: line 3 \(t = 0.1 s\), column 'z': value must be finite"),
    (HEADER + "\n0,0,0,0.5,0,0,0\n0.1,0,0,0.5,0,inf,0\n", r"column 'pitch': value must be finite"),
    (HEADER + "\n0,0,0,0.5,0,0,0\n0.1,0,0,0.5,0,0\n", r"line 3 \(t = 0.1 s\): 6 cells, expected 7"),
    (HEADER + "\n0,0,0,0.5,0,0,0\n0.2,0,0,0.5,0,0,0\n0.2,0,0,0.5,0,0,0\n",
     r"m.csv: line 4, column 't': time must strictly increase \(t = 0.2 s after t = 0.2 s\)"),
    (HEADER + "\n0,0,0,0.5,0,0,0\n0.1,0,0,0.5,0,0,0\n", r"2 data row\(s\); at least 3"),
])
def test_bad_motion_files(tmp_path, text, match):
    f = write(tmp_path, text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DerivedRatesWarning)
        with pytest.raises(DataFileError, match=match):
            read_motion(f)


def test_missing_file(tmp_path):
    with pytest.raises(DataFileError, match=r"nope.csv: cannot read file"):
        read_motion(tmp_path / "nope.csv")


def test_actuator_file_needs_rates_and_forces(tmp_path):
    cols = [c for c in ACTUATOR_COLUMNS if not c.endswith("_dot")]
    f = tmp_path / "a.csv"
    write_table(f, cols, np.zeros((3, len(cols))) + np.arange(3)[:, None])
    with pytest.raises(DataFileError, match=r"a.csv: line 1: missing column 'q_x_dot'"):
        read_actuators(f)
    d = read_actuators(f, need_rates=False)
    assert d["qdot"] is None and d["Q"].shape == (3, 6)
    cols = [c for c in ACTUATOR_COLUMNS if c != "tau2"]
    write_table(f, cols, np.zeros((3, len(cols))) + np.arange(3)[:, None])
    with pytest.raises(DataFileError, match=r"missing column 'tau2'"):
        read_actuators(f)


def test_writer_never_leaves_partial_output(tmp_path):
    f = tmp_path / "out.csv"
    f.write_text("precious\n")
    with pytest.raises(DataFileError, match="non-finite"):
        write_table(f, ["a"], np.array([[1.0], [np.nan]]))
    assert f.read_text() == "precious\n"
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]


_cell = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                  st.text(alphabet="0123456789.-e+naif ,\"", max_size=6), st.just(""))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.function_scoped_fixture])
@given(header=st.lists(st.sampled_from(MOTION_COLUMNS + ["foo", "", "t "]), min_size=0,
                       max_size=20),
       rows=st.lists(st.lists(_cell, min_size=0, max_size=20), max_size=6))
def test_fuzzed_motion_files_give_clean_errors(tmp_path, header, rows):
    f = tmp_path / "fuzz.csv"
    f.write_text("\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DerivedRatesWarning)
        try:
            m = read_motion(f)
        except DataFileError as exc:
            assert str(exc).startswith(str(f))
            assert "\n" not in str(exc)
        else:
            assert np.all(np.isfinite(m.pose)) and np.all(np.isfinite(m.pose_dot))
            assert np.all(np.diff(m.t) > 0)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=300))
def test_fuzzed_bytes_give_clean_errors(tmp_path, data):
    f = tmp_path / "fuzz.csv"
    f.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DerivedRatesWarning)
        try:
            read_motion(f)
        except DataFileError as exc:
            assert "\n" not in str(exc)
