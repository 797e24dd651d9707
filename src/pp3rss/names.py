"""The names of robot-model.md, one copy each, for every module to import.

- :data:`DOF_NAMES`: the six components of a pose (x, y, z [m], roll, pitch, yaw [rad], ZYX
  Euler angles, eq. 2), as a motion file's columns name them;
- :data:`ACTUATORS`: the six joint coordinates (actuators) q_x, q_y, q_z [m], theta1..3 [rad];
- :data:`FORCES`: the six generalized forces F_x, F_y, F_z [N], tau1..3 [N m], one per
  actuator, in the same order, as an actuator file names them;
- :data:`MOTOR_SPEED_COLUMNS`, :data:`MOTOR_TORQUE_COLUMNS`: an actuator file's motor columns;
- the items of the admissibility columns (:func:`constraint_names`, robot-model.md "Limits").

This module imports nothing of pp3rss: it is the lowest floor.
"""
from __future__ import annotations

DOF_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")
ACTUATORS = ("q_x", "q_y", "q_z", "theta1", "theta2", "theta3")
FORCES = ("F_x", "F_y", "F_z", "tau1", "tau2", "tau3")
#: motor columns of an actuator file of a robot with drives (robot-model.md, "Payload and
#: drives"): motor speed [rad/s] and torque [N m] of each actuator, in ACTUATORS order
MOTOR_SPEED_COLUMNS = tuple(f"motor_speed_{a}" for a in ACTUATORS)
MOTOR_TORQUE_COLUMNS = tuple(f"motor_torque_{a}" for a in ACTUATORS)

#: items of the admissibility columns: legs, pairs of legs, leg and piston, stroked actuators
LEG_ITEMS = ("leg 1", "leg 2", "leg 3")
PAIR_ITEMS = ("legs 1-2", "legs 1-3", "legs 2-3")
PISTON_ITEMS = ("leg 1-piston", "leg 2-piston", "leg 3-piston")
STROKE_ITEMS = ACTUATORS[:3]


def constraint_names(p):
    """The (limit, item) columns of :func:`pp3rss.admissibility.evaluate` for robot parameters
    ``p`` (a :class:`~pp3rss.params.RobotParams`), in order: reach and singularity always, each
    stroke, cone and clearance the robot file gives."""
    lim = p.limits
    names = [("reach", it) for it in LEG_ITEMS]
    names += [("singularity", it) for it in LEG_ITEMS] + [("singularity", "platform")]
    names += [("stroke", it) for it in STROKE_ITEMS if lim[it].stroke is not None]
    j = lim.joints
    if j.cone_A is not None:
        names += [("cone_A", it) for it in LEG_ITEMS]
    if j.cone_B is not None:
        names += [("cone_B", it) for it in LEG_ITEMS]
    if j.cone_M is not None:
        names.append(("cone_M", "platform"))
    c = lim.clearance
    if c.middle_link_radius is not None:
        names += [("clearance", it) for it in PAIR_ITEMS]
    if c.piston_radius is not None:
        names += [("clearance", it) for it in PISTON_ITEMS]
    return tuple(names)
