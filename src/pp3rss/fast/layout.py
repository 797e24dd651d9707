"""The robot's constants as the kernels read them: one float64 vector per RobotParams.

The layout is declared once, in :data:`ENTRIES`: each entry has a name, a size, a unit and how
it is computed from the :class:`~pp3rss.params.RobotParams` (a schema attribute such as ``a`` or
``m_l`` read directly, or a derived quantity; the platform through ``p.platform_body``, which
already combines a payload).  Offsets are computed from the sizes (:data:`OFF`), the kernel-side
record :class:`Constants` has one field per scalar (``c.a``, ``c.inv_l``; a vector entry of size
n gives the fields ``name_0`` .. ``name_{n-1}``, read as ``c[OFF.name + i]``), and
:func:`constants` fills the vector.  Adding a constant is one entry here.  (This module does
not import numba: the entry points build the vector before any kernel is loaded; the kernels
read it as a record through :func:`pp3rss.fast.record.unpack`.)
"""
from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class Entry:
    """One entry of the constants vector: ``size`` floats [``unit``] computed by ``value(p)``."""

    name: str
    size: int
    unit: str
    value: Callable
    doc: str
    attr: bool = False      # the RobotParams attribute ``name`` itself (tests/test_fast.py
    #                         checks that each is one of params.SCHEMA)


def _attr(name, unit, doc):
    """An entry that is the schema attribute ``name`` of RobotParams itself."""
    return Entry(name, 1, unit, lambda p: getattr(p, name), doc, attr=True)


def _pv(p):
    return p.b * p.v_prime        # b v'_i (3, 3), one row per leg


#: The constants vector, in order.
ENTRIES: tuple[Entry, ...] = (
    _attr("a", "m", "rotary link length"),
    _attr("l", "m", "middle link length"),
    _attr("b", "m", "platform radius"),
    Entry("pvx", 3, "m", lambda p: _pv(p)[:, 0], "x components of b v'_i (leg i)"),
    Entry("pvy", 3, "m", lambda p: _pv(p)[:, 1], "y components of b v'_i (v'_i has no z)"),
    Entry("s", 3, "1", lambda p: p.branches, "IK branches s_i (eq. 8)"),
    _attr("m_x", "kg", "X carriage mass"),
    _attr("m_y", "kg", "Y carriage mass"),
    _attr("m_z", "kg", "piston mass"),
    _attr("m_a", "kg", "rotary link mass"),
    _attr("c_a", "m", "rotary link centre of mass from B along u_i"),
    Entry("I_aG", 1, "kg m^2", lambda p: p.I_a - p.m_a * p.c_a ** 2,
          "rotary link inertia about its centre of mass, I_a - m_a c_a^2"),
    _attr("m_l", "kg", "middle link mass"),
    Entry("lam", 1, "1", lambda p: p.c_l / p.l, "middle link centre of mass c_l / l"),
    _attr("I_lt", "kg m^2", "middle link transverse inertia"),
    Entry("dI_l", 1, "kg m^2", lambda p: p.I_la - p.I_lt, "I_la - I_lt"),
    Entry("m_P", 1, "kg", lambda p: p.platform_body.mass, "platform (with payload) mass"),
    Entry("c_P", 3, "m", lambda p: p.platform_body.com, "its centre of mass from M, in {M}"),
    Entry("I_P", 9, "kg m^2", lambda p: np.asarray(p.platform_body.inertia, float).ravel(),
          "its inertia about the centre of mass, in {M}, row-major"),
    Entry("g", 3, "m/s^2", lambda p: p.gravity, "gravity in {F}"),
    Entry("inv_l", 1, "1/m", lambda p: 1.0 / p.l, "1 / l"),
    Entry("two_a", 1, "m", lambda p: 2.0 * p.a, "2 a"),
    Entry("a2_l2", 1, "m^2", lambda p: p.a ** 2 - p.l ** 2, "a^2 - l^2"),
    Entry("inv_b3", 1, "1/m^3", lambda p: 1.0 / p.b ** 3, "1 / b^3"),
    Entry("rot", 6, "kg, kg m^2", lambda p: np.zeros(6),
          "inertia added to the diagonal of the joint-space M in forward dynamics only (0 in "
          ":func:`constants`; :func:`with_added_inertia` sets it, e.g. to the reflected rotor "
          "inertia ratio^2 J_r of :mod:`pp3rss.drives`)"),
)


def _offsets():
    off, k = {}, 0
    for e in ENTRIES:
        off[e.name] = k
        k += e.size
    return off, k


_OFFSETS, SIZE = _offsets()
#: offset of each entry in the vector (``OFF.pvx``), computed from the sizes
OFF = namedtuple("Offsets", [e.name for e in ENTRIES])(**_OFFSETS)
#: the kernel-side record: one float field per element of the vector
Constants = namedtuple("Constants", [e.name if e.size == 1 else f"{e.name}_{j}"
                                     for e in ENTRIES for j in range(e.size)])

#: Newton tolerance of the forward kinematics' kernels on the closure residual
#: | |d_i|^2 - l^2 | / (2 l) [m] and their iteration limit, those of
#: :func:`pp3rss.kinematics.forward_kinematics` (here, beside the layout, so that the entry
#: points read them without loading the kernels)
FK_TOL = 1e-12
FK_MAXITER = 50
#: the forward kinematics' working-mode check: the IK of its result gives back each theta_i
#: to this [rad]
FK_MODE_TOL = 1e-6

_CACHE: dict = {}


def constants(p) -> np.ndarray:
    """The constants vector (SIZE,) of a RobotParams (read-only), cached by identity (params are
    frozen)."""
    hit = _CACHE.get(id(p))
    if hit is not None and hit[0] is p:
        return hit[1]
    c = np.empty(SIZE)
    for e in ENTRIES:
        k = _OFFSETS[e.name]
        c[k:k + e.size] = np.ravel(np.asarray(e.value(p), dtype=float))
    c.setflags(write=False)
    if len(_CACHE) > 64:
        _CACHE.clear()
    _CACHE[id(p)] = (p, c)
    return c


def with_added_inertia(cst, diag) -> np.ndarray:
    """A copy (read-only) of the constants vector ``cst`` whose joint-space forward dynamics
    has ``diag`` (6,) [kg for q_x, q_y, q_z; kg m^2 for theta_i] added to the diagonal of M:
    qddot = (M + diag)^-1 (Q - h).  The inverse-dynamics kernels do not read it."""
    diag = np.asarray(diag, dtype=float)
    if diag.shape != (6,) or not np.all(np.isfinite(diag)) or np.any(diag < 0):
        raise ValueError(f"added inertia must be 6 finite numbers >= 0, got {diag!r}")
    c = np.array(cst, dtype=float)
    c[_OFFSETS["rot"]:_OFFSETS["rot"] + 6] = diag
    c.setflags(write=False)
    return c
