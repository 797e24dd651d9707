"""Cueing inputs and outputs: vehicle files, configuration files, the command line, and the
OutSim telemetry recorder (hand-made packets, and a sender on localhost)."""
import json
import re
import socket
import struct
import threading
import time
import tomllib

import numpy as np
import pytest

from pp3rss.cli import main
from pp3rss.cueing import config, read_vehicle, test_drive, write_vehicle
from pp3rss.cueing import telemetry as tm
from pp3rss.cueing.vehicle import VEHICLE_COLUMNS
from pp3rss.errors import DataFileError
from pp3rss.io import read_motion


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def write_csv(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(map(str, r)) for r in rows)
                    + "\n")


GOOD = [[0.0, 0, 0, 9.81, 0, 0, 0], [0.01, 0.1, 0, 9.81, 0, 0, 0.01],
        [0.02, 0.2, 0, 9.81, 0, 0, 0.02]]


# --- vehicle files ------------------------------------------------------------------------------

def test_vehicle_file_round_trip(tmp_path):
    v = test_drive("brake-turn", rate=20)
    write_vehicle(tmp_path / "v.csv", v)
    w = read_vehicle(tmp_path / "v.csv")
    assert np.array_equal(w.t, v.t) and np.array_equal(w.f, v.f)
    assert np.array_equal(w.omega, v.omega)


@pytest.mark.parametrize("edit,match", [
    (lambda h, r: (h[:-1], [x[:-1] for x in r]), r"line 1: missing column 'omega_z'"),
    (lambda h, r: (h, [r[0], r[2], r[1]]), r"line 4, column 't': time must strictly increase \(t = 0.01 s after"),
    (lambda h, r: (h, [r[0], [0.01, "nan", 0, 9.81, 0, 0, 0], r[2]]),
     r"line 3 \(t = 0.01 s\), column 'f_x': value must be finite"),
    (lambda h, r: (h + ["speed"], [x + [1] for x in r]), r"unknown column 'speed'"),
    (lambda h, r: (h, r[:1]), r"1 data row; a vehicle motion needs at least two"),
])
def test_bad_vehicle_files_are_located(tmp_path, capsys, edit, match):
    header, rows = edit(list(VEHICLE_COLUMNS), [list(r) for r in GOOD])
    path = tmp_path / "v.csv"
    write_csv(path, header, rows)
    with pytest.raises(DataFileError, match=match):
        read_vehicle(path)
    out = tmp_path / "m.csv"
    code, _, err = run(capsys, "cue", path, "--out", out, "--json", tmp_path / "m.json")
    assert code == 1 and err.count("\n") == 1 and str(path) in err
    assert "Traceback" not in err
    assert not out.exists() and not (tmp_path / "m.json").exists()


# --- configuration ------------------------------------------------------------------------------

def test_print_config_parses_back_to_the_defaults(capsys):
    code, out, _ = run(capsys, "cue", "--print-config")
    assert code == 0
    cfg = config.from_mapping(tomllib.loads(out), "printed")
    d = config.defaults()
    for table in config.SCHEMA:
        for key in config.SCHEMA[table]:
            a, b = cfg[table][key], d[table][key]
            assert (a is None and b is None) or np.array_equal(a, b), (table, key)
    assert "rate_limit = 0.05235987755982" in out and "3 deg/s" in out


@pytest.mark.parametrize("text,match", [
    ("[tilt]\nrate_limt = 0.1\n", r"unknown key 'tilt.rate_limt'"),
    ("[tilt]\nrate_limit = -0.1\n", r"key 'tilt.rate_limit': must be > 0"),
    ("[translational]\nomega = [1.0, 1.0]\n", r"key 'translational.omega': must be a list of 3"),
    ("[workspace]\nx = [0.2, 0.5]\n", r"key 'workspace.x': must satisfy lo <= 0 <= hi"),
    ("[wash]\na = 1\n", r"unknown table \[wash\]"),
    ("mode = \"mpc\"\n", r"key 'mode': must be one of 'classical', 'optimal'"),
    ("[limit]\nf = [10.0, 1.0, 1.0]\n", r"key 'limit.f': the horizontal limits must be below g"),
    ("[yaw]\nwashout = 1\n", r"key 'yaw.washout': must be true or false"),
    ("[adaptive]\nmax_iterations = 2.5\n", r"key 'adaptive.max_iterations': must be a whole"),
])
def test_bad_config_names_the_key_and_writes_nothing(tmp_path, capsys, text, match):
    path = tmp_path / "cue.toml"
    path.write_text(text)
    with pytest.raises(config.CueConfigError, match=match):
        config.load(path)
    v, out = tmp_path / "v.csv", tmp_path / "m.csv"
    write_csv(v, VEHICLE_COLUMNS, GOOD)
    code, _, err = run(capsys, "cue", v, "--config", path, "--out", out)
    assert code == 1 and str(path) in err and err.count("\n") == 1
    assert not out.exists()


def test_config_keys_change_the_result(tmp_path):
    from pp3rss import Robot
    from pp3rss.cueing import cue
    v = test_drive("lane-change", rate=50)
    a = cue(v, Robot.paper(), config={"scale": {"f": [0.5, 0.3, 0.5]}}).motion
    b = cue(v, Robot.paper()).motion
    n = min(a.t.size, b.t.size)             # each may be extended to stop at home
    assert np.abs(a.pose[:n, 1] - b.pose[:n, 1]).max() > 0.05


# --- command line -------------------------------------------------------------------------------

def test_vehicle_cue_dynamics_pipeline(tmp_path, capsys):
    v, m, a, js, figs = (tmp_path / n for n in ("v.csv", "m.csv", "a.csv", "m.json", "figs"))
    assert run(capsys, "vehicle", "lane-change", "--rate", 50, "--out", v)[0] == 0
    code, out, err = run(capsys, "cue", v, "--out", m, "--json", js, "--plot", figs)
    assert code == 0, err
    assert "f_y" in out and "felt RMSE" in out
    mo = read_motion(m)                      # rate columns present: no derived-rates warning
    metrics = json.loads(js.read_text())
    # the 501 samples, and the rest samples the move home needed (at the input's rate)
    assert mo.t.size == metrics["samples"] == 501 + metrics["feasibility"]["rest"]["extended"]
    assert metrics["feasibility"]["feasible"] is True
    assert set(metrics["felt"]) == {"f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z"}
    assert 0 < metrics["felt"]["f_y"]["correlation"] <= 1
    assert sorted(p.name for p in figs.iterdir()) == sorted(
        f"felt_{a}.png" for a in metrics["felt"])
    code, _, err = run(capsys, "dynamics", m, "--out", a)
    assert code == 0, err
    code, out, err = run(capsys, "cue", v, "--mode", "optimal", "--out", m)
    assert code == 0 and "mode optimal" in out


@pytest.mark.parametrize("args,match", [
    (["--plot", "afile"], r"--plot .*afile: exists and is not a folder"),
    (["--plot", "afile/figs"], r"--plot .*afile/figs: .*afile is a file, not a folder"),
    (["--plot", "-"], r"--plot -: figures need a folder, not standard output"),
    (["--out", "-", "--json", "-"], r"--out - and --json -: only one output can go to "
                                    r"standard output"),
    (["--json", "m.csv"], r"--out and --json name the same file"),
    (["--plot", "figs/felt_f_x.png"], r"--plot .*felt_f_x.png: exists and is not a folder"),
])
def test_cue_outputs_are_checked_before_the_work(tmp_path, capsys, monkeypatch, args, match):
    """A --plot that cannot be a folder, or two outputs on standard output or in one file: a
    one-line error before any work, and nothing written (no motion, no metrics, no folder)."""
    import pp3rss.cueing
    monkeypatch.chdir(tmp_path)
    assert run(capsys, "vehicle", "lane-change", "--rate", 20, "--out", "v.csv")[0] == 0
    (tmp_path / "afile").write_text("keep me\n")
    (tmp_path / "figs").mkdir()
    (tmp_path / "figs" / "felt_f_x.png").write_text("")
    calls = []
    monkeypatch.setattr(pp3rss.cueing, "cue", lambda *a, **k: calls.append(1))
    argv = ["cue", "v.csv"] + (["--out", "m.csv"] if "--out" not in args else []) + args
    code, out, err = run(capsys, *argv)
    assert code == 1 and err.count("\n") == 1, err
    assert re.search(match, err), err
    assert not calls and out == ""                       # refused before the work
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "figs", "v.csv"]
    assert (tmp_path / "afile").read_text() == "keep me\n"
    assert [p.name for p in (tmp_path / "figs").iterdir()] == ["felt_f_x.png"]


def test_cue_with_the_metrics_on_stdout_keeps_the_table_off_it(tmp_path, capsys):
    v, m = tmp_path / "v.csv", tmp_path / "m.csv"
    assert run(capsys, "vehicle", "lane-change", "--rate", 20, "--out", v)[0] == 0
    code, out, err = run(capsys, "cue", v, "--out", m, "--json", "-")
    assert code == 0, err
    assert json.loads(out)["feasibility"]["feasible"] is True     # stdout is the JSON alone
    assert "felt RMSE" in err


def test_vehicle_command_options(tmp_path, capsys):
    out = tmp_path / "v.csv"
    assert run(capsys, "vehicle", "turn", "--radius", -30, "--speed", 10, "--duration", 5,
               "--out", out)[0] == 0
    v = read_vehicle(out)
    assert v.f[:, 1].min() == pytest.approx(-10 ** 2 / 30)        # a right turn
    assert v.omega[:, 2].min() == pytest.approx(-10 / 30)
    code, _, err = run(capsys, "vehicle", "rest", "--radius", 3, "--out", out)
    assert code == 1 and "takes no option 'radius'" in err
    code, _, err = run(capsys, "vehicle", "sine-sweep", "--axis", "f_q", "--out", out)
    assert code == 1 and "'axis' must be one of" in err


def test_test_drives_are_planar_kinematics():
    """f = (v', v^2 kappa, g), omega = (0, 0, v kappa): the braking drive's speed integrates
    its deceleration to a stop, the turn's lateral force is v^2 / R."""
    b = test_drive("braking", speed=20.0, amplitude=5.0, rate=200)
    dv = np.sum(0.5 * (b.f[1:, 0] + b.f[:-1, 0]) * np.diff(b.t))
    assert dv == pytest.approx(-20.0, rel=1e-6)
    tr = test_drive("turn", speed=15.0, radius=50.0)
    assert tr.f[:, 1].max() == pytest.approx(4.5) and tr.omega[:, 2].max() == pytest.approx(0.3)
    for name in ("rest", "surge-step", "braking", "lane-change", "turn", "brake-turn",
                 "sine-sweep"):
        d = test_drive(name, rate=20)
        assert np.array_equal(d.f[0], [0, 0, 9.81]) and not np.any(d.omega[0])


# --- telemetry ----------------------------------------------------------------------------------

def classic_packet(time_ms, angvel, hpr, accel, vel=(0, 0, 0), pos=(0, 0, 0), pid=None):
    """An OutSim packet written field by field from the layout of LFS's InSim.txt."""
    b = struct.pack("<I", time_ms) + struct.pack("<3f", *angvel) + struct.pack("<3f", *hpr)
    b += struct.pack("<3f", *accel) + struct.pack("<3f", *vel)
    b += struct.pack("<3i", *(int(p * 65536) for p in pos))
    return b + (struct.pack("<i", pid) if pid is not None else b"")


def test_hand_made_packets():
    p = tm.parse_outsim(classic_packet(2500, (0.1, 0.2, 0.3), (1.5, 0.25, -0.125),
                                       (1, 2, 3), (4, 5, 6), (10.5, -2, 0.25), pid=7))
    assert p["time_ms"] == 2500 and p["id"] == 7
    np.testing.assert_allclose(p["angvel"], [0.1, 0.2, 0.3], rtol=1e-7)
    assert (p["heading"], p["pitch"], p["roll"]) == (1.5, 0.25, -0.125)
    np.testing.assert_allclose(p["pos"], [10.5, -2, 0.25])
    with pytest.raises(tm.TelemetryError, match="60 bytes, expected 64 or 68"):
        tm.parse_outsim(bytes(60))
    # OutSim2 with header, time and main (opts d = 1 + 4 + 8): 72 bytes
    p2 = b"LFST" + struct.pack("<I", 99) + classic_packet(0, (0, 0, 1), (0, 0, 0), (0, 0, 0))[4:]
    assert tm.parse_outsim(p2, opts=0xD)["time_ms"] == 99
    assert tm.packet_size(0xFF) == 272                      # OutSimPack.h of LFS 0.6U9
    # every option (1ff, with OSO_EXTRA_1: SteerTorque, Spare): 280 bytes, main after 12
    full = (b"LFST" + struct.pack("<iI", 5, 4321)
            + classic_packet(0, (0.1, 0.2, 0.3), (1.0, 0.1, -0.2), (1, 2, 3))[4:]
            + bytes(20 + 12 + 8 + 160) + struct.pack("<2f", 2.5, 0.0))
    assert len(full) == tm.packet_size(0x1FF) == 280
    p3 = tm.parse_outsim(full, opts=0x1FF)
    assert p3["time_ms"] == 4321 and p3["id"] == 5 and p3["heading"] == 1.0
    np.testing.assert_allclose(p3["accel"], [1, 2, 3])
    with pytest.raises(tm.TelemetryError, match="expected 272 for OutSim Opts ff"):
        tm.parse_outsim(full, opts=0xFF)
    with pytest.raises(tm.TelemetryError, match="bits beyond 1ff"):
        tm.record(0, 0.1, opts=0x3FF)


def test_orientation_is_heading_then_pitch_then_roll():
    """LFS's angles (InSim.txt, OutSimPack.h): heading anticlockwise from above, pitch (nose
    up) and roll (right side down) about the car's own right and forward axes after the
    heading: the car's forward axis is the unit vector of azimuth Heading from +Y and elevation
    Pitch, whatever the roll, and its right axis stays horizontal without roll."""
    rng = np.random.default_rng(11)
    for h, p, r in rng.uniform([-np.pi, -0.5, -0.5], [np.pi, 0.5, 0.5], (20, 3)):
        R = tm.car_rotation(h, p, r)
        forward = np.array([-np.sin(h) * np.cos(p), np.cos(h) * np.cos(p), np.sin(p)])
        np.testing.assert_allclose(R[:, 1], forward, atol=1e-12)
        right0 = tm.car_rotation(h, p, 0.0)[:, 0]
        assert abs(right0[2]) < 1e-12
        # roll turns right and up about forward, right side down for roll > 0
        up0 = np.cross(right0, forward)
        np.testing.assert_allclose(R[:, 0], np.cos(r) * right0 - np.sin(r) * up0, atol=1e-12)
        # at rest, body frame (x forward, y left): f_x = g sin(pitch) (pushed back into the
        # seat when nose up), f_y = g cos(pitch) sin(roll) (pushed left when right side down)
        f, _ = tm.to_body(h, p, r, [0, 0, 0], [0, 0, 0])
        np.testing.assert_allclose(f[0], 9.81 * np.sin(p), atol=1e-12)
        np.testing.assert_allclose(f[1], 9.81 * np.cos(p) * np.sin(r), atol=1e-12)


@pytest.mark.parametrize("heading", [0.0, np.pi / 2, -2.0])
def test_conversion_to_the_body_frame_by_hand(heading):
    g = 9.81
    # driving forward (the car's forward is (-sin h, cos h, 0) in LFS's world axes) at 2 m/s^2
    # while turning left (anticlockwise from above) at 0.3 rad/s
    fwd = np.array([-np.sin(heading), np.cos(heading), 0.0])
    f, w = tm.to_body(heading, 0.0, 0.0, 2.0 * fwd, [0, 0, 0.3])
    np.testing.assert_allclose(f, [2.0, 0.0, g], atol=1e-12)
    np.testing.assert_allclose(w, [0.0, 0.0, 0.3], atol=1e-12)
    # a left turn's centripetal acceleration points to the car's left: f_y > 0
    left = np.array([-np.cos(heading), -np.sin(heading), 0.0])
    f, _ = tm.to_body(heading, 0.0, 0.0, 3.0 * left, [0, 0, 0])
    np.testing.assert_allclose(f, [0.0, 3.0, g], atol=1e-12)
    # at rest, nose up by p: gravity pushes the driver back into the seat, f_x = g sin p
    f, _ = tm.to_body(heading, 0.2, 0.0, [0, 0, 0], [0, 0, 0])
    np.testing.assert_allclose(f, [g * np.sin(0.2), 0.0, g * np.cos(0.2)], atol=1e-12)
    # at rest, rolled by r about the forward axis (right side down): f_y = g sin r (to the left)
    f, _ = tm.to_body(heading, 0.0, 0.3, [0, 0, 0], [0, 0, 0])
    np.testing.assert_allclose(f, [0.0, g * np.sin(0.3), g * np.cos(0.3)], atol=1e-12)
    # vectors given in the car's axes instead (frame "car"): right = -y_body
    f, w = tm.to_body(heading, 0.0, 0.0, [1.0, 0, 0], [0.5, 0, 0], frame="car")
    np.testing.assert_allclose(f, [0.0, -1.0, g], atol=1e-12)
    np.testing.assert_allclose(w, [0.0, -0.5, 0.0], atol=1e-12)


def packets_of_a_turn(n=40):
    """Packets of a car turning left at 0.5 rad/s and 10 m/s (centripetal 5 m/s^2), 10 ms."""
    out, expect = [], []
    for k in range(n):
        h = 0.3 + 0.5 * 0.01 * k
        left = np.array([-np.cos(h), -np.sin(h), 0.0])
        out.append(classic_packet(1000 + 10 * k, (0, 0, 0.5), (h, 0, 0), 5.0 * left))
        expect.append([0.01 * k, 0.0, 5.0, 9.81, 0.0, 0.0, 0.5])
    return out, np.array(expect)


def test_record_from_a_sender_on_localhost():
    packets, expect = packets_of_a_turn()
    ready = threading.Event()
    port = []
    result = {}

    def receive():
        result["v"] = tm.record(0, 5.0, max_packets=len(packets),
                                on_ready=lambda p: (port.append(p), ready.set()))

    th = threading.Thread(target=receive)
    th.start()
    assert ready.wait(5)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.sendto(b"garbage", ("127.0.0.1", port[0]))            # counted, skipped
    for p in packets:
        sock.sendto(p, ("127.0.0.1", port[0]))
        time.sleep(0.001)
    sock.close()
    th.join(10)
    v, stats = result["v"]
    assert stats["packets"] == len(packets) and stats["malformed"] == 1
    got = np.column_stack([v.t, v.f, v.omega])
    np.testing.assert_allclose(got, expect, atol=2e-6)             # float32 in the packets


def test_record_command_writes_a_vehicle_file(tmp_path, capsys):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    # a steady turn: the same body-frame values in every packet, so whichever packet the
    # recorder sees first (it may bind after the sender starts), 30 consecutive ones give t =
    # 0, 0.01, ... and constant f and omega
    packets, expect = packets_of_a_turn(3000)
    stop = threading.Event()

    def sender():
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for p in packets:
            if stop.is_set():
                break
            sock.sendto(p, ("127.0.0.1", port))
            time.sleep(0.002)
        sock.close()

    th = threading.Thread(target=sender)
    th.start()
    out = tmp_path / "v.csv"
    code, _, err = run(capsys, "record", "--port", port, "--duration", 5, "--packets", 30,
                       "--out", out)
    stop.set()
    th.join()
    assert code == 0, err
    v = read_vehicle(out)
    np.testing.assert_allclose(np.column_stack([v.t, v.f, v.omega]), expect[:30], atol=2e-6)


def test_record_without_packets_is_a_clear_error(tmp_path, capsys):
    out = tmp_path / "v.csv"
    code, _, err = run(capsys, "record", "--port", 0, "--duration", 0.3, "--out", out)
    assert code == 1 and "no OutSim packets received on UDP 127.0.0.1:" in err
    assert not out.exists()


# --- metrics ------------------------------------------------------------------------------------

def test_metrics_of_known_signals():
    from pp3rss.cueing.perception import compare
    t = np.arange(0, 30, 0.01)
    v = np.sin(0.9 * t) * np.exp(-0.03 * t)
    shift = 0.25
    cases = np.column_stack([0.5 * v, -v, np.sin(0.9 * (t - shift)) * np.exp(-0.03 * (t - shift)),
                             v, v, np.zeros_like(v)])
    veh = np.column_stack([v] * 6)
    thr = np.full(6, 0.2)
    m = compare(t, cases, veh, thr, max_delay=1.0)
    w = np.full(t.size, 0.01)
    w[[0, -1]] = 0.005
    rms = np.sqrt(np.sum(w * v ** 2) / w.sum())
    assert m["f_x"]["rmse"] == pytest.approx(0.5 * rms, rel=1e-12)
    assert m["f_x"]["correlation"] == pytest.approx(1.0, abs=1e-12)
    assert m["f_x"]["false_cues"]["duration"] == 0
    assert m["f_y"]["correlation"] == pytest.approx(-1.0, abs=1e-12)
    false = np.abs(v) > 0.2                            # every cue above threshold is reversed
    assert m["f_y"]["false_cues"]["duration"] == pytest.approx(np.sum(w[false]), rel=1e-12)
    assert m["f_y"]["false_cues"]["largest"] == pytest.approx(np.abs(v).max())
    assert abs(m["f_z"]["delay"] - shift) < 0.01       # within one sample
    assert m["omega_x"]["rmse"] == 0 and m["omega_x"]["delay"] == pytest.approx(0, abs=1e-9)
    assert m["omega_z"]["correlation"] is None          # a constant platform signal


def test_delay_by_fft_equals_the_direct_overlap_sums():
    """perception.delay's normalised cross-correlation (FFT and cumulative sums) gives the
    direct O(N L) sum over each overlap's lag, the parabolic peak included, on noisy shifted
    signals of random lengths."""
    from pp3rss.cueing.perception import delay
    rng = np.random.default_rng(0)

    def direct(t, a, b, max_delay):
        h = t[1] - t[0]
        L = int(min(max_delay / h, a.size - 1))

        def rho(lag):
            x, y = (a[lag:], b[:a.size - lag]) if lag >= 0 else (a[:lag], b[-lag:])
            den = np.sqrt(np.dot(x, x) * np.dot(y, y))
            return np.dot(x, y) / den if den > 0 else 0.0
        c = np.array([rho(lag) for lag in range(-L, L + 1)])
        k = int(np.argmax(c))
        lag = float(k - L)
        if 0 < k < c.size - 1 and c[k - 1] - 2 * c[k] + c[k + 1] < 0:
            lag += 0.5 * (c[k - 1] - c[k + 1]) / (c[k - 1] - 2 * c[k] + c[k + 1])
        return lag * h
    for _ in range(20):
        n = int(rng.integers(50, 3000))
        t = np.arange(n) * 0.01
        v = np.convolve(rng.normal(size=n), np.ones(20) / 20, "same")
        p = np.roll(v, int(rng.integers(-30, 30))) * 0.5 + 0.05 * rng.normal(size=n)
        assert abs(delay(t, p, v, 1.0) - direct(t, p, v, 1.0)) < 1e-9
