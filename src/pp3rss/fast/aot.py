"""The batch kernels compiled ahead of time: extension modules that a command loads without
importing numba.

Why: a file command spent ~0.3 s of its start-up importing numba and loading its cached
kernels, all of it holding the GIL, so that it neither overlaps the reading of the file nor
runs on a second core (docs/performance.md measures it); for ``pp3rss sizing`` and ``check``
of a 288,573-sample motion that is a third of the run.  numba's ahead-of-time compiler
(:mod:`numba.pycc`) compiles the very Python functions of the JIT kernels (:data:`EXPORTS`)
with the same options (:data:`pp3rss.fast.jit._OPTIONS`: IEEE semantics, numpy's error model,
the GIL released during the call) for this machine's CPU, each kernel into
``pp3rss_<name>_<key>`` in :func:`cache_dir`; importing one takes under a millisecond.  ``<key>`` hashes the sources of
:mod:`pp3rss.fast` (:func:`package_stamp`), the CPU, the Python, numpy and numba it was built
for, so that any change makes the module not found instead of stale.  Where one is not built
(or ``PP3RSS_AOT=0``), :func:`kernel` gives the JIT kernel: the same machine code from the same
LLVM IR, the same results bitwise (tests/test_aot.py).

Build: ``python -m pp3rss.fast`` (``make`` does it before demo, test and bench; it needs
numba and a C compiler, ~50 s; nothing to do when the modules for these sources exist).

The compiled functions do not check their arguments (an array of another dtype or layout would
be read as if it had the declared one), so :func:`kernel` returns a guard that calls them only
when every argument has its declared type (:class:`Guarded`) and the JIT kernel otherwise.
This module does not import numba but to build.
"""
from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import pathlib
import platform
import sys
import threading

import numpy as np

_HERE = pathlib.Path(__file__).resolve().parent

#: the kernels compiled ahead of time: name (in :data:`pp3rss.fast.api.kernels`) -> (module of
#: :mod:`pp3rss.fast`, function, return type, argument types in numba's notation: ``f8[:,::1]``
#: a C-contiguous 2-D float64 array, ``b1`` a bool; the index of the first output argument:
#: it and the arguments after it are written)
EXPORTS = {
    "batch_full": ("task", "batch_full", "i8", (
        "f8[::1]", "f8[:,::1]", "f8[:,::1]", "f8[:,::1]", "f8", "b1", "f8[:,::1]", "i1[::1]",
        "f8[:,::1]", "f8[:,::1]", "f8[:,::1]", "f8[:,::1]", "f8[:,::1]"), 6),
    "admissibility": ("admissibility", "evaluate", "none", (
        "f8[::1]", "i8[::1]", "f8", "f8[:,::1]", "f8[:,::1]", "b1", "f8[:,::1]", "f8[:,::1]",
        "f8[:,::1]", "b1[:,::1]", "f8[:,::1]", "f8[:,::1]", "f8[::1]", "f8[::1]"), 6),
    "column_extremes": ("reduce", "column_extremes", "none", (
        "f8[:,::1]", "f8[:,::1]", "f8[:,::1]", "b1[::1]", "b1[::1]", "b1[::1]", "f8[::1]",
        "i8[::1]", "i8[::1]", "f8[::1]", "b1[::1]"), 7),
    "series_extremes": ("reduce", "series_extremes", "none", (
        "f8[:,::1]", "f8[:,::1]", "f8[:,::1]", "b1[::1]", "f8[:,::1]", "i8[:,::1]",
        "i8[:,::1]", "f8[:,::1]"), 5),
    "fk_trajectory": ("joint", "fk_trajectory", "i8", (
        "f8[::1]", "f8[:,::1]", "f8[::1]", "f8", "f8[:,::1]", "i8[::1]"), 4),
    "task_rates_batch": ("joint", "task_rates_batch", "none", (
        "f8[::1]", "f8[:,::1]", "f8[:,::1]", "f8[:,::1]", "f8[:,::1]", "f8[:,::1]",
        "f8[:,::1]"), 5),
}

_DTYPES = {"f8": np.dtype(np.float64), "i8": np.dtype(np.int64), "i1": np.dtype(np.int8),
           "b1": np.dtype(np.bool_)}


def package_stamp(folder=None):
    """sha256 (hex) of the names and contents of every module (*.py) of ``folder`` (default:
    this package), in name order."""
    folder = _HERE if folder is None else pathlib.Path(folder)
    h = hashlib.sha256()
    for f in sorted(folder.glob("*.py")):
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def _cpu():
    """(LLVM target CPU for the build, text identifying this CPU): "host" and the model and
    flags of /proc/cpuinfo where there is one, else the generic CPU of the architecture."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            info = {}
            for line in f:
                if not line.strip():
                    break                          # the first processor only
                k, _, v = line.partition(":")
                info[k.strip()] = v.strip()
        if "flags" in info:
            return "host", info.get("model name", "") + "|" + info["flags"]
    except OSError:
        pass
    return "", ""


def _numba_version():
    """numba's version file (its text), read without importing numba ("" if not found): the
    compiled code is numba's, so that another numba, whose JIT kernels could differ, is another
    key."""
    try:
        spec = importlib.util.find_spec("numba")
        if spec is None or spec.origin is None:
            return ""
        return (pathlib.Path(spec.origin).parent / "_version.py").read_text(errors="replace")
    except (ImportError, ValueError, OSError):
        return ""


def key():
    """The hex key of the compiled modules for these sources, this CPU, Python, numpy and
    numba."""
    target, cpu = _cpu()
    h = hashlib.sha256()
    for part in (package_stamp(), target, cpu, platform.machine(), sys.implementation.cache_tag,
                 np.__version__, _numba_version(), repr(sorted(EXPORTS.items()))):
        h.update(part.encode() + b"\0")
    return h.hexdigest()[:KEY_DIGITS]


#: hex digits of a key
KEY_DIGITS = 20


def cache_dir() -> pathlib.Path:
    """Where the compiled modules are: ``$PP3RSS_CACHE_DIR``, else ``$XDG_CACHE_HOME/pp3rss``,
    else ``~/.cache/pp3rss`` (about 3 MB per version of the sources; the build keeps the
    current and the :data:`KEEP` newest other versions)."""
    env = os.environ.get("PP3RSS_CACHE_DIR")
    if env:
        return pathlib.Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (pathlib.Path(xdg) if xdg else pathlib.Path.home() / ".cache") / "pp3rss"


def module_path(name, k=None) -> pathlib.Path:
    """The file of the compiled module of kernel ``name`` (of :data:`EXPORTS`), key ``k``
    (default :func:`key`).  One module per kernel: numba.pycc types the functions inlined into
    two kernels of one module wrongly (a TypingError on ``batch_full`` beside ``batch``)."""
    k = key() if k is None else k
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    return cache_dir() / f"pp3rss_{name}_{k}{suffix}"


_KEY = None             # key(), computed once per process
_loaded: dict = {}      # kernel name -> its compiled module, or None where there is none
_LOCK = threading.Lock()    # (the pieces' worker threads may look a kernel up at once)


#: numba settings that change what its JIT kernels do (a debugging session's bounds checks,
#: pure Python, another optimisation level or CPU): where one is set, the compiled modules,
#: built without them, are not used
_NUMBA_SETTINGS = ("NUMBA_DISABLE_JIT", "NUMBA_BOUNDSCHECK", "NUMBA_OPT", "NUMBA_CPU_NAME",
                   "NUMBA_CPU_FEATURES")


def enabled() -> bool:
    """False where ``PP3RSS_AOT=0`` or one of numba's code-generation settings
    (:data:`_NUMBA_SETTINGS`) is set: the JIT kernels only."""
    return os.environ.get("PP3RSS_AOT", "1") != "0" and not any(
        os.environ.get(v) for v in _NUMBA_SETTINGS)


def load(name):
    """The compiled module of kernel ``name`` for these sources and this machine, or None (not
    built, disabled by ``PP3RSS_AOT=0``, or it does not import); looked up once per process."""
    with _LOCK:
        if name not in _loaded:
            _loaded[name] = _import(name) if enabled() else None
        return _loaded[name]


def _import(name):
    """The compiled module of kernel ``name`` imported from its file, or None."""
    global _KEY
    try:
        if _KEY is None:
            _KEY = key()
        path = module_path(name, _KEY)
        if not _intact(path):
            return None
        spec = importlib.util.spec_from_file_location(path.name.split(".")[0], path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    except (ImportError, OSError, RuntimeError):    # another numpy's ABI, a broken file, no
        return None                                  # home directory (Path.home)


def _digest(path):
    return hashlib.sha256(pathlib.Path(path).read_bytes()).hexdigest()


def _intact(path) -> bool:
    """True if the module file exists and has the sha256 its build wrote beside it (a truncated
    or damaged file would crash the process that imports it)."""
    try:
        want = pathlib.Path(f"{path}.sha256").read_text().strip()
        return path.is_file() and _digest(path) == want
    except OSError:
        return False


def built() -> bool:
    """True if every kernel of :data:`EXPORTS` has its compiled module (and ``PP3RSS_AOT`` is
    not 0)."""
    return all(load(name) is not None for name in EXPORTS)


def _spec(name):
    """[(dtype, ndim, written)] of the arguments of kernel ``name`` of :data:`EXPORTS` (ndim 0:
    a scalar; written: an output, which must be writable)."""
    out = []
    for i, token in enumerate(EXPORTS[name][3]):
        base, _, dims = token.partition("[")
        out.append((_DTYPES[base], dims.count(",") + 1 if dims else 0, i >= EXPORTS[name][4]))
    return out


class Guarded:
    """A compiled kernel ``fast`` that runs only on arguments of its declared types (every array
    of the declared dtype and number of dimensions, C-contiguous, the outputs writable; floats
    for ``f8``, bools for ``b1``), ``fallback()`` (the JIT kernel, loaded on first use) on any
    other.  Shapes are the caller's to get right, as for the JIT kernel (neither checks
    bounds)."""

    __slots__ = ("fast", "spec", "fallback", "name", "_jit")

    def __init__(self, name, fast, spec, fallback):
        self.name, self.fast, self.spec, self.fallback, self._jit = name, fast, spec, fallback, None

    def matches(self, args) -> bool:
        """True if ``args`` have the declared types."""
        if len(args) != len(self.spec):
            return False
        for a, (dt, nd, written) in zip(args, self.spec):
            if nd:
                if not (type(a) is np.ndarray and a.ndim == nd and a.dtype == dt
                        and a.flags.c_contiguous and (a.flags.writeable or not written)):
                    return False
            elif dt.kind == "b":
                if not isinstance(a, (bool, np.bool_)):
                    return False
            elif isinstance(a, (bool, np.bool_)) or not isinstance(
                    a, (float, int, np.floating, np.integer)):
                return False
        return True

    def __call__(self, *args):
        if self.matches(args):
            return self.fast(*args)
        if self._jit is None:
            self._jit = self.fallback()
        return self._jit(*args)

    def __repr__(self):
        return f"<ahead-of-time kernel {self.name}>"

    def __reduce__(self):               # pickled by name: the receiving process looks it up
        return kernel, (self.name,)


def jit_kernel(name):
    """The JIT kernel of :data:`EXPORTS` ``name`` (imports its module, and numba)."""
    module, function = EXPORTS[name][:2]
    return getattr(importlib.import_module(f"pp3rss.fast.{module}"), function)


def kernel(name):
    """The kernel ``name`` of :data:`EXPORTS`: the compiled one (:class:`Guarded`) where its
    module (:func:`load`) is built, else the JIT kernel."""
    mod = load(name)
    if mod is not None and hasattr(mod, name):
        return Guarded(name, getattr(mod, name), _spec(name), lambda: jit_kernel(name))
    return jit_kernel(name)


def build(force=False, verbose=False, names=None) -> list:
    """Compile the kernels ``names`` (default all of :data:`EXPORTS`) into their
    :func:`module_path` (each unless it exists and not ``force``); returns the paths of those
    compiled.  Needs numba and a C compiler; raises what numba.pycc raises."""
    k = key()
    todo = [name for name in (EXPORTS if names is None else names)
            if force or not _intact(module_path(name, k))]
    if not todo:
        return []
    import tempfile
    import warnings

    from .jit import _OPTIONS
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # numba.pycc is "pending deprecation"
        import numba.pycc.compiler as pycc_compiler
        from numba.pycc import CC
    if _OPTIONS.get("fastmath", False):     # pragma: no cover - the options say no
        raise RuntimeError("the ahead-of-time build assumes fastmath=False")
    base_flags = pycc_compiler.Flags

    class _Flags(base_flags):
        """numba.pycc's compiler flags with the JIT kernels' options (pycc has no way to
        pass them: it compiles with the Python error model and holds the GIL)."""

        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            self.error_model = _OPTIONS["error_model"]
            self.release_gil = bool(_OPTIONS["nogil"])

    target, _ = _cpu()
    done = []
    for name in todo:
        path = module_path(name, k)
        ret, args = EXPORTS[name][2:4]
        f = jit_kernel(name).py_func
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=path.parent, prefix=".build-") as tmp:
            cc = CC(path.name.split(".")[0])
            cc.output_dir = tmp
            cc.verbose = verbose
            cc.target_cpu = target
            cc.export(name, f"{ret}({', '.join(args)})")(f)
            pycc_compiler.Flags = _Flags
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    cc.compile()
            finally:
                pycc_compiler.Flags = base_flags
            built_file = pathlib.Path(tmp) / path.name
            digest = tmp + "/digest"
            pathlib.Path(digest).write_text(_digest(built_file) + "\n")
            os.replace(built_file, path)          # atomic: never half-written, and the digest
            os.replace(digest, f"{path}.sha256")  # last: a module without one is not used
        done.append(path)
        _prune(name, path)
    return done


#: compiled versions of a kernel kept besides the current one (other sources, other numbas)
KEEP = 3


def _prune(name, current):
    """Remove the compiled modules of kernel ``name`` but ``current`` and the :data:`KEEP`
    newest others (every edit of pp3rss.fast's sources is a new key)."""
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    others = [f for f in current.parent.glob(f"pp3rss_{name}_{'?' * KEY_DIGITS}{suffix}")
              if f != current]
    others.sort(key=lambda f: f.stat().st_mtime, reverse=True)
    for f in others[KEEP:]:
        for g in (f, pathlib.Path(f"{f}.sha256")):
            try:
                g.unlink()
            except OSError:
                pass


def main(argv=None) -> int:
    """``python -m pp3rss.fast [--force] [--verbose]``: build the module (see the module
    doc); exit 1 with the reason if it cannot be built (the JIT kernels are used then)."""
    import argparse
    import time
    ap = argparse.ArgumentParser(prog="python -m pp3rss.fast",
                                 description="compile pp3rss's batch kernels ahead of time")
    ap.add_argument("--force", action="store_true", help="rebuild even if it exists")
    ap.add_argument("--verbose", action="store_true", help="show the compiler's commands")
    args = ap.parse_args(argv)
    t = time.perf_counter()
    try:
        done = build(force=args.force, verbose=args.verbose)
    except Exception as exc:        # noqa: BLE001 - any failure leaves the JIT kernels in use
        print(f"pp3rss kernels: not compiled ahead of time ({type(exc).__name__}: {exc}); "
              "the JIT kernels are used", file=sys.stderr)
        return 1
    where = cache_dir()
    if not done:
        print(f"pp3rss kernels: up to date (in {where})")
    else:
        print(f"pp3rss kernels: {len(done)} compiled ahead of time in "
              f"{time.perf_counter() - t:.0f} s (in {where})")
    return 0
