"""Robot parameters: one schema for the robot file, its loader, validator and writer.

The file format and every default are fixed in ``robot-model.md`` (Table 2 of the paper for the
defaults).  :data:`SCHEMA` lists every key of a robot file once: its table, name, kind of value,
unit, default and the :class:`RobotParams` attribute it fills.  Everything else is generated from
it: :func:`from_mapping` (the loader: unknown, missing and mistyped keys), :func:`verify` (the
value checks, also for parameters built in Python), :meth:`RobotParams.to_mapping` /
:meth:`RobotParams.to_toml` (the writer), :meth:`RobotParams.values` (the flat list of dotted keys
that sweeps and the compiled kernel read) and the key list of the docs.  Adding a key is one
line in :data:`SCHEMA` (plus the physics that uses it).

Tables
------
core (attributes of :class:`RobotParams`, the paper's symbols): ``[geometry]``,
``[assembly]`` (optional), ``[inertia.*]``, ``[environment]`` (optional).
sections (optional tables, :class:`Record` values): ``[payload]``, ``[drives.q_x|q_y|q_z|theta]``
(a drive on that actuator; ``theta``: the same drive on all three rotary axes),
``[limits.q_x|q_y|q_z|theta|joints|clearance]``.

Parameters are immutable (frozen dataclass holding read-only arrays), compare equal when every
value is equal, and hash accordingly.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from .admissibility import check_home_limits
from .errors import RobotFileError
from .kinematics import check_home_pose
from .names import ACTUATORS, STROKE_ITEMS

REQUIRED = object()     # default of a key that must be given
ABSENT = None           # default of an optional key with no value (a limit not checked)


@dataclass(frozen=True)
class Key:
    """One key of the robot file.

    table : dotted table name ("geometry", "limits.q_x"); name : key in that table;
    kind : the kind of value (see :data:`KINDS`); unit : SI unit as text;
    default : :data:`REQUIRED`, :data:`ABSENT` or a value (SI; for angles3deg in degrees);
    attr : the :class:`RobotParams` attribute of a core key (None for section keys);
    doc : what it is (the paper's symbol first where it has one).
    """

    table: str
    name: str
    kind: str
    unit: str
    default: object
    attr: str | None
    doc: str

    @property
    def dotted(self):
        return f"{self.table}.{self.name}"


def _k(table, name, kind, unit, default, attr, doc):
    return Key(table, name, kind, unit, default, attr, doc)


R, A = REQUIRED, ABSENT
_E3 = [0.0, 0.0, 1.0]

#: Every key of a robot file, in file order.
SCHEMA: tuple[Key, ...] = (
    # --- core: geometry, assembly, inertia, environment (robot-model.md, Table 2) ---
    _k("geometry", "rotary_link_length", "pos", "m", R, "a", "a: rotary link length |B A_i|"),
    _k("geometry", "middle_link_length", "pos", "m", R, "l", "l: middle link length |A_i B_i|"),
    _k("geometry", "platform_radius", "pos", "m", R, "b", "b: platform radius |M B_i|"),
    _k("geometry", "platform_joint_angles_deg", "angles3deg", "deg", R, "beta",
       "beta_i: platform joint angles (file: degrees; RobotParams.beta: rad)"),
    _k("assembly", "branches", "branches", "1", [1, 1, 1], "branches",
       "s_i in {+1, -1}: IK branch per leg (eq. 8), the working mode"),
    _k("assembly", "home", "pose6", "m, rad", [0.0, 0.0, 0.50, 0.0, 0.0, 0.0], "home",
       "home pose x y z roll pitch yaw"),
    _k("inertia.x_carriage", "mass", "pos", "kg", R, "m_x", "m_P1: X carriage mass"),
    _k("inertia.y_carriage", "mass", "pos", "kg", R, "m_y", "m_P2: Y carriage (base) mass"),
    _k("inertia.piston", "mass", "pos", "kg", R, "m_z", "m_P3: piston mass"),
    _k("inertia.rotary_link", "mass", "pos", "kg", R, "m_a", "m_a: rotary link mass"),
    _k("inertia.rotary_link", "com_distance", "real", "m", R, "c_a",
       "c_a: centre of mass from B along u_i (negative: a counterweight)"),
    _k("inertia.rotary_link", "axial_inertia", "pos", "kg m^2", R, "I_a",
       "I_a: inertia about the rotation axis through B"),
    _k("inertia.middle_link", "mass", "pos", "kg", R, "m_l", "m_l: middle link mass"),
    _k("inertia.middle_link", "com_distance", "nonneg", "m", R, "c_l",
       "c_l: centre of mass from A_i along n_i (0 <= c_l <= l)"),
    _k("inertia.middle_link", "transverse_inertia", "pos", "kg m^2", R, "I_lt",
       "inertia about the centre of mass, perpendicular to n_i"),
    _k("inertia.middle_link", "axial_inertia", "nonneg", "kg m^2", R, "I_la",
       "inertia about n_i (never enters Q: omega_i is perpendicular to n_i, eq. 12; 0 allowed)"),
    _k("inertia.platform", "mass", "pos", "kg", R, "m_p", "m_P: platform mass"),
    _k("inertia.platform", "com", "vec3", "m", [0.0, 0.0, 0.0], "c_p",
       "c_P: centre of mass from M, in {M}"),
    _k("inertia.platform", "inertia", "mat3", "kg m^2", R, "I_p",
       "I_P: inertia about the centre of mass, in {M}"),
    _k("environment", "gravity", "vec3", "m/s^2", [0.0, 0.0, -9.81], "gravity",
       "g: gravitational acceleration in {F}"),
    # --- payload: a rigid body fixed to the platform ---
    _k("payload", "mass", "pos", "kg", R, None, "payload mass"),
    _k("payload", "com", "vec3", "m", [0.0, 0.0, 0.0], None, "payload centre of mass, in {M}"),
    _k("payload", "inertia", "mat3psd", "kg m^2", R, None,
       "payload inertia about its own centre of mass, in {M}"),
) + tuple(
    key for act in ("q_x", "q_y", "q_z", "theta") for key in (
        _k(f"drives.{act}", "ratio", "pos", "rad/m or rad/rad", R, None,
           "motor rad per joint unit (screw, belt or gearbox)"),
        _k(f"drives.{act}", "rotor_inertia", "nonneg", "kg m^2", 0.0, None,
           "J_r: motor rotor (and the transmission's input side)"),
        _k(f"drives.{act}", "viscous", "nonneg", "N m s/rad", 0.0, None,
           "viscous friction at the motor"),
        _k(f"drives.{act}", "coulomb", "nonneg", "N m", 0.0, None,
           "Coulomb friction at the motor"),
        _k(f"drives.{act}", "efficiency", "efficiency", "1", 1.0, None,
           "efficiency of the transmission, in (0, 1]"),
        _k(f"drives.{act}", "peak_torque_curve", "curve", "rad/s, N m", A, None,
           "motor peak torque against |motor speed|: [[w, tau], ...] from w = 0, linear in "
           "between; beyond the last speed no torque is available"),
        _k(f"drives.{act}", "continuous_torque_curve", "curve", "rad/s, N m", A, None,
           "motor continuous (RMS) torque against |motor speed|, as peak_torque_curve"),
    )
) + tuple(
    key for act, kind in (("q_x", "force"), ("q_y", "force"), ("q_z", "force"),
                          ("theta", "torque")) for key in (
        (_k(f"limits.{act}", "stroke", "range2", "m", A, None,
            "allowed range [min, max] of the coordinate (q_z = z of M)"),) if act != "theta"
        else ()) + (
        _k(f"limits.{act}", "speed", "pos", "m/s" if kind == "force" else "rad/s", A, None,
           "peak |q-dot|"),
        _k(f"limits.{act}", "accel", "pos", "m/s^2" if kind == "force" else "rad/s^2", A, None,
           "peak |q-ddot|"),
        _k(f"limits.{act}", kind, "pos", "N" if kind == "force" else "N m", A, None,
           f"peak |{'F' if kind == 'force' else 'tau'}|"),
        _k(f"limits.{act}", f"{kind}_rms", "pos", "N" if kind == "force" else "N m", A, None,
           "RMS over a motion (continuous rating; trapezoidal rule in time)"),
        _k(f"limits.{act}", "power", "pos", "W", A, None, "peak |Q q-dot|"),
    )
) + (
    _k("limits.joints", "cone_A", "cone", "rad", A, None,
       "largest angle between n_i and the socket axis at A_i"),
    _k("limits.joints", "socket_axis_A", "unit3", "1", _E3, None,
       "socket axis at A_i in the rotary link's frame (u_i, t_i, e3)"),
    _k("limits.joints", "cone_B", "cone", "rad", A, None,
       "largest angle between -n_i and the socket axis at B_i"),
    _k("limits.joints", "socket_axis_B", "unit3", "1", [0.0, 0.0, -1.0], None,
       "socket axis at B_i in leg i's platform frame (v'_i, e3 x v'_i, e3), turned by R"),
    _k("limits.joints", "cone_M", "cone", "rad", A, None,
       "the piston's S joint: largest angle between R e3 and e3 (platform tilt)"),
    _k("limits.joints", "load_A", "pos", "N", A, None,
       "rating of the S joints at A_i: peak |F_A_i| (pp3rss loads)"),
    _k("limits.joints", "load_B", "pos", "N", A, None,
       "rating of the S joints at B_i: peak |F_B_i|"),
    _k("limits.joints", "load_M", "pos", "N", A, None,
       "rating of the piston's S joint at M: peak |F_M|"),
    _k("limits.clearance", "middle_link_radius", "nonneg", "m", A, None,
       "capsule radius r: segments A_i B_i stay 2 r apart, pairwise"),
    _k("limits.clearance", "piston_radius", "nonneg", "m", A, None,
       "capsule radius r_p of the segment from B (z = 0) to M; each middle link stays "
       "r + r_p away"),
)
del R, A

#: Tables that may be left out of a file (all keys then take their defaults or stay absent).
OPTIONAL_TABLES = frozenset(
    {"assembly", "environment", "payload"}
    | {k.table for k in SCHEMA if k.table.startswith(("drives.", "limits."))})

#: kinds of values: what the file holds, and the check applied (also to RobotParams built in
#: Python).  pos > 0, nonneg >= 0, real finite, efficiency in (0, 1], cone in (0, pi];
#: vec3 / unit3 (non-zero) / pose6 / branches (+-1) / angles3deg (distinct) lists;
#: mat3 (symmetric positive definite inertia, triangle inequality), mat3psd (semi-definite);
#: range2 [min, max] with min <= max; curve [[w, tau], ...] (w from 0, increasing; tau >= 0).
KINDS = ("pos", "nonneg", "real", "efficiency", "cone", "vec3", "unit3", "pose6", "branches",
         "angles3deg", "mat3", "mat3psd", "range2", "curve")

#: Largest magnitude of any number in a robot file (SI): beyond it squares of lengths and
#: products of masses would overflow, and no robot is that large.
MAX_MAGNITUDE = 1e12

#: Table 1 actuator names and the limits / drives table of each.
ACTUATOR_TABLE = {"q_x": "q_x", "q_y": "q_y", "q_z": "q_z",
                  "theta1": "theta", "theta2": "theta", "theta3": "theta"}

_CORE = tuple(k for k in SCHEMA if k.attr is not None)
_TABLES = tuple(dict.fromkeys(k.table for k in SCHEMA))
_GROUPS = frozenset(t.split(".")[0] for t in _TABLES if "." in t)      # inertia, drives, limits
_KNOWN = tuple(dict.fromkeys(t.split(".")[0] + (".*" if "." in t else "") for t in _TABLES))


def keys_of(table):
    """The :class:`Key` entries of one table, in file order."""
    return tuple(k for k in SCHEMA if k.table == table)


def key(dotted):
    """The :class:`Key` of a dotted name ("limits.q_x.speed"); KeyError if there is none."""
    for k in SCHEMA:
        if k.dotted == dotted:
            return k
    raise KeyError(dotted)


# --- sections: payload, drives, limits ------------------------------------------------------------

class Record:
    """The values of one optional table (e.g. ``[limits.q_x]``), read-only, by attribute or key.

    Every key of the table is present; a key the file does not give holds its default
    (None for an absent limit, which is then not checked).
    """

    __slots__ = ("_table", "_values")

    def __init__(self, table, values):
        object.__setattr__(self, "_table", table)
        object.__setattr__(self, "_values", dict(values))

    def __getattr__(self, name):
        try:
            return self._values[name]
        except KeyError:
            raise AttributeError(f"[{self._table}] has no key '{name}'") from None

    def __getitem__(self, name):
        return self._values[name]

    def __setattr__(self, name, value):
        raise AttributeError("robot parameters are immutable")

    def items(self):
        return self._values.items()

    def __reduce__(self):
        return (Record, (self._table, self._values))

    @property
    def table(self):
        return self._table

    def given(self):
        """Names of the keys with a value (not None)."""
        return [k for k, v in self._values.items() if v is not None]

    def __repr__(self):
        return f"Record([{self._table}] {self._values})"


class Group:
    """The optional tables under one prefix (``drives``, ``limits``), by name: ``g.q_x`` or
    ``g["q_x"]`` is a :class:`Record`, or None for a table absent from the file where absence
    matters (a drive); limits tables are always there (their keys None when not given)."""

    __slots__ = ("_prefix", "_records")

    def __init__(self, prefix, records):
        object.__setattr__(self, "_prefix", prefix)
        object.__setattr__(self, "_records", dict(records))

    def __getattr__(self, name):
        try:
            return self._records[name]
        except KeyError:
            raise AttributeError(f"no table [{self._prefix}.{name}]") from None

    def __getitem__(self, name):
        return self._records[name]

    def __setattr__(self, name, value):
        raise AttributeError("robot parameters are immutable")

    def __contains__(self, name):
        return self._records.get(name) is not None

    def items(self):
        return self._records.items()

    def __reduce__(self):
        return (Group, (self._prefix, self._records))

    def actuator(self, j):
        """The record of actuator j (0..5 or a name of :data:`ACTUATORS`): q_x, q_y, q_z, or
        the shared ``theta`` table for theta1..3 (None if absent)."""
        name = ACTUATORS[j] if isinstance(j, (int, np.integer)) else j
        return self._records.get(ACTUATOR_TABLE[name])

    def any(self):
        """True if any table of the group is present and, for limits, gives a limit (a
        socket axis alone limits nothing)."""
        return any(r is not None and (self._prefix == "drives" or any(
            key(f"{r.table}.{n}").kind != "unit3" for n in r.given()))
            for r in self._records.values())

    def __repr__(self):
        return f"Group({self._prefix}: {self._records})"


@dataclass(frozen=True)
class RigidBody:
    """Mass properties: mass [kg], com (3,) [m] and inertia (3, 3) [kg m^2] about the centre
    of mass, both in the body's frame."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray


def combine(body1: RigidBody, body2: RigidBody) -> RigidBody:
    """The rigid body made of two fixed to each other (parallel-axis theorem), same frame.

    m = m1 + m2, c = (m1 c1 + m2 c2) / m, I = sum of I_k + m_k (|d_k|^2 1 - d_k d_k^T) with
    d_k = c_k - c.
    """
    m = body1.mass + body2.mass
    c = (body1.mass * np.asarray(body1.com) + body2.mass * np.asarray(body2.com)) / m
    inertia = np.zeros((3, 3))
    for b in (body1, body2):
        d = np.asarray(b.com, dtype=float) - c
        inertia += np.asarray(b.inertia, dtype=float) + b.mass * (d @ d * np.eye(3)
                                                                  - np.outer(d, d))
    return RigidBody(float(m), _frozen(c), _frozen(inertia))


# --- the parameters ---------------------------------------------------------------------------------

def _frozen(a):
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def freeze_value(v):
    """A value as RobotParams holds it: None and text as they are, a list or array as a
    read-only float array, a number as a float."""
    if v is None or isinstance(v, str):
        return v
    if isinstance(v, (list, tuple, np.ndarray)):
        return _frozen(v)
    return float(v)


def _empty_sections():
    groups = {}
    for t in _TABLES:
        if t.startswith(("drives.", "limits.")):
            prefix, name = t.split(".", 1)
            groups.setdefault(prefix, {})[name] = (
                None if prefix == "drives" else
                Record(t, {k.name: default_value(k) for k in keys_of(t)}))
    return groups


def default_value(k):
    """The value a :class:`Key` ``k`` takes when the file does not give it (None for a
    required key or an optional one without default), frozen (:func:`freeze_value`)."""
    if k.default is REQUIRED or k.default is None:
        return None
    return freeze_value(k.default)


@dataclass(frozen=True, eq=False)
class RobotParams:
    """All parameters of one PP-(3RSS-PS) robot, SI units.

    Symbols are the paper's: a, l, b, beta_i; masses m_P1, m_P2, m_P3, m_a, m_l, m_P.  The core
    attributes below are filled from the keys of :data:`SCHEMA` that name them; ``payload``,
    ``drives`` and ``limits`` hold the optional tables.  ``==`` compares every value; parameters
    hash by value.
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
    m_p: float                    # platform mass [kg] (the platform alone, without payload)
    c_p: np.ndarray               # (3,) platform CoM offset from M, in {M} [m]
    I_p: np.ndarray               # (3, 3) platform inertia about its CoM, in {M} [kg m^2]
    gravity: np.ndarray           # (3,) gravitational acceleration in {F} [m/s^2]
    branches: np.ndarray          # (3,) IK branch signs s_i in {+1, -1}
    home: np.ndarray              # (6,) home pose x y z roll pitch yaw [m, rad]
    payload: Record | None = None          # [payload]: mass, com, inertia (None: no payload)
    drives: Group = None                   # [drives.*]: q_x, q_y, q_z, theta (None if absent)
    limits: Group = None                   # [limits.*]: q_x, q_y, q_z, theta, joints, clearance
    source: str = field(default="<parameters>")

    def __post_init__(self):
        for k in _CORE:
            if k.kind not in ("pos", "nonneg", "real"):
                object.__setattr__(self, k.attr, _frozen(getattr(self, k.attr)))
            else:
                object.__setattr__(self, k.attr, float(getattr(self, k.attr)))
        empty = _empty_sections()
        for prefix in ("drives", "limits"):
            g = getattr(self, prefix)
            if g is None:
                g = Group(prefix, empty[prefix])
            elif isinstance(g, dict):
                g = Group(prefix, {**empty[prefix], **g})
            object.__setattr__(self, prefix, g)

    # --- derived quantities ---

    @property
    def v_prime(self):
        """(3, 3) unit vectors v'_i = [cos beta_i, sin beta_i, 0] in {M}, one row per leg."""
        return np.stack([np.cos(self.beta), np.sin(self.beta), np.zeros(3)], axis=-1)

    @property
    def platform_body(self) -> RigidBody:
        """The moving platform as the dynamics sees it: the platform combined with the payload
        (parallel-axis theorem) when there is one, in {M}.  Every model uses this body."""
        own = RigidBody(self.m_p, self.c_p, self.I_p)
        if self.payload is None:
            return own
        return combine(own, RigidBody(self.payload.mass, self.payload.com,
                                      self.payload.inertia))

    @property
    def total_mass(self):
        """Mass moved by the X axis [kg]: every body of the robot, payload included."""
        return (self.m_x + self.m_y + self.m_z + 3 * self.m_a + 3 * self.m_l
                + self.platform_body.mass)

    @property
    def has_limits(self):
        """True if the robot file gives at least one limit (a ``[limits.*]`` key, or a drive's
        torque-speed curve)."""
        return self.limits.any() or any(
            r is not None and (r.peak_torque_curve is not None
                               or r.continuous_torque_curve is not None)
            for _, r in self.drives.items())

    # --- identity ---

    def values(self) -> dict:
        """Every key of the robot file with its value (SI; angles3deg in degrees as in the
        file), as {dotted key: value}; keys of absent optional tables are left out."""
        out = {}
        for table, d in self.to_mapping_tables().items():
            for name, v in d.items():
                out[f"{table}.{name}"] = v
        return out

    def _identity(self):
        parts = []
        for k in _CORE:
            parts.append(np.asarray(getattr(self, k.attr), dtype=float).tobytes())
        for sec in (self.payload,) + tuple(r for _, r in self.drives.items()) + tuple(
                r for _, r in self.limits.items()):
            if sec is None:
                parts.append(b"-")
                continue
            for name, v in sec.items():
                parts.append(name.encode() + (b"-" if v is None else
                                              np.asarray(v, dtype=float).tobytes()))
        return tuple(parts)

    def __eq__(self, other):
        if not isinstance(other, RobotParams):
            return NotImplemented
        return self._identity() == other._identity()

    def __hash__(self):
        return hash(self._identity())

    def replace(self, **changes) -> "RobotParams":
        """A copy with some attributes changed (verified again)."""
        new = dataclasses.replace(self, **changes)
        verify(new)
        return new

    # --- writing ---

    def to_mapping_tables(self) -> dict:
        """{table: {key: value}} of every table with values, plain Python numbers and lists."""
        out = {}
        for k in SCHEMA:
            v = self._file_value(k)
            if v is None:
                continue
            out.setdefault(k.table, {})[k.name] = v
        return out

    def _file_value(self, k):
        if k.attr is not None:
            v = getattr(self, k.attr)
        else:
            prefix = k.table.split(".")[0]
            if prefix == "payload":
                rec = self.payload
            else:
                rec = getattr(self, prefix)[k.table.split(".", 1)[1]]
            if rec is None:
                return None
            v = rec[k.name]
        if v is None:
            return None
        if k.attr is None and k.default is not REQUIRED and k.default is not None and \
                np.array_equal(np.asarray(v, dtype=float), np.asarray(k.default, dtype=float)):
            return None     # an optional table's key at its default is not written
        if k.kind == "angles3deg":
            v = np.degrees(v)
        if k.kind == "branches":
            return [int(s) for s in v]
        return np.asarray(v, dtype=float).tolist() if np.ndim(v) else float(v)

    def to_mapping(self) -> dict:
        """The robot file as nested dicts (as :func:`tomllib.loads` gives it), which
        :func:`from_mapping` loads back to equal parameters."""
        nested = {}
        for table, d in self.to_mapping_tables().items():
            node = nested
            for part in table.split("."):
                node = node.setdefault(part, {})
            node.update(d)
        return nested

    def to_toml(self) -> str:
        """The robot file (robot-model.md format) that loads back to these parameters."""
        lines = []
        for table, d in self.to_mapping_tables().items():
            lines.append(f"[{table}]")
            for name, v in d.items():
                lines.append(f"{name} = {toml_value(v)}")
        return "\n".join(lines) + "\n"


def toml_value(v):
    """TOML text of a robot-file value: a number (int as written, float by repr, exact) or a
    nested list of them."""
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, int):
        return str(v)
    return repr(float(v))


# --- checking values (one place for the file and for Python) ---------------------------------------

def _is_number(v):
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _convert(value, kind, where):
    """Check the type and shape of one file value and return it in SI (radians for
    angles3deg); value checks follow in :func:`check_value`."""
    def fail(what):
        raise RobotFileError(f"{where}: {what}")

    def numbers(v, n):
        return (isinstance(v, list) and len(v) == n and all(_is_number(x) for x in v))

    if kind in ("pos", "nonneg", "real", "efficiency", "cone"):
        if not _is_number(value):
            fail(f"must be a number, got {value!r}")
        return float(value)
    if kind in ("vec3", "unit3", "angles3deg", "branches", "pose6", "range2"):
        n = {"pose6": 6, "range2": 2}.get(kind, 3)
        if not numbers(value, n):
            what = "[min, max]" if kind == "range2" else f"a list of {n} numbers"
            fail(f"must be {what}, got {value!r}")
        arr = np.array(value, dtype=float)
        return np.radians(arr) if kind == "angles3deg" else arr
    if kind in ("mat3", "mat3psd"):
        if not (isinstance(value, list) and len(value) == 3
                and all(numbers(r, 3) for r in value)):
            fail(f"must be a 3x3 list of lists of numbers, got {value!r}")
        return np.array(value, dtype=float)
    if kind == "curve":
        if not (isinstance(value, list) and len(value) >= 1
                and all(numbers(r, 2) for r in value)):
            fail(f"must be a list of [speed, torque] pairs, got {value!r}")
        return np.array(value, dtype=float)
    raise AssertionError(kind)  # pragma: no cover


def check_value(v, kind, where):
    """Value checks of a kind (:data:`KINDS`); raises :class:`RobotFileError` at ``where``."""
    def fail(what):
        raise RobotFileError(f"{where}: {what}")

    arr = np.asarray(v, dtype=float)
    if not np.all(np.isfinite(arr)):
        fail(f"must be finite, got {_show(v)}")
    if np.any(np.abs(arr) > MAX_MAGNITUDE):
        fail(f"must not exceed {MAX_MAGNITUDE:g} in magnitude (SI units), got {_show(v)}")
    if kind == "pos" and not v > 0:
        fail(f"must be > 0, got {_show(v)}")
    if kind == "nonneg" and not v >= 0:
        fail(f"must be >= 0, got {_show(v)}")
    if kind == "efficiency" and not 0 < v <= 1:
        fail(f"must be in (0, 1], got {_show(v)}")
    if kind == "cone" and not 0 < v <= math.pi:
        fail(f"must be an angle in (0, pi] rad, got {_show(v)}")
    shapes = {"vec3": (3,), "unit3": (3,), "angles3deg": (3,), "branches": (3,),
              "pose6": (6,), "range2": (2,), "mat3": (3, 3), "mat3psd": (3, 3)}
    if kind in shapes and arr.shape != shapes[kind]:
        fail(f"must have shape {shapes[kind]}, got {arr.shape}")
    if kind == "unit3" and not np.linalg.norm(arr) > 1e-12:
        fail(f"must be a non-zero vector, got {_show(v)}")
    if kind == "branches" and not np.all(np.isin(arr, (-1.0, 1.0))):
        fail(f"each branch must be +1 or -1, got {_show(v)}")
    if kind == "angles3deg":
        d = np.abs((arr[:, None] - arr[None, :] + np.pi) % (2 * np.pi) - np.pi)
        if np.any(d[np.triu_indices(3, 1)] < 1e-9):
            fail(f"the three angles must be distinct, got {_show(np.degrees(arr))} deg")
    if kind == "range2" and not arr[0] <= arr[1]:
        fail(f"min must not exceed max, got {_show(v)}")
    if kind in ("mat3", "mat3psd"):
        check_inertia(arr, where, definite=kind == "mat3")
    if kind == "curve":
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 1:
            fail(f"must be a list of [speed, torque] pairs, got {_show(v)}")
        w, tau = arr[:, 0], arr[:, 1]
        if w[0] != 0.0:
            fail(f"the first speed must be 0, got {float(w[0])!r}")
        if np.any(np.diff(w) <= 0):
            fail(f"speeds must strictly increase, got {_show(w)}")
        if np.any(tau < 0):
            fail(f"torques must be >= 0, got {_show(tau)}")


def _show(v):
    if isinstance(v, np.ndarray):
        return repr(v.tolist())
    if isinstance(v, np.floating):
        return repr(float(v))
    return repr(v)


def check_inertia(I, where, definite=True):
    """Symmetric, positive definite (semi-definite with ``definite=False``), and the principal
    moments satisfy the triangle inequality."""
    I = np.asarray(I, dtype=float)
    scale = max(np.max(np.abs(I)), 1e-300)
    if np.max(np.abs(I - I.T)) > 1e-12 * scale:
        raise RobotFileError(f"{where}: inertia matrix must be symmetric, got {I.tolist()}")
    lam = np.linalg.eigvalsh(I)
    if (lam[0] <= 0) if definite else (lam[0] < -1e-12 * scale):
        raise RobotFileError(
            f"{where}: inertia matrix must be positive {'definite' if definite else 'semi-definite'}, "
            f"principal moments {lam.tolist()}")
    tol = 1e-12 * max(lam[-1], 0.0)
    if lam[2] > lam[0] + lam[1] + tol:
        raise RobotFileError(
            f"{where}: principal moments {lam.tolist()} violate the triangle inequality "
            "(largest must not exceed the sum of the other two)")


# --- loading ---------------------------------------------------------------------------------------

def from_mapping(data, source="<mapping>", check_home=True) -> RobotParams:
    """Build and verify :class:`RobotParams` from the parsed content of a robot file."""
    if not isinstance(data, dict):
        raise RobotFileError(f"{source}: a robot file must be a TOML table")
    tables = _collect_tables(data, source)
    core, sections = {}, {}
    for table in _TABLES:
        node = tables.get(table)
        keys = keys_of(table)
        if node is None:
            if table in OPTIONAL_TABLES:
                continue
            raise RobotFileError(f"{source}: missing table [{table}]")
        names = [k.name for k in keys]
        for name in node:
            if name not in names:
                raise RobotFileError(f"{source}: unknown key '{table}.{name}' "
                                     f"(expected one of {', '.join(names)})")
        values = {}
        for k in keys:
            where = f"{source}: key '{k.dotted}'"
            if k.name in node:
                v = _convert(node[k.name], k.kind, where)
            elif k.default is REQUIRED:
                raise RobotFileError(f"{source}: missing key '{k.dotted}'")
            else:
                v = default_value(k)
            values[k.name] = v
            if k.attr is not None:
                core[k.attr] = v
        if table.startswith(("payload", "drives.", "limits.")):
            sections[table] = values
    for k in _CORE:                      # optional core tables left out: defaults
        core.setdefault(k.attr, default_value(k))
    groups = {"drives": {}, "limits": {}}
    payload = None
    for table, values in sections.items():
        if table == "payload":
            payload = Record(table, {n: freeze_value(v) for n, v in values.items()})
        else:
            prefix, name = table.split(".", 1)
            groups[prefix][name] = Record(table, {n: freeze_value(v) for n, v in values.items()})
    params = RobotParams(**core, payload=payload, drives=groups["drives"],
                         limits=groups["limits"], source=source)
    verify(params, check_home=check_home)
    return params


def _collect_tables(data, source):
    """{dotted table: its content} of a parsed robot file; unknown tables are errors."""
    out = {}
    for top, node in data.items():
        if top in _GROUPS:
            if not isinstance(node, dict):
                raise RobotFileError(f"{source}: [{top}] must be a table")
            items = [(f"{top}.{sub}", v) for sub, v in node.items()]
        else:
            items = [(top, node)]
        for table, v in items:
            if top in _GROUPS and not isinstance(v, dict):
                subs = [t for t in _TABLES if t.startswith(top + ".")]
                raise RobotFileError(f"{source}: key '{table}' is not in a table: the keys of "
                                     f"[{top}] belong in one of {', '.join(subs)}")
            if table not in _TABLES:
                raise RobotFileError(f"{source}: unknown table [{table}] (expected one of "
                                     f"{', '.join(_KNOWN)})")
            if not isinstance(v, dict):
                raise RobotFileError(f"{source}: [{table}] must be a table")
            out[table] = v
    return out


def verify(p: RobotParams, check_home=True):
    """Check every value of a parameter set and its physical consistency; raises
    :class:`RobotFileError` naming the key (also for parameters built in Python)."""
    src = p.source
    for k in SCHEMA:
        v = p._file_value(k) if k.attr is None else getattr(p, k.attr)
        if v is None:
            continue
        if k.kind == "angles3deg":
            v = np.asarray(v, dtype=float)          # checked in radians
        check_value(v, k.kind, f"{src}: key '{k.dotted}'")
    # The middle link's centre of mass lies on the link (c_a may be negative: a counterweight)
    if not 0 <= p.c_l <= p.l:
        raise RobotFileError(f"{src}: key 'inertia.middle_link.com_distance' = {p.c_l!r} m must "
                             f"lie on the link, between 0 and l = {p.l!r} m")
    # Rotary link: I_a is about the axis through B, so it must hold the CoM's own share m_a c_a^2.
    if p.I_a < p.m_a * p.c_a ** 2 * (1 - 1e-12):
        raise RobotFileError(
            f"{src}: key 'inertia.rotary_link.axial_inertia' = {p.I_a!r} kg m^2 is below "
            f"m_a c_a^2 = {p.m_a * p.c_a ** 2!r} kg m^2 (it is taken about the axis through B)")
    check_inertia(np.diag([p.I_lt, p.I_lt, p.I_la]), f"{src}: [inertia.middle_link]",
                  definite=False)
    if check_home:
        check_home_pose(p)
        _check_home_strokes(p)
        check_home_limits(p)                            # cones and clearances
    return p


def _check_home_strokes(p):
    """The home pose must lie within the robot's own strokes (q_x = x, q_y = y, q_z = z)."""
    for j, name in enumerate(STROKE_ITEMS):
        stroke = p.limits[name].stroke
        if stroke is not None and not stroke[0] <= p.home[j] <= stroke[1]:
            raise RobotFileError(
                f"{p.source}: key 'limits.{name}.stroke' = {stroke.tolist()}: the home pose "
                f"has {name} = {float(p.home[j])!r} m outside its own stroke")


def read_toml(path, what="robot file", error=RobotFileError) -> dict:
    """The parsed content of a TOML file; ``error`` (a :class:`Pp3rssError` class) names the
    file and says what is wrong (unreadable, not UTF-8, not TOML), ``what`` it should be."""
    path = Path(path)
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise error(f"{path}: cannot read {what} ({exc.strerror})") from None
    try:
        return tomllib.loads(text.decode("utf-8"))
    except UnicodeDecodeError:
        raise error(f"{path}: {what} is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None


def load_toml(path) -> RobotParams:
    """Read and verify a robot file (robot-model.md format)."""
    return from_mapping(read_toml(path), source=str(path))


def paper_params() -> RobotParams:
    """The paper's robot (Table 2), shipped as ``pp3rss/data/paper.toml``."""
    text = resources.files("pp3rss").joinpath("data/paper.toml").read_text(encoding="utf-8")
    return from_mapping(tomllib.loads(text), source="paper robot (Table 2)")
