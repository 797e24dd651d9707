"""cue in pieces (pp3rss.cueing.stream.cue_file) against cue of the whole drive, and the
compiled piece loop of the online filters against its own steps and the batch filters."""
import numpy as np
import pytest

from pp3rss import Robot
from pp3rss.cueing import config, cue, test_drive
from pp3rss.cueing.online import OnlineClassical
from pp3rss.cueing.stream import cue_file
from pp3rss.cueing.vehicle import VehicleMotion, write_vehicle
from pp3rss.cueing.washout import classical
from pp3rss.cueing.workspace import Workspace
from pp3rss.errors import DataFileError
from pp3rss.rig import example_robot

RIG = example_robot()


def _jittered(v, seed=5, frac=0.3):
    rng = np.random.default_rng(seed)
    h = np.median(np.diff(v.t))
    t = v.t + rng.uniform(-frac, frac, v.t.size) * h * (np.arange(v.t.size) > 0)
    return VehicleMotion(t, v.f, v.omega, name=v.name, source=v.source)


@pytest.mark.parametrize("jitter", [False, True])
def test_pieces_equal_the_whole_drive(tmp_path, jitter):
    # brake-turn on the example rig: the prescale acts, the limiter binds, the move home
    # extends the drive; pieces of 333 rows cut through all of it
    v = test_drive("brake-turn", rate=100)
    if jitter:
        v = _jittered(v)
    src = tmp_path / "v.csv"
    write_vehicle(src, v)
    res = cue(v, RIG)
    metrics = cue_file(src, RIG, tmp_path / "m.csv", rows=333)
    m = res.motion
    got = np.loadtxt(tmp_path / "m.csv", delimiter=",", skiprows=1)
    want = np.column_stack([m.t, m.pose, m.pose_dot, m.pose_ddot])
    assert got.shape == want.shape
    # the same compiled loops on the same samples: bitwise (the CSV's shortest repr round trip
    # is exact)
    assert np.array_equal(got, want)
    a, b = dict(res.metrics), dict(metrics)
    assert a["felt"] == b["felt"] and a["perceived"] == b["perceived"]
    assert a["utilisation"] == b["utilisation"] and a["samples"] == b["samples"]
    fa, fb = a["feasibility"], b["feasibility"]
    for key in ("limiter", "rest", "gains", "min_gain", "reduced_intervals", "method", "checks"):
        assert fa[key] == fb[key], key
    # the check's usage: the RMS sums per piece (round-off), everything else exact
    ua, ub = fa["limits"]["usage"], fb["limits"]["usage"]
    assert ua.keys() == ub.keys()
    assert all(abs(ua[k] - ub[k]) <= 1e-12 * max(1.0, abs(ua[k])) for k in ua)
    assert fb["pieces"] == 333 and fa["limiter"]["prescale"]["x"] < 1


def test_one_piece_and_many_pieces_agree_and_a_bad_file_writes_nothing(tmp_path):
    v = test_drive("lane-change", rate=100)
    src = tmp_path / "v.csv"
    write_vehicle(src, v)
    cue_file(src, RIG, tmp_path / "a.csv", rows=10**6)
    cue_file(src, RIG, tmp_path / "b.csv", rows=97)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    # a time that goes back in a later piece: an error naming the time; the existing output
    # stays as it was
    lines = src.read_text().splitlines()
    lines[300] = lines[298]
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    before = (tmp_path / "a.csv").read_bytes()
    with pytest.raises(DataFileError, match="t"):
        cue_file(bad, RIG, tmp_path / "a.csv", rows=97)
    assert (tmp_path / "a.csv").read_bytes() == before


def test_online_run_in_pieces_equals_its_steps_and_the_batch_filters():
    robot = Robot.paper()
    cfg = config.defaults()
    ws = Workspace.from_robot(robot, cfg["workspace"])
    v = _jittered(test_drive("brake-turn", rate=100, duration=6.0), seed=2)
    G = np.array([0.7, 0.8, 1.0, 0.9, 0.6, 1.0])
    oc = OnlineClassical(robot, cfg, ws)
    parts = [oc.run(v.t[s], v.f[s], v.omega[s], G) for s in (slice(0, 101), slice(101, 102),
                                                             slice(102, None))]
    run = np.concatenate([np.concatenate(p, axis=1) for p in parts])
    oc.reset()
    one = np.concatenate(oc.run(v.t, v.f, v.omega, G), axis=1)
    assert np.array_equal(run, one)
    # the batch filters with the same gains: round-off of the sums (module doc of online)
    m, _ = classical(v, robot, cfg, np.broadcast_to(G, (v.t.size, 6)), workspace=ws)
    ref = np.concatenate([m.pose, m.pose_dot, m.pose_ddot], axis=1)
    assert np.all(np.abs(one - ref).max(axis=0) <= 1e-10 * (1.0 + np.abs(ref).max(axis=0)))
    with pytest.raises(ValueError, match="does not increase"):
        oc.run(v.t[-3:], v.f[-3:], v.omega[-3:])


def test_cli_cue_in_pieces_is_the_whole_drive(tmp_path, capsys):
    import json

    from pp3rss.cli import main
    v = test_drive("lane-change", rate=100, duration=12.0)
    src = tmp_path / "v.csv"
    write_vehicle(src, v)
    from pathlib import Path

    import pp3rss
    rig = str(Path(pp3rss.__file__).parent / "data" / "example_rig.toml")
    for rows, name in ((0, "a"), (97, "b")):
        assert main(["cue", str(src), "--robot", rig, "--out", str(tmp_path / f"{name}.csv"),
                     "--json", str(tmp_path / f"{name}.json"), "--pieces", str(rows)]) in (0, None)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    a, b = (json.loads((tmp_path / f"{x}.json").read_text()) for x in "ab")
    assert a["felt"] == b["felt"] and b["feasibility"]["pieces"] == 97
    assert "in pieces of 97 rows" in capsys.readouterr().err


def test_pieces_on_a_robot_without_limits_keep_the_workspace_check(tmp_path):
    # the paper robot has no limits table: the limiter keeps the workspace box and the
    # stream checks it block by block, as cue checks the whole motion
    robot = Robot.paper()
    assert not robot.params.has_limits
    v = test_drive("brake-turn", rate=50)
    src = tmp_path / "v.csv"
    write_vehicle(src, v)
    res = cue(v, robot)
    metrics = cue_file(src, robot, tmp_path / "m.csv", rows=101)
    got = np.loadtxt(tmp_path / "m.csv", delimiter=",", skiprows=1)
    m = res.motion
    assert np.array_equal(got, np.column_stack([m.t, m.pose, m.pose_dot, m.pose_ddot]))
    assert metrics["feasibility"]["checks"] == res.metrics["feasibility"]["checks"]
    assert "workspace" in metrics["feasibility"]["checks"]
    assert metrics["felt"] == res.metrics["felt"]
