"""Provenance of actuator and joint files: a sidecar ``FILE.meta.json`` next to ``FILE``.

The CSV contract stays as it is (the first line is the header row); what produced a file is in
the sidecar: the robot (its source and the SHA-256 of its canonical robot file text,
:meth:`~pp3rss.params.RobotParams.to_toml`, so that the same robot gives the same hash wherever
its file lies), the working mode (branches s_1 s_2 s_3), the pp3rss version and the command.
Files written to standard output (``-``) have no sidecar; writing a file without provenance
removes a stale sidecar of an earlier file of that name.

Readers (``pp3rss fk``, ``pp3rss simulate``) check a sidecar when there is one:

- another robot than the one given (``--robot``, default the paper robot) is an **error**
  (the forces or joint values of one robot fed to another give a wrong motion without any other
  sign); ``--ignore-meta`` reads the file anyway;
- the working mode of the sidecar is the default one for the file; an explicit ``--branches``
  that differs gives a :class:`~pp3rss.errors.ProvenanceWarning`.
"""
from __future__ import annotations

import datetime
import hashlib
import json
import sys
import warnings
from pathlib import Path

from .errors import Pp3rssError, ProvenanceWarning
from .io import atomic_write, meta_path, regular_output, remove_meta  # noqa: F401 (API)
from .version import __version__


class ProvenanceError(Pp3rssError):
    """A file was produced with another robot than the one it is used with."""


def robot_hash(params):
    """SHA-256 (hex) of the robot's canonical robot-file text."""
    return hashlib.sha256(params.to_toml().encode("utf-8")).hexdigest()


def write_meta(path, params, kind, branches=None, command=None):
    """Write the sidecar of the data file ``path`` (nothing for ``-``, a device or a pipe).

    kind : "actuators" or "joints"; branches : working mode (default the robot's);
    command : the command line (default ``sys.argv``).
    """
    if not regular_output(path):
        return None
    s = params.branches if branches is None else branches
    meta = {"file": Path(path).name, "kind": kind, "pp3rss": __version__,
            "robot": {"source": params.source, "sha256": robot_hash(params)},
            "branches": [int(x) for x in s],
            "command": " ".join(["pp3rss"] + sys.argv[1:]) if command is None else command,
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(
                timespec="seconds")}
    with atomic_write(meta_path(path)) as fh:
        json.dump(meta, fh, indent=1)
        fh.write("\n")
    return meta


def read_meta(path):
    """The sidecar of ``path`` as a dict, or None if there is none (or for ``-``); an
    unreadable sidecar gives a warning and None."""
    if str(path) == "-":
        return None
    mp = meta_path(path)
    if not mp.is_file():
        return None
    try:
        meta = json.loads(mp.read_text(encoding="utf-8"))
        meta["robot"]["sha256"]
        [int(x) for x in meta["branches"]]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        warnings.warn(f"{mp}: cannot read the sidecar ({exc}); provenance not checked",
                      ProvenanceWarning, stacklevel=2)
        return None
    return meta


def check_meta(path, params, branches=None):
    """Check the sidecar of ``path`` against the robot ``params`` and the requested working
    mode ``branches`` (None: not requested).

    Returns the working mode to use: ``branches`` if given, else the sidecar's, else None.
    Raises :class:`ProvenanceError` naming both robots if the sidecar's is another; warns
    (:class:`ProvenanceWarning`) if ``branches`` differs from the sidecar's.
    """
    meta = read_meta(path)
    if meta is None:
        return branches
    h = robot_hash(params)
    if meta["robot"]["sha256"] != h:
        raise ProvenanceError(
            f"{path}: made with robot '{meta['robot'].get('source', '?')}' (sha256 "
            f"{meta['robot']['sha256'][:12]}, {meta_path(path).name}), not with the robot given "
            f"here, '{params.source}' (sha256 {h[:12]}): give the same --robot, or "
            "--ignore-meta to use the file anyway")
    file_mode = [int(x) for x in meta["branches"]]
    if branches is None:
        return file_mode
    if [int(x) for x in branches] != file_mode:
        warnings.warn(f"{path}: made in working mode {file_mode} ({meta_path(path).name}), "
                      f"used here with --branches {[int(x) for x in branches]}",
                      ProvenanceWarning, stacklevel=2)
    return branches
