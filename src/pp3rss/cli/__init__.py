"""Command line: ``pp3rss COMMAND ...``.  The CLI only parses arguments and calls the library.

Each group of commands lives in its own module with a ``register(subparsers)`` function;
:data:`COMMAND_MODULES` lists them in the order of ``pp3rss --help``.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings

from ..errors import Pp3rssError
from .common import CONVENTIONS

#: modules of pp3rss.cli that register commands
COMMAND_MODULES = ["core", "sizing", "rig", "cueing", "viewer", "control", "sweep"]


def build_parser():
    top = argparse.ArgumentParser(
        prog="pp3rss",
        description="Kinematics and Gibbs-Appell dynamics of the PP-(3RSS-PS) hybrid robot "
                    "(Nabavi & Enferadi 2023).",
        epilog=CONVENTIONS, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = top.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return top


def _warning_printer(message, category, filename, lineno, file=None, line=None):
    print(f"pp3rss: warning: {message}", file=sys.stderr)


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    args.command_line = "pp3rss " + " ".join(sys.argv[1:] if argv is None else list(argv))
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    warnings.showwarning = _warning_printer
    try:
        status = args.func(args)        # a command may return its exit status
        sys.stdout.flush()          # a closed pipe shows here, not at interpreter exit
    except Pp3rssError as exc:
        print(f"pp3rss: error: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        # the reader went away (`pp3rss motion yaw --out - | head -1`): end quietly, as a
        # program killed by SIGPIPE; stdout to /dev/null so that Python's final flush is silent
        _silence_stdout()
        return 141
    except OSError as exc:
        # an I/O error of the system the library did not locate (its file writes name their
        # path): writing to standard output (no space left on the device behind it, a closed
        # descriptor); an OSError without errno is not one (a broken install): traceback
        if exc.errno is None:
            raise
        where = exc.filename or "standard output"
        print(f"pp3rss: error: {where}: {exc.strerror or exc}", file=sys.stderr)
        _silence_stdout()
        return 1
    except MemoryError:
        print("pp3rss: error: out of memory (the request is too large: fewer samples, a lower "
              "--rate or a shorter motion)", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("pp3rss: interrupted", file=sys.stderr)
        return 130
    return status if isinstance(status, int) else 0


#: commands whose work is done when :func:`main` returns (files closed, no threads or worker
#: processes left): :func:`run` ends them without the interpreter's teardown
QUICK_EXIT = frozenset({"motion", "dynamics", "ik", "fk", "simulate", "sizing", "check"})


def run(argv=None):
    """The ``pp3rss`` program (console script and ``python -m pp3rss``): :func:`main`, then
    exit.  For the file commands (:data:`QUICK_EXIT`) the exit skips the interpreter's
    teardown (module clean-up with numba and pyarrow loaded, ~0.05-0.1 s of every run) by
    ``os._exit`` once standard output and error are flushed: their outputs are written and
    closed by then (atomically), and nothing else is pending.  Before a file command the
    allocator is asked to keep freed memory (:func:`pp3rss.memory.retain_freed_memory`: every
    piece of a streamed motion allocates the same arrays again)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    quick = bool(argv) and argv[0] in QUICK_EXIT
    if quick:
        from ..memory import retain_freed_memory
        retain_freed_memory()
    status = main(argv)
    if quick:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):   # a closed pipe: main already reported it
                pass
        os._exit(status)
    sys.exit(status)


def _silence_stdout():
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):   # pragma: no cover - stdout without a file descriptor
        pass


if __name__ == "__main__":  # pragma: no cover
    run()
