"""``pp3rss loads``: the reaction forces at every joint along a motion (pp3rss.loads)."""
from __future__ import annotations

from .common import (CONVENTIONS, HelpFormatter, _about, _add_robot, _info, _robot,
                     _writable, _writable_data, motion_source, one_stdout, table_stream,
                     write_json)


def cmd_loads(args):
    from ..loads import summary_table
    from ..pipeline import loads_file
    _writable_data(args.out)
    _writable(args.json)
    one_stdout(out=args.out, json=args.json)
    robot = _robot(args)
    src = motion_source(args.motion, robot.home, args.rate)
    with _about(args.motion):
        res = loads_file(robot, src, args.out)
    print(summary_table(args.motion, res), file=table_stream(args.out, args.json))
    if args.out and str(args.out) != "-":
        _info(f"wrote {res['samples']} samples of joint loads to {args.out} "
              f"({res['wall']:.3g} s)")
    if args.json:
        write_json(args.json, {"robot": robot.params.source, "motion": str(args.motion),
                               "samples": res["samples"], "duration": res["duration"],
                               "peak": res["peak"], "rms": res["rms"]})


def joint_load_check(robot, motion):
    """``--loads`` of check and sizing: the joint-load peaks of a motion against the robot's
    ratings (pp3rss.loads.rated_summary) and their text."""
    from ..loads import rated_summary, ratings, usage_table
    from ..pipeline import loads_file
    summary = loads_file(robot, motion)
    out = rated_summary(robot, summary)
    if not ratings(robot.params):
        text = ("joint loads: the robot file gives no [limits.joints] load_A, load_B, load_M; "
                "peak |F| " + ", ".join(f"{k} {summary['peak'][k]['value']:.5g} N "
                                        f"(t = {summary['peak'][k]['t']:.6g} s)"
                                        for k in ("A1", "A2", "A3", "B1", "B2", "B3", "M")))
    else:
        text = usage_table(out["usage"])
        if out["violations"]:
            text += "\nINFEASIBLE joint loads:\n" + "\n".join(
                f"  {v}" for v in out["violations"])
    out["text"] = text
    out["peak"] = summary["peak"]
    return out


def register(sub):
    """Add ``loads`` to the subparsers ``sub``."""
    p = sub.add_parser(
        "loads", help="reaction forces at every joint along a motion: peaks and RMS",
        description="The reaction forces at every joint along a motion (a motion file, - for "
                    "standard input, or a Table 1 name), by Newton-Euler on each body, payload "
                    "and gravity included (pp3rss.loads; robot-model.md \"Joint loads\"): the "
                    "S joints at A_i, B_i and M, the middle links' axial force N_i (tension "
                    "positive), the rotary links' axis bearings (force, and moment about B "
                    "perpendicular to the axis), the piston's guide (lateral force, moment about "
                    "B) and the carriages' rails (the force components each rail carries, "
                    "moment about B); world frame, N and N m.  Prints per item the peak of its "
                    "magnitude with its time and its RMS over time (trapezoidal rule).  --out "
                    "writes every sample (columns t, F_A1_x .. F_A3_z, F_B1_x .. F_B3_z, F_M_x "
                    ".. F_M_z, N1 .. N3, F_R1_x .. M_R3_y, F_P_x, F_P_y, M_P_x, M_P_y, F_Y_x, "
                    "F_Y_z, M_Y_x .. M_Y_z, F_X_y, F_X_z, M_X_x .. M_X_z; .parquet by "
                    "extension); --json {\"peak\": {item: {\"value\", \"t\", \"unit\"}}, "
                    "\"rms\": {item: {\"value\", \"unit\"}}}.  Read and computed in chunks "
                    "(long logs in bounded memory).",
        epilog=CONVENTIONS, formatter_class=HelpFormatter)
    p.add_argument("motion", metavar="MOTION", help="motion file or Table 1 name")
    _add_robot(p, singular=True)
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ",
                   help="sample rate of a Table 1 motion [Hz] (default 1000)")
    p.add_argument("--out", metavar="LOADS.csv", help="write the joint loads of every sample")
    p.add_argument("--json", metavar="SUMMARY.json",
                   help="write the peaks and RMS as JSON (- for standard output)")
    p.set_defaults(func=cmd_loads)
