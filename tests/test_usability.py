"""Issue 9 (a user's own designs and motions) and issue 8's I/O defects 3 and 11.

Dialects read or refused with their cause; one CSV language for both parsers; chunked reading
and the chunked dynamics equal to the whole-array computation; unit-mistake warnings; the
direction and size of an unreachable pose's miss checked against explicit geometry; sizing
equal to dynamics plus the same arithmetic by hand; custom motions with exact rates; simulate
writing the motion up to a stop; provenance sidecars; small fixes.
"""
import json
import os
import stat
import subprocess
import sys
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pp3rss.io as pio
from pp3rss import DataFileError, InputError, Pp3rssError, Robot, SingularityError
from pp3rss.analysis import actuator_motion, sizing
from pp3rss.cli import main
from pp3rss.errors import PlausibilityWarning, ProvenanceWarning
from pp3rss.io import (MOTION_COLUMNS, POSE_COLUMNS, DerivedRatesWarning, differentiate,
                       iter_motion, read_actuators, read_motion, read_table, write_motion,
                       write_table)
from pp3rss.kinematics import ik_coefficients, leg_reach, singularity_measures
from pp3rss.motions import Move, Sine, custom_motion, test_motion
from pp3rss.pipeline import dynamics_file, sizing_of
from pp3rss.provenance import check_meta
from pp3rss.simulate import simulate
from pp3rss.testing import random_params, smooth_motion
from pp3rss.trajectory import Motion

PAPER = Robot.paper()
HOME = PAPER.home
ROW1 = "0,0,0,0.5,0,0,0.1"
ROW2 = "0.5,0.01,0,0.5,0,0,0.2"
ROW3 = "1,0.02,0,0.5,0,0,0.3"
PLAIN = "t,x,y,z,roll,pitch,yaw\n" + "\n".join([ROW1, ROW2, ROW3]) + "\n"


def quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DerivedRatesWarning)
        return fn(*a, **k)


def pose_table(path):
    return read_table(path, [["t"], POSE_COLUMNS],
                      optional=[pio.POSE_DOT_COLUMNS, pio.POSE_DDOT_COLUMNS])


# --- item 3: CSV dialects --------------------------------------------------------------------

def _semi(text):
    return text.replace(",", ";")


DIALECTS = {
    "semicolon": _semi(PLAIN),
    "tab": PLAIN.replace(",", "\t"),
    "trailing comma": "\n".join(ln + "," for ln in PLAIN.splitlines()) + "\n",
    "trailing comma on rows only": PLAIN.replace("0.1\n", "0.1,\n"),
    "comment lines": "# exported by my rig\n# units SI\n" + PLAIN.replace(
        ROW2, "# a note between rows\n" + ROW2),
    "time header": PLAIN.replace("t,x", "time,x"),
    "units in brackets": "t [s],x [m],y (m),z [m],roll [rad],pitch [rad],yaw [rad]\n"
                         + PLAIN.split("\n", 1)[1],
    "CRLF and blank lines": PLAIN.replace("\n", "\r\n").replace(ROW3, "\r\n" + ROW3),
    "BOM and spaces": "\ufeff t , x , y , z , roll , pitch , yaw \n"
                      + PLAIN.split("\n", 1)[1].replace(",", " , "),
    "quoted cells": PLAIN.replace(ROW2, ",".join(f'"{c}"' for c in ROW2.split(","))),
}


@pytest.mark.parametrize("fast", [True, False])
@pytest.mark.parametrize("name", list(DIALECTS))
def test_unambiguous_dialects_read_as_the_plain_file(tmp_path, monkeypatch, name, fast):
    monkeypatch.setattr(pio, "FAST", fast)
    plain = tmp_path / "plain.csv"
    plain.write_text(PLAIN)
    f = tmp_path / "d.csv"
    f.write_bytes(DIALECTS[name].encode("utf-8"))
    want, got = pose_table(plain), pose_table(f)
    assert list(got) == list(want)
    for c in want:
        np.testing.assert_array_equal(got[c], want[c])


REFUSED = [
    ("t,x,y,z,roll,pitch,yaw [deg]\n" + ROW1 + "\n",
     r"line 1: column 'yaw \[deg\]': angles must be in radians \(convert the column: rad = "
     r"deg \* pi/180\)"),
    ("t [ms],x,y,z,roll,pitch,yaw\n" + ROW1 + "\n", r"'t \[ms\]': times must be in seconds"),
    ("t,x [mm],y,z,roll,pitch,yaw\n" + ROW1 + "\n", r"'x \[mm\]': lengths must be in metres"),
    ("t,x [furlong],y,z,roll,pitch,yaw\n" + ROW1 + "\n",
     r"unit 'furlong' is not 'm', the SI unit of 'x'"),
    (_semi(PLAIN).replace("0.01", "0,01"),
     r"line 3 \(t = 0.5 s\), column 'x': not a number: '0,01' \(a decimal comma\?"),
    (PLAIN.replace("0.01", "0,01"), r"line 3 \(t = 0.5 s\): 8 cells, expected 7 .*decimal commas"),
    ("t;x,y;z;roll;pitch;yaw\n", r"line 1: the header row mixes delimiters ',' and ';'"),
    ("t x y z roll pitch yaw\n0 0 0 0.5 0 0 0\n", r"no ',', ';' or tab between its names"),
    (PLAIN.replace(ROW2, ROW2 + " # note"),
     r"column 'yaw': not a number: '0.2 # note' \(a '#' comment must be on a line of its own\)"),
    ("t,x,,y,z,roll,pitch,yaw\n", r"column 3 of the header has no name"),
    (PLAIN.replace("0.01", "1_0"), r"column 'x': not a number: '1_0'"),
    (PLAIN.replace("0.01", "0x1"), r"column 'x': not a number: '0x1'"),
    (PLAIN.replace("0.01", "NaN"), r"column 'x': value must be finite, got 'NaN'"),
    (PLAIN.replace("0.01", "1e999"), r"column 'x': value must be finite \(it overflows"),
    ("t,x,y,z,roll,pitch,yaw,yaw_rate\n", r"unknown column 'yaw_rate' .*did you mean 'yaw_dot'"),
    ("time,t,x,y,z,roll,pitch,yaw\n", r"column 't' appears twice \(as 'time' and 't'\)"),
    ("# only a comment\n", r"no header row \(only comment lines\)"),
    ("# c\n" + PLAIN.replace(ROW3, "0.5,0,0,0.5,0,0,0"),
     r"line 5, column 't': time must strictly increase \(t = 0.5 s after t = 0.5 s\)"),
]


@pytest.mark.parametrize("fast", [True, False])
@pytest.mark.parametrize("text, match", REFUSED)
def test_ambiguous_or_wrong_files_are_refused_with_their_cause(tmp_path, monkeypatch, text,
                                                                match, fast):
    monkeypatch.setattr(pio, "FAST", fast)
    f = tmp_path / "m.csv"
    f.write_text(text)
    with pytest.raises(DataFileError, match=match) as exc:
        pose_table(f)
    assert str(exc.value).startswith(str(f)) and "\n" not in str(exc.value)


_cell = st.one_of(st.floats(allow_nan=False, allow_infinity=False).map(repr),
                  st.floats().map(lambda x: f"{x:.3e}"),
                  st.text(alphabet="0123456789.-+eE _#\"x,;nai", max_size=7))


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(rows=st.lists(st.lists(_cell, min_size=2, max_size=3), min_size=1, max_size=5),
       delim=st.sampled_from([",", ";", "\t"]))
def test_both_parsers_speak_one_language(tmp_path, rows, delim):
    """Whatever the fast path reads, the exact parser reads to the same doubles; whatever one
    refuses, the other refuses with the same located message."""
    f = tmp_path / "fuzz.csv"
    body = "\n".join(delim.join([str(k + 1)] + r) for k, r in enumerate(rows))
    f.write_text(delim.join(["t", "a", "b", "c"][:len(rows[0]) + 1]) + "\n" + body + "\n")
    groups = [["t"] + ["a", "b", "c"][:len(rows[0])]]
    out = []
    for fast in (True, False):
        old, pio.FAST = pio.FAST, fast
        try:
            out.append(read_table(f, groups))
        except DataFileError as exc:
            out.append(str(exc))
        finally:
            pio.FAST = old
    if isinstance(out[0], str) or isinstance(out[1], str):
        assert out[0] == out[1]
    else:
        for c in out[1]:
            np.testing.assert_array_equal(out[0][c].view(np.int64), out[1][c].view(np.int64))


def _read_both(f, groups, rows=50):
    """``f`` read in pieces of ``rows`` rows by the fast path and by the exact parser: dict
    column -> (N,) or the message."""
    out = []
    for fast in (True, False):
        old, pio.FAST = pio.FAST, fast
        try:
            with pio.DataTable(f, groups) as table:
                parts = list(table.chunks(rows))
            out.append({c: np.concatenate([p[c] for p in parts]) for c in parts[0]})
        except DataFileError as exc:
            out.append(str(exc))
        finally:
            pio.FAST = old
    return out


_DEEP = {"nan": lambda r: r.replace(r.split(",")[2], "nan", 1),
         "decimal comma": lambda r: r.replace(".", ",", 1),
         "inline comment": lambda r: r + " # note",
         "comment line": lambda r: "# a note\n" + r,
         "blank line": lambda r: "\n" + r,
         "time back": lambda r: "0.5" + r[r.index(","):],
         "short row": lambda r: r[:r.rindex(",")],
         "inf": lambda r: r.replace(r.split(",")[1], "-inf", 1),
         # not a defect: finite values whose sum overflows (the fast path's finiteness test
         # sums each column first)
         "huge values": lambda r: r.replace(r.split(",")[1], "1.7e308", 1)}


@pytest.mark.parametrize("block_bytes", [100, 1000, 4096])
@pytest.mark.parametrize("defect", [None] + list(_DEEP))
def test_fast_reader_in_blocks_reads_and_refuses_as_the_exact_parser(
        tmp_path, monkeypatch, block_bytes, defect):
    """pyarrow's streaming reader parses blocks of BLOCK_BYTES: across block edges, with a
    defect deep in the file (after pieces were already yielded, so that the exact parser takes
    over mid-file), it gives the exact parser's doubles bitwise, or its located message."""
    monkeypatch.setattr(pio, "BLOCK_BYTES", block_bytes)
    rng = np.random.default_rng(3)
    n = 400
    a = np.column_stack([np.arange(1.0, n + 1), rng.standard_normal((n, 2)) * 10.0 ** rng.integers(
        -30, 30, (n, 2))])
    rows = [",".join(repr(float(v)) for v in r) for r in a]
    if defect is not None:
        rows[300] = _DEEP[defect](rows[300])
    if defect == "huge values":
        rows[301] = _DEEP[defect](rows[301])
    f = tmp_path / "deep.csv"
    f.write_text("t,a,b\n" + "\n".join(rows) + "\n")
    skips = []                          # the rows pyarrow had read when the exact parser began
    exact_blocks = pio.DataTable._exact_blocks

    def spy(self, offset, lineno, skip, last_t):
        if pio.FAST:
            skips.append(skip)
        return exact_blocks(self, offset, lineno, skip, last_t)

    monkeypatch.setattr(pio.DataTable, "_exact_blocks", spy)
    fast, exact = _read_both(f, [["t", "a", "b"]])
    if defect in (None, "blank line", "huge values"):
        assert skips == []              # read by pyarrow alone, block edges included
    else:
        assert skips and 0 < skips[0] <= 300     # pyarrow read up to the defect's block
    if isinstance(exact, str):
        assert fast == exact
        assert "line 302" in exact or "line 303" in exact
    else:
        assert not isinstance(fast, str), fast
        for c in exact:
            np.testing.assert_array_equal(fast[c].view(np.int64), exact[c].view(np.int64))
        if defect is None:
            np.testing.assert_array_equal(exact["a"], a[:, 1])


def test_fast_reader_closed_early_stops_its_thread(tmp_path, monkeypatch):
    """A consumer that stops after the first piece (an error downstream) leaves no reading
    thread behind and the file closed."""
    import threading
    monkeypatch.setattr(pio, "BLOCK_BYTES", 4096)
    t = np.arange(20000) * 1e-3
    pose, pd, pdd = smooth_motion(PAPER.params, t)
    f = tmp_path / "m.csv"
    write_table(f, MOTION_COLUMNS, np.column_stack([t, pose, pd, pdd]))
    it = pio.iter_motion(f, rows=512)
    first = next(it)
    assert first.t.size == 512
    it.close()
    assert not [th for th in threading.enumerate() if th.name.startswith("pp3rss-csv")]


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_exact_round_trip_of_doubles(tmp_path, suffix):
    rng = np.random.default_rng(0)
    a = rng.standard_normal((2000, 3)) * 10.0 ** rng.integers(-300, 300, (2000, 3))
    a[:5] = [[0.0, -0.0, 5e-324], [1.0, 0.1, 1 / 3], [2.5e-5, 1e17, -1.7976931348623157e308],
             [np.pi, -np.e, 1e-7], [123456789.0, 1e21, 7.0]]
    t = np.arange(2000.0)
    f = tmp_path / f"x{suffix}"
    write_table(f, ["t", "a", "b", "c"], np.column_stack([t, a]))
    back = read_table(f, [["t", "a", "b", "c"]])
    np.testing.assert_array_equal(np.column_stack([back[c] for c in "tabc"]).view(np.int64),
                                  np.column_stack([t, a]).view(np.int64))


def test_parquet_motion_and_dynamics_equal_csv(tmp_path):
    m = test_motion("roll", HOME, rate=200)
    write_motion(tmp_path / "m.parquet", m)
    back = read_motion(tmp_path / "m.parquet")
    np.testing.assert_array_equal(back.pose, m.pose)
    dynamics_file(PAPER, tmp_path / "m.parquet", tmp_path / "a.parquet")
    dynamics_file(PAPER, m, tmp_path / "a.csv")
    a, b = read_actuators(tmp_path / "a.parquet"), read_actuators(tmp_path / "a.csv")
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    (tmp_path / "bad.parquet").write_text("not parquet")
    with pytest.raises(DataFileError, match="bad.parquet: not a Parquet file"):
        read_motion(tmp_path / "bad.parquet")


# --- chunks ----------------------------------------------------------------------------------

def _wrapped_file(tmp_path, n=500, rates=False):
    t = np.cumsum(np.r_[0.0, 0.002 + 0.001 * np.random.default_rng(1).random(n - 1)])
    pose, pd, pdd = smooth_motion(PAPER.params, t)
    pose[:, 5] += 5.0 * t                      # turns through several 2 pi
    pd[:, 5] += 5.0
    wrapped = pose.copy()
    wrapped[:, 5] = (pose[:, 5] + np.pi) % (2 * np.pi) - np.pi
    f = tmp_path / "w.csv"
    if rates:
        write_table(f, MOTION_COLUMNS, np.column_stack([t, wrapped, pd, pdd]))
    else:
        write_table(f, ["t"] + POSE_COLUMNS, np.column_stack([t, wrapped]))
    return f, t, pose, pd


def test_chunked_reading_is_bit_for_bit_the_whole_file(tmp_path):
    """Unwrapping and the finite differences (non-uniform grid) carried across chunk borders
    give exactly the whole-array result, for every chunk size."""
    f, t, pose, pd = _wrapped_file(tmp_path)
    whole = quiet(read_motion, f)
    # defect 3 of issue 8: the motion is continuous (unwrapped once where it is read)
    np.testing.assert_allclose(whole.pose[:, 5], pose[:, 5], rtol=0, atol=1e-12)
    assert np.abs(np.diff(whole.pose[:, 5])).max() < 0.1
    ref_pd = differentiate(whole.t, whole.pose)
    np.testing.assert_array_equal(whole.pose_dot, ref_pd)
    np.testing.assert_array_equal(whole.pose_ddot, differentiate(whole.t, ref_pd))
    for rows in (1, 2, 3, 7, 64):
        parts = list(quiet(lambda: list(iter_motion(f, rows=rows))))
        for a in ("t", "pose", "pose_dot", "pose_ddot"):
            np.testing.assert_array_equal(np.concatenate([getattr(p, a) for p in parts]),
                                          getattr(whole, a))


def test_differentiate_is_second_order_on_a_nonuniform_grid():
    t = np.cumsum(np.r_[0.0, 0.01 + 0.01 * np.random.default_rng(3).random(200)])
    e = [np.abs(differentiate(t * h, np.sin(3 * t * h)) - 3 * np.cos(3 * t * h)).max()
         for h in (0.25, 0.125)]
    assert 3.5 < e[0] / e[1] < 4.5           # halving the steps quarters the error


def test_chunked_dynamics_equals_the_whole_motion_and_names_the_global_sample(tmp_path):
    p = random_params(7)
    robot = Robot(p)
    t = np.arange(0, 0.6, 1e-3)
    pose, pd, pdd = smooth_motion(p, t, seed=4)
    m = Motion(t, pose, pd, pdd)
    ref = actuator_motion(robot, m)
    out = tmp_path / "a.csv"
    dynamics_file(robot, m, out, rows=97)
    a = read_actuators(out)
    np.testing.assert_array_equal(a["t"], t)
    np.testing.assert_allclose(a["q"], ref.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["qdot"], ref.qdot, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["qddot"], ref.qddot, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a["Q"], ref.Q, rtol=0, atol=1e-10 * np.abs(ref.Q).max())
    bad = pose.copy()
    bad[300, 2] = 5.0
    out.write_text("keep\n")
    with pytest.raises(Pp3rssError, match=r"sample 300 \(t = 0\.3 s\)"):
        dynamics_file(robot, Motion(t, bad, pd, pdd), out, rows=97)
    assert out.read_text() == "keep\n"


# --- issue 8 defect 11: atomic_write --------------------------------------------------------

def test_atomic_write_keeps_permissions_and_syncs_before_replacing(tmp_path, monkeypatch):
    f = tmp_path / "a.csv"
    f.write_text("old\n")
    os.chmod(f, 0o640)
    calls = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append("fsync"), real_fsync(fd))[1])
    monkeypatch.setattr(os, "replace", lambda a, b: (calls.append("replace"),
                                                     real_replace(a, b))[1])
    write_table(f, ["t"], np.zeros((1, 1)))
    assert stat.S_IMODE(f.stat().st_mode) == 0o640
    assert calls.index("fsync") < calls.index("replace")
    assert f.read_text() == "t\n0\n"


def test_atomic_write_to_a_pipe_writes_in_place(tmp_path):
    """An existing path that is not a regular file (here a FIFO; /dev/null, a device, alike)
    is written in place: replacing it by a file would, as root, have replaced the device."""
    import threading
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(open(fifo).read()), daemon=True)
    reader.start()
    write_table(fifo, ["t"], np.zeros((2, 1)))
    reader.join(10)
    assert got == ["t\n0\n0\n"]
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["pipe"]        # no temporary left


def test_atomic_write_through_a_symlink_replaces_its_target(tmp_path):
    """A link to a file: the file gets the data, the link stays a link (it used to be replaced
    by a regular file, which for /dev/stdout as root would have replaced the system's)."""
    target, link = tmp_path / "target.csv", tmp_path / "link.csv"
    target.write_text("old\n")
    link.symlink_to(target)
    write_table(link, ["t"], np.zeros((1, 1)))
    assert link.is_symlink() and target.read_text() == "t\n0\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.csv", "target.csv"]


def test_no_sidecar_next_to_a_pipe(tmp_path):
    """ik into a FIFO: the data go through it, and no FIFO.meta.json is made (as root,
    --out /dev/null would have made /dev/null.meta.json)."""
    import threading
    src, fifo = tmp_path / "m.csv", tmp_path / "pipe"
    write_motion(src, test_motion("heave", HOME, rate=50))
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(open(fifo).read()), daemon=True)
    reader.start()
    assert main(["ik", str(src), "--out", str(fifo)]) == 0
    reader.join(10)
    assert got and got[0].startswith("t,q_x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv", "pipe"]


def test_os_errors_of_the_system_are_one_line_others_keep_their_traceback(monkeypatch,
                                                                             capsys):
    """An OSError with an errno (the system's: a full disk behind stdout) is one line; one
    without (a broken install, e.g. llvmlite's library not loading) is not disguised as an
    output error."""
    import errno

    import pp3rss.cli.core as core

    def full(args):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(core, "cmd_motion", full)
    assert main(["motion", "heave", "--out", "-"]) == 1
    assert capsys.readouterr().err.strip() == \
        "pp3rss: error: standard output: No space left on device"

    def broken(args):
        raise OSError("Could not find/load shared object file: libllvmlite.so")
    monkeypatch.setattr(core, "cmd_motion", broken)
    with pytest.raises(OSError, match="libllvmlite"):
        main(["motion", "heave", "--out", "-"])


def test_write_error_on_standard_output_is_one_line(tmp_path):
    """stdout on a full device: one line naming standard output, exit 1, no traceback."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full here")
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "pp3rss", "motion", "heave", "--rate", "2000",
                            "--out", "-"], stdout=full, stderr=subprocess.PIPE, text=True)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines()[-1] == \
        "pp3rss: error: standard output: No space left on device"


def test_validate_out_names_two_motions_of_the_same_name_apart(tmp_path, capsys):
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        write_motion(tmp_path / d / "m.csv", test_motion("heave" if d == "a" else "sway",
                                                         HOME, rate=100))
    out = tmp_path / "eng.csv"
    assert main(["validate", "--engine", "pinocchio", "--motion", str(tmp_path / "a/m.csv"),
                 "--motion", str(tmp_path / "b/m.csv"), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    f1, f2 = tmp_path / "eng-m-1-pinocchio.csv", tmp_path / "eng-m-2-pinocchio.csv"
    assert f"to {f1}" in err and f"to {f2}" in err
    assert np.ptp(read_actuators(f1)["Q"][:, 2]) > 0       # heave loads F_z
    assert np.ptp(read_actuators(f2)["Q"][:, 1]) > 0       # sway loads F_y


def test_exudyn_validates_a_motion_with_yaw_written_modulo_2pi(tmp_path):
    """Issue 8, defect 3: Exudyn's solver failed on the 2 pi jump before the reader unwrapped."""
    pytest.importorskip("exudyn")
    t = np.arange(0, 0.3 + 1e-9, 1e-3)
    w = 2 * np.pi * 1.5
    pose = np.tile(HOME, (t.size, 1))
    pd, pdd = np.zeros_like(pose), np.zeros_like(pose)
    pose[:, 5] = np.pi - 0.2 + 2.0 * t + 0.1 * np.sin(w * t)       # through pi at t ~ 0.1 s
    pd[:, 5] = 2.0 + 0.1 * w * np.cos(w * t)
    pdd[:, 5] = -0.1 * w * w * np.sin(w * t)
    pose[:, 5] = (pose[:, 5] + np.pi) % (2 * np.pi) - np.pi
    f = tmp_path / "wy.csv"
    write_table(f, MOTION_COLUMNS, np.column_stack([t, pose, pd, pdd]))
    js = tmp_path / "v.json"
    assert main(["validate", "--engine", "exudyn", "--motion", str(f), "--step", "2.5e-4",
                 "--json", str(js)]) == 0
    rel = json.loads(js.read_text())["results"][0]
    worst = max(x for x in rel["rel"] if x is not None and np.isfinite(x))
    assert worst < 1e-4                  # Exudyn's error at this step is ~5e-6 of the peak


# --- item 2: unit mistakes --------------------------------------------------------------------

def _motion_file(tmp_path, pose, t, name="m.csv"):
    f = tmp_path / name
    write_table(f, ["t"] + POSE_COLUMNS, np.column_stack([t, pose]))
    return f


@pytest.mark.parametrize("mistake, match", [
    ("yaw in degrees", r"yaw_dot reaches -?4\d(\.\d+)? rad/s at t = .*degrees in a radians column"),
    ("roll in degrees", r"roll reaches 8 rad \(458.4 deg\) at t = .*on its side"),
    ("t in milliseconds", r"median time step 1 s .*is the t column in milliseconds"),
    ("x in millimetres", r"x reaches 90 m at t = .*millimetres in a metres column"),
])
def test_unit_mistakes_warn(tmp_path, mistake, match):
    m = test_motion({"yaw in degrees": "yaw", "roll in degrees": "roll",
                     "t in milliseconds": "surge", "x in millimetres": "surge"}[mistake],
                    HOME, rate=1000)
    pose, t = m.pose.copy(), m.t.copy()
    if mistake == "yaw in degrees":
        pose[:, 5] = np.degrees(pose[:, 5])
    elif mistake == "roll in degrees":
        pose[:, 3] = np.degrees(pose[:, 3])
    elif mistake == "t in milliseconds":
        t = t * 1000
    else:
        pose[:, 0] *= 1000
    f = _motion_file(tmp_path, pose, t)
    with pytest.warns(PlausibilityWarning, match=match):
        quiet(read_motion, f)


def test_plausible_motions_do_not_warn(tmp_path):
    t = np.arange(0, 4, 1e-3)
    pose, _, _ = smooth_motion(PAPER.params, t, amplitude=(0.3, 0.3, 0.05, 0.4, 0.4, 3.0))
    files = [_motion_file(tmp_path, pose, t, "s.csv")]
    for name in ("surge", "yaw", "roll"):
        files.append(tmp_path / f"{name}.csv")
        write_motion(files[-1], test_motion(name, HOME))
    with warnings.catch_warnings():
        warnings.simplefilter("error", PlausibilityWarning)
        for f in files:
            quiet(read_motion, f)


def test_cli_prints_the_warning(tmp_path):
    m = test_motion("yaw", HOME, rate=200)
    pose = m.pose.copy()
    pose[:, 5] = np.degrees(pose[:, 5])
    f = tmp_path / "deg.csv"
    write_table(f, MOTION_COLUMNS, np.column_stack([m.t, pose, np.degrees(m.pose_dot),
                                                    np.degrees(m.pose_ddot)]))
    r = subprocess.run([sys.executable, "-m", "pp3rss", "dynamics", str(f), "--out",
                        str(tmp_path / "a.csv")], capture_output=True, text=True)
    assert "pp3rss: warning: " + str(f) + ": yaw_dot reaches" in r.stderr


@pytest.mark.parametrize("seed", [None, 3, 11])
def test_unreachable_pose_says_direction_and_margin(seed):
    """The miss in metres against explicit geometry: |B_i - A_i| over a fine theta grid, and
    moving z by the stated amount puts the leg exactly at its reach limit (|E3| = rho)."""
    p = PAPER.params if seed is None else random_params(seed)
    robot = Robot(p)
    missed = 0
    for z, word in ((p.home[2] + 0.4, "high"), (0.05, "low")):
        pose = p.home.copy()
        pose[2] = z
        try:
            robot.inverse_kinematics(pose)
            continue               # l > a + b: reachable down to the base plane
        except Pp3rssError as e:
            exc = e
        missed += 1
        msg = str(exc)
        legs = exc.legs[0]
        import re
        for leg in legs:
            hit = re.search(rf"leg {leg}: the pose is ([0-9.e-]+) m too {word}", msg)
            assert hit, msg
            miss = float(hit.group(1))
            fixed = pose.copy()
            fixed[2] += -miss if word == "high" else miss
            E1, E2, E3 = ik_coefficients(p, fixed)
            rho = np.hypot(E1, E2)[leg - 1]
            assert abs(abs(E3[leg - 1]) - rho) < 2e-3 * rho      # 4 digits printed
        # leg_reach against brute force over theta_i
        th = np.linspace(-np.pi, np.pi, 200001)
        from pp3rss.kinematics import platform_vectors
        _, P = platform_vectors(p, pose)
        g = leg_reach(p, pose)
        for i in range(3):
            B = P[i] + np.array([0, 0, pose[2]])
            d = np.linalg.norm(B[None] - p.a * np.stack([np.cos(th), np.sin(th), 0 * th], 1),
                               axis=1)
            assert abs(d.min() - g["d_min"][i]) < 1e-9 and abs(d.max() - g["d_max"][i]) < 1e-9
    assert missed == 2 or (seed is not None and missed == 1)


def test_bad_pose_arguments_are_named():
    with pytest.raises(InputError, match=r"pose must have shape \(\.\.\., 6\).*got shape \(5,\)"):
        PAPER.inverse_kinematics([0, 0, 0.5, 0, 0])
    with pytest.raises(InputError, match=r"got shape \(3, 7\)"):
        PAPER.inverse_kinematics(np.zeros((3, 7)))
    bad = np.tile(HOME, (4, 1))
    bad[2, 4] = np.nan
    with pytest.raises(InputError, match=r"pose is not finite at sample 2 \(t = 0\.2 s\), "
                                         r"component 4 \(pitch\)"):
        PAPER.inverse_kinematics(bad, time=np.arange(4) * 0.1)


# --- item 1: sizing and custom motions --------------------------------------------------------

def test_sizing_equals_dynamics_plus_the_same_arithmetic_by_hand(tmp_path, capsys):
    p = random_params(5)
    rf = tmp_path / "robot.toml"
    rf.write_text(p.to_toml())
    robot = Robot.from_toml(rf)
    t = np.arange(0, 1.5, 1e-3)
    pose, pd, pdd = smooth_motion(p, t, seed=9)
    mf = tmp_path / "mine.csv"
    write_table(mf, MOTION_COLUMNS, np.column_stack([t, pose, pd, pdd]))
    af, js = tmp_path / "a.csv", tmp_path / "s.json"
    assert main(["dynamics", str(mf), "--robot", str(rf), "--out", str(af)]) == 0
    assert main(["sizing", str(mf), "--robot", str(rf), "--json", str(js)]) == 0
    table = capsys.readouterr().out
    assert "peak |Q| [N, N m]" in table and "reach [m]" in table
    s = json.loads(js.read_text())
    a = read_actuators(af)
    Q, qd = a["Q"], a["qdot"]
    T = t[-1] - t[0]
    by_hand = {"peak": np.abs(Q).max(0),
               "rms": np.sqrt(np.sum((Q[1:] ** 2 + Q[:-1] ** 2) / 2 * np.diff(t)[:, None], 0)
                              / T),
               "peak_speed": np.abs(qd).max(0), "peak_power": np.abs(Q * qd).max(0)}
    names = {"peak": pio.FORCE_COLUMNS, "rms": pio.FORCE_COLUMNS,
             "peak_speed": pio.JOINT_COLUMNS, "peak_power": pio.JOINT_COLUMNS}
    for key, v in by_hand.items():
        assert list(s[key]) == names[key]
        np.testing.assert_allclose([s[key][n] for n in names[key]], v, rtol=1e-12, atol=1e-12)
        assert s["motions"][str(mf)][key] == s[key]
    meas = singularity_measures(p, pose, a["q"])
    g = s["margins"]
    for i in range(3):
        assert g["type1"][f"leg {i + 1}"]["min"] == pytest.approx(
            np.abs(meas["type1"][:, i]).min(), rel=1e-12)
        # reach margin from the leg lengths' range, brute force: l against |B_i - A_i| ranges
        _, P = __import__("pp3rss.kinematics", fromlist=["x"]).platform_vectors(p, pose)
        h = P[:, i, 2] + pose[:, 2]
        r = np.hypot(P[:, i, 0], P[:, i, 1])
        margin = np.minimum(p.l - np.hypot(r - p.a, h), np.hypot(r + p.a, h) - p.l)
        assert g["reach"][f"leg {i + 1}"]["min"] == pytest.approx(margin.min(), rel=1e-12)
        assert g["reach"][f"leg {i + 1}"]["t"] == t[np.argmin(margin)]
    assert g["type2"]["min"] == pytest.approx(np.abs(meas["type2"]).min(), rel=1e-12)
    assert g["cond"]["max"] == pytest.approx(meas["cond"].max(), rel=1e-12)
    # chunking changes nothing but round-off, and the library's sizing agrees
    small = sizing_of(robot, read_motion(mf), rows=61)
    ref = sizing(actuator_motion(robot, read_motion(mf)))
    for key in by_hand:
        np.testing.assert_allclose(list(small[key].values()), ref[key], rtol=1e-12, atol=1e-9)


def test_sizing_json_envelope_over_two_motions(tmp_path, capsys):
    js = tmp_path / "s.json"
    assert main(["sizing", "yaw", "heave", "--rate", "200", "--json", str(js)]) == 0
    s = json.loads(js.read_text())
    assert s["peak"]["F_z"] == max(s["motions"]["yaw"]["peak"]["F_z"],
                                   s["motions"]["heave"]["peak"]["F_z"])
    assert s["margins"]["reach"]["leg 1"]["motion"] in ("yaw", "heave")
    assert "worst over the 2 motions" in capsys.readouterr().out


def test_custom_motion_has_exact_rates_and_ends_on_the_grid():
    moves = [Move(2, 0.03, 0.05, 0.4), Move("roll", 0.1, 0.2, 2.0, "step")]
    # plain sines (fade 0); the default fade-in is tested in test_motions
    sines = [Sine("yaw", 0.4, 0.7, 0.3, 0.0), Sine(0, 0.02, 1.3, 0.0, 0.0)]
    m = custom_motion(HOME, moves, sines, duration=2.0, rate=500.0)
    np.testing.assert_array_equal(m.t, np.arange(m.t.size) / 500.0)
    # Table 1 pattern at z: 4 moves of 0.03/0.05 + 0.05/0.4 = 0.725 s each -> 2.9 s > 2.0
    assert m.t[-1] == pytest.approx(2.9, abs=1e-12)
    # finite differences on a fine grid: central differences are exact for the quadratic
    # pieces up to round-off eps A / h, and O(h^2 |f'''|) for the sines (h = 1e-5 s)
    h = 1e-5
    f = custom_motion(HOME, moves, sines, duration=2.0, rate=1 / h)
    jumps = np.abs(np.diff(f.pose_ddot[:, [2, 3]], axis=0)).max(axis=1) > 0
    ok = ~(np.r_[False, jumps] | np.r_[jumps, False])[1:-1]
    num = (f.pose[2:] - f.pose[:-2]) / (2 * h)
    w = 2 * np.pi * np.array([1.3, 0.7])
    tol_d = 1e-10 + h ** 2 / 6 * np.array([0.02 * w[0] ** 3, 0, 0, 0, 0, 0.4 * w[1] ** 3])
    err = np.abs(num - f.pose_dot[1:-1])[ok]
    assert np.all(err <= 2 * tol_d + 1e-9)
    num2 = (f.pose_dot[2:] - f.pose_dot[:-2]) / (2 * h)
    tol_dd = 1e-6 + h ** 2 / 6 * np.array([0.02 * w[0] ** 4, 0, 0, 0, 0, 0.4 * w[1] ** 4])
    assert np.all(np.abs(num2 - f.pose_ddot[1:-1])[ok] <= 2 * tol_dd)
    # the last pose is held, rates zero for the moves; the sampled motion is the fine one's
    assert m.pose_dot[-1, 2] == 0 and m.pose[-1, 3] == pytest.approx(HOME[3] + 0.1)
    np.testing.assert_allclose(m.pose, f.pose[::200], rtol=0, atol=1e-12)


def test_cli_custom_motion_degrees_and_errors(tmp_path, capsys):
    out = tmp_path / "c.csv"
    assert main(["motion", "--move", "yaw", "20", "40", "200", "--sine", "z", "0.01", "2",
                 "--deg", "--rate", "250", "--out", str(out)]) == 0
    m = read_motion(out)
    assert np.abs(m.pose[:, 5] - HOME[5]).max() == pytest.approx(np.radians(20), rel=1e-12)
    assert np.abs(m.pose_dot[:, 5]).max() == pytest.approx(np.radians(40), rel=1e-12)
    np.testing.assert_array_equal(m.t, np.arange(m.t.size) / 250.0)
    for argv, msg in ((["--profile", "scurve"], "--profile scurve needs --jerk J"),
                      (["--sine", "yaw", "1"], "--sine takes DOF AMPLITUDE FREQUENCY"),
                      (["--sine", "yaw", "0.1", "1"], "a motion of sines only needs a duration"),
                      (["--move", "spin", "1", "1", "1"], "unknown degree of freedom 'spin'"),
                      (["--move", "z", "0.3", "0.1", "1"], "unreachable"),
                      ([], "needs a Table 1 name")):
        assert main(["motion", *argv, "--out", str(tmp_path / "x.csv")]) == 1
        assert msg in capsys.readouterr().err
    assert main(["motion", "yaw", "--move", "z", "1", "1", "1", "--out", str(out)]) == 1


# --- item 4: simulate stops early -------------------------------------------------------------

def test_simulate_that_stops_writes_the_motion_up_to_the_stop(tmp_path, capsys):
    robot = Robot.paper()
    t = np.linspace(0, 2.0, 101)
    q0 = robot.inverse_kinematics(robot.home)
    Q = np.tile(robot.gravity_forces(robot.home) + np.array([0, 0, 600.0, 0, 0, 0]),
                (t.size, 1))
    with pytest.raises(SingularityError) as exc:
        simulate(robot, t, Q, q0, np.zeros(6))
    part, te = exc.value.simulation, exc.value.stop_time
    assert part.t[-1] == te and t[0] < te < t[-1] and part.stats["stopped"]["time"] == te
    k = part.t.size - 2                       # samples 0..k, then the state at the stop
    assert t[k] < te <= t[k + 1]
    # the samples before the stop are those of a run that ends there
    ok = simulate(robot, t[:k + 1], Q[:k + 1], q0, np.zeros(6))
    np.testing.assert_allclose(part.q[:-1], ok.q, rtol=0, atol=1e-12)
    m = singularity_measures(robot.params, part.motion.pose[-1])
    assert min(np.abs(m["type1"]).min(), abs(m["type2"])) == pytest.approx(
        robot.singularity_tol, rel=1e-3)
    # the CLI writes it, says where and why, and exits 3
    f = tmp_path / "act.csv"
    pio.write_actuators(f, t, np.tile(q0, (t.size, 1)), np.zeros((t.size, 6)),
                        np.zeros((t.size, 6)), Q)
    out = tmp_path / "sim.csv"
    assert main(["simulate", "--forces", str(f), "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert "simulation stopped at t =" in err and "singularity" in err
    assert f"wrote the motion up to the stop ({part.t.size} samples" in err
    sim = read_motion(out)
    np.testing.assert_allclose(sim.t, part.t, rtol=0, atol=0)
    np.testing.assert_allclose(sim.pose, part.motion.pose, rtol=0, atol=1e-12)


def test_simulate_states_its_open_loop_accuracy(tmp_path, capsys):
    m = test_motion("heave", HOME, rate=1000)
    f = tmp_path / "a.csv"
    assert main(["dynamics", str(_save(tmp_path, m)), "--out", str(f)]) == 0
    d = read_actuators(f)
    n = 60
    pio.write_actuators(f, d["t"][:n], d["q"][:n], d["qdot"][:n], d["qddot"][:n], d["Q"][:n])
    assert main(["simulate", "--forces", str(f), "--out", str(tmp_path / "s.csv")]) == 0
    assert "O(dt) where forces jump between samples and O(dt^2)" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:          # the help in-process (no interpreter start)
        main(["simulate", "--help"])
    out = " ".join(capsys.readouterr().out.split())   # as wrapped at any terminal width
    assert e.value.code == 0 and "O(dt^2)" in out and "exit status is 3" in out


def _save(tmp_path, m, name="m.csv"):
    write_motion(tmp_path / name, m)
    return tmp_path / name


# --- item 5: provenance -----------------------------------------------------------------------

def test_actuator_and_joint_files_carry_their_robot_and_mode(tmp_path, capsys):
    mf = _save(tmp_path, test_motion("yaw", HOME, rate=100))
    af = tmp_path / "a.csv"
    assert main(["dynamics", str(mf), "--out", str(af)]) == 0
    meta = json.loads((tmp_path / "a.csv.meta.json").read_text())
    from pp3rss.provenance import robot_hash
    assert meta["robot"]["sha256"] == robot_hash(PAPER.params) and meta["branches"] == [1, 1, 1]
    assert meta["kind"] == "actuators" and "dynamics" in meta["command"]
    assert af.read_text().startswith("t,q_x,")          # the CSV contract: header first
    # another robot: the mismatch is named, and nothing is written
    other = random_params(2)
    rf = tmp_path / "other.toml"
    rf.write_text(other.to_toml())
    out = tmp_path / "sim.csv"
    assert main(["simulate", "--forces", str(af), "--robot", str(rf), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "made with robot 'paper robot (Table 2)'" in err and str(rf) in err
    assert "--ignore-meta" in err and not out.exists()
    # joint files: fk uses the sidecar's working mode, warns on another explicit one
    pose = HOME.copy()
    jf = tmp_path / "j.csv"
    assert main(["ik", "--pose", *map(str, pose), "--branches", "-1", "1", "1",
                 "--out", str(jf)]) == 0
    assert json.loads((tmp_path / "j.csv.meta.json").read_text())["branches"] == [-1, 1, 1]
    q = pio.read_joints(jf)["q"][0]
    np.testing.assert_allclose(q, PAPER.inverse_kinematics(pose, branches=[-1, 1, 1]))
    mo = tmp_path / "fk.csv"
    guess = ["--guess", *map(str, pose)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DerivedRatesWarning)
        assert main(["fk", str(jf), *guess, "--out", str(mo)]) == 1     # 1 row: no rates
    capsys.readouterr()
    jf3 = tmp_path / "j3.csv"
    pio.write_joints(jf3, np.arange(3) * 0.01, np.tile(q, (3, 1)), np.zeros((3, 6)),
                     np.zeros((3, 6)))
    (tmp_path / "j3.csv.meta.json").write_text((tmp_path / "j.csv.meta.json").read_text())
    assert main(["fk", str(jf3), *guess, "--out", str(mo)]) == 0
    assert "working mode [-1, 1, 1] (from its sidecar)" in capsys.readouterr().err
    np.testing.assert_allclose(read_motion(mo).pose[0], pose, atol=1e-9)
    main(["fk", str(jf3), *guess, "--branches", "1", "1", "1", "--out", str(mo)])
    assert ("pp3rss: warning: " + str(jf3) + ": made in working mode [-1, 1, 1]"
            in capsys.readouterr().err)
    with pytest.warns(ProvenanceWarning, match=r"used here with --branches \[1, 1, 1\]"):
        check_meta(jf3, PAPER.params, [1, 1, 1])
    # a file rewritten without provenance loses its stale sidecar; stdout has none
    write_motion(af, test_motion("yaw", HOME, rate=50))
    assert not (tmp_path / "a.csv.meta.json").exists()
    r = subprocess.run([sys.executable, "-m", "pp3rss", "dynamics", str(mf), "--out", "-"],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.startswith("t,q_x")
    assert not list(tmp_path.glob("-*"))


# --- item 6: small ones -----------------------------------------------------------------------

def test_ik_pose_options(tmp_path, capsys):
    mf = _save(tmp_path, test_motion("yaw", HOME, rate=100))
    args = ["ik", "--pose", *map(str, HOME)]
    assert main(args + [str(mf)]) == 1
    assert "either --pose or a motion file, not both" in capsys.readouterr().err
    assert main(args) == 0
    assert "cond(W^-1 diag(k_i))" in capsys.readouterr().out


def test_middle_link_axial_inertia_may_be_zero():
    import dataclasses
    p = dataclasses.replace(PAPER.params, I_la=0.0)
    robot = Robot(p)
    m = test_motion("yaw", HOME, rate=100)
    Q0 = robot.inverse_dynamics(m.pose, m.pose_dot, m.pose_ddot)
    Q2 = PAPER.inverse_dynamics(m.pose, m.pose_dot, m.pose_ddot)
    np.testing.assert_allclose(Q0, Q2, rtol=1e-12, atol=1e-9)      # I_la never enters Q


def test_unreachable_samples_are_counted_over_the_whole_file(tmp_path, capsys):
    """Issue 21, item 11: a file with unreachable samples in three runs, across the 8192-row
    chunk boundaries, and past them: every command that stops on them (ik, dynamics, sizing,
    read in chunks, and the whole-motion inverse kinematics) lists the first 5 and counts the
    rest of the whole file, the same number (it counted the first chunk's only: "and 186 more"
    in one command, "892" in another)."""
    from pp3rss import Robot, UnreachableError
    from pp3rss.trajectory import Motion
    robot = Robot.paper()
    t = np.arange(20000) / 1000.0
    pose = np.tile(robot.home, (t.size, 1))
    bad = np.zeros(t.size, bool)
    bad[8000:8300] = bad[16380:16390] = bad[19990:] = True
    pose[bad, 2] += 5.0
    zero = np.zeros_like(pose)
    f = tmp_path / "bad.csv"
    write_motion(f, Motion(t, pose, zero, zero))
    want = f"sample 8004 (t = 8.004 s) and {bad.sum() - 5} more ("
    with pytest.raises(UnreachableError) as info:
        robot.inverse_kinematics(pose, time=t)
    assert want in str(info.value)
    for argv in (["ik", str(f), "--out", str(tmp_path / "j.csv")],
                 ["dynamics", str(f), "--out", str(tmp_path / "a.csv")],
                 ["sizing", str(f)]):
        assert main(argv) == 1
        err = capsys.readouterr().err
        assert want in err and "not checked" not in err, (argv, err)
