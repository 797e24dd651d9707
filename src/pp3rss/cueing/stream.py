"""Classical cueing of a long vehicle log in pieces, file to file: :func:`cue_file`.

The classical mode with the causal limiter (the default) is causal but for three looks at the
whole drive, each a pass over the file read in pieces of ``rows`` samples
(:meth:`pp3rss.io.DataTable.chunks`, every row checked as :func:`~pp3rss.cueing.vehicle.
read_vehicle` checks it):

1. the times and the rest start (:func:`pp3rss.cueing.rest.rest_start`: the last sample at
   which the vehicle moves) -> the start of the move home, t_home;
2. the prescale (:func:`pp3rss.cueing.pipeline.translational_prescale`): each of its runs of
   the washout is a pass over the pieces through the compiled causal filters
   (:class:`~pp3rss.cueing.online.OnlineClassical`, state carried across the pieces), of which
   it needs only the largest excursions of M (running extremes);
3. the cue: the washout's pieces through the limiter (:meth:`MotionLimiter.follow` piece by
   piece, its state carried; one sample of overlap, since a sample's step needs the next
   time), then the move home (:func:`pp3rss.cueing.pipeline.home_tail`), each finished block
   of the output written (:class:`pp3rss.io.TableWriter`: atomic, the file appears only when
   the whole drive succeeded, an existing output is never half overwritten) and checked
   (:class:`pp3rss.rig.feasibility.CheckAccumulator`: every limit, RMS integrated across the
   blocks; the core's reach and singularity) before the next piece is read.

The result is that of :func:`pp3rss.cueing.cue` of the whole drive, bitwise (the same compiled
loops run on the same samples in the same order: tested), but for round-off in the RMS of the
check (which sums per block).

Memory.  Bounded by the piece for the vehicle's input, the filters, the limiter and the output.
Kept for the whole drive, small per sample: the times (8 bytes a sample: the rest samples'
step is their median, as in ``cue``), the limiter's activity record (what it changed per
sample, 58 bytes), and for the felt metrics the felt signals of the platform and of the vehicle
(2 x 6 doubles, 96 bytes; the metrics' vestibular estimates and scaled target take as much
again while they are computed).  The metrics need the whole signals: the delay is the peak of a
cross-correlation over the drive (interpolated to a regular grid for a jittered clock) and the
correlation subtracts the means; running accumulators could give the RMSEs, peaks and false
cues in bounded memory, but the delay only over a window, which would change the numbers.  So
an hour at 100 Hz keeps ~60 MB; docs/performance.md has the peaks measured against ``cue``.
"""
from __future__ import annotations

import numpy as np

from ..errors import DataFileError
from ..io import CHUNK_ROWS, MOTION_COLUMNS, TableWriter
from ..trajectory import Motion
from . import config as config_mod
from .vehicle import F_COLUMNS, G_VEHICLE, OMEGA_COLUMNS, VehicleMotion, converted


def vehicle_pieces(source, rows=CHUNK_ROWS, units="SI", deg=False):
    """Consecutive :class:`VehicleMotion` pieces of a vehicle file (path) or motion, converted
    as ``--units``/``--deg`` ask (:func:`~pp3rss.cueing.vehicle.converted`)."""
    from pathlib import Path
    if isinstance(source, VehicleMotion):
        for j in range(0, source.t.size, rows):
            s = slice(j, j + rows)
            yield converted(VehicleMotion(source.t[s], source.f[s], source.omega[s],
                                          source.name, source.source), units, deg)
        return
    from ..io import DataTable
    if str(source) == "-":
        raise DataFileError("cue in pieces reads its input several times: give a file, "
                            "not standard input")
    name = Path(source).stem
    n = 0
    with DataTable(source, [["t"], F_COLUMNS, OMEGA_COLUMNS]) as table:
        for cols in table.chunks(rows):
            n += cols["t"].size
            yield converted(VehicleMotion(
                cols["t"], np.stack([cols[c] for c in F_COLUMNS], axis=-1),
                np.stack([cols[c] for c in OMEGA_COLUMNS], axis=-1), name, str(source)),
                units, deg)
    if n < 2:
        raise DataFileError(f"{source}: {n} data row; a vehicle motion needs at least two")


def _with_rest(pieces, t_all, n, rows):
    """The pieces, then the rest samples at t_all[n:] (the input extended for the move home)."""
    yield from pieces
    for j in range(n, t_all.size, rows):
        t = t_all[j:j + rows]
        yield VehicleMotion(t, np.tile([0.0, 0.0, G_VEHICLE], (t.size, 1)),
                            np.zeros((t.size, 3)))


def cue_file(vehicle, robot, out, config=None, rows=CHUNK_ROWS, log=None, limits_check=True,
             units="SI", deg=False, inspect=None):
    """Classical cueing of a vehicle file (path; or a :class:`VehicleMotion`) into a motion
    file ``out`` (``.csv`` or ``.parquet``; written atomically), in pieces of ``rows`` samples
    (module doc).  robot : :class:`~pp3rss.Robot`; config : as :func:`~pp3rss.cueing.cue`'s;
    log : callable for progress messages; limits_check : ``pp3rss.rig.check`` of the output
    (default True; the core's reach and singularity are always checked); units, deg : the
    input's units (``cue --units g``, ``--deg``); inspect : optional callable given each
    piece of the (converted) input on the first pass (``cue``'s plausibility warnings).

    Only the classical mode with the causal limiter and without the adaptive gain loop streams
    (the optimal mode and the gain loop need the whole drive): for those :func:`cue` runs on the
    whole file.  Returns the metrics dict of :func:`cue` (``feasibility.pieces``: the piece
    size, or 0 for a whole-drive run).  Raises :class:`~pp3rss.cueing.CueingInfeasibleError`
    where the output fails a check (nothing written)."""
    from .pipeline import (CueingInfeasibleError, at_time, cue_workspace, home_tail,
                           limits_report, make_limiter, report_of, translational_prescale)
    from .perception import evaluate_signals, felt_deviation, vehicle_deviation
    from .rest import extended_times
    from .workspace import robot_check
    cfg = config_mod.resolve(config)
    mode = cfg[""]["mode"]
    if (mode != "classical" or not cfg["limiter"]["enabled"] or cfg["adaptive"]["enabled"]):
        from ..io import write_motion
        from .pipeline import cue
        from .vehicle import read_vehicle
        v = converted(vehicle if isinstance(vehicle, VehicleMotion) else read_vehicle(vehicle),
                      units, deg)
        if inspect is not None:
            inspect(v)
        res = cue(v, robot, cfg, log=log, limits_check=limits_check)
        write_motion(out, res.motion)
        res.metrics["feasibility"]["pieces"] = 0
        return res.metrics
    rows = max(int(rows), 2)
    ws = cue_workspace(robot, cfg["workspace"])
    limiter = make_limiter(robot, ws, cfg)
    rc = cfg["rest"]

    # pass 1: the times and the rest start
    ts, last_moving, n, name, source = [], -1, 0, "", ""
    for v in vehicle_pieces(vehicle, rows, units, deg):
        if inspect is not None:
            inspect(v)
        if ts and not v.t[0] > ts[-1][-1]:
            raise DataFileError(f"{v.source}: t = {v.t[0]!r} after {ts[-1][-1]!r}: time must "
                                f"increase (row {n + 1})")
        still = (np.all(np.abs(v.cue) <= rc["tol_f"], axis=1)
                 & np.all(np.abs(v.omega) <= rc["tol_omega"], axis=1))
        moving = np.flatnonzero(~still)
        if moving.size:
            last_moving = n + int(moving[-1])
        ts.append(v.t)
        n += v.t.size
        name, source = v.name, v.source
    t = np.concatenate(ts)
    del ts
    t_home = None
    if rc["home"]:
        k = last_moving + 1
        t_home = (t[k] if k < n else t[-1]) + rc["hold"]
        t, _ = extended_times(t, t_home)            # the input extended to t_home (cue's)
    N = t.size

    from .online import OnlineClassical
    online = OnlineClassical(robot, cfg, ws)

    def desired(G):
        """(start index, t, pose, pose_dot, pose_ddot) of each piece of the washout."""
        online.reset()
        k0 = 0
        for v in _with_rest(vehicle_pieces(vehicle, rows, units, deg), t, n, rows):
            P, V, A = online.run(v.t, v.f, v.omega, G)
            yield k0, v.t, P, V, A
            k0 += v.t.size

    # pass 2: the prescale's runs, of which it needs the extremes of M's excursion
    def extremes(G):
        hi, lo = np.full(3, -np.inf), np.full(3, -np.inf)
        for _, _, P, _, _ in desired(G):
            d = P[:, :3] - ws.home[:3]
            hi, lo = np.maximum(hi, d.max(axis=0)), np.maximum(lo, -d.min(axis=0))
        return hi, lo
    gains = np.ones((1, 6))
    prescale = None
    if cfg["limiter"]["prescale"] > 0:
        whole = VehicleMotion(t, np.zeros((0, 3)), np.zeros((0, 3)), name, source)
        prescale = translational_prescale(whole, robot, cfg, ws, extremes=extremes)
        gains[0, :3] = prescale
        gains[0, 4] = prescale[0] ** cfg["limiter"]["prescale_tilt"]
        gains[0, 3] = prescale[1] ** cfg["limiter"]["prescale_tilt"]

    # pass 3: the cue, limited, written and checked block by block
    from ..rig.feasibility import CheckAccumulator
    k_home = N if t_home is None else int(np.searchsorted(t, t_home - 1e-9))
    k_main = min(k_home, N - 1)
    core = robot_check(robot)
    acc = CheckAccumulator(robot) if limits_check else None
    felt_p, felt_v = [], []
    util = [None]
    fail = [None]
    motion_name = f"{name} (classical washout, limited)" if name else \
        "classical (classical washout, limited)"

    def block(tb, P, V, A):
        """One finished block of the output: checked, its felt signals kept, its rows."""
        m = Motion(tb, P, V, A, name=motion_name, source=source)
        ok, t_first, why = core(m)
        if not ok and fail[0] is None:
            fail[0] = (t_first, "robot", why)
        if limiter.use_ws and fail[0] is None:
            found = ws.violations(m)
            if found:
                fail[0] = (found[0][0], "workspace", found[0][1])
        if acc is not None:
            acc.update(m)
        felt_p.append(felt_deviation(m, cfg, robot.params.gravity, robot.home))
        u = ws.utilisation(m)
        util[0] = u if util[0] is None else _max_util(util[0], u)
        return np.column_stack([tb, P, V, A])

    yaw_home = None
    with TableWriter(out, MOTION_COLUMNS) as writer:
        carry = None                      # the previous piece's last desired sample
        for k0, tp, Pd, Vd, Ad in desired(gains):
            if carry is None:
                limiter.reset(Pd[0], Vd[0])
            else:                         # one sample of overlap: its step needs tp[0]
                tp, Pd, Vd, Ad = (np.concatenate([c, x]) for c, x in zip(carry, (tp, Pd, Vd,
                                                                                  Ad)))
                k0 -= 1
            if k0 <= k_home < k0 + tp.size:
                yaw_home = Pd[k_home - k0, 5]
            stop = min(k_main, k0 + tp.size - 1) - k0     # local samples stepped: 0..stop-1
            if stop > 0:
                P, V, A = limiter.follow(tp, Pd, Vd, Ad, 0, stop)
                writer.write(block(tp[:stop], P[:stop], V[:stop], A[:stop]))
            if k0 + tp.size - 1 >= k_main:
                break
            carry = (tp[-1:], Pd[-1:], Vd[-1:], Ad[-1:])
        if yaw_home is None:
            yaw_home = 0.0
        tt, (P, V, A), rest = home_tail(t, k_home, yaw_home, limiter, cfg)
        for j in range(0, P.shape[0], rows):
            s = slice(j, j + rows)
            writer.write(block(tt[k_main:][s], P[s], V[s], A[s]))
        checks = ["robot"] + (["limits"] if acc is not None else [])
        result = acc.result() if acc is not None else None
        if fail[0] is None and result is not None and not result.feasible:
            v0 = result.violations[0]
            fail[0] = (v0.first_t, "limits", f"{v0.limit} {v0.item}")
        if fail[0] is not None:
            t_v, check_name, why = fail[0]
            raise CueingInfeasibleError(
                f"classical washout leaves the admissible motions {at_time(t_v)} "
                f"({check_name}: {why}); enable [adaptive] or lower [scale]")
    # the metrics, from the felt signals of the whole drive (module doc)
    plat = np.concatenate(felt_p)
    felt_p.clear()
    for v in _with_rest(vehicle_pieces(vehicle, rows, units, deg), tt, n, rows):
        felt_v.append(vehicle_deviation(v))
    veh = np.concatenate(felt_v)
    felt_v.clear()
    metrics, _ = evaluate_signals(tt, plat, veh, cfg)
    feas = {"checks": checks if not limiter.use_ws else ["workspace"] + checks, "events": [],
            "limiter": limiter.activity.summary(tt), "rest": rest}
    if prescale is not None:
        feas["limiter"]["prescale"] = {c: float(g) for c, g in zip("xyz", prescale)}
    if rest["extended"] and log:
        log(f"cue: the input's tail is too short to stop at home: extended by "
            f"{rest['extended']} rest samples to t = {tt[-1]:.6g} s")
    from .pipeline import reduced_intervals
    from .washout import CHANNELS
    g_all = np.broadcast_to(gains, (t.size, 6))       # over the input extended to t_home
    feas.update({"method": "causal limiter", "iterations": 0, "min_gain": float(gains.min()),
                 "reduced_intervals": reduced_intervals(t, g_all.min(axis=1)),
                 "gains": {c: {"min": float(gains[0, j]),
                               "reduced_intervals": reduced_intervals(t, g_all[:, j])}
                           for j, c in enumerate(CHANNELS)},
                 "feasible": True, "pieces": rows})
    if result is not None:
        feas["limits"] = limits_report(result)
    label = VehicleMotion(tt, np.zeros((0, 3)), np.zeros((0, 3)), name, source)
    return report_of(metrics, cfg, mode, robot, label, feas, util[0], ws, {})


def _max_util(a, b):
    """The larger of two :meth:`Workspace.utilisation` dicts, entry by entry."""
    out = {}
    for k, x in a.items():
        if isinstance(x, dict):
            out[k] = {q: (None if x[q] is None else max(x[q], b[k][q])) for q in x}
        else:
            out[k] = max(x, b[k])
    return out

