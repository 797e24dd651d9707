"""Running a sweep into a folder, resumable: ``pp3rss sweep SWEEP.toml --out DIR``.

The folder (created if needed):

- ``sweep.json``: the sweep's fingerprint (:meth:`~pp3rss.sweep.spec.Sweep.fingerprint`), the
  pp3rss version computing it, its method, size and columns; a folder holding another sweep,
  or computed by another pp3rss version, is refused (:func:`prepare`);
- ``sweep.lock`` while a run is on (:class:`FolderLock`): a second concurrent run is refused;
- ``chunks/chunk-NNNNNN.json``: the rows of the designs computed so far, a file per batch of
  ``chunk`` designs, each written atomically as the batch completes (and whatever completed when
  a run is interrupted);
- ``robots/design-N.toml``: every design's robot file (written as its result arrives, before
  its chunk);
- after the last design, merged: ``results.csv`` and ``results.parquet`` (one row per design,
  sorted by design number: ``design``, the parameters, ``status``, the metrics of
  :mod:`.evaluate`, ``pp3rss_version``; nsga2 adds ``generation``), ``pareto.png``,
  ``parallel.png`` and ``summary.json`` (counts, the Pareto front, timing).

Resume: a run on a folder that holds chunks of the same sweep computes only the designs that
no chunk holds (an nsga2 run replays the optimiser, deterministic from its seed, taking every
design it has already evaluated from the chunks), then merges; a design of a grid, random or
sobol sweep whose workers died (``worker died`` status) is computed again.  Results are
identical whatever executes them and however often the sweep was interrupted: every design is
a pure function of the sweep file, and the rows are sorted by design number.
"""
from __future__ import annotations

import functools
import json
import math
import os
import time
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import Pp3rssError
from ..io import atomic_write, make_folder
from ..progress import bar as progress_bar
from .evaluate import context_of, design_mapping, evaluate_design, mapping_toml
from .spec import Sweep

STATE = "sweep.json"
LOCK = "sweep.lock"
CHUNKS = "chunks"
ROBOTS = "robots"
#: seconds after which completed designs are written to a chunk even if the batch is not full
FLUSH_SECONDS = 60.0


@dataclass
class SweepResult:
    """The merged results of a sweep: rows (dicts, sorted by design), columns (name -> kind:
    int, float, bool, str), evaluated (designs computed by this run), reused (taken from
    earlier runs' chunks), front (design numbers on the Pareto front of ``pareto``), pareto
    ({metric: direction}), files written, wall time [s], executor description."""

    rows: list
    columns: dict
    evaluated: int
    reused: int
    front: list
    pareto: dict
    out: Path
    files: list = field(default_factory=list)
    wall: float = 0.0
    executor: str = ""
    method: str = ""
    source: str = ""

    @property
    def ok(self):
        """The rows whose status is ok."""
        return [r for r in self.rows if r["status"] == "ok"]

    def status_counts(self):
        """{first words of a status: count}, the failure kinds at a glance."""
        out = {}
        for r in self.rows:
            s = r["status"]
            key = "ok" if s == "ok" else _failure_kind(s)
            out[key] = out.get(key, 0) + 1
        return out

    def to_dict(self):
        """summary.json: counts, the Pareto front's rows, timing, files."""
        names = [c for c, k in self.columns.items() if k != "str"]
        front_rows = [{c: _json_value(r[c]) for c in self.columns if c in names or c == "status"}
                      for r in self.rows if r["design"] in set(self.front)]
        return {"sweep": self.source, "method": self.method, "designs": len(self.rows),
                "evaluated": self.evaluated, "reused": self.reused,
                "status": self.status_counts(), "pareto": self.pareto,
                "front": self.front, "front_rows": front_rows, "wall_time": self.wall,
                "executor": self.executor, "files": self.files}

    def summary(self, params=(), limit=12):
        """A readable text summary: counts, failures, the Pareto front."""
        lines = [f"sweep {self.source}: {len(self.rows)} designs ({self.method}), "
                 f"{self.evaluated} computed now on {self.executor}, {self.reused} from "
                 f"earlier runs, {self.wall:.1f} s"]
        counts = self.status_counts()
        lines.append("status: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
        if "feasible" in self.columns:
            nf = sum(1 for r in self.ok if r.get("feasible"))
            lines.append(f"feasible (every motion within every limit): {nf} of {len(self.ok)} "
                         "ok designs")
        (mx, dx), (my, dy) = list(self.pareto.items())
        lines.append(f"Pareto front of {mx} ({dx}) and {my} ({dy}): {len(self.front)} designs")
        by = {r["design"]: r for r in self.rows}
        cols = ["design"] + list(params) + [mx, my]
        shown = [by[d] for d in self.front][:limit]
        if shown:
            cells = [cols] + [[_fmt(r[c]) for c in cols] for r in shown]
            w = [max(len(c[k]) for c in cells) for k in range(len(cols))]
            for i, c in enumerate(cells):
                lines.append("  " + "  ".join(x.rjust(w[k]) for k, x in enumerate(c)))
                if i == 0:
                    lines.append("  " + "-" * (sum(w) + 2 * (len(w) - 1)))
            if len(self.front) > limit:
                lines.append(f"  ... {len(self.front) - limit} more in summary.json")
        lines.append(f"wrote {', '.join(self.files)} in {self.out}")
        return "\n".join(lines)


def _failure_kind(status):
    s = status.lower()
    for word, kind in (("worker died", "worker died"),
                       ("internal error", "internal error"), ("unreachable", "unreachable"),
                       ("singular", "singular"), ("not admissible", "home not admissible"),
                       ("outside its own stroke", "home outside a stroke"), ("cone", "home cone"),
                       ("clearance", "home clearance"), ("key '", "invalid robot")):
        if word in s:
            return kind
    return "failed"


def _fmt(v):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _json_value(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


# --- the folder ---------------------------------------------------------------------------------

def columns_of(sw: Sweep):
    """{column: kind} of the results file: design, parameters, status, [generation], metrics,
    pp3rss_version (of the process that computed the row)."""
    cols = {"design": "int"}
    cols.update({n: "float" for n in sw.names})
    cols["status"] = "str"
    if sw.method == "nsga2":
        cols["generation"] = "int"
    cols.update(sw.metrics())
    cols["pp3rss_version"] = "str"
    return cols


def prepare(sw: Sweep, out):
    """Create (or reopen) the sweep folder ``out``; refuse one that holds another sweep, one
    that another pp3rss version computed, or one with other files.  Returns the path.

    ``sweep.json`` records the sweep's fingerprint and the pp3rss version that computes it:
    a resume by another version is refused (naming both), since its rows and the folder's
    would be merged into one results file; the other version can resume it, or this one run
    it again in another folder."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise Pp3rssError(f"{out}: exists and is not a directory")
    if str(out.parent) and not out.parent.is_dir():
        raise Pp3rssError(f"{out}: directory {out.parent} does not exist")
    state = {"fingerprint": sw.fingerprint(), "pp3rss_version": __version__,
             "sweep": sw.source, "method": sw.method, "size": sw.size,
             "parameters": sw.names, "columns": list(columns_of(sw))}
    path = out / STATE
    if out.is_dir() and path.exists():
        try:
            old = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise Pp3rssError(f"{path}: not a sweep state file ({exc})") from None
        if old.get("pp3rss_version") != __version__:
            by = (f"pp3rss {old['pp3rss_version']}" if "pp3rss_version" in old
                  else "a pp3rss version that did not record itself")
            raise Pp3rssError(f"{out}: computed by {by}; this is pp3rss {__version__}: resume "
                              "it with that version, or choose another --out (or delete the "
                              "folder) to run the sweep again with this one")
        if old.get("fingerprint") != state["fingerprint"]:
            raise Pp3rssError(f"{out}: holds the results of another sweep ({old.get('sweep')}, "
                              "or the same file since changed: method, parameters, ranges, "
                              "seed, base robot, motions or settings differ); choose another "
                              "--out or delete the folder")
    elif out.is_dir() and any(p.name != LOCK for p in out.iterdir()):
        raise Pp3rssError(f"{out}: exists, is not empty and holds no sweep ({STATE} missing); "
                          "choose another --out")
    make_folder(out, CHUNKS, ROBOTS)
    if not path.exists():
        with atomic_write(path) as fh:
            json.dump(state, fh, indent=1)
            fh.write("\n")
    return out


class FolderLock:
    """One run at a time in a sweep folder: an exclusive :func:`fcntl.flock` on
    ``DIR/sweep.lock`` (created with the folder if missing), held from before the folder is
    checked until the results are merged; the file holds ``pid PID on HOST since TIME`` of the
    run that holds it.

    A second run is refused with one line naming the folder and that process.  The kernel
    releases the lock of a process that dies, however it dies, so a lock file left by a killed
    run is stale by construction and the next run takes it over.  On exit the file is removed
    while still locked; a run that opened it just before checks, once it holds the lock, that
    the file it locked is still the one at that path, and otherwise locks the new one.  On a
    platform without :mod:`fcntl` (Windows) the folder is not locked.
    """

    def __init__(self, out):
        self.out = Path(out)
        self.path = self.out / LOCK
        self.fd = None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:     # pragma: no cover (not POSIX)
            return self
        import socket
        make_folder(self.out)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 512).decode(errors="replace").strip() or "starting"
                os.close(fd)
                raise Pp3rssError(f"{self.out}: another pp3rss sweep is running in this folder "
                                  f"({holder}); wait for it to end, or choose another --out") \
                    from None
            try:
                if os.stat(self.path).st_ino == os.fstat(fd).st_ino:
                    break
            except FileNotFoundError:
                pass
            os.close(fd)        # removed by the run that just ended: lock the file now there
        since = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} on {socket.gethostname()} since {since}\n".encode())
        self.fd = fd
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            try:
                os.unlink(self.path)
            except FileNotFoundError:
                pass
            os.close(self.fd)
            self.fd = None


def load_chunks(out):
    """{design: row} of every chunk file in ``out`` (a design in several chunks, computed again
    after its workers died: the row of the newest chunk); a damaged chunk (an interrupted
    write cannot leave one, but a hand-edited file can) is an error naming it."""
    done = {}
    for f in sorted((Path(out) / CHUNKS).glob("chunk-*.json")):
        try:
            rows = json.loads(f.read_text())["rows"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise Pp3rssError(f"{f}: damaged chunk file ({exc}); delete it to recompute its "
                              "designs") from None
        for r in rows:
            done[int(r["design"])] = r
    return done


class _Chunks:
    """Writes robot files as results arrive and their rows in chunk files of ``size``."""

    def __init__(self, out, size):
        self.out, self.size = Path(out), size
        self.buffer = []
        self.last = time.monotonic()
        existing = [int(f.stem.split("-")[1]) for f in (self.out / CHUNKS).glob("chunk-*.json")]
        self.next = max(existing, default=-1) + 1

    def add(self, row, toml):
        with atomic_write(self.out / ROBOTS / f"design-{row['design']}.toml") as fh:
            fh.write(toml)
        self.buffer.append(row)
        if len(self.buffer) >= self.size or time.monotonic() - self.last > FLUSH_SECONDS:
            self.flush()

    def flush(self):
        if not self.buffer:
            return
        path = self.out / CHUNKS / f"chunk-{self.next:06d}.json"
        with atomic_write(path) as fh:
            json.dump({"rows": self.buffer}, fh)
        self.next += 1
        self.buffer = []
        self.last = time.monotonic()


def _same(a, b):
    return float(a) == float(b)


def _check_reused(row, design, names, values, out):
    for n, v in zip(names, values):
        if n not in row or not _same(row[n], v):
            raise Pp3rssError(f"{out}: design {design} in its chunks has {n} = {row.get(n)!r}, "
                              f"this sweep's design {design} has {float(v)!r}: the folder "
                              "holds other results; choose another --out")


#: how the status of a design whose workers died begins (:class:`~.executors.WorkerDied`)
WORKER_DIED = "worker died: "


def worker_died(ctx, item, message):
    """The row and robot file of a design whose workers all died computing it: its parameters,
    ``status`` = :data:`WORKER_DIED` + ``message``, no metrics; the robot file is the design's
    mapping with the status as a comment."""
    design, values = item
    row = {"design": int(design)}
    for par, v in zip(ctx.params, values):
        row[par.name] = float(v)
    row["status"] = WORKER_DIED + message
    row.update({c: None for c in ctx.columns})
    row["pp3rss_version"] = __version__
    toml = (f"# design {design} of sweep {ctx.source}\n"
            + "".join(f"# {par.name} = {float(v)!r}\n" for par, v in zip(ctx.params, values))
            + f"# {row['status']}\n" + mapping_toml(design_mapping(ctx, values)))
    return {"row": row, "toml": toml}


def versioned(evaluate, ctx, item):
    """``evaluate(ctx, item)`` with the pp3rss version of the process that computed it in its
    row (``pp3rss_version``): the executors run this, so a worker of another version shows."""
    res = evaluate(ctx, item)
    res["row"]["pp3rss_version"] = __version__
    return res


class Runner:
    """Evaluates designs through an executor, reusing the folder's chunks (one per sweep run).

    :meth:`evaluate` takes [(design, values)] and returns their rows (reused or computed), in
    the order given; ``on_result(row)`` is called in this process for each computed row (a
    test's hook; an exception there interrupts the sweep, completed rows kept).  A design whose
    workers died is a row with that status (:func:`worker_died`); in a grid, random or sobol
    sweep such a row in the chunks is computed again (a worker's death depends on the cluster,
    not only on the design), and the newer chunk's row replaces it.  In nsga2 it stays: the
    generations after it were drawn from it, and the replay must draw them again.
    """

    def __init__(self, sw, out, executor, progress=True, on_result=None):
        self.sw, self.out, self.executor = sw, Path(out), executor
        self.ctx = context_of(sw)
        self.done = load_chunks(out)
        self.chunks = _Chunks(out, sw.chunk)
        self.on_result = on_result
        self.evaluated = 0
        self.reused = set()
        self.retry_died = sw.method != "nsga2"
        self.bar = progress_bar(sw.size, "sweep", "design", enabled=progress, leave=True)

    def evaluate(self, items, extra=None):
        rows = {}
        missing = []
        for design, values in items:
            if design in self.done and not (self.retry_died and
                                            self.done[design]["status"].startswith(WORKER_DIED)):
                _check_reused(self.done[design], design, self.sw.names, values, self.out)
                rows[design] = self.done[design]
                self.reused.add(design)
            else:
                missing.append((design, values))
        self.bar.update(len(items) - len(missing))
        from .executors import WorkerDied
        work = [(d, [float(x) for x in v]) for d, v in missing]
        try:
            fn = functools.partial(versioned, evaluate_design)
            with closing(self.executor.map_unordered(fn, self.ctx, work)) as results:
                for i, res in results:
                    if isinstance(res, WorkerDied):
                        res = worker_died(self.ctx, work[i], res.message)
                    row = res["row"]
                    if row["pp3rss_version"] != __version__:
                        raise Pp3rssError(
                            f"design {row['design']} was computed by pp3rss "
                            f"{row['pp3rss_version']} on {self.executor.description}; this is "
                            f"pp3rss {__version__}: install the same version on every worker")
                    if extra:
                        row.update(extra)
                    self.chunks.add(row, res["toml"])
                    self.done[row["design"]] = row
                    rows[row["design"]] = row
                    self.evaluated += 1
                    self.bar.update(1)
                    if self.on_result is not None:
                        self.on_result(row)
        finally:
            self.chunks.flush()
        return [rows[d] for d, _ in items]

    def close(self):
        self.bar.close()
        self.chunks.flush()


def run_sweep(sw: Sweep, out, executor=None, workers=None, scheduler=None, progress=True,
              on_result=None, figures=True) -> SweepResult:
    """Run (or resume) the sweep ``sw`` into the folder ``out`` (module doc).

    executor : an executor of :mod:`.executors` (default: :func:`~.executors.make_executor` of
    ``workers`` and ``scheduler``); progress : a tqdm bar on stderr; on_result : called with each
    computed row (in this process); figures : write pareto.png and parallel.png.
    """
    from .executors import make_executor
    t0 = time.perf_counter()
    own = executor is None
    if own:                  # first: a scheduler that cannot be reached leaves no folder behind
        executor = make_executor(workers, scheduler)
    try:
        with FolderLock(out):
            out = prepare(sw, out)
            runner = Runner(sw, out, executor, progress=progress, on_result=on_result)
            try:
                if sw.method == "nsga2":
                    from .optimize import run_nsga2
                    rows = run_nsga2(sw, runner)
                else:
                    designs = sw.designs()
                    rows = runner.evaluate(list(enumerate(designs)))
            finally:
                runner.close()
            return merge(sw, out, rows, evaluated=runner.evaluated,
                         reused=len(runner.reused), wall=time.perf_counter() - t0,
                         executor=executor.description, figures=figures)
    finally:
        if own:
            executor.close()


def merge(sw, out, rows, evaluated=0, reused=0, wall=0.0, executor="", figures=True):
    """Write results.csv / .parquet, the figures and summary.json from the rows of every
    design; returns the :class:`SweepResult`."""
    from .pareto import pareto_front
    out = Path(out)
    cols = columns_of(sw)
    rows = sorted(rows, key=lambda r: r["design"])
    rows = [{c: r.get(c) for c in cols} for r in rows]
    files = write_results(out, rows, cols)
    front = pareto_front(rows, sw.pareto)
    res = SweepResult(rows=rows, columns=cols, evaluated=evaluated, reused=reused, front=front,
                      pareto=sw.pareto, out=out, files=files, wall=wall, executor=executor,
                      method=sw.method, source=sw.source)
    if figures:
        from .plots import plot_parallel, plot_pareto
        with atomic_write(out / "pareto.png", "wb") as fh:
            plot_pareto(res, fh)
        with atomic_write(out / "parallel.png", "wb") as fh:
            plot_parallel(res, sw.names, fh)
        files += ["pareto.png", "parallel.png"]
    files.append("summary.json")
    with atomic_write(out / "summary.json") as fh:
        json.dump(res.to_dict(), fh, indent=1, allow_nan=False)
        fh.write("\n")
    return res


def _arrow_table(rows, cols):
    import pyarrow as pa
    types = {"int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "str": pa.string()}
    arrays = []
    for c, kind in cols.items():
        vals = [r[c] for r in rows]
        if kind == "float":
            vals = [None if v is None else float(v) for v in vals]
        arrays.append(pa.array(vals, type=types[kind]))
    return pa.table(arrays, names=list(cols))


def write_results(out, rows, cols):
    """results.csv (pyarrow's CSV writer: shortest exact floats, ``inf`` for unlimited, empty
    cells where a metric was not computed) and results.parquet; atomically.  Returns the file
    names."""
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq
    table = _arrow_table(rows, cols)
    with atomic_write(Path(out) / "results.csv", "wb") as fh:
        pcsv.write_csv(table, fh)
    with atomic_write(Path(out) / "results.parquet", "wb") as fh:
        pq.write_table(table, fh)
    return ["results.csv", "results.parquet"]


def read_results(path):
    """The rows of a results file (CSV or Parquet) as a list of dicts (None for empty cells)."""
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq
    path = Path(path)
    table = pq.read_table(path) if path.suffix == ".parquet" else pcsv.read_csv(path)
    return table.to_pylist()


def values_array(rows, name):
    """(n,) float array of one column, NaN where empty (for plots and tests)."""
    return np.array([np.nan if r[name] is None else float(r[name]) for r in rows])
