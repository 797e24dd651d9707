"""Chunked pipelines over long motions: inverse dynamics from file to file, and sizing.

A motion is read in chunks (:func:`pp3rss.io.iter_motion`), each chunk goes through the
inverse kinematics (theta_i continuous across chunks) and the compiled inverse dynamics
(:meth:`pp3rss.robot.Robot.inverse_dynamics`, which checks reach and singularities and falls
back to the numpy reference for the located error), and is written (or summed into the sizing
figures) before the next one is read.  Memory is that of a few chunks whatever the length of
the motion; the writer runs in a background thread so that formatting the output overlaps the
computation.  Errors name the sample by its index in the whole motion and its time.
"""
from __future__ import annotations

import queue
import threading
import time as _time

import numpy as np

from . import kinematics
from .analysis import ActuatorMotion
from .backend import backend_module
from .errors import Pp3rssError, UnreachableError, recounted, relocated
from .io import (CHUNK_ROWS, FORCE_COLUMNS, JOINT_COLUMNS, JOINT_DDOT_COLUMNS,
                 JOINT_DOT_COLUMNS, TableWriter, actuator_block, actuator_columns, iter_motion)
from .pieces import ahead
from .rig import check
from .rig.feasibility import evaluate_motion
from .trapezoid import Trapezoid
from .trajectory import Motion


def _relocate(exc, offset, n=None, pulled=None, p=None):
    """The same error with chunk-local sample numbers shifted by ``offset``
    (:func:`pp3rss.errors.relocated`).  An :class:`~pp3rss.errors.UnreachableError` with the
    piece's source ``pulled`` (:class:`_Pulled`) and the robot parameters ``p``: its "and k
    more" counts the unreachable samples of the whole motion (the rest read and tested for
    reach only), whatever the pieces.  Otherwise, for a piece of ``n`` samples whose bad samples
    reach its last one, the message says that the samples after it were not checked."""
    new = relocated(exc, offset)
    samples = getattr(exc, "samples", None)
    if isinstance(exc, UnreachableError) and pulled is not None and samples is not None \
            and np.size(samples):
        extra, complete = pulled.unreachable_after(p, offset + n)
        return recounted(new, len(samples) + extra, complete)
    if n is not None and samples is not None and np.size(samples) \
            and int(np.max(np.asarray(samples)[:, 0])) == n - 1:
        new.args = (f"{new.args[0]} (samples after {offset + n - 1} not checked yet)",)
    return new


class _Pulled:
    """An iterator of motion pieces that keeps each piece pulled (with the sample number of its
    first row) until the consumer is past it (:meth:`passed`), so that after an error in one
    piece the rest of the motion, pulled ahead or not, can still be tested
    (:meth:`unreachable_after`)."""

    def __init__(self, pieces):
        from collections import deque
        self._it, self._kept, self._n = iter(pieces), deque(), 0

    def __iter__(self):
        return self

    def __next__(self):
        m = next(self._it)
        self._kept.append((self._n, m))
        self._n += m.t.size
        return m

    def passed(self, offset):
        """The consumer is at sample ``offset``: forget the pieces before it."""
        while self._kept and self._kept[0][0] < offset:
            self._kept.popleft()

    def unreachable_after(self, p, start):
        """(number of unreachable samples from sample ``start`` on, True if the whole rest was
        read): the inverse kinematics' reach test (|E3| <= sqrt(E1^2 + E2^2), eq. 8) of every
        piece from ``start``; a read error ends the count (False)."""
        def bad(m):
            E1, E2, E3 = kinematics.ik_coefficients(p, m.pose)
            with np.errstate(invalid="ignore", divide="ignore"):
                c = E3 / np.hypot(E1, E2)
            return int((~(np.abs(c) <= 1.0)).any(axis=-1).sum())
        count = sum(bad(m) for k, m in self._kept if k >= start)
        try:
            for m in self._it:
                count += bad(m)
        except Pp3rssError:
            return count, False
        return count, True


def pieces_of(source, rows=CHUNK_ROWS, check=True):
    """Consecutive :class:`Motion` pieces of a motion file (path, ``-``) or of a Motion."""
    if isinstance(source, Motion):
        n = source.t.size
        for j in range(0, n, rows):
            s = slice(j, j + rows)
            yield Motion(source.t[s], source.pose[s], source.pose_dot[s], source.pose_ddot[s],
                         name=source.name, source=source.source)
        return
    yield from iter_motion(source, rows=rows, check=check)


def actuators_of(robot, m, theta_ref=None, measures=False) -> ActuatorMotion:
    """Actuator positions, rates, accelerations and forces along a motion (piece) ``m``:
    :func:`pp3rss.analysis.actuator_motion` (one compiled kernel for q with theta_i continuous
    in time, the first sample's theta_i nearest to ``theta_ref`` (3,) [rad] (the previous
    piece's last), q-dot, q-ddot and Q; reach and singularity checked, located errors; with
    ``measures`` the kernel's singularity measures and reach margins too)."""
    from .analysis import actuator_motion
    return actuator_motion(robot, m, theta_ref=theta_ref, measures=measures)


def iter_actuators(robot, pieces, measures=False, workers=None):
    """(motion piece, :class:`ActuatorMotion` piece) for consecutive motion pieces; errors
    name the sample by its index in the whole motion.  The pieces are computed ``workers`` at
    a time (default :func:`pp3rss.pieces.workers`: the CPUs this process may use; the kernel
    releases the GIL), theta_i made continuous across them in order."""
    from .rotation import wrap_near
    offset, theta_ref = 0, None
    pulled = _Pulled(pieces)
    for m, result in ahead(pulled, lambda m: actuators_of(robot, m, None, measures), workers):
        pulled.passed(offset)
        try:
            act = result()
        except Pp3rssError as exc:
            raise _relocate(exc, offset, m.t.size, pulled, robot.params) from None
        if theta_ref is not None:
            # the piece is continuous already: shift it by the whole turns that make its first
            # sample the one nearest the previous piece's last (what continuous_angles(q,
            # theta_ref) adds to a sequence without jumps)
            th = act.q[:, 3:6]
            th += wrap_near(th[0], theta_ref) - th[0]
        theta_ref = act.q[-1, 3:6].copy()
        offset += m.t.size
        yield m, act


#: pieces that :func:`_prefetch` reads ahead at most: enough for the reader to go on while
#: numba loads the kernels at start-up (its time: docs/performance.md); 32 pieces of 8,192
#: motion samples are 40 MB, a bound that does not grow with the file
PREFETCH = 32


def _prefetch(iterable, depth=PREFETCH):
    """Iterate ``iterable`` in a background thread, at most ``depth`` items ahead (so that
    reading and parsing overlap the loading of the kernels and the computation on this
    chunk; pyarrow and numba's kernels release the GIL).  Exceptions of the iterable are
    raised here, in order.

    The thread ends when the consumer goes away (the generator closed, e.g. by ``break``, or
    collected): closing sets a stop event and empties the queue, and every put to the queue
    (items, the end marker and the exception alike) waits at most 0.1 s at a time and gives
    up once the stop event is set.  Closing waits up to 1 s for the thread to end (it may take
    longer only if the iterable itself is blocked in a read: the thread ends after it)."""
    q = queue.Queue(maxsize=depth)
    stop = threading.Event()
    done = object()

    def put(entry):
        """Put ``entry``; False if the consumer stopped first."""
        while not stop.is_set():
            try:
                q.put(entry, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def run():
        try:
            for item in iterable:
                if not put((True, item)):
                    return
            put((True, done))
        except BaseException as exc:        # re-raised in the consumer
            put((False, exc))

    th = threading.Thread(target=run, name="pp3rss-prefetch", daemon=True)
    th.start()
    try:
        while True:
            ok, item = q.get()
            if not ok:
                raise item
            if item is done:
                return
            yield item
    finally:
        stop.set()
        try:                # wake a producer blocked in a put to the full queue
            while True:
                q.get_nowait()
        except queue.Empty:
            pass
        th.join(timeout=1.0)


def _warm_up(robot, work=None):
    """Load the compiled kernels the chunks use in the background while the first chunk is
    read: ``work()`` (default :func:`pp3rss.fast.joint_motion` of two samples at home; errors
    are left to the real call, which reports them)."""
    def joint_motion():
        fast = backend_module(robot.backend)
        if fast is not None:
            h = np.tile(np.asarray(robot.home, dtype=float), (2, 1))
            fast.joint_motion(robot.params, h, np.zeros((2, 6)), np.zeros((2, 6)),
                              tol=robot.singularity_tol, check=False)

    def run():
        try:
            (work or joint_motion)()
        except Exception:       # the real call reports any problem
            pass
    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


class _BackgroundWriter:
    """Feed blocks to a :class:`~pp3rss.io.TableWriter` from a thread (at most ``depth``
    blocks waiting, so memory stays bounded); an error of the writer is raised in the caller
    at the next :meth:`put` or at :meth:`close`."""

    def __init__(self, writer, depth=2):
        self.writer, self.q, self.error = writer, queue.Queue(maxsize=depth), None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while True:
            block = self.q.get()
            if block is None:
                return
            if self.error is None:
                try:
                    self.writer.write(block)
                except BaseException as exc:     # re-raised in the caller
                    self.error = exc

    def put(self, block):
        if self.error is not None:
            raise self.error
        self.q.put(block)

    def close(self):
        self.q.put(None)
        self.thread.join()
        if self.error is not None:
            raise self.error


def _stream(out, columns, blocks):
    """Write the row blocks (n, len(columns)) of the iterable ``blocks`` to ``out`` through a
    background writer (atomic: the file appears only if every block is written).  Returns the
    number of rows."""
    n = 0
    with TableWriter(out, columns) as w:
        bg = _BackgroundWriter(w)
        try:
            for block in blocks:
                bg.put(block)
                n += block.shape[0]
        except BaseException:
            try:
                bg.close()
            except BaseException:     # the first error is the one to report
                pass
            raise
        bg.close()
    return n


def dynamics_file(robot, motion, out, rows=CHUNK_ROWS, sizing=None):
    """Inverse dynamics of a motion file into an actuator file, chunk by chunk.

    motion : motion file path (``-`` standard input) or a :class:`Motion`; out : actuator file
    (``-`` standard output; ``.parquet`` for Parquet), with the motor columns of the driven
    actuators when the robot has drives (:func:`pp3rss.io.actuator_columns`).  The output
    appears only if the whole motion succeeds (atomic; on standard output the rows of the
    chunks before a failing one have already been sent).  ``sizing`` : an optional
    :class:`SizingAccumulator` fed with every chunk.  Returns dict(samples, duration [s],
    wall [s]).
    """
    wall = _time.perf_counter()
    _warm_up(robot)
    span = [None, None]
    p = robot.params

    def blocks():
        for m, act in iter_actuators(robot, _prefetch(pieces_of(motion, rows)),
                                     measures=sizing is not None):
            if sizing is not None:
                sizing.update(robot, m, act)
            span[0] = act.t[0] if span[0] is None else span[0]
            span[1] = act.t[-1]
            yield actuator_block(act.t, act.q, act.qdot, act.qddot, act.Q, p)

    n = _stream(out, actuator_columns(p), blocks())
    return {"samples": n, "duration": float(span[1] - span[0]),
            "wall": _time.perf_counter() - wall}


def joints_file(robot, motion, out, branches=None, rows=CHUNK_ROWS):
    """Inverse kinematics of a motion file into a joint file (t, q, q-dot, q-ddot: the
    actuator-file columns without forces), chunk by chunk, theta_i continuous across chunks.

    motion : motion file path (``-`` standard input) or a :class:`Motion`; out : joint file
    (``-`` standard output, ``.parquet`` for Parquet); branches : working mode (3,) (default
    the robot's: the compiled kernel; another mode goes through the numpy reference).  Memory
    is that of a few chunks; the output appears only if the whole motion succeeds (atomic).
    Returns dict(samples, duration [s], wall [s]).
    """
    from .analysis import joint_motion
    wall = _time.perf_counter()
    own = branches is None or np.array_equal(np.asarray(branches, float), robot.params.branches)
    if own:
        _warm_up(robot)
    span = [None, None]

    def blocks():
        offset, theta_ref = 0, None
        pulled = _Pulled(_prefetch(pieces_of(motion, rows)))
        for m in pulled:
            pulled.passed(offset)
            try:
                q, qd, qdd = joint_motion(robot, m, branches=branches, theta_ref=theta_ref)
            except Pp3rssError as exc:
                raise _relocate(exc, offset, m.t.size, pulled, robot.params) from None
            theta_ref = q[-1, 3:6]
            offset += m.t.size
            span[0] = m.t[0] if span[0] is None else span[0]
            span[1] = m.t[-1]
            yield np.column_stack([m.t, q, qd, qdd])

    n = _stream(out, ["t"] + JOINT_COLUMNS + JOINT_DOT_COLUMNS + JOINT_DDOT_COLUMNS, blocks())
    return {"samples": n, "duration": float(span[1] - span[0]),
            "wall": _time.perf_counter() - wall}


def poses_file(robot, joints, out, guess=None, branches=None, rows=CHUNK_ROWS):
    """Forward kinematics of a joint file into a motion file, chunk by chunk.

    joints : joint file path (``-`` standard input; t, q_x .. theta3 and optionally the rate
    columns, as ``pp3rss ik`` writes them); out : motion file (``-``, ``.parquet``); guess :
    pose near the first sample (default: home with the yaw read from its theta_i); branches :
    working mode.  Each sample starts Newton from the extrapolation of the two before, across
    chunks too (:meth:`pp3rss.robot.Robot.forward_kinematics_trajectory`); the Euler-angle
    rates come from the joint rates (:meth:`~pp3rss.robot.Robot.task_rates`).  A file
    without rate columns is read whole (the rates are then finite differences of the poses,
    :func:`pp3rss.analysis.motion_from_joints`); with them memory is that of a few chunks.
    The output appears only if every sample succeeds (atomic).  Returns dict(samples,
    duration [s], wall [s]).
    """
    from .analysis import motion_from_joints
    from .io import MOTION_COLUMNS, iter_joints
    wall = _time.perf_counter()
    robot = robot.in_mode(branches)             # once, not per chunk
    label = "<stdin>" if str(joints) == "-" else str(joints)
    span = [None, None]
    it = iter_joints(joints, rows)
    first = next(it)
    if first["qdot"] is None or first["qddot"] is None:
        parts = [first] + list(it)         # finite differences need the whole motion
        d = {k: None if first[k] is None else np.concatenate([c[k] for c in parts])
             for k in first}
        m = motion_from_joints(robot, d["t"], d["q"], d["qdot"], d["qddot"], guess=guess,
                               source=label)
        pieces = iter([m])
    else:
        def chunks():
            yield first
            yield from it

        def solve():
            offset, g = 0, guess
            for d in _prefetch(chunks()):
                try:
                    m = motion_from_joints(robot, d["t"], d["q"], d["qdot"], d["qddot"],
                                           guess=g, source=label)
                except Pp3rssError as exc:
                    raise _relocate(exc, offset, d["t"].size) from None
                offset += m.t.size
                # the next chunk's first sample starts from the extrapolation of the last two
                g = m.pose[-1] if m.t.size < 2 else 2.0 * m.pose[-1] - m.pose[-2]
                yield m
        pieces = solve()

    def blocks():
        for m in pieces:
            span[0] = m.t[0] if span[0] is None else span[0]
            span[1] = m.t[-1]
            yield np.column_stack([m.t, m.pose, m.pose_dot, m.pose_ddot])

    n = _stream(out, MOTION_COLUMNS, blocks())
    return {"samples": n, "duration": float(span[1] - span[0]),
            "wall": _time.perf_counter() - wall}


# --- sizing -------------------------------------------------------------------------------------

class SizingAccumulator:
    """Sizing figures of a motion fed in consecutive pieces (:meth:`update`), read by
    :meth:`result`.

    Per actuator: peak |Q|, RMS Q = sqrt(int Q^2 dt / T) (trapezoidal rule in time), peak
    |q-dot|, peak |Q q-dot|; along the motion: the smallest singularity measures
    (:func:`pp3rss.kinematics.singularity_measures`: |n_i . (e3 x u_i)| per leg, |det W| / b^3,
    |cos pitch|), the largest condition number of W^-1 diag(k_i), and the smallest reach margin
    per leg [m] (:func:`pp3rss.kinematics.leg_reach`: how far l is from the end of the range
    of |B_i - A_i|), each with the time where it occurs.  For a robot with drives also the motor
    figures (:class:`pp3rss.drives.MotorSizing`) of its driven actuators.
    """

    def __init__(self, params=None):
        from .drives import MotorSizing, has_drives
        self.motors = MotorSizing(params) if params is not None and has_drives(params) else None
        self.n = 0
        self.peak = np.zeros(6)
        self.peak_speed = np.zeros(6)
        self.peak_power = np.zeros(6)
        self.sq = Trapezoid(6)                  # int Q^2 dt
        self.first = self.last = None          # (t, Q) of the first sample, t of the last
        self.mins = {}                          # key -> (value, t)

    def _min(self, key, values, t, largest=False):
        """Track the minimum (or maximum) of values (n,) over the motion, with its time."""
        k = int(np.argmax(values) if largest else np.argmin(values))
        v = float(values[k])
        old = self.mins.get(key)
        if old is None or (v > old[0] if largest else v < old[0]):
            self.mins[key] = (v, float(t[k]))

    def update(self, robot, m, act):
        t, Q = act.t, act.Q
        self.peak = np.maximum(self.peak, np.abs(Q).max(axis=0))
        self.peak_speed = np.maximum(self.peak_speed, np.abs(act.qdot).max(axis=0))
        self.peak_power = np.maximum(self.peak_power, np.abs(Q * act.qdot).max(axis=0))
        self.sq.add(t, Q * Q)        # the interval from the previous piece's last sample too
        if self.first is None:
            self.first = (float(t[0]), Q[0].copy())
        self.last = float(t[-1])
        self.n += t.size
        if self.motors is not None:
            from .drives import motor_speed, motor_torque
            p = robot.params
            self.motors.update(t, motor_speed(p, act.qdot),
                               motor_torque(p, act.qdot, act.qddot, Q))
        meas = act.measures         # the compiled kernel's, or the numpy reference's
        if meas is None:
            meas = kinematics.singularity_measures(robot.params, m.pose, act.q)
            meas["reach"] = kinematics.leg_reach(robot.params, m.pose)["margin"]
        for i in range(3):
            self._min(f"type1 {i + 1}", np.abs(meas["type1"][:, i]), t)
        self._min("type2", np.abs(meas["type2"]), t)
        self._min("euler", np.abs(meas["euler"]), t)
        self._min("cond", meas["cond"], t, largest=True)
        reach = meas["reach"]
        for i in range(3):
            self._min(f"reach {i + 1}", reach[:, i], t)

    def result(self):
        """dict: samples, duration [s]; peak, rms {F_x..tau3} [N, N m]; peak_speed {q_x ..
        theta3} [m/s, rad/s]; peak_power {q_x .. theta3} [W]; margins {type1: {leg i: {min,
        t}}, type2: {min, t}, euler: {min, t}, cond: {max, t}, reach: {leg i: {min [m], t}}};
        with drives motor {"actuators": {q_x ..: {peak_torque, ...}}, "total": {...}}
        (:meth:`pp3rss.drives.MotorSizing.result`)."""
        if self.n == 0:
            raise Pp3rssError("sizing of an empty motion")
        T = self.last - self.first[0]
        rms = np.sqrt(self.sq.integral / T) if self.n > 1 else np.abs(self.first[1])
        f = lambda v: {k: float(x) for k, x in zip(FORCE_COLUMNS, v)}      # noqa: E731
        a = lambda v: {k: float(x) for k, x in zip(JOINT_COLUMNS, v)}      # noqa: E731
        mn = lambda key, word="min": {word: self.mins[key][0], "t": self.mins[key][1]}  # noqa
        out = {"samples": self.n, "duration": T,
               "peak": f(self.peak), "rms": f(rms), "peak_speed": a(self.peak_speed),
               "peak_power": a(self.peak_power),
               "margins": {"type1": {f"leg {i}": mn(f"type1 {i}") for i in (1, 2, 3)},
                           "type2": mn("type2"), "euler": mn("euler"),
                           "cond": mn("cond", "max"),
                           "reach": {f"leg {i}": mn(f"reach {i}") for i in (1, 2, 3)}}}
        if self.motors is not None:
            out["motor"] = self.motors.result()
        return out


def sizing_of(robot, motion, rows=CHUNK_ROWS):
    """Sizing figures (:meth:`SizingAccumulator.result`) of a motion file or Motion, in
    chunks (bounded memory)."""
    acc = SizingAccumulator(robot.params)
    if isinstance(motion, Motion):      # in memory: nothing to read while the kernels load
        pieces, workers = pieces_of(motion, rows), (1 if motion.t.size <= rows else None)
    else:
        _warm_up(robot)
        pieces, workers = _prefetch(pieces_of(motion, rows)), None
    for m, act in iter_actuators(robot, pieces, measures=True, workers=workers):
        acc.update(robot, m, act)
    return acc.result()


def check_file(robot, motion, rows=CHUNK_ROWS, forces=None):
    """The feasibility (:func:`pp3rss.rig.check`, a :class:`~pp3rss.rig.CheckResult`) of a
    motion file (path, ``-``) or Motion for a robot with limits, in chunks (bounded memory):
    the file is read in a background thread while the kernels of the predicate load and the
    previous chunk is checked.  ``forces``: given actuator forces to check instead of the
    inverse dynamics (:class:`pp3rss.rig.feasibility.GivenForces`, e.g. of
    :func:`pp3rss.io.read_actuators`)."""

    def kernels():                      # every kernel check uses, on two samples at home
        h = np.tile(np.asarray(robot.home, dtype=float), (2, 1))
        evaluate_motion(robot, Motion(np.array([0.0, 1.0]), h, np.zeros((2, 6)),
                                       np.zeros((2, 6))))
    _warm_up(robot, kernels)
    return check(robot, _prefetch(pieces_of(motion, rows)), forces=forces)


def sizing_table(name, s):
    """Readable text table of one motion's sizing figures (:func:`sizing_of`)."""
    head = ["F_x/q_x", "F_y/q_y", "F_z/q_z", "tau1/th1", "tau2/th2", "tau3/th3"]
    lines = [f"{name}: {s['samples']} samples, {s['duration']:.6g} s",
             f"  {'':24s}" + "".join(f"{h:>12s}" for h in head)]
    for key, label in (("peak", "peak |Q| [N, N m]"), ("rms", "RMS Q [N, N m]"),
                       ("peak_speed", "peak |q-dot| [m/s, rad/s]"),
                       ("peak_power", "peak |Q q-dot| [W]")):
        lines.append(f"  {label:24s}" + "".join(f"{v:12.5g}" for v in s[key].values()))
    g = s["margins"]
    lines.append("  margins along the motion (smallest, at time t):")
    lines.append("    reach [m]          " + "  ".join(
        f"{k} {v['min']:.4g} (t = {v['t']:.6g} s)" for k, v in g["reach"].items()))
    lines.append("    |n_i.(e3 x u_i)|   " + "  ".join(
        f"{k} {v['min']:.4g} (t = {v['t']:.6g} s)" for k, v in g["type1"].items()))
    lines.append(f"    |det W|/b^3 {g['type2']['min']:.4g} (t = {g['type2']['t']:.6g} s), "
                 f"|cos pitch| {g['euler']['min']:.4g} (t = {g['euler']['t']:.6g} s), "
                 f"largest cond(W^-1 diag(k_i)) {g['cond']['max']:.4g} "
                 f"(t = {g['cond']['t']:.6g} s)")
    if "motor" in s:
        from .drives import sizing_table as motor_table
        lines.append(motor_table(s["motor"]))
    return "\n".join(lines)


# --- joint loads -----------------------------------------------------------------------------------

def loads_file(robot, motion, out=None, rows=CHUNK_ROWS):
    """Joint loads (:mod:`pp3rss.loads`) of a motion file (path, ``-``) or Motion, chunk by
    chunk: written to ``out`` (a joint-loads file, columns :data:`pp3rss.loads.COLUMNS`; ``-``
    standard output, ``.parquet`` Parquet; atomic) when given, and summed into the peaks and
    RMS per item.  The pieces are computed :func:`pp3rss.pieces.workers` at a time (the kernel
    releases the GIL); errors name the sample by its index in the whole motion and its time.  Returns the
    summary (:meth:`pp3rss.loads.LoadsAccumulator.result`) with ``wall`` [s] and ``duration``
    [s]."""
    from . import loads
    wall = _time.perf_counter()

    def kernels():                      # the loads kernel, on two samples at home
        h = np.tile(np.asarray(robot.home, dtype=float), (2, 1))
        loads.joint_loads(robot, Motion(np.array([0.0, 1.0]), h, np.zeros((2, 6)),
                                        np.zeros((2, 6))))
    _warm_up(robot, kernels)
    acc = loads.LoadsAccumulator()
    span = [None, None]

    def blocks():
        offset = 0
        pulled = _Pulled(_prefetch(pieces_of(motion, rows)))
        for m, result in ahead(pulled, lambda m: loads.joint_loads(robot, m)):
            pulled.passed(offset)
            try:
                values, _ = result()
            except Pp3rssError as exc:
                raise _relocate(exc, offset, m.t.size, pulled, robot.params) from None
            offset += m.t.size
            acc.update(m.t, values)
            span[0] = m.t[0] if span[0] is None else span[0]
            span[1] = m.t[-1]
            yield np.concatenate([m.t[:, None], values], axis=1)

    if out is None:
        for _ in blocks():
            pass
    else:
        _stream(out, loads.COLUMNS, blocks())
    if acc.n == 0:
        raise Pp3rssError("joint loads of an empty motion")
    res = acc.result()
    res["duration"] = float(span[1] - span[0])
    res["wall"] = _time.perf_counter() - wall
    return res
