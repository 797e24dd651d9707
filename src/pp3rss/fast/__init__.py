"""Compiled dynamics (numba): the same model as the readable numpy reference
(:mod:`pp3rss.kinematics`, :mod:`pp3rss.bodies`, :mod:`pp3rss.dynamics`), written out scalar by
scalar so that one pass computes a whole state.

Layout (each module holds one kind of thing):

- :mod:`~pp3rss.fast.jit`: how kernels are compiled (IEEE semantics, on-disk cache with a
  fallback) and the status bits they return;
- :mod:`~pp3rss.fast.layout`: the robot's constants vector, its layout declared once;
- :mod:`~pp3rss.fast.trig`: polynomial sin/cos, atan2 and acos (vectorisable, within 1-2 ulp of
  libm);
- :mod:`~pp3rss.fast.legs`: the leg and platform phases shared by every kernel (position, frame,
  velocity, Gibbs-Appell partials, assembly into Q), as named records;
- :mod:`~pp3rss.fast.task`: task-space kernels (inverse dynamics with IK and singularity
  measures fused, batch and single state);
- :mod:`~pp3rss.fast.joint`: joint-space kernels (forward kinematics, forward dynamics, the
  simulation's right-hand side and singularity event, M and h of a joint state);
- :mod:`~pp3rss.fast.geometry`: the admissibility predicate's segment distances (link
  clearances);
- :mod:`~pp3rss.fast.admissibility`: the admissibility predicate (every margin of
  :func:`pp3rss.admissibility.evaluate`, one pose per loop iteration) and its constants vector;
- :mod:`~pp3rss.fast.reduce`: the reductions of ``pp3rss check`` over a piece of a motion
  (first, worst sample and used fraction of every limit);
- :mod:`~pp3rss.fast.integrate`: the compiled time integration (scipy's RK45, Dormand-Prince
  5(4), as one loop over the samples with the singularity event);
- :mod:`~pp3rss.fast.aot`: the batch kernels compiled ahead of time into extension modules
  (loaded without numba), the JIT kernel where they are not built (:func:`aot.kernel`);
- :mod:`~pp3rss.fast.api`: the Python entry points, re-exported here.

Importing this package does not import numba: the entry points, the layouts
(:mod:`~pp3rss.fast.layout`, :mod:`~pp3rss.fast.admissibility_layout`) and :mod:`~pp3rss.fast.aot`
are plain Python; a kernel module (and numba) is imported on the first call that needs its
JIT kernel, and the other names of this package (the status bits, :data:`CHUNK`, the kernel
modules) on first access.

Compiled with ``fastmath=False`` (no reassociation, no FMA contraction), the kernels agree with
the reference to round-off.  :mod:`pp3rss.robot` imports this package on the first compiled
call and uses the numpy reference when numba is missing (:func:`available`); without numba the
kernels run as plain Python (slow, the same arithmetic).  Speeds are measured by
``benchmarks/bench.py`` (``make bench``; results in docs/performance.md).

Errors: the kernels do not raise.  Each sample or state gets a status (:data:`UNREACHABLE`,
:data:`SINGULAR`, :data:`NONFINITE`, :data:`NO_FK`, distinct bits); the entry points return
``None`` or the status, and the callers run the reference path, which raises the exact located
error.
"""
from .api import (admissibility_arrays, evaluate, forward_dynamics, forward_kinematics,
                  forward_kinematics_trajectory, inverse_dynamics, joint_accelerations,
                  joint_motion, joint_state, kernels, singularity_margin, task_rates)
from .layout import FK_MAXITER, FK_TOL, constants

__all__ = ["admissibility_arrays", "available", "constants", "evaluate", "forward_dynamics",
           "forward_kinematics", "forward_kinematics_trajectory", "inverse_dynamics",
           "joint_accelerations", "joint_motion", "joint_state", "kernels",
           "singularity_margin", "task_rates", "UNREACHABLE", "SINGULAR", "NONFINITE", "NO_FK",
           "FK_TOL", "FK_MAXITER", "CHUNK", "trig"]

#: names read from a kernel module on first access (importing it imports numba)
_LAZY = {"UNREACHABLE": "jit", "SINGULAR": "jit", "NONFINITE": "jit", "NO_FK": "jit",
         "CHUNK": "task"}
_MODULES = frozenset({"admissibility", "geometry", "integrate", "jit", "joint", "legs",
                      "record", "reduce", "task", "trig"})


def available() -> bool:
    """True if the compiled kernels can be used: numba is installed (found without importing
    it where the ahead-of-time kernels are built, which serve the batch calls without it)."""
    from . import aot
    if aot.load("batch_full") is not None:
        import importlib.util
        try:
            return all(importlib.util.find_spec(m) is not None for m in ("numba", "llvmlite"))
        except ValueError:            # pragma: no cover - a numba module without a spec
            return False
    from .jit import available as jit_available
    return jit_available()


def __getattr__(name):
    import importlib
    if name in _MODULES:
        return importlib.import_module(f"{__name__}.{name}")
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__) | set(_LAZY) | _MODULES)
