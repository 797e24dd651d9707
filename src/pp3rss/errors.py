"""Exceptions of pp3rss.

Every error a user can cause derives from :class:`Pp3rssError`; the CLI prints its message on one
line and exits non-zero.  Messages name what is wrong and where (file, row, time, column, key, leg).
"""
from .names import ACTUATORS, DOF_NAMES, FORCES


class Pp3rssError(Exception):
    """Base class of every error caused by user input or by an infeasible request."""


class RobotFileError(Pp3rssError, ValueError):
    """A robot description (TOML file or parameters) is missing a key or holds an invalid value."""


class InputError(Pp3rssError, ValueError):
    """An argument of a library function has the wrong shape or a non-finite value."""


class DataFileError(Pp3rssError, ValueError):
    """A motion or actuator CSV file is malformed (columns, cells, time column)."""


class UnreachableError(Pp3rssError, ValueError):
    """A pose has no inverse-kinematics solution: |E3| > sqrt(E1^2 + E2^2) for some leg (eq. 8).

    Attributes
    ----------
    samples : ndarray of int, shape (k, ndim)
        Batch indices of the unreachable samples.
    legs : list of list of int
        For each of those samples, the legs (1-based) that cannot close.
    """

    def __init__(self, message, samples=None, legs=None):
        super().__init__(message)
        self.samples = samples
        self.legs = legs


class SingularityError(Pp3rssError, ValueError):
    """A state is closer to a type I or type II singularity than the allowed tolerance.

    ``samples``: batch indices of the offending samples; ``time``: the time [s] where a
    simulation stopped (None otherwise).
    """

    def __init__(self, message, samples=None, time=None):
        super().__init__(message)
        self.samples = samples
        self.time = time


class ConvergenceError(Pp3rssError, RuntimeError):
    """A numerical solve (forward kinematics, simulation) did not converge."""


class MissingExtraError(Pp3rssError, ImportError):
    """An optional dependency (the ``validate`` extra) is not installed."""


class Pp3rssWarning(UserWarning):
    """Base class of pp3rss's warnings; the CLI prints them as ``pp3rss: warning: ...``."""


class PlausibilityWarning(Pp3rssWarning):
    """Input that is valid but implausible for a motion platform: probably a unit mistake
    (degrees in a radians column, milliseconds in a seconds column, millimetres in metres)."""


class ProvenanceWarning(Pp3rssWarning):
    """A file's sidecar (FILE.meta.json) names another working mode than the one requested."""


def describe_samples(index_tuples, time=None, limit=5):
    """Format batch indices (and times, if given) of offending samples for an error message."""
    parts = []
    for idx in index_tuples[:limit]:
        idx = tuple(int(i) for i in idx)
        label = f"sample {idx[0]}" if len(idx) == 1 else f"sample {idx}"
        if time is not None and len(idx) >= 1:
            label += f" (t = {float(time[idx[0]]):.6g} s)"
        parts.append(label)
    more = len(index_tuples) - limit
    text = ", ".join(parts)
    if more > 0:
        text += f" and {more} more"
    return text


#: names of the six components of the (..., 6) arguments, by the argument's name
COMPONENTS = {"pose": DOF_NAMES, "q": ACTUATORS, "Q": FORCES}


def _component_names(name):
    if name.startswith(("pose", "guess")):
        return COMPONENTS["pose"]
    if name.startswith(("qdot", "qddot", "q0", "qdot0")) or name == "q":
        return COMPONENTS["q"]
    if name == "Q":
        return COMPONENTS["Q"]
    return None


def raise_nonfinite(name, a, sample=None, time=None):
    """Raise :class:`InputError` for the first non-finite entry of the argument ``name``
    (array ``a``, (..., 6) or any shape): its sample (batch index; ``sample`` fixes it), the
    time if ``time`` (N,) [s] is given, and the component by number and name."""
    import numpy as np
    a = np.asarray(a, dtype=float)
    if sample is None:
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        sample, j = idx[:-1], (idx[-1] if a.ndim else None)
    else:
        sample = tuple(int(i) for i in sample)
        j = int(np.flatnonzero(~np.isfinite(a[sample]))[0])
    where = "" if not sample else f" at sample {sample[0] if len(sample) == 1 else sample}"
    if time is not None and len(sample) >= 1:
        where += f" (t = {float(np.asarray(time)[sample[0]]):.6g} s)"
    if j is None:
        raise InputError(f"{name} is not finite: {float(a)!r}")
    names = _component_names(name) if a.shape[-1] == 6 else None
    comp = f"component {j}" + (f" ({names[j]})" if names else "")
    raise InputError(f"{name} is not finite{where}, {comp}: {float(a[sample + (j,)])!r}")


#: a list of samples as :func:`describe_samples` writes it, with its "and k more"
_SAMPLE_LIST = (r"sample \d+(?: \(t = [^)]*\))?(?:, sample \d+(?: \(t = [^)]*\))?)*"
                r"(?: and \d+ more)?")


def recounted(exc, total, complete=True, limit=5):
    """The same error with the "and k more" of its first sample list (:func:`describe_samples`)
    counting ``total`` offending samples in all (k = total minus the ``limit`` listed; "at
    least" unless ``complete``); ``exc.total`` = total.  For an error found in one piece of a
    motion whose other pieces were counted too, so that every command says the same number."""
    import re
    listed = min(len(getattr(exc, "samples", ())), limit)
    more = total - listed

    def fix(m):
        text = re.sub(r" and \d+ more$", "", m.group(0))
        if more > 0:
            text += f" and {'' if complete else 'at least '}{more} more"
        return text
    new = exc.__class__.__new__(exc.__class__)
    new.__dict__.update(exc.__dict__)
    new.args = (re.sub(_SAMPLE_LIST, fix, str(exc), count=1),)
    new.total = int(total)
    return new


def relocated(exc, offset):
    """The same error with the sample numbers of its message ("sample 12") and its
    ``samples`` attribute shifted by ``offset`` (an error of a piece of a motion, named in the
    whole motion)."""
    import re

    import numpy as np
    if offset == 0:
        return exc
    msg = re.sub(r"\bsample (\d+)\b", lambda m: f"sample {int(m.group(1)) + offset}", str(exc))
    new = exc.__class__.__new__(exc.__class__)
    new.__dict__.update(exc.__dict__)
    new.args = (msg,)
    samples = getattr(exc, "samples", None)
    if samples is not None and np.size(samples):
        new.samples = np.asarray(samples) + np.array([offset] + [0] * (np.shape(samples)[1] - 1))
    return new
