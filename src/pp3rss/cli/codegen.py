"""``pp3rss codegen``: C for a rig's own controller (pp3rss.codegen)."""
from __future__ import annotations

from .common import CONVENTIONS, HelpFormatter, _add_robot, _info, _robot


def cmd_codegen(args):
    from ..codegen import check_prefix, generate
    check_prefix(args.prefix)             # before the robot file is read: a typo fails at once
    robot = _robot(args)
    name = args.robot or "the paper robot"
    paths = generate(robot.params, args.out, prefix=args.prefix,
                     real="float" if args.float else "double", tol=robot.singularity_tol,
                     robot_name=name)
    _info(f"wrote {', '.join(p.name for p in paths)} to {args.out} "
          f"(make -C {args.out} && {args.out}/example)")
    return 0


def register(sub):
    """Add ``codegen`` to the subparsers ``sub``."""
    p = sub.add_parser(
        "codegen", help="C99 code of a robot for its own controller (ik, fk, dynamics)",
        description="Write DIR/NAME.h and DIR/NAME.c (C99: reentrant, no heap, no globals but "
                    "const data, no I/O, only <math.h>) with NAME_ik, NAME_ik_rates, "
                    "NAME_inverse_dynamics, NAME_fk and, when the robot file has limits, "
                    "NAME_admissible, the robot's parameters baked in; plus a README, a "
                    "Makefile and an example program.  The C is translated from the source of "
                    "the package's compiled kernels (pp3rss.codegen.translate).  --float: the "
                    "same API in float, its error against the double-precision model measured "
                    "with the system's C compiler and stated in the header.",
        epilog=CONVENTIONS, formatter_class=HelpFormatter)
    _add_robot(p, singular=True)
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.add_argument("--prefix", default="pp3rss", metavar="NAME",
                   help="file and function prefix, a C identifier (default pp3rss)")
    p.add_argument("--float", action="store_true",
                   help="single precision (needs a C compiler to measure the error bound)")
    p.set_defaults(func=cmd_codegen)
