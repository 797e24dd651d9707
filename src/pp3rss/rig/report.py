"""The report's rig parts, for a robot file with limits: the feasibility verdict of each motion
with the limits that bind it (:func:`feasibility_verdict`, in the report's verdicts), and the
rig section (:func:`rig_section`: the envelope table, the workspace figures and every violated
limit).  Angles and their rates are shown in degrees (the summary keeps SI)."""
from __future__ import annotations

from ..document import degrees, number
from .envelope import envelope
from .feasibility import check
from .workspace import plot_slices, plot_tilt, workspace

#: the most used limits shown per motion in the verdict table
SHOWN = 3


def motion_checks(ctx):
    """motion name -> :class:`~pp3rss.rig.CheckResult` (computed once per report)."""
    if "checks" not in ctx.cache:
        ctx.cache["checks"] = {name: check(ctx.robot, r.motion)
                               for name, r in ctx.results.items()}
    return ctx.cache["checks"]


def _value(value, unit):
    """A limit's value as text with its unit, angles in degrees."""
    v, u = degrees(value, unit)
    return f"{number(v)} {u}"


def binding_limits(res, shown=SHOWN):
    """The limits closest to binding on a motion (a :class:`~pp3rss.rig.CheckResult`), as
    text: the most used item of each limit kind, the ``shown`` most used kinds, each with the
    fraction of it used (violated ones first, with their worst value against the limit)."""
    best = {}
    for (limit, item), use in res.usage.items():
        if use > best.get(limit, ("", -1.0))[1]:
            best[limit] = (item, use)
    violated = {v.limit: v for v in res.violations}
    order = sorted(best, key=lambda k: (k not in violated, -best[k][1]))[:max(shown,
                                                                             len(violated))]
    parts = []
    for limit in order:
        item, use = best[limit]
        text = f"{limit} {item} {number(100 * use, 3)} %"
        if limit in violated:
            v = violated[limit]
            text += f" ({_value(v.worst_value, v.unit)} vs {_value(v.limit_value, v.unit)})"
        parts.append(text)
    return ", ".join(parts)


def feasibility_verdict(doc, ctx):
    """Append to ``doc`` the verdict on the motions (feasible or not on this rig) and the
    table of each motion's binding limits; for a robot without limits one line (the rig
    section is then left out)."""
    if not ctx.robot.params.has_limits:
        doc.verdict("The robot file gives no limits: the motions are not checked against a "
                    "rig (reach and singularity margins below).", "info")
        return
    checks = motion_checks(ctx)
    bad = {name: res for name, res in checks.items() if not res.feasible}
    n = len(checks)
    if not bad:
        doc.verdict(f"This rig can do all {n} motions: no limit is violated.", "ok")
    else:
        doc.verdict(f"This rig cannot do {len(bad)} of the {n} motions: " + "; ".join(
            f"{name} ({', '.join(f'{v.limit} {v.item}' for v in res.violations[:3])}"
            f"{', ...' if len(res.violations) > 3 else ''})" for name, res in bad.items())
            + ".", "bad")
    doc.table(["motion", "on this rig", "closest limits: the most used item of each kind, % "
               "of the limit used"],
              [[name, "feasible" if res.feasible else "INFEASIBLE", binding_limits(res)]
               for name, res in checks.items()])


def envelope_rows(env):
    """Rows of the envelope table: per DOF the excursion, velocity and acceleration at rest,
    each with the limit that binds it; angles in degrees.  'unlimited' where nothing limits
    it, 'none' where the robot cannot hold its home pose at rest within a limit."""
    def bound(b):
        return "-" if b is None else f"{b['limit']} {b['item']}"

    def empty(e):                       # no value but a binding: the interval is empty
        return e["min"] is None and e["max"] is None and e["binding_min"] is not None

    def interval(e, unit):
        if empty(e):
            return "none", bound(e["binding_min"])
        (lo, u), (hi, _) = degrees(e["min"], unit), degrees(e["max"], unit)
        text = ("unlimited" if lo is None and hi is None
                else f"{number(lo) if lo is not None else '-inf'} .. "
                     f"{number(hi) if hi is not None else 'inf'} {u}")
        same = e["binding_min"] == e["binding_max"]
        return text, (bound(e["binding_min"]) if same else
                      f"{bound(e['binding_min'])} (min), {bound(e['binding_max'])} (max)")
    rows = []
    for d in env.excursion:
        lin = d in ("x", "y", "z")
        ex, ex_b = interval(env.excursion[d], "m" if lin else "rad")
        v = env.velocity[d]
        vmax, vu = degrees(v["max"], "m/s" if lin else "rad/s")
        ac, ac_b = interval(env.acceleration[d], "m/s^2" if lin else "rad/s^2")
        rows.append([d, ex, ex_b, "unlimited" if vmax is None else f"{number(vmax)} {vu}",
                     bound(v["binding"]), ac, ac_b])
    return rows


def rig_section(doc, ctx):
    """Append the rig section to ``doc`` (a :class:`~pp3rss.document.Document`); ``ctx`` is the
    report's :class:`~pp3rss.report.ReportContext` (figures go to ``ctx.out``, numbers in SI
    to ``ctx.summary["rig"]``).  Nothing for a robot without limits (the report says so at
    its end)."""
    robot = ctx.robot
    if not robot.params.has_limits:
        return
    checks = motion_checks(ctx)
    doc.heading("The rig: envelope, feasibility, workspace")
    env = envelope(robot)
    doc.paragraph("Datasheet envelope at home (`pp3rss envelope`): per degree of freedom the "
                  "excursion moving that DOF alone with every pose on the way admissible, the "
                  "largest velocity within the speed limits, and the range of acceleration at "
                  "rest within the force, torque and acceleration limits (gravity included); "
                  "each with the limit that binds it.  Roll, pitch and yaw are Euler angles "
                  "(their rates: Euler-angle rates).")
    doc.table(["DOF", "excursion", "bound by", "velocity", "bound by",
               "acceleration at rest", "bound by"], envelope_rows(env))
    for note in env.notes:
        doc.paragraph(note)
    rows, feas = [], {}
    for name, res in checks.items():
        feas[name] = res.to_dict()
        for k, v in enumerate(res.violations):
            worst, unit = degrees(v.worst_value, v.unit)
            op = ">" if v.limit not in ("reach", "singularity", "clearance") else "vs"
            rows.append([name if k == 0 else "", f"{v.limit} {v.item}",
                         "whole motion" if v.first_t is None else number(v.first_t),
                         f"{number(worst)} {op} {_value(v.limit_value, v.unit)}"])
    if rows:
        doc.paragraph("Every violated limit of each infeasible motion (`pp3rss check`): when "
                      "it is first exceeded (RMS limits: over the whole motion) and its worst "
                      "value against the limit.")
        doc.table(["motion", "limit", "first t [s]", "worst value"], rows)
    ws = workspace(robot, progress=False)
    with open(ctx.out / "workspace.png", "wb") as fh:
        plot_slices(ws, fh)
    with open(ctx.out / "max_tilt.png", "wb") as fh:
        plot_tilt(ws, fh)
    doc.paragraph(f"Workspace of the parallel part (`pp3rss workspace`): the admissible set in "
                  f"(z, roll, pitch) at x = y = home, yaw = 0 has volume **{number(ws.volume)} "
                  f"m rad^2** (z in [{number(ws.box['z'][0])}, {number(ws.box['z'][1])}] m, "
                  f"grid {' x '.join(map(str, ws.resolution))}).  Slices coloured by the "
                  "condition number of the dimensionally homogeneous Jacobian (characteristic "
                  "lengths b for the platform's angular velocity, a for the rotary actuators); "
                  "outside, tinted by the limit that binds.")
    doc.figure("workspace.png", "workspace slices")
    doc.figure("max_tilt.png", "maximum tilt per height")
    ctx.summary["rig"] = {"envelope": env.to_dict(), "workspace_volume": ws.volume,
                          "feasibility": feas}
