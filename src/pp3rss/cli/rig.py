"""The rig commands: check (feasibility of a motion), envelope (datasheet table), workspace."""
from __future__ import annotations

from .common import (CONVENTIONS, _about, _add_robot, _info, _robot, _writable, one_stdout,
                     table_stream, write_json)
from .common import HelpFormatter
from ..errors import Pp3rssError

#: exit status of ``pp3rss check`` when a limit is violated (errors exit 1, feasible 0)
INFEASIBLE = 3


def cmd_check(args):
    from ..pipeline import check_file
    from .loads import joint_load_check
    _writable(args.json)
    robot = _robot(args)
    if not robot.params.has_limits:
        _info(f"pp3rss: note: {robot.params.source} gives no limits: only reach and "
              "singularity are checked")
    if args.loads and str(args.motion) == "-":
        raise Pp3rssError("--loads reads the motion twice: give a file, not standard input")
    forces = None
    if args.forces:
        from ..io import read_actuators
        from ..rig.feasibility import GivenForces
        with _about(args.forces):
            d = read_actuators(args.forces, need_rates=False)
        forces = GivenForces(d["t"], d["Q"], source=str(args.forces))
    with _about(args.motion):
        res = check_file(robot, args.motion, forces=forces)      # in chunks: bounded memory
        joint = joint_load_check(robot, args.motion) if args.loads else None
    if joint is not None:
        from ..rig import Usage
        res.add_usage([Usage(r["limit"], r["item"], r["used"], r["t"], r["value"], r["rating"],
                             "N") for r in joint["usage"]])
    out = table_stream(args.json)
    print(res.table(), file=out)
    print(res.usage_table(), file=out)
    for w in res.warnings:
        _info(f"pp3rss: warning: {w}")
    feasible = res.feasible and not (joint and joint["violations"])
    if joint is not None:
        print(joint["text"], file=out)
        if res.feasible and not feasible:
            print("INFEASIBLE: every limit above holds, but a joint-load rating is exceeded",
                  file=out)
    if args.json:
        d = res.to_dict()
        if joint is not None:
            d["loads"] = {"usage": joint["usage"], "violations": joint["violations"]}
            d["feasible"] = feasible
        write_json(args.json, d)
    return 0 if feasible else INFEASIBLE


def cmd_envelope(args):
    from ..io import atomic_write
    from ..rig import envelope, plot_envelope
    _writable(args.json, args.out)
    one_stdout(json=args.json, out=args.out)
    robot = _robot(args)
    env = envelope(robot)
    print(env.table(), file=table_stream(args.json))
    if args.json:
        write_json(args.json, env.to_dict())
    if args.out:
        with atomic_write(args.out, "wb") as fh:
            plot_envelope(robot, fh)
        _info(f"wrote the combined-envelope figure to {args.out}")
    return INFEASIBLE if env.empty else 0


def cmd_workspace(args):
    from ..rig import workspace
    from ..rig.workspace import save
    from ..io import check_folder
    _writable(args.json)
    if args.out:
        check_folder(args.out)
    robot = _robot(args)
    ws = workspace(robot, resolution=args.resolution, slices=args.slices,
                   progress=not args.no_progress)
    if args.out:
        save(ws, args.out)
        _info(f"wrote {', '.join(ws.files)} to {args.out}")
    print(ws.summary(), file=table_stream(args.json))
    if args.json:
        write_json(args.json, ws.to_dict())


def cmd_sockets(args):
    from ..io import read_motion
    from ..motions import TABLE1, test_motion
    from ..rig.sockets import load_for_sockets, socket_report
    _writable(args.json)
    if args.robot:
        with _about(args.robot):
            p = load_for_sockets(args.robot)
    else:
        p = _robot(args).params
    if args.motion:
        motions = []
        for path in args.motion:
            with _about(path):
                motions.append((str(path), read_motion(path)))
    else:
        motions = [(name, test_motion(name, p.home)) for name in TABLE1]
    rep = socket_report(p, motions, tol=args.singularity_tol)
    print(rep.table(), file=table_stream(args.json))
    if args.json:
        write_json(args.json, rep.to_dict())


def register(sub):
    """Add check, sockets, envelope and workspace to the subparsers ``sub``."""
    fmt = HelpFormatter
    p = sub.add_parser("check", help="can this rig do this motion? every violated limit",
                       description="Check a motion file against the limits of the robot file "
                                   "(strokes, speeds, accelerations, forces/torques, RMS, "
                                   "power, joint cones, link clearances, and the drives' motor "
                                   "torque-speed curves: motor_peak per sample, "
                                   "motor_continuous the RMS motor torque at the mean motor "
                                   "speed) and for reach and "
                                   "singularities; every violated limit once with its first "
                                   "and worst sample, then the fraction of every limit used "
                                   "(1 = at the limit, > 1 beyond it) with its time, value and "
                                   "bound (the motion is read and checked in "
                                   "chunks: bounded memory).  Exit status 0 when feasible, 3 "
                                   "when a "
                                   "limit is violated, 1 for bad input.",
                       epilog=CONVENTIONS, formatter_class=fmt)
    p.add_argument("motion", metavar="motion.csv", help="motion file (- for standard input)")
    _add_robot(p, singular=True)
    p.add_argument("--json", metavar="OUT.json",
                   help='write {"feasible": ..., "violations": [...], "usage": [...]} as JSON')
    p.add_argument("--loads", action="store_true",
                   help="also the joint-load peaks (pp3rss loads) against the robot file's "
                        "[limits.joints] load_A, load_B, load_M [N]: a rating exceeded is "
                        "infeasible (exit 3); their rows join \"usage\", and JSON key "
                        "\"loads\": {\"usage\": [{\"limit\", \"item\", \"value\", "
                        "\"rating\", \"used\", \"t\"}], \"violations\"}")
    p.add_argument("--forces", metavar="ACTUATORS.csv",
                   help="check the forces F_x .. tau3 of this actuator file (e.g. those "
                        "track --forces applied), at every sample time of the motion, "
                        "instead of the model's inverse dynamics")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("sockets", help="socket axes that centre the S-joint cones at home",
                       description="The socket axes (limits.joints.socket_axis_A and "
                                   "socket_axis_B) along the middle links at the home pose, "
                                   "so that every cone is centred at home (one axis for the "
                                   "three legs: their mean), in the robot file's TOML syntax "
                                   "to paste; the angles at home and the cone use (largest "
                                   "angle / cone, with its time) of the motions (default the "
                                   "Table 1 motions about home, or --motion files) with the "
                                   "file's axes and with the proposed ones.  The robot file's "
                                   "home may lie outside its cones (that is why one asks).",
                       epilog=CONVENTIONS, formatter_class=fmt)
    _add_robot(p, singular=True)
    p.add_argument("--motion", metavar="MOTION.csv", action="append",
                   help="a motion file (repeatable; default the Table 1 motions)")
    p.add_argument("--json", metavar="OUT.json", help="write the axes and cone use as JSON")
    p.set_defaults(func=cmd_sockets)

    p = sub.add_parser("envelope", help="datasheet envelope: excursion, velocity, acceleration",
                       description="The rig's datasheet table at home: per DOF the excursion "
                                   "(moving that DOF alone, every pose on the way admissible), "
                                   "the largest velocity (speed limits) and acceleration at "
                                   "rest (force, torque and acceleration limits, gravity "
                                   "included), each with the limit that binds it.  An "
                                   "acceleration interval that is empty (gravity alone "
                                   "exceeds a force or torque limit at home) is printed "
                                   "\"none\" with the reason (JSON: null bounds and "
                                   "\"empty\": the reason); exit status 3 then, 0 otherwise, "
                                   "1 for bad input.",
                       epilog=CONVENTIONS, formatter_class=fmt)
    _add_robot(p, singular=True)
    p.add_argument("--json", metavar="OUT.json", help="write the envelope as JSON")
    p.add_argument("--out", metavar="FIG.png", help="write the combined-envelope figure")
    p.set_defaults(func=cmd_envelope)

    p = sub.add_parser("workspace", help="workspace of the parallel part: volume, slices, tilt",
                       description="The admissible set in (z, roll, pitch) at x = y = home, "
                                   "yaw = 0 (yaw is an exact symmetry): its volume [m rad^2], "
                                   "roll-pitch slices coloured by the condition number of a "
                                   "dimensionally homogeneous Jacobian with the limit that "
                                   "bounds each boundary piece, the maximum tilt per height, "
                                   "singularity loci; figures and data (CSV, NPZ) in --out.",
                       epilog=CONVENTIONS, formatter_class=fmt)
    _add_robot(p, singular=True)
    p.add_argument("--json", metavar="OUT.json", help="write the summary as JSON")
    p.add_argument("--out", metavar="DIR", help="folder for figures and data (created)")
    p.add_argument("--resolution", nargs=3, type=int, metavar=("NZ", "NROLL", "NPITCH"),
                   default=None, help="fine-grid nodes (default 48 96 96: volume within 1 %%)")
    p.add_argument("--slices", type=int, default=6, help="roll-pitch slices (default 6)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=cmd_workspace)
