"""The CSV reader on a 20-minute log, two source trees side by side:

    .venv/bin/python benchmarks/bench_csv.py [--old SRC] [--new SRC] [--samples N] [--rate HZ]
                                             [--repeat K] [--keep DIR]

The log: ``--samples`` (288,000) samples at ``--rate`` (240) Hz of testing.smooth_motion about
the paper robot's home, with the 18 motion columns (pose, rates, accelerations) after ``t``,
written by pp3rss's writer (shortest round-trip doubles).  Each tree (``--old`` and ``--new``,
put first on PYTHONPATH; default: /work/main/src and this checkout's src) runs, in a new
process each time, alternately old then new, ``--repeat`` times:

- read: ``DataTable(LOG).chunks()`` iterated (the reader alone, chunks of CHUNK_ROWS rows;
  also timed inside the process, start-up excluded);
- check: ``pp3rss check LOG --robot src/pp3rss/data/example_rig.toml``;
- dynamics: ``pp3rss dynamics LOG --out OUT.csv``.

Each run is measured by /usr/bin/time -v (wall clock, user + system CPU, peak resident
memory); the table gives the best wall time of each (median in brackets), the ratio old/new
of the best wall times, the CPU seconds and the peak memory.  The commands' outputs of the
two trees are compared (same exit status; the dynamics files byte for byte).
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent.parent

READ = ("import sys, time\n"
        "from pp3rss.io import DataTable, MOTION_COLUMNS\n"
        "n, w, c = 0, time.perf_counter(), time.process_time()\n"
        "with DataTable(sys.argv[1], [MOTION_COLUMNS]) as table:\n"
        "    for cols in table.chunks():\n"
        "        n += cols['t'].size\n"
        "print(n, time.perf_counter() - w, time.process_time() - c)\n")


def write_log(path, samples, rate):
    """The log file: ``samples`` samples at ``rate`` Hz, t and the 18 motion columns."""
    from pp3rss.io import MOTION_COLUMNS, write_table
    from pp3rss.robot import Robot
    from pp3rss.testing import smooth_motion
    t = np.arange(samples) / rate
    pose, pd, pdd = smooth_motion(Robot.paper().params, t)
    write_table(path, MOTION_COLUMNS, np.column_stack([t, pose, pd, pdd]))


def timed(cmd, src, cwd):
    """(wall s, cpu s, peak RSS bytes, exit status, stdout) of ``cmd`` run under
    /usr/bin/time -v with ``src`` first on PYTHONPATH."""
    env = dict(os.environ, PYTHONPATH=src)
    r = subprocess.run(["/usr/bin/time", "-v"] + cmd, capture_output=True, text=True, env=env,
                       cwd=cwd)
    err = r.stderr

    def field(name):
        return re.search(rf"{re.escape(name)}: (.*)", err).group(1).strip()
    wall = field("Elapsed (wall clock) time (h:mm:ss or m:ss)")
    parts = [float(x) for x in wall.split(":")]
    wall_s = sum(p * 60 ** k for k, p in enumerate(reversed(parts)))
    cpu = float(field("User time (seconds)")) + float(field("System time (seconds)"))
    rss = int(field("Maximum resident set size (kbytes)")) * 1024
    return wall_s, cpu, rss, r.returncode, r.stdout


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", default="/work/main/src")
    ap.add_argument("--new", default=str(HERE / "src"))
    ap.add_argument("--samples", type=int, default=288_000)
    ap.add_argument("--rate", type=float, default=240.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--keep", help="folder for the log (kept, and reused if it is there)")
    args = ap.parse_args(argv)
    d = args.keep or tempfile.mkdtemp(prefix="pp3rss-bench-csv-")
    os.makedirs(d, exist_ok=True)
    log = os.path.join(d, f"log_{args.samples}_{args.rate:g}hz.csv")
    if not os.path.exists(log):
        write_log(log, args.samples, args.rate)
    rig = str(HERE / "src" / "pp3rss" / "data" / "example_rig.toml")
    py = sys.executable
    outs = {"old": os.path.join(d, "a_old.csv"), "new": os.path.join(d, "a_new.csv")}
    cmds = {
        "read": lambda side: [py, "-c", READ, log],
        "check": lambda side: [py, "-m", "pp3rss", "check", log, "--robot", rig],
        "dynamics": lambda side: [py, "-m", "pp3rss", "dynamics", log, "--out", outs[side]],
    }
    srcs = {"old": args.old, "new": args.new}
    print(f"log: {log}: {args.samples:,} samples at {args.rate:g} Hz, 19 columns, "
          f"{os.path.getsize(log) / 1e6:.0f} MB; old = {args.old}, new = {args.new}; "
          f"best of {args.repeat} [median], alternately")
    print(f"  {'':10}{'old':40}{'new':40}{'old/new':9}")
    for name, cmd in cmds.items():
        res = {"old": [], "new": []}
        for side in srcs:                      # warm-up: page cache, numba cache, bytecode
            timed(cmd(side), srcs[side], d)
        for _ in range(args.repeat):
            for side in srcs:
                res[side].append(timed(cmd(side), srcs[side], d))
        status = {side: {r[3] for r in res[side]} for side in srcs}
        same = status["old"] == status["new"]
        if name == "read":
            same = same and res["old"][0][4].split()[0] == res["new"][0][4].split()[0]
            inproc = {side: (min(float(r[4].split()[1]) for r in res[side]),
                             min(float(r[4].split()[2]) for r in res[side])) for side in srcs}
        if name == "dynamics":
            same = same and Path(outs["old"]).read_bytes() == Path(outs["new"]).read_bytes()
        cells = []
        for side in srcs:
            w = [r[0] for r in res[side]]
            cpu = min(r[1] for r in res[side])
            rss = max(r[2] for r in res[side])
            cells.append(f"{min(w):.2f} s [{np.median(w):.2f}], cpu {cpu:.2f} s, "
                         f"{rss / 1e6:.0f} MB")
        ratio = min(r[0] for r in res["old"]) / min(r[0] for r in res["new"])
        print(f"  {name:10}{cells[0]:40}{cells[1]:40}{ratio:.2f}x"
              f"{'' if same else '   OUTPUTS DIFFER'}  (exit {sorted(status['new'])})")
        if name == "read":
            cells = [f"in process {inproc[side][0]:.2f} s, cpu {inproc[side][1]:.2f} s"
                     for side in srcs]
            print(f"  {'':10}{cells[0]:40}{cells[1]:40}"
                  f"{inproc['old'][0] / inproc['new'][0]:.2f}x")
    if not args.keep:
        import shutil
        shutil.rmtree(d, ignore_errors=True)


if __name__ == "__main__":
    main()
