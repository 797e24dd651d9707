"""The robot file as a model for other tools: ``pp3rss export --format mjcf`` (MuJoCo).

The MJCF text is built by :func:`pp3rss.engines.mujoco_engine.mjcf` (the model is described
there; writing it needs no MuJoCo); this module checks the requested keyframe poses against the
robot file and writes the file whole or not at all.
"""
from __future__ import annotations

import numpy as np

from .errors import Pp3rssError

FORMATS = ("mjcf",)


def check_poses(params, poses):
    """Refuse keyframe poses (K, 6) [m, rad] outside the robot's strokes (q_x = x, q_y = y,
    q_z = z); reachability is checked when the keyframes are built."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 6)
    if not np.all(np.isfinite(poses)):
        raise Pp3rssError("--pose: values must be finite")
    for k, pose in enumerate(poses, 1):
        for j, name in enumerate(("q_x", "q_y", "q_z")):
            lim = params.limits[name] if params.limits is not None and name in params.limits \
                else None
            s = None if lim is None else lim.stroke
            if s is not None and not s[0] <= pose[j] <= s[1]:
                raise Pp3rssError(f"--pose {k}: {name} = {pose[j]:g} m is outside the stroke "
                                  f"[{s[0]:g}, {s[1]:g}] m of limits.{name}.stroke")
    return poses


def export(params, path, fmt="mjcf", poses=(), name=None):
    """Write the robot as ``fmt`` (:data:`FORMATS`) to ``path`` (replaced only by a complete
    file) with keyframes ``home`` and ``pose1``.. for ``poses`` (K, 6) [m, rad].  Returns the
    text written."""
    from .engines.mujoco_engine import mjcf
    from .io import atomic_write
    if fmt not in FORMATS:
        raise Pp3rssError(f"unknown export format '{fmt}' (expected {', '.join(FORMATS)})")
    poses = check_poses(params, poses)
    text = mjcf(params, poses, name=name)
    try:
        with atomic_write(path) as fh:
            fh.write(text)
    except PermissionError as exc:
        raise Pp3rssError(f"{path}: cannot write here ({exc.strerror})") from None
    return text
