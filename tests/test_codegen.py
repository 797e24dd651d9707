"""Generated C (issue 26, `pp3rss codegen`): compiled with the system's cc as a user would, called
through ctypes on random states of random robots (anisotropic inertias, centres of mass off M,
a payload, tilted gravity, limits) and compared with the numpy reference; the float variant
against the bound its header states; statuses on unreachable, singular and NaN input; no
allocation or I/O symbol in the object; a sanitizer build through a small harness; the
translator's refusal of code outside its subset.  Skipped where no C compiler exists."""
import dataclasses
import re
import subprocess
from math import copysign, sqrt

import numpy as np
import pytest

from pp3rss import codegen, dynamics, kinematics
from pp3rss.admissibility import evaluate_reference
from pp3rss.codegen import translate
from pp3rss.errors import Pp3rssError
from pp3rss.params import Record, verify
from pp3rss.testing import random_inertia, random_limits, random_params, random_states

CC = codegen.find_cc()
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc or $CC) on this machine")
N = 2000
ST = dict(UNREACHABLE=1, SINGULAR=2, NONFINITE=4, NO_CONVERGENCE=8, LEG1=16, LEG2=32, LEG3=64,
          OUTSIDE_LIMIT=128)


def robot(seed):
    """A random robot with tilted gravity, a payload and random limits."""
    rng = np.random.default_rng(100 + seed)
    g = 9.81 * np.array([*rng.uniform(-0.2, 0.2, 2), -1.0])
    p = random_params(seed, gravity=g)
    com = np.array([*rng.uniform(-0.1, 0.1, 2), rng.uniform(0.2, 0.6)])
    payload = Record("payload", {"mass": float(rng.uniform(20, 90)), "com": com,
                                 "inertia": random_inertia(rng, 1.0, 10.0)})
    p = verify(dataclasses.replace(p, payload=payload))
    return random_limits(p, seed)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """Two random robots, generated and compiled once (double)."""
    out = []
    for seed in (3, 8):
        p = robot(seed)
        d = tmp_path_factory.mktemp(f"c{seed}")
        codegen.generate(p, d, prefix="rig", robot_name=f"random{seed}.toml")
        lib = codegen.Library(codegen.compile_shared(d, "rig", CC), "rig")
        out.append((p, d, lib))
    return out


def wrapped(d):
    """Angle differences wrapped to (-pi, pi]."""
    return (d + np.pi) % (2 * np.pi) - np.pi


def test_double_matches_the_numpy_reference(built):
    for p, _, lib in built:
        pose, pd, pdd = random_states(p, N, seed=11)
        guess = pose + np.array([0, 0, 0, 0.03, -0.02, 0.04])
        st, q, q2, qd, qdd, Q, back, m = lib.every(pose, pd, pdd, guess)
        q_ref = kinematics.inverse_kinematics(p, pose)
        s = kinematics.state_from_task(p, pose, pd, pdd)
        Q_ref = dynamics.inverse_dynamics(p, pose, pd, pdd)
        adm = evaluate_reference(p, pose)
        assert np.all(st[:, :4] == 0)
        d = q - q_ref
        d[:, 3:] = wrapped(d[:, 3:])
        assert np.abs(d).max() <= 1e-12
        assert np.all(q[:, 3:] > -np.pi) and np.all(q[:, 3:] <= np.pi)
        assert np.array_equal(q2, q)
        assert np.all(np.abs(qd - s.qd) <= 1e-10 * np.abs(s.qd).max(axis=0))
        assert np.all(np.abs(qdd - s.qdd) <= 1e-10 * np.abs(s.qdd).max(axis=0))
        assert np.all(np.abs(Q - Q_ref) <= 1e-10 * np.abs(Q_ref).max(axis=0))
        # fk: Newton's residual 1e-12 m, times the conditioning of the closure (legs kept
        # 0.05 from the singularities by random_states)
        assert np.abs(back - pose).max() <= 1e-9
        assert np.abs(m - adm.worst).max() <= 1e-12
        assert np.array_equal(st[:, 4] == 0, adm.admissible)
        assert 0 < adm.admissible.sum() < N           # both kinds among the states


def test_c_and_numba_kernels_agree_bitwise(built):
    """The two translations of one source (numba's LLVM, the C compiler) give the same bits:
    a kernel changed on one side only (a hand edit of the C, a stale file) fails here."""
    from pp3rss import fast
    from pp3rss.fast import joint, task
    p, _, lib = built[0]
    cst = fast.constants(p)
    pose, pd, pdd = random_states(p, 300, seed=12)
    for k in range(300):
        Q = np.empty(6)
        st = task.single(cst, pose[k], pd[k], pdd[k], 1e-3, True, Q)
        stc, Qc = lib.inverse_dynamics(pose[k], pd[k], pdd[k])
        assert st == stc and np.array_equal(Q, Qc)
        q, qd, qdd = np.empty(6), np.empty(6), np.empty(6)
        st = task.rates_single(cst, pose[k], pd[k], pdd[k], 1e-3, True, q, qd, qdd)
        stc, qc, qdc, qddc = lib.ik_rates(pose[k], pd[k], pdd[k])
        assert st == stc and np.array_equal(q, qc) and np.array_equal(qd, qdc)
        assert np.array_equal(qdd, qddc)
        back = np.empty(6)
        st = joint.fk_single(cst, q, pose[k] + 0.01, fast.FK_TOL, back)
        stc, backc = lib.fk(q, pose[k] + 0.01)
        assert st == stc and np.array_equal(back, backc)
    # admissible: the reduction run as Python over the numba kernel (chunks of 32 poses)
    # against its C translation (chunks of one pose)
    from pp3rss.codegen.kernels import OUTSIDE_LIMIT, admissible_one
    from pp3rss.fast import admissibility_layout as adm
    ref = evaluate_reference(p, pose[:1])
    kind = np.array([fast.UNREACHABLE if n[0] == "reach" else fast.SINGULAR
                     if n[0] == "singularity" else OUTSIDE_LIMIT for n in ref.names])
    pose[5, 2] += 5.0
    for k in range(50):
        w = np.empty(1)
        st = admissible_one(adm.constants(p), adm.columns(p), kind, ref.scale, 1e-3, pose[k], w)
        stc, wc = lib.admissible(pose[k])
        assert st == stc and w[0] == wc


def test_single_state_kernels_match_the_batch_kernel(built):
    """The numba single-state kernels behind the C (ik_single, rates_single) against the batch
    kernel of the package (the same arithmetic, bitwise; theta_i wrapped the same)."""
    from pp3rss import fast
    from pp3rss.fast import task
    p = built[1][0]
    cst = fast.constants(p)
    pose, pd, pdd = random_states(p, 200, seed=13)
    n = len(pose)
    Q, q, qd, qdd = (np.empty((n, 6)) for _ in range(4))
    status = np.empty(n, dtype=np.int8)
    task.batch_full(cst, pose, pd, pdd, 1e-3, True, Q, status, q, qd, qdd, np.empty((n, 5)),
                    np.empty((0, 4)))
    for k in range(n):
        a, b, c = np.empty(6), np.empty(6), np.empty(6)
        assert task.rates_single(cst, pose[k], pd[k], pdd[k], 1e-3, True, a, b, c) == status[k]
        assert np.array_equal(a, q[k]) and np.array_equal(b, qd[k]) and np.array_equal(c, qdd[k])
        assert task.ik_single(cst, pose[k], b) == 0 and np.array_equal(a, b)


def test_statuses(built):
    p, _, lib = built[0]
    home = np.array(p.home, dtype=float)
    z0 = np.zeros(6)
    far = home + np.array([0, 0, 5.0, 0, 0, 0])             # no leg closes
    every = ST["UNREACHABLE"] | ST["LEG1"] | ST["LEG2"] | ST["LEG3"]
    assert lib.ik(far)[0] == every
    assert lib.ik_rates(far, z0, z0)[0] & every == every
    assert lib.inverse_dynamics(far, z0, z0)[0] & every == every
    st, m = lib.admissible(far)
    assert st & every == every and m < 0
    # one leg: find a pose where only leg 2 cannot close
    from pp3rss.kinematics import reach_margin
    rng = np.random.default_rng(0)
    cand = home + rng.uniform(-1, 1, (20000, 6)) * np.array([0.2, 0.2, 0.3, 0.6, 0.6, np.pi])
    r = reach_margin(p, cand)
    one = cand[(r[:, 1] < -1e-3) & (r[:, 0] > 1e-3) & (r[:, 2] > 1e-3)][0]
    assert lib.ik(one)[0] == ST["UNREACHABLE"] | ST["LEG2"]
    # singular: pitch = pi/2 (Euler-angle singularity, |cos pitch| < tol)
    sing = home.copy()
    sing[4] = np.pi / 2
    st = lib.inverse_dynamics(sing, z0, z0)[0]
    assert st & ST["SINGULAR"]
    assert lib.ik_rates(sing, z0, z0)[0] & ST["SINGULAR"]
    # NaN input
    bad = home.copy()
    bad[3] = np.nan
    assert lib.ik(bad)[0] & ST["NONFINITE"]
    assert lib.ik_rates(home, np.r_[0, 0, 0, np.nan, 0, 0], z0)[0] & ST["NONFINITE"]
    assert lib.inverse_dynamics(home, z0, np.r_[np.nan, 0, 0, 0, 0, 0])[0] & ST["NONFINITE"]
    assert lib.fk(np.r_[0, 0, np.nan, 0, 0, 0], home)[0] == ST["NONFINITE"]
    assert lib.admissible(bad)[0] & ST["NONFINITE"]
    # fk with no solution: a configuration no pose closes
    q = kinematics.inverse_kinematics(p, home)
    q[2] += 5.0
    assert lib.fk(q, home)[0] == ST["NO_CONVERGENCE"]
    # the header documents every bit
    h = (built[0][1] / "rig.h").read_text()
    for name, v in ST.items():
        assert f"#define RIG_{name} {v} " in h


ALLOWED = {"sqrt", "atan2", "acos", "hypot", "sin", "cos", "sincos", "floor", "copysign",
           "fabs", "sqrtf", "atan2f", "hypotf", "sinf", "cosf", "sincosf", "floorf",
           "copysignf", "fabsf"}


def test_object_has_no_allocation_or_io(built):
    _, d, _ = built[0]
    obj = d / "rig.o"
    subprocess.run([CC, *codegen.CFLAGS, "-c", str(d / "rig.c"), "-o", str(obj)], check=True)
    nm = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True)
    undefined = {line.split()[-1] for line in nm.stdout.splitlines() if line.strip()}
    assert undefined and undefined <= ALLOWED, undefined - ALLOWED
    defined = subprocess.run(["nm", "-g", "--defined-only", str(obj)], capture_output=True,
                             text=True, check=True).stdout
    names = {line.split()[-1] for line in defined.splitlines()}
    assert names == {"rig_ik", "rig_ik_rates", "rig_inverse_dynamics", "rig_fk",
                     "rig_admissible"}
    # no writable data: every object is const (a .data or .bss section would be global state)
    sec = subprocess.run(["size", "-A", str(obj)], capture_output=True, text=True).stdout
    for s in (".data", ".bss"):
        m = re.search(rf"^\{s}\s+(\d+)", sec, re.M)
        assert m is None or int(m.group(1)) == 0, sec


HARNESS = r"""
#include <stdio.h>
#include "rig.h"
int main(void)
{
    double s[18], out[31];
    int i;
    while (fread(s, sizeof(double), 18, stdin) == 18) {
        out[0] = rig_ik(s, out + 1);
        out[7] = rig_ik_rates(s, s + 6, s + 12, out + 8, out + 14, out + 20);
        out[26] = rig_inverse_dynamics(s, s + 6, s + 12, out + 1);
        out[27] = rig_fk(out + 8, s, out + 14);
        out[28] = rig_admissible(s, out + 29);
        out[30] = 0;
        for (i = 0; i < 31; i++)
            if (out[i] != out[i])
                out[30] += 1;
        fwrite(out, sizeof(double), 31, stdout);
    }
    return 0;
}
"""


def test_sanitizers_on_a_harness(built, tmp_path):
    """-fsanitize=address,undefined on the generated C and a small harness, over random,
    unreachable, singular and NaN states: no report, and the same numbers as the -O2 build."""
    p, d, lib = built[0]
    (d / "harness.c").write_text(HARNESS)
    exe = tmp_path / "harness"
    r = subprocess.run([CC, *codegen.CFLAGS, "-O1", "-g", "-fsanitize=address,undefined",
                        "-fno-sanitize-recover=all", str(d / "harness.c"), str(d / "rig.c"),
                        "-o", str(exe), "-lm"], capture_output=True, text=True)
    if r.returncode != 0 and "sanitize" in r.stderr:
        pytest.skip(f"the compiler has no sanitizers: {r.stderr.strip()[:200]}")
    assert r.returncode == 0, r.stderr
    pose, pd, pdd = random_states(p, 300, seed=14)
    pose[10, 2] += 5.0
    pose[11, 4] = np.pi / 2
    pose[12, 0] = np.nan
    pd[13, 3] = np.inf
    states = np.ascontiguousarray(np.hstack([pose, pd, pdd]))
    run = subprocess.run([str(exe)], input=states.tobytes(), capture_output=True)
    assert run.returncode == 0 and run.stderr == b"", run.stderr.decode()[-2000:]
    out = np.frombuffer(run.stdout, dtype=np.float64).reshape(-1, 31)
    assert out.shape[0] == len(pose)
    for k in (0, 1, 2, 10, 11, 12, 13):
        st, Q = lib.inverse_dynamics(pose[k], pd[k], pdd[k])
        assert out[k, 26] == st
        assert np.array_equal(out[k, 1:7], Q, equal_nan=True)
        st, m = lib.admissible(pose[k])
        assert out[k, 28] == st and np.array_equal(out[k, 29], m, equal_nan=True)
    assert np.all(out[:10, [0, 7, 26, 27]] == 0)


def test_float_variant_within_its_stated_bound(tmp_path):
    p = robot(5)
    codegen.generate(p, tmp_path, prefix="rigf", real="float", robot_name="random5.toml")
    h = (tmp_path / "rigf.h").read_text()
    bound = {k: float(v) for k, v in re.findall(r"\*   (\w+): \|error\| <= ([0-9.e+-]+)", h)}
    assert set(bound) == {"q", "Q", "fk", "margin"}
    assert "float pose[6]" in h
    lib = codegen.Library(codegen.compile_shared(tmp_path, "rigf", CC), "rigf", "float")
    pose, pd, pdd = random_states(p, 1000, seed=21)      # other states than the measurement's
    st, q, _, _, _, Q, back, m = lib.every(pose, pd, pdd, pose + 0.02)
    q_ref = kinematics.inverse_kinematics(p, pose)
    Q_ref = dynamics.inverse_dynamics(p, pose, pd, pdd)
    assert np.all(st[:, :4] == 0)
    d = q - q_ref
    d[:, 3:] = wrapped(d[:, 3:])
    assert np.abs(d).max() <= bound["q"]
    assert np.all(np.abs(Q - Q_ref) <= bound["Q"] * np.abs(Q_ref).max(axis=0))
    assert np.abs(back - pose).max() <= bound["fk"]
    assert np.abs(m - evaluate_reference(p, pose).worst).max() <= bound["margin"]
    assert bound["q"] < 1e-4 and bound["Q"] < 1e-3          # float, not garbage


def test_makefile_and_example(built, tmp_path):
    """`make` builds the example with the Makefile's own flags; it prints q and Q of its pose,
    those of the package."""
    import shutil
    if shutil.which("make") is None:
        pytest.skip("no make")
    from pp3rss.params import load_toml
    from pathlib import Path
    p = load_toml(Path(codegen.__file__).parents[1] / "data" / "example_rig.toml")
    codegen.generate(p, tmp_path, robot_name="example_rig.toml")
    r = subprocess.run(["make", "-C", str(tmp_path), f"CC={CC}"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    out = subprocess.run([str(tmp_path / "example")], capture_output=True, text=True,
                         check=True).stdout
    q = np.array(re.search(r"^q  =(.*)$", out, re.M).group(1).split(), dtype=float)
    Q = np.array(re.search(r"^Q  =(.*)$", out, re.M).group(1).split(), dtype=float)
    pose, pd, pdd = codegen.EXAMPLE_STATE
    pose = np.array(p.home) + pose
    assert np.allclose(q, kinematics.inverse_kinematics(p, pose), atol=1e-9, rtol=0)
    assert np.allclose(Q, dynamics.inverse_dynamics(p, pose, pd, pdd), atol=1e-9, rtol=0)
    # the README shows this output
    readme = (Path(codegen.__file__).parents[3] / "README.md").read_text()
    section = readme[readme.index("`pp3rss codegen`"):]
    for line in out.splitlines():
        assert f"    {line}\n" in section, line


def test_bad_prefix_and_folder(tmp_path):
    p = random_params(1)
    for bad in ("9x", "a-b", "int", "", "pp_x"):
        with pytest.raises(Pp3rssError, match="not a C identifier"):
            codegen.generate(p, tmp_path, prefix=bad)
    f = tmp_path / "file"
    f.write_text("")
    with pytest.raises(Pp3rssError, match="cannot write there"):
        codegen.generate(p, f / "sub")


def _outside(x):
    return x % 2.0


def _listy(x):
    return [x, x]


def test_translator_refuses_code_outside_its_subset():
    tr = translate.Translator()
    for fn, what in ((_outside, "the operator Mod"), (_listy, "the expression List")):
        with pytest.raises(translate.TranslationError) as info:
            tr.function(fn, [translate.F])
        msg = str(info.value)
        assert "test_codegen.py:" in msg and what in msg and "outside the translatable" in msg


def test_cli_bad_input_is_one_line(tmp_path, capsys):
    from pp3rss.cli import main
    bad = tmp_path / "bad.toml"
    bad.write_text("[geometry]\n")
    blocked = tmp_path / "file"
    blocked.write_text("")
    for argv, what in (([f"--robot={bad}", "--out", str(tmp_path / "o")], "bad.toml: missing key"),
                       (["--out", str(blocked / "sub")], "cannot write there"),
                       (["--out", str(tmp_path / "o"), "--prefix", "a b"], "not a C identifier")):
        assert main(["codegen", *argv]) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and what in err and err.startswith("pp3rss: error: "), err
    assert not (tmp_path / "o").exists()
    assert main(["codegen", "--out", str(tmp_path / "ok"), "--prefix", "paper"]) == 0
    assert "#define PAPER_UNREACHABLE 1" in (tmp_path / "ok" / "paper.h").read_text()
    assert "paper_admissible" not in (tmp_path / "ok" / "paper.c").read_text()  # no limits


def test_an_override_of_a_missing_constant_is_refused():
    """(a kernel's chunk width renamed: the C would keep the batch buffers without a word)"""
    with pytest.raises(translate.TranslationError, match="names no constant"):
        translate.Translator(overrides={("pp3rss.fast.admissibility", "NO_SUCH"): 1})


# --- the translator's semantics on small functions: C against Python, bitwise ---------------------

def _pair(x, y):
    return x + y, x * y


def _k_minmax(a, b, c):
    return max(a, b) - 2.0 * min(c, a, b) + max(1, 2)


def _k_mix(a, b, c):
    s, p = _pair(a, b)
    a, b = b, a                        # both sides before either is stored
    acc = 0.0
    for i in range(5, -1, -2):
        acc += i / 4 * c               # int / int is a true division
    for k, w in ((1, 0.5), (2, -1.5)):
        acc += k * w * a
    n = 0
    while n < 3:
        n += 1
    flag = not (s > p) or (a < 0.0 and b >= 0.0)
    return (abs(s) + sqrt(abs(p)) + copysign(1.0, b)) * 0.5 + acc + n if flag else -acc


def _k_arrays(a, b, c):
    buf = np.full(3, a)
    z = np.zeros((2, 2))
    e = np.empty((2, 3))
    buf[1] = b
    z[1, 0] = c
    for i in range(2):
        for j in range(e.shape[1]):
            e[i, j] = buf[j] * (i + 1)
    return buf[0] + buf[1] * buf[2] + z[1, 0] - z[0, 1] + e[1, 2] - len(buf) * 0 + e.shape[0]


def test_translator_matches_python_bitwise(tmp_path):
    """min/max with NaN as Python and numba (the next argument if it compares below/above),
    tuple returns and swaps, int division, negative range steps, unrolled literal loops,
    while, not/and/or: the C gives Python's bits on random, NaN, inf and signed-zero inputs."""
    import ctypes
    tr = translate.Translator()
    fns = (_k_minmax, _k_mix, _k_arrays)
    names = [tr.function(f, [translate.F] * 3).cname for f in fns]
    wrap = "".join(f"double w{k}(const double *x) {{ return {n}(x[0], x[1], x[2]); }}\n"
                   for k, n in enumerate(names))
    (tmp_path / "t.c").write_text("#include <math.h>\n" + tr.source() + wrap)
    so = tmp_path / "t.so"
    subprocess.run([CC, *codegen.CFLAGS, "-Wno-missing-prototypes", "-fPIC", "-shared",
                    str(tmp_path / "t.c"), "-o", str(so), "-lm"], check=True)
    lib = ctypes.CDLL(str(so))
    rng = np.random.default_rng(7)
    special = [np.nan, np.inf, -np.inf, 0.0, -0.0, 1.0]
    xs = [rng.normal(size=3) for _ in range(300)] + [
        np.array([a, b, c]) for a in special for b in special for c in special[:3]]
    for k, f in enumerate(fns):
        w = getattr(lib, f"w{k}")
        w.restype = ctypes.c_double
        w.argtypes = [ctypes.POINTER(ctypes.c_double)]
        for x in xs:
            x = np.ascontiguousarray(x, dtype=float)
            with np.errstate(all="ignore"):         # (_k_arrays computes in numpy floats)
                want = float(f(*(float(v) for v in x)))
            got = w(x.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
            assert np.array_equal(np.float64(got), np.float64(want), equal_nan=True) and (
                np.signbit(got) == np.signbit(want) or want != want), (f.__name__, x, got, want)
