"""How the kernels are compiled and cached (pp3rss.fast.jit): numba's ``cache=True``, compiled
without a cache where no cache directory is writable, and a cache of other sources of the
package discarded (numba itself checks a kernel against its own file only, but the kernels
inline functions of the package's other modules).

The fallback to the numpy reference without numba is tested in tests/test_fast.py
(test_fallback_without_numba).
"""
import os
import pathlib
import shutil
import subprocess
import sys

import pytest

import pp3rss
from pp3rss.fast import jit

pytestmark = pytest.mark.skipif(not jit.available(), reason="numba not installed")


def _copy_package(dst):
    """A copy of the pp3rss package (without caches) under ``dst``; returns its fast/ folder."""
    shutil.copytree(pathlib.Path(pp3rss.__file__).parent, dst / "pp3rss",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    return dst / "pp3rss" / "fast"


def _env(**extra):
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    return dict(env, PYTHONDONTWRITEBYTECODE="1", **extra)


def test_stamp_covers_every_module_of_the_package(tmp_path):
    """The stamp changes with any module of pp3rss.fast (legs, trig, layout: inlined into the
    kernels of task.py and joint.py)."""
    copy = _copy_package(tmp_path)
    stamp = jit.package_stamp()
    assert jit.package_stamp(copy) == stamp
    for name in ("legs.py", "trig.py", "layout.py"):
        f = copy / name
        text = f.read_text()
        f.write_text(text + "\n# an edit\n")
        assert jit.package_stamp(copy) != stamp, name
        f.write_text(text)


def test_discard_stale_cache_removes_numbas_files_of_other_sources(tmp_path):
    """Another stamp (or none): the .nbi/.nbc files go, the others stay, the stamp is written;
    the same stamp: nothing is removed."""
    names = ("task.batch-348.py311.nbi", "task.batch-348.py311.1.nbc", "task.cpython-311.pyc")
    for n in names:
        (tmp_path / n).write_bytes(b"x")
    assert jit.discard_stale_cache(tmp_path, "a")               # no stamp yet
    assert sorted(f.name for f in tmp_path.iterdir()) == [jit.STAMP_FILE, names[2]]
    assert (tmp_path / jit.STAMP_FILE).read_text().strip() == "a"
    for n in names[:2]:
        (tmp_path / n).write_bytes(b"x")
    assert not jit.discard_stale_cache(tmp_path, "a")           # the same sources: kept
    assert all((tmp_path / n).exists() for n in names)
    assert jit.discard_stale_cache(tmp_path, "b")               # other sources: removed
    assert not any((tmp_path / n).exists() for n in names[:2])
    assert (tmp_path / jit.STAMP_FILE).read_text().strip() == "b"


_HELPER = """from .jit import jit


@jit(inline="always")
def factor():
    return {value}
"""

_KERNEL = """from ._probe_helper import factor
from .jit import jit


@jit()
def scaled(x):
    return x * factor()
"""

_RUN = """import sys
sys.path.insert(0, sys.argv[1])
from pp3rss.fast import _probe_kernel as k
print(k.scaled(2.0), sum(k.scaled.stats.cache_hits.values()))
"""


def test_an_edited_helper_module_recompiles_the_kernels_that_inline_it(tmp_path):
    """In a copy of the package, a kernel (in _probe_kernel.py) inlines a function of another
    module (_probe_helper.py), as task.py's kernels inline legs.py's.  A second process loads
    the kernel from numba's cache; after an edit of the helper module only, the next process
    recompiles it and computes with the new helper (numba alone, which checks the kernel's own
    file, would load the stale kernel: 2.0 instead of 6.0)."""
    fast = _copy_package(tmp_path)
    (fast / "_probe_helper.py").write_text(_HELPER.format(value=1.0))
    (fast / "_probe_kernel.py").write_text(_KERNEL)

    def run():
        r = subprocess.run([sys.executable, "-c", _RUN, str(tmp_path)], env=_env(),
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        value, hits = r.stdout.split()
        return float(value), int(hits)

    assert run() == (2.0, 0)                # compiled, and written to the cache
    assert run() == (2.0, 1)                # loaded from the cache
    (fast / "_probe_helper.py").write_text(_HELPER.format(value=3.0))
    assert run() == (6.0, 0)                # the stale kernel discarded: compiled again
    assert run() == (6.0, 1)
    assert (fast / "__pycache__" / jit.STAMP_FILE).read_text().strip() == jit.package_stamp(fast)


_NO_CACHE = r"""
import sys, warnings
sys.path.insert(0, sys.argv[1])
warnings.simplefilter("error")            # no warning either: the fallback is silent
from pp3rss import fast
from pp3rss.fast import jit, trig
assert fast.available() and not jit.cached, "expected the uncached fallback"
s, c = trig.sincos(0.5)                   # a kernel compiles and runs without a cache
assert (s, c) == trig.sincos.py_func(0.5)
print("ok")
"""


def test_no_writable_cache_directory_falls_back(tmp_path):
    """Where numba finds no writable cache directory (read-only install, container), importing
    the kernels must not fail (numba's cache=True raises RuntimeError "no locator available"
    while decorating): they compile without a cache.  Simulated in a subprocess on a copy of
    the package whose __pycache__ places and NUMBA_CACHE_DIR / the user cache are under a plain
    file (so that no directory can be made there, also for root, for whom read-only modes do
    not count)."""
    src = tmp_path / "src"
    _copy_package(src)
    for d in [src / "pp3rss", *(p for p in (src / "pp3rss").rglob("*") if p.is_dir())]:
        (d / "__pycache__").write_text("not a directory")
    os.chmod(src, 0o555)
    blocker = tmp_path / "blocker"
    blocker.write_text("a file, not a directory")
    env = _env(NUMBA_CACHE_DIR=str(blocker / "numba"), XDG_CACHE_HOME=str(blocker / "xdg"),
               HOME=str(blocker / "home"))
    try:
        r = subprocess.run([sys.executable, "-c", _NO_CACHE, str(src)], env=env,
                           capture_output=True, text=True, timeout=300)
    finally:
        os.chmod(src, 0o755)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
