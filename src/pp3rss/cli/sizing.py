"""``pp3rss sizing``: actuator sizing figures and margins along a user's own motions."""
from __future__ import annotations

from .common import (CONVENTIONS, _about, _add_robot, _info, _robot, _writable,
                     motion_source, table_stream, write_json)
from .common import HelpFormatter


def envelope(results):
    """The worst case over several motions' sizing dicts (:func:`pp3rss.pipeline.sizing_of`):
    the largest peak, RMS, speed and power per actuator, the smallest margins (largest
    condition number), each margin with the motion and time where it occurs."""
    names = list(results)
    out = {}
    for key in ("peak", "rms", "peak_speed", "peak_power"):
        out[key] = {a: max(results[n][key][a] for n in names) for a in results[names[0]][key]}

    def worst(get, word="min"):
        best = None
        for n in names:
            v = get(results[n]["margins"])
            if best is None or (v[word] > best[word] if word == "max" else v[word] < best[word]):
                best = dict(v, motion=n)
        return best

    if "motor" in results[names[0]]:
        # every motor figure is a requirement: the largest over the motions
        m0 = results[names[0]]["motor"]
        out["motor"] = {
            "actuators": {a: {k: max(results[n]["motor"]["actuators"][a][k] for n in names)
                              for k in m0["actuators"][a]} for a in m0["actuators"]},
            "total": {k: max(results[n]["motor"]["total"][k] for n in names)
                      for k in m0["total"]}}
    g0 = results[names[0]]["margins"]
    out["margins"] = {
        "type1": {leg: worst(lambda g, leg=leg: g["type1"][leg]) for leg in g0["type1"]},
        "type2": worst(lambda g: g["type2"]), "euler": worst(lambda g: g["euler"]),
        "cond": worst(lambda g: g["cond"], "max"),
        "reach": {leg: worst(lambda g, leg=leg: g["reach"][leg]) for leg in g0["reach"]}}
    return out


def cmd_sizing(args):
    from ..errors import Pp3rssError
    from ..pipeline import sizing_of, sizing_table
    _writable(args.json)
    if args.motion.count("-") > 1:
        raise Pp3rssError("standard input (-) can be given once")
    if args.loads and "-" in args.motion:
        raise Pp3rssError("--loads reads each motion twice: give files, not standard input")
    from .loads import joint_load_check
    out = table_stream(args.json)       # the table on stderr when the JSON is on stdout
    robot = _robot(args)
    results = {}
    for name in args.motion:
        src = motion_source(name, robot.home, args.rate)
        label = name if name not in results else f"{name} ({len(results) + 1})"
        with _about(name):
            results[label] = sizing_of(robot, src)
            joint = joint_load_check(robot, src) if args.loads else None
        print(sizing_table(label, results[label]), file=out)
        if joint is not None:
            print(joint["text"], file=out)
            results[label]["loads"] = {"peak": joint["peak"], "usage": joint["usage"],
                                       "violations": joint["violations"]}
        print(file=out)
    env = envelope(results)
    if len(results) > 1:
        print(f"worst over the {len(results)} motions: peak |Q| "
              + ", ".join(f"{k} {v:.5g}" for k, v in env["peak"].items())
              + "; smallest reach margin "
              + ", ".join(f"{k} {v['min']:.4g} m ({v['motion']})"
                          for k, v in env["margins"]["reach"].items()), file=out)
    if args.json:
        write_json(args.json, {**env, "robot": robot.params.source,
                               "singularity_tol": robot.singularity_tol, "motions": results})
        if str(args.json) != "-":
            _info(f"wrote {args.json}")


def register(sub):
    """Add ``sizing`` to the subparsers ``sub``."""
    p = sub.add_parser(
        "sizing", help="peak/RMS forces, speeds, power and margins along your motions",
        description="Sizing figures of each motion (a motion file, - for standard input, or a "
                    "Table 1 name): per actuator the peak |Q|, the RMS of Q over time "
                    "(trapezoidal rule), the peak |q-dot| and the peak power |Q q-dot|; along "
                    "the motion the smallest reach margin per leg [m] (how far the middle link "
                    "length l is from the end of the range of |B_i - A_i|), the smallest "
                    "singularity measures |n_i.(e3 x u_i)|, |det W|/b^3, |cos pitch| and the "
                    "largest cond(W^-1 diag(k_i)), each with its time.  A robot with "
                    "[drives.*] tables also gets, per driven actuator, the motor figures "
                    "(pp3rss.drives): peak and RMS motor torque, peak and mean |motor speed|, "
                    "peak motoring and regenerating shaft power P = tau_m w_m, mean P with "
                    "regeneration (braking energy reused) and without (mean of max(P, 0)), "
                    "and the energy of the motion both ways, plus the same power figures of "
                    "the sum over motors (one DC bus); JSON key \"motor\".  Computed in chunks "
                    "(long logs in bounded memory).  --json writes {\"peak\": {\"F_x\": ...}, "
                    "\"rms\": ..., \"peak_speed\": {\"q_x\": ...}, \"peak_power\": ..., "
                    "\"margins\": ...} (the worst over all motions) and \"motions\": {name: "
                    "the same per motion}.",
        epilog=CONVENTIONS, formatter_class=HelpFormatter)
    p.add_argument("motion", nargs="+", metavar="MOTION", help="motion file(s) or Table 1 names")
    _add_robot(p, singular=True)
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ",
                   help="sample rate of Table 1 motions [Hz] (default 1000)")
    p.add_argument("--json", metavar="OUT.json",
                   help="write the figures as JSON (- for standard output; the table then "
                        "goes to standard error)")
    p.add_argument("--loads", action="store_true",
                   help="also the joint-load peaks of each motion (pp3rss loads) against the "
                        "robot file's [limits.joints] load_A, load_B, load_M [N]; JSON key "
                        "\"loads\" per motion: {\"peak\", \"usage\", \"violations\"}")
    p.set_defaults(func=cmd_sizing)
