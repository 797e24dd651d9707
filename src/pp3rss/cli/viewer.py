"""The viewer command: animate (a self-contained HTML page, or an MP4/GIF video)."""
from __future__ import annotations

import argparse

from ..errors import Pp3rssError
from .common import CONVENTIONS, _about, _add_robot, _info, _robot
from .common import HelpFormatter


def _size(text):
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, e.g. 1280x720, "
                                         f"got {text!r}") from None
    return w, h


def cmd_animate(args):
    from ..io import read_motion
    from ..viewer import animate, output_format, read_forces
    output_format(args.out)                 # refuse an unknown extension before any work
    robot = _robot(args)
    motion = read_motion(args.motion)
    forces = None
    if args.forces:
        with _about(args.forces):
            forces = read_forces(args.forces)
    try:
        info = animate(robot, motion, args.out, forces=forces, fps=args.fps, size=args.size,
                       progress=not args.quiet)
    except Pp3rssError as exc:          # errors of the motion's samples name the motion file
        msg = str(exc)
        if any(msg.startswith(str(f)) for f in (args.motion, args.forces, args.out) if f) \
                or msg.startswith("--") or args.motion == "-":
            raise
        raise Pp3rssError(f"{args.motion}: {msg}") from None
    extra = f", {info['frames']} frames at {args.fps:g} fps" if "frames" in info else ""
    _info(f"wrote {args.out} ({info['bytes'] / 1e6:.2f} MB{extra}): {motion.t.size} samples, "
          f"{motion.t[-1] - motion.t[0]:.4g} s")


def register(sub):
    """Add the viewer commands to the subparsers ``sub``."""
    fmt = HelpFormatter
    p = sub.add_parser(
        "animate", help="see a motion: 3D page (.html) or video (.mp4, .gif)",
        description="Show the robot moving along a motion file.  FILE.html: one self-contained "
                    "page (works offline, from file://) with a WebGL view of the whole robot "
                    "(orbit/zoom/pan), play/pause, time slider, speed, and the actuator "
                    "positions and forces over time; window.pp3rss is a scripting hook "
                    "(setTime, points, play, pause).  FILE.mp4 / FILE.gif: the same scene as a "
                    "video (matplotlib; needs pip install 'pp3rss[viewer]').  Forces are the "
                    "Gibbs-Appell inverse dynamics of the motion unless --forces gives an "
                    "actuator file of the same motion.",
        epilog=CONVENTIONS, formatter_class=fmt)
    p.add_argument("motion", metavar="MOTION.csv", help="motion file (- for standard input)")
    _add_robot(p, singular=True)
    p.add_argument("--forces", metavar="ACTUATORS.csv",
                   help="actuator file of the same motion (same times; e.g. from pp3rss "
                        "dynamics or validate --out) whose forces are plotted")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="output: .html (page), .mp4 or .gif (video)")
    p.add_argument("--fps", type=float, default=30.0,
                   help="video frame rate [1/s] (default 30; GIF delays are in 1/100 s)")
    p.add_argument("--size", type=_size, default=(1280, 720), metavar="WxH",
                   help="video size in pixels (default 1280x720; even numbers for MP4)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_animate)

