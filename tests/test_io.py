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


# --- the two parsers: pyarrow's streaming reader, the exact parser where it cannot read -------

import io                                       # noqa: E402
import sys                                      # noqa: E402

import pp3rss.io as pio                         # noqa: E402


def _table(n, seed=0):
    """(n, 3) rows t, a, b (t = 1 .. n; a, b over 60 decades) and their CSV lines."""
    rng = np.random.default_rng(seed)
    a = np.column_stack([np.arange(1.0, n + 1),
                         rng.standard_normal((n, 2)) * 10.0 ** rng.integers(-30, 30, (n, 2))])
    return a, [",".join(repr(float(v)) for v in r) for r in a]


def _pieces(f, monkeypatch, fast, rows=pio.CHUNK_ROWS):
    """The pieces of ``f`` (columns t, a, b) as the fast path or the exact parser alone
    reads them, or the message."""
    monkeypatch.setattr(pio, "FAST", fast)
    try:
        with pio.DataTable(f, [["t", "a", "b"]]) as table:
            return list(table.chunks(rows))
    except DataFileError as exc:
        return str(exc)


def _rows(pieces):
    return np.column_stack([np.concatenate([p[c] for p in pieces]) for c in "tab"])


def _count_calls(monkeypatch, name):
    calls = []
    orig = getattr(pio.DataTable, name)

    def spy(self, *args):
        calls.append(args)
        return orig(self, *args)
    monkeypatch.setattr(pio.DataTable, name, spy)
    return calls


def test_block_edge_inside_a_run_of_comment_lines(tmp_path, monkeypatch):
    """A run of comment and blank lines across pyarrow's block edges, mid-file: the exact
    parser reads past it, pyarrow reads the rest; every piece but the last has ``rows`` rows
    and the doubles are the file's, bitwise."""
    monkeypatch.setattr(pio, "BLOCK_BYTES", 512)
    a, lines = _table(300)
    run = [f"# note {k}: the rig was stopped here" if k % 3 else "" for k in range(40)]
    f = tmp_path / "c.csv"
    f.write_text("t,a,b\n" + "\n".join(lines[:100] + run + lines[100:]) + "\n")
    fast_calls = _count_calls(monkeypatch, "_fast_blocks")
    exact_calls = _count_calls(monkeypatch, "_exact_blocks")
    fast = _pieces(f, monkeypatch, True, rows=64)
    assert len(exact_calls) >= 1 and len(fast_calls) >= 2    # pyarrow took over again
    assert [p["t"].size for p in fast] == [64] * 4 + [44]
    np.testing.assert_array_equal(_rows(fast).view(np.int64), a.view(np.int64))
    exact = _pieces(f, monkeypatch, False, rows=64)
    np.testing.assert_array_equal(_rows(exact).view(np.int64), a.view(np.int64))


@pytest.mark.parametrize("cell, why", [
    ("0.5x", "not a number: '0.5x'"),
    ("inf", "value must be finite, got 'inf'"),
    ("-Infinity", "value must be finite, got '-Infinity'"),
    ("1e999", "value must be finite (it overflows a double)"),
    ("", "not a number: ''")])
def test_defect_deep_in_a_long_file_is_located(tmp_path, monkeypatch, cell, why):
    """A bad cell after several of pyarrow's blocks (and after a comment line that the exact
    parser read before handing back): the message names its line, time and column, the
    same whichever parser met it."""
    a, lines = _table(50_000)
    bad = 43_210
    t = lines[bad].split(",")[0]
    lines[bad] = ",".join([t, lines[bad].split(",")[1], cell])
    f = tmp_path / "long.csv"
    f.write_text("# a log\n\nt,a,b\n" + "\n".join(lines[:20_000] + ["# lap 2"] + lines[20_000:])
                 + "\n")
    line = 3 + bad + 1 + 1                      # 3 lines to the header, the comment line
    expected = f"{f}: line {line} (t = {float(t)!r} s), column 'b': {why}"
    assert _pieces(f, monkeypatch, True) == expected
    assert _pieces(f, monkeypatch, False) == expected


def test_time_going_back_deep_in_a_long_file_is_located(tmp_path, monkeypatch):
    """A time that does not increase at a pyarrow block's first row (checked against the
    previous block's last time)."""
    monkeypatch.setattr(pio, "BLOCK_BYTES", 4096)
    a, lines = _table(5000)
    rows_per_block = []
    monkeypatch.setattr(pio, "FAST", True)
    with pio.DataTable(_write(tmp_path, lines), [["t", "a", "b"]]) as table:
        for cols in table._fast_blocks(table.data_offset, None):
            rows_per_block.append(cols["t"].size)
    k = rows_per_block[0] + rows_per_block[1]          # the third block's first row
    lines[k] = "1.5" + lines[k][lines[k].index(","):]
    f = _write(tmp_path, lines)
    expected = (f"{f}: line {k + 2}, column 't': time must strictly increase (t = 1.5 s after "
                f"t = {float(k)!r} s)")
    assert _pieces(f, monkeypatch, True) == expected
    assert _pieces(f, monkeypatch, False) == expected


def _write(tmp_path, lines, name="x.csv", end="\n", header="t,a,b"):
    f = tmp_path / name
    f.write_bytes((header + end + end.join(lines)).encode() + end.encode())
    return f


@pytest.mark.parametrize("end", ["\n", "\r\n"])
@pytest.mark.parametrize("trailing", [False, True])
def test_last_line_without_line_end(tmp_path, monkeypatch, end, trailing):
    """The last row has no line end (line ends \\n or \\r\\n, with or without a trailing
    delimiter): both parsers read every row, to the same doubles."""
    a, lines = _table(2000, seed=1)
    if trailing:
        lines = [r + "," for r in lines]
    f = tmp_path / "x.csv"
    f.write_bytes((("t,a,b," if trailing else "t,a,b") + end + end.join(lines)).encode())
    for fast in (True, False):
        got = _pieces(f, monkeypatch, fast)
        assert not isinstance(got, str), got
        np.testing.assert_array_equal(_rows(got).view(np.int64), a.view(np.int64))


def test_lone_carriage_returns_count_rows_as_pyarrow_does(tmp_path, monkeypatch):
    """A lone \\r ends a line for both parsers: the exact parser, taking over after pyarrow
    read rows with such line ends, starts at the right row."""
    monkeypatch.setattr(pio, "BLOCK_BYTES", 1024)
    a, lines = _table(600, seed=2)
    text = "t,a,b\n" + "\r".join(lines[:300]) + "\n# a note\n" + "\n".join(lines[300:]) + "\n"
    f = tmp_path / "cr.csv"
    f.write_text(text)
    for fast in (True, False):
        got = _pieces(f, monkeypatch, fast, rows=100)
        np.testing.assert_array_equal(_rows(got).view(np.int64), a.view(np.int64))


def test_standard_input_is_spooled_and_the_spool_removed(tmp_path, monkeypatch):
    a, lines = _table(3000, seed=4)
    data = ("# from a pipe\nt;a;b\n" + "\n".join(r.replace(",", ";") for r in lines)
            + "\n").encode()
    for fast in (True, False):
        monkeypatch.setattr(pio, "FAST", fast)
        monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(data)))
        with pio.DataTable("-", [["t", "a", "b"]]) as table:
            spool = table._spool
            got = list(table.chunks(1000))
        assert not pio.Path(spool).exists()
        np.testing.assert_array_equal(_rows(got).view(np.int64), a.view(np.int64))


def test_standard_input_that_cannot_be_spooled_names_stdin(tmp_path, monkeypatch):
    """A full temporary folder while standard input is spooled is a DataFileError naming
    <stdin> (the bare OSError was reported by the CLI as an error of standard output), and no
    spool is left behind."""
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(b"t,a\n0,1\n1,2\n")))
    monkeypatch.setattr(pio.tempfile, "tempdir", str(tmp_path))

    class Full(io.BufferedRandom):
        def write(self, b):
            raise OSError(28, "No space left on device")
    monkeypatch.setattr(pio.os, "fdopen", lambda fd, mode: Full(io.FileIO(fd, "r+")))
    with pytest.raises(pio.DataFileError, match=r"<stdin>: cannot spool standard input .*"
                                                r"No space left on device"):
        pio.DataTable("-", [["t", "a"]])
    assert list(tmp_path.iterdir()) == []
