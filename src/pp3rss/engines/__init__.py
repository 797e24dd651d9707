"""Independent multibody engines that check the Gibbs-Appell model (the ``validate`` extra).

The engines are optional (``pip install pp3rss[validate]``) and imported lazily:

- :mod:`pp3rss.engines.pinocchio_engine`: tree (each leg cut at B_i) + loop-closure constraints;
  actuator forces from RNEA projected through the loop-closure Jacobian (exact, no integration).
- :mod:`pp3rss.engines.exudyn_engine`: the full closed-loop mechanism with hard index-3
  constraints, actuators prescribed along the motion, forces read as Lagrange multipliers.
- :mod:`pp3rss.engines.mujoco_engine`: the exported MJCF model (its text needs no MuJoCo):
  inverse, MuJoCo's tree dynamics projected through its loop closures; forward, the model
  driven by our forces against the motion, within MuJoCo's own step/stiffness refinement.
"""
import numpy as np


def error_scales(peak, floor=1e-9):
    """Per-actuator error scales from peaks |Q| (6,): (scale, top, loaded), each (6,).

    top: the largest peak of the same kind (forces F_x..F_z, torques tau_1..3); loaded: the
    peak exceeds ``floor`` times top; scale: the peak where loaded, else top."""
    peak = np.asarray(peak, dtype=float)
    top = np.concatenate([np.full(3, peak[:3].max()), np.full(3, peak[3:].max())])
    loaded = peak > floor * top
    return np.where(loaded, peak, top), top, loaded
