"""The figure of a closed-loop run: desired against achieved pose, and the errors."""
from __future__ import annotations

import numpy as np

from .track import DOFS


def plot_tracking(result, path):
    """Write a PNG (path or binary file object): one row per DOF (x .. yaw), left the desired
    and the plant's pose [m, rad] against time [s], right the error plant - desired (angles
    wrapped to (-pi, pi]); the control times where an actuator saturates are shaded."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result.t
    d, a = result.desired.pose, result.motion.pose
    e = a - d
    e[:, 3:] = (e[:, 3:] + np.pi) % (2 * np.pi) - np.pi
    fig, axes = plt.subplots(6, 2, figsize=(11, 12), sharex=True)
    sat = result.saturated.any(axis=1) if result.saturated.size else np.zeros(0, bool)
    for i, dof in enumerate(DOFS):
        unit = "m" if i < 3 else "rad"
        ax = axes[i, 0]
        ax.plot(t, d[:, i], "k--", lw=1.2, label="desired")
        ax.plot(t, a[:, i], "C0", lw=1.0, label="achieved")
        ax.set_ylabel(f"{dof} [{unit}]")
        ax = axes[i, 1]
        ax.plot(t, e[:, i], "C3", lw=1.0)
        ax.set_ylabel(f"error {dof} [{unit}]")
        for k in np.flatnonzero(sat):
            ax.axvspan(result.t_control[k], min(result.t_control[k + 1], t[-1]), color="C1",
                       alpha=0.15, lw=0)
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[0, 0].set_title("desired vs achieved")
    axes[0, 1].set_title("error (achieved - desired); shaded: saturation")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)
