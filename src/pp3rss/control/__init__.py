"""Closed-loop control: the model in the loop (``pp3rss track``).

- :mod:`.laws`: the control laws, compiled: computed torque (``ctc``) with the model's M and h,
  independent joint PD with gravity compensation (``pd``);
- :mod:`.track`: the closed loop, a plant robot (default the model) following a motion under a
  sampled controller with zero-order hold, measurement noise and delay, actuator saturation;
  metrics;
- :mod:`.plots`: desired against achieved, and the errors.

This subpackage uses the core (kinematics, the compiled kernels), the drives and the
integrator of :mod:`pp3rss.simulate`; the core never imports it.
"""
from .track import (CONTROLLERS, TrackResult, applied_forces, default_gains, limits_exceeded,
                    metrics, parse_gains, parse_noise, plant_differences, track)

__all__ = ["track", "TrackResult", "CONTROLLERS", "default_gains", "parse_gains",
           "parse_noise", "metrics", "plant_differences", "plot_tracking", "applied_forces",
           "limits_exceeded"]


def plot_tracking(result, path):
    """The figure of a run (:func:`pp3rss.control.plots.plot_tracking`)."""
    from .plots import plot_tracking as plot
    return plot(result, path)
