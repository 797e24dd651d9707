"""The live loop at 1000 Hz (issue 23): `pp3rss serve` as its own process for ~20 s on a
replayed lane change (example rig), a receiver in this process.

    .venv/bin/python benchmarks/serve_bench.py [--seconds S] [--rate HZ] [--load] [--outsim HZ]
    .venv/bin/python benchmarks/serve_bench.py --soak 600 [--load]
    .venv/bin/python benchmarks/serve_bench.py --view-pairs 3

Prints serve's per-tick compute time (p50, p99, max) and its parts (read: control and
telemetry; cue: the online washout and fade; limiter: MotionLimiter.step; kinematics: IK,
rates, Q and the independent check; write: encode, send, log row), its deadline misses, and the
receiver's view: the intervals between datagrams (p50, p99, share within 0.5 ms of the period).
--load runs a CPU-bound process on the other core meanwhile (the peer pinned to the last CPU,
serve to the others).

--soak S (issue 23, "10 minutes soak"): serve at --rate for S seconds on a realistic drive
replayed in a loop (the generated drive of bench.py's long rows, 120 s, which starts and ends at
rest, repeated), every datagram kept and checked afterwards by the tests' independent check of
the contract (tests/test_serve.py check_contract: decoded, admissible, inverse kinematics,
limits, inverse dynamics, derivatives between ticks), in pieces of 20 s overlapping by one
datagram; an operator in the bench starts serve again 1 s after an e-stop (serve e-stops when
its own check finds no admissible stop, counted as a violation); prints the receiver's and
serve's numbers, the restarts and the contract's verdict.

--view-pairs N: the loop's timing with the live page (--view) and a WebSocket client taking
every frame, against serve without it, run alternately N times each for --seconds (the peer
side by side: the machine's load changes between runs).  --outsim HZ streams the drive
as OutSim packets at HZ from a thread of this process instead of the replay.  Both print the
latency from a packet's arrival (stamped by serve when it reads it) to the first set-point that
uses it (p50, p99, max, in ms and in ticks).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import socket
import subprocess
import sys
import tempfile
import threading
import time
from importlib import resources

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                "src"))
sys.path.insert(1, os.path.dirname(os.path.abspath(__file__)))        # bench.long_drive


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--load", action="store_true")
    ap.add_argument("--outsim", type=float, metavar="HZ")
    ap.add_argument("--soak", type=float, metavar="S")
    ap.add_argument("--view-pairs", type=int, metavar="N")
    args = ap.parse_args()
    print(f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    tmp = tempfile.mkdtemp()
    v = os.path.join(tmp, "v.csv")
    if args.soak:
        from bench import long_drive
        from pp3rss.cueing.vehicle import VehicleMotion, write_vehicle
        one = long_drive(120.0, 100.0)
        k = int(np.ceil((args.soak + 15) / 120.0))
        n = one.t.size - 1
        t = np.concatenate([one.t[:n] + 120.0 * i for i in range(k)] + [[120.0 * k]])
        f = np.concatenate([one.f[:n]] * k + [one.f[-1:]])
        w = np.concatenate([one.omega[:n]] * k + [one.omega[-1:]])
        write_vehicle(v, VehicleMotion(t, f, w, name=f"generated 120 s drive x {k}"))
        r = run(args, v, tmp, args.soak, keep=True)
        report(args, r)
        soak_check(args, r)
        return
    subprocess.run([sys.executable, "-m", "pp3rss", "vehicle", "lane-change", "--duration",
                    str(args.seconds + 5), "--out", v], check=True, env=ENV,
                   stderr=subprocess.DEVNULL)
    if args.view_pairs:
        rows = []
        for i in range(args.view_pairs):
            for view in (False, True):
                r = run(args, v, tmp, args.seconds, view=view)
                rows.append((view, r))
                print(f"  {'with the page' if view else 'without     '}: "
                      + summary(args, r), flush=True)
        for view in (False, True):
            w = [summary_numbers(args, r) for vv, r in rows if vv == view]
            print(f"{'with the page' if view else 'without     '} (median of {len(w)}): "
                  f"within 0.5 ms {np.median([x[0] for x in w]):.2f} %, compute p99 "
                  f"{np.median([x[1] for x in w]):.0f} us, late {np.median([x[2] for x in w]):.0f}")
        return
    report(args, run(args, v, tmp, args.seconds))


ENV = dict(os.environ, PYTHONPATH=sys.path[0])


def run(args, v, tmp, seconds, keep=False, view=False):
    """serve as its own process for ``seconds``; the receiver in this process."""
    rig = str(resources.files("pp3rss").joinpath("data/example_rig.toml"))
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 24)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(120.0)
    stats = os.path.join(tmp, "s.json")
    load = None
    cpus = sorted(os.sched_getaffinity(0))
    pin = None
    if args.load:
        peer = [cpus[-1]]
        pin = cpus[:-1] or cpus
        load = subprocess.Popen([sys.executable, "-c", "while True: pass"],
                                preexec_fn=lambda: os.sched_setaffinity(0, peer))
    source = ["--replay", v]
    stop = threading.Event()
    if args.outsim:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s0:
            s0.bind(("127.0.0.1", 0))
            tel_port = s0.getsockname()[1]
        source = ["--telemetry", f"outsim:127.0.0.1:{tel_port}"]
        threading.Thread(target=_outsim, args=(v, tel_port, args.outsim, stop),
                         daemon=True).start()
    extra = ["--view", "0"] if view else []
    ctl = None
    if keep:
        # the soak: an operator who starts again 1 s after an e-stop (serve e-stops when its
        # own check finds no admissible stop), so that the soak keeps running the cue
        from pp3rss.serve.protocol import encode_control
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s0:
            s0.bind(("127.0.0.1", 0))
            ctl = ("127.0.0.1", s0.getsockname()[1])
        extra += ["--control", f"{ctl[0]}:{ctl[1]}"]
        tx, start_msg, last_start, restarts = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM),
                                               encode_control("start"), time.perf_counter(), 0)
    proc = subprocess.Popen(
        [sys.executable, "-m", "pp3rss", "serve", "--robot", rig] + source + ["--setpoints",
         f"udp:127.0.0.1:{rx.getsockname()[1]}", "--rate", str(args.rate), "--start",
         "--duration", str(seconds), "--stats", stats] + extra, env=ENV,
        stderr=subprocess.PIPE, text=True,
        preexec_fn=(lambda: os.sched_setaffinity(0, pin)) if pin else None)
    client = None
    lines = []
    if view:
        for line in proc.stderr:
            lines.append(line)
            if "live page on" in line:
                url = re.search(r"live page on (http://\S+?/)[;\s]", line).group(1)
                client = threading.Thread(target=_client, args=(url, stop), daemon=True)
                client.start()
                break
    threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True).start()
    cap = int((seconds + 10) * args.rate) + 1000
    raw = bytearray(cap * 268) if keep else None
    arrivals = np.empty(cap)
    states = np.empty(cap, dtype=np.int16)
    n = 0
    buf = memoryview(bytearray(512))
    try:
        while n < cap:
            try:
                m = rx.recv_into(buf)
            except socket.timeout:
                break
            arrivals[n] = time.perf_counter()
            if m == 268:
                states[n] = buf[6]
                if keep:
                    raw[268 * n:268 * (n + 1)] = buf[:268]
                    if buf[6] == 5 and arrivals[n] - last_start > 1.0:
                        tx.sendto(start_msg, ctl)
                        last_start = arrivals[n]
                        restarts += 1
            n += 1
            rx.settimeout(5.0)
            if proc.poll() is not None:
                rx.settimeout(0.2)
    finally:
        proc.wait()
        stop.set()
        if load is not None:
            load.kill()
            load.wait()
        rx.close()
    s = json.load(open(stats))
    if keep:
        tx.close()
        print(f"soak: started again {restarts} times after an e-stop")
    return {"stats": s, "arrivals": arrivals[:n], "states": states[:n], "raw": raw, "n": n,
            "stderr": "".join(lines), "seconds": seconds}


def summary_numbers(args, r):
    T = 1.0 / args.rate
    dt = np.diff(r["arrivals"])
    running = r["states"][1:] == 2
    dtr = dt[running] if running.any() else dt
    s = r["stats"]
    return (float(np.mean(np.abs(dtr - T) <= 5e-4) * 100), s["compute_us"]["p99"],
            s["deadline_misses"])


def summary(args, r):
    w, p99, late = summary_numbers(args, r)
    return (f"{r['n']} datagrams, within 0.5 ms {w:.2f} %, compute p99 {p99:.0f} us, "
            f"{late} late")


def report(args, r):
    s = r["stats"]
    T = 1.0 / args.rate
    a = r["arrivals"]
    dt = np.diff(a)
    running = r["states"][1:] == 2
    dtr = dt[running] if running.any() else dt

    def row(name, x):
        print(f"{name:28s} p50 {x['p50']:8.1f}  p99 {x['p99']:8.1f}  max {x['max']:9.1f}  us")
    print(f"serve at {args.rate:g} Hz, {s['ticks']} ticks, {s['deadline_misses']} late "
          f"({s['skipped_ticks']} skipped)"
          f"{', a CPU-bound process on the other core' if args.load else ''}")
    print("time per state [s]: " + ", ".join(f"{k} {v:.2f}" for k, v in s["state_time"].items()
                                             if v) + f"; limiter acted on "
          f"{s['limiter']['fraction'] * 100:.1f} % of the ticks "
          f"({', '.join(list(s['limiter']['binding'])[:3])})")
    row("compute per tick", s["compute_us"])
    for k, x in s["breakdown_us"].items():
        row(f"  {k}", x)
    lat = s["latency"]
    if lat["packets"]:
        print(f"latency packet -> set-point ({lat['packets']} packets used): p50 "
              f"{lat['s']['p50'] * 1e3:.3f} ms, p99 {lat['s']['p99'] * 1e3:.3f} ms, max "
              f"{lat['s']['max'] * 1e3:.3f} ms = {lat['ticks']['p50']:.2f} / "
              f"{lat['ticks']['p99']:.2f} / {lat['ticks']['max']:.2f} ticks")
    print(f"receiver: {a.size} datagrams; intervals while running p50 {np.median(dtr) * 1e6:.1f} "
          f"us, p99 {np.percentile(dtr, 99) * 1e6:.1f} us; within 0.5 ms of the period: "
          f"{np.mean(np.abs(dtr - T) <= 5e-4) * 100:.2f} %; contract violations seen by serve: "
          f"{s['safety']['violations']}, final state {s['final_state']}")


def soak_check(args, r):
    """The tests' independent contract check over every datagram, in pieces of 20 s."""
    sys.path.insert(0, os.path.join(os.path.dirname(sys.path[0]), "tests"))
    from test_serve import check_contract
    from pp3rss import Robot
    robot = Robot.from_toml(str(resources.files("pp3rss").joinpath("data/example_rig.toml")))
    raw, n = r["raw"], r["n"]
    grams = [bytes(raw[268 * i:268 * (i + 1)]) for i in range(n)]
    piece = int(20 * args.rate)
    broken = []
    t0 = time.perf_counter()
    for i in range(0, max(1, n - 1), piece):
        chunk = grams[i:i + piece + 1]
        try:
            check_contract(robot, chunk, args.rate, seq0=i)
        except AssertionError as exc:
            broken.append((i, str(exc).splitlines()[0]))
    print(f"soak: {n} datagrams over {r['seconds']:g} s checked against the contract in "
          f"{time.perf_counter() - t0:.0f} s: "
          + ("not one breaks it" if not broken else
             f"{len(broken)} pieces break it: " + "; ".join(f"from seq {i}: {e}"
                                                           for i, e in broken[:5])))


def _client(url, stop):
    """A WebSocket client of the live page that takes every frame (as a browser would)."""
    from websockets.sync.client import connect
    with connect(url.replace("http://", "ws://") + "ws") as ws:
        while not stop.is_set():
            try:
                ws.recv(timeout=1.0)
            except TimeoutError:
                pass
            except Exception:               # noqa: BLE001 - serve ended
                return


def _outsim(path, port, rate, stop):
    """The vehicle file as OutSim packets at ``rate`` Hz (resampled), in real time."""
    from pp3rss.cueing.telemetry import outsim_packet
    from pp3rss.cueing.vehicle import read_vehicle
    veh = read_vehicle(path)
    t = np.asarray(veh.t) - veh.t[0]
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = time.perf_counter()
    k = 0
    while not stop.is_set():
        due = t0 + k / rate
        d = due - time.perf_counter()
        if d > 0:
            time.sleep(d)
        j = min(int(np.searchsorted(t, k / rate)), t.size - 1)
        f, w = veh.f[j], veh.omega[j]
        tx.sendto(outsim_packet(int(1000 + k * 1000 / rate) if rate <= 1000 else 1000 + k,
                                (-w[1], w[0], w[2]), 0.0, 0.0, 0.0,
                                (-f[1], f[0], f[2] - 9.81)), ("127.0.0.1", port))
        k += 1


if __name__ == "__main__":
    main()
