"""The core commands: motion, dynamics, ik, fk, simulate, validate, report, peaks."""
from __future__ import annotations

from ..errors import Pp3rssError
from .common import (CONVENTIONS, _about, _add_robot, _info, _robot, _writable,
                     _writable_data, one_stdout, parse_vector, print_six, table_stream,
                     write_json, write_partial)
from .common import HelpFormatter


def _command(args):
    """The command line, for the provenance sidecars."""
    return getattr(args, "command_line", None)


def _custom_parts(args):
    """Move and Sine lists of ``pp3rss motion --move/--step/--sine`` (angles in degrees with
    --deg)."""
    import numpy as np

    from ..motions import Move, Sine, dof_index

    def num(text, what):
        try:
            v = float(text)
        except ValueError:
            raise Pp3rssError(f"{what}: not a number: {text!r}") from None
        return v

    def scale(dof):
        return np.pi / 180 if args.deg and dof >= 3 else 1.0

    moves, sines = [], []
    for opt, pattern in (("move", "table1"), ("step", "step")):
        for spec in getattr(args, opt) or []:
            d = dof_index(spec[0])
            k = scale(d)
            moves.append(Move(d, num(spec[1], f"--{opt} amplitude") * k,
                              num(spec[2], f"--{opt} v_max") * k,
                              num(spec[3], f"--{opt} a_max") * k, pattern))
    for spec in args.sine or []:
        if len(spec) not in (3, 4, 5):
            raise Pp3rssError(f"--sine takes DOF AMPLITUDE FREQUENCY [PHASE [FADE]], got "
                              f"{len(spec)} values")
        d = dof_index(spec[0])
        phase = num(spec[3], "--sine phase") * (np.pi / 180 if args.deg else 1.0) \
            if len(spec) >= 4 else 0.0
        fade = num(spec[4], "--sine fade-in time") if len(spec) == 5 else None
        sines.append(Sine(d, num(spec[1], "--sine amplitude") * scale(d),
                          num(spec[2], "--sine frequency"), phase, fade))
    return moves, sines


def cmd_motion(args):
    from ..io import write_motion
    from ..motions import custom_motion, test_motion
    _writable_data(args.out)
    if args.profile == "scurve" and args.jerk is None:
        raise Pp3rssError("--profile scurve needs --jerk J (the jerk limit, m/s^3 or rad/s^3)")
    robot = _robot(args)
    moves, sines = _custom_parts(args)
    if args.name is not None and (moves or sines):
        raise Pp3rssError("give either a Table 1 motion name or --move/--step/--sine, not both")
    if args.name is not None:
        if args.duration is not None:
            raise Pp3rssError("--duration applies to custom motions (--move/--step/--sine)")
        m = test_motion(args.name, robot.home, rate=args.rate, profile=args.profile,
                        j_max=args.jerk)
    elif moves or sines:
        m = custom_motion(robot.home, moves, sines, duration=args.duration, rate=args.rate,
                          profile=args.profile, j_max=args.jerk)
    else:
        raise Pp3rssError("motion needs a Table 1 name (surge, sway, heave, roll, pitch, yaw) "
                          "or --move/--step/--sine")
    robot.inverse_kinematics(m.pose, time=m.t)      # refuse a motion the robot cannot reach
    write_motion(args.out, m)
    _info(f"wrote {m.t.size} samples ({m.t[-1]:.6g} s, every 1/{args.rate:g} s) of "
          f"'{m.name}' to {args.out}")


def cmd_dynamics(args):
    from ..pipeline import dynamics_file
    from ..provenance import write_meta
    _writable_data(args.out)
    robot = _robot(args)
    with _about(args.motion):
        r = dynamics_file(robot, args.motion, args.out)
    write_meta(args.out, robot.params, "actuators", command=_command(args))
    _info(f"wrote {r['samples']} samples of actuator motion and forces to {args.out} "
          f"({r['wall']:.3g} s)")


def cmd_ik(args):
    robot = _robot(args)
    if args.pose is not None:
        if args.motion is not None:
            raise Pp3rssError("give either --pose or a motion file, not both")
        _writable_data(args.out)
        pose = parse_vector(args.pose, args.deg, "--pose")
        q = robot.inverse_kinematics(pose, branches=args.branches)
        m = robot.singularity_measures(pose, q=q)          # of the chosen working mode
        table = table_stream(args.out)      # stderr when the joint row goes to stdout
        print_six(("q_x q_y q_z", "theta1 theta2 theta3"), "m", q, args.deg, file=table)
        print(f"{'type I  n_i.(e3 x u_i)':25s}: {' '.join(f'{x:.4g}' for x in m['type1'])}",
              file=table)
        print(f"{'type II det(W)/b^3':25s}: {float(m['type2']):.4g}", file=table)
        print(f"{'cond(W^-1 diag(k_i))':25s}: {float(m['cond']):.4g}  (condition number of the "
              "orientation part theta-dot -> Omega at fixed z, not of J)", file=table)
        try:
            robot.check_singularity(pose, q=q)
        except Pp3rssError as exc:
            print(f"note: {exc}", file=table)
        if args.out is not None:
            import numpy as np

            from ..io import write_joints
            from ..provenance import write_meta
            write_joints(args.out, np.zeros(1), q[None])
            write_meta(args.out, robot.params, "joints", branches=args.branches,
                       command=_command(args))
            _info(f"wrote the joint coordinates (one row, t = 0) to {args.out}")
        return
    if args.motion is None or args.out is None:
        raise Pp3rssError("ik needs either --pose X Y Z ROLL PITCH YAW, or MOTION.csv --out FILE")
    from ..pipeline import joints_file
    from ..provenance import write_meta
    _writable_data(args.out)
    with _about(args.motion):
        r = joints_file(robot, args.motion, args.out, branches=args.branches)
    write_meta(args.out, robot.params, "joints", branches=args.branches,
               command=_command(args))
    _info(f"wrote {r['samples']} samples of joint coordinates to {args.out} ({r['wall']:.3g} s)")


def cmd_fk(args):
    robot = _robot(args)
    guess = None if args.guess is None else parse_vector(args.guess, args.deg, "--guess")
    if args.q is not None:
        q = parse_vector(args.q, args.deg, "--q")
        pose = robot.forward_kinematics(q, guess=guess, branches=args.branches)
        print_six(("x y z", "roll pitch yaw"), "m", pose, args.deg)
        return
    if args.joints is None or args.out is None:
        raise Pp3rssError("fk needs either --q QX QY QZ TH1 TH2 TH3, or JOINTS.csv --out FILE")
    from ..pipeline import poses_file
    from ..provenance import check_meta
    _writable_data(args.out)
    branches = args.branches if args.ignore_meta else \
        check_meta(args.joints, robot.params, args.branches)
    if branches is not None and args.branches is None:
        _info(f"{args.joints}: working mode {branches} (from its sidecar)")
    with _about(args.joints):
        r = poses_file(robot, args.joints, args.out, guess=guess, branches=branches)
    _info(f"wrote {r['samples']} poses to {args.out} ({r['wall']:.3g} s)")


def _accuracy_note(t):
    import numpy as np
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    return (f"open loop: forces linear between samples (dt = {dt:.3g} s), so the motion "
            f"deviates from the one the forces came from by O(dt) where forces jump between "
            f"samples and O(dt^2) where they are smooth")


def cmd_simulate(args):
    from ..drives import has_drives
    from ..io import read_actuators, write_motion
    from ..provenance import check_meta
    from ..simulate import simulate
    _writable_data(args.out)
    robot = _robot(args)
    if not args.ignore_meta:
        mode = check_meta(args.forces, robot.params)
        if mode is not None and list(mode) != [int(x) for x in robot.params.branches]:
            _info(f"{args.forces}: working mode {mode} (from its sidecar)")
            robot = robot.in_mode(mode)
    d = read_actuators(args.forces)
    if has_drives(robot.params) and not args.rotor_inertia:
        _info(f"pp3rss: note: {robot.params.source} has drives; their reflected rotor inertia "
              "is not in M (the forces are the joints' F, as `pp3rss dynamics` gives them); "
              "--rotor-inertia adds ratio^2 J_r for forces taken before the rotors")
    guess = None if args.guess is None else parse_vector(args.guess, args.deg, "--guess")
    try:
        sim = simulate(robot, d["t"], d["Q"], d["q"][0], d["qdot"][0], rtol=args.rtol,
                       atol=args.atol, method=args.method, guess=guess,
                       integrator=args.integrator, rotor_inertia=args.rotor_inertia)
    except Pp3rssError as exc:
        partial = getattr(exc, "simulation", None)
        if partial is None:
            with _about(args.forces):
                raise
        return write_partial(args.out, partial.motion, args.forces, exc)
    write_motion(args.out, sim.motion)
    st = sim.stats
    _info(f"simulated {st['simulated_time']:.4g} s in {st['wall_time']:.3g} s "
          f"({st['integrator']}, {st['steps']} steps, {st['rhs_evaluations']} evaluations); "
          f"wrote {args.out}")
    _info(_accuracy_note(sim.t))


def _ours_forward(robot, act):
    """The joint coordinates (N, 6) that ``pp3rss simulate`` reaches under the actuator motion's
    own forces from its first state (MuJoCo's forward run is compared with them too)."""
    def run():
        from ..simulate import simulate
        return simulate(robot, act.t, act.Q, act.q[0], act.qdot[0]).q
    return run


def cmd_validate(args):
    from pathlib import Path

    from ..analysis import actuator_motion
    from ..io import write_actuators
    from ..motions import motions_named
    from ..provenance import write_meta
    from ..validation import engine_names, format_comparison, run_engine
    _writable(args.json)
    _writable_data(args.out)
    one_stdout(out=args.out, json=args.json)
    table = table_stream(args.json, args.out)
    robot = _robot(args)
    engines = engine_names(args.engine)
    motions = motions_named(args.motion, robot.home, rate=args.rate)
    summary = {"robot": robot.params.source, "results": []}
    outs = {}
    if args.out:
        # one file per motion and engine; motions of the same file name (m.csv from two
        # folders) get their position in the list, so that no output overwrites another
        out = Path(args.out)
        if str(args.out) == "-" and len(motions) * len(engines) > 1:
            raise Pp3rssError(f"--out - takes one motion and one engine ({len(motions)} "
                              f"motions x {len(engines)} engines here): give a file name, "
                              "from which one file per motion and engine is named")
        stems = [Path(m.name).stem for m in motions]
        for i, m in enumerate(motions):
            stem = stems[i] if stems.count(stems[i]) == 1 else f"{stems[i]}-{i + 1}"
            for e in engines:
                outs[i, e] = out if len(motions) * len(engines) == 1 else \
                    out.with_name(f"{out.stem}-{stem}-{e}{out.suffix}")
        _writable_data(*outs.values())
    for i, m in enumerate(motions):
        with _about(m.source or m.name):
            act = actuator_motion(robot, m)
        for e in engines:
            _info(f"running {e} on '{m.name}' ({m.t.size} samples) ...")
            with _about(m.source or m.name):
                c = run_engine(e, robot.params, m, act.Q, step=args.step,
                               ours_forward=_ours_forward(robot, act) if e == "mujoco" else None)
            print(format_comparison(c, m.name), file=table)
            print(file=table)
            if args.out:
                write_actuators(outs[i, e], act.t, act.q, act.qdot, act.qddot, c.Q_engine,
                                params=robot.params)
                write_meta(outs[i, e], robot.params, "actuators", command=_command(args))
                _info(f"wrote {e}'s actuator forces for {m.source or m.name} to {outs[i, e]}")
            summary["results"].append({"motion": m.name, **c.to_dict()})
    if args.json:
        write_json(args.json, summary)


def cmd_report(args):
    from ..analysis import peak_table
    from ..report import build_report
    from ..validation import engine_names
    robot = _robot(args)
    engines = () if args.engine == "none" else engine_names(args.engine)
    summary = build_report(robot, out=args.out, engines=engines, rate=args.rate,
                           step=args.step, log=_info, motion_files=args.motion or ())
    peaks = {name: v["sizing"]["peak"] for name, v in summary["motions"].items()}
    print(peak_table(peaks, f"peak |actuator force/torque| per motion, robot: "
                            f"{robot.params.source}"))
    for e in engines:
        print(f"{e}: max error relative to peak over all motions and actuators "
              f"{summary['worst'][e]:.2e}")
    print(f"report: {args.out}/report.md and {args.out}/index.html")


def cmd_peaks(args):
    from ..analysis import actuator_motion, peak_table, sizing
    from ..motions import TABLE1, test_motion
    robot = _robot(args)
    peaks = {name: sizing(actuator_motion(robot, test_motion(name, robot.home,
                                                             rate=args.rate)))["peak"]
             for name in TABLE1}
    print(peak_table(peaks, f"peak |actuator force/torque| per Table 1 motion, robot: "
                            f"{robot.params.source}"))

# --- parser -------------------------------------------------------------------------------------

#: what the chunked commands (dynamics, ik, fk) say about --out -
STREAMED = ("  With --out - (standard output) rows are sent as they are computed: an error "
            "further on in the file (a NaN, an unreachable or singular sample) stops the output "
            "part-way, with exit status 1 and the error on stderr (standard output cannot be "
            "taken back); a file appears only when every sample succeeds.")

def register(sub):
    """Add the core commands to the subparsers ``sub``."""
    fmt = HelpFormatter

    p = sub.add_parser("motion", help="write a Table 1 test motion or a custom one (motion file)",
                       description="Write one of the paper's Table 1 test motions about the "
                                   "robot's home pose (home -> +A -> home -> -A -> home, "
                                   "rest-to-rest moves), or a custom motion: --move and --step "
                                   "(rest-to-rest moves of one DOF with your amplitude, v_max "
                                   "and a_max) and --sine, each repeatable, several DOFs at "
                                   "once, all starting at t = 0.  Exact rates and "
                                   "accelerations; samples at k / rate, ending on the sample "
                                   "grid (the final pose held to the next grid point).  "
                                   "Example: pp3rss motion --move z 0.05 0.1 0.5 --sine yaw "
                                   "10 0.5 --deg --duration 8 --out m.csv",
                       epilog=CONVENTIONS, formatter_class=fmt)
    p.add_argument("name", nargs="?", help="surge, sway, heave, roll, pitch or yaw (Table 1)")
    p.add_argument("--move", nargs=4, action="append", metavar=("DOF", "A", "V_MAX", "A_MAX"),
                   help="DOF (x y z roll pitch yaw; surge sway heave are x y z) through "
                        "home -> +A -> home -> -A -> home "
                        "(the Table 1 pattern) at v_max, a_max [m, m/s, m/s^2 or rad, rad/s, "
                        "rad/s^2; deg with --deg]")
    p.add_argument("--step", nargs=4, action="append", metavar=("DOF", "A", "V_MAX", "A_MAX"),
                   help="DOF from home to home + A, then held")
    p.add_argument("--sine", nargs="+", action="append", metavar="V",
                   help="DOF AMPLITUDE FREQUENCY [PHASE [FADE]]: A g(t) sin(2 pi f t + "
                        "phase) added to the DOF [m or rad (deg with --deg), Hz, rad (deg), "
                        "s]; the amplitude fades in from rest over FADE seconds (default one "
                        "period 1/f; 0: the plain sine, which starts moving)")
    p.add_argument("--duration", type=float, metavar="T",
                   help="length [s] of a custom motion (default: its longest move; required "
                        "for sines only)")
    p.add_argument("--deg", action="store_true",
                   help="angular amplitudes, rates, accelerations and phases in degrees")
    _add_robot(p)
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ",
                   help="sample rate [Hz] (default 1000)")
    p.add_argument("--profile", choices=["trapezoid", "scurve"], default="trapezoid",
                   help="velocity profile: the paper's trapezoid (default) or jerk-limited")
    p.add_argument("--jerk", type=float, default=None, metavar="J",
                   help="jerk limit for --profile scurve [m/s^3 or rad/s^3]")
    p.add_argument("--out", required=True, metavar="motion.csv", help="the motion file to write")
    p.set_defaults(func=cmd_motion)

    p = sub.add_parser("dynamics", help="inverse dynamics of a motion file -> actuator file",
                       description="Actuator positions, rates, accelerations and the forces and "
                                   "torques (Gibbs-Appell, eq. 16) that make the platform follow "
                                   "a motion.  Motion files without rate columns are "
                                   "differentiated numerically (a warning says so).  Read, "
                                   "computed and written in chunks (memory does not grow with "
                                   "the motion); .parquet in or out by extension (.csv or .txt "
                                   "CSV; other extensions are refused).  The actuator "
                                   "file gets a sidecar FILE.meta.json (robot, working mode, "
                                   "version) that fk and simulate check." + STREAMED,
                       epilog=CONVENTIONS, formatter_class=fmt)
    p.add_argument("motion", metavar="motion.csv")
    _add_robot(p, singular=True)
    p.add_argument("--out", required=True, metavar="actuators.csv",
                   help="the actuator file to write")
    p.set_defaults(func=cmd_dynamics)

    p = sub.add_parser("ik", help="inverse kinematics of a pose or a motion file",
                       description="Joint coordinates of one pose (--pose; with --out also "
                                   "written as a one-row joint file at t = 0) or of every "
                                   "sample of a motion file (continuous theta_i).  Joint "
                                   "files get a sidecar FILE.meta.json (robot, working mode).  "
                                   "The condition number printed is that of W^-1 diag(k_i), "
                                   "the orientation part (theta-dot -> Omega at fixed z), not "
                                   "that of J.  A motion file is read, computed and written in "
                                   "chunks (bounded memory)." + STREAMED,
                       epilog=CONVENTIONS, formatter_class=fmt)
    p.add_argument("motion", nargs="?", metavar="motion.csv")
    p.add_argument("--pose", nargs=6, type=float, metavar="V",
                   help="x y z [m] roll pitch yaw [rad, or deg with --deg]")
    p.add_argument("--deg", action="store_true", help="angles typed and printed in degrees")
    p.add_argument("--branches", nargs=3, type=int, choices=[-1, 1], metavar="S",
                   help="working mode s_1 s_2 s_3 (default: the robot's)")
    _add_robot(p, singular=True)
    p.add_argument("--out", metavar="joints.csv",
                   help="the joint file to write (needed with a motion file; - for standard "
                        "output)")
    p.set_defaults(func=cmd_ik)

    p = sub.add_parser("fk", help="forward kinematics of joint values or a joint file",
                       description="Platform pose from actuator coordinates, by Newton's method "
                                   "from --guess (default: home turned by the yaw that the "
                                   "theta_i have turned) or, along a file, from the "
                                   "extrapolation of the two samples before.  A joint file with "
                                   "its rate columns (as ik writes it) is read, computed and "
                                   "written in chunks (bounded memory); one without them is "
                                   "read whole (its rates are finite differences of the poses).  "
                                   "With rate columns, a sample within --singularity-tol of "
                                   "a singularity is refused (its pose rates would be "
                                   "meaningless); lower the tolerance to study such motions."
                                   + STREAMED,
                       epilog=CONVENTIONS, formatter_class=fmt)
    p.add_argument("joints", nargs="?", metavar="joints.csv",
                   help="CSV with t, q_x ... theta3 (and optionally the rate columns)")
    p.add_argument("--q", nargs=6, type=float, metavar="V",
                   help="q_x q_y q_z [m] theta1 theta2 theta3 [rad, or deg with --deg]")
    p.add_argument("--guess", nargs=6, type=float, metavar="V",
                   help="starting pose (default: home with the yaw read from the theta_i)")
    p.add_argument("--deg", action="store_true", help="angles typed and printed in degrees")
    p.add_argument("--branches", nargs=3, type=int, choices=[-1, 1], metavar="S",
                   help="working mode (default: the joint file's sidecar's, else the robot's)")
    p.add_argument("--ignore-meta", action="store_true",
                   help="do not check the joint file's sidecar (FILE.meta.json: the robot "
                        "and working mode that made it; another robot is an error)")
    _add_robot(p, singular=True)
    p.add_argument("--out", metavar="motion.csv",
                   help="the motion file to write (needed with a joint file; - for standard "
                        "output)")
    p.set_defaults(func=cmd_fk)

    p = sub.add_parser("simulate", help="forward dynamics: platform motion under actuator forces",
                       description="Integrate the robot's motion under the actuator forces of an "
                                   "actuator file (e.g. the output of `pp3rss dynamics`).  The "
                                   "initial state is the first row's q and q_dot; forces are "
                                   "interpolated LINEARLY between samples (a force that jumps "
                                   "between two samples is smeared over that interval); the "
                                   "output is a motion file (pose, Euler-angle rates and "
                                   "accelerations) at the input's sample times.  Accuracy "
                                   "(open loop): the motion deviates from the one the forces "
                                   "were computed for by O(dt) where the forces jump between "
                                   "samples (trapezoidal profiles) and O(dt^2) where they are "
                                   "smooth, dt the sample interval.  If the simulation stops "
                                   "early (singularity, workspace left, integrator failure) "
                                   "the motion up to the stop is written, the message says "
                                   "where and why, and the exit status is 3 (1: an error, "
                                   "nothing written).  An actuator file's sidecar "
                                   "(FILE.meta.json) is checked: made with another robot is "
                                   "an error.  Use - for standard input/output: pp3rss "
                                   "dynamics m.csv --out - | pp3rss simulate --forces - --out "
                                   "sim.csv",
                       epilog=CONVENTIONS, formatter_class=fmt)
    p.add_argument("--forces", required=True, metavar="actuators.csv",
                   help="actuator file: t, q, q_dot (first row used), F_x ... tau3")
    _add_robot(p, singular=True)
    p.add_argument("--rtol", type=float, default=1e-9, help="relative tolerance (default 1e-9)")
    p.add_argument("--atol", type=float, default=1e-12,
                   help="absolute tolerance [m, rad, m/s, rad/s] (default 1e-12)")
    p.add_argument("--method", default="RK45",
                   choices=["RK45", "DOP853", "RK23", "Radau", "BDF", "LSODA"],
                   help="Runge-Kutta method (default RK45: the compiled loop; the others "
                        "through scipy.integrate.solve_ivp)")
    p.add_argument("--integrator", default="auto", choices=["auto", "compiled", "scipy"],
                   help="auto (default: the compiled RK45 loop for RK45, scipy otherwise), "
                        "compiled, or scipy (solve_ivp per sample interval, the reference)")
    p.add_argument("--rotor-inertia", action="store_true",
                   help="put the drives' reflected rotor inertia ratio^2 J_r on M's diagonal "
                        "(robot files with [drives.*]); the forces are then each drive's "
                        "force before its rotor, F + ratio^2 J_r q-ddot, not the F of "
                        "`pp3rss dynamics`")
    p.add_argument("--guess", nargs=6, type=float, metavar="V",
                   help="pose near the initial configuration (default: home with the yaw "
                        "read from the theta_i); picks the assembly mode")
    p.add_argument("--deg", action="store_true", help="--guess angles in degrees")
    p.add_argument("--ignore-meta", action="store_true",
                   help="do not check the actuator file's sidecar (FILE.meta.json)")
    p.add_argument("--out", required=True, metavar="motion.csv", help="the motion file to write")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("validate", help="compare our forces with Pinocchio, Exudyn, MuJoCo",
                       description="Run an independent multibody engine on motions and compare "
                                   "its actuator forces with our Gibbs-Appell result: per "
                                   "actuator the peak, MSE, max absolute error and max error "
                                   "relative to the peak; MuJoCo (the model `pp3rss export "
                                   "--format mjcf` writes) also runs forward, driven by our "
                                   "forces, and its motion is compared with the motion, within "
                                   "its own error from step and loop time-constant halving.  "
                                   "Default: all six Table 1 motions with the paper robot, "
                                   "every engine.",
                       epilog=CONVENTIONS, formatter_class=fmt)
    p.add_argument("--engine", default="all",
                   help="exudyn, pinocchio, mujoco or all (default)")
    _add_robot(p, singular=True)
    p.add_argument("--motion", action="append", metavar="M",
                   help="a motion file or a Table 1 name (repeatable; default all six)")
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ",
                   help="sample rate of Table 1 motions [Hz]")
    p.add_argument("--step", type=float, default=None, metavar="H",
                   help="Exudyn integrator step [s], fitted to the samples (default: chosen "
                        "per motion from 1e-3, 5e-4, 2.5e-4 by Exudyn's own convergence); also "
                        "the step of MuJoCo's forward check (default 1e-3, then halved)")
    p.add_argument("--out", metavar="engine.csv",
                   help="the engine's actuator file (with several motions/engines, one file "
                        "each: engine-MOTION-ENGINE.csv; motion files of the same name get "
                        "their position in the list: engine-m-1-exudyn.csv, "
                        "engine-m-2-exudyn.csv; each file written is named on stderr)")
    p.add_argument("--json", metavar="summary.json",
                   help="write the metrics as JSON (- for standard output; the tables then go "
                        "to standard error)")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("report", help="the analysis report: six motions, engines, figures",
                       description="Run the six Table 1 motions for a robot through our model "
                                   "and the engines and write DIR/report.md and the same as a "
                                   "page, DIR/index.html (verdicts, the robot's 3D view and one "
                                   "animation page per motion), with figures (PNG), "
                                   "the Table 3 analogue, a sizing table, the power balance, "
                                   "the parameters and software versions, and the CSVs behind "
                                   "them.",
                       epilog=CONVENTIONS, formatter_class=fmt)
    _add_robot(p, singular=True)
    p.add_argument("--out", default="report", metavar="DIR", help="output folder (report/)")
    p.add_argument("--engine", default="all",
                   help="exudyn, pinocchio, mujoco, all (default) or none")
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ",
                   help="sample rate [Hz] of the Table 1 motions")
    p.add_argument("--step", type=float, default=None, metavar="H",
                   help="Exudyn integrator step [s] (default: chosen per motion, see validate)")
    p.add_argument("--motion", action="append", metavar="FILE",
                   help="also analyse this motion file (repeatable): forces, sizing, margins "
                        "and the engines' comparison, after the Table 1 motions")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("peaks", help="table of peak actuator forces for the Table 1 motions",
                       epilog=CONVENTIONS, formatter_class=fmt)
    _add_robot(p, singular=True)
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ",
                   help="sample rate [Hz] of the Table 1 motions")
    p.set_defaults(func=cmd_peaks)


