"""Sweeps with vehicle drives as the workload (issue 24, item 3): each design cued (classical
mode, one pass through the limiter), its cued motion checked and sized, the felt-cue metrics
as columns; the same rows from this process and a resume (and a Dask LocalCluster, in
test_sweep.py where the cluster is); the columns
against ``cue`` on the design's robot file; bad keys refused in one line.

Small on purpose: 2 designs, one lane change at 20 Hz (201 samples), no Table 1 motion, no
envelope, no workspace.
"""
import json
import re
from pathlib import Path

import pytest

from pp3rss import Robot
from pp3rss.cueing import cue, test_drive, write_vehicle
from pp3rss.cueing.perception import AXES
from pp3rss.params import load_toml
from pp3rss.pipeline import sizing_of
from pp3rss.rig import check
from pp3rss.sweep import SerialExecutor, SweepFileError, load_sweep, read_results, run_sweep
from pp3rss.sweep.spec import TOP_KEYS

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "src" / "pp3rss" / "data" / "example_rig_drives.toml"
DOCS = ROOT / "docs" / "sweep.md"

SWEEP = f"""
robot = "{RIG}"
method = "grid"
levels = 2
motions = []
envelope = false
workspace = false
vehicles = ["lane.csv"]
chunk = 1
[parameters]
"drives.theta.ratio" = [40.0, 60.0]
[pareto]
felt_rmse_over_threshold = "min"
motor_peak_power_total = "min"
"""


def write_sweep(d):
    """The sweep file SWEEP and its vehicle file in folder ``d``."""
    write_vehicle(d / "lane.csv", test_drive("lane-change", rate=20))
    (d / "sweep.toml").write_text(SWEEP)
    return d / "sweep.toml"


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    return write_sweep(tmp_path_factory.mktemp("cue"))


@pytest.fixture(scope="module")
def serial_run(sweep_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial") / "out"
    res = run_sweep(load_sweep(sweep_file), out, executor=SerialExecutor(), progress=False,
                    figures=False)
    return res, out


def test_rows_are_cue_check_and_sizing_of_the_design(serial_run, sweep_file):
    res, out = serial_run
    assert [r["status"] for r in res.rows] == ["ok", "ok"]
    vehicle = test_drive("lane-change", rate=20)
    for row in res.rows:
        robot = Robot(load_toml(out / "robots" / f"design-{row['design']}.toml"))
        c = cue(vehicle, robot, mode="classical")
        felt = c.metrics["felt"]
        for a in AXES:
            assert row[f"felt_rmse_lane_{a}"] == felt[a]["rmse"]
            assert row[f"felt_corr_lane_{a}"] == felt[a]["correlation"]
        s = c.metrics["summary"]["felt"]["rmse_over_threshold"]
        assert row["felt_rmse_over_threshold_lane"] == row["felt_rmse_over_threshold"] == s
        assert row["felt_false_cue_duration"] == \
            c.metrics["summary"]["felt"]["false_cue_duration"]
        sz = sizing_of(robot, c.motion)
        assert row["peak_tau"] == max(sz["peak"][f] for f in ("tau1", "tau2", "tau3"))
        assert row["motor_peak_power_total"] == sz["motor"]["total"]["peak_power"]
        assert row["feasible"] == check(robot, c.motion).feasible
    # the drives' ratio changes the motor cost, not the cue (the limits bind nowhere here)
    assert res.rows[0]["motor_peak_power_total"] != res.rows[1]["motor_peak_power_total"]
    assert set(res.pareto) == {"felt_rmse_over_threshold", "motor_peak_power_total"}


def test_resume_gives_the_same_rows(serial_run, tmp_path):
    """A lost chunk: only its design again, the same rows (the Dask LocalCluster run is
    test_sweep.py's test_vehicle_drives_on_the_dask_cluster_equal_this_process, on that
    module's cluster)."""
    import shutil
    res, ref = serial_run
    expected = read_results(ref / "results.parquet")
    out = tmp_path / "out"
    shutil.copytree(ref, out)
    chunks = sorted((out / "chunks").iterdir())
    lost = [r["design"] for r in json.loads(chunks[-1].read_text())["rows"]]
    chunks[-1].unlink()
    (out / "results.parquet").unlink()
    again = run_sweep(load_sweep(res.source), out, executor=SerialExecutor(), progress=False,
                      figures=False)
    assert again.evaluated == len(lost) == 1 and again.reused == 1
    assert read_results(out / "results.parquet") == expected


def test_a_drive_name_with_options_and_the_fingerprint(sweep_file):
    """A table {drive, label, options} is the drive test_drive gives; the same drive as a
    file gives the same fingerprint's vehicle data, another config another fingerprint."""
    base = sweep_file.read_text()
    d = sweep_file.parent
    (d / "by_name.toml").write_text(base.replace(
        'vehicles = ["lane.csv"]', 'vehicles = [{drive = "lane-change", rate = 20, '
                                   'label = "lane"}]'))
    a, b = load_sweep(sweep_file), load_sweep(d / "by_name.toml")
    assert a.vehicle_names == b.vehicle_names == ["lane"]
    assert a.fingerprint() == b.fingerprint()
    (d / "cue.toml").write_text("[scale]\nf = [0.4, 0.4, 0.4]\n")
    (d / "scaled.toml").write_text(base.replace('workspace = false',
                                                'workspace = false\ncueing = "cue.toml"'))
    assert load_sweep(d / "scaled.toml").fingerprint() != a.fingerprint()


BAD = [
    ('vehicles = ["lane-chang"]', r"key 'vehicles': 'lane-chang' is neither a vehicle drive "
                                  r"\(did you mean lane-change"),
    ('vehicles = ["nowhere.csv"]', r"key 'vehicles': 'nowhere.csv' is neither .* nor a vehicle "
                                   r"file \(.*nowhere.csv does not exist\)"),
    ('vehicles = [{drive = "brake-tunr"}]',
     r"key 'vehicles': a table's 'drive' must be a vehicle drive, got 'brake-tunr' \(did you "
     r"mean brake-turn\?\)"),
    ('vehicles = [{drive = "lane-change", speeed = 3}]',
     r"key 'vehicles': vehicle drive 'lane-change' takes no option 'speeed'"),
    ('vehicles = ["lane-change", "lane-change"]', r"key 'vehicles' lists a vehicle twice"),
    ('vehicles = ["lane-change"]\ncueing = "missing.toml"',
     r"key 'cueing': the cueing configuration .*missing.toml does not exist"),
    ('vehicles = ["lane-change"]\ncueing = "bad.toml"', r"key 'cueing': .*bad.toml.*bogus"),
    ('vehicles = ["lane-change"]\ncueing = "optimal.toml"',
     r"key 'cueing': .*optimal.toml sets mode = 'optimal'; a sweep cues in the classical mode"),
    ('cueing = "optimal.toml"', r"key 'cueing' given but no 'vehicles'"),
]


@pytest.mark.parametrize("line, message", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_bad_vehicle_keys_are_one_line_naming_the_file_and_key(tmp_path, line, message):
    (tmp_path / "bad.toml").write_text("bogus = 1\n")
    (tmp_path / "optimal.toml").write_text('mode = "optimal"\n')
    f = tmp_path / "sweep.toml"
    f.write_text(f'method = "grid"\nlevels = 2\nmotions = []\n{line}\n[parameters]\n'
                 '"geometry.platform_radius" = [0.2, 0.3]\n')
    with pytest.raises(SweepFileError, match=message) as exc:
        load_sweep(f)
    assert str(exc.value).startswith(str(f)) and "\n" not in str(exc.value)


def test_docs_key_table_is_the_sweep_file_keys():
    """docs/sweep.md's table of keys holds every key of a sweep file with TOP_KEYS' text."""
    text = DOCS.read_text()
    section = text.split("## The sweep file", 1)[1].split("\n## ", 1)[0]
    rows = dict(re.findall(r"^\| `([a-z_]+)` \| (.*) \|$", section, re.M))
    assert rows == TOP_KEYS


def test_a_bad_vehicle_on_the_command_line_is_one_line(tmp_path, capsys):
    from pp3rss.cli import main
    f = tmp_path / "sweep.toml"
    f.write_text('method = "grid"\nlevels = 2\nmotions = []\nvehicles = ["lane.csv"]\n'
                 '[parameters]\n"geometry.platform_radius" = [0.2, 0.3]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"pp3rss: error: {f}: key 'vehicles': ")
    assert not out.exists()


def test_a_drive_that_cannot_be_cued_is_the_status_and_the_rest_goes_on(tmp_path,
                                                                        monkeypatch):
    """A drive cue() refuses (CueingInfeasibleError) makes the status ``vehicle LABEL: ...``;
    its felt columns and the summary stay empty, the other drive's are computed, and its cued
    motion is sized and checked."""
    import pp3rss.cueing as cueing
    from pp3rss.cueing import CueingInfeasibleError
    from pp3rss.sweep import from_dict
    real = cueing.cue

    def cue_or_fail(vehicle, robot, **kw):
        if vehicle.name == "bad":
            raise CueingInfeasibleError("no admissible motion at t = 1 s (limits: stroke q_y)")
        return real(vehicle, robot, **kw)
    monkeypatch.setattr(cueing, "cue", cue_or_fail)
    sw = from_dict({"robot": str(RIG), "method": "random", "samples": 1, "motions": [],
                    "envelope": False, "workspace": False,
                    "vehicles": [{"drive": "lane-change", "rate": 20, "label": "good"},
                                 {"drive": "lane-change", "rate": 20, "label": "bad"}],
                    "parameters": {"drives.theta.ratio": [40.0, 50.0]}},
                   where=str(tmp_path / "s.toml"))
    res = run_sweep(sw, tmp_path / "out", executor=SerialExecutor(), progress=False,
                    figures=False)
    for row in res.rows:
        assert row["status"] == "vehicle bad: no admissible motion at t = 1 s (limits: stroke q_y)"
        assert row["felt_rmse_good_f_y"] > 0 and row["felt_rmse_bad_f_y"] is None
        assert row["felt_rmse_over_threshold"] is None
        assert row["peak_tau"] > 0 and "usage_stroke" in row and row["feasible"] is not None
    assert res.front == []
