"""One design through motions, limits, envelope and workspace: the sweep's pure function.

:func:`evaluate_design` (``context``, ``(design, values)``) builds the design's robot (the base
robot's mapping with ``values`` set, :func:`pp3rss.params.from_mapping`: checked as a robot
file) and computes its row of metrics with the library's own functions, nothing re-derived:

- per motion (Table 1 motions about the design's home at ``rate``, or the motion files):
  :func:`pp3rss.pipeline.sizing_of`, the figures of ``pp3rss sizing`` (Gibbs-Appell inverse
  dynamics, eq. 16, compiled kernel; inverse kinematics eqs. 4-8; rates eqs. 9-13);
- with limits, :func:`pp3rss.rig.check` per motion (``feasible``, ``violated``);
- per vehicle drive (``vehicles``): :func:`pp3rss.cueing.cue` in the classical mode (one pass
  through the causal limiter) with the sweep's cueing configuration; the cued platform motion
  then joins the motions above (sizing and check, as ``cued LABEL``), and its felt-cue metrics
  give ``felt_rmse_<label>_<axis>``, ``felt_corr_<label>_<axis>`` (``metrics["felt"]``),
  ``felt_rmse_over_threshold_<label>`` (``metrics["summary"]["felt"]``), their mean over the
  drives ``felt_rmse_over_threshold`` and the summed ``felt_false_cue_duration`` [s];
- the datasheet envelope :func:`pp3rss.rig.envelope` (``pp3rss envelope``);
- the workspace volume :func:`pp3rss.rig.workspace` (``pp3rss workspace``; its slices and tilt
  rays are not computed, they do not enter the volume).

Columns (:func:`metric_columns`; SI units, N / N m / m/s / rad/s / W / m rad^2):

- ``peak_F_x`` .. ``peak_tau3``: the largest |Q_j| over all motions [N, N m];
  ``rms_F_x`` .. ``rms_tau3``: the largest over the motions of the RMS of Q_j in time
  (sqrt(int Q_j^2 dt / T), trapezoidal rule: the continuous rating each motion needs);
  ``peak_F`` = max of peak_F_x..F_z, ``peak_tau`` = max of peak_tau1..3, ``rms_F``,
  ``rms_tau`` likewise; ``peak_speed_q_x`` .. ``_theta3`` [m/s, rad/s] and ``peak_power_q_x``
  .. [W] (|Q_j q-dot_j|), the largest over the motions;
- with drives (the base robot's ``[drives.*]``), per driven axis ``motor_peak_torque_<axis>``,
  ``motor_rms_torque_<axis>`` [N m], ``motor_peak_speed_<axis>`` [rad/s] and
  ``motor_peak_power_<axis>`` [W] (the motor's peak shaft power, motoring), and
  ``motor_peak_power_total`` (of the motors' sum, one DC bus): the largest over the motions of
  ``pp3rss sizing``'s motor figures (:class:`pp3rss.drives.MotorSizing`);
- ``min_reach`` [m] (the smallest reach margin of any leg, :func:`pp3rss.kinematics.leg_reach`),
  ``min_type1`` (smallest |n_i . (e3 x u_i)| over legs), ``min_type2`` (|det W| / b^3),
  ``min_euler`` (|cos pitch|), ``max_cond`` (largest cond(W^-1 diag(k_i))), over all motions;
- with limits: ``feasible`` (every motion feasible, :func:`pp3rss.rig.check`), ``violated``
  (the violated ``limit item (motion)``, ``; ``-separated, empty when feasible), and
  ``usage_<limit>`` for each limit kind the base robot gives
  (:func:`pp3rss.rig.feasibility.usage_kinds`): the largest used fraction of that limit over
  its items and the motions (``CheckResult.usage``: 1 on the limit, > 1 beyond it);
- envelope: ``excursion_min_<dof>``, ``excursion_max_<dof>`` [m, rad, absolute coordinate],
  ``velocity_max_<dof>`` [m/s, rad/s], ``accel_min_<dof>``, ``accel_max_<dof>`` [m/s^2,
  rad/s^2] for dof in x y z roll pitch yaw; a quantity nothing limits is +-inf (yaw's
  excursion, any velocity without speed limits); an empty acceleration interval (gravity alone
  exceeds a force limit at home) is left empty;
- ``workspace_volume`` [m rad^2].

``status`` is ``ok`` or the first error, on one line: an invalid robot (the robot file's own
message, naming the key), an unreachable or singular home, a motion that leaves the workspace or
meets a singularity (prefixed by the motion's name), a home outside the limits.  The metrics of
the stages that succeeded are kept (a design whose yaw motion is singular still has its
workspace volume); ``status != "ok"`` rows stay out of the Pareto front.  An unexpected
exception becomes ``internal error (Type): message``: the sweep never crashes on a design.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import Pp3rssError
from ..names import ACTUATORS as JOINTS
from ..names import DOF_NAMES, FORCES
from ..params import toml_value
from ..rig.sockets import centre_sockets, home_socket_axes  # noqa: F401 (moved to rig.sockets)
from ..trajectory import Motion
from .spec import MOTOR_FIGURES
from .spec import metric_columns, metric_unit, set_values  # noqa: F401 (sweep.evaluate's API)


@dataclass
class Context:
    """What every design of a sweep shares (shipped once to each worker): the base robot's
    mapping, the swept parameters, motions (Table 1 names or :class:`Motion`), the settings and
    the metric columns."""

    base_mapping: dict
    params: list
    motions: list
    motion_names: list
    rate: float
    singularity_tol: float
    limits: bool
    envelope: bool
    workspace: bool
    workspace_resolution: tuple | None
    columns: dict
    source: str = ""
    sockets: str = "file"
    vehicles: list = field(default_factory=list)
    vehicle_names: list = field(default_factory=list)
    cueing: dict | None = None


def context_of(sw) -> Context:
    """The :class:`Context` of a :class:`~pp3rss.sweep.spec.Sweep`."""
    return Context(base_mapping=sw.base.to_mapping(), params=list(sw.params),
                   motions=list(sw.motions), motion_names=list(sw.motion_names), rate=sw.rate,
                   singularity_tol=sw.singularity_tol, limits=sw.limits, envelope=sw.envelope,
                   workspace=sw.workspace, workspace_resolution=sw.workspace_resolution,
                   columns=metric_columns(sw), source=sw.source, sockets=sw.sockets,
                   vehicles=list(sw.vehicles), vehicle_names=list(sw.vehicle_names),
                   cueing=sw.cueing)


def one_line(exc):
    """An error message on one line."""
    return " ".join(str(exc).split())


def _finite_or_inf(v, binding, sign):
    """A value of the envelope: None unbound is +-inf (unlimited), None bound is None (empty)."""
    if v is not None:
        return float(v)
    return sign * math.inf if binding is None else None


def design_mapping(ctx, values):
    """The robot-file mapping of a design: the base mapping with ``values`` set."""
    return set_values(copy.deepcopy(ctx.base_mapping), ctx.params, values)


def evaluate_design(ctx: Context, item):
    """The row of one design (module doc) and its robot file's text.

    item : (design number, values (d,) in the robot file's units).  Returns dict(row={column:
    value}, toml=str): ``row`` holds ``design``, the parameters under their spellings,
    ``status`` and the metric columns (None where not computed); ``toml`` the design's robot
    file (:meth:`~pp3rss.params.RobotParams.to_toml`; for a design the checks refuse, its
    mapping with the error as a comment).
    """
    design, values = item
    row = {"design": int(design)}
    for par, v in zip(ctx.params, values):
        row[par.name] = float(v)
    row["status"] = "ok"
    row.update({c: None for c in ctx.columns})
    head = (f"# design {design} of sweep {ctx.source}\n"
            + "".join(f"# {par.name} = {float(v)!r}\n" for par, v in zip(ctx.params, values)))
    try:
        mapping = design_mapping(ctx, values)
    except Exception as exc:            # noqa: BLE001 (a design never crashes the sweep)
        row["status"] = f"internal error ({type(exc).__name__}): {one_line(exc)}"
        return {"row": row, "toml": head}
    try:
        from ..params import from_mapping
        if ctx.sockets == "home":
            centre_sockets(mapping, from_mapping(mapping, source=f"design {design}",
                                                 check_home=False))
        params = from_mapping(mapping, source=f"design {design}")
    except Pp3rssError as exc:
        row["status"] = one_line(exc)
        return {"row": row, "toml": head + f"# invalid: {row['status']}\n" + mapping_toml(mapping)}
    except Exception as exc:            # noqa: BLE001
        row["status"] = f"internal error ({type(exc).__name__}): {one_line(exc)}"
        return {"row": row, "toml": head + mapping_toml(mapping)}
    errors = []
    from ..robot import Robot
    robot = Robot(params, singularity_tol=ctx.singularity_tol)
    cued = []
    _cue(ctx, robot, row, cued, errors)
    for stage in (_motions, _envelope, _workspace):
        try:
            stage(ctx, robot, row, cued)
        except Pp3rssError as exc:
            errors.append(one_line(exc))
        except Exception as exc:        # noqa: BLE001
            errors.append(f"internal error ({type(exc).__name__}): {one_line(exc)}")
    if errors:
        row["status"] = errors[0]
    return {"row": row, "toml": head + params.to_toml()}


#: Table 1 motions about a zero home, by (name, rate): what :func:`table1_motion` shifts to a
#: design's home (one per worker process, a few per sweep)
_TABLE1 = {}


def table1_motion(name, home, rate):
    """:func:`pp3rss.motions.test_motion` (``name``, ``home``, ``rate``) bit for bit, from the
    motion about a zero home computed once per process: test_motion adds its profile to
    the home's coordinate of the one DOF it moves (the other coordinates hold home, the rates
    are the profile's alone), so the profile does not depend on the design."""
    from ..motions import TABLE1, test_motion
    key = (name.lower(), float(rate))
    m0 = _TABLE1.get(key)
    if m0 is None:
        m0 = _TABLE1[key] = test_motion(name, np.zeros(6), rate=rate)
    j = TABLE1[key[0]].dof
    pose = np.tile(np.asarray(home, dtype=float), (m0.t.size, 1))
    pose[:, j] += m0.pose[:, j]
    return Motion(m0.t.copy(), pose, m0.pose_dot.copy(), m0.pose_ddot.copy(), name=m0.name)


def _motion_list(ctx, robot):
    return [(name, table1_motion(m, robot.home, ctx.rate) if isinstance(m, str) else m)
            for name, m in zip(ctx.motion_names, ctx.motions)]


def _cue(ctx, robot, row, cued, errors):
    """Each vehicle drive cued for the design (:func:`pp3rss.cueing.cue`, classical mode: one
    pass through the causal limiter), its felt-cue metrics into ``row`` and its platform motion
    appended to ``cued`` as ``(name, motion)``; a drive that cannot be cued adds its error to
    ``errors`` (prefixed by ``vehicle LABEL:``) and the others go on."""
    if not ctx.vehicles:
        return
    from ..cueing import cue
    from ..cueing.perception import AXES
    over, false = [], 0.0
    for label, vehicle in zip(ctx.vehicle_names, ctx.vehicles):
        try:
            res = cue(vehicle, robot, config=ctx.cueing, mode="classical")
        except Pp3rssError as exc:
            errors.append(f"vehicle {label}: {one_line(exc)}")
            continue
        except Exception as exc:        # noqa: BLE001 (a design never crashes the sweep)
            errors.append(f"vehicle {label}: internal error ({type(exc).__name__}): "
                          f"{one_line(exc)}")
            continue
        felt = res.metrics["felt"]
        for a in AXES:
            row[f"felt_rmse_{label}_{a}"] = float(felt[a]["rmse"])
            c = felt[a]["correlation"]
            row[f"felt_corr_{label}_{a}"] = None if c is None else float(c)
        s = res.metrics["summary"]["felt"]
        row[f"felt_rmse_over_threshold_{label}"] = float(s["rmse_over_threshold"])
        over.append(float(s["rmse_over_threshold"]))
        false += float(s["false_cue_duration"])
        cued.append((f"cued {label}", res.motion))
    if len(over) == len(ctx.vehicles):
        row["felt_rmse_over_threshold"] = float(sum(over) / len(over))
        row["felt_false_cue_duration"] = false


def _motions(ctx, robot, row, cued=()):
    """Sizing figures over the motions (and the cued vehicle drives), and with limits their
    feasibility."""
    if not ctx.motions and not cued:
        return
    motions = _motion_list(ctx, robot) + list(cued)
    passes = [_kernel_pass(robot, m) for _, m in motions]
    if ctx.limits:
        feasible, violated, usage = True, [], {}
        for (name, m), kp in zip(motions, passes):
            res = _check(robot, m, kp)
            feasible &= res.feasible
            violated += [f"{v.limit} {v.item} ({name})" for v in res.violations]
            for (limit, _), used in res.usage.items():
                usage[limit] = max(usage.get(limit, -math.inf), used)
        row["feasible"] = bool(feasible)
        row["violated"] = "; ".join(violated)
        for limit, used in usage.items():
            if f"usage_{limit}" in row:
                row[f"usage_{limit}"] = float(used)
    results = []
    for (name, m), kp in zip(motions, passes):
        try:
            results.append(_sizing(robot, m, kp))
        except Pp3rssError as exc:
            raise Pp3rssError(f"motion {name}: {one_line(exc)}") from None
    for f in FORCES:
        row[f"peak_{f}"] = max(r["peak"][f] for r in results)
        row[f"rms_{f}"] = max(r["rms"][f] for r in results)
    row["peak_F"] = max(row[f"peak_{f}"] for f in FORCES[:3])
    row["peak_tau"] = max(row[f"peak_{f}"] for f in FORCES[3:])
    row["rms_F"] = max(row[f"rms_{f}"] for f in FORCES[:3])
    row["rms_tau"] = max(row[f"rms_{f}"] for f in FORCES[3:])
    for j in JOINTS:
        row[f"peak_speed_{j}"] = max(r["peak_speed"][j] for r in results)
        row[f"peak_power_{j}"] = max(r["peak_power"][j] for r in results)
    motors = [r["motor"] for r in results if "motor" in r]
    for j in (motors[0]["actuators"] if motors else ()):
        for c in MOTOR_FIGURES:
            if f"motor_{c}_{j}" in row:
                row[f"motor_{c}_{j}"] = max(mm["actuators"][j][c] for mm in motors)
    if motors and "motor_peak_power_total" in row:
        row["motor_peak_power_total"] = max(mm["total"]["peak_power"] for mm in motors)
    g = [r["margins"] for r in results]
    row["min_reach"] = min(v["min"] for m in g for v in m["reach"].values())
    row["min_type1"] = min(v["min"] for m in g for v in m["type1"].values())
    row["min_type2"] = min(m["type2"]["min"] for m in g)
    row["min_euler"] = min(m["euler"]["min"] for m in g)
    row["max_cond"] = max(m["cond"]["max"] for m in g)


def _kernel_pass(robot, m):
    """The compiled joint motion of a motion in one piece, as :func:`pp3rss.pipeline.sizing_of`
    computes it (:func:`pp3rss.fast.joint_motion` with the measures; theta_i continuous from
    0), for both the sizing and the check of the motion: (q, q-dot, q-ddot, Q, measures), or
    None where the kernel is not used (the numpy backend, a motion of more than one piece of
    either, a sample flagged: unreachable, singular within tolerance, not finite), and
    :func:`_check` and :func:`_sizing` then compute as before (and name the error)."""
    from ..backend import backend_module
    from ..io import CHUNK_ROWS
    from ..rig.feasibility import CHECK_ROWS
    fast = backend_module(robot.backend)
    if fast is None or not 0 < m.t.size <= min(CHUNK_ROWS, CHECK_ROWS):
        return None
    return fast.joint_motion(robot.params, m.pose, m.pose_dot, m.pose_ddot,
                             tol=robot.singularity_tol, check=True, measures=True)


def _check(robot, m, kp):
    """:func:`pp3rss.rig.check` of a motion: with its kernel pass ``kp``
    (:func:`_kernel_pass`), the check of its one piece taking the pass's q-dot, q-ddot and Q
    (:func:`pp3rss.rig.feasibility.evaluate_motion`'s ``actuators``) instead of computing them
    again: the same result."""
    from ..rig import check
    if kp is None:
        return check(robot, m)
    from ..rig.feasibility import CheckAccumulator, evaluate_motion
    acc = CheckAccumulator(robot)
    acc.update(m, lambda: evaluate_motion(robot, m, actuators=kp[1:4]))
    return acc.result()


def _sizing(robot, m, kp):
    """:func:`pp3rss.pipeline.sizing_of` of a motion: with its kernel pass ``kp``, the sizing of
    its one piece from it (what sizing_of computes)."""
    from ..pipeline import SizingAccumulator, sizing_of
    if kp is None:
        return sizing_of(robot, m)
    from ..analysis import ActuatorMotion
    acc = SizingAccumulator(robot.params)
    acc.update(robot, m, ActuatorMotion(m.t, *kp[:4], name=m.name, measures=kp[4]))
    return acc.result()


def _envelope(ctx, robot, row, cued=()):
    if not ctx.envelope:
        return
    from ..rig import envelope
    env = envelope(robot)
    for d in DOF_NAMES:
        e, v, a = env.excursion[d], env.velocity[d], env.acceleration[d]
        row[f"excursion_min_{d}"] = _finite_or_inf(e["min"], e["binding_min"], -1)
        row[f"excursion_max_{d}"] = _finite_or_inf(e["max"], e["binding_max"], 1)
        row[f"velocity_max_{d}"] = _finite_or_inf(v["max"], v["binding"], 1)
        row[f"accel_min_{d}"] = _finite_or_inf(a["min"], a["binding_min"], -1)
        row[f"accel_max_{d}"] = _finite_or_inf(a["max"], a["binding_max"], 1)


def _workspace(ctx, robot, row, cued=()):
    if not ctx.workspace:
        return
    from ..rig import workspace
    ws = workspace(robot, resolution=ctx.workspace_resolution, slices=0, heights=0,
                   progress=False)
    row["workspace_volume"] = float(ws.volume)


# --- a robot file of a design the checks refuse -----------------------------------------------

def mapping_toml(mapping):
    """TOML text of a robot-file mapping (nested dicts of numbers and lists), in the layout of
    :meth:`~pp3rss.params.RobotParams.to_toml`."""
    lines = []

    def walk(node, prefix):
        leaves = {k: v for k, v in node.items() if not isinstance(v, dict)}
        if leaves and prefix:
            lines.append(f"[{prefix}]")
            for k, v in leaves.items():
                lines.append(f"{k} = {toml_value(v)}")
        for k, v in node.items():
            if isinstance(v, dict):
                walk(v, f"{prefix}.{k}" if prefix else k)
    walk(mapping, "")
    return "\n".join(lines) + "\n"
