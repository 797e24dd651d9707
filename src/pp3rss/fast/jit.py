"""How the kernels are compiled: numba's ``njit`` with IEEE semantics and numba's on-disk cache.

``fastmath=False`` (no reassociation, no FMA contraction), so that the kernels agree with the
numpy reference to round-off; ``error_model="numpy"`` (a division by zero gives inf or NaN as in
numpy, no ZeroDivisionError); ``nogil=True``.

Cache: ``cache=True``, so that only the first call on a machine compiles a kernel.  Where numba
finds no writable cache directory (a read-only install without a writable user cache),
``cache=True`` raises RuntimeError ("cannot cache function ...: no locator available") as the
function is decorated; :func:`jit` then compiles it without a cache (:data:`cached` False).

Stale code: numba checks a cached kernel against its own source file only, but the kernels
inline functions of the other modules of this package (legs, trig, layout, ...; so do the
kernels of :mod:`pp3rss.control.laws`, :mod:`pp3rss.cueing._limiter_kernels` and
:mod:`pp3rss.cueing._loops`, which :func:`jit` compiles too).  So in each process
the first kernel decorated per cache directory (the dispatcher's ``stats.cache_path``: one per
source folder) compares the hash of every module of :mod:`pp3rss.fast` (:func:`package_stamp`)
with the one kept there (:data:`STAMP_FILE`); if they differ, it removes numba's cache files
there (``*.nbi``, ``*.nbc``) and writes the new hash, so that those kernels compile again
(:func:`discard_stale_cache`).

Without numba (:func:`available` False) the decorator is the identity and the kernels run as
plain Python: slow, but the same arithmetic (the tests use this).
"""
from __future__ import annotations

import hashlib
import os
import pathlib
import threading

try:
    import numba
except (ImportError, OSError):  # pragma: no cover - exercised by monkeypatching in tests
    numba = None                # (OSError: llvmlite's shared library does not load)

#: status bits of a kernel's result (a sample or a joint-space state); 0 is success
UNREACHABLE = 1     #: some leg cannot close, |E3| > sqrt(E1^2 + E2^2), or a NaN pose
SINGULAR = 2        #: within ``tol`` of a type I, type II or Euler-angle singularity (task
#:                    space, with ``check``), or M not invertible / qddot not finite (joint space)
NONFINITE = 4       #: a result is not finite (a NaN or inf input, or an overflow)
NO_FK = 8           #: joint space: forward kinematics found no pose of the working mode
LEG_UNREACHABLE = 16    #: single-state kernels, with UNREACHABLE: leg i (0, 1, 2) cannot
#:                         close, bit LEG_UNREACHABLE << i

_OPTIONS = {"fastmath": False, "error_model": "numpy", "nogil": True}

_HERE = pathlib.Path(__file__).resolve().parent

#: the file beside numba's cache files that holds :func:`package_stamp` of the cached kernels
STAMP_FILE = "pp3rss-fast-sources.sha256"

#: True while every kernel decorated so far has an on-disk cache (False after a fallback)
cached = True

_checked: set = set()           # cache directories compared with the sources in this process
_lock = threading.Lock()        # (kernel modules may be imported by two threads at once)


def package_stamp(folder=_HERE) -> str:
    """sha256 (hex) of the names and contents of every module (*.py) of ``folder`` (default:
    this package), in name order."""
    h = hashlib.sha256()
    for f in sorted(pathlib.Path(folder).glob("*.py")):
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def discard_stale_cache(cache_dir, stamp) -> bool:
    """Unless ``cache_dir``'s :data:`STAMP_FILE` holds ``stamp``, remove numba's cache files
    (``*.nbi``, ``*.nbc``) in ``cache_dir`` and write ``stamp`` there.  True if they were
    removed.  A file that cannot be removed or written is left (numba recompiles what it cannot
    load, and the next process tries again)."""
    d = pathlib.Path(cache_dir)
    try:
        if (d / STAMP_FILE).read_text().strip() == stamp:
            return False
    except OSError:
        pass                    # no stamp yet: the cache, if any, is of unknown sources
    for f in [*d.glob("*.nbi"), *d.glob("*.nbc")]:
        try:
            f.unlink()
        except OSError:
            pass
    try:
        tmp = d / f"{STAMP_FILE}.{os.getpid()}"
        tmp.write_text(stamp + "\n")
        os.replace(tmp, d / STAMP_FILE)         # atomic: another process reads all or nothing
    except OSError:
        pass
    return True


def available() -> bool:
    """True if numba imports, so that the compiled kernels can be used."""
    return numba is not None


def jit(**kw):
    """Decorator: ``numba.njit(cache=True, fastmath=False, error_model="numpy", nogil=True,
    **kw)``, without the cache where numba can set none up; the identity without numba.  The
    first kernel of a cache directory in a process discards the cache there if it is of other
    sources (see the module doc)."""
    if numba is None:
        return lambda f: f

    def decorate(f):
        global cached
        try:
            dispatcher = numba.njit(cache=True, **_OPTIONS, **kw)(f)
        except RuntimeError:            # no locator available: no writable cache directory
            cached = False
            return numba.njit(**_OPTIONS, **kw)(f)
        path = getattr(getattr(dispatcher, "stats", None), "cache_path", None)
        if path is not None:            # (None: NUMBA_DISABLE_JIT gives the Python function)
            with _lock:
                if path not in _checked:
                    _checked.add(path)
                    discard_stale_cache(path, package_stamp())
        return dispatcher
    return decorate
