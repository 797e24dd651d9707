"""Dask sweeps that outlive their workers (issue 21, item 7).

A LocalCluster of one single-threaded worker process (1 GiB) under a nanny that restarts it:
a design whose evaluation kills its worker (SIGKILL, as the kernel's out-of-memory killer
does) becomes a failed row with its status, the other designs complete with the rows this
process computes, and the sweep is never cancelled, also when the worker that held the shared
data is the one that died.  The killing evaluation is the test's own function, put in place of
:func:`pp3rss.sweep.evaluate.evaluate_design` by monkeypatch and shipped to the worker by
cloudpickle (a function defined in a test travels by value): nothing in pp3rss knows of it.

``allowed-failures = 1``: the killer takes two workers down before the scheduler gives up on
it (KilledWorker); ``worker-saturation = 1.0``: the worker holds only the design it computes,
so no other design is on it when it dies (each death counts against every design the worker
holds, docs/sweep.md).
"""
import os
import signal

import pytest

distributed = pytest.importorskip("distributed")
import dask  # noqa: E402

import pp3rss.sweep.run as sweep_run  # noqa: E402
from pp3rss.sweep import DaskExecutor, SerialExecutor, load_sweep, run_sweep  # noqa: E402
from pp3rss.sweep.evaluate import evaluate_design  # noqa: E402
from test_sweep import GRID, write  # noqa: E402

KILLER = 1                                          # the design that kills its worker


@pytest.fixture(scope="module")
def cluster():
    with dask.config.set({"distributed.scheduler.allowed-failures": 1,
                          "distributed.scheduler.worker-saturation": 1.0}):
        with distributed.LocalCluster(n_workers=1, processes=True, threads_per_worker=1,
                                      memory_limit="1GiB", dashboard_address=None) as cl:
            yield cl


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """The grid of test_sweep with 3 levels: 9 designs."""
    return load_sweep(write(tmp_path_factory.mktemp("grid"), GRID.replace("levels = 2",
                                                                          "levels = 3")))


def test_capacity_is_the_cluster_threads():
    """One worker of three threads runs three designs at a time: the executor counts threads
    (Client.nthreads), not workers."""
    with distributed.LocalCluster(n_workers=1, processes=False, threads_per_worker=3,
                                  dashboard_address=None) as cl, distributed.Client(cl) as c:
        ex = DaskExecutor(client=c)
        assert ex.workers == 3 and ex.in_flight is None
        assert "3 threads" in ex.description


def test_a_design_that_kills_its_worker_is_a_failed_row(cluster, sweep, tmp_path, monkeypatch):
    ref = run_sweep(sweep, tmp_path / "serial", executor=SerialExecutor(), progress=False,
                    figures=False)

    def killer(ctx, item):
        if item[0] == KILLER:
            os.kill(os.getpid(), signal.SIGKILL)
        return evaluate_design(ctx, item)

    out = tmp_path / "dask"
    with monkeypatch.context() as m:
        m.setattr(sweep_run, "evaluate_design", killer)
        with distributed.Client(cluster) as client:
            res = run_sweep(sweep, out, executor=DaskExecutor(client=client), progress=False,
                            figures=False)
    assert [r["design"] for r in res.rows] == list(range(9)) and res.evaluated == 9
    for r, expected in zip(res.rows, ref.rows):
        if r["design"] == KILLER:
            assert r["status"].startswith("worker died: 2 Dask workers died while computing "
                                          "this design")
            assert all(r[n] == expected[n] for n in sweep.names)
            assert r["peak_F_z"] is None and r["workspace_volume"] is None
        else:
            assert r == expected
    assert res.status_counts()["worker died"] == 1
    assert KILLER not in res.front
    assert "# worker died: " in (out / "robots" / f"design-{KILLER}.toml").read_text()
    # a resume computes the design again (a worker's death is not a property of the design)
    again = run_sweep(sweep, out, executor=SerialExecutor(), progress=False, figures=False)
    assert again.evaluated == 1 and again.reused == 8
    assert again.rows == ref.rows


def test_a_worker_on_another_pp3rss_is_refused_before_any_design(cluster, monkeypatch):
    """A worker process runs the pp3rss it has installed; when that is not this process's
    version (here: this process pretends to be another), the executor refuses the cluster with
    one line naming the worker and both versions, instead of a traceback when a worker cannot
    unpickle a design."""
    import pp3rss.version
    from pp3rss.errors import Pp3rssError
    from pp3rss.sweep.executors import version_mismatch
    with distributed.Client(cluster) as c:
        assert version_mismatch(c.get_versions(packages=["pp3rss"])) is None
        DaskExecutor(client=c)                      # the same version: accepted
        monkeypatch.setattr(pp3rss.version, "__version__", "0.0.0+other")
        with pytest.raises(Pp3rssError, match=r"1 Dask worker\(s\) do not run this pp3rss "
                           r"0\.0\.0\+other: tcp://\S+ \(pp3rss \d"):
            DaskExecutor(client=c)
    none = {"workers": {"tcp://10.0.0.9:1": {"packages": {"pp3rss": None}}}}
    assert "tcp://10.0.0.9:1 (no pp3rss)" in version_mismatch(none)
