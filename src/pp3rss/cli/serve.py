"""The live loop: serve."""
from __future__ import annotations

import sys

from ..errors import Pp3rssError
from .common import CONVENTIONS, HelpFormatter, _add_robot, _info, _robot, _writable, \
    _writable_data, write_json

SERVE_EPILOG = """\
set-point datagram (UDP, one per tick, 268 bytes, little-endian; robot-model.md "Live loop"):
  "PP3S", uint16 version 1, uint16 state (0 parked, 1 starting, 2 running, 3 fading,
  4 stopping, 5 e-stop), uint32 flags (1 limited, 2 telemetry stale, 4 telemetry refused,
  8 late), uint32 seq, float64 t, then 6 float64 each of q, q_dot, q_ddot, Q, pose, and
  uint32 CRC-32 (zlib) of bytes 0..263
control datagram (12 bytes): "PP3C", uint16 version 1, uint16 command (1 start, 2 stop,
  3 e-stop), uint32 CRC-32 of bytes 0..7
"""


def cmd_serve(args):
    from ..serve import config as scfg
    if args.print_config:
        cue_cfg, serve_cfg = scfg.load(args.cue)
        sys.stdout.write(scfg.to_toml(cue_cfg, serve_cfg))
        return 0
    from ..serve import serve
    from ..serve.telemetry import parse_address
    if args.setpoints is None:
        raise Pp3rssError("serve needs --setpoints udp:HOST:PORT (where the set-points go)")
    if (args.telemetry is None) == (args.replay is None):
        raise Pp3rssError("serve needs one telemetry source: --telemetry outsim:HOST:PORT or "
                          "--replay VEHICLE.csv")
    setpoints = parse_address(args.setpoints, "--setpoints", scheme="udp")
    if setpoints[1] == 0:
        raise Pp3rssError(f"--setpoints {args.setpoints}: the receiver's port cannot be 0")
    telemetry = (parse_address(args.telemetry, "--telemetry", scheme="outsim")
                 if args.telemetry else None)
    control = parse_address(args.control, "--control") if args.control else None
    text = None
    if args.text is not None:
        from ..serve.text import parse_destination
        text = parse_destination(args.text)
    view_addr = None
    if args.view is not None:
        view_addr = parse_address(args.view if ":" in args.view else f":{args.view}", "--view")
        from ..viewer.live import require_websockets
        require_websockets()
    if args.duration is not None and not args.duration > 0:
        raise Pp3rssError(f"--duration must be > 0 s, got {args.duration!r}")
    try:
        opts = int(args.outsim_opts, 16)
    except ValueError:
        raise Pp3rssError(f"--outsim-opts: not a hexadecimal number: {args.outsim_opts!r}") \
            from None
    if args.controller is not None and not args.plant:
        raise Pp3rssError("--controller: only with --plant P.toml (the simulated rig it "
                          "controls)")
    controller = args.controller or "ctc"
    from ..control import CONTROLLERS
    if controller not in CONTROLLERS:
        raise Pp3rssError(f"--controller: unknown controller {controller!r} (expected one "
                          f"of {', '.join(CONTROLLERS)})")
    if args.log:
        _writable_data(args.log)
    _writable(args.stats)
    cue_cfg, serve_cfg = scfg.load(args.cue)
    if args.rate is not None:
        serve_cfg = dict(serve_cfg)
        serve_cfg["rate"] = scfg.from_mapping({"rate": args.rate}, "--rate")["rate"]
    robot = _robot(args)
    plant = None
    if args.plant:
        from ..robot import Robot
        plant = Robot.from_toml(args.plant, singularity_tol=robot.singularity_tol)
    replay = None
    if args.replay:
        from ..cueing.vehicle import read_vehicle
        replay = read_vehicle(args.replay)

    view = {}

    def ready(server):
        if view_addr is not None:
            from ..viewer.live import LiveView
            view["page"] = LiveView(server, *view_addr)
        where = (f"OutSim on UDP {server.tel.address[0]}:{server.tel.address[1]}" if telemetry
                 else f"replay of {args.replay} ({replay.t[-1] - replay.t[0]:.4g} s)")
        ctl = (f", control on UDP {server.control_address[0]}:{server.control_address[1]}"
               if control else "")
        _info(f"serve: {server.rate:g} Hz, telemetry {where}, set-points to udp:"
              f"{setpoints[0]}:{setpoints[1]}{ctl}"
              f"{f'; simulated rig {args.plant} under {controller}' if plant else ''}"
              f"{'; live page on ' + view['page'].url if view else ''}; "
              f"Ctrl-C ramps to park and exits")
    try:
        stats = serve(robot, cue_cfg, serve_cfg, setpoints, telemetry=telemetry, replay=replay,
                      control=control, start=args.start, duration=args.duration, log=args.log,
                      messages=_info, on_ready=ready, opts=opts, frame=args.frame, plant=plant,
                      controller=controller, text=text)
    finally:
        if view:
            view["page"].close()
    if view:
        stats["view"] = view["page"].stats()
    if args.stats:
        stats["robot"] = str(robot.params.source)
        write_json(args.stats, stats)
    c = stats["compute_us"]
    tel = stats["telemetry"]
    _info(f"serve: {stats['ticks']} ticks, compute p50 {c['p50']:.0f} us, p99 {c['p99']:.0f} "
          f"us, max {c['max']:.0f} us (period {stats['period_us']:.0f} us); "
          f"{stats['deadline_misses']} late; telemetry {tel['accepted']} used, "
          f"{tel['refused']} refused, {tel['duplicates'] + tel['out_of_order']} dropped; "
          f"limiter acted on {stats['limiter']['ticks_acted']} ticks; "
          f"{stats['safety']['violations']} contract violations; final state "
          f"{stats['final_state']}")
    if "plant" in stats:
        pl = stats["plant"]
        err = pl["tracking_error"]
        _info("serve: simulated rig: tracking error max " + ", ".join(
            f"{a} {v['max']:.3g}" for a, v in err.items()) + "; saturated "
            + (", ".join(f"{a} {100 * v:.3g} %" for a, v in pl["saturation"].items() if v)
               or "never") + (f"; stopped: {pl['error']}" if pl["error"] else ""))
    return 0 if stats["safety"]["violations"] == 0 else 3


def register(sub):
    p = sub.add_parser(
        "serve", help="drive a rig live: telemetry in, actuator set-points out (UDP)",
        description="The live loop: at a fixed rate (default 1000 Hz) take the newest valid "
                    "telemetry (Live for Speed OutSim packets, or a vehicle file replayed in "
                    "real time), advance the classical washout of pp3rss cue (same "
                    "configuration, sample by sample), pass it through the causal limiter "
                    "and an independent check of every limit, and send q, q_dot, q_ddot, "
                    "the feed-forward Q and the pose as one UDP datagram per tick.  States: "
                    "parked, starting, running, fading (stale or refused telemetry: the cue "
                    "fades out, the platform goes home), stopping, e-stop; a start, stop or "
                    "e-stop comes from the control port (or --start); SIGINT and SIGTERM ramp "
                    "to the park pose and exit 0 (a second one does not skip the ramp).  "
                    "--print-config writes the [serve] table and the cueing tables with "
                    "their defaults.  Exit status 3 if a set-point broke the contract.",
        epilog=SERVE_EPILOG + CONVENTIONS, formatter_class=HelpFormatter)
    _add_robot(p)
    p.add_argument("--cue", metavar="CUE.toml",
                   help="configuration: a [serve] table and the cueing tables of pp3rss cue")
    p.add_argument("--telemetry", metavar="outsim:HOST:PORT",
                   help="receive OutSim packets on this UDP address (port 0: any free port)")
    p.add_argument("--replay", metavar="VEHICLE.csv",
                   help="stream a vehicle motion file in real time instead")
    p.add_argument("--outsim-opts", default="0", metavar="HEX",
                   help="LFS 'OutSim Opts' of the packets (hexadecimal; 0: the classic packet)")
    p.add_argument("--frame", default="world", choices=["world", "car"],
                   help="axes of OutSim's Accel and AngVel (default world)")
    p.add_argument("--setpoints", metavar="udp:HOST:PORT", help="where the set-points go")
    p.add_argument("--control", metavar="HOST:PORT",
                   help="listen for control datagrams (start, stop, e-stop) here")
    p.add_argument("--rate", type=float, metavar="HZ", help="loop rate (default serve.rate, "
                                                            "1000 Hz)")
    p.add_argument("--start", action="store_true", help="start at once (ramp home, then run)")
    p.add_argument("--log", metavar="FILE.csv",
                   help="every tick in the actuator-file columns plus state, flags, seq, pose, "
                        "telemetry used, fade, timings (CSV, or Parquet for .parquet), "
                        "written in blocks of a second")
    p.add_argument("--stats", metavar="FILE.json",
                   help="statistics: per-tick compute p50/p99/max and its parts, deadline "
                        "misses, latency from a packet's arrival to the first set-point that "
                        "uses it, refused packets, limiter activity (with --plant: tracking "
                        "error and saturation)")
    p.add_argument("--plant", metavar="P.toml",
                   help="test mode without hardware: close the loop on this robot file's "
                        "simulated rig (drives included), the plant of pp3rss track; --stats "
                        "gains its tracking error and saturation, --log its q")
    p.add_argument("--controller", metavar="ctc|pd",
                   help="the controller of the simulated rig (default ctc; pp3rss track's)")
    p.add_argument("--text", metavar="serial:PORT:BAUD|udp:HOST:PORT",
                   help="also write the set-points as text lines for DIY controllers: scaled "
                        "integers in the template serve.text (e.g. \"A<q_x:0..4095>B<q_y:0..4095>"
                        "\\n\"), serve.text_rate lines per second, to a serial port (pyserial, "
                        "the serve extra; PORT a device or a pyserial URL such as loop://) or UDP")
    p.add_argument("--view", metavar="[HOST:]PORT",
                   help="serve the live page on http://HOST:PORT/ (default host 127.0.0.1; "
                        "port 0: any free one): the robot as driven (the simulated rig with "
                        "--plant, else the set-points), its state, and start, stop and e-stop "
                        "buttons, over a WebSocket (needs the serve extra: websockets); works "
                        "offline")
    p.add_argument("--duration", type=float, metavar="S",
                   help="stop after S seconds as after a signal (ramp to park, exit)")
    p.add_argument("--print-config", action="store_true",
                   help="write the configuration (defaults, or --cue merged) and exit")
    p.set_defaults(func=cmd_serve)
