"""Generated C (issue 26): ns per call of each function of ``pp3rss codegen``'s C on this CPU,
against the numba single-state kernel it is translated from (called in a compiled loop, so
that Python's call overhead is not counted) and the batch kernel per state, side by side.

    .venv/bin/python benchmarks/bench_codegen.py [--quick]

Also run by ``benchmarks/bench.py --codegen``.  Robot: the example rig (with limits); 4096
random states about home (pp3rss.testing.random_states).  The C is compiled with the
Makefile's flags (-std=c99 -O2 -ffp-contract=off, no -march) and timed by a small harness
(clock_gettime around a loop over the states, outputs summed so that nothing is optimised
away); numba's loops are timed with time.perf_counter.  The three are run alternately, best
of the repeats; the load average is printed with the numbers.
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import pathlib  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "pp3rss.h"

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv)
{
    int n = atoi(argv[1]), rep = atoi(argv[2]), r, k, i, f;
    double *s = malloc(sizeof(double) * 18 * n), best[5], out[18], m, t0, t;
    volatile double sink = 0;
    (void)argc;
    if (fread(s, sizeof(double), 18 * n, stdin) != (size_t)(18 * n))
        return 1;
    for (f = 0; f < 5; f++)
        best[f] = 1e300;
    for (r = 0; r < rep; r++)
        for (f = 0; f < 5; f++) {
            double acc = 0;
            t0 = now();
            for (k = 0; k < n; k++) {
                const double *x = s + 18 * k;
                switch (f) {
                case 0: acc += pp3rss_ik(x, out); break;
                case 1: acc += pp3rss_ik_rates(x, x + 6, x + 12, out, out + 6, out + 12); break;
                case 2: acc += pp3rss_inverse_dynamics(x, x + 6, x + 12, out); break;
                case 3: pp3rss_ik(x, out + 6); acc += pp3rss_fk(out + 6, x, out); break;
                default: acc += pp3rss_admissible(x, &m); acc += m;
                }
                for (i = 0; i < 6; i++)
                    acc += out[i];
            }
            t = now() - t0;
            sink += acc;
            if (t < best[f])
                best[f] = t;
        }
    for (f = 0; f < 5; f++)
        printf("%.3f\n", best[f] / n * 1e9);
    free(s);
    return sink == 12345.678;
}
"""


def _numba_loops():
    import numba

    from pp3rss.codegen.kernels import admissible_one  # noqa: F401 (the C's reduction)
    from pp3rss.fast import admissibility, joint, task

    single, rates, ik, fk = task.single, task.rates_single, task.ik_single, joint.fk_single
    adm = admissibility.evaluate

    @numba.njit(cache=False)
    def loop(which, cst, acst, cols, S, tol, fk_tol):
        out = np.empty(18)
        acc = 0.0
        P = np.empty((1, 6))
        mar = np.empty((1, cols.shape[0]))
        val = np.empty((1, cols.shape[0]))
        lim = np.empty((1, cols.shape[0]))
        rea = np.empty((1, 3), dtype=np.bool_)
        qo = np.empty((1, 6))
        t1 = np.empty((1, 3))
        t2 = np.empty(1)
        eu = np.empty(1)
        for k in range(S.shape[0]):
            x = S[k]
            if which == 0:
                acc += ik(cst, x[0:6], out[0:6])
            elif which == 1:
                acc += rates(cst, x[0:6], x[6:12], x[12:18], tol, True, out[0:6], out[6:12],
                             out[12:18])
            elif which == 2:
                acc += single(cst, x[0:6], x[6:12], x[12:18], tol, True, out[0:6])
            elif which == 3:
                ik(cst, x[0:6], out[6:12])
                acc += fk(cst, out[6:12], x[0:6], fk_tol, out[0:6])
            else:
                for i in range(6):
                    P[0, i] = x[i]
                adm(acst, cols, tol, P, P, False, mar, val, lim, rea, qo, t1, t2, eu)
                acc += mar[0, 0]
            for i in range(6):
                acc += out[i]
        return acc
    return loop


def run(quick=False):
    from pp3rss import codegen, fast
    from pp3rss.fast import admissibility, task
    from pp3rss.fast import admissibility_layout as adm
    from pp3rss.params import load_toml
    from pp3rss.testing import random_states

    cc = codegen.find_cc()
    if cc is None:
        print("codegen: no C compiler, skipped")
        return
    p = load_toml(pathlib.Path(codegen.__file__).parents[1] / "data" / "example_rig.toml")
    n = 1024 if quick else 4096
    rep = 3 if quick else 7
    pose, pd, pdd = random_states(p, n, seed=1)
    S = np.ascontiguousarray(np.hstack([pose, pd, pdd]))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        codegen.generate(p, tmp, robot_name="example_rig.toml")
        (tmp / "harness.c").write_text(HARNESS)
        flags = [f for f in codegen.CFLAGS if f != "-Werror"]
        subprocess.run([cc, *flags, str(tmp / "harness.c"), str(tmp / "pp3rss.c"), "-o",
                        str(tmp / "h"), "-lm"], check=True)
        cst, acst, cols = fast.constants(p), adm.constants(p), adm.columns(p)
        loop = _numba_loops()
        tol = 1e-3
        for w in range(5):
            loop(w, cst, acst, cols, S[:8], tol, fast.FK_TOL)         # compile
        Q, q, qd, qdd = (np.empty((n, 6)) for _ in range(4))
        status = np.empty(n, dtype=np.int8)
        meas, none = np.empty((n, 5)), np.empty((0, 4))
        K = len(cols)
        amar, aval, alim = np.empty((n, K)), np.empty((n, K)), np.empty((n, K))
        area, aq, at1, at2, aeu = (np.empty((n, 3), dtype=np.bool_), np.empty((n, 6)),
                                   np.empty((n, 3)), np.empty(n), np.empty(n))

        def batches():
            """The batch kernel of each row, per state: batch_full (q, q_dot, q_ddot, Q) for ik
            and ik_rates, batch for inverse_dynamics, evaluate for admissible."""
            t = np.full(5, np.nan)
            t0 = time.perf_counter()
            task.batch_full(cst, pose, pd, pdd, tol, True, Q, status, q, qd, qdd, meas, none)
            t[0] = t[1] = (time.perf_counter() - t0) / n * 1e9
            t0 = time.perf_counter()
            task.batch(cst, pose, pd, pdd, tol, True, Q, status)
            t[2] = (time.perf_counter() - t0) / n * 1e9
            t0 = time.perf_counter()
            admissibility.evaluate(acst, cols, tol, pose, pose, False, amar, aval, alim, area,
                                   aq, at1, at2, aeu)
            t[4] = (time.perf_counter() - t0) / n * 1e9
            return t
        batches()
        best_c = np.full(5, np.inf)
        best_nb = np.full(5, np.inf)
        best_batch = np.full(5, np.inf)
        for _ in range(3):              # interleaved: C, numba single, numba batch
            out = subprocess.run([str(tmp / "h"), str(n), str(rep)], input=S.tobytes(),
                                 capture_output=True, check=True).stdout.decode().split()
            best_c = np.minimum(best_c, np.array(out, dtype=float))
            for w in range(5):
                for _ in range(rep):
                    t0 = time.perf_counter()
                    loop(w, cst, acst, cols, S, tol, fast.FK_TOL)
                    best_nb[w] = min(best_nb[w], (time.perf_counter() - t0) / n * 1e9)
            for _ in range(rep):
                best_batch = np.fmin(best_batch, batches())
    load = os.getloadavg()
    print(f"generated C (example rig, {n} states, best of {3 * rep}; load "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}): ns per call")
    print(f"  {'function':22s} {'C':>9s} {'numba single':>13s} {'numba batch':>12s} "
          f"{'single/C':>9s}")
    names = ["ik", "ik_rates", "inverse_dynamics", "fk (ik + fk)", "admissible"]
    for w, name in enumerate(names):
        b = f"{best_batch[w]:12.1f}" if np.isfinite(best_batch[w]) else f"{'-':>12s}"
        print(f"  {name:22s} {best_c[w]:9.1f} {best_nb[w]:13.1f} {b} "
              f"{best_nb[w] / best_c[w]:9.2f}")
    print("  (numba single: the kernel called in a compiled loop; admissible: the batch "
          "kernel on one pose,\n   whose reduction the C adds.  numba batch per state: "
          "batch_full (q, q_dot, q_ddot and Q at once)\n   for ik and ik_rates, batch for "
          "inverse_dynamics, evaluate (every column) for admissible)")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    run(ap.parse_args().quick)
