"""``pp3rss sweep``: design sweeps and optimisation, locally or on a Dask cluster."""
from __future__ import annotations

from .common import _info, _writable, table_stream, write_json
from .common import HelpFormatter

EPILOG = """\
sweep file (TOML; paths relative to it):
  robot = "base.toml"          # optional; default the paper robot
  method = "grid"              # grid, random, sobol or nsga2
  levels = 3                   # grid: values per parameter, both ends included
  samples = 256                # random / sobol
  seed = 0
  motions = ["yaw", "roll"]    # Table 1 names about each design's home, or motion files
  vehicles = ["lane-change"]   # optional: vehicle drives (pp3rss vehicle names or files),
  cueing = "cue.toml"          #   cued per design (classical, one pass), felt_* columns
  [parameters]                 # dotted keys of the robot file -> [low, high]
  "geometry.rotary_link_length" = [0.36, 0.44]
  "assembly.home.z" = [0.45, 0.55]
  [pareto]                     # the Pareto figure's two metrics (optional)
  workspace_volume = "max"
  peak_tau = "min"
nsga2: population = 40, generations = 20 and [objectives] metric = "min" | "max".
`pp3rss sweep --keys` lists every parameter spelling; docs/sweep.md has every key and metric.

outputs in DIR: results.csv / results.parquet (a row per design: design, parameters, status,
metrics), robots/design-N.toml, pareto.png, parallel.png, summary.json; chunks/ and
sweep.json make the sweep resumable: run the same command again to compute only what is
missing.  A Dask cluster: `dask scheduler` on one machine, `dask worker tcp://HOST:8786` on
each worker machine (pp3rss installed), then --scheduler tcp://HOST:8786.
"""


def cmd_sweep(args):
    from ..errors import Pp3rssError
    from ..sweep import load_sweep, run_sweep, spellings_table
    if args.keys:
        print(spellings_table())
        return 0
    if args.sweep is None or args.out is None:
        raise Pp3rssError("sweep needs SWEEP.toml and --out DIR (or --keys to list the "
                          "parameter spellings)")
    _writable(args.json)
    sw = load_sweep(args.sweep)
    _info(f"pp3rss: sweep {args.sweep}: {sw.size} designs ({sw.method}) of "
          f"{len(sw.params)} parameters")
    res = run_sweep(sw, args.out, workers=args.workers, scheduler=args.scheduler,
                    progress=not args.no_progress)
    print(res.summary(sw.names), file=table_stream(args.json))
    if args.json:
        write_json(args.json, res.to_dict())
    return 0


def register(sub):
    """Add ``sweep`` to the subparsers ``sub``."""
    p = sub.add_parser(
        "sweep", help="design sweeps and optimisation (grid, random, sobol, nsga2; local or Dask)",
        description="Push many designs (parameters of the robot file varied over ranges) "
                    "through motions, limits, envelope and workspace, on every local core or "
                    "an existing Dask cluster; results per design, the Pareto front and "
                    "figures in --out.  Resumable: the same command on the same --out "
                    "computes only the designs still missing.",
        epilog=EPILOG, formatter_class=HelpFormatter)
    p.add_argument("sweep", nargs="?", metavar="SWEEP.toml", help="the sweep file")
    p.add_argument("--out", metavar="DIR", help="results folder (created; reused to resume)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running dask.distributed scheduler, e.g. tcp://HOST:8786 (default: "
                        "a local process pool)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local processes (default: every core; 1 runs in this process); with "
                        "--scheduler: wait until N workers are connected")
    p.add_argument("--json", metavar="OUT.json", help="write the summary (counts, Pareto front, "
                                                      "timing) as JSON (- for standard output; "
                                                      "the summary table then goes to standard "
                                                      "error)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--keys", action="store_true",
                   help="list every parameter spelling a sweep file accepts, and exit")
    p.set_defaults(func=cmd_sweep)
