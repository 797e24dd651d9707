"""How the kernels are compiled: numba's ``njit`` with IEEE semantics and an on-disk cache.

``fastmath=False`` (no reassociation, no FMA contraction), so that the kernels agree with the
numpy reference to round-off; ``error_model="numpy"`` (a division by zero gives inf or NaN as in
numpy, no ZeroDivisionError); ``nogil=True``.  Compiled code is cached on disk so that only the
first call on a machine pays the compilation.  numba invalidates a cached kernel only when the
kernel's own source file changes, but the kernels inline functions of the other modules of this
package (legs, trig, layout): so the cache key also holds a hash of every module of
:mod:`pp3rss.fast` (:data:`STAMP`), and a change anywhere recompiles every kernel instead of
loading stale code.  Where no cache directory is writable (numba then raises RuntimeError when
the cache is set up: read-only installs, containers), or numba's cache classes are not as
expected, the kernels are compiled without a cache.

Without numba (:func:`available` False) the decorator is the identity and the kernels run as
plain Python: slow, but the same arithmetic (the tests use this).
"""
from __future__ import annotations

from .aot import package_stamp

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

_OPTIONS = {"fastmath": False, "error_model": "numpy", "nogil": True}

#: the hash of this package's sources, part of every kernel's cache key
STAMP = package_stamp()

#: True while every kernel compiled so far has an on-disk cache (False after a fallback)
cached = True

_PackageCache = None
if numba is not None:
    try:
        from numba.core.caching import FunctionCache

        class _PackageCache(FunctionCache):
            """numba's per-function cache, its index key extended by :data:`STAMP`."""

            def _index_key(self, sig, codegen):
                return super()._index_key(sig, codegen) + (STAMP,)

            def load_overload(self, sig, target_context):
                """Load a cached kernel without numba's full context refresh.

                numba's ``Cache.load_overload`` first calls ``target_context.refresh()``,
                which imports and installs every lowering registry of numba (arraymath,
                linalg and with it scipy, random, typed containers, ...): about 0.3 s of
                every command's start-up, although running code that is already compiled
                needs none of it, only numba's runtime (NRT: the kernels allocate their
                chunk buffers), which ``rtsys.initialize`` sets up.  On a cache miss numba
                compiles, and its compiler refreshes the context itself.
                """
                try:
                    from numba.core.runtime import rtsys
                    guard, load = self._guard_against_spurious_io_errors, self._load_overload
                except (ImportError, AttributeError):   # pragma: no cover - other numba
                    return super().load_overload(sig, target_context)
                try:
                    rtsys.initialize(target_context)
                    with guard():
                        return load(sig, target_context)
                except Exception:       # pragma: no cover - another numba's internals
                    return super().load_overload(sig, target_context)
                return None     # pragma: no cover - the guard swallowed an error (Windows)
    except (ImportError, AttributeError, TypeError):  # pragma: no cover - other numba
        _PackageCache = None


def available() -> bool:
    """True if numba imports, so that the compiled kernels can be used."""
    return numba is not None


def jit(**kw):
    """Decorator: ``numba.njit(fastmath=False, error_model="numpy", nogil=True, **kw)`` with the
    on-disk cache keyed by :data:`STAMP` (what ``cache=True`` does, with that key), falling
    back to no cache where none can be set up; the identity without numba."""
    if numba is None:
        return lambda f: f

    def decorate(f):
        global cached
        dispatcher = numba.njit(cache=False, **_OPTIONS, **kw)(f)
        try:
            if _PackageCache is None:
                raise RuntimeError("numba's FunctionCache is not available")
            # as Dispatcher.enable_caching, with the package-wide key; RuntimeError: "cannot
            # cache function ...: no locator available" (no writable cache directory)
            dispatcher._cache = _PackageCache(f)
        except (RuntimeError, AttributeError, TypeError, OSError):
            cached = False
        return dispatcher
    return decorate
