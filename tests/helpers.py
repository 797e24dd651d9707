"""Shared pieces of the independent test-side formulations."""
import numpy as np


def explicit_R(eta):
    """Rz(yaw) Ry(pitch) Rx(roll) as a product of the three elementary rotations."""
    r, p, y = eta
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx
