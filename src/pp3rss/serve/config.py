"""The ``[serve]`` table of the live loop's configuration, beside the cueing tables.

``pp3rss serve --cue CUE.toml`` reads one TOML file: its ``[serve]`` table configures the loop
(:data:`SCHEMA`, every key optional, SI units and radians), every other table is the cueing
configuration of ``pp3rss cue`` (:mod:`pp3rss.cueing.config`).  ``pp3rss serve --print-config``
writes both with their defaults and what each key means.
"""
from __future__ import annotations

import json
import math

import numpy as np

from ..cueing import config as cue_config
from ..errors import Pp3rssError


class ServeConfigError(Pp3rssError, ValueError):
    """The ``[serve]`` table has an unknown key or a bad value."""


#: key -> (default, kind, doc); kinds "pos" (> 0), "nonneg" (>= 0), "pose" (6 finite numbers
#: or absent), "pos6" (6 numbers > 0), "str" (a non-empty string or absent)
SCHEMA = {
    "rate": (1000.0, "pos", "Hz, the control loop's rate (one set-point datagram per tick)"),
    "park": (None, "pose", "x y z roll pitch yaw [m, rad] of the park pose; default: the "
                           "robot's home pose"),
    "stale": (0.1, "pos", "s, telemetry is stale after this long without a valid packet: "
                          "the cue fades out and the platform returns home"),
    "fade": (1.0, "pos", "s, the cue fades out (stale or refused telemetry) and in (fresh "
                         "again, or after a start) over this time"),
    "resume": (0.5, "nonneg", "s, telemetry must be valid and none refused for this long "
                              "before the cue fades in again"),
    "ramp_accel": ([0.2, 0.2, 0.1, 0.2, 0.2, 0.3], "pos6",
                   "m/s^2, rad/s^2: scale of the accelerations of the start and stop ramps "
                   "(their duration: a rest-to-rest move of peak about this, x .. yaw)"),
    "ramp_time": (1.0, "pos", "s, shortest start or stop ramp"),
    "max_f": (100.0, "pos", "m/s^2, telemetry whose specific force exceeds this on an axis "
                            "is refused (implausible)"),
    "max_omega": (20.0, "pos", "rad/s, telemetry whose angular velocity exceeds this on an "
                               "axis is refused (implausible)"),
    "text": (None, "str", "the template of --text (the DIY controllers' output): literal text "
                          "and fields <NAME:LO..HI> or <NAME:LO..HI:MIN..MAX>, e.g. "
                          "\"A<q_x:0..4095>B<q_y:0..4095>C<q_z:0..4095>\\n\" (README, "
                          "'Driving a rig live')"),
    "text_rate": (100.0, "pos", "Hz, lines of --text per second (every round(rate / text_rate)-th "
                                "set-point)"),
    "resync": (1.0, "pos", "s, a sender whose packet times run behind the newest accepted "
                           "one, increasing, for this long has restarted: its time is taken "
                           "(before that, such packets are dropped as out of order)"),
}


def defaults():
    return {k: (None if d is None else (np.array(d, float) if isinstance(d, list) else d))
            for k, (d, _, _) in SCHEMA.items()}


def from_mapping(data, source="<mapping>"):
    """The [serve] table (a mapping) validated and merged over the defaults."""
    if not isinstance(data, dict):
        raise ServeConfigError(f"{source}: [serve] must be a TOML table")
    cfg = defaults()
    for key, value in data.items():
        if key not in SCHEMA:
            raise ServeConfigError(f"{source}: unknown key 'serve.{key}' (expected one of "
                                   f"{', '.join(SCHEMA)})")
        kind = SCHEMA[key][1]
        where = f"{source}: key 'serve.{key}'"
        if kind in ("pos", "nonneg"):
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise ServeConfigError(f"{where}: must be a finite number, got {value!r}")
            if value < 0 or (kind == "pos" and value == 0):
                raise ServeConfigError(f"{where}: must be {'> 0' if kind == 'pos' else '>= 0'}, "
                                       f"got {value!r}")
            cfg[key] = float(value)
        elif kind == "str":
            if not isinstance(value, str) or not value:
                raise ServeConfigError(f"{where}: must be a non-empty string, got {value!r}")
            cfg[key] = value
        else:
            if (not isinstance(value, list) or len(value) != 6 or any(
                    isinstance(x, bool) or not isinstance(x, (int, float)) for x in value)):
                raise ServeConfigError(f"{where}: must be a list of 6 numbers, got {value!r}")
            arr = np.array(value, dtype=float)
            if not np.all(np.isfinite(arr)):
                raise ServeConfigError(f"{where}: must be finite, got {value!r}")
            if kind == "pos6" and np.any(arr <= 0):
                raise ServeConfigError(f"{where}: every entry must be > 0, got {value!r}")
            cfg[key] = arr
    if cfg["rate"] > 20000:
        raise ServeConfigError(f"{source}: key 'serve.rate': at most 20000 Hz, got {cfg['rate']!r}")
    return cfg


def load(path=None):
    """(cueing configuration, [serve] configuration) of a file (None: both defaults)."""
    if path is None:
        return cue_config.defaults(), defaults()
    from ..params import read_toml
    data = read_toml(path, "configuration", ServeConfigError)
    serve = data.pop("serve", {})
    return (cue_config.from_mapping(data, source=str(path)),
            from_mapping(serve, source=str(path)))


def to_toml(cue_cfg=None, serve_cfg=None):
    """The whole configuration file: the cueing tables and the [serve] table, commented."""
    serve_cfg = defaults() if serve_cfg is None else serve_cfg
    lines = ["# The live loop's table: pp3rss serve reads it (pp3rss cue --config ignores it).",
             "[serve]"]
    for key, (_d, _kind, doc) in SCHEMA.items():
        v = serve_cfg[key]
        if v is None:
            lines.append(f"# {key} = ...    # {doc}")
        elif isinstance(v, str):
            lines.append(f"{key} = {json.dumps(v)}    # {doc}")
        elif isinstance(v, np.ndarray):
            lines.append(f"{key} = [{', '.join(repr(float(x)) for x in v)}]    # {doc}")
        else:
            lines.append(f"{key} = {v!r}    # {doc}")
    lines.append("")
    head = ("# pp3rss serve configuration (pp3rss serve --cue FILE): the cueing tables of "
            "pp3rss cue,\n# then the [serve] table of the live loop.  Every key is optional.\n")
    return head + cue_config.to_toml(cue_cfg) + "\n" + "\n".join(lines) + "\n"
