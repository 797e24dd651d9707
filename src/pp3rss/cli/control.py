"""``pp3rss track``: closed-loop tracking of a motion by a plant under a controller."""
from __future__ import annotations

from ..errors import Pp3rssError
from .common import (CONVENTIONS, _about, _add_robot, _info, _robot, _writable,
                     _writable_data, one_stdout, table_stream, write_json, write_partial)
from .common import HelpFormatter


def _print_metrics(res, file=None):
    """The metrics table, on ``file`` (default standard output)."""
    m = res.metrics

    def out(text):
        print(text, file=file)
    out(f"{'DOF':6s}{'RMS error':>14s}{'max error':>14s}")
    for dof, v in m["pose_error"].items():
        unit = "m" if dof in ("x", "y", "z") else "rad"
        out(f"{dof:6s}{v['rms']:14.4g}{v['max']:14.4g}  {unit}")
    out(f"{'joint':7s}{'RMS error':>13s}{'max error':>14s}{'peak |u|':>14s}{'RMS u':>14s}")
    for a, v in m["joint_error"].items():
        eff = m.get("effort", {}).get(a, {"peak": float("nan"), "rms": float("nan")})
        out(f"{a:7s}{v['rms']:13.4g}{v['max']:14.4g}{eff['peak']:14.5g}{eff['rms']:14.5g}")
    if "saturation" in m:
        s = m["saturation"]
        out(f"saturated {s['time']:.4g} s ({100 * s['fraction']:.3g} % of the run)"
            + ("; " + ", ".join(f"{a} {v:.4g} s" for a, v in s["per_actuator"].items() if v)
               if s["time"] else ""))
    if "limits_exceeded" in m:
        bad = m["limits_exceeded"]
        if not bad:
            out("no limit of the plant exceeded (check of its motion with the forces applied)")
        for v in bad:
            where = "over the run" if v["t"] is None else f"worst at t = {v['t']:.6g} s"
            out(f"limit exceeded: {v['actuator']} {v['limit']} {v['value']:.6g} > "
                f"{v['bound']:.6g} ({where})")


def cmd_track(args):
    from ..control import CONTROLLERS, parse_gains, parse_noise, track
    from ..io import read_motion, write_motion
    from ..robot import Robot
    if args.controller not in CONTROLLERS:
        raise Pp3rssError(f"--controller: unknown controller {args.controller!r} (expected one "
                          f"of {', '.join(CONTROLLERS)})")
    gains, noise = parse_gains(args.gains), parse_noise(args.noise)    # messages name them
    _writable(args.json, args.plot)
    _writable_data(args.out, args.forces)
    one_stdout(out=args.out, json=args.json, plot=args.plot, forces=args.forces)
    model = _robot(args)
    plant = None
    if args.plant:
        plant = Robot.from_toml(args.plant, singularity_tol=model.singularity_tol)
    motion = read_motion(args.motion)

    def notes(res):
        for note in res.notes:
            _info(f"pp3rss: note: {note}")
    try:
        res = track(model, motion, plant=plant, controller=args.controller, rate=args.rate,
                    gains=gains, noise=noise, delay=args.delay, seed=args.seed,
                    saturate=not args.no_saturation)
    except Pp3rssError as exc:
        partial = getattr(exc, "result", None)
        if partial is None:
            with _about(args.motion):
                raise
        # the run up to the stop: its motion, and the metrics and figure over what it reached
        notes(partial)
        status = write_partial(args.out, partial.motion, args.motion, exc,
                               what="the plant's motion")
        _forces(args, partial, plant or model)
        _outputs(args, partial, model, plant, stopped=str(exc))
        return status
    notes(res)
    write_motion(args.out, res.motion)
    _forces(args, res, plant or model)
    st = res.stats
    _info(f"tracked {res.t[-1] - res.t[0]:.4g} s of motion ({st['control_steps']} control steps "
          f"of {args.controller} at {args.rate:g} Hz) in {st['wall_time']:.3g} s of wall time "
          f"(the first run after an install or upgrade includes compiling the kernels; the "
          f"control law {1e6 * st['controller_time_per_step']:.3g} us per step); wrote "
          f"{args.out}")
    _outputs(args, res, model, plant)


def _forces(args, res, plant):
    """--forces: the actuator file of the plant's joint motion and the forces applied
    (:func:`pp3rss.control.applied_forces`), with its motor columns when it has drives."""
    if not args.forces:
        return
    from ..control import applied_forces
    from ..io import write_actuators
    write_actuators(args.forces, res.t, res.q, res.qdot, res.qddot, applied_forces(res, plant),
                    params=plant.params)
    if str(args.forces) != "-":
        _info(f"wrote the forces applied to {args.forces}")


def _outputs(args, res, model, plant, stopped=None):
    """The metrics table (stdout, or stderr when --out or --json is -), --json and --plot of a
    run; ``stopped``: why a run ended early (in the JSON, null for a complete run)."""
    from ..control import plot_tracking
    from ..io import atomic_write
    _print_metrics(res, table_stream(args.json, args.out, args.forces))
    if args.json:
        out = {"controller": args.controller, "rate": args.rate, "delay": args.delay,
               "robot": model.params.source, "plant": (plant or model).params.source,
               "stopped": stopped, "samples": int(res.t.size),
               "t_end": float(res.t[-1]), "notes": res.notes, **res.metrics,
               "stats": res.stats}
        write_json(args.json, out)
        if str(args.json) != "-":
            _info(f"wrote {args.json}")
    if args.plot:
        with atomic_write(args.plot, "wb") as fh:
            plot_tracking(res, fh)
        _info(f"wrote the tracking figure to {args.plot}")


def register(sub):
    """Add ``track`` to the subparsers ``sub``."""
    p = sub.add_parser(
        "track", help="closed-loop tracking: a plant follows a motion under a controller",
        description="Closed-loop simulation (pp3rss.control): the plant (default the model "
                    "itself; --plant another robot file: heavier, other geometry, ...) follows "
                    "the motion under a controller that runs at --rate with a zero-order hold: "
                    "ctc, computed torque with the model, u = M(q) (q_r'' + K_d e' + K_p e) + "
                    "h(q, q'), or pd, independent joint PD with gravity compensation, u = D "
                    "(K_p e + K_d e') + G(q), D_j = 1/(M^-1)_jj at home; e = q_r - q in joint "
                    "space, q_r the model's inverse kinematics of the motion.  Measurements: "
                    "the plant's joint state delayed by --delay plus Gaussian noise (--noise, "
                    "--seed).  Forces saturate at the plant's [limits.*] force/torque and, "
                    "with drives, the motor's peak torque-speed curve (by check's motor_peak "
                    "model: friction and efficiency included); "
                    "with drives the plant and the model include the reflected rotor inertia "
                    "ratio^2 J_r.  Output: the plant's motion file at the motion's sample "
                    "times, a table of RMS and max pose and joint errors, peak and RMS effort "
                    "and the time saturated, and every limit of the plant that its motion "
                    "with the forces applied exceeds (check --forces of --out and --forces); "
                    "--json the same metrics; --plot the figure of "
                    "desired vs achieved and the errors.  A plant that stops at a singularity "
                    "writes the motion up to the stop, with the metrics and figure of what it "
                    "reached, and exits with status 3.  Example: "
                    "pp3rss track yaw.csv --plant heavy.toml --controller pd --out sim.csv "
                    "--json metrics.json --plot track.png",
        epilog=CONVENTIONS, formatter_class=HelpFormatter)
    p.add_argument("motion", metavar="MOTION.csv", help="the desired motion (motion file)")
    _add_robot(p, singular=True)
    p.add_argument("--plant", metavar="PLANT.toml",
                   help="robot file of the plant (default: the model, --robot)")
    p.add_argument("--controller", default="ctc", metavar="ctc|pd",
                   help="ctc (computed torque, default) or pd (independent joint PD with "
                        "gravity compensation)")
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ",
                   help="control rate [Hz] (default 1000)")
    p.add_argument("--gains", type=float, nargs="+", metavar="K",
                   help="K_p K_d for every joint, or six K_p then six K_d [1/s^2, 1/s] (the "
                        "same units for both controllers; default critically damped at 10 "
                        "Hz: 3948 125.7)")
    p.add_argument("--noise", type=float, nargs="+", metavar="SIGMA",
                   help="measurement noise: sigma of q and of q-dot for every joint [m or rad; "
                        "m/s or rad/s], or six of each (default none)")
    p.add_argument("--seed", type=int, default=0, help="seed of the noise (default 0)")
    p.add_argument("--delay", type=float, default=0.0, metavar="S",
                   help="measurement delay [s] (default 0)")
    p.add_argument("--no-saturation", action="store_true",
                   help="do not clip the forces at the plant's limits")
    p.add_argument("--out", required=True, metavar="SIM.csv", help="the plant's motion file")
    p.add_argument("--forces", metavar="ACTUATORS.csv",
                   help="write the forces applied (F_x .. tau3 on the mechanism, held at each "
                        "sample; with drives less the rotors' inertia, and the motor columns) "
                        "with the plant's q, q-dot, q-ddot as an actuator file: check --forces "
                        "and animate --forces take it")
    p.add_argument("--json", metavar="METRICS.json", help="write the metrics as JSON")
    p.add_argument("--plot", metavar="FIG.png", help="figure: desired vs achieved, errors")
    p.set_defaults(func=cmd_track)
