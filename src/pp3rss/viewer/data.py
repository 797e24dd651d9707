"""What every renderer of the viewer draws: :func:`scene_data`, and its encoding for the page.

:func:`scene_data` is the one entry point from the library's side: a robot, a motion, and
optionally the actuator forces, per-sample limit margins and violations; it returns a plain dict
that the page writer (:mod:`.page`) and the video writer (:mod:`.video`) both take.
"""
from __future__ import annotations

import base64
import json

import numpy as np

from ..errors import DataFileError, InputError
from ..names import ACTUATORS
from .scene import BODY_ITEMS, BODY_RGB, ITEMS, MARGIN_STOPS, VIOLATION_RGB, scene_layout

#: Version of the page's data encoding (``DATA.format`` in viewer.js).
FORMAT = 1

#: Tolerance [s] between the times of a forces file and of the motion.
TIME_TOL = 1e-9
#: Tolerance [m, rad] between the positions of a forces file and the motion's kinematics.
POSITION_TOL = 1e-6

def scene_data(robot, motion, forces=None, margins=None, violations=None, title=None):
    """The viewer's scene: poses, rotary angles, forces, limit margins and violations.

    Parameters
    ----------
    robot : :class:`~pp3rss.Robot`
    motion : :class:`~pp3rss.trajectory.Motion`, N samples (t (N,) [s], pose (N, 6))
    forces : None, (N, 6) array [N, N m], or a mapping with ``t`` (N,) and ``Q`` (N, 6) (and
        optionally ``q`` (N, 6) and ``source``, e.g. :func:`pp3rss.io.read_actuators`' dict or
        an :class:`~pp3rss.analysis.ActuatorMotion`).  None: the Gibbs-Appell inverse dynamics
        of the motion (eq. 16).  Times must be the motion's (within 1e-9 s) and positions, when
        given, its inverse kinematics (within 1e-6 m, rad, modulo 2 pi for theta_i).
    margins : None (with violations None: from :func:`rig_limits` when the robot has limits)
        or a mapping item -> (N,) dimensionless margin, 1 - use / limit per sample
        (1 unused, 0 at the limit, < 0 violated), for items named as in robot-model.md
        (:data:`~pp3rss.viewer.scene.ITEMS`: ``q_x`` .. ``theta3``, ``leg 1`` .. ``leg 3``,
        ``platform``, ``legs 1-2`` ..., ``leg 1-piston`` ...).  Each body of the scene is
        coloured by the smallest margin of its items (:data:`~pp3rss.viewer.scene.BODY_ITEMS`).
    violations : None or a list of dicts with ``limit``, ``item`` and the 0-based samples where
        it is violated: ``samples`` (list of int), or ``first_sample`` (and optionally
        ``worst_sample``) as ``pp3rss check`` reports them; ``first_sample`` None (an RMS limit)
        is listed on the page without a mark on the time line.
    title : str, the page's title (default: the motion's name and the robot)

    Returns
    -------
    dict
        (arrays float64): ``t`` (N,), ``pose`` (N, 6), ``theta`` (N, 3) the continuous rotary
        angles of the inverse kinematics (eqs. 4-8), ``Q`` (N, 6), ``a`` and ``bv`` (3, 3) =
        b v'_i (rows), ``layout`` (:func:`~pp3rss.viewer.scene.scene_layout`), ``margins``
        (item -> (N,)), ``violations`` (normalised: ``limit``, ``item``, ``samples``,
        ``label``), ``style`` (the colours and body items of :mod:`~pp3rss.viewer.scene`), and
        text fields ``title``, ``robot``, ``motion``, ``forces_source``.

    Raises
    ------
    UnreachableError, SingularityError, DataFileError, InputError
        :class:`~pp3rss.errors.UnreachableError` / ``SingularityError`` naming the sample
        (inverse kinematics and dynamics), :class:`~pp3rss.errors.DataFileError` for a forces
        file that does not belong to the motion, :class:`~pp3rss.errors.InputError` for bad
        margins.
    """
    p = robot.params
    t = np.asarray(motion.t, dtype=float)
    pose = np.asarray(motion.pose, dtype=float)
    n = t.size
    q = robot.inverse_kinematics(pose, continuous=True, time=t)    # refuses unreachable poses
    if forces is None:
        from ..analysis import actuator_motion
        Q = actuator_motion(robot, motion).Q
        forces_source = "Gibbs-Appell inverse dynamics (pp3rss)"
    else:
        Q, forces_source = _forces(forces, t, q)
    if margins is None and violations is None and p.has_limits:
        margins, violations = rig_limits(robot, motion)
    margins = _margins(margins, n)
    violations = _violations(violations, n, t)
    name = motion.name or "motion"
    return {
        "title": title or f"{name}: {p.source}",
        "robot": p.source, "motion": name, "forces_source": forces_source,
        "t": t, "pose": pose, "theta": q[:, 3:6], "Q": Q,
        "a": float(p.a), "bv": np.asarray(p.b * p.v_prime, dtype=float),
        "layout": scene_layout(p, pose),
        "margins": margins, "violations": violations,
        "style": {"body_items": {k: list(v) for k, v in BODY_ITEMS.items()},
                  "margin_stops": [[m, list(c)] for m, c in MARGIN_STOPS],
                  "violation_rgb": list(VIOLATION_RGB),
                  "body_rgb": {k: list(v) for k, v in BODY_RGB.items()}},
    }


def _forces(forces, t, q):
    if isinstance(forces, np.ndarray) or isinstance(forces, (list, tuple)):
        Q = np.asarray(forces, dtype=float)
        src, ft, fq = "given forces", None, None
    else:
        get = (forces.get if hasattr(forces, "get") else lambda k, d=None: getattr(forces, k, d))
        Q = np.asarray(get("Q"), dtype=float)
        ft, fq = get("t"), get("q")
        src = get("source", None) or "given forces"
    where = src
    if Q.ndim != 2 or Q.shape[1] != 6:
        raise InputError(f"{where}: forces must be (N, 6), got shape {Q.shape}")
    if Q.shape[0] != t.size:
        raise DataFileError(f"{where}: {Q.shape[0]} rows of forces, but the motion has "
                            f"{t.size} samples (the forces must be of the same motion)")
    if not np.all(np.isfinite(Q)):
        k = int(np.argwhere(~np.isfinite(Q))[0, 0])
        raise DataFileError(f"{where}: line {k + 2}: non-finite force")
    if ft is not None:
        ft = np.asarray(ft, dtype=float)
        bad = np.flatnonzero(~(np.abs(ft - t) <= TIME_TOL))
        if bad.size:
            k = int(bad[0])
            raise DataFileError(f"{where}: line {k + 2}: time t = {ft[k]:.9g} s, but sample {k} "
                                f"of the motion is at t = {t[k]:.9g} s (the forces must be of "
                                "the same motion)")
    if fq is not None:
        fq = np.asarray(fq, dtype=float)
        d = fq - q
        d[:, 3:6] = (d[:, 3:6] + np.pi) % (2 * np.pi) - np.pi
        bad = np.argwhere(~(np.abs(d) <= POSITION_TOL))
        if bad.size:
            k, j = (int(v) for v in bad[0])
            raise DataFileError(f"{where}: line {k + 2} (t = {t[k]:.9g} s): column "
                                f"{ACTUATORS[j]} = {fq[k, j]:.9g}, but the motion's inverse "
                                f"kinematics gives {q[k, j]:.9g} (another motion, robot or "
                                "working mode?)")
    return Q, str(src)


def rig_limits(robot, motion):
    """Margins per item and violations of a motion by the robot's limits (:mod:`pp3rss.rig`),
    in the form :func:`scene_data` takes: each item's margin is the smallest of its limits'
    (:func:`pp3rss.rig.feasibility.margins`: 1 - use / limit, dimensionless); a violation lists
    every sample where its margin is negative, an RMS violation (one value per motion) none.
    Undefined margins (a sample without configuration) count as violated."""
    from ..rig.feasibility import check, margins as limit_margins
    per_limit = limit_margins(robot, motion)
    items, violations = {}, []
    for (limit, item), m in per_limit.items():
        m = np.where(np.isfinite(m), m, -1.0)
        if item in ITEMS:
            items[item] = np.minimum(items[item], m) if item in items else m
        if np.any(m < 0.0):
            violations.append({"limit": limit, "item": item,
                               "samples": np.flatnonzero(m < 0.0).tolist()})
    violations += [{"limit": v.limit, "item": v.item, "first_sample": None}
                   for v in check(robot, motion).violations if v.first_sample is None]
    return items, violations


def _margins(margins, n):
    out = {}
    for item, m in (margins or {}).items():
        if item not in ITEMS:
            raise InputError(f"margins: unknown item {item!r} (expected one of "
                             f"{', '.join(ITEMS)})")
        a = np.asarray(m, dtype=float)
        if a.shape != (n,):
            raise InputError(f"margins: item {item!r} has shape {a.shape}, expected ({n},)")
        if not np.all(np.isfinite(a)):
            raise InputError(f"margins: item {item!r} has non-finite values")
        out[item] = a
    return out


def _violations(violations, n, t):
    out = []
    for k, v in enumerate(violations or ()):
        try:
            limit, item = str(v["limit"]), str(v["item"])
        except (KeyError, TypeError):
            raise InputError(f"violations[{k}]: needs 'limit' and 'item'") from None
        if v.get("samples") is not None:
            samples = [int(s) for s in v["samples"]]
        else:
            samples = [int(v[key]) for key in ("first_sample", "worst_sample")
                       if v.get(key) is not None]
        samples = sorted(set(samples))
        if any(not 0 <= s < n for s in samples):
            raise InputError(f"violations[{k}]: sample out of range 0..{n - 1}")
        label = f"{limit} ({item})"
        if samples:
            label += f", first at t = {t[samples[0]] - t[0]:.4g} s"
        else:
            label += ", over the whole motion"
        out.append({"limit": limit, "item": item, "samples": samples, "label": label})
    return out


# --- encoding for the page ----------------------------------------------------------------------

def encode_array(a):
    """A float64 array as JSON: ``{"shape": [...], "b64": base64 of its little-endian bytes}``
    (exact: the page decodes it into a Float64Array)."""
    a = np.ascontiguousarray(a, dtype="<f8")
    return {"shape": list(a.shape), "b64": base64.b64encode(a.tobytes()).decode("ascii")}


def decode_array(d):
    """Inverse of :func:`encode_array`."""
    return np.frombuffer(base64.b64decode(d["b64"]), dtype="<f8").reshape(d["shape"])


def encode_scene(scene):
    """The scene as a JSON-ready dict for the page: arrays through :func:`encode_array`."""
    out = {"format": FORMAT}
    for k, v in scene.items():
        if isinstance(v, np.ndarray):
            out[k] = encode_array(v)
        elif k == "margins":
            out[k] = {item: encode_array(m) for item, m in v.items()}
        else:
            out[k] = v
    return out


def scene_json(scene):
    """The encoded scene as JSON text safe inside a ``<script>`` element (``<``, ``>`` and
    ``&`` written as \\u escapes)."""
    text = json.dumps(encode_scene(scene), separators=(",", ":"), allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def read_forces(path):
    """An actuator file as the ``forces`` of :func:`scene_data` (its rates are optional)."""
    from ..io import read_actuators
    d = read_actuators(path, need_rates=False)
    d["source"] = str(path) if str(path) != "-" else "<stdin>"
    return d

