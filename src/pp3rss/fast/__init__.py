"""Compiled dynamics (numba): the same model as the readable numpy reference
(:mod:`pp3rss.kinematics`, :mod:`pp3rss.bodies`, :mod:`pp3rss.dynamics`), written out scalar by
scalar so that one pass computes a whole state.

Layout (each module holds one kind of thing):

- :mod:`~pp3rss.fast.jit`: how kernels are compiled (IEEE semantics, numba's on-disk cache
  with a fallback, stale caches discarded) and the status bits they return;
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
- :mod:`~pp3rss.fast.loads`: the joint loads of :mod:`pp3rss.loads` (Newton-Euler reactions
  of every body, one sample per iteration);
- :mod:`~pp3rss.fast.reduce`: the reductions of ``pp3rss check`` over a piece of a motion
  (first, worst sample and used fraction of every limit);
- :mod:`~pp3rss.fast.integrate`: the compiled time integration (scipy's RK45, Dormand-Prince
  5(4), as one loop over the samples with the singularity event);
- :mod:`~pp3rss.fast.api`: the Python entry points, re-exported here.

Importing this package imports numba (where it is installed) and defines its kernels; each
kernel is compiled, or loaded from numba's on-disk cache, on its first call.

Compiled with ``fastmath=False`` (no reassociation, no FMA contraction), the kernels agree with
the reference to round-off.  :mod:`pp3rss.robot` imports this package on the first compiled
call and uses the numpy reference when numba is missing (:func:`available`); without numba the
kernels run as plain Python (slow, the same arithmetic).  Speeds are measured by
``benchmarks/bench.py`` (``make bench``; results in docs/performance.md).

Generated C: ``pp3rss codegen`` translates the single-state kernels (``task.ik_single``,
``task.rates_single``, ``task.single``, ``joint.fk_single``, ``admissibility.evaluate``) and
every function they call from their Python source into C (:mod:`pp3rss.codegen.translate`), so
a kernel is written in the subset that translator takes (it names the file and line of a
construct outside it); tests/test_codegen.py compares that C with these kernels bitwise.

Errors: the kernels do not raise.  Each sample or state gets a status (:data:`UNREACHABLE`,
:data:`SINGULAR`, :data:`NONFINITE`, :data:`NO_FK`, distinct bits); the entry points return
``None`` or the status, and the callers run the reference path, which raises the exact located
error.
"""
from . import (admissibility, admissibility_verdict, conditioning, geometry, integrate, jit,
               joint, legs, record, reduce, task, trig)
from .api import (admissibility_arrays, admissibility_verdicts, admissibility_worst, evaluate,
                  forward_dynamics, forward_kinematics, forward_kinematics_trajectory,
                  homogeneous_condition, inverse_dynamics, joint_accelerations, joint_motion,
                  joint_state, kernels, singularity_margin, task_rates)
from .jit import NO_FK, NONFINITE, SINGULAR, UNREACHABLE, available
from .layout import FK_MAXITER, FK_TOL, constants
from .task import CHUNK

__all__ = ["admissibility_arrays", "admissibility_verdicts", "admissibility_worst", "available",
           "constants", "evaluate", "forward_dynamics", "forward_kinematics",
           "forward_kinematics_trajectory", "homogeneous_condition", "inverse_dynamics",
           "joint_accelerations", "joint_motion", "joint_state", "kernels",
           "singularity_margin", "task_rates", "UNREACHABLE", "SINGULAR", "NONFINITE", "NO_FK",
           "FK_TOL", "FK_MAXITER", "CHUNK", "admissibility", "admissibility_verdict",
           "conditioning", "geometry", "integrate", "jit", "joint", "legs", "record", "reduce",
           "task", "trig"]
