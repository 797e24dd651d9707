"""pp3rss: kinematics and Gibbs-Appell dynamics of the PP-(3RSS-PS) hybrid robot.

Examples
--------
>>> from pp3rss import Robot
>>> robot = Robot.paper()
>>> q = robot.inverse_kinematics(robot.home)
"""
from .errors import (ConvergenceError, DataFileError, InputError, MissingExtraError,
                     Pp3rssError, RobotFileError, SingularityError, UnreachableError)
from .params import RobotParams
from .robot import Robot
from .version import __version__

__all__ = ["__version__", "Robot", "RobotParams", "Pp3rssError", "RobotFileError", "DataFileError", "InputError",
           "UnreachableError", "SingularityError", "ConvergenceError", "MissingExtraError"]
