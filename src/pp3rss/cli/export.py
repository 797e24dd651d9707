"""``pp3rss export``: the robot as a model for other tools (pp3rss.export)."""
from __future__ import annotations

from .common import CONVENTIONS, HelpFormatter, _add_robot, _info, _robot, _writable, parse_vector


def cmd_export(args):
    from ..export import export
    _writable(args.out)
    robot = _robot(args)
    poses = [parse_vector(v, args.deg, f"--pose {k}") for k, v in enumerate(args.pose or [], 1)]
    export(robot.params, args.out, fmt=args.format, poses=poses)
    if str(args.out) != "-":
        _info(f"wrote the {args.format.upper()} model of {robot.params.source} to {args.out} "
              f"(keyframes home{''.join(f', pose{k}' for k in range(1, len(poses) + 1))})")


def register(sub):
    """Add ``export`` to the subparsers ``sub``."""
    p = sub.add_parser(
        "export", help="the robot as a MuJoCo model (MJCF)",
        description="Write the robot file as a MuJoCo model (MJCF): X and Y carriages and the "
                    "piston as slide joints (ranges from the strokes), the coaxial rotary links "
                    "as hinges, the middle links and the platform on ball joints, the three "
                    "loops closed at B_i by equality constraints, full inertias with their "
                    "centres of mass, the payload, gravity; motors q_x, q_y, q_z, theta1..3 "
                    "(gear 1: the control is the force [N] or torque [N m]); capsules with the "
                    "clearance radii; site M at the platform centre with the axes of {M}; "
                    "keyframes home and pose1, pose2 ... for each --pose.  The model, the "
                    "constraint softness chosen and why: pydoc pp3rss.engines.mujoco_engine.",
        epilog=CONVENTIONS, formatter_class=HelpFormatter)
    _add_robot(p)
    p.add_argument("--format", default="mjcf", choices=["mjcf"], help="mjcf (default)")
    p.add_argument("--out", required=True, metavar="rig.xml",
                   help="the model file (- for standard output)")
    p.add_argument("--pose", action="append", nargs=6, type=float,
                   metavar=("X", "Y", "Z", "ROLL", "PITCH", "YAW"),
                   help="a keyframe pose (repeatable): m and rad (degrees with --deg)")
    p.add_argument("--deg", action="store_true", help="--pose angles in degrees")
    p.set_defaults(func=cmd_export)
