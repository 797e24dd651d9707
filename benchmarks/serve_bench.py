"""The live loop at 1000 Hz (issue 23): `pp3rss serve` as its own process for ~20 s on a
replayed lane change (example rig), a receiver in this process.

    .venv/bin/python benchmarks/serve_bench.py [--seconds S] [--rate HZ] [--load] [--outsim HZ]

Prints serve's per-tick compute time (p50, p99, max) and its parts (read: control and
telemetry; cue: the online washout and fade; limiter: MotionLimiter.step; kinematics: IK,
rates, Q and the independent check; write: encode, send, log row), its deadline misses, and the
receiver's view: the intervals between datagrams (p50, p99, share within 0.5 ms of the period).
--load runs a CPU-bound process on the other core meanwhile.  --outsim HZ streams the drive
as OutSim packets at HZ from a thread of this process instead of the replay.  Both print the
latency from a packet's arrival (stamped by serve when it reads it) to the first set-point that
uses it (p50, p99, max, in ms and in ticks).
"""
from __future__ import annotations

import argparse
import json
import os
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--load", action="store_true")
    ap.add_argument("--outsim", type=float, metavar="HZ")
    args = ap.parse_args()
    from pp3rss.serve.protocol import decode_setpoint
    rig = str(resources.files("pp3rss").joinpath("data/example_rig.toml"))
    tmp = tempfile.mkdtemp()
    v = os.path.join(tmp, "v.csv")
    env = dict(os.environ, PYTHONPATH=sys.path[0])
    subprocess.run([sys.executable, "-m", "pp3rss", "vehicle", "lane-change", "--duration",
                    str(args.seconds + 5), "--out", v], check=True, env=env,
                   stderr=subprocess.DEVNULL)
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(60.0)
    stats = os.path.join(tmp, "s.json")
    load = None
    if args.load:
        load = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    source = ["--replay", v]
    stop = threading.Event()
    if args.outsim:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s0:
            s0.bind(("127.0.0.1", 0))
            tel_port = s0.getsockname()[1]
        source = ["--telemetry", f"outsim:127.0.0.1:{tel_port}"]
        threading.Thread(target=_outsim, args=(v, tel_port, args.outsim, stop),
                         daemon=True).start()
    proc = subprocess.Popen(
        [sys.executable, "-m", "pp3rss", "serve", "--robot", rig] + source + ["--setpoints",
         f"udp:127.0.0.1:{rx.getsockname()[1]}", "--rate", str(args.rate), "--start",
         "--duration", str(args.seconds), "--stats", stats], env=env)
    arrivals, states = [], []
    try:
        while True:
            try:
                d = rx.recv(512)
            except socket.timeout:
                break
            arrivals.append(time.perf_counter())
            states.append(decode_setpoint(d)["state"])
            rx.settimeout(2.0)
            if proc.poll() is not None and len(arrivals) > 10:
                rx.settimeout(0.2)
    finally:
        proc.wait()
        stop.set()
        if load is not None:
            load.kill()
    s = json.load(open(stats))
    T = 1.0 / args.rate
    a = np.array(arrivals)
    running = np.array(states[1:]) == 2
    dt = np.diff(a)
    dtr = dt[running] if running.any() else dt

    def row(name, x):
        print(f"{name:28s} p50 {x['p50']:8.1f}  p99 {x['p99']:8.1f}  max {x['max']:9.1f}  us")
    print(f"serve at {args.rate:g} Hz, {s['ticks']} ticks, {s['deadline_misses']} late "
          f"({s['skipped_ticks']} skipped){' , CPU load on the other core' if args.load else ''}")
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
          f"{np.mean(np.abs(dtr - T) <= 5e-4) * 100:.2f} %")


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
