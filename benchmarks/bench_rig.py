"""Benchmarks of the rig analyses (issue 10): admissibility checks per second, the vectorised
predicate against the same predicate called pose by pose (the peer, side by side), its compiled
kernel against its numpy reference (same process, same poses), and the wall time of
``workspace`` at its default resolution, and of ``envelope`` side by side with the code before
issue 25 (bench_sweep.reference_package), on one core.

    .venv/bin/python benchmarks/bench_rig.py [--quick] [--admissibility] [--envelope]

Also run at the end of ``make bench`` (benchmarks/bench.py).  The robot is the example rig
(pp3rss/data/example_rig.toml: the paper robot with 23 limit columns); poses are random about
home (z +- 0.15 m, roll and pitch +- 0.5 rad, yaw +- pi).  Times are the best of the repeats.
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def _best(fn, repeat):
    fn()
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def poses(p, N):
    """N random poses about home (z +- 0.15 m, roll and pitch +- 0.5 rad, yaw +- pi)."""
    rng = np.random.default_rng(0)
    pose = np.tile(p.home, (N, 1))
    pose[:, 2] += rng.uniform(-0.15, 0.15, N)
    pose[:, 3:5] += rng.uniform(-0.5, 0.5, (N, 2))
    pose[:, 5] += rng.uniform(-np.pi, np.pi, N)
    return pose


def compiled_vs_numpy(p, pose, quick=False):
    """The admissibility predicate's two backends side by side on the same poses: the compiled
    kernel (evaluate's default, pp3rss.fast.admissibility) against the numpy reference
    (backend="numpy"), on the whole batch and in 8,192-pose pieces (as ``pp3rss check`` calls
    it), and the kernel alone into outputs allocated once (what remains is the allocation and
    first touch of the (N, K) margin, value and limit arrays)."""
    from pp3rss.admissibility import evaluate
    from pp3rss.fast import admissibility as kernel
    N = len(pose)
    piece = 8192
    rep = 2 if quick else 5

    def pieces(backend):
        for k in range(0, N, piece):
            evaluate(p, pose[k:k + piece], backend=backend)
    tc = _best(lambda: evaluate(p, pose, backend="numba"), rep)
    tn = _best(lambda: evaluate(p, pose, backend="numpy"), 1 if quick else 2)
    tcp = _best(lambda: pieces("numba"), rep)
    tnp = _best(lambda: pieces("numpy"), 1 if quick else 2)
    c, cols = kernel.constants(p), kernel.columns(p)
    K = len(cols)
    outs = [np.empty((N, K)) for _ in range(3)] + [
        np.empty((N, 3), dtype=bool), np.empty((N, 6)), np.empty((N, 3)), np.empty(N),
        np.empty(N)]
    X = np.ascontiguousarray(pose)
    tk = _best(lambda: kernel.evaluate(c, cols, 1e-3, X, X, False, *outs), rep)
    print(f"  compiled (numba) vs numpy reference, same {N:,} poses, {K} columns:")
    print(f"    one batch      : compiled {N / tc:12,.0f} poses/s, numpy {N / tn:10,.0f} "
          f"poses/s, ratio {tn / tc:5.1f}x")
    print(f"    8,192 a piece  : compiled {N / tcp:12,.0f} poses/s, numpy {N / tnp:10,.0f} "
          f"poses/s, ratio {tnp / tcp:5.1f}x")
    print(f"    kernel alone (outputs allocated once): {N / tk:12,.0f} poses/s "
          f"({1e9 * tk / N:.0f} ns/pose)")


def run(quick=False):
    from pp3rss.admissibility import evaluate
    from pp3rss.rig import example_robot, workspace
    from pp3rss.rig.workspace import RESOLUTION
    robot = example_robot()
    p = robot.params
    N = 50_000 if quick else 200_000
    pose = poses(p, N)
    n1 = 500 if quick else 2_000
    ev = evaluate(p, pose)
    for k in range(0, n1, 97):                   # the peer computes the same margins
        assert np.array_equal(evaluate(p, pose[k]).margin, ev.margin[k])
    tb = _best(lambda: evaluate(p, pose), 2 if quick else 5)
    ts = _best(lambda: [evaluate(p, x) for x in pose[:n1]], 1 if quick else 3)
    batch, single = N / tb, n1 / ts
    print("pp3rss rig benchmark (issue 10), one core")
    print(f"admissibility checks ({len(ev.names)} constraint columns, example rig; "
          f"{100 * ev.admissible.mean():.0f}% of the poses admissible):")
    print(f"  vectorised evaluate on {N:,} poses : {batch:12,.0f} poses/s "
          f"({1e6 / batch:.2f} us/pose)")
    print(f"  peer: evaluate pose by pose ({n1:,})  : {single:12,.0f} poses/s "
          f"({1e6 / single:.0f} us/pose)")
    print(f"  ratio vectorised / pose by pose      : {batch / single:12,.0f}x")
    compiled_vs_numpy(p, pose, quick)
    t0 = time.perf_counter()
    ws = workspace(robot, progress=False)
    tw = time.perf_counter() - t0
    print(f"workspace at its default resolution {' x '.join(map(str, RESOLUTION))} "
          f"(+ 25 x 48 tilt rays, 6 slices of 121 x 121): {tw:.2f} s wall "
          f"(target < 60 s); volume {ws.volume:.6g} m rad^2")
    if not quick:
        t0 = time.perf_counter()
        ref = workspace(robot, resolution=tuple(2 * r for r in RESOLUTION), slices=1,
                        heights=2, directions=4, progress=False).volume
        tc = time.perf_counter() - t0
        print(f"  refined twice as fine per axis ({tc:.1f} s): {ref:.6g} m rad^2 -> the "
              f"default differs by {100 * abs(ws.volume - ref) / ref:.3f}% (target < 1%)")
    envelope_before_after(robot, quick)


def envelope_before_after(robot, quick=False):
    """The envelope of the example rig by this checkout and by the code before issue 25
    (bench_sweep.reference_package: commit bench_sweep.BEFORE imported as pp3rss_before),
    interleaved, best of the repeats; the two envelopes must be identical."""
    import importlib

    import bench_sweep      # (benchmarks/ is the script's folder: on sys.path)
    from pp3rss.rig import envelope
    fns = [lambda: envelope(robot)]
    old = bench_sweep.reference_package()
    if old is not None:
        orig = importlib.import_module("pp3rss_before.rig")
        orobot = orig.example_robot()
        e_old, e_new = orig.envelope(orobot), envelope(robot)
        assert (e_old.to_dict(), e_old.notes) == (e_new.to_dict(), e_new.notes)
        fns.insert(0, lambda: orig.envelope(orobot))
    times = bench_sweep._rounds(fns, 5 if quick else 15)
    te = min(times[-1])
    line = (f"envelope (12 excursion scans at 1e-3 + bisection to 1e-10, velocities, "
            f"accelerations; best of {len(times[-1])}, load {os.getloadavg()[0]:.1f}): "
            f"{1e3 * te:.1f} ms (target <= 20 ms)")
    if old is not None:
        tb = min(times[0])
        line += (f"; before ({bench_sweep.BEFORE}, interleaved) {1e3 * tb:.1f} ms, "
                 f"{tb / te:.1f}x; identical envelopes")
    print(line)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--admissibility", action="store_true",
                    help="only the compiled vs numpy admissibility rows")
    ap.add_argument("--envelope", action="store_true",
                    help="only the envelope row, before and after issue 25")
    args = ap.parse_args(argv)
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[-1]})
    except (AttributeError, OSError):
        pass
    if args.envelope:
        from pp3rss.rig import example_robot
        envelope_before_after(example_robot(), args.quick)
        return
    if args.admissibility:
        from pp3rss.rig import example_robot
        p = example_robot().params
        compiled_vs_numpy(p, poses(p, 50_000 if args.quick else 200_000), args.quick)
        return
    run(args.quick)


if __name__ == "__main__":
    main()
