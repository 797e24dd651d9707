"""What a rig can do: the feasibility of a motion, the datasheet envelope and the workspace,
all from the limits of the robot file (robot-model.md, "Limits") and the one admissibility
predicate :func:`pp3rss.admissibility.evaluate`.

- :func:`check` (``pp3rss check``): every violated limit of a motion, once (:mod:`.feasibility`);
- :func:`envelope` (``pp3rss envelope``): excursion, velocity, acceleration per DOF with the
  limit that binds each (:mod:`.envelope`);
- :func:`socket_report` (``pp3rss sockets``): the socket axes that centre the cones at home
  and the cone use of motions with them (:mod:`.sockets`);
- :func:`workspace` (``pp3rss workspace``): volume, slices, maximum tilt and singularity loci of
  the parallel part in (z, roll, pitch) (:mod:`.workspace`).

This subpackage uses the core (kinematics, dynamics, admissibility); the core never imports it.
"""
from __future__ import annotations

from importlib import resources

from .envelope import Envelope, envelope, plot_envelope
from .feasibility import CheckResult, Usage, Violation, check
from .sockets import SocketReport, home_socket_axes, socket_report
from .workspace import Workspace, workspace

__all__ = ["check", "CheckResult", "Usage", "Violation", "envelope", "Envelope", "plot_envelope",
           "workspace", "Workspace", "example_robot", "EXAMPLE_RIG", "socket_report",
           "SocketReport", "home_socket_axes"]

#: the example rig's robot file inside the package (the paper robot with realistic limits)
EXAMPLE_RIG = "data/example_rig.toml"


def example_robot(**kw):
    """The example rig: the paper's robot (Table 2) with the limits of
    ``pp3rss/data/example_rig.toml`` (docs/robot-model.md says why each was chosen)."""
    import tomllib

    from ..params import from_mapping
    from ..robot import Robot
    text = resources.files("pp3rss").joinpath(EXAMPLE_RIG).read_text(encoding="utf-8")
    return Robot(from_mapping(tomllib.loads(text), source="example rig (paper robot + limits)"),
                 **kw)
