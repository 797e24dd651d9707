"""The scene of the viewer: the robot's points per sample, the static layout of the XY table,
the items that colour each body, and which sample a time shows.

Every renderer (the WebGL page, the matplotlib picture and video) draws the same scene:

- the moving points of robot-model.md, from :mod:`pp3rss.kinematics` (eq. 3):
  B = (x, y, 0), A_i = B + a u_i with u_i = [cos theta_i, sin theta_i, 0], M = (x, y, z),
  B_i = M + R b v'_i, R = Rz(yaw) Ry(pitch) Rx(roll) (eq. 2);
- a static layout (:func:`scene_layout`): the rails and carriages of the XY table under the
  base plane z = 0, the piston's housing, sizes of links and joints, all scaled by the rotary
  link length a and fitted to the motion's x, y range;
- the bodies and the limit items of robot-model.md that colour them (:data:`BODY_ITEMS`).

The page recomputes the points in JavaScript from the same pose and theta_i (float64) with the
same formulas; :func:`scene_points` is the reference it is tested against.
"""
from __future__ import annotations

import numpy as np

from ..kinematics import platform_vectors
from ..names import ACTUATORS, LEG_ITEMS, PAIR_ITEMS, PISTON_ITEMS

#: The points of :func:`scene_points`, in the order of ``window.pp3rss.points()``.
POINT_NAMES = ("B", "M", "A1", "A2", "A3", "B1", "B2", "B3")

#: Bodies of the scene and the limit items (robot-model.md names) whose margins colour each:
#: a body shows the smallest margin of its items.
BODY_ITEMS = {
    "x_carriage": ("q_x",),
    "y_carriage": ("q_y",),
    "piston": ("q_z", "leg 1-piston", "leg 2-piston", "leg 3-piston"),
    "rotary_link_1": ("theta1",),
    "rotary_link_2": ("theta2",),
    "rotary_link_3": ("theta3",),
    "middle_link_1": ("leg 1", "legs 1-2", "legs 1-3", "leg 1-piston"),
    "middle_link_2": ("leg 2", "legs 1-2", "legs 2-3", "leg 2-piston"),
    "middle_link_3": ("leg 3", "legs 1-3", "legs 2-3", "leg 3-piston"),
    "platform": ("platform",),
}

#: Every item name a margin array may carry (robot-model.md, "Limits").
ITEMS = ACTUATORS + LEG_ITEMS + ("platform",) + PAIR_ITEMS + PISTON_ITEMS

#: Margin colour scale, shared by the page and the video: (margin, RGB in [0, 1]) stops,
#: linear between them; margin = 1 - use / limit (1: unused, 0: at the limit, < 0: violated).
MARGIN_STOPS = ((0.0, (0.85, 0.10, 0.10)), (0.25, (0.95, 0.75, 0.10)),
                (0.6, (0.20, 0.70, 0.25)), (1.0, (0.20, 0.70, 0.25)))
#: Colour of a violated limit (margin < 0).
VIOLATION_RGB = (0.75, 0.0, 0.75)

#: Body colours when no margins are given (RGB in [0, 1]).
BODY_RGB = {
    "x_carriage": (0.55, 0.58, 0.62), "y_carriage": (0.45, 0.50, 0.58),
    "piston": (0.80, 0.80, 0.82), "rotary_link": (0.90, 0.55, 0.15),
    "middle_link": (0.25, 0.45, 0.85), "platform": (0.35, 0.70, 0.70),
    "rail": (0.30, 0.30, 0.32), "housing": (0.40, 0.40, 0.44), "joint": (0.15, 0.15, 0.15),
    "base": (0.35, 0.38, 0.45),
}


def scene_points(p, pose, theta):
    """The scene's moving points in the world frame {F} [m] (eq. 3).

    p : RobotParams (only a, b, v'_i are used); pose : (..., 6) x, y, z [m], roll, pitch,
    yaw [rad]; theta : (..., 3) rotary link angles theta_i [rad].  Returns a dict name -> (..., 3) for the names of
    :data:`POINT_NAMES`: B = (x, y, 0) the base centre, M = (x, y, z) the platform centre,
    A_i = B + a u_i and B_i = M + R b v'_i the S joints.
    """
    pose = np.asarray(pose, dtype=float)
    theta = np.asarray(theta, dtype=float)
    _, P = platform_vectors(p, pose)                        # p_i = R b v'_i, (..., 3, 3)
    u = np.stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)], axis=-1)
    M = pose[..., 0:3].copy()
    B = M.copy()
    B[..., 2] = 0.0
    out = {"B": B, "M": M}
    for i in range(3):
        out[f"A{i + 1}"] = B + p.a * u[..., i, :]
        out[f"B{i + 1}"] = M + P[..., i, :]
    return out


def scene_layout(p, pose):
    """Static sizes and positions of the scene [m] for a motion's poses (N, 6).

    The XY table lies under the base plane z = 0: the X rails (along e1, fixed) at the bottom,
    the X carriage on them carrying the Y rails (along e2), the Y carriage (the base, origin B)
    on those.  Rails cover the motion's x, y range plus the robot's reach; sizes scale with the
    rotary link length a.  Returns a dict of floats and lists (JSON-ready), keys documented
    inline.
    """
    pose = np.atleast_2d(np.asarray(pose, dtype=float))
    s = float(p.a)
    x0, x1 = float(pose[:, 0].min()), float(pose[:, 0].max())
    y0, y1 = float(pose[:, 1].min()), float(pose[:, 1].max())
    zmin, zmax = float(pose[:, 2].min()), float(pose[:, 2].max())
    reach = s + 0.3 * s
    L = {
        "scale": s,
        # X rails: two bars along e1 over x_rail_range, at y = x_rails_y[k] (below), z_x_rail;
        # Y rails: two bars along e2 over y_rail_range, at x = q_x +- y_rail_dx, z_y_rail
        "x_rail_range": [x0 - reach, x1 + reach],
        "y_rail_range": [y0 - reach, y1 + reach],
        "z_x_rail": -0.32 * s, "rail_size": 0.05 * s,
        # X carriage: a bridge along e2 at x = q_x, under the Y rails
        "x_carriage": {"dx": 0.9 * s, "z": [-0.29 * s, -0.24 * s]},
        "y_rail_dx": 0.35 * s, "z_y_rail": -0.215 * s,
        # Y carriage (base plate) at (q_x, q_y), and the hub of the coaxial rotary actuators
        "y_carriage": {"dx": 1.0 * s, "dy": 0.8 * s, "z": [-0.19 * s, -0.13 * s]},
        "hub": {"r": 0.14 * s, "z": [-0.13 * s, 0.0]},
        # piston: housing fixed on the base from z = 0 up to z_housing, rod from B to M
        "housing": {"r": 0.08 * s, "z_top": 0.55 * max(zmin, 1e-3)},
        "rod_r": 0.045 * s,
        "rotary_link_width": 0.07 * s, "middle_link_r": 0.025 * s,
        "joint_r": 0.045 * s, "axes_length": {"world": 0.5 * s, "platform": 0.8 * float(p.b)},
        # bounding box of everything that moves (for cameras and plot limits)
        "bbox": [[x0 - reach, y0 - reach, -0.35 * s], [x1 + reach, y1 + reach,
                                                       zmax + 0.35 * s]],
        "z_ground": -0.35 * s,
    }
    half = (L["y_rail_range"][1] - L["y_rail_range"][0]) / 2 - 0.1 * s
    L["x_rails_y"] = [(y0 + y1) / 2 - half, (y0 + y1) / 2 + half]     # y of the two X rails
    return L


def margin_rgb(margin):
    """Colour (..., 3) in [0, 1] of margins (...,) on the scale :data:`MARGIN_STOPS`
    (violated, margin < 0: :data:`VIOLATION_RGB`; NaN: grey)."""
    m = np.asarray(margin, dtype=float)
    xs = np.array([s[0] for s in MARGIN_STOPS])
    cs = np.array([s[1] for s in MARGIN_STOPS])
    rgb = np.stack([np.interp(m, xs, cs[:, k]) for k in range(3)], axis=-1)
    rgb = np.where((m < 0)[..., None], np.array(VIOLATION_RGB), rgb)
    return np.where(np.isnan(m)[..., None], 0.6, rgb)


def body_margins(margins, n):
    """Per body of :data:`BODY_ITEMS`, the smallest margin (n,) of its items present in
    ``margins`` (item -> (n,)); bodies without any item are left out."""
    out = {}
    for body, items in BODY_ITEMS.items():
        arrs = [np.asarray(margins[i], dtype=float) for i in items if i in margins]
        if arrs:
            out[body] = np.min(np.stack([np.broadcast_to(a, (n,)) for a in arrs]), axis=0)
    return out


def sample_at(times, t):
    """Index of the sample shown at time ``t`` [s from the first sample]: the nearest sample
    (the earlier one on a tie), ``t`` clamped to [0, duration].  The page's setTime and the
    video's frames use this rule.

    times : (N,) increasing sample times [s]; t : scalar or (...,)  ->  int or (...,) int
    """
    rel = np.asarray(times, dtype=float) - float(times[0])
    tt = np.clip(np.asarray(t, dtype=float), 0.0, rel[-1])
    k = np.searchsorted(rel, tt, side="left")          # rel[k-1] < tt <= rel[k]
    k = np.clip(k, 1, rel.size - 1) if rel.size > 1 else np.zeros_like(k)
    if rel.size > 1:
        prev = k - 1
        k = np.where(tt - rel[prev] <= rel[k] - tt, prev, k)
    return k if np.ndim(k) else int(k)


def frame_times(duration, fps):
    """Times [s from the first sample] of the frames of a video at ``fps`` [1/s]: k / fps for
    k = 0 .. floor(duration fps), so the frame count is floor(duration fps) + 1."""
    n = int(np.floor(duration * fps + 1e-9)) + 1
    return np.arange(n) / fps
