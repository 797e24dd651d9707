"""Generated C for a rig's own controller (``pp3rss codegen``, issue 26).

:func:`generate` writes, for one robot, ``NAME.h`` and ``NAME.c`` (C99, reentrant, no heap, no
globals but ``const`` data, no I/O, only ``<math.h>``), a README, a Makefile and an example
program.  The functions (``NAME_ik``, ``NAME_ik_rates``, ``NAME_inverse_dynamics``,
``NAME_fk``, ``NAME_admissible`` when the robot has limits) are the compiled kernels of
:mod:`pp3rss.fast` translated from their Python source by :mod:`pp3rss.codegen.translate`
(:data:`API` names the kernel behind each), with the robot's constants vectors baked in as
``static const`` arrays: the C and the numba code have one source, so a change of a kernel
reaches both, and the tests (tests/test_codegen.py) compare the compiled C with the numpy
reference on random robots.

``real="float"``: the same API in ``float`` for MCUs without a double FPU.  Its error against
the numpy reference is measured when the files are generated (the C compiled with the system's
``cc`` and run through ctypes on random states of the robot, :func:`measure_float`) and stated in
the header with a safety factor (:data:`FLOAT_MARGIN`); the forward kinematics' tolerances are
those of float (:data:`FLOAT_OVERRIDES`).
"""
from __future__ import annotations

import ctypes
import os
import pathlib
import re
import shutil
import subprocess
import tempfile

import numpy as np

from ..errors import Pp3rssError

#: compiler flags of the Makefile and of the tests (-ffp-contract=off: no FMA contraction, the
#: IEEE arithmetic of the numba kernels, which are compiled with fastmath=False)
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-ffp-contract=off"]

#: forward kinematics in float: Newton's tolerance on the closure residual [m] (float's
#: rounding of |d_i|^2 - l^2 is ~1e-7 m for links of ~1 m, so 1e-12 would never be met) and
#: the working-mode check [rad] (working modes differ by much more than it)
FLOAT_FK_TOL = 1e-6
FLOAT_OVERRIDES = {("pp3rss.fast.joint", "FK_MODE_TOL"): 1e-3}
#: the float bound stated in the header is the measured error times this
FLOAT_MARGIN = 4.0

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_C_WORDS = {"auto", "break", "case", "char", "const", "continue", "default", "do", "double",
            "else", "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long",
            "register", "restrict", "return", "short", "signed", "sizeof", "static", "struct",
            "switch", "typedef", "union", "unsigned", "void", "volatile", "while", "main"}


def check_prefix(prefix):
    """Refuse a prefix that is not a C identifier (or is a C keyword, or starts with pp_, the
    names of the generated unit's internals)."""
    if not isinstance(prefix, str) or not _IDENT.match(prefix) or prefix in _C_WORDS \
            or prefix.startswith("pp_") or prefix == "pp":
        raise Pp3rssError(f"--prefix {prefix!r} is not a C identifier usable as a prefix "
                          "(letters, digits, _; not a keyword; not pp or pp_...)")
    return prefix


# --- what is generated --------------------------------------------------------------------------

def _kernels():
    from ..fast import joint, record, task
    from . import kernels
    return task, joint, kernels, record


def _c_source(p, prefix, real, tol):
    """The C unit (text) and the facts the header states: the translated kernels, the
    constants, the API wrappers."""
    from ..admissibility import evaluate_reference
    from ..fast import admissibility_layout as adm
    from ..fast import layout
    from ..fast.jit import SINGULAR, UNREACHABLE
    from .kernels import OUTSIDE_LIMIT
    from .translate import F, I, Arr, CRec, Translator

    task, joint, kernels, record = _kernels()
    overrides = {("pp3rss.fast.admissibility", "CHUNK"): 1}     # buffers of one pose
    if real == "float":
        overrides.update(FLOAT_OVERRIDES)
    tr = Translator(real=real, prefix="pp_", overrides=overrides,
                    specials={record.unpack: lambda ts: CRec(layout.Constants._fields,
                                                             layout.SIZE)})
    v6 = Arr(F, (6,), const=True)
    o6 = Arr(F, (6,))
    dyn = Arr(F, (layout.SIZE,), const=True)
    k_ik = tr.function(task.ik_single, [dyn, v6, o6]).cname
    k_rates = tr.function(task.rates_single, [dyn, v6, v6, v6, F, I, o6, o6, o6]).cname
    k_id = tr.function(task.single, [dyn, v6, v6, v6, F, I, o6]).cname
    k_fk = tr.function(joint.fk_single, [dyn, v6, v6, F, o6]).cname
    has_adm = p.limits.any()
    cst = layout.constants(p)
    lines = ["/* the robot's constants (pp3rss.fast.layout), SI units */",
             f"static const {real} pp_DYN[{layout.SIZE}] = {{"]
    for e in layout.ENTRIES:
        k = layout.OFF._asdict()[e.name]
        vals = ", ".join(tr.literal(float(x)) for x in cst[k:k + e.size])
        doc = " ".join(e.doc.replace("*/", "").split())
        lines.append(f"    {vals},  /* {e.name} [{e.unit}]: {doc} */")
    lines.append("};")
    facts = {"adm": has_adm, "tol": tol}
    if has_adm:
        c_adm = adm.constants(p)
        cols = adm.columns(p)
        ref = evaluate_reference(p, p.home, tol=tol)
        kind = [UNREACHABLE if n[0] == "reach" else SINGULAR if n[0] == "singularity"
                else OUTSIDE_LIMIT for n in ref.names]
        K = len(cols)
        k_adm = tr.function(kernels.admissible_one, [
            Arr(F, (adm.SIZE,), const=True), Arr(I, (K,), const=True), Arr(I, (K,), const=True),
            Arr(F, (K,), const=True), F, v6, Arr(F, (1,))]).cname
        lines.append(f"/* the admissibility kernel's constants (pp3rss.fast.admissibility_layout)"
                     f" */\nstatic const {real} pp_ADM[{adm.SIZE}] = {{")
        for name, size, doc in adm.ENTRIES:
            k = adm.OFF._asdict()[name]
            vals = ", ".join(tr.literal(float(x)) for x in c_adm[k:k + size])
            lines.append(f"    {vals},  /* {name}: {doc.replace('*/', '')} */")
        lines.append("};")
        lines.append(f"/* the robot's {K} admissibility columns: index in the kernel's list, "
                     "status bit, normalisation */")
        lines.append(f"static const int pp_COLS[{K}] = {{{', '.join(str(int(x)) for x in cols)}}};")
        lines.append(f"static const int pp_KIND[{K}] = {{{', '.join(str(x) for x in kind)}}};")
        lines.append(f"static const {real} pp_SCALE[{K}] = {{"
                     f"{', '.join(tr.literal(float(x)) for x in ref.scale)}}};")
        facts["columns"] = [f"{a} {b}" for a, b in ref.names]
    R = real
    fk_tol = layout.FK_TOL if real == "double" else FLOAT_FK_TOL
    facts["fk_tol"] = fk_tol
    wrap = [
        f"int {prefix}_ik(const {R} pose[6], {R} q[6])\n{{\n"
        f"    return {k_ik}(pp_DYN, pose, q);\n}}\n",
        f"int {prefix}_ik_rates(const {R} pose[6], const {R} pose_dot[6], const {R} pose_ddot[6],"
        f"\n    {R} q[6], {R} q_dot[6], {R} q_ddot[6])\n{{\n"
        f"    return {k_rates}(pp_DYN, pose, pose_dot, pose_ddot, {tr.literal(tol)}, 1, q, q_dot,"
        f" q_ddot);\n}}\n",
        f"int {prefix}_inverse_dynamics(const {R} pose[6], const {R} pose_dot[6],\n"
        f"    const {R} pose_ddot[6], {R} Q[6])\n{{\n"
        f"    return {k_id}(pp_DYN, pose, pose_dot, pose_ddot, {tr.literal(tol)}, 1, Q);\n}}\n",
        f"int {prefix}_fk(const {R} q[6], const {R} guess[6], {R} pose[6])\n{{\n"
        f"    return {k_fk}(pp_DYN, q, guess, {tr.literal(fk_tol)}, pose);\n}}\n"]
    if has_adm:
        wrap.append(f"int {prefix}_admissible(const {R} pose[6], {R} *margin)\n{{\n"
                    f"    return {k_adm}(pp_ADM, pp_COLS, pp_KIND, pp_SCALE, {tr.literal(tol)},"
                    f" pose, margin);\n}}\n")
    body = ("\n".join(lines) + "\n\n/* --- translated from the kernels' Python source "
            "(pp3rss.codegen.translate) --- */\n\n" + tr.source() + "\n/* --- the API --- */\n\n"
            + "\n".join(wrap))
    return body, facts


STATUS = [("UNREACHABLE", 1, "a leg cannot close (|E3| > sqrt(E1^2 + E2^2), eq. 8); the "
           "LEG bits say which"),
          ("SINGULAR", 2, "within the singularity tolerance of a type I (|n_i.(e3 x u_i)|), "
           "type II (|det W|/b^3) or Euler-angle (|cos pitch|) singularity"),
          ("NONFINITE", 4, "an input or a result is not finite (NaN, inf, overflow)"),
          ("NO_CONVERGENCE", 8, "fk: Newton did not reach the tolerance in 50 steps, or "
           "its pose is of another working mode"),
          ("LEG1", 16, "with UNREACHABLE: leg 1 cannot close"),
          ("LEG2", 32, "with UNREACHABLE: leg 2 cannot close"),
          ("LEG3", 64, "with UNREACHABLE: leg 3 cannot close"),
          ("OUTSIDE_LIMIT", 128, "admissible: a stroke, cone or clearance margin is negative")]


def _header(p, prefix, real, facts, robot_name, bound):
    from ..version import __version__
    G = prefix.upper()
    R = real
    regenerate = ("pp3rss codegen" + (f" --robot {robot_name}" if robot_name.endswith(".toml")
                                      else "") + f" --out DIR --prefix {prefix}"
                  + (" --float" if real == "float" else ""))
    st = "\n".join(f"#define {G}_{n} {v}  /* {d} */" for n, v, d in STATUS)
    fl = ""
    if real == "float":
        fl = ("\n *\n * Precision (float): measured against the package's double-precision "
              "numpy reference on\n * random states of this robot and stated with a factor "
              f"{FLOAT_MARGIN:g}:\n" + "\n".join(f" *   {k}: {v}" for k, v in bound.items())
              + f"\n * fk: Newton tolerance {FLOAT_FK_TOL:g} m (float), working-mode check "
              f"{FLOAT_OVERRIDES[('pp3rss.fast.joint', 'FK_MODE_TOL')]:g} rad.")
    adm = ""
    if facts["adm"]:
        cols = "\n".join(f" *     {c}" for c in facts["columns"])
        adm = (f"\n/* Admissibility of a pose (robot-model.md, \"Limits\"): reachable, outside "
               f"the singularity\n * tolerance, within every stroke, cone and clearance of the "
               f"robot file.  *margin gets\n * the smallest normalised margin (margin / scale, "
               f">= 0 iff admissible) over the columns\n{cols}\n * Returns 0 iff admissible, "
               f"else the bits UNREACHABLE (+ LEG bits), SINGULAR, OUTSIDE_LIMIT,\n * NONFINITE. "
               f"*/\nint {prefix}_admissible(const {R} pose[6], {R} *margin);\n")
    return f"""/* {prefix}.h: generated by pp3rss {__version__} codegen from {robot_name}.
 * Do not edit: regenerate with `{regenerate}`.
 *
 * The PP-(3RSS-PS) robot of this file (Nabavi & Enferadi 2023; docs/robot-model.md):
 * its parameters are baked into {prefix}.c.  C99, every function reentrant: no heap, no
 * globals but const data, no I/O, only <math.h> (link with -lm).  Compile without FMA
 * contraction (-ffp-contract=off, the default of -std=c99 with gcc) for the package's bits.
 *
 * Units SI, angles in radians.  Frames (robot-model.md): world {{F}} z up; pose = x, y, z of
 * the platform centre M in {{F}} [m] and roll, pitch, yaw [rad], R = Rz(yaw) Ry(pitch)
 * Rx(roll); pose_dot, pose_ddot are the Euler-angle rates and accelerations (not the
 * angular velocity).  q = q_x, q_y, q_z [m], theta_1..3 [rad] (theta_i in (-pi, pi], the
 * robot file's working mode, branches {list(int(s) for s in p.branches)}); Q = F_x, F_y, F_z
 * [N], tau_1..3 [N m]: what each actuator applies (gravity {list(float(g) for g in p.gravity)}
 * m/s^2, payload and the full model: anisotropic inertias, centres of mass off the axes).
 * Singularity tolerance {facts['tol']:g} (dimensionless).
 *
 * Every function returns 0 on success or a sum of the status bits below; outputs are not
 * meaningful where the status is not 0 (NaN where a leg cannot close).{fl}
 */
#ifndef {G}_H
#define {G}_H

{st}

/* Inverse kinematics (eqs. 4-8): q of a pose.  Status UNREACHABLE (+ LEG bits), NONFINITE. */
int {prefix}_ik(const {R} pose[6], {R} q[6]);

/* Joint motion of a task-space state (eqs. 4-13): q, q_dot, q_ddot.  Status UNREACHABLE
 * (+ LEG bits), SINGULAR (the rates divide by k_i and det W), NONFINITE. */
int {prefix}_ik_rates(const {R} pose[6], const {R} pose_dot[6], const {R} pose_ddot[6],
    {R} q[6], {R} q_dot[6], {R} q_ddot[6]);

/* Inverse dynamics (Gibbs-Appell, eq. 16 with gravity): the actuator forces Q of a
 * task-space state.  Status UNREACHABLE (+ LEG bits), SINGULAR, NONFINITE. */
int {prefix}_inverse_dynamics(const {R} pose[6], const {R} pose_dot[6],
    const {R} pose_ddot[6], {R} Q[6]);

/* Forward kinematics: the pose of q by Newton's method from guess (its roll, pitch, yaw;
 * e.g. the last pose found), tolerance {facts['fk_tol']:g} m on the closure residual, at most
 * 50 steps, the result checked to be of the robot's working mode.  Status NONFINITE,
 * NO_CONVERGENCE. */
int {prefix}_fk(const {R} q[6], const {R} guess[6], {R} pose[6]);
{adm}
#endif
"""


#: the example program's state: the pose (home + this), its Euler-angle rates and accelerations
EXAMPLE_STATE = (np.array([0.02, -0.01, 0.01, 0.05, -0.03, 0.3]),
                 np.array([0.1, 0.0, 0.05, 0.0, 0.2, 0.5]),
                 np.array([0.5, -0.3, 0.2, 1.0, -0.5, 2.0]))


def _example(p, prefix, real, pose, pd, pdd):
    R = real
    fmt = "%.9f" if real == "double" else "%.5f"

    def arr(v):
        return ", ".join(repr(float(x)) for x in v)
    return f"""/* example.c: q and Q of one state with {prefix}.h (generated by pp3rss codegen).
 * Usage: ./example [x y z roll pitch yaw]   (m, rad; default: the pose below) */
#include <stdio.h>
#include <stdlib.h>
#include "{prefix}.h"

int main(int argc, char **argv)
{{
    {R} pose[6] = {{{arr(pose)}}};
    const {R} pose_dot[6] = {{{arr(pd)}}};
    const {R} pose_ddot[6] = {{{arr(pdd)}}};
    {R} q[6], Q[6], back[6];
    int i, st;
    if (argc == 7)
        for (i = 0; i < 6; i++)
            pose[i] = ({R})strtod(argv[i + 1], NULL);
    st = {prefix}_ik(pose, q);
    printf("ik status %d\\nq  =", st);
    for (i = 0; i < 6; i++)
        printf(" {fmt}", (double)q[i]);
    st = {prefix}_inverse_dynamics(pose, pose_dot, pose_ddot, Q);
    printf("\\ninverse_dynamics status %d\\nQ  =", st);
    for (i = 0; i < 6; i++)
        printf(" {fmt}", (double)Q[i]);
    st = {prefix}_fk(q, pose, back);
    printf("\\nfk status %d\\npose =", st);
    for (i = 0; i < 6; i++)
        printf(" {fmt}", (double)back[i]);
    printf("\\n");
    return 0;
}}
"""


def _makefile(prefix):
    flags = " ".join(f for f in CFLAGS if f not in ("-Werror", "-ffp-contract=off"))
    return f"""# Generated by pp3rss codegen.  `make` builds lib{prefix}.a and the example program.
CC ?= cc
CFLAGS ?= {flags}
CFLAGS += -ffp-contract=off

all: lib{prefix}.a example

{prefix}.o: {prefix}.c {prefix}.h
\t$(CC) $(CFLAGS) -c {prefix}.c -o {prefix}.o

lib{prefix}.a: {prefix}.o
\t$(AR) rcs lib{prefix}.a {prefix}.o

example: example.c lib{prefix}.a {prefix}.h
\t$(CC) $(CFLAGS) example.c lib{prefix}.a -lm -o example

clean:
\trm -f {prefix}.o lib{prefix}.a example

.PHONY: all clean
"""


def _readme(p, prefix, real, robot_name, has_adm, pose, bound):
    fns = [f"{prefix}_ik", f"{prefix}_ik_rates", f"{prefix}_inverse_dynamics", f"{prefix}_fk"]
    if has_adm:
        fns.append(f"{prefix}_admissible")
    prec = ("double precision: q within 1e-12 and Q within 1e-10 of the peak |Q| of the numpy "
            "reference (tested)" if real == "double" else
            "float: " + "; ".join(f"{k} {v}" for k, v in bound.items()))
    return f"""# {prefix}: generated C for the robot {robot_name}

Generated by `pp3rss codegen` from the robot file and from the source of the package's compiled
kernels (pp3rss.fast: one source of the physics for the Python package and this C).  Do not
edit; regenerate after a change of the robot file.

Files: `{prefix}.h` (the API, units, frames and status bits), `{prefix}.c` (the functions and
the robot's constants), `example.c`, `Makefile`.

    make            # lib{prefix}.a and ./example
    ./example       # q, Q and the fk of the state in example.c

Functions ({real}): {', '.join(fns)}.  Each returns 0 or a sum of status bits
({', '.join(n for n, _, _ in STATUS)}).  C99, reentrant, no heap, no I/O, only <math.h>:
add `{prefix}.c` to a firmware project, or link `lib{prefix}.a` with `-lm`.

Precision: {prec}.
"""


# --- compile, load, measure ----------------------------------------------------------------------

def find_cc():
    """The system's C compiler ($CC or cc), or None."""
    cc = os.environ.get("CC", "cc")
    return shutil.which(cc)


def compile_shared(folder, prefix, cc=None, extra=(), out=None):
    """Compile ``folder/prefix.c`` into a shared library with :data:`CFLAGS` (+ ``extra``);
    returns its path.  Raises Pp3rssError with the compiler's message on failure."""
    cc = cc or find_cc()
    if cc is None:
        raise Pp3rssError("no C compiler found (set CC or install cc)")
    folder = pathlib.Path(folder)
    out = pathlib.Path(out) if out else folder / f"lib{prefix}.so"
    cmd = [cc, *CFLAGS, *extra, "-fPIC", "-shared", str(folder / f"{prefix}.c"), "-o",
           str(out), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise Pp3rssError(f"{' '.join(cmd)} failed:\n{r.stderr}")
    return out


class Library:
    """The generated functions of a shared library through ctypes, on numpy arrays: each
    method returns (status, outputs...)."""

    def __init__(self, path, prefix, real="double"):
        self.lib = ctypes.CDLL(str(path))
        self.prefix, self.real = prefix, real
        self.dtype = np.float64 if real == "double" else np.float32
        ct = ctypes.c_double if real == "double" else ctypes.c_float
        P = ctypes.POINTER(ct)
        self._P = P
        for name, n in (("ik", 2), ("ik_rates", 6), ("inverse_dynamics", 4), ("fk", 3),
                        ("admissible", 2)):
            f = getattr(self.lib, f"{prefix}_{name}", None)
            if f is not None:
                f.restype = ctypes.c_int
                f.argtypes = [P] * n
            setattr(self, "_" + name, f)

    def _in(self, x):
        a = np.ascontiguousarray(x, dtype=self.dtype)
        return a, a.ctypes.data_as(self._P)

    def _call(self, f, ins, nout, size=6):
        keep = [self._in(x) for x in ins]
        outs = [np.empty(size, dtype=self.dtype) for _ in range(nout)]
        st = f(*[k[1] for k in keep], *[o.ctypes.data_as(self._P) for o in outs])
        return (st, *outs)

    def ik(self, pose):
        return self._call(self._ik, [pose], 1)

    def ik_rates(self, pose, pd, pdd):
        return self._call(self._ik_rates, [pose, pd, pdd], 3)

    def inverse_dynamics(self, pose, pd, pdd):
        return self._call(self._inverse_dynamics, [pose, pd, pdd], 1)

    def fk(self, q, guess):
        return self._call(self._fk, [q, guess], 1)

    def admissible(self, pose):
        st, m = self._call(self._admissible, [pose], 1, size=1)
        return st, m[0]

    def every(self, pose, pd, pdd, guess):
        """Every function on each of n states (n, 6): statuses (n, 5) of ik, ik_rates,
        inverse_dynamics, fk (of ik's q, from ``guess``), admissible (0 without limits), and
        q (ik), q, q_dot, q_ddot (ik_rates), Q, the pose of fk, the margin (NaN without
        limits), as float64."""
        n = len(pose)
        st = np.zeros((n, 5), dtype=int)
        q, q2, qd, qdd, Q, back = (np.empty((n, 6)) for _ in range(6))
        m = np.full(n, np.nan)
        for k in range(n):
            st[k, 0], q[k] = self.ik(pose[k])
            st[k, 1], q2[k], qd[k], qdd[k] = self.ik_rates(pose[k], pd[k], pdd[k])
            st[k, 2], Q[k] = self.inverse_dynamics(pose[k], pd[k], pdd[k])
            st[k, 3], back[k] = self.fk(q[k], guess[k])
            if self._admissible is not None:
                st[k, 4], m[k] = self.admissible(pose[k])
        return st, q, q2, qd, qdd, Q, back, m


def _states(p, n, seed):
    from ..testing import random_states
    return random_states(p, n, seed)


def measure_float(folder, prefix, p, cc=None, n=2000, seed=1):
    """The largest errors of the float library in ``folder`` against the numpy reference on n
    random states of robot p: {"q": [m or rad], "Q": [of the peak |Q|], "fk": [m or rad],
    "margin": [normalised]} (admissibility only with limits)."""
    from ..admissibility import evaluate_reference
    from ..dynamics import inverse_dynamics
    from ..kinematics import inverse_kinematics
    with tempfile.TemporaryDirectory() as tmp:
        lib = Library(compile_shared(folder, prefix, cc, out=pathlib.Path(tmp) / "lib.so"),
                      prefix, "float")
        pose, pd, pdd = _states(p, n, seed)
        st, q, _, _, _, Q, back, m = lib.every(pose, pd, pdd, pose + 0.02)
        if np.any(st[:, :4]):
            raise Pp3rssError("the float code failed on a state the double code takes: "
                              f"statuses {sorted(set(st[:, :4].ravel()))}")
        q_ref = inverse_kinematics(p, pose)
        Q_ref = inverse_dynamics(p, pose, pd, pdd)
        d = q - q_ref
        d[:, 3:] = (d[:, 3:] + np.pi) % (2 * np.pi) - np.pi
        eq = np.abs(d).max()
        eQ = np.max(np.abs(Q - Q_ref) / np.abs(Q_ref).max(axis=0))
        ef = np.abs(back - pose).max()
        adm = p.limits.any()
        if adm:
            em = np.abs(m - evaluate_reference(p, pose).worst).max()
    out = {"q": float(eq), "Q": float(eQ), "fk": float(ef)}
    if adm:
        out["margin"] = float(em)
    return out


def _stated(measured):
    units = {"q": "m or rad (absolute)", "Q": "of the peak |Q| of each actuator",
             "fk": "m or rad (pose, absolute)", "margin": "(normalised margin, absolute)"}
    return {k: f"|error| <= {float(f'{FLOAT_MARGIN * v:.1e}'):.1e} {units[k]} (measured "
               f"{v:.2e})" for k, v in measured.items()}


def _write_atomic(path, text):
    path = pathlib.Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def generate(p, out, prefix="pp3rss", real="double", tol=None, robot_name="robot.toml",
             cc=None):
    """Write the C of robot ``p`` (RobotParams) into the folder ``out``: ``prefix.h``,
    ``prefix.c``, ``example.c``, ``Makefile``, ``README.md``; returns the paths.

    real : "double" or "float" (float: the error bound is measured with the system's C
    compiler, which must exist); tol : singularity tolerance (default the package's).
    Each file is written whole (to a temporary name, then renamed)."""
    from ..kinematics import SINGULARITY_TOL
    check_prefix(prefix)
    if real not in ("double", "float"):
        raise ValueError(real)
    tol = SINGULARITY_TOL if tol is None else float(tol)
    out = pathlib.Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".{prefix}.{os.getpid()}.probe"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise Pp3rssError(f"{out}: cannot write there ({exc.strerror or exc})") from None
    body, facts = _c_source(p, prefix, real, tol)
    pose, pd, pdd = EXAMPLE_STATE
    pose = np.array(p.home, dtype=float) + pose
    csrc = (f"/* {prefix}.c: generated by pp3rss codegen from {robot_name}; do not edit. */\n"
            f"#include <math.h>\n#include \"{prefix}.h\"\n\n{body}")
    bound = None
    if real == "float":
        with tempfile.TemporaryDirectory() as tmp:
            (pathlib.Path(tmp) / f"{prefix}.c").write_text(csrc)
            (pathlib.Path(tmp) / f"{prefix}.h").write_text(
                _header(p, prefix, real, facts, robot_name, {}))
            bound = _stated(measure_float(tmp, prefix, p, cc))
    files = {f"{prefix}.h": _header(p, prefix, real, facts, robot_name, bound or {}),
             f"{prefix}.c": csrc,
             "example.c": _example(p, prefix, real, pose, pd, pdd),
             "Makefile": _makefile(prefix),
             "README.md": _readme(p, prefix, real, robot_name, facts["adm"], pose, bound or {})}
    paths = []
    for name, text in files.items():
        _write_atomic(out / name, text)
        paths.append(out / name)
    return paths
