"""Design sweeps and optimisation, on one machine or a Dask cluster (``pp3rss sweep``).

A sweep file (:mod:`.spec`) names a base robot, parameters of its robot file with ranges, and
how designs are drawn (grid, random, sobol) or optimised (nsga2, :mod:`.optimize`).  Every
design goes through the same pure function (:func:`.evaluate.evaluate_design`: motions'
sizing figures, feasibility, envelope, workspace, computed by pp3rss.pipeline and pp3rss.rig),
run by one of the executors of :mod:`.executors` (in this process, a local process pool, or an
existing Dask cluster).  :func:`.run.run_sweep` writes the results into a folder in chunks and
resumes an interrupted sweep; :mod:`.pareto` and :mod:`.plots` give the Pareto front and the
figures.

This subpackage sits above the core and pp3rss.rig; neither imports it.  Dask and pymoo are
optional (extras ``dask`` and ``optimize``) and imported only when used.

Examples
--------
>>> from pp3rss.sweep import load_sweep, run_sweep
>>> sw = load_sweep("sweep.toml")                        # doctest: +SKIP
>>> res = run_sweep(sw, "out", workers=2)                # doctest: +SKIP
>>> res.front, res.rows[0]["peak_tau"]                   # doctest: +SKIP
"""
from __future__ import annotations

from .evaluate import evaluate_design, metric_columns
from .executors import DaskExecutor, ProcessExecutor, SerialExecutor, make_executor
from .pareto import pareto_front
from .run import SweepResult, read_results, run_sweep
from .spec import Sweep, SweepFileError, from_dict, load_sweep, spellings, spellings_table

__all__ = ["load_sweep", "from_dict", "Sweep", "SweepFileError", "spellings", "spellings_table",
           "run_sweep", "SweepResult", "read_results", "evaluate_design", "metric_columns",
           "pareto_front", "SerialExecutor", "ProcessExecutor", "DaskExecutor", "make_executor"]
