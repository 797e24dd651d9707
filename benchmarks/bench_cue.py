"""Classical cueing speed (issue 22 item 5, issue 25 item 5), side by side with a peer: the same
code at an earlier commit (default the one before this work), imported in the same process as
the package ``pp3rss_base`` (``git archive`` of its ``src/pp3rss`` into a temporary folder; its
kernels compile on the first run, a minute or two, then load from numba's cache there).

Rows, interleaved (base, new, base, new, ...), best of ``--repeat``, wall and CPU time
(``time.process_time``: the machine is shared, CPU time is the less noisy one):

- the online step (``OnlineClassical.step`` from Python: one sample of the causal filters, the
  live loop's call) at 100 Hz and 1 kHz;
- the whole classical ``cue`` (prescale runs, the causal limiter, the move home, the felt
  metrics, ``pp3rss check`` of the output) of the generated drive of ``bench.long_drive`` on
  the new user's rig: 60 s at 100 Hz (issue 25's target >= 200x real time), 600 s regular and
  jittered (+-30 % of the period; issue 22's target >= 200x for both);
- ``cue_file`` (read in pieces, cue, write in pieces; :mod:`pp3rss.cueing.stream`) of the 600 s
  drive against ``read_vehicle`` + ``cue`` + ``write_motion``, and the peak of the Python heap
  of each (tracemalloc).

    python benchmarks/bench_cue.py [--repeat 3] [--base COMMIT]
    python benchmarks/bench.py --cue          # the same, from the main bench
"""
from __future__ import annotations

import argparse
import importlib
import io
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"
BASE = "9ab388a"


def load(name):
    return importlib.import_module(name)


def baseline(commit):
    """The package ``pp3rss_base``: src/pp3rss at ``commit``, extracted once per commit."""
    full = subprocess.run(["git", "-C", str(ROOT), "rev-parse", commit], check=True,
                          capture_output=True, text=True).stdout.strip()
    folder = Path(tempfile.gettempdir()) / f"pp3rss-bench-{full[:12]}"
    pkg = folder / "pp3rss_base"
    if not pkg.exists():
        data = subprocess.run(["git", "-C", str(ROOT), "archive", full, "src/pp3rss"],
                              check=True, capture_output=True).stdout
        tmp = Path(tempfile.mkdtemp(dir=folder.parent if folder.parent.exists() else None))
        with tarfile.open(fileobj=io.BytesIO(data)) as tar:
            tar.extractall(tmp, filter="data")
        folder.mkdir(parents=True, exist_ok=True)
        os.replace(tmp / "src" / "pp3rss", pkg)
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))
    return load("pp3rss_base"), full[:12]


def load_average():
    return "load average %.2f %.2f %.2f" % os.getloadavg()


def timed(fn, repeat):
    """(best wall, best CPU) of ``repeat`` calls."""
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu)


def side_by_side(label, fns, repeat, per=1.0, unit="s"):
    """Interleave the callables of ``fns`` {name: fn}, ``repeat`` rounds; print best wall and
    CPU per ``per`` and the ratios against the first."""
    best = {k: [np.inf, np.inf] for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            w, c = timed(fn, 1)
            best[k] = [min(best[k][0], w), min(best[k][1], c)]
    ref = next(iter(best.values()))
    cells = []
    for k, (w, c) in best.items():
        cells.append(f"{k} {w / per:.4g} {unit} wall, {c / per:.4g} {unit} CPU"
                     + ("" if k == next(iter(best)) else
                        f" ({ref[0] / w:.2f}x, CPU {ref[1] / c:.2f}x)"))
    print(f"  {label:34s} " + "; ".join(cells))
    return best


def online_rows(pkgs, repeat, n=20000):
    f = np.array([1.0, 0.5, 9.81])
    w = np.array([0.0, 0.0, 0.2])
    print(f"online step (OnlineClassical.step from Python, new user's rig), per step; "
          f"{load_average()}")
    for h in (0.01, 0.001):
        fns = {}
        for name, pkg in pkgs.items():
            cfg = pkg.cueing.config.resolve(None)
            ws = pkg.cueing.workspace.Workspace.from_robot(pkg.Robot.from_toml(
                DATA / "new_user_rig.toml"), cfg["workspace"])
            oc = pkg.cueing.online.OnlineClassical(pkg.Robot.from_toml(
                DATA / "new_user_rig.toml"), cfg, ws)
            state = {"t": 0.0}
            oc.step(0.0, f, w)

            def run(oc=oc, state=state):
                t = state["t"]
                step = oc.step
                for _ in range(n):
                    t += h
                    step(t, f, w, h=h)
                state["t"] = t
            run()                                   # warm: the discretisation, the kernel
            fns[name] = run

        side_by_side(f"h = {h:g} s ({1 / h:g} Hz)", fns, repeat, per=n / 1e6, unit="us")


def cue_rows(pkgs, repeat, durations=((60.0, 0.0), (600.0, 0.0), (600.0, 0.3))):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench import long_drive
    print(f"classical cue (limiter, move home, metrics, check), new user's rig, 100 Hz: "
          f"s per drive, real-time factor (target >= 200x); {load_average()}")
    for dur, jit in durations:
        v = long_drive(dur, jitter=jit)
        fns = {}
        for name, pkg in pkgs.items():
            rig = pkg.Robot.from_toml(DATA / "new_user_rig.toml")
            vv = pkg.cueing.vehicle.VehicleMotion(v.t, v.f, v.omega, name=v.name)
            pkg.cueing.cue(pkg.cueing.vehicle.VehicleMotion(v.t[:501], v.f[:501],
                                                             v.omega[:501]), rig)
            fns[name] = (lambda pkg=pkg, rig=rig, vv=vv: pkg.cueing.cue(vv, rig))
        best = side_by_side(f"{dur:g} s {'jittered' if jit else 'regular'}", fns, repeat)
        print("  " + " " * 34 + " real time: " + ", ".join(
            f"{k} {dur / b[0]:.0f}x wall, {dur / b[1]:.0f}x CPU" for k, b in best.items()))


def stream_rows(repeat, duration=600.0):
    import tracemalloc

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench import long_drive
    from pp3rss import Robot
    from pp3rss.cueing import cue, read_vehicle
    from pp3rss.cueing.stream import cue_file
    from pp3rss.cueing.vehicle import write_vehicle
    from pp3rss.io import write_motion
    rig = Robot.from_toml(DATA / "new_user_rig.toml")
    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "drive.csv"
        write_vehicle(src, long_drive(duration))

        def whole():
            write_motion(Path(d) / "a.csv", cue(read_vehicle(src), rig).motion)

        def pieces():
            cue_file(src, rig, Path(d) / "b.csv")
        print(f"file to file, {duration:g} s at 100 Hz: read_vehicle + cue + write_motion "
              f"against cue_file (pieces); {load_average()}")
        side_by_side("file to file", {"whole": whole, "pieces": pieces}, repeat)
        for label, fn in (("whole", whole), ("pieces", pieces)):
            tracemalloc.start()
            fn()
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            print(f"  peak Python heap, {label}: {peak / 1e6:.1f} MB")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--base", default=BASE, help=f"the peer's commit (default {BASE})")
    ap.add_argument("--no-stream", action="store_true", help="skip the file-to-file rows")
    args = ap.parse_args(argv)
    base, full = baseline(args.base)
    import pp3rss
    pkgs = {f"base {full[:7]}": base, "new": pp3rss}
    for pkg in pkgs.values():                 # the subpackages the rows use
        for sub in ("cueing", "cueing.online", "cueing.workspace", "cueing.vehicle",
                    "cueing.config"):
            load(f"{pkg.__name__}.{sub}")
    print(f"bench_cue: {load_average()}; python {sys.version.split()[0]}")
    online_rows(pkgs, args.repeat)
    cue_rows(pkgs, args.repeat)
    if not args.no_stream:
        stream_rows(args.repeat)
    print(f"bench_cue: done; {load_average()}")


if __name__ == "__main__":
    main()
