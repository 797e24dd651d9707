"""Motion-cueing commands: cue, vehicle, record."""
from __future__ import annotations

import sys

from ..errors import Pp3rssError
from .common import (CONVENTIONS, _about, _add_robot, _info, _robot, _writable,
                     _writable_data)
from .common import HelpFormatter

VEHICLE_FORMAT = """\
vehicle motion file (CSV): t, f_x, f_y, f_z, omega_x, omega_y, omega_z
  specific force at the driver's head [m/s^2] (acceleration minus gravity; at rest
  (0, 0, 9.81)) and angular velocity [rad/s], vehicle body frame (x forward, y left, z up)
"""


def _outputs(args):
    """Refuse the outputs of cue before the work: unwritable files or --plot folder, two outputs
    on standard output, two outputs in one file."""
    from pathlib import Path

    from ..cueing.plots import check_folder, figure_names
    named = [(opt, v) for opt, v in (("--out", args.out), ("--json", args.json)) if v]
    if sum(v == "-" for _, v in named) > 1:
        raise Pp3rssError("--out - and --json -: only one output can go to standard output (-); "
                          "give the other a file name")
    files = [(opt, Path(v).resolve()) for opt, v in named if v != "-"]
    if len(files) == 2 and files[0][1] == files[1][1]:
        raise Pp3rssError(f"--out and --json name the same file {args.out}: give each its own")
    _writable_data(args.out)
    _writable(args.json)
    if args.plot is not None:
        check_folder(args.plot)
        for opt, f in files:
            if f.parent == Path(args.plot).resolve() and f.name in figure_names():
                raise Pp3rssError(f"{opt} {f}: the same file as a figure of --plot")


def cmd_cue(args):
    from ..cueing import config as cfg_mod
    if args.print_config:
        text = cfg_mod.to_toml(cfg_mod.load(args.config) if args.config else None)
        if args.out and args.out != "-":
            from ..io import atomic_write
            with atomic_write(args.out) as fh:
                fh.write(text)
        else:
            sys.stdout.write(text)
        return
    if args.vehicle is None or args.out is None:
        raise Pp3rssError("cue needs VEHICLE.csv and --out MOTION.csv (or --print-config)")
    import json

    from ..cueing import cue, format_table, read_vehicle
    from ..io import atomic_write, write_motion
    _outputs(args)
    cfg = cfg_mod.load(args.config) if args.config else cfg_mod.defaults()
    robot = _robot(args)
    from ..cueing.vehicle import converted, plausibility
    if args.mode:
        cfg[""]["mode"] = args.mode
    if (args.pieces > 0 and args.vehicle != "-" and args.plot is None
            and cfg[""]["mode"] == "classical" and cfg["limiter"]["enabled"]
            and not cfg["adaptive"]["enabled"]):
        return _cue_pieces(args, robot, cfg)
    vehicle = converted(read_vehicle(args.vehicle), args.units, args.deg)
    for w in plausibility(vehicle):
        _info(f"pp3rss: warning: {args.vehicle}: {w}")
    with _about(args.vehicle):
        result = cue(vehicle, robot, cfg, mode=args.mode, log=_info,
                     limits_check=not args.no_check)
    write_motion(args.out, result.motion)
    if args.json:
        with atomic_write(args.json) as fh:
            json.dump(result.metrics, fh, indent=1)
    if args.plot:
        from ..cueing.plots import axis_figures
        import numpy as np
        thr = np.concatenate([result.config["perception"]["f_threshold"],
                              result.config["perception"]["omega_threshold"]])
        axis_figures(result.motion.t, result.signals, args.plot,
                     title=f"{vehicle.name}, {result.metrics['mode']}", thresholds=thr)
    # the motion or the metrics may be on stdout
    table = sys.stderr if "-" in (args.out, args.json) else sys.stdout
    n = result.motion.t.size
    print(f"felt by the driver, platform against vehicle ({vehicle.name}, {n} "
          f"samples, robot: {robot.params.source})", file=table)
    print(format_table(result.metrics), file=table)
    added = result.metrics["feasibility"].get("rest", {}).get("extended", 0)
    _info(f"wrote {n} samples of platform motion to {args.out}"
          + (f" ({vehicle.t.size} of the input and {added} rest samples at its rate: its "
             f"tail was too short to stop at home)" if added else ""))


def _cue_pieces(args, robot, cfg):
    """``cue`` of a file in pieces of ``--pieces`` rows (:func:`pp3rss.cueing.stream.
    cue_file`): the same output and metrics as the whole drive, in bounded memory; the
    plausibility of the units is judged piece by piece (each warning once)."""
    import json

    from ..cueing import format_table
    from ..cueing.stream import cue_file
    from ..cueing.vehicle import plausibility
    from ..io import atomic_write
    said = set()

    def check_units(piece):
        for w in plausibility(piece):
            kind = w.split(" =")[0]
            if kind not in said:
                said.add(kind)
                _info(f"pp3rss: warning: {args.vehicle}: {w}")
    with _about(args.vehicle):
        metrics = cue_file(args.vehicle, robot, args.out, cfg, rows=args.pieces, log=_info,
                           limits_check=not args.no_check, units=args.units, deg=args.deg,
                           inspect=check_units)
    if args.json:
        with atomic_write(args.json) as fh:
            json.dump(metrics, fh, indent=1)
    table = sys.stderr if "-" in (args.out, args.json) else sys.stdout
    n = metrics["samples"]
    from pathlib import Path
    print(f"felt by the driver, platform against vehicle ({Path(args.vehicle).stem}, {n} "
          f"samples, robot: {robot.params.source})", file=table)
    print(format_table(metrics), file=table)
    added = metrics["feasibility"].get("rest", {}).get("extended", 0)
    _info(f"wrote {n} samples of platform motion to {args.out} (in pieces of {args.pieces} "
          f"rows)" + (f" ({n - added} of the input and {added} rest samples at its rate: its "
                      f"tail was too short to stop at home)" if added else ""))


def cmd_vehicle(args):
    from ..cueing.vehicle import test_drive, write_vehicle
    _writable_data(args.out)
    opts = {k: getattr(args, k) for k in ("duration", "rate", "amplitude", "speed", "radius",
                                          "start", "ramp", "period", "axis", "f0", "f1")}
    v = test_drive(args.name, **opts)
    write_vehicle(args.out, v)
    _info(f"wrote {v.t.size} samples ({v.t[-1]:.4g} s) of vehicle drive '{args.name}' to "
          f"{args.out}")


def cmd_record(args):
    from ..cueing.telemetry import record
    from ..cueing.vehicle import write_vehicle
    _writable_data(args.out)
    try:
        opts = int(args.outsim_opts, 16)
    except ValueError:
        raise Pp3rssError(f"--outsim-opts: not a hexadecimal number: {args.outsim_opts!r}") \
            from None
    v, stats = record(args.port, args.duration, host=args.host, fmt=args.format, opts=opts,
                      frame=args.frame, max_packets=args.packets, log=_info)
    write_vehicle(args.out, v)
    _info(f"recorded {stats['packets']} packets ({stats['duration']:.4g} s; "
          f"{stats['malformed']} malformed, {stats['out_of_order']} out of order) to {args.out}")


def register(sub):
    """Add the cueing commands to the subparsers ``sub``."""
    from ..cueing.vehicle import DRIVES
    fmt = HelpFormatter

    p = sub.add_parser(
        "cue", help="motion cueing: vehicle motion file -> platform motion file",
        description="Turn a vehicle's motion (specific force and angular velocity at the "
                    "driver's head) into a platform motion this robot can follow (pose, "
                    "Euler-angle rates and accelerations that are exact derivatives of the "
                    "poses), and measure what the driver feels against the vehicle (RMSE, "
                    "correlation, delay, false cues; felt and through a vestibular model).  "
                    "Modes: classical washout (default) or the offline optimal trajectory.  "
                    "The output respects the robot file's limits (its workspace is derived "
                    "from them, and every candidate is checked by pp3rss check's limits "
                    "checker: pp3rss check passes on the output), is reachable and away from "
                    "singularities; the gain reductions or retries this took, which limit "
                    "triggered them and how much of each limit is used are in the metrics.  "
                    "pp3rss cue --print-config writes the documented defaults.",
        epilog=VEHICLE_FORMAT + CONVENTIONS, formatter_class=fmt)
    p.add_argument("vehicle", nargs="?", metavar="VEHICLE.csv")
    _add_robot(p)
    p.add_argument("--config", metavar="CUE.toml", help="cueing configuration (TOML)")
    p.add_argument("--mode", choices=["classical", "optimal"], default=None,
                   help="cueing algorithm (default: the configuration's, classical)")
    p.add_argument("--out", metavar="MOTION.csv", help="platform motion file")
    p.add_argument("--json", metavar="METRICS.json", help="metrics and feasibility as JSON")
    p.add_argument("--plot", metavar="DIR", help="one figure per axis in DIR (PNG)")
    p.add_argument("--print-config", action="store_true",
                   help="write the configuration (defaults, or --config merged) and exit")
    p.add_argument("--units", choices=["SI", "g"], default="SI",
                   help="unit of the specific force columns: SI (m/s^2, default) or g")
    p.add_argument("--deg", action="store_true",
                   help="the angular-rate columns are in deg/s (default rad/s)")
    p.add_argument("--pieces", type=int, default=8192, metavar="ROWS",
                   help="read, cue and write the drive in pieces of ROWS samples (default "
                        "8192; bounded memory, the same output as the whole drive): the "
                        "classical mode with the limiter, without --plot, from a file; 0 (or "
                        "another mode, --plot, standard input): the whole drive at once")
    p.add_argument("--no-check", action="store_true",
                   help="skip the limits checker (forces through the dynamics, RMS, power) on "
                        "each candidate: faster; the workspace bounds derived from the limits, "
                        "reach and singularity still hold, pp3rss check is not guaranteed")
    p.set_defaults(func=cmd_cue)

    p = sub.add_parser(
        "vehicle", help="write a standard cueing test drive (vehicle motion file)",
        description="Standard cueing test drives, planar and smooth, starting at rest: "
                    + "; ".join(f"{k}: {v[0]} (defaults: " + ", ".join(
                        f"{o} {x:g}" if not isinstance(x, str) else f"{o} {x}"
                        for o, x in v[1].items()) + ")" for k, v in DRIVES.items())
                    + "; every drive: rate 100 Hz.",
        epilog=VEHICLE_FORMAT, formatter_class=fmt)
    p.add_argument("name", choices=list(DRIVES))
    p.add_argument("--duration", type=float, metavar="S", help="length [s]")
    p.add_argument("--rate", type=float, metavar="HZ", help="sample rate [Hz] (default 100)")
    p.add_argument("--amplitude", type=float, metavar="A",
                   help="acceleration [m/s^2] (sine-sweep: m/s^2 or rad/s)")
    p.add_argument("--speed", type=float, metavar="V", help="speed [m/s]")
    p.add_argument("--radius", type=float, metavar="R", help="turn radius [m] (> 0: left)")
    p.add_argument("--start", type=float, metavar="S", help="onset time [s]")
    p.add_argument("--ramp", type=float, metavar="S", help="onset duration [s]")
    p.add_argument("--period", type=float, metavar="S", help="lane-change period or hold [s]")
    p.add_argument("--axis", help="sine-sweep axis: f_x, f_y, f_z, omega_x, omega_y, omega_z")
    p.add_argument("--f0", type=float, metavar="HZ", help="sine-sweep start frequency")
    p.add_argument("--f1", type=float, metavar="HZ", help="sine-sweep end frequency")
    p.add_argument("--out", required=True, metavar="V.csv", help="vehicle motion file to write")
    p.set_defaults(func=cmd_vehicle)

    p = sub.add_parser(
        "record", help="record a simulator's UDP motion telemetry into a vehicle file",
        description="Listen for a driving simulator's motion telemetry on a UDP port and "
                    "write it as a vehicle motion file (specific force and angular velocity "
                    "in the body frame).  Format outsim: Live for Speed's OutSim packets "
                    "(cfg.txt: OutSim Mode 1, OutSim IP 127.0.0.1, OutSim Port P, OutSim Opts "
                    "as --outsim-opts); vectors in LFS world axes (X right, Y forward, Z up), "
                    "orientation R = Rz(heading) Rx(pitch) Ry(roll).  See "
                    "pp3rss.cueing.telemetry for the packet layout.",
        epilog=VEHICLE_FORMAT, formatter_class=fmt)
    p.add_argument("--port", type=int, required=True, metavar="P", help="UDP port to listen on")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1)")
    p.add_argument("--format", default="outsim", choices=["outsim"], help="packet format")
    p.add_argument("--outsim-opts", default="0", metavar="HEX",
                   help="LFS 'OutSim Opts' (hexadecimal; 0: the classic 64/68-byte packet)")
    p.add_argument("--frame", default="world", choices=["world", "car"],
                   help="axes of OutSim's Accel and AngVel (default world)")
    p.add_argument("--duration", type=float, required=True, metavar="S",
                   help="recording time [s]")
    p.add_argument("--packets", type=int, default=None, metavar="N",
                   help="stop after N packets")
    p.add_argument("--out", required=True, metavar="V.csv", help="vehicle motion file to write")
    p.set_defaults(func=cmd_record)

