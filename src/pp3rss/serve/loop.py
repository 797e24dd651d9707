"""The fixed-rate live loop: ``read -> update -> write`` once per tick (:class:`Server`).

Every tick k (time t_k = k / rate on the monotonic clock from the start):

1. **read**: the control port's datagrams (start, stop, e-stop; anything else refused and
   counted) and the telemetry (:mod:`pp3rss.serve.telemetry`: the newest valid packet; while
   the loop waits for the tick it reads each datagram as it arrives and stamps it with the
   loop's clock, and the latency from that stamp to the send of the first set-point that uses
   the packet is measured);
2. **update**: the state machine (:data:`TRANSITIONS`); the desired platform state of the state
   (the online classical washout, :class:`pp3rss.cueing.online.OnlineClassical`, blended with
   the fade gain; or a ramp; or a stop); the **safety layer**: the causal limiter
   (:class:`pp3rss.cueing.limiter.MotionLimiter`, ``step`` from the platform's own state), then
   an independent check of the set-point and of the state it leads to (:meth:`Server._check`)
   that replaces the limiter's acceleration by a straight-line stop if it fails;
3. **write**: q, q_dot, q_ddot by the inverse kinematics and rates, Q by the inverse dynamics
   (compiled, at the set-point's state), the 268-byte datagram; the log row to a queue.

States and transitions (robot-model.md, "Live loop"):

    ==========  =======================================  =====================================
    state       desired motion                           leaves for
    ==========  =======================================  =====================================
    parked      hold the park pose at rest               starting (start), e-stop
    starting    a rest-to-rest ramp to home              running (at home), stopping, e-stop
    running     home + g (cue - home), g fading in to 1  fading (stale/refused), stopping, e-stop
    fading      the same with g fading out to 0          running (fresh for serve.resume)
    stopping    a rest-to-rest ramp to the park pose     parked (there; exit after a signal)
    e-stop      stop at once (-v / dt through the limiter)   starting (start)
    ==========  =======================================  =====================================

The platform's state (pose, Euler-angle rates) is the loop's own: each tick's acceleration a_k
is constant until the next tick, pose_{k+1} = pose_k + v_k dt + a_k dt^2 / 2, v_{k+1} = v_k +
a_k dt, so q_dot and q_ddot of consecutive set-points are the derivatives of q.  A tick that
starts more than one period late is sent with its own time and flag bit 3, and the ticks
missed meanwhile are skipped (the state is carried on over them: per DOF the last set-point's
acceleration while it brakes that DOF to rest, its velocity otherwise, :meth:`Server._carry`):
late work is never queued.

Ramps and fades go through the limiter too.  Unlimited yaw: the home and park poses are reached
at the 2 pi-equivalent yaw nearest to the platform's (the same physical pose; theta_i continue).
"""
from __future__ import annotations

import collections
import math
import os
import queue
import signal
import socket
import threading
import time

import numpy as np

from ..errors import Pp3rssError
from ..names import ACTUATORS, DOF_NAMES, FORCES
from . import protocol as P

TAU = 2.0 * math.pi

#: the transitions: (state, event) -> new state; events not listed leave the state as it is
TRANSITIONS = {
    (P.PARKED, "start"): P.STARTING, (P.ESTOP, "start"): P.STARTING,
    (P.STOPPING, "start"): P.STARTING,
    (P.STARTING, "arrived"): P.RUNNING, (P.STOPPING, "arrived"): P.PARKED,
    (P.RUNNING, "stale"): P.FADING, (P.FADING, "fresh"): P.RUNNING,
    **{(s, "stop"): P.STOPPING for s in (P.STARTING, P.RUNNING, P.FADING)},
    **{(s, "e-stop"): P.ESTOP for s in range(6)},
}

#: the limits the loop needs: (actuator record, key) -> name in the error
NEEDED = [(a, k) for a in ("q_x", "q_y", "q_z") for k in ("stroke", "speed", "accel")] + \
         [("theta", "speed"), ("theta", "accel")]


def missing_limits(robot):
    """The limits the loop needs that the robot file lacks: ["[limits.q_x] stroke", ...]."""
    out = []
    for act, key in NEEDED:
        rec = robot.params.limits.actuator(act if act != "theta" else "theta1")
        if rec is None or rec[key] is None:
            out.append(f"[limits.{act}] {key}")
    return out


def ramp_plan(t_rem, pose, pose_dot, accel, target):
    """The accelerations (m, 6) of every remaining sample of the rest-to-rest move of
    :func:`pp3rss.cueing.rest.homing_accel` (its velocity plan, whole: homing_accel is its first
    row), so that a ramp is planned once and followed while the limiter leaves it alone.
    t_rem (m + 1,) the sample times from now to the end [s]."""
    t_rem = np.asarray(t_rem, dtype=float)
    dt = np.diff(t_rem)
    if dt.size <= 1:
        return (-pose_dot / dt[0])[None]
    T = t_rem[-1] - t_rem[0]
    s = ((t_rem - t_rem[0]) / T)[:, None]
    base = pose_dot * (1 - s) ** 3 * (1 + 3 * s) + accel * T * s * (1 - s) ** 3
    bump = 30.0 * s ** 2 * (1 - s) ** 2 / T

    def trap(v):
        return np.sum(0.5 * (v[1:] + v[:-1]) * dt[:, None], axis=0)
    c = (np.asarray(target) - pose - trap(base)) / trap(bump)
    V = base + c * bump
    return np.diff(V, axis=0) / dt[:, None]


def smoothstep(s):
    """(g, dg/ds, d2g/ds2) of the quintic 10 s^3 - 15 s^4 + 6 s^5 (0 and 1 with zero slopes and
    curvatures at the ends)."""
    return (s * s * s * (10.0 - 15.0 * s + 6.0 * s * s), 30.0 * s * s * (1.0 - s) ** 2,
            60.0 * s * (1.0 - s) * (1.0 - 2.0 * s))


LOG_COLUMNS = (["t"] + list(ACTUATORS) + [f"{a}_dot" for a in ACTUATORS]
               + [f"{a}_ddot" for a in ACTUATORS] + list(FORCES)
               + ["state", "flags", "seq"] + list(DOF_NAMES)
               + ["f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z", "fade",
                  "compute_us", "late_us"])
#: the extra log columns of a simulated rig (--plant): the plant's joint coordinates
PLANT_COLUMNS = [f"plant_{a}" for a in ACTUATORS]


class _Log:
    """Rows handed in blocks of at most a second (``rows`` rows, or one second of tick time
    when ticks were skipped) to a writer thread, which writes, flushes and fsyncs each block as
    it comes, so that a crash (even SIGKILL) loses at most the block in hand.

    CSV (any other suffix) is written to ``path`` directly.  Parquet (``.parquet``) keeps its
    row index in a footer written only at the end, so a crashed Parquet file could not be read
    at all: the blocks go to ``path + ".partial"`` as an Arrow IPC stream (one record batch per
    block; a stream cut short is readable up to its last whole batch), which :meth:`close`
    converts to ``path`` (written atomically) and removes.  :func:`read_log` reads all three.
    """

    def __init__(self, path, rows, columns=LOG_COLUMNS, seconds=1.0):
        self.path = str(path)
        self.columns = list(columns)
        self.rows = max(1, int(rows))
        self.seconds = float(seconds)
        self.block = np.empty((self.rows, len(self.columns)))
        self.n = 0
        self.t0 = None
        self.q = queue.Queue()
        self.error = None
        self.parquet = self.path.endswith(".parquet")
        self.partial = self.path + ".partial" if self.parquet else None
        self._open()
        self.thread = threading.Thread(target=self._run, name="pp3rss-serve-log", daemon=True)
        self.thread.start()

    def _open(self):
        try:
            if self.parquet:
                import pyarrow as pa
                self.schema = pa.schema([(c, pa.float64()) for c in self.columns])
                self.fh = open(self.partial, "wb")
                self.writer = pa.ipc.new_stream(self.fh, self.schema)
            else:
                self.fh = open(self.path, "w", newline="")
                self.fh.write(",".join(self.columns) + "\n")
            self._sync()
        except OSError as exc:
            raise Pp3rssError(f"--log {self.path}: cannot write ({exc.strerror or exc})") \
                from None

    def _sync(self):
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def add(self, row):
        """One tick's row (its time [s] first)."""
        if self.n == 0:
            self.t0 = row[0]
        self.block[self.n] = row
        self.n += 1
        if self.n == self.rows or row[0] - self.t0 >= self.seconds:
            self.q.put(self.block[:self.n])
            self.block = np.empty_like(self.block)
            self.n = 0

    def _run(self):
        while True:
            block = self.q.get()
            if block is None:
                return
            try:
                if self.parquet:
                    import pyarrow as pa
                    self.writer.write_batch(pa.RecordBatch.from_arrays(
                        [pa.array(block[:, j]) for j in range(block.shape[1])],
                        schema=self.schema))
                else:
                    np.savetxt(self.fh, block, delimiter=",", fmt="%.17g")
                self._sync()
            except (OSError, ValueError) as exc:
                self.error = str(exc)

    def close(self):
        if self.n:
            self.q.put(self.block[:self.n].copy())
            self.n = 0
        self.q.put(None)
        self.thread.join()
        if self.parquet:
            self.writer.close()
        self.fh.close()
        if self.error:
            raise Pp3rssError(f"--log {self.path}: {self.error}")
        if self.parquet:
            import pyarrow.parquet as pq
            from ..io import atomic_write
            try:
                with atomic_write(self.path, "wb") as fh:
                    pq.write_table(_read_stream(self.partial), fh)
                os.remove(self.partial)
            except OSError as exc:
                raise Pp3rssError(f"--log {self.path}: cannot write ({exc.strerror or exc}); "
                                  f"the rows are in {self.partial}") from None


def _read_stream(path):
    """The whole batches of an Arrow IPC stream (a pyarrow Table), up to where it was cut."""
    import pyarrow as pa
    batches = []
    with pa.OSFile(str(path), "rb") as fh:
        reader = pa.ipc.open_stream(fh)
        schema = reader.schema
        try:
            for b in reader:
                batches.append(b)
        except (pa.ArrowInvalid, OSError):
            pass                             # cut short (a crash): the whole batches before
    return pa.Table.from_batches(batches, schema=schema)


def read_log(path):
    """A tick log of ``serve --log`` as {column: (n,) float64 array}: CSV, Parquet, or the
    partial Arrow stream (``FILE.parquet.partial``) a crashed Parquet log leaves."""
    path = str(path)
    if path.endswith(".csv") or not (path.endswith(".parquet") or path.endswith(".partial")):
        with open(path) as fh:
            cols = fh.readline().strip().split(",")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        data = data.reshape(-1, len(cols))
        return {c: data[:, j] for j, c in enumerate(cols)}
    if path.endswith(".partial"):
        tab = _read_stream(path)
    else:
        import pyarrow.parquet as pq
        tab = pq.read_table(path)
    return {c: tab.column(c).to_numpy() for c in tab.column_names}


class Server:
    """The live loop of :mod:`pp3rss.serve` for ``robot``.

    cue_cfg, serve_cfg : the configurations (:func:`pp3rss.serve.config.load`); telemetry : an
    :class:`~pp3rss.serve.telemetry.OutSimInput` or :class:`~pp3rss.serve.telemetry.ReplayInput`;
    setpoints : (host, port) of the receiver; control : (host, port) to listen on, or None;
    start : start at once (as a start command at t = 0); duration : stop (as a signal) after
    this many seconds [s] (None: run until a signal); log : path of the tick log (CSV or
    .parquet) or None; clock : the monotonic clock [s] (default time.perf_counter); plant : a
    :class:`~pp3rss.Robot` to close the loop on (a simulated rig: each tick it advances to the
    tick's time under the force held since the previous one, then ``controller``, "ctc" or
    "pd", tracks the set-point's q, q_dot, q_ddot: :class:`pp3rss.control.track.ClosedLoop`,
    the closed loop of ``pp3rss track``), or None; text : the destination of the DIY
    controllers' text output (:func:`pp3rss.serve.text.parse_destination`), its template
    ``serve.text``, or None.
    """

    def __init__(self, robot, cue_cfg, serve_cfg, telemetry, setpoints, control=None,
                 start=False, duration=None, log=None, clock=time.perf_counter,
                 messages=None, plant=None, controller="ctc", text=None):
        missing = missing_limits(robot)
        if missing:
            raise Pp3rssError(f"{robot.params.source}: serve needs the limits "
                              f"{', '.join(missing)} (missing from the robot file)")
        from ..cueing.online import OnlineClassical
        from ..cueing.pipeline import make_limiter
        from ..cueing.workspace import Workspace
        from ..fast import admissibility_layout as adm
        from ..fast import api
        from ..fast.layout import constants
        self.robot = robot
        self.p = robot.params
        self.cfg = serve_cfg
        self.rate = float(serve_cfg["rate"])
        self.T = 1.0 / self.rate
        self.messages = messages
        ws = Workspace.from_robot(robot, cue_cfg["workspace"])
        self.limiter = make_limiter(robot, ws, cue_cfg)
        self.cue = OnlineClassical(robot, cue_cfg, ws)
        self.home = np.asarray(robot.home, dtype=float)
        self.park = self.home.copy() if serve_cfg["park"] is None else \
            np.asarray(serve_cfg["park"], dtype=float)
        # the limits of the independent check (the contract's, not the limiter's margins)
        L = self.p.limits
        self.speed = np.full(6, np.inf)
        self.accel = np.full(6, np.inf)
        self.effort = np.full(6, np.inf)
        self.stroke = np.tile([-np.inf, np.inf], (6, 1))
        for j in range(6):
            rec = L.actuator(j)
            if rec is None:
                continue
            self.speed[j] = rec["speed"] if rec["speed"] is not None else np.inf
            self.accel[j] = rec["accel"] if rec["accel"] is not None else np.inf
            e = rec["force" if j < 3 else "torque"]
            self.effort[j] = e if e is not None else np.inf
            if j < 3 and rec["stroke"] is not None:
                self.stroke[j] = rec["stroke"]
        self.keep = self.limiter.keep
        self._lims = (self.stroke[:, 0].tolist(), self.stroke[:, 1].tolist(),
                      self.speed.tolist(), self.accel.tolist(), self.effort.tolist())
        # compiled kernels, called with preallocated buffers (no allocation on the hot path
        # beyond numpy's small temporaries)
        self._cst = constants(self.p)
        self._tol = float(robot.singularity_tol)
        self._bf = api.kernels.batch_full
        # rows: the set-point (p, v, a), the next state (p1, v1, a), and (p1, v1, v1), (p1, v1, 0)
        # whose Q differ by D v1 (the efforts of a straight-line stop, _check)
        self._X, self._Xd, self._Xdd = np.zeros((4, 6)), np.zeros((4, 6)), np.zeros((4, 6))
        self._Q, self._q, self._qd, self._qdd = (np.empty((4, 6)) for _ in range(4))
        self._st = np.empty(4, dtype=np.int8)
        self._meas, self._more = np.empty((4, 5)), np.empty((0, 4))
        self._adm = (api.kernels.admissibility, adm.constants(self.p), adm.columns(self.p))
        K = self._adm[2].shape[0]
        self._am = tuple(np.empty((2, K)) for _ in range(3)) + (
            np.empty((2, 3), dtype=np.bool_), np.empty((2, 6)), np.empty((2, 3)), np.empty(2),
            np.empty(2))
        self._am1 = tuple(np.empty((1,) + x.shape[1:], dtype=x.dtype) for x in
                          (np.empty((2, K)),) * 3 + (np.empty((2, 3), dtype=np.bool_),
                                                     np.empty((2, 6)), np.empty((2, 3)),
                                                     np.empty(2), np.empty(2)))
        self._a1 = np.zeros((2, 6))
        self._P2 = np.zeros((2, 6))
        ok, why = self._admissible(self.park[None])
        if not ok:
            raise Pp3rssError(f"serve.park {self.park.tolist()}: not an admissible pose ({why})")
        q = self._kin(self.park, np.zeros(6), np.zeros(6), self.park, np.zeros(6))
        if q is None or np.any(q[0][:3] < self.stroke[:3, 0]) or \
                np.any(q[0][:3] > self.stroke[:3, 1]):
            raise Pp3rssError(f"serve.park {self.park.tolist()}: outside the strokes")
        self.theta = q[0][3:6].copy()
        # the limiter's and the washout's compiled steps loaded (or compiled) here, not in the
        # first ticks of the fixed-rate loop (0.06 to 0.3 s each when warm, seconds on a loaded
        # machine): a ramp's step and a cue's, then both reset
        z, g = np.zeros(6), np.array([0.0, 0.0, 9.81])
        for follow in (False, True):
            self.limiter.reset(self.park, z, z)
            self.limiter.step(self.T, *((self.park, z, z) if follow else (None, None, None)),
                              a_ref=None if follow else z)
        self.cue.step(0.0, g, np.zeros(3))
        self.cue.step(self.T, g, np.zeros(3), h=self.T)
        self.cue.reset()
        # the simulated rig, starting at rest on the first set-point
        self.cl = None
        self.plant_error = None
        self.has_plant = plant is not None
        if plant is not None:
            from ..control.track import ClosedLoop
            self.cl = ClosedLoop(robot, plant, controller=controller, t0=0.0, q0=q[0].copy(),
                                 qd0=np.zeros(6))
            # a throwaway one, one control period at rest: its kernels compile (or load from
            # numba's cache) here, not in the first ticks of the fixed-rate loop
            try:
                warm = ClosedLoop(robot, plant, controller=controller, t0=0.0,
                                  q0=q[0].copy(), qd0=np.zeros(6))
                warm.control(q[0].copy(), np.zeros(6), np.zeros(6))
                warm.advance(1e-3)
            except Pp3rssError:
                pass                    # the loop's own plant reports what fails
            self.plant_source = str(plant.params.source)
            self._controller = controller
        self._e2, self._emax = np.zeros(6), np.zeros(6)
        self._nsat, self._nplant = np.zeros(6), 0
        self._plant_q = np.full(6, np.nan)
        # state
        self.tel = telemetry
        self.state = P.PARKED
        self.pos, self.vel, self.acc = self.park.copy(), np.zeros(6), np.zeros(6)
        self.s = 0.0                     # fade progress (0: no cue, 1: full cue)
        self.cue_on = False              # the filters are running
        self.yaw_offset = 0.0            # added to the cue's yaw (2 pi multiples)
        self.hk = self.home.copy()       # home at the yaw turns in use
        self.target = None               # the ramp's target and end time
        self.t_end = None
        self._plan = None                # [next tick time, dt, next row, accelerations]
        self.clean_since = None          # telemetry valid and nothing refused since then
        self.signalled = False
        self.exit = False
        self.duration = duration
        self.start_now = bool(start)
        self.posted = collections.deque()     # commands of other threads (the live page's)
        self.plant_view = None                # (pose, q) of the simulated rig, newest
        self.seq = 0
        self.k = 0
        # sockets and files: what was opened is closed again if a later one fails
        self.out = self.ctl = self.log = self.text = None
        self.dest = setpoints
        self.buf = bytearray(P.SETPOINT_SIZE)
        try:
            self.out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            if control is not None:
                from .telemetry import udp_listener
                self.ctl = udp_listener(control[0], control[1], "--control")
                self.control_address = self.ctl.getsockname()
            if log is not None:
                self.log = _Log(log, int(round(self.rate)),
                                LOG_COLUMNS + (PLANT_COLUMNS if self.cl else []))
            if text is not None:
                from .text import TextOutput, parse_template
                if serve_cfg.get("text") is None:
                    raise Pp3rssError("--text needs its template: serve.text in the --cue file "
                                      "(e.g. text = \"A<q_x:0..4095>B<q_y:0..4095>\\n\")")
                self.text_every = max(1, int(round(self.rate / serve_cfg["text_rate"])))
                self.text = TextOutput(parse_template(serve_cfg["text"], robot), text)
        except BaseException:
            self._close_sockets()
            raise
        self.clock = clock
        # statistics
        self.n = dict(ticks=0, late=0, skipped=0, limited=0, infeasible=0, braking=0,
                      overrides=0, violations=0, send_errors=0, control=0,
                      control_refused=0, limiter_errors=0, page=0)
        self._last = (q[0], np.zeros(6), np.zeros(6), q[3])
        self.binding = {}
        self.transitions = []
        self.times = {k: [] for k in ("compute", "read", "cue", "limiter", "kinematics",
                                      "write") + (("plant",) if self.cl else ())}
        self.state_time = np.zeros(6)
        self.latency = []                # [s] per packet used, arrival to its first set-point

    # --- kinematics and checks --------------------------------------------------------------

    def _kin(self, p0, v0, a0, p1, v1):
        """(q, qd, qdd, Q) at (p0, v0, a0) and (q1, qd1) at (p1, v1), theta continuous; None if
        a state is unreachable, too close to a singularity or not finite."""
        X, Xd, Xdd = self._X, self._Xd, self._Xdd
        X[0], Xd[0], Xdd[0] = p0, v0, a0
        X[1], Xd[1], Xdd[1] = p1, v1, a0
        X[2], Xd[2], Xdd[2] = p1, v1, v1
        X[3], Xd[3], Xdd[3] = p1, v1, 0.0
        if self._bf(self._cst, X, Xd, Xdd, self._tol, True, self._Q, self._st, self._q,
                    self._qd, self._qdd, self._meas, self._more):
            return None
        q, qd, qdd, Q = self._q, self._qd, self._qdd, self._Q
        ref = getattr(self, "theta", None)
        if ref is not None:
            # theta_i continuous: the 2 pi-equivalent nearest to the previous set-point's
            for r in range(2):
                for i in range(3, 6):
                    x = q[r, i]
                    q[r, i] = x + TAU * round((ref[i - 3] - x) / TAU)
                ref = q[r, 3:6]
        return (q[0].copy(), qd[0].copy(), qdd[0].copy(), Q[0].copy(), q[1].copy(), qd[1].copy(),
                Q[2] - Q[3], Q[3].copy())

    def _admissible(self, poses):
        """(ok, reason): every margin >= 0 (robot-model.md) at the poses (M, 6), M <= 2."""
        kern, cst, cols = self._adm
        M = poses.shape[0]
        X = self._a1[:M]
        X[:] = poses
        if not np.all(np.isfinite(X)):
            return False, "not finite"
        buf = self._am if M == 2 else self._am1
        kern(cst, cols, self._tol, X, X, False, *buf)
        margin = buf[0]
        if margin.min() >= 0.0:
            return True, ""
        from ..names import constraint_names
        r, j = np.unravel_index(int(np.argmin(margin)), margin.shape)
        return False, ("next pose: " if r == 0 and M == 2 else "stop pose: " if M == 2
                       else "") + " ".join(constraint_names(self.p)[j])

    def _check(self, kin, p1, v1):
        """The contract at the set-point and the state it leads to, independent of the limiter:
        '' when every limit holds, else the first violated one."""
        if kin is None:
            return "unreachable, singular or not finite"
        q, qd, qdd, Q, q1, qd1, Dv, h1 = (x.tolist() for x in kin)
        lo, hi, speed, accel, effort = self._lims
        for j in range(3):
            if not (lo[j] <= q[j] <= hi[j] and lo[j] <= q1[j] <= hi[j]):
                return "stroke"
        T_s = 0.0
        for j in range(6):
            if not (abs(qd[j]) <= speed[j] and abs(qd1[j]) <= speed[j]):
                return "speed"
            if not abs(qdd[j]) <= accel[j]:
                return "accel"
            if not abs(Q[j]) <= effort[j]:
                return "force/torque"
            if accel[j] < math.inf:
                T_s = max(T_s, abs(qd1[j]) / (0.25 * accel[j]))
            if effort[j] < math.inf:
                # the stop a = -v1 / T needs Q = h1 - D v1 / T: at most half the effort
                # reserve beyond h1 (gravity and velocity terms) for D v1 / T
                room = 0.5 * (effort[j] - abs(h1[j]))
                T_s = max(T_s, abs(Dv[j]) / room if room > 0 else math.inf)
        # the next pose, and viability independent of the limiter's: the straight-line stop
        # from the next state at a quarter of the accel limits and half the effort reserve
        # (a = -v / T_s) ends at an admissible pose, so that a harder stop (the fallback's) still
        # can
        P2 = self._P2
        P2[0] = p1
        if not T_s < math.inf:
            return "stop: no effort reserve"
        P2[1] = p1 + (0.5 * T_s) * v1
        ok, why = self._admissible(P2)
        return why

    def _fallback(self, dt):
        """The first straight-line stop a = -v / T, T = dt, 1.25 dt, 1.25^2 dt, .. (to ~10^4 dt),
        whose set-point and next state pass :meth:`_check`: (a, p1, v1, kin), or None.
        Straight lines because the limiter's viability keeps the platform able to stop along
        one (its stop pose admissible)."""
        best = None
        for i in range(42):
            a = -self.vel / (dt * 1.25 ** i)
            p1 = self.pos + self.vel * dt + 0.5 * dt * dt * a
            v1 = self.vel + a * dt
            kin = self._kin(self.pos, self.vel, a, p1, v1)
            if not self._check(kin, p1, v1):
                return a, p1, v1, kin, True
            if best is None and kin is not None:
                best = (a, p1, v1, kin, False)      # a configuration at least
        return best

    # --- states --------------------------------------------------------------------------------

    def _event(self, event, t):
        new = TRANSITIONS.get((self.state, event))
        if new is None or new == self.state:
            return False
        old = self.state
        self.state = new
        self.transitions.append([round(t, 6), P.STATES[old], P.STATES[new], event])
        if self.messages:
            self.messages(f"serve: t = {t:.3f} s: {P.STATES[old]} -> {P.STATES[new]} ({event})")
        if new == P.STARTING:
            self._ramp(t, self.home)
        elif new == P.STOPPING:
            self._ramp(t, self.park)
        elif new == P.RUNNING and old == P.STARTING:
            self.s = 0.0
            self._cue_reset()
        if new in (P.PARKED, P.STARTING, P.STOPPING, P.ESTOP):
            self.cue_on = False
            self.s = 0.0
        return True

    def _near(self, pose):
        """pose at the 2 pi-equivalent yaw nearest to the platform's."""
        out = np.array(pose, dtype=float)
        out[5] += TAU * round((self.pos[5] - out[5]) / TAU)
        return out

    def _ramp(self, t, pose):
        from ..cueing.rest import homing_time
        self.target = self._near(pose)
        T = homing_time(self.pos, self.vel, self.target, np.ones(6, bool),
                        self.cfg["ramp_accel"], self.cfg["ramp_time"])
        self.t_end = t + T
        self._plan = None

    def _cue_reset(self):
        self.cue.reset()
        self.cue_on = False
        self.hk = self._near(self.home)
        self.yaw_offset = self.hk[5] - self.home[5]

    def command(self, cmd, t):
        """A control command (1 start, 2 stop, 3 e-stop) at tick time t."""
        name = P.COMMANDS[cmd]
        if name == "start" and self.signalled:
            return False                 # shutting down: a signal's stop is not undone
        return self._event(name, t)

    def post(self, cmd):
        """A control command (1 start, 2 stop, 3 e-stop) from another thread (the live page's
        buttons): taken at the next tick as a control datagram is."""
        self.posted.append(int(cmd))

    def request_stop(self):
        """SIGINT / SIGTERM (or the end of --duration): ramp to park, then exit; a second one
        changes nothing."""
        self.signalled = True

    # --- one tick ------------------------------------------------------------------------------

    def _reference(self, t, dt, fresh_ok):
        """(p_des, v_des, a_des, a_ref, used) for the limiter in the current state."""
        st = self.state
        if st in (P.STARTING, P.STOPPING):
            if t + dt >= self.t_end - 1e-12:
                if (np.abs(self.pos - self.target).max() < 1e-6
                        and np.abs(self.vel).max() < 1e-6):
                    return None, None, None, -self.vel / dt, None
                self._ramp(t, self.target)          # the limiter acted: plan again from here
            plan = self._plan
            if plan is None or plan[0] != t or plan[1] != dt or plan[2] >= plan[3].shape[0]:
                # (re)plan from the state: after a start or stop, a skipped tick, or a tick
                # the limiter changed
                m = max(1, int(math.ceil((self.t_end - t) / dt - 1e-9)))
                t_rem = t + dt * np.arange(m + 1)
                plan = self._plan = [t, dt, 0, ramp_plan(t_rem, self.pos, self.vel, self.acc,
                                                        self.target)]
            a_ref = plan[3][plan[2]]
            plan[0], plan[2] = t + dt, plan[2] + 1
            return None, None, None, a_ref, None
        if st in (P.ESTOP, P.PARKED):
            # e-stop: stop now, as hard as the limiter allows at this state (its projection of
            # -v / dt onto every limit, along which it keeps the stop admissible); parked: hold
            return None, None, None, -self.vel / dt, None
        # running / fading: the cue, faded
        used = None
        if self.cue_on or self.s > 0 or (st == P.RUNNING and fresh_ok):
            smp = self.tel.sample
            f, w = (smp if smp is not None else (np.array([0.0, 0.0, 9.81]), np.zeros(3)))
            used = (f, w)
            h = None if not self.cue_on else self._h
            if not self.cue_on:
                self.cue.reset()
                self.cue_on = True
            pc, vc, ac = self.cue.step(t, f, w, h=h)
            pc[5] += self.yaw_offset
        else:
            pc, vc, ac = self.hk, np.zeros(6), np.zeros(6)
        rate = (1.0 / self.cfg["fade"]) * (1.0 if st == P.RUNNING else -1.0)
        self.s = min(1.0, max(0.0, self.s + rate * dt))
        sdot = 0.0 if self.s in (0.0, 1.0) else rate
        g, g1, g2 = smoothstep(self.s)
        if self.s == 1.0:
            # fully in: home at the turns nearest to the cue (the fade out goes there)
            self.hk = self.home.copy()
            self.hk[5] += TAU * round((pc[5] - self.home[5]) / TAU)
        d = pc - self.hk
        p_des = self.hk + g * d
        v_des = g1 * sdot * d + g * vc
        a_des = g2 * sdot * sdot * d + 2.0 * g1 * sdot * vc + g * ac
        if self.s == 0.0 and st == P.FADING and self.cue_on:
            self._cue_reset()                # faded out: the next fade-in starts at rest
        return p_des, v_des, a_des, None, used

    def tick(self, t, dt, late, gap=0.0, now=None):
        """One tick at time t [s]; dt [s] the step to the next tick; late [s] how late it is
        (0: on time); gap [s] the time of the ticks skipped since the previous one (the state
        planned for the tick after that one is carried on over the gap: :meth:`_carry`);
        now [s] the loop's clock at the tick's start, on the time base of t
        (default t: a virtual clock).  Returns the datagram."""
        c0 = self.clock()
        now = t if now is None else now
        if gap > 0:
            self._carry(gap)
        self._h = dt + gap                   # the cue's step: since its previous sample
        # read
        if self.ctl is not None:
            for _ in range(64):
                try:
                    data = self.ctl.recv(512)
                except (BlockingIOError, InterruptedError, OSError):
                    break
                try:
                    cmd = P.decode_control(data)
                except P.ProtocolError:
                    self.n["control_refused"] += 1
                    continue
                self.n["control"] += 1
                self.command(cmd, t)
        while self.posted:
            self.n["page"] += 1
            self.command(self.posted.popleft(), t)
        if self.start_now:
            self.start_now = False
            self.command(P.START, t)
        if self.signalled or (self.duration is not None and t >= self.duration):
            self.signalled = True
            self._event("stop", t)
            if self.state == P.PARKED or (self.state == P.ESTOP
                                          and np.abs(self.vel).max() < 1e-6):
                self.exit = True
        tel = self.tel
        tel.poll(now + (self.clock() - c0))
        refused = tel.refused_new > 0
        fresh = tel.t_valid is not None and t - tel.t_valid <= self.cfg["stale"]
        if not fresh or refused:
            self.clean_since = None
        elif self.clean_since is None:
            self.clean_since = t
        fresh_ok = (self.clean_since is not None
                    and t - self.clean_since >= (self.cfg["resume"] if self.state == P.FADING
                                                 else 0.0))
        if self.state == P.RUNNING and (not fresh or refused):
            self._event("stale", t)
        elif self.state == P.FADING and fresh_ok:
            self._event("fresh", t)
        c1 = self.clock()
        # update: the desired state, the limiter, the independent check
        p_des, v_des, a_des, a_ref, used = self._reference(t, dt, fresh_ok)
        c2 = self.clock()
        lim = self.limiter
        lim.reset(self.pos, self.vel, self.acc)
        try:
            a = lim.step(dt, p_des, v_des, a_des, a_ref=a_ref)
            act = lim.activity
            delta = act.delta[0]
            limited = bool(act.braking[0] or act.infeasible[0]
                           or np.any(np.abs(delta) > 1e-9 * (1.0 + np.abs(a).max())))
        except Pp3rssError as exc:
            # the limiter found no configuration at this state: the check below decides
            self.n["limiter_errors"] += 1
            if self.messages and self.n["limiter_errors"] <= 3:
                self.messages(f"serve: t = {t:.3f} s: {exc}")
            a = -self.vel / dt
            act = None
            limited = True
        if limited and act is not None:
            self._plan = None                # a ramp is planned again from the new state
            self.n["limited"] += 1
            self.n["infeasible"] += int(act.infeasible[0])
            self.n["braking"] += int(act.braking[0])
            b = act.binding[0] or "?"
            self.binding[b] = self.binding.get(b, 0) + 1
        c3 = self.clock()
        p1 = self.pos + self.vel * dt + 0.5 * dt * dt * a
        v1 = self.vel + a * dt
        kin = self._kin(self.pos, self.vel, a, p1, v1)
        why = self._check(kin, p1, v1)
        if why:
            # the limiter's answer breaks the contract: a straight-line stop instead
            fb = self._fallback(dt)
            limited = True
            self._plan = None
            if fb is not None and fb[4]:
                a, p1, v1, kin = fb[:4]
                self.n["overrides"] += 1
            else:
                if fb is not None and kin is None:
                    a, p1, v1, kin = fb[:4]
                self.n["violations"] += 1
                if self.messages and self.n["violations"] <= 5:
                    self.messages(f"serve: t = {t:.3f} s: set-point outside the contract "
                                  f"({why}, and no straight-line stop keeps it): e-stop")
                self._event("e-stop", t)
        c4 = self.clock()
        # write
        if kin is None:
            # no configuration at this state at all (only after a violation): repeat the last
            # set-point's q at rest rather than send NaN
            q, qd, qdd, Q = self._last
        else:
            q, qd, qdd, Q = kin[:4]
            self.theta = q[3:6]
            self._last = (q, np.zeros(6), np.zeros(6), Q)
        flags = ((P.FLAG_LIMITED if limited else 0) | (0 if fresh else P.FLAG_STALE)
                 | (P.FLAG_REFUSED if refused else 0) | (P.FLAG_LATE if late else 0))
        P.encode_setpoint(self.state, flags, self.seq, t, q, qd, qdd, Q, self.pos, out=self.buf)
        try:
            self.out.sendto(self.buf, self.dest)
        except OSError:
            self.n["send_errors"] += 1
        self.seq += 1
        if self.text is not None and (self.seq - 1) % self.text_every == 0:
            self.text.offer(self.buf)
        c5 = self.clock()
        if tel.unused:
            # the first set-point since the newest packet arrived: from its arrival to the
            # send, when the set-point uses it (the cue; not counted in the other states)
            tel.unused = False
            if used is not None:
                self.latency.append(now + (c5 - c0) - tel.arrival)
        if self.cl is not None:
            self._plant_step(t, q, qd, qdd)
            self.times["plant"].append(self.clock() - c5)
        if self.log is not None:
            u = used if used is not None else (np.full(3, np.nan), np.full(3, np.nan))
            self.log.add(np.concatenate([[t], q, qd, qdd, Q, [self.state, flags, self.seq - 1],
                                         self.pos, u[0], u[1],
                                         [smoothstep(self.s)[0], (c5 - c0) * 1e6,
                                          late * 1e6]]
                                        + ([self._plant_q] if self.has_plant else [])))
        tm = self.times
        tm["compute"].append(c5 - c0)
        tm["read"].append(c1 - c0)
        tm["cue"].append(c2 - c1)
        tm["limiter"].append(c3 - c2)
        tm["kinematics"].append(c4 - c3)
        tm["write"].append(c5 - c4)
        self.state_time[self.state] += dt
        self.n["ticks"] += 1
        # advance the platform's state to the next tick
        self.pos, self.vel, self.acc = p1, v1, a
        if self.state in (P.STARTING, P.STOPPING) and t + dt >= self.t_end - 1e-12 and \
                np.abs(p1 - self.target).max() < 1e-6 and np.abs(v1).max() < 1e-6:
            self._event("arrived", t + dt)
        return self.buf

    def _carry(self, gap):
        """The state carried on over ``gap`` [s] of skipped ticks: per DOF, an acceleration
        that brakes (against the velocity) is carried on until that DOF is at rest, one that
        speeds up is not (the DOF keeps its velocity).  So no speed grows over a stall, and no
        DOF goes further than braking as planned takes it (which the limiter's viability
        keeps admissible); extrapolating every acceleration ran speeds past their limits,
        keeping every velocity ran a braking axis out of its stroke."""
        v, a = self.vel, self.acc
        brake = a * v < 0.0
        t_stop = np.where(brake, -v / np.where(brake, a, 1.0), 0.0)
        h = np.where(brake, np.minimum(gap, t_stop), 0.0)
        self.pos = self.pos + v * np.where(brake, h, gap) + 0.5 * a * h * h
        self.vel = np.where(brake, np.where(gap < t_stop, v + a * gap, 0.0), v)
        self.acc = np.where(brake & (gap < t_stop), a, 0.0)

    def _plant_step(self, t, q, qd, qdd):
        """The simulated rig at tick time t: the plant to t under the force held since the
        previous tick, its error from the set-point q there, then the controller's force for
        the set-point (q, qd, qdd) (saturation counted).  A plant that fails (a singularity,
        out of its workspace) ends the simulation, said once, not the loop."""
        from ..errors import SingularityError
        cl = self.cl
        try:
            if t > cl.t:
                cl.advance(t)
            e = cl.q - q
            e[3:] -= TAU * np.round(e[3:] / TAU)
            if not np.all(np.isfinite(e)):
                raise SingularityError("the plant's state is not finite")
            self._e2 += e * e
            np.maximum(self._emax, np.abs(e), out=self._emax)
            self._nplant += 1
            self._plant_q = cl.q.copy()
            self.plant_view = (cl.pose.copy(), self._plant_q)    # one reference: never torn
            cl.control(q, qd, qdd)
            self._nsat += cl.saturated
        except Pp3rssError as exc:
            self.plant_error = f"t = {t:.3f} s: {exc}"
            if self.messages:
                self.messages(f"serve: --plant: {self.plant_error}; the simulation stops here")
            self.cl = None
            self._plant_q = np.full(6, np.nan)
            self.plant_view = None

    def plant_stats(self):
        """The simulated rig's statistics: tracking error {q_x ..: {rms, max}} [m, rad] of the
        plant's q from the set-point's at the ticks, saturation {q_x ..: fraction of the
        ticks}; None without --plant."""
        if not self.has_plant:
            return None
        n = max(1, self._nplant)
        rms = np.sqrt(self._e2 / n)
        return {"robot": self.plant_source, "controller": self._controller, "ticks":
                self._nplant, "tracking_error": {a: {"rms": float(rms[i]),
                                                     "max": float(self._emax[i])}
                                                 for i, a in enumerate(ACTUATORS)},
                "saturation": {a: float(self._nsat[i] / n) for i, a in enumerate(ACTUATORS)},
                "error": self.plant_error}

    # --- the loop ------------------------------------------------------------------------------

    def run(self, install_signals=True):
        """Run until a signal (or --duration, or a stop after a signal) has parked the rig;
        returns the statistics (:meth:`stats`)."""
        old = {}
        if install_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                old[sig] = signal.signal(sig, lambda *_: self.request_stop())
        clock, T = self.clock, self.T
        spin = min(2e-4, 0.2 * T)
        try:
            t0 = clock()
            k_prev = -1
            k = 0
            while not self.exit:
                due = t0 + k * T
                now = clock()
                if due - now > spin:
                    # the telemetry's datagrams are read (and stamped) as they arrive
                    self.tel.wait(due - now - spin, lambda: clock() - t0)
                while clock() < due:
                    pass
                now = clock()
                behind = now - due
                late = behind > T
                if late:
                    self.n["late"] += 1
                gap = 0.0 if k_prev < 0 else (k - k_prev - 1) * T
                self.tick(k * T, T, behind if late else 0.0, gap, now=now - t0)
                k_prev = k
                k += 1
                if late:
                    # sent late (flagged), the ticks missed meanwhile are not queued: the next
                    # one is the next on the grid
                    k_next = int((clock() - t0) / T) + 1
                    if k_next > k:
                        self.n["skipped"] += k_next - k
                        k = k_next
            self.wall = clock() - t0
        finally:
            for sig, h in old.items():
                signal.signal(sig, h)
            self.close()
        return self.stats()

    def _close_sockets(self):
        for s in (self.out, self.ctl):
            if s is not None:
                s.close()
        if self.log is not None:
            log, self.log = self.log, None
            log.close()
        if self.text is not None:
            text, self.text = self.text, None
            self.text_stats = text.stats()
            text.close()

    def close(self):
        self.tel.close()
        self._close_sockets()

    def stats(self):
        """JSON-ready statistics: per-tick compute time (p50, p99, max) and its parts [us],
        deadline misses, the latency from a packet's arrival to the first set-point that uses
        it (p50, p99, max in s and in ticks: packets used by the cue only), refused and dropped telemetry, control datagrams, the limiter's and
        the independent check's activity, the states' times and transitions."""
        def pct(x):
            x = np.asarray(x, float) * 1e6
            if x.size == 0:
                return {"p50": None, "p99": None, "max": None, "mean": None}
            return {"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)),
                    "max": float(x.max()), "mean": float(x.mean())}
        n = self.n
        lat = np.asarray(self.latency, float)

        def lat_pct(x):
            if x.size == 0:
                return {"p50": None, "p99": None, "max": None}
            return {"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)),
                    "max": float(x.max())}
        return {
            "rate": self.rate, "ticks": n["ticks"], "period_us": self.T * 1e6,
            "compute_us": pct(self.times["compute"]),
            "breakdown_us": {k: pct(v) for k, v in self.times.items() if k != "compute"},
            "deadline_misses": n["late"], "skipped_ticks": n["skipped"],
            "latency": {"packets": int(lat.size), "s": lat_pct(lat),
                        "ticks": lat_pct(lat * self.rate)},
            "telemetry": self.tel.counts(),
            "control": {"accepted": n["control"], "refused": n["control_refused"],
                        "page": n["page"]},
            "limiter": {"ticks_acted": n["limited"],
                        "fraction": n["limited"] / max(1, n["ticks"]),
                        "infeasible": n["infeasible"], "braking": n["braking"],
                        "binding": dict(sorted(self.binding.items(), key=lambda x: -x[1])[:20])},
            "safety": {"overrides": n["overrides"], "violations": n["violations"],
                       "limiter_errors": n["limiter_errors"]},
            "send_errors": n["send_errors"],
            "state_time": {P.STATES[i]: float(self.state_time[i]) for i in range(6)},
            "transitions": self.transitions[:200],
            "final_state": P.STATES[self.state], "seq": self.seq,
            **({"plant": self.plant_stats()} if self.has_plant else {}),
            **({"text": self.text.stats() if self.text is not None else self.text_stats}
               if self.text is not None or hasattr(self, "text_stats") else {}),
        }
