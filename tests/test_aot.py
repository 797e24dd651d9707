"""The batch kernels compiled ahead of time (pp3rss.fast.aot) are the JIT kernels: the same
results bitwise on random robots (anisotropic inertias, centre-of-mass offsets, random limit
tables) and motions that hit every status; a call whose arguments are not of the declared
types goes to the JIT kernel (the compiled code would misread them); the compiled kernels
release the GIL; and a file command that uses only them does not import numba.

The modules are built by ``make`` (``python -m pp3rss.fast``); where they are not, the fixture
builds them (~50 s), so that these tests never skip on a machine with a C compiler.
"""
from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys
import threading

import numpy as np
import pytest

from pp3rss import Robot, fast
from pp3rss.fast import aot
from pp3rss.fast.admissibility_layout import columns, constants as adm_constants
from pp3rss.fast.layout import constants
from pp3rss.rig import example_robot
from pp3rss.testing import random_limits, random_params, random_states, smooth_motion

numba = pytest.importorskip("numba")

SEEDS = (0, 3, 6)


@pytest.fixture(scope="module")
def built():
    """The compiled kernel of each name of aot.EXPORTS (a Guarded), built if missing."""
    if not aot.enabled():
        pytest.fail("PP3RSS_AOT=0 in the environment: these tests check the compiled kernels")
    aot.build()
    aot._loaded.clear()
    out = {name: aot.kernel(name) for name in aot.EXPORTS}
    for name, k in out.items():
        assert isinstance(k, aot.Guarded), f"{name} is not compiled ahead of time"
    return out


def _task_args(p, pose, pd, pdd, margins=True, check=True):
    n = pose.shape[0]
    out = [np.empty((n, 6)), np.empty(n, np.int8), np.empty((n, 6)), np.empty((n, 6)),
           np.empty((n, 6)), np.empty((n, 5)), np.empty((n if margins else 0, 4))]
    return [constants(p), pose, pd, pdd, 1e-3, check] + out


def _motion_with_every_status(p, seed):
    """States about home plus an unreachable, a non-finite and a near-singular sample."""
    pose, pd, pdd = random_states(p, 300, seed)
    pose, pd, pdd = pose.copy(), pd.copy(), pdd.copy()
    pose[7, 2] += 5.0                     # unreachable
    pd[11, 4] = np.nan                    # not finite
    pose[13, 4] = np.pi / 2 - 1e-9        # cos(pitch) ~ 0: an Euler-angle singularity
    return pose, pd, pdd


@pytest.mark.parametrize("seed", SEEDS)
def test_batch_full_is_the_jit_kernel_bitwise(built, seed):
    """Every output (Q, status, q, q-dot, q-ddot, the measures and the margins), with and
    without the singularity check and the margins, is bitwise the JIT kernel's."""
    p = random_params(seed)
    pose, pd, pdd = _motion_with_every_status(p, seed)
    jit = aot.jit_kernel("batch_full")
    for margins in (True, False):
        for check in (True, False):
            a = _task_args(p, pose, pd, pdd, margins, check)
            b = _task_args(p, pose, pd, pdd, margins, check)
            na, nb = built["batch_full"](*a), jit(*b)
            assert na == nb and na >= 3 - (not check)
            for x, y in zip(a[6:], b[6:]):
                np.testing.assert_array_equal(x, y)     # NaN where NaN: bitwise here
            st = a[7]
            assert st[7] and st[11] and (st[13] or not check) and (st == 0).sum() > 250


@pytest.mark.parametrize("seed", SEEDS)
def test_admissibility_is_the_jit_kernel_bitwise(built, seed):
    """The admissibility predicate with random limit tables, on poses about home, beyond the
    strokes and the reach, with and without given joint coordinates."""
    p = random_limits(random_params(seed), seed, given=0.8)
    rng = np.random.default_rng(seed)
    pose = p.home + rng.uniform(-1, 1, (500, 6)) * np.array([0.3, 0.3, 0.2, 0.6, 0.6, np.pi])
    q = np.ascontiguousarray(fast.joint_motion(p, *random_states(p, 500, seed), check=False)[0])
    cols = columns(p)
    K = cols.size
    jit = aot.jit_kernel("admissibility")

    def args(X, Y, has_q):
        n = X.shape[0]
        return [adm_constants(p), cols, 1e-3, X, Y, has_q, np.empty((n, K)), np.empty((n, K)),
                np.empty((n, K)), np.empty((n, 3), np.bool_), np.empty((n, 6)),
                np.empty((n, 3)), np.empty(n), np.empty(n)]
    for X, Y, has_q in ((pose, pose, False), (random_states(p, 500, seed)[0], q, True)):
        X = np.ascontiguousarray(X)
        a, b = args(X, Y, has_q), args(X, Y, has_q)
        built["admissibility"](*a)
        jit(*b)
        for x, y in zip(a[6:], b[6:]):
            np.testing.assert_array_equal(x, y)
        assert not a[9].all() or has_q        # some leg cannot close among the far poses


@pytest.mark.parametrize("seed", SEEDS)
def test_check_reductions_are_the_jit_kernels_bitwise(built, seed):
    """column_extremes and series_extremes on data with ties, NaN, inf and undefined
    samples."""
    rng = np.random.default_rng(seed)
    n, k = 301, 11
    margin = np.round(rng.normal(0.3, 0.3, (n, k)), 2)
    value = rng.uniform(0.0, 2.0, (n, k))
    value[5, 1] = 0.0
    limit = rng.uniform(0.5, 1.0, (n, k))
    limit[7, 2], value[7, 2] = 0.0, 0.0
    closed = rng.random(n) > 0.3
    need, ratio = rng.random(k) > 0.5, rng.random(k) > 0.5
    scale = rng.uniform(0.5, 2, k)
    jit = aot.jit_kernel("column_extremes")

    def outs():
        return [np.empty(k, np.int64), np.empty(k, np.int64), np.empty(k), np.empty(k, bool)]
    a, b = outs(), outs()
    built["column_extremes"](margin, value, limit, closed, need, ratio, scale, *a)
    jit(margin, value, limit, closed, need, ratio, scale, *b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    ok = rng.random(n) > 0.2
    qd, qdd, Q = (np.where(ok[:, None], rng.normal(0, s, (n, 6)), np.nan) for s in (1, 5, 50))
    lims = np.where(rng.random((6, 4)) > 0.3, rng.uniform(0.5, 60, (6, 4)), np.nan)
    jit = aot.jit_kernel("series_extremes")

    def outs2():
        return [np.empty((6, 4), np.int64), np.empty((6, 4), np.int64), np.empty((6, 4))]
    a, b = outs2(), outs2()
    built["series_extremes"](qd, qdd, Q, ok, lims, *a)
    jit(qd, qdd, Q, ok, lims, *b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("seed", SEEDS)
def test_forward_kinematics_and_task_rates_are_the_jit_kernels_bitwise(built, seed):
    """fk_trajectory along a joint motion (with a sample that has no pose of the working mode,
    where it stops) and task_rates_batch: the same poses, statuses, stop and rates bitwise."""
    p = random_params(seed)
    t = np.linspace(0, 2, 400)
    pose, pd, pdd = smooth_motion(p, t, seed=seed)
    q, qd, qdd, _ = fast.joint_motion(p, pose, pd, pdd)
    q = np.ascontiguousarray(q)
    q_bad = q.copy()
    q_bad[300, 2] += 5.0                  # the piston far beyond reach: no pose there
    cst = constants(p)
    guess = np.ascontiguousarray(pose[0])
    for qq in (q, q_bad):
        out = [(np.empty((400, 6)), np.zeros(400, np.int64)) for _ in range(2)]
        ka = built["fk_trajectory"](cst, qq, guess, 1e-12, *out[0])
        kb = aot.jit_kernel("fk_trajectory")(cst, qq, guess, 1e-12, *out[1])
        assert ka == kb and (ka == -1) == (qq is q)
        np.testing.assert_array_equal(out[0][1], out[1][1])
        stop = 400 if ka < 0 else ka
        np.testing.assert_array_equal(out[0][0][:stop], out[1][0][:stop])
    rates = [(np.empty((400, 6)), np.empty((400, 6))) for _ in range(2)]
    args = (cst, np.ascontiguousarray(pose), q, np.ascontiguousarray(qd),
            np.ascontiguousarray(qdd))
    built["task_rates_batch"](*args, *rates[0])
    aot.jit_kernel("task_rates_batch")(*args, *rates[1])
    for x, y in zip(rates[0], rates[1]):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_allclose(rates[0][0], pd, rtol=0, atol=1e-11)     # the motion's rates


def test_arguments_of_other_types_go_to_the_jit_kernel(built, monkeypatch):
    """The guard sends a Fortran-ordered, strided, float32, wrongly dimensioned, read-only
    output or int-for-bool argument to the JIT kernel, which gives the right answer (or its
    own error), and the declared types to the compiled one (a spy on each)."""
    p = Robot.paper().params
    t = np.linspace(0, 1, 64)
    pose, pd, pdd = smooth_motion(p, t, seed=2)
    g = built["batch_full"]
    ref = _task_args(p, pose, pd, pdd)
    assert g.matches(ref) and g(*ref) == 0
    calls = []
    monkeypatch.setattr(g, "fast", lambda *a: calls.append("aot") or 0)
    jit = aot.jit_kernel("batch_full")
    monkeypatch.setattr(g, "_jit", lambda *a: calls.append("jit") or jit(*a))
    bad = {"Fortran": (1, np.asfortranarray(pose)), "strided": (1, np.repeat(pose, 2, 0)[::2]),
           "float32 output": (6, np.empty((64, 6), np.float32)),
           "1-D constants as 2-D": (0, constants(p)[None]), "int for bool": (5, 1),
           "bool for float": (4, True), "a list": (1, pose.tolist()),
           "read-only output": (8, np.broadcast_to(np.zeros(6), (64, 6)).copy())}
    bad["read-only output"][1].setflags(write=False)
    for what, (i, value) in bad.items():
        args = _task_args(p, pose, pd, pdd)
        args[i] = value
        assert not g.matches(args), what
        calls.clear()
        if what not in ("float32 output", "read-only output"):   # (numba refuses both)
            try:
                g(*args)
            except Exception:            # noqa: BLE001 - numba's own error for a list etc.
                pass
            assert calls == ["jit"], what
    args = _task_args(p, pose, pd, pdd)
    calls.clear()
    g(*args)
    assert calls == ["aot"]
    # the Fortran-ordered pose through the JIT kernel: the reference's numbers
    args = _task_args(p, np.asfortranarray(pose), pd, pdd)
    monkeypatch.undo()
    g(*args)
    np.testing.assert_array_equal(args[6], ref[6])


def test_compiled_kernels_release_the_gil(built):
    """While a compiled kernel runs (~0.1-0.5 s) in a thread, Python code runs in another:
    with the GIL held it could not run at all until the call returned."""
    p = Robot.paper().params
    n = 200_000
    pose, pd, pdd = smooth_motion(p, np.linspace(0, 100, n), seed=1)
    args = _task_args(p, pose, pd, pdd)
    done, count = threading.Event(), [0]
    started = threading.Event()

    def run():
        started.set()
        built["batch_full"](*args)
        done.set()
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)
    try:
        th = threading.Thread(target=run)
        th.start()
        started.wait()
        k = 0
        while not done.is_set():
            k += 1
        th.join()
    finally:
        sys.setswitchinterval(old)
    count[0] = k
    assert count[0] > 100_000, count       # ~3,000 if the call held the GIL (mutation-checked)


def test_load_is_none_where_not_built_or_disabled(built, monkeypatch):
    """Another key (sources, CPU, Python or numpy changed) or PP3RSS_AOT=0: no compiled module,
    the JIT kernel."""
    monkeypatch.setattr(aot, "_loaded", {})
    monkeypatch.setattr(aot, "_KEY", "0" * 20)
    assert aot.load("batch_full") is None and not aot.built()
    assert aot.kernel("batch_full") is aot.jit_kernel("batch_full")
    monkeypatch.setattr(aot, "_loaded", {})
    monkeypatch.setattr(aot, "_KEY", None)
    monkeypatch.setenv("PP3RSS_AOT", "0")
    assert aot.load("batch_full") is None
    monkeypatch.delenv("PP3RSS_AOT")
    monkeypatch.setattr(aot, "_loaded", {})
    assert aot.load("batch_full") is not None
    # a numba setting that changes its kernels (bounds checks, pure Python, ...): JIT only
    monkeypatch.setattr(aot, "_loaded", {})
    monkeypatch.setenv("NUMBA_BOUNDSCHECK", "1")
    assert aot.load("batch_full") is None
    monkeypatch.delenv("NUMBA_BOUNDSCHECK")
    # the key changes with the sources and with numba
    k = aot.key()
    monkeypatch.setattr(aot, "_numba_version", lambda: "0.0.0")
    assert aot.key() != k
    monkeypatch.undo()
    k = aot.key()
    monkeypatch.setattr(aot, "package_stamp", lambda folder=None: "another")
    assert aot.key() != k


def test_a_damaged_module_is_not_loaded(built, tmp_path, monkeypatch):
    """A truncated or altered module file (an interrupted copy, a full disk) would crash the
    process that imports it: its sha256 is checked first, and it counts as not built (a build
    replaces it)."""
    import shutil
    src = aot.module_path("column_extremes")
    monkeypatch.setenv("PP3RSS_CACHE_DIR", str(tmp_path))
    dst = aot.module_path("column_extremes")
    shutil.copy(src, dst)
    shutil.copy(f"{src}.sha256", f"{dst}.sha256")
    monkeypatch.setattr(aot, "_loaded", {})
    assert aot._intact(dst)
    with open(dst, "r+b") as f:
        f.truncate(4000)
    assert not aot._intact(dst)
    assert aot.load("column_extremes") is None           # (importing it: SIGBUS)
    shutil.copy(src, dst)
    pathlib.Path(f"{dst}.sha256").unlink()
    assert not aot._intact(dst)                           # no digest: an unfinished build


def test_guarded_kernels_pickle_by_name(built):
    """A compiled kernel pickles as its name (a worker process looks it up again)."""
    import pickle
    g = pickle.loads(pickle.dumps(built["series_extremes"]))
    assert isinstance(g, aot.Guarded) and g.name == "series_extremes"


_NO_NUMBA = r"""
import json, sys
from pp3rss.cli import main
code = main(sys.argv[1:])
print(json.dumps({"code": code, "numba": "numba" in sys.modules}))
"""


@pytest.mark.parametrize("command", ["sizing", "check", "dynamics", "ik", "fk"])
def test_file_commands_do_not_import_numba(built, command, tmp_path):
    """sizing, check, dynamics, ik and fk (of ik's joint file) run on the compiled kernels
    only: numba is never imported (its import and the loading of the JIT kernels were ~0.3 s
    of their start-up), and their output is the JIT kernels' (PP3RSS_AOT=0), bitwise."""
    from pp3rss.io import write_motion
    from pp3rss.trajectory import Motion
    robot = example_robot()
    t = np.arange(3000) / 1000.0
    m = Motion(t, *smooth_motion(robot.params, t, seed=3))
    src = tmp_path / "m.csv"
    write_motion(src, m)
    import pp3rss
    from pp3rss.rig import EXAMPLE_RIG
    rig = os.path.join(os.path.dirname(pp3rss.__file__), EXAMPLE_RIG)
    joints = tmp_path / "j.csv"
    if command == "fk":
        from pp3rss.cli import main
        assert main(["ik", str(src), "--robot", rig, "--out", str(joints)]) == 0
    outs = {}
    for mode in ("1", "0"):
        out = tmp_path / f"out{mode}.json"
        args = {"sizing": ["sizing", str(src), "--robot", rig, "--json", str(out)],
                "check": ["check", str(src), "--robot", rig, "--json", str(out)],
                "dynamics": ["dynamics", str(src), "--robot", rig, "--out",
                             str(tmp_path / f"a{mode}.csv")],
                "ik": ["ik", str(src), "--robot", rig, "--out",
                       str(tmp_path / f"a{mode}.csv")],
                "fk": ["fk", str(joints), "--robot", rig, "--out",
                       str(tmp_path / f"a{mode}.csv")]}[command]
        env = dict(os.environ, PP3RSS_AOT=mode)
        r = subprocess.run([sys.executable, "-c", _NO_NUMBA] + args, env=env,
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        res = json.loads(r.stdout.strip().splitlines()[-1])
        assert res["code"] in (0, 3)
        assert res["numba"] == (mode == "0"), (mode, res)
        outs[mode] = (out.read_text() if command in ("sizing", "check")
                      else (tmp_path / f"a{mode}.csv").read_text())
    assert outs["1"] == outs["0"]


def test_importing_the_package_and_building_entry_point_inputs_does_not_import_numba():
    """import pp3rss.fast, the constants vectors and the column list: plain Python."""
    code = ("import sys; import pp3rss.fast as f; from pp3rss.rig import example_robot; "
            "p = example_robot().params; f.constants(p); "
            "from pp3rss.fast import admissibility_layout as a; a.constants(p); a.columns(p); "
            "f.FK_TOL; assert 'numba' not in sys.modules, 'numba imported'")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
