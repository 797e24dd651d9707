"""Shared pieces of the command line: the robot option, file naming of errors, outputs.

Every command module of :mod:`pp3rss.cli` uses these, so that all commands follow the same
conventions (``--robot``, ``-`` for standard input/output, outputs checked before the work and
written atomically, errors naming the file).
"""
from __future__ import annotations

import argparse
import contextlib
import sys

import numpy as np

from ..errors import Pp3rssError

CONVENTIONS = """\
conventions (robot-model.md):
  pose    x y z roll pitch yaw: M in the world frame {F} [m], ZYX Euler angles
          R = Rz(yaw) Ry(pitch) Rx(roll) [rad]; rates are Euler-angle rates
  joints  q_x q_y q_z theta1 theta2 theta3 [m, rad]: XY table, piston, coaxial rotary links
  forces  F_x F_y F_z [N], tau1 tau2 tau3 [N m]: what each actuator applies
  files   CSV with a header row, SI units, radians; robot files are TOML (SI)
  --robot defaults to the paper's robot (Table 2) everywhere
"""


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Every command's help: the description as written, and each option's help ending with
    its default where it has one (not None or False) and the help does not say it already."""

    def _get_help_string(self, action):
        text = action.help or ""
        d = action.default
        if (not action.option_strings or d is None or isinstance(d, bool)
                or d is argparse.SUPPRESS or "default" in text):
            return text
        return f"{text} (default: %(default)s)" if text else "default: %(default)s"


def _robot(args):
    from ..robot import Robot
    kw = {}
    if getattr(args, "singularity_tol", None) is not None:
        kw["singularity_tol"] = args.singularity_tol
    return Robot.from_toml(args.robot, **kw) if args.robot else Robot.paper(**kw)


def _add_robot(p, singular=False):
    p.add_argument("--robot", metavar="R.toml", help="robot file (default: the paper robot)")
    if singular:
        p.add_argument("--singularity-tol", type=float, default=None, metavar="TOL",
                       help="refuse states with |n_i.(e3 x u_i)|, |det W|/b^3 or "
                            "|cos(pitch)| below TOL (dimensionless, default 1e-3)")


def _info(msg):
    print(msg, file=sys.stderr)


# --- commands -----------------------------------------------------------------------------------

@contextlib.contextmanager
def _about(path):
    """Errors raised while processing the file ``path`` name it."""
    try:
        yield
    except Pp3rssError as exc:
        msg = str(exc)
        if str(path) == "-" or msg.startswith(str(path)):
            raise
        raise Pp3rssError(f"{path}: {msg}") from None


def _writable(*paths):
    """Refuse unwritable outputs before the work starts."""
    from ..io import check_writable
    for p in paths:
        if p is not None:
            check_writable(p)


def _writable_data(*paths):
    """Refuse unwritable data-file outputs, and extensions that are not a data format (.csv,
    .txt, .parquet), before the work starts."""
    from ..io import check_data_output
    for p in paths:
        if p is not None:
            check_data_output(p)


def parse_vector(values, deg, what):
    """Six numbers typed by the user; with ``deg`` the last three are degrees."""
    v = np.array(values, dtype=float)
    if deg:
        v[3:6] = np.radians(v[3:6])
    if not np.all(np.isfinite(v)):
        raise Pp3rssError(f"{what}: values must be finite")
    return v


def print_six(labels, unit_lin, v, deg, file=None):
    ang = np.degrees(v[3:]) if deg else v[3:]
    unit = "deg" if deg else "rad"
    print(f"{labels[0] + ' [' + unit_lin + ']':25s}: {v[0]:.9g} {v[1]:.9g} {v[2]:.9g}",
          file=file)
    print(f"{labels[1] + ' [' + unit + ']':25s}: {ang[0]:.9g} {ang[1]:.9g} {ang[2]:.9g}",
          file=file)



def motion_source(name, home, rate):
    """A motion file path, or a Table 1 motion when ``name`` is one and no such file exists."""
    from pathlib import Path

    from ..motions import TABLE1, test_motion
    if name != "-" and not Path(name).exists() and name.lower() in TABLE1:
        return test_motion(name, home, rate=rate)
    return name


def one_stdout(**outputs):
    """Refuse two outputs on standard output (``-``): ``one_stdout(out=args.out,
    json=args.json)`` names the options."""
    on = [f"--{k}" for k, v in outputs.items() if v is not None and str(v) == "-"]
    if len(on) > 1:
        raise Pp3rssError(f"{' and '.join(on)} both write to standard output (-): give one of "
                          "them a file name")


def table_stream(*outputs):
    """Where a command's readable table goes: standard output, or standard error when one of
    its machine outputs (``--json -``, ``--out -``) is written to standard output, so that
    stdout stays parseable."""
    return sys.stderr if any(p is not None and str(p) == "-" for p in outputs) else sys.stdout


#: exit status of ``simulate`` and ``track`` when the motion stopped early (written up to the stop)
EXIT_PARTIAL = 3


def write_partial(out, motion, source, exc, what="the motion"):
    """After a run that stopped early (``exc``, located at ``source``): write ``motion`` (the
    samples before the stop) to ``out`` and say so; returns :data:`EXIT_PARTIAL`."""
    from ..io import write_motion
    write_motion(out, motion)
    t = motion.t
    _info(f"pp3rss: {source}: {exc}")
    _info(f"pp3rss: wrote {what} up to the stop ({t.size} samples, t = {t[0]:.6g} .. "
          f"{t[-1]:.6g} s) to {out}; exit status {EXIT_PARTIAL}")
    return EXIT_PARTIAL


def write_json(path, data):
    """Write ``data`` as JSON (strict: no NaN or infinity) to ``path`` atomically, or to
    standard output for ``-``."""
    import json

    from ..io import atomic_write
    with atomic_write(path) as fh:
        json.dump(data, fh, indent=1, allow_nan=False)
        fh.write("\n")
