"""Robot parameters: geometry, mass properties, gravity; loading and validation of robot files.

The file format and every default are fixed in ``robot-model.md`` (Table 2 of the paper).
Parameters are immutable (frozen dataclasses holding read-only arrays).
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import RobotFileError


def _frozen(a):
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class RobotParams:
    """All parameters of one PP-(3RSS-PS) robot, SI units.

    Symbols are the paper's: a, l, b, beta_i; masses m_P1, m_P2, m_P3, m_a, m_l, m_P.
    """

    a: float                      # rotary link length |B A_i| [m]
    l: float                      # middle link length |A_i B_i| [m]
    b: float                      # platform radius |M B_i| [m]
    beta: np.ndarray              # (3,) platform joint angles beta_i [rad]
    m_x: float                    # X carriage mass m_P1 [kg]
    m_y: float                    # Y carriage mass m_P2 [kg]
    m_z: float                    # piston mass m_P3 [kg]
    m_a: float                    # rotary link mass [kg]
    c_a: float                    # rotary link centre of mass, distance from B along u_i [m]
    I_a: float                    # rotary link inertia about its rotation axis through B [kg m^2]
    m_l: float                    # middle link mass [kg]
    c_l: float                    # middle link centre of mass, distance from A_i along n_i [m]
    I_lt: float                   # middle link inertia about its CoM, transverse to n_i [kg m^2]
    I_la: float                   # middle link inertia about n_i [kg m^2]
    m_p: float                    # platform mass [kg]
    c_p: np.ndarray               # (3,) platform CoM offset from M, in {M} [m]
    I_p: np.ndarray               # (3, 3) platform inertia about its CoM, in {M} [kg m^2]
    gravity: np.ndarray           # (3,) gravitational acceleration in {F} [m/s^2]
    branches: np.ndarray          # (3,) IK branch signs s_i in {+1, -1}
    home: np.ndarray              # (6,) home pose x y z roll pitch yaw [m, rad]
    source: str = field(default="<parameters>", compare=False)

    def __post_init__(self):
        for name in ("beta", "c_p", "I_p", "gravity", "branches", "home"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    @property
    def v_prime(self):
        """(3, 3) unit vectors v'_i = [cos beta_i, sin beta_i, 0] in {M}, one row per leg."""
        return np.stack([np.cos(self.beta), np.sin(self.beta), np.zeros(3)], axis=-1)

    @property
    def total_mass(self):
        """Mass moved by the X axis [kg]: every body of the robot."""
        return self.m_x + self.m_y + self.m_z + 3 * self.m_a + 3 * self.m_l + self.m_p

    def replace(self, **changes) -> "RobotParams":
        """A copy with some parameters changed (validated again)."""
        new = dataclasses.replace(self, **changes)
        validate(new)
        return new

    def to_toml(self) -> str:
        """The robot file (robot-model.md format) that loads back to these parameters."""
        def vec(v):
            return "[" + ", ".join(repr(float(x)) for x in v) + "]"
        I = self.I_p
        return "\n".join([
            "[geometry]",
            f"rotary_link_length = {self.a!r}",
            f"middle_link_length = {self.l!r}",
            f"platform_radius = {self.b!r}",
            f"platform_joint_angles_deg = {vec(np.degrees(self.beta))}",
            "[assembly]",
            f"branches = [{', '.join(str(int(s)) for s in self.branches)}]",
            f"home = {vec(self.home)}",
            "[inertia.x_carriage]", f"mass = {self.m_x!r}",
            "[inertia.y_carriage]", f"mass = {self.m_y!r}",
            "[inertia.piston]", f"mass = {self.m_z!r}",
            "[inertia.rotary_link]", f"mass = {self.m_a!r}",
            f"com_distance = {self.c_a!r}", f"axial_inertia = {self.I_a!r}",
            "[inertia.middle_link]", f"mass = {self.m_l!r}",
            f"com_distance = {self.c_l!r}", f"transverse_inertia = {self.I_lt!r}",
            f"axial_inertia = {self.I_la!r}",
            "[inertia.platform]", f"mass = {self.m_p!r}", f"com = {vec(self.c_p)}",
            f"inertia = [{vec(I[0])}, {vec(I[1])}, {vec(I[2])}]",
            "[environment]", f"gravity = {vec(self.gravity)}",
            "",
        ])


# --- loading ------------------------------------------------------------------------------------

# (table, key) -> (attribute, kind); kind: "pos" > 0, "real" finite, "nonneg" >= 0,
# "vec3", "mat3", "angles3", "branches", "pose6".  None as attribute: handled separately.
_SCHEMA = {
    "geometry": {
        "rotary_link_length": ("a", "pos"),
        "middle_link_length": ("l", "pos"),
        "platform_radius": ("b", "pos"),
        "platform_joint_angles_deg": ("beta", "angles3"),
    },
    "assembly": {
        "branches": ("branches", "branches"),
        "home": ("home", "pose6"),
    },
    "inertia.x_carriage": {"mass": ("m_x", "pos")},
    "inertia.y_carriage": {"mass": ("m_y", "pos")},
    "inertia.piston": {"mass": ("m_z", "pos")},
    "inertia.rotary_link": {
        "mass": ("m_a", "pos"),
        "com_distance": ("c_a", "real"),
        "axial_inertia": ("I_a", "pos"),
    },
    "inertia.middle_link": {
        "mass": ("m_l", "pos"),
        "com_distance": ("c_l", "real"),
        "transverse_inertia": ("I_lt", "pos"),
        "axial_inertia": ("I_la", "pos"),
    },
    "inertia.platform": {
        "mass": ("m_p", "pos"),
        "com": ("c_p", "vec3"),
        "inertia": ("I_p", "mat3"),
    },
    "environment": {"gravity": ("gravity", "vec3")},
}
_OPTIONAL_TABLES = {"assembly", "environment"}
_OPTIONAL_KEYS = {("inertia.platform", "com")}
_DEFAULTS = {
    "branches": [1, 1, 1],
    "home": [0.0, 0.0, 0.50, 0.0, 0.0, 0.0],
    "c_p": [0.0, 0.0, 0.0],
    "gravity": [0.0, 0.0, -9.81],
}


def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _convert(value, kind, where):
    """Check one value of the robot file and return it in SI (radians for angles)."""
    def fail(what):
        raise RobotFileError(f"{where}: {what}")

    if kind in ("pos", "real", "nonneg"):
        if not _is_number(value):
            fail(f"must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            fail(f"must be finite, got {value!r}")
        if kind == "pos" and value <= 0:
            fail(f"must be > 0, got {value!r}")
        if kind == "nonneg" and value < 0:
            fail(f"must be >= 0, got {value!r}")
        return value
    if kind in ("vec3", "angles3", "branches", "pose6"):
        n = 6 if kind == "pose6" else 3
        if not isinstance(value, list) or len(value) != n or not all(_is_number(x) for x in value):
            fail(f"must be a list of {n} numbers, got {value!r}")
        arr = np.array(value, dtype=float)
        if not np.all(np.isfinite(arr)):
            fail(f"must be finite, got {value!r}")
        if kind == "branches":
            if not np.all(np.isin(arr, (-1.0, 1.0))):
                fail(f"each branch must be +1 or -1, got {value!r}")
        if kind == "angles3":
            arr = np.radians(arr)
            d = np.abs((arr[:, None] - arr[None, :] + np.pi) % (2 * np.pi) - np.pi)
            if np.any(d[np.triu_indices(3, 1)] < 1e-9):
                fail(f"the three angles must be distinct, got {value!r}")
        return arr
    if kind == "mat3":
        ok = (isinstance(value, list) and len(value) == 3
              and all(isinstance(r, list) and len(r) == 3 and all(_is_number(x) for x in r)
                      for r in value))
        if not ok:
            fail(f"must be a 3x3 list of lists of numbers, got {value!r}")
        arr = np.array(value, dtype=float)
        if not np.all(np.isfinite(arr)):
            fail("must be finite")
        return arr
    raise AssertionError(kind)  # pragma: no cover


def check_inertia(I, where):
    """Symmetric positive definite, and the principal moments satisfy the triangle inequality."""
    I = np.asarray(I, dtype=float)
    scale = max(np.max(np.abs(I)), 1e-300)
    if np.max(np.abs(I - I.T)) > 1e-12 * scale:
        raise RobotFileError(f"{where}: inertia matrix must be symmetric, got {I.tolist()}")
    lam = np.linalg.eigvalsh(I)
    if lam[0] <= 0:
        raise RobotFileError(
            f"{where}: inertia matrix must be positive definite, principal moments {lam.tolist()}")
    tol = 1e-12 * lam[-1]
    if lam[2] > lam[0] + lam[1] + tol:
        raise RobotFileError(
            f"{where}: principal moments {lam.tolist()} violate the triangle inequality "
            "(largest must not exceed the sum of the other two)")


def from_mapping(data, source="<mapping>", check_home=True) -> RobotParams:
    """Build and validate :class:`RobotParams` from the parsed content of a robot file."""
    if not isinstance(data, dict):
        raise RobotFileError(f"{source}: a robot file must be a TOML table")
    values = {}
    known_top = {t.split(".")[0] for t in _SCHEMA}
    for top in data:
        if top not in known_top:
            raise RobotFileError(f"{source}: unknown table [{top}] (expected one of "
                                 f"{', '.join(sorted(known_top))})")
    inertia = data.get("inertia", {})
    if not isinstance(inertia, dict):
        raise RobotFileError(f"{source}: [inertia] must be a table")
    for sub in inertia:
        if f"inertia.{sub}" not in _SCHEMA:
            raise RobotFileError(f"{source}: unknown table [inertia.{sub}]")
    for table, keys in _SCHEMA.items():
        node = data
        for part in table.split("."):
            node = node.get(part) if isinstance(node, dict) else None
            if node is None:
                break
        if node is None:
            if table in _OPTIONAL_TABLES:
                continue
            raise RobotFileError(f"{source}: missing table [{table}]")
        if not isinstance(node, dict):
            raise RobotFileError(f"{source}: [{table}] must be a table")
        for key in node:
            if key not in keys:
                raise RobotFileError(f"{source}: unknown key '{table}.{key}' "
                                     f"(expected one of {', '.join(keys)})")
        for key, (attr, kind) in keys.items():
            where = f"{source}: key '{table}.{key}'"
            if key not in node:
                if table in _OPTIONAL_TABLES or (table, key) in _OPTIONAL_KEYS:
                    continue
                raise RobotFileError(f"{source}: missing key '{table}.{key}'")
            values[attr] = _convert(node[key], kind, where)
    for attr, default in _DEFAULTS.items():
        values.setdefault(attr, np.array(default, dtype=float))
    params = RobotParams(**values, source=source)
    validate(params, check_home=check_home)
    return params


def validate(p: RobotParams, check_home=True):
    """Physical consistency of a parameter set; raises :class:`RobotFileError` naming the key."""
    src = p.source
    for attr, key in (("a", "geometry.rotary_link_length"), ("l", "geometry.middle_link_length"),
                      ("b", "geometry.platform_radius"), ("m_x", "inertia.x_carriage.mass"),
                      ("m_y", "inertia.y_carriage.mass"), ("m_z", "inertia.piston.mass"),
                      ("m_a", "inertia.rotary_link.mass"), ("m_l", "inertia.middle_link.mass"),
                      ("m_p", "inertia.platform.mass"),
                      ("I_lt", "inertia.middle_link.transverse_inertia"),
                      ("I_la", "inertia.middle_link.axial_inertia")):
        v = getattr(p, attr)
        if not (math.isfinite(v) and v > 0):
            raise RobotFileError(f"{src}: key '{key}' must be > 0, got {v!r}")
    # The middle link's centre of mass lies on the link (c_a may be negative: a counterweight)
    if not 0 <= p.c_l <= p.l:
        raise RobotFileError(f"{src}: key 'inertia.middle_link.com_distance' = {p.c_l!r} m must "
                             f"lie on the link, between 0 and l = {p.l!r} m")
    # Rotary link: I_a is about the axis through B, so it must hold the CoM's own share m_a c_a^2.
    if p.I_a < p.m_a * p.c_a ** 2 * (1 - 1e-12):
        raise RobotFileError(
            f"{src}: key 'inertia.rotary_link.axial_inertia' = {p.I_a!r} kg m^2 is below "
            f"m_a c_a^2 = {p.m_a * p.c_a ** 2!r} kg m^2 (it is taken about the axis through B)")
    check_inertia(np.diag([p.I_lt, p.I_lt, p.I_la]), f"{src}: [inertia.middle_link]")
    check_inertia(p.I_p, f"{src}: key 'inertia.platform.inertia'")
    if check_home:
        from .kinematics import check_home_pose
        check_home_pose(p)
    return p


def load_toml(path) -> RobotParams:
    """Read and validate a robot file (robot-model.md format)."""
    path = Path(path)
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise RobotFileError(f"{path}: cannot read robot file ({exc.strerror})") from None
    try:
        data = tomllib.loads(text.decode("utf-8"))
    except UnicodeDecodeError:
        raise RobotFileError(f"{path}: robot file is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise RobotFileError(f"{path}: not valid TOML ({exc})") from None
    return from_mapping(data, source=str(path))


def paper_params() -> RobotParams:
    """The paper's robot (Table 2), shipped as ``pp3rss/data/paper.toml``."""
    text = resources.files("pp3rss").joinpath("data/paper.toml").read_text(encoding="utf-8")
    return from_mapping(tomllib.loads(text), source="paper robot (Table 2)")
