"""pp3rss serve on localhost sockets, each run against an independent check of the contract
(robot-model.md, "Live loop"): every datagram decoded (magic, version, CRC, seq + 1), every
pose admissible by pp3rss.admissibility, q the pose's inverse kinematics, q / q_dot / q_ddot / Q
within the robot file's limits, Q the inverse dynamics of the joint motion, q_dot the derivative
of q and q_ddot of q_dot between ticks, nothing NaN.

Most runs tick the loop on a virtual clock (Server.tick at t = k / rate, as fast as it computes)
with real sockets for telemetry, control and set-points, so that faults land at known ticks and a
silence of seconds costs no waiting; one run uses the real-time loop (Server.run) and one the
command line with signals."""
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from importlib import resources

import numpy as np
import pytest

from pp3rss import Robot
from pp3rss.admissibility import evaluate
from pp3rss.cueing import test_drive
from pp3rss.cueing.telemetry import outsim_packet
from pp3rss.serve import config as scfg
from pp3rss.serve import protocol as P
from pp3rss.serve.loop import Server
from pp3rss.serve.telemetry import OutSimInput
from pp3rss.testing import random_limits, random_params

EXAMPLE = str(resources.files("pp3rss").joinpath("data/example_rig.toml"))


@pytest.fixture(scope="module")
def example():
    return Robot.from_toml(EXAMPLE)


def receiver():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    return s


def drain(sock, into):
    while True:
        try:
            into.append(sock.recv(4096))
        except BlockingIOError:
            return into


def outsim_of(f, w, time_ms):
    """An OutSim packet (heading, pitch, roll 0: LFS world axes X right, Y forward, Z up) whose
    body-frame specific force and angular velocity are f, w (to_body's inverse there)."""
    accel = (-f[1], f[0], f[2] - 9.81)
    return outsim_packet(time_ms, (-w[1], w[0], w[2]), 0.0, 0.0, 0.0, accel)


# --- the independent check ----------------------------------------------------------------------

def check_contract(robot, datagrams, rate, seq0=0):
    """Decode every datagram and check the contract; returns the decoded fields as arrays.
    seq0: the first datagram's seq (a piece of a longer stream: benchmarks/serve_bench.py)."""
    assert datagrams, "no set-point received"
    d = [P.decode_setpoint(x) for x in datagrams]           # magic, version, CRC, size
    seq = np.array([x["seq"] for x in d])
    assert seq[0] == seq0 and np.all(np.diff(seq) == 1), "seq must be +1 per datagram from 0"
    t = np.array([x["t"] for x in d])
    assert np.all(np.diff(t) > 0)
    # ticks are on the grid k / rate (skipped ones leave a multiple of the period)
    k = t * rate
    assert np.allclose(k, np.round(k), atol=1e-6)
    f = {n: np.array([x[n] for x in d]) for n in ("q", "q_dot", "q_ddot", "Q", "pose")}
    for n, v in f.items():
        assert np.all(np.isfinite(v)), f"{n} not finite"
    pose, q, qd, qdd, Q = f["pose"], f["q"], f["q_dot"], f["q_ddot"], f["Q"]
    ev = evaluate(robot.params, pose)
    bad = ~ev.admissible
    assert not bad.any(), f"inadmissible pose at t = {t[bad][:3]}: {ev.violated(np.flatnonzero(bad)[0])}"
    # q is the pose's inverse kinematics (theta_i up to whole turns, continuous)
    q_ik = robot.inverse_kinematics(pose)
    dq = q - q_ik
    dq[:, 3:] -= 2 * np.pi * np.round(dq[:, 3:] / (2 * np.pi))
    assert np.abs(dq).max() < 1e-9
    L = robot.limits
    acc = np.full(6, np.inf)
    for j in range(6):
        rec = L.actuator(j)
        if rec is None:
            continue
        if j < 3 and rec["stroke"] is not None:
            lo, hi = rec["stroke"]
            assert np.all(q[:, j] >= lo) and np.all(q[:, j] <= hi), f"stroke {j}"
        if rec["speed"] is not None:
            assert np.abs(qd[:, j]).max() <= rec["speed"], f"speed {j}"
        if rec["accel"] is not None:
            acc[j] = rec["accel"]
            assert np.abs(qdd[:, j]).max() <= rec["accel"], f"accel {j}"
        e = rec["force" if j < 3 else "torque"]
        if e is not None:
            assert np.abs(Q[:, j]).max() <= e, f"effort {j}"
    # Q is the model's inverse dynamics of the joint motion (the numpy reference, joint space)
    Q_ref = robot.inverse_dynamics_joint(pose, qd, qdd)
    assert np.allclose(Q, Q_ref, rtol=1e-7, atol=1e-7 * (1 + np.abs(Q_ref).max()))
    # derivatives between ticks: with |q_ddot| <= A on the interval, the trapezoid rule on
    # q_dot is exact to A dt^2 / 4; q_ddot is constant in the pose over an interval and varies
    # in the joints only through the state's change (well below 5 % of the limit per tick)
    # (between ticks one period apart: after a stall the loop skips the ticks it missed and
    # flags the late one; over the gap the receiver's trapezoid rule is not that accurate)
    flags = np.array([x["flags"] for x in d])
    on_time = np.abs(np.diff(t) * rate - 1.0) < 1e-6
    dt = np.diff(t)[on_time, None]
    A = np.where(np.isfinite(acc), acc, np.abs(qdd).max(axis=0) + 1.0)
    e_q = np.abs(np.diff(q, axis=0)[on_time] - dt * 0.5 * (qd[1:] + qd[:-1])[on_time])
    assert np.all(e_q <= A * dt ** 2 / 4 * (1 + 1e-6) + 1e-12), "q_dot is not q's derivative"
    e_qd = np.abs(np.diff(qd, axis=0)[on_time] - dt * qdd[:-1][on_time])
    assert np.all(e_qd <= 0.05 * A * dt + 1e-12), "q_ddot is not q_dot's derivative"
    assert on_time.mean() > 0.5
    f["t"] = t
    f["state"] = np.array([x["state"] for x in d])
    f["flags"] = flags
    return f


# --- a loop on a virtual clock -------------------------------------------------------------------

class Bench:
    """A Server with real sockets, ticked at t = k / rate by the test."""

    def __init__(self, robot, rate=500.0, clock=time.perf_counter, text_to=None, **serve_keys):
        cue_cfg, serve_cfg = scfg.load(None)
        serve_cfg.update(rate=rate, **serve_keys)
        self.rate = rate
        self.rx = receiver()
        tel = OutSimInput("127.0.0.1", 0, serve_cfg)
        self.srv = Server(robot, cue_cfg, serve_cfg, tel, self.rx.getsockname(),
                          control=("127.0.0.1", 0), clock=clock, text=text_to)
        self.tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.tel_addr = tel.address
        self.ctl_addr = self.srv.control_address
        self.got = []
        self.k = 0

    def send(self, data):
        self.tx.sendto(data, self.tel_addr)

    def control(self, data):
        self.tx.sendto(P.encode_control(data) if isinstance(data, (str, int)) else data,
                       self.ctl_addr)

    def run(self, n, before=None):
        T = 1.0 / self.rate
        for _ in range(n):
            if before is not None:
                before(self.k)
            self.srv.tick(self.k * T, T, 0.0)
            self.k += 1
            if self.k % 50 == 0:
                drain(self.rx, self.got)
        drain(self.rx, self.got)

    def close(self):
        self.srv.close()
        self.tx.close()
        self.rx.close()


def test_datagram_codecs():
    q, qd, qdd, Q, pose = (np.arange(6) + 10 * i for i in range(5))
    b = P.encode_setpoint(P.RUNNING, P.FLAG_LIMITED | P.FLAG_LATE, 7, 1.25, q, qd, qdd, Q, pose)
    assert len(b) == 268 and b[:4] == b"PP3S"
    d = P.decode_setpoint(b)
    assert (d["state"], d["flags"], d["seq"], d["t"]) == (2, 9, 7, 1.25)
    assert np.array_equal(d["pose"], pose) and np.array_equal(d["q_ddot"], qdd)
    for bad in (b[:-1], b + b"\0", b[:100] + bytes([b[100] ^ 1]) + b[101:], b"XXXX" + b[4:]):
        with pytest.raises(P.ProtocolError):
            P.decode_setpoint(bad)
    for name, code in (("start", 1), ("stop", 2), ("e-stop", 3)):
        c = P.encode_control(name)
        assert len(c) == 12 and P.decode_control(c) == code
    c = P.encode_control(1)
    for bad in (c[:-1], c + b"\0", c[:8] + bytes(4), b"PP3S" + c[4:],
                struct.pack("<4sHH", b"PP3C", 1, 9) + struct.pack("<I", 0)):
        with pytest.raises(P.ProtocolError):
            P.decode_control(bad)


def test_print_config_round_trips(tmp_path):
    text = scfg.to_toml()
    assert "[serve]" in text and "stale = 0.1" in text and "rate = 1000.0" in text
    path = tmp_path / "c.toml"
    path.write_text(text.replace("stale = 0.1", "stale = 0.25"))
    cue_cfg, serve_cfg = scfg.load(path)
    assert serve_cfg["stale"] == 0.25 and serve_cfg["park"] is None
    path.write_text("[serve]\nstail = 1\n")
    with pytest.raises(scfg.ServeConfigError, match="serve.stail"):
        scfg.load(path)


def test_a_drive_streamed_as_outsim_keeps_the_contract(example):
    """Start, the lane change as OutSim packets at 100 Hz, a stop: parked at the end."""
    v = test_drive("lane-change", rate=100, duration=4.0, start=0.3, period=2.0)
    b = Bench(example, rate=250.0)
    T = 1.0 / b.rate
    t_run = 1.6                                  # the start ramp takes ramp_time (1 s)
    b.control("start")

    def before(k):
        t = k * T - t_run
        j = int(round(t * 100))
        if 0 <= j < v.t.size and k % 2 == 0:
            b.send(outsim_of(v.f[j], v.omega[j], int(round(v.t[j] * 1000))))
        if k == int((t_run + 4.0) / T):
            b.control("stop")
    b.run(int((t_run + 4.0 + 3.5) / T), before)
    f = check_contract(example, b.got, b.rate)
    st = f["state"]
    assert set(st) >= {P.PARKED, P.STARTING, P.RUNNING, P.STOPPING}
    assert st[-1] == P.PARKED and np.allclose(f["pose"][-1], example.home, atol=1e-6)
    running = st == P.RUNNING
    # the cue moved the platform (a lane change is a sway cue and a roll)
    assert np.ptp(f["pose"][running, 1]) > 0.01
    s = b.srv.stats()
    assert s["telemetry"]["refused"] == 0 and s["safety"]["violations"] == 0
    b.close()


@pytest.fixture(scope="module")
def random_rig():
    return Robot(random_limits(random_params(11), 11))


def test_faults_never_break_the_contract(random_rig):
    """Random bytes, truncated and oversized packets, NaN / inf / 3e38 fields, time running
    backwards, duplicates, a burst (in every other second), the sender silent for 2 s and back, control commands (and
    garbage) at random ticks including mid-ramp, on a random robot with limits."""
    rng = np.random.default_rng(5)
    b = Bench(random_rig, rate=500.0, fade=0.5)
    T = 1.0 / b.rate
    n = int(10.0 / T)
    silent = (int(5.0 / T), int(7.0 / T))
    # a violent drive: random steps of specific force and rates
    f_k = np.array([0.0, 0.0, 9.81])
    w_k = np.zeros(3)
    state = {"ms": 1000}
    controls = {int(0.01 / T): "start"}
    for k in sorted(rng.integers(int(7.5 / T), n - int(1.5 / T), 5)):
        controls[int(k)] = str(rng.choice(["start", "stop", "e-stop"]))
    controls[int(1.3 / T)] = "stop"            # mid start ramp ...
    controls[int(1.4 / T)] = "start"           # ... and started again mid stop ramp
    controls[n - int(1.2 / T)] = "start"
    controls[int(2.2 / T)] = "e-stop"          # while running: stop at once and hold ...
    controls[int(2.7 / T)] = "start"           # ... until the next start

    def before(k):
        nonlocal f_k, w_k
        if k in controls:
            b.control(controls[k])
        if k % 97 == 3:
            b.tx.sendto(bytes(rng.integers(0, 256, 12, dtype=np.uint8)), b.ctl_addr)
        if silent[0] <= k < silent[1]:
            return
        if k % 50 == 0:
            f_k = np.array([rng.normal(0, 4), rng.normal(0, 4), 9.81 + rng.normal(0, 2)])
            w_k = rng.normal(0, 0.5, 3)
        if k % 2:
            return
        state["ms"] += 4
        pkt = outsim_of(f_k, w_k, state["ms"])
        b.send(pkt)
        r = k % 40 if (k * T) % 2.0 < 1.0 else -1      # faults in every other second
        if r == 0:
            b.send(bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8)))
        elif r == 2:
            b.send(pkt[:63])                                      # truncated
        elif r == 4:
            b.send(pkt + bytes(40))                               # oversized
        elif r == 6:
            for bad in (float("nan"), float("inf"), 3e38):        # NaN, inf, 3e38 fields
                b.send(pkt[:8] + struct.pack("<f", bad) + pkt[12:])
        elif r == 8:
            b.send(pkt)                                           # duplicate
            b.send(outsim_of(f_k, w_k, state["ms"] - 200))        # time backwards
        elif r == 10:
            for _ in range(10):                                   # a burst at 10x the rate
                state["ms"] += 1
                b.send(outsim_of(f_k, w_k, state["ms"]))
    b.run(n, before)
    f = check_contract(random_rig, b.got, b.rate)
    s = b.srv.stats()
    tel = s["telemetry"]
    assert tel["malformed"] > 50 and tel["implausible"] > 50
    assert tel["duplicates"] > 10 and tel["out_of_order"] > 10
    assert s["control"]["refused"] > 10
    assert s["safety"]["violations"] == 0
    flags, st, t = f["flags"], f["state"], f["t"]
    assert np.any(flags & P.FLAG_REFUSED) and np.any(flags & P.FLAG_STALE)
    assert P.FADING in set(st) and P.RUNNING in set(st)
    # the e-stop holds until the start and brakes as hard as this rig's limits let the limiter
    # (here the piston's small force reserve: a slow stop), monotonically
    held = np.flatnonzero((t > 2.21) & (t < 2.7))
    assert np.all(st[held] == P.ESTOP)
    speed = np.linalg.norm(f["q_dot"][held], axis=1)
    assert speed[-1] <= 0.9 * speed[0] + 1e-9 and speed.max() <= 1.01 * speed[0] + 1e-9
    # silent from 5 s: faded out and home (at the nearest whole turn of yaw) by 6.8 s, at
    # rest, and the contract all along
    i = (t > 6.8) & (t < silent[1] * T)
    assert np.all(st[i] == P.FADING) and np.all(flags[i] & P.FLAG_STALE)
    d = f["pose"][i] - random_rig.home
    d[:, 5] -= 2 * np.pi * np.round(d[:, 5] / (2 * np.pi))
    assert np.abs(d).max() < 1e-3 and np.abs(f["q_dot"][i]).max() < 1e-2
    # and back: the cue fades in again (running) after serve.resume s of clean telemetry
    back = (t > silent[1] * T) & (st == P.RUNNING)
    assert back.any() and t[back][0] >= silent[1] * T + 0.5
    # the cue ran (faded in) between the faults: the platform moved while running
    run = st == P.RUNNING
    assert np.ptp(f["pose"][run, :3], axis=0).max() > 5e-3
    b.close()


def test_latency_from_packet_to_set_point(example):
    """The latency from a packet's arrival (stamped when the loop reads it: while waiting for
    the tick, or at the tick) to the first set-point that uses it, on a virtual clock whose
    ticks take no time: a packet read just after tick k's read (at k T + 0.1 T, as the wait
    would) is used by tick k + 1 (0.9 ticks); one waiting at the tick's read is used at once
    (0); of two read in one wait only the newer is used; packets before running are not
    counted.  At most 2 ticks."""
    b = Bench(example, rate=250.0, clock=lambda: 0.0)
    T = 1.0 / b.rate
    tel = b.srv.tel
    b.control("start")
    ms = [1000]

    def pkt():
        ms[0] += 4
        return outsim_of(np.array([0.5, 0.2, 9.81]), np.zeros(3), ms[0])
    states = []
    b.run(int(1.6 / T), lambda k: (b.send(pkt()), states.append(b.srv.state)))
    assert b.srv.state == P.RUNNING
    n0 = len(b.srv.latency)        # one a tick since running, none before
    assert n0 == len(states) - states.index(P.RUNNING) and np.all(np.array(b.srv.latency) == 0)
    expect = []
    for i in range(60):
        # after tick k, for tick k + 1
        t_read = (b.k - 1) * T
        kind = i % 3
        b.send(pkt())
        if kind == 0:                             # waiting at the tick's read: used now
            expect.append(0.0)
        elif kind == 1:                           # just after tick k's read: by tick k + 1
            tel.receive(t_read + 0.1 * T)
            expect.append(0.9 * T)
        else:                                     # two in one wait: the newer, at 0.7 T
            tel.receive(t_read + 0.3 * T)
            b.send(pkt())
            tel.receive(t_read + 0.7 * T)
            expect.append(0.3 * T)
        b.run(1)
    lat = np.array(b.srv.latency[n0:])
    assert lat.size == len(expect) and np.allclose(lat, expect, atol=1e-12)
    s = b.srv.stats()["latency"]
    assert s["packets"] == n0 + 60 and s["ticks"]["max"] <= 2.0
    assert abs(s["ticks"]["max"] - 0.9) < 1e-9 and abs(s["s"]["max"] - 0.9 * T) < 1e-12
    assert set(s["s"]) == {"p50", "p99", "max"}
    b.close()


def test_real_time_loop_and_log(example, tmp_path):
    """Server.run at 500 Hz for 1.2 s with a replay, started at once: the datagrams as
    received, the stats and the log."""
    from pp3rss.serve import serve
    v = test_drive("lane-change", rate=100, duration=3.0, start=0.2, period=1.5)
    cue_cfg, serve_cfg = scfg.load(None)
    serve_cfg.update(rate=500.0, ramp_time=0.3)
    rx = receiver()
    out = {}
    log = tmp_path / "log.csv"

    def go():
        out["stats"] = serve(example, cue_cfg, serve_cfg, rx.getsockname(), replay=v,
                             start=True, duration=1.2, log=str(log), install_signals=False)
    th = threading.Thread(target=go)
    th.start()
    got = []
    while th.is_alive():
        drain(rx, got)
        time.sleep(0.01)
    th.join()
    drain(rx, got)
    rx.close()
    f = check_contract(example, got, 500.0)
    s = out["stats"]
    assert s["ticks"] == len(got) and s["final_state"] == "parked"
    assert f["state"][-1] == P.PARKED
    assert s["compute_us"]["p50"] > 0 and "limiter" in s["breakdown_us"]
    # the replay's rows arrive at their own times: used by the next tick
    assert s["latency"]["packets"] > 10 and s["latency"]["ticks"]["p50"] <= 2.0
    import csv
    with open(log) as fh:
        rows = list(csv.reader(fh))
    from pp3rss.serve.loop import LOG_COLUMNS
    assert rows[0] == LOG_COLUMNS and len(rows) - 1 == s["ticks"]
    assert rows[0][:19] == ["t", "q_x", "q_y", "q_z", "theta1", "theta2", "theta3",
                            "q_x_dot", "q_y_dot", "q_z_dot", "theta1_dot", "theta2_dot",
                            "theta3_dot", "q_x_ddot", "q_y_ddot", "q_z_ddot", "theta1_ddot",
                            "theta2_ddot", "theta3_ddot"]
    logged = np.array(rows[1:], dtype=float)
    assert np.allclose(logged[:, 1:7], f["q"])


def _cli(argv, capsys):
    from pp3rss.cli import main
    rc = main(argv)
    return rc, capsys.readouterr().err


def test_bad_input_is_one_clear_line(capsys, tmp_path):
    v = tmp_path / "v.csv"
    from pp3rss.cueing.vehicle import write_vehicle
    write_vehicle(v, test_drive("rest", duration=1.0))
    base = ["serve", "--replay", str(v), "--setpoints", "udp:127.0.0.1:5599"]
    rc, err = _cli(base, capsys)           # the paper robot has no limits
    assert rc == 1 and err.count("\n") == 1
    assert "[limits.q_x] stroke" in err and "[limits.theta] accel" in err
    for args, words in (
            (["--setpoints", "udp:127.0.0.1"], "--setpoints"),
            (["--setpoints", "tcp:127.0.0.1:5"], "--setpoints"),
            (["--setpoints", "udp:no.such.host.invalid:5"], "unknown host"),
            (["--telemetry", "outsim:127.0.0.1:99999"], "--telemetry"),
            (["--control", "127.0.0.1:x"], "--control")):
        rc, err = _cli(["serve", "--robot", EXAMPLE, "--replay", str(v),
                        "--setpoints", "udp:127.0.0.1:5599"] + args, capsys)
        assert rc == 1 and words in err and err.count("\n") == 1, err
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    port = busy.getsockname()[1]
    rc, err = _cli(["serve", "--robot", EXAMPLE, "--replay", str(v), "--setpoints",
                    "udp:127.0.0.1:5599", "--control", f"127.0.0.1:{port}"], capsys)
    busy.close()
    assert rc == 1 and "cannot listen" in err and err.count("\n") == 1, err
    rc, err = _cli(["serve", "--robot", EXAMPLE, "--setpoints", "udp:127.0.0.1:5599"], capsys)
    assert rc == 1 and "--telemetry" in err


def test_signals_ramp_to_park_and_exit_0(tmp_path):
    """The command line with a control port: SIGINT while running ramps to park (a second
    SIGINT during the ramp does not skip it), exit status 0."""
    from pp3rss.cueing.vehicle import write_vehicle
    v = tmp_path / "v.csv"
    write_vehicle(v, test_drive("lane-change", rate=100, duration=30.0))
    rx = receiver()
    env = dict(os.environ)
    src = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.Popen(
        [sys.executable, "-m", "pp3rss", "serve", "--robot", EXAMPLE, "--replay", str(v),
         "--setpoints", f"udp:127.0.0.1:{rx.getsockname()[1]}", "--rate", "200", "--start",
         "--stats", str(tmp_path / "s.json")], env=env, stderr=subprocess.PIPE, text=True)
    got = []
    t0 = time.monotonic()
    sent = 0
    while proc.poll() is None and time.monotonic() - t0 < 120:
        drain(rx, got)
        states = [x[6] for x in got[-5:]]
        if sent == 0 and P.RUNNING in states and len(got) > 400:
            proc.send_signal(signal.SIGINT)
            sent = 1
        elif sent == 1 and P.STOPPING in states:
            proc.send_signal(signal.SIGINT)
            sent = 2
        time.sleep(0.01)
    rc = proc.wait(timeout=30)
    err = proc.stderr.read()
    drain(rx, got)
    rx.close()
    assert rc == 0, err
    assert sent == 2
    f = check_contract(Robot.from_toml(EXAMPLE), got, 200.0)
    st = f["state"]
    stopping = np.flatnonzero(st == P.STOPPING)
    assert st[-1] == P.PARKED and stopping.size * (1 / 200) >= 0.99   # the whole ramp (>= 1 s)
    assert "stopping -> parked" in err


@pytest.mark.parametrize("name", ["log.csv", "log.parquet"])
def test_log_is_written_in_blocks(tmp_path, name):
    """The tick log: the header and every row, CSV or Parquet, in blocks (here 7 rows)."""
    from pp3rss.serve.loop import LOG_COLUMNS, _Log
    log = _Log(tmp_path / name, 7)
    rows = np.arange(23 * len(LOG_COLUMNS), dtype=float).reshape(23, -1) / 7
    for r in rows:
        log.add(r)
    log.close()
    if name.endswith(".csv"):
        back = np.loadtxt(tmp_path / name, delimiter=",", skiprows=1)
        assert open(tmp_path / name).readline().strip().split(",") == LOG_COLUMNS
    else:
        import pyarrow.parquet as pq
        tab = pq.read_table(tmp_path / name)
        assert tab.column_names == LOG_COLUMNS
        back = np.column_stack([tab.column(c).to_numpy() for c in LOG_COLUMNS])
    assert np.array_equal(back, rows)


def test_one_file_configures_cue_and_serve(tmp_path):
    """The file serve --print-config writes is a valid cue --config too: cue ignores the
    [serve] table (it failed with 'unknown table [serve]'), serve reads it."""
    from pp3rss.cueing.config import load
    from pp3rss.serve.config import load as load_both, to_toml
    f = tmp_path / "live.toml"
    text = to_toml()
    assert "stale = 0.1 " in text
    f.write_text(text.replace("stale = 0.1 ", "stale = 0.25 "))
    assert load(f)["limiter"]["enabled"]
    assert load_both(f)[1]["stale"] == 0.25


def test_plant_closes_the_loop_on_a_simulated_rig(tmp_path, capsys):
    """Test mode without hardware: serve --plant (the example rig itself) --controller ctc on a
    short replay at 250 Hz: the plant tracks the set-points (small, finite error), the stats
    have the tracking error and saturation per actuator, the log the plant's q; a bad plant
    file or controller is one clear line, exit 1."""
    import csv
    import json
    from pp3rss.cueing.vehicle import write_vehicle
    v = tmp_path / "v.csv"
    write_vehicle(v, test_drive("lane-change", rate=100, duration=3.0, start=0.2, period=1.0))
    rx = receiver()
    base = ["serve", "--robot", EXAMPLE, "--replay", str(v), "--setpoints",
            f"udp:127.0.0.1:{rx.getsockname()[1]}"]
    rc, err = _cli(base + ["--rate", "250", "--start", "--duration", "1.6", "--plant", EXAMPLE,
                           "--controller", "ctc", "--stats", str(tmp_path / "s.json"),
                           "--log", str(tmp_path / "log.csv")], capsys)
    got = drain(rx, [])
    rx.close()
    assert rc == 0, err
    assert "simulated rig: tracking error" in err
    s = json.load(open(tmp_path / "s.json"))
    pl = s["plant"]
    assert pl["controller"] == "ctc" and pl["error"] is None and pl["ticks"] == s["ticks"]
    from pp3rss.names import ACTUATORS
    assert set(pl["tracking_error"]) == set(ACTUATORS) == set(pl["saturation"])
    e = np.array([[x["rms"], x["max"]] for x in pl["tracking_error"].values()])
    assert np.all(np.isfinite(e)) and e.max() < 2e-3 and e[:, 1].max() > 0
    assert all(0 <= x <= 1 for x in pl["saturation"].values())
    assert "plant" in s["breakdown_us"]
    with open(tmp_path / "log.csv") as fh:
        rows = list(csv.reader(fh))
    from pp3rss.serve.loop import LOG_COLUMNS, PLANT_COLUMNS
    assert rows[0] == LOG_COLUMNS + PLANT_COLUMNS and len(rows) - 1 == s["ticks"]
    logged = np.array(rows[1:], dtype=float)
    q, qp = logged[:, 1:7], logged[:, len(LOG_COLUMNS):]
    assert np.abs(qp - q).max() <= e[:, 1].max() + 1e-12
    f = check_contract(Robot.from_toml(EXAMPLE), got, 250.0)   # the set-points as always
    assert f["state"][-1] == P.PARKED
    for args, words in ((["--plant", str(tmp_path / "nope.toml")], "nope.toml"),
                        (["--plant", EXAMPLE, "--controller", "pid"], "--controller"),
                        (["--controller", "pd"], "--controller")):
        rc, err = _cli(base + args, capsys)
        assert rc == 1 and words in err and err.count("\n") == 1, err


def test_a_failing_plant_ends_the_simulation_not_the_loop(example, tmp_path):
    """A plant that fails (here: its integration raises, as at a singularity) is said once in
    the stats; the loop goes on and the log keeps its columns (NaN for the plant's q)."""
    from pp3rss.errors import SingularityError
    cue_cfg, serve_cfg = scfg.load(None)
    serve_cfg.update(rate=250.0)
    rx = receiver()
    tel = OutSimInput("127.0.0.1", 0, serve_cfg)
    log = tmp_path / "log.csv"
    srv = Server(example, cue_cfg, serve_cfg, tel, rx.getsockname(), log=str(log),
                 plant=example, controller="pd", start=True)

    def fail(t1):
        raise SingularityError("the plant reached a singular mass matrix")
    for k in range(20):
        if k == 10:
            srv.cl.advance = fail
        srv.tick(k / 250.0, 1 / 250.0, 0.0)
    s = srv.stats()
    srv.close()
    rx.close()
    assert s["ticks"] == 20 and s["plant"]["ticks"] == 10
    assert "singular mass matrix" in s["plant"]["error"]
    rows = np.loadtxt(log, delimiter=",", skiprows=1)
    from pp3rss.serve.loop import LOG_COLUMNS, PLANT_COLUMNS
    assert rows.shape == (20, len(LOG_COLUMNS + PLANT_COLUMNS)) and np.all(np.isnan(rows[10:, -6:]))
    assert np.all(np.isfinite(rows[:10, -6:]))


def test_a_port_that_is_not_ascii_digits_is_named():
    """'²' is a digit to str.isdigit but not to int(): a ValueError traceback before."""
    from pp3rss.errors import Pp3rssError
    from pp3rss.serve.telemetry import parse_address
    with pytest.raises(Pp3rssError, match="--setpoints .*port number"):
        parse_address("udp:127.0.0.1:\u00b2", "--setpoints", scheme="udp")


def _open_fds():
    return len(os.listdir("/proc/self/fd"))


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="counts /proc/self/fd")
def test_a_server_that_fails_to_start_closes_its_sockets(example, tmp_path):
    """Server.__init__ failing after its sockets are open (here the log's folder is missing)
    closes them: before, the set-point and control sockets stayed open while the error (and
    its traceback) lived, and the control port stayed taken."""
    from pp3rss.errors import Pp3rssError
    cue_cfg, serve_cfg = scfg.load(None)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s0:
        s0.bind(("127.0.0.1", 0))
        port = s0.getsockname()[1]
    tel = OutSimInput("127.0.0.1", 0, serve_cfg)
    n0 = _open_fds()
    with pytest.raises(Pp3rssError, match="--log") as info:
        Server(example, cue_cfg, serve_cfg, tel, ("127.0.0.1", 9), control=("127.0.0.1", port),
               log=str(tmp_path / "no" / "such" / "log.csv"))
    assert info.value is not None and _open_fds() == n0        # the traceback still held
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s1:
        s1.bind(("127.0.0.1", port))                             # the control port is free
    tel.close()


@pytest.mark.parametrize("name", ["log.csv", "log.parquet"])
def test_a_killed_serve_loses_at_most_a_second_of_log(tmp_path, name):
    """SIGKILL (no clean-up at all) after 2.5 s of set-points: the log holds every tick up to
    at most about a second before the kill, each row the datagram of its seq (the Parquet
    log's rows are in its partial stream, FILE.partial, until serve closes it; before, the
    Parquet file had no footer and could not be read at all)."""
    from pp3rss.cueing.vehicle import write_vehicle
    from pp3rss.serve.loop import read_log
    v = tmp_path / "v.csv"
    write_vehicle(v, test_drive("lane-change", rate=100, duration=30.0))
    rx = receiver()
    log = tmp_path / name
    env = dict(os.environ)
    src = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    rate = 200
    proc = subprocess.Popen(
        [sys.executable, "-m", "pp3rss", "serve", "--robot", EXAMPLE, "--replay", str(v),
         "--setpoints", f"udp:127.0.0.1:{rx.getsockname()[1]}", "--rate", str(rate), "--start",
         "--log", str(log)], env=env, stderr=subprocess.DEVNULL)
    got = []
    t0 = time.monotonic()
    try:
        while len(got) < 2.5 * rate and time.monotonic() - t0 < 120 and proc.poll() is None:
            drain(rx, got)
            time.sleep(0.005)
    finally:
        proc.kill()
        proc.wait()
    drain(rx, got)
    rx.close()
    assert len(got) >= 2.5 * rate
    path = log if name.endswith(".csv") else tmp_path / (name + ".partial")
    assert not (name.endswith(".parquet") and log.exists())     # never a half-written file
    rows = read_log(path)
    from pp3rss.serve.loop import LOG_COLUMNS
    assert list(rows) == LOG_COLUMNS
    n = rows["seq"].size
    # at most the block in hand (< 1 s of ticks) is lost (and a quarter of a second for the
    # writer thread to write the block before it on a loaded machine)
    assert n >= len(got) - 1.25 * rate, (n, len(got))
    d = [P.decode_setpoint(x) for x in got[:n]]
    assert np.array_equal(rows["seq"], np.arange(n))
    assert np.array_equal(np.column_stack([rows[c] for c in ("q_x", "q_y", "theta1")]),
                          np.array([x["q"][[0, 1, 3]] for x in d]))


def _expected_int(v, lo, hi, vmin, vmax):
    """The test's own mapping: v in [vmin, vmax] onto the integers lo..hi, nearest, clamped."""
    x = lo + (v - vmin) / (vmax - vmin) * (hi - lo)
    return int(np.clip(np.floor(x + 0.5), min(lo, hi), max(lo, hi)))


def test_text_output_for_diy_controllers_over_a_serial_loop(random_rig):
    """--text serial:loop://:115200: every line decoded (the template's fields by a regular
    expression of the test) is its set-point's q, q_dot and pose scaled as the template says
    (strokes and speed limits of the random rig, given ranges, padding, hexadecimal, an
    inverted axis, clamping), one line per text_rate; a bad template is one clear error."""
    import re
    from pp3rss.errors import Pp3rssError
    rig = random_rig
    L = rig.limits
    template = ("S<seq>,<state>:X<q_x:0..4095>Y<q_y:0000..4095>Z<q_z:4095..0>"
                "T<theta1:0x000..0xFFF:-3.2..3.2>V<q_x_dot:0..255>R<roll:0..999:-0.01..0.01>"
                "<<\r\n")
    v = test_drive("lane-change", rate=100, duration=3.0, start=0.2, period=1.0)
    b = Bench(rig, rate=500.0, text_to=("serial", "loop://", 115200), ramp_time=0.3,
              text=template, text_rate=100.0)
    port, out = b.srv.text.port, []
    b.control("start")
    ms = [1000]

    def before(k):
        j = k // 5 - 40
        if 0 <= j < v.t.size and k % 5 == 0:
            ms[0] += 10
            b.send(outsim_of(v.f[j], v.omega[j], ms[0]))
        if k % 5 == 1:                       # the thread writes each line (newest wins)
            b.srv.text.wait_idle()
            if port.in_waiting:
                out.append(port.read(port.in_waiting))
    b.run(int(3.0 * 500), before)
    b.srv.text.wait_idle()
    out.append(port.read(port.in_waiting))
    d = {x["seq"]: x for x in (P.decode_setpoint(g) for g in b.got)}
    lines = b"".join(out).decode("ascii").split("\r\n")
    assert lines[-1] == ""
    pat = re.compile(r"^S(\d+),(\d):X(\d+)Y(\d{4})Z(\d+)T([0-9A-F]{3})V(\d+)R(\d+)<$")
    stroke = [L.actuator(j)["stroke"] for j in range(3)]
    speed = L.actuator(0)["speed"]
    clipped_roll = 0
    seqs = []
    for line in lines[:-1]:
        m = pat.match(line)
        assert m, line
        seq = int(m.group(1))
        seqs.append(seq)
        x = d[seq]
        q, qd, pose = x["q"], x["q_dot"], x["pose"]
        assert int(m.group(2)) == x["state"]
        assert int(m.group(3)) == _expected_int(q[0], 0, 4095, *stroke[0])
        assert int(m.group(4)) == _expected_int(q[1], 0, 4095, *stroke[1])
        assert int(m.group(5)) == _expected_int(q[2], 4095, 0, *stroke[2])
        assert int(m.group(6), 16) == _expected_int(q[3], 0, 4095, -3.2, 3.2)
        assert int(m.group(7)) == _expected_int(qd[0], 0, 255, -speed, speed)
        assert int(m.group(8)) == _expected_int(pose[3], 0, 999, -0.01, 0.01)
        clipped_roll += not -0.01 <= pose[3] <= 0.01
    # one line every 5th set-point (500 Hz / 100 Hz), each written (the test waits for it)
    assert seqs == list(range(0, 5 * len(seqs), 5)) and len(seqs) == 300
    s = b.srv.stats()["text"]
    assert s["lines"] == 300 and s["dropped"] == 0 and s["errors"] == 0
    assert s["clipped"] == clipped_roll and clipped_roll > 0      # the lane change's roll
    assert {int(x) for x in re.findall(r"S\d+,(\d)", "".join(lines))} >= {1, 2}
    b.close()
    for bad, words in (("A<q_x:0..4095", "no field"), ("<q_w:0..9>", "unknown name 'q_w'"),
                       ("<theta1:0..4095>", "give its range"), ("<q_x>", "integer range"),
                       ("<q_x:0..0>", "differ"), ("<seq:0..9>", "as it is"),
                       ("<q_x:0x0..99>", "hexadecimal")):
        with pytest.raises(Pp3rssError, match=re.escape(words)):
            from pp3rss.serve.text import parse_template
            parse_template(bad, rig)


def test_text_destinations_are_parsed_or_named():
    from pp3rss.errors import Pp3rssError
    from pp3rss.serve.text import parse_destination
    assert parse_destination("serial:/dev/ttyUSB0:115200") == ("serial", "/dev/ttyUSB0", 115200)
    assert parse_destination("serial:loop://:9600") == ("serial", "loop://", 9600)
    assert parse_destination("udp:127.0.0.1:4444") == ("udp", "127.0.0.1", 4444)
    for bad in ("serial:/dev/ttyUSB0", "tcp:1:2", "udp:127.0.0.1:0", "serial::9600"):
        with pytest.raises(Pp3rssError, match="--text"):
            parse_destination(bad)


def test_a_late_tick_carries_the_state_at_its_velocity(example):
    """Ticks skipped by a stall (gap): the state is carried on over the gap at the velocity the
    last set-point reached, not under its acceleration, which over a gap of 50 ms at 8 m/s^2
    ran q_x from 0.9 to 1.3 m/s, past its 1 m/s limit: a contract violation and an e-stop
    (seen under load; the test failed before the fix)."""
    b = Bench(example, rate=500.0)
    srv = b.srv
    srv.vel = np.array([0.9, 0.0, 0.0, 0.0, 0.0, 0.0])
    srv.acc = np.array([8.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    T = 1.0 / b.rate
    srv.tick(0.05, T, 0.05 - T, gap=0.05 - T)
    for k in range(1, 200):
        srv.tick(0.05 + k * T, T, 0.0)
    drain(b.rx, b.got)
    d = [P.decode_setpoint(x) for x in b.got]
    speed = example.limits.actuator(0)["speed"]
    assert len(d) == 200 and max(abs(x["q_dot"][0]) for x in d) <= speed
    assert srv.stats()["safety"]["violations"] == 0 and abs(d[-1]["q_dot"][0]) < 1e-6
    b.close()


def test_a_late_tick_carries_a_braking_axis_to_rest(example):
    """A stall while braking towards the q_x stroke's end: the braking is carried on over the
    gap (to rest), not the velocity, which ran the axis out of its stroke (the 600 s soak under
    load: e-stop outside the stroke from then on)."""
    b = Bench(example, rate=500.0)
    srv = b.srv
    hi = example.limits.actuator(0)["stroke"][1]
    v0, a0 = 0.6, -3.0                       # stops in 0.06 m, at 0.295 m
    srv.pos = example.home.copy()
    srv.pos[0] = hi - 0.005 - v0 ** 2 / (2 * -a0)
    srv.vel = np.array([v0, 0.0, 0.0, 0.0, 0.0, 0.0])
    srv.acc = np.array([a0, 0.0, 0.0, 0.0, 0.0, 0.0])
    T = 1.0 / b.rate
    srv._carry(0.1)                          # shorter than the braking (0.2 s)
    assert srv.pos[0] == pytest.approx(hi - 0.005 - v0 ** 2 / (2 * -a0) + v0 * 0.1
                                       + 0.5 * a0 * 0.01)
    assert srv.vel[0] == pytest.approx(v0 + a0 * 0.1) and srv.acc[0] == a0
    srv._carry(0.5)                          # past the stop: at rest where braking ends
    assert srv.pos[0] == pytest.approx(hi - 0.005) and srv.vel[0] == 0 and srv.acc[0] == 0
    srv.tick(0.7, T, 0.5, gap=0.0)
    for k in range(1, 50):
        srv.tick(0.7 + k * T, T, 0.0)
    drain(b.rx, b.got)
    d = [P.decode_setpoint(x) for x in b.got]
    assert max(x["q"][0] for x in d) <= hi and srv.stats()["safety"]["violations"] == 0
    b.close()


def test_the_serve_extra_missing_is_one_clear_line(monkeypatch, capsys, tmp_path):
    """--view without websockets, --text serial: without pyserial: one line naming the extra
    (the loop itself imports neither)."""
    from pp3rss.cueing.vehicle import write_vehicle
    v = tmp_path / "v.csv"
    write_vehicle(v, test_drive("rest", duration=1.0))
    cue = tmp_path / "c.toml"
    cue.write_text('[serve]\ntext = "A<q_x:0..4095>\\n"\n')
    base = ["serve", "--robot", EXAMPLE, "--replay", str(v), "--setpoints",
            "udp:127.0.0.1:5599", "--cue", str(cue), "--duration", "0.1"]
    monkeypatch.setitem(sys.modules, "websockets", None)
    monkeypatch.setitem(sys.modules, "serial", None)
    for extra in (["--view", "0"], ["--text", "serial:loop://:115200"]):
        rc, err = _cli(base + extra, capsys)
        assert rc == 1 and "pip install 'pp3rss[serve]'" in err and err.count("\n") == 1, err
