"""Data files (robot-model.md formats): motion, actuator and joint files, as CSV or Parquet.

Motion file: ``t, x, y, z, roll, pitch, yaw`` then optionally the six ``*_dot`` and the six
``*_ddot`` columns (Euler-angle rates).  Actuator file: ``t, q_x, q_y, q_z, theta1, theta2,
theta3``, their ``*_dot`` and ``*_ddot``, then ``F_x, F_y, F_z, tau1, tau2, tau3``, then for a
robot with drives ``motor_speed_*`` and ``motor_torque_*`` of each driven actuator
(:mod:`pp3rss.drives`; an actuator without a drive has no motor columns).  SI units,
radians.  A path ending in ``.parquet`` is a Parquet file with the same column names (read and
written by pyarrow); any other path, and ``-`` (standard input/output), is CSV.

The CSV language (one language, whichever parser reads it):

- the first line that is neither blank nor a comment is the header row; a comment line starts
  with ``#`` (after optional spaces) and may stand anywhere; blank lines are skipped;
- the delimiter is ``,``, ``;`` or a tab, whichever the header row uses (only one may appear);
  a trailing delimiter (an empty last column, as spreadsheets write it) is accepted on the
  header and on the rows;
- header names are the contract's (``t``, ``x`` ... ``yaw_ddot``, ``q_x`` ... ``tau3``); ``time``
  is ``t``; a unit may follow a name in brackets or parentheses (``t [s]``, ``x (m)``) and must
  then be the SI one (``s``, ``m``, ``rad``, ``m/s``, ``rad/s^2``, ``N``, ``N m`` ...): any other
  unit (``yaw [deg]``, ``t [ms]``) is refused with the conversion to make;
- a cell is a decimal number ``[+-]digits[.digits][e[+-]digits]`` with ``.`` as the decimal
  separator, optionally padded with spaces, optionally in double quotes; no thousands
  separators, no ``_``, no hexadecimal, no ``nan`` or ``inf`` (every value must be finite);
- a decimal comma (``0,5``) is refused: with ``,`` as the delimiter it is a second cell, and
  with ``;`` it cannot be told from a thousands separator (``1,234``); the message says so;
- text after a value (``0.5 # note``) is refused: a comment has a line of its own;
- the time column ``t`` strictly increases;
- a line ends with ``\\n``, ``\\r\\n`` or (after the header row) a lone ``\\r``; the last
  line may have no line end.

Two parsers read this language: pyarrow's streaming CSV reader (:func:`pyarrow.csv.open_csv`,
blocks of :data:`BLOCK_BYTES`, no quoting, the fast path) and an exact line-by-line parser,
which also produces the located diagnosis (file, line, time, column) of every malformed input.
A file is read by the fast path; from the first block it cannot read, or that fails a check
(an empty cell, a value not finite, time not increasing), the exact parser reads: it raises
the located error, or reads about one block (quoted cells, comment lines in the middle) and
hands the rest back to the fast path.  Both give the correctly rounded double of each cell,
so which parser read a row never changes a value.  Files are read in pieces of
:data:`CHUNK_ROWS` rows, so that chunked commands use bounded memory; standard input is
spooled to a temporary file first.

Writers never leave a half-written file (:func:`atomic_write`) and write every double in its
shortest representation that reads back to the same double (exact round trip).
"""
from __future__ import annotations

import contextlib
import csv
import difflib
import math
import os
import re
import stat
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

from . import names
from .drives import columns, has_drives, motor_speed, motor_torque
from .errors import DataFileError, Pp3rssWarning
from .trajectory import Motion

POSE_COLUMNS = list(names.DOF_NAMES)
POSE_DOT_COLUMNS = [c + "_dot" for c in POSE_COLUMNS]
POSE_DDOT_COLUMNS = [c + "_ddot" for c in POSE_COLUMNS]
JOINT_COLUMNS = list(names.ACTUATORS)
JOINT_DOT_COLUMNS = [c + "_dot" for c in JOINT_COLUMNS]
JOINT_DDOT_COLUMNS = [c + "_ddot" for c in JOINT_COLUMNS]
FORCE_COLUMNS = list(names.FORCES)
ACTUATOR_COLUMNS = (["t"] + JOINT_COLUMNS + JOINT_DOT_COLUMNS + JOINT_DDOT_COLUMNS
                    + FORCE_COLUMNS)
#: motor columns of an actuator file of a robot with drives (robot-model.md, "Payload and
#: drives"), one pair per driven actuator; actuators without a drive have none
MOTOR_SPEED_COLUMNS = list(names.MOTOR_SPEED_COLUMNS)
MOTOR_TORQUE_COLUMNS = list(names.MOTOR_TORQUE_COLUMNS)
MOTION_COLUMNS = ["t"] + POSE_COLUMNS + POSE_DOT_COLUMNS + POSE_DDOT_COLUMNS

#: rows per chunk of the readers and of the chunked commands (a chunk of a motion and its
#: actuator motion, with the kinematics' temporaries, stays below ~40 MB)
CHUNK_ROWS = 8192

#: read CSV through pyarrow first (False: the exact parser only; for tests and comparisons)
FAST = True

#: bytes of CSV text that pyarrow's streaming reader parses at a time (one record batch; a
#: line longer than this is read by the exact parser), and that the exact parser reads before
#: it hands the rest of a file back to pyarrow
BLOCK_BYTES = 1 << 20


class DerivedRatesWarning(Pp3rssWarning):
    """Rates were not in the file and were computed by finite differences."""


# --- the header: names, units, delimiter ------------------------------------------------------

_LINEAR = {"x", "y", "z", "q_x", "q_y", "q_z"}
_ANGULAR = {"roll", "pitch", "yaw", "theta1", "theta2", "theta3"}


def si_unit(name):
    """The SI unit of a contract column name (``'m/s'`` for ``x_dot``), or None if unknown."""
    if name == "t":
        return "s"
    base, order = name, 0
    if name.endswith("_ddot"):
        base, order = name[:-5], 2
    elif name.endswith("_dot"):
        base, order = name[:-4], 1
    if base in _LINEAR:
        return ("m", "m/s", "m/s^2")[order]
    if base in _ANGULAR:
        return ("rad", "rad/s", "rad/s^2")[order]
    if name.startswith("F_"):
        return "N"
    if name.startswith(("tau", "motor_torque_")):
        return "N m"
    if name.startswith("motor_speed_"):
        return "rad/s"
    return None


def _norm_unit(u):
    u = u.strip().replace("²", "^2").replace("·", "").replace("*", "").replace(" ", "")
    u = u.replace(".", "") if re.fullmatch(r"[A-Za-z]+\.[A-Za-z]+", u) else u   # N.m
    u = re.sub(r"/s2$", "/s^2", u)
    u = re.sub(r"/s/s$", "/s^2", u)
    u = re.sub(r"^(m|rad)s\^-1$", r"\1/s", u)
    u = re.sub(r"^(m|rad)s\^-2$", r"\1/s^2", u)
    return {"sec": "s", "Nm": "N m"}.get(u, u.replace("Nm", "N m"))


_UNIT_HINTS = [
    ({"deg", "degree", "degrees", "°", "deg/s", "°/s", "deg/s^2", "°/s^2", "degs^-1"},
     "angles must be in radians (convert the column: rad = deg * pi/180)"),
    ({"rpm", "rev/s", "rps"}, "angular rates must be in rad/s (rad/s = rpm * pi/30)"),
    ({"ms", "us", "µs", "min", "h"}, "times must be in seconds"),
    ({"mm", "cm", "dm", "km", "in", "ft", "mm/s", "cm/s", "mm/s^2", "cm/s^2"},
     "lengths must be in metres"),
    ({"g", "G"}, "accelerations must be in m/s^2 (not in g)"),
    ({"kN", "lbf", "kgf", "kNm", "kN m", "Ncm", "N cm", "N mm", "Nmm"},
     "forces must be in N and torques in N m"),
]

#: names a user may reasonably write for a column, with the contract's name
_ALIASES = {"phi": "roll", "psi": "yaw", "theta": "pitch", "tau_1": "tau1", "tau_2": "tau2",
            "tau_3": "tau3", "theta_1": "theta1", "theta_2": "theta2", "theta_3": "theta3"}


def _guess(name, allowed):
    """The contract name a user probably meant by an unknown column name, or None.  Case is
    ignored in the guess (``T`` -> ``t``, ``Roll_Dot`` -> ``roll_dot``), not in the names a
    file may use: those are the contract's, exactly."""
    lower = {a.lower(): a for a in allowed}
    if name.lower() in lower:
        return lower[name.lower()]
    key = name.lower()
    if key in _ALIASES:
        return _ALIASES[key]
    for pattern, suffix in ((r"_(rate|vel|velocity|d)$", "_dot"),
                            (r"_(acc|accel|acceleration|dd)$", "_ddot")):
        if re.search(pattern, key):
            guess = re.sub(pattern, suffix, key)
            return lower.get(guess, guess)
    close = difflib.get_close_matches(key, sorted(lower), n=1, cutoff=0.7)
    return lower[close[0]] if close else None


def _parse_name(raw, where, allowed):
    """Canonical column name of a header cell ``raw``: strips a unit in brackets (checked
    against the SI unit), maps ``time`` to ``t``."""
    text = raw.strip()
    m = re.fullmatch(r"(.*?)\s*(?:\[([^\]]*)\]|\(([^)]*)\))", text)
    unit = None
    if m:
        text, unit = m.group(1).strip(), (m.group(2) if m.group(2) is not None else m.group(3))
    name = "t" if text.lower() == "time" else text
    if name not in allowed:
        hint = ""
        guess = _guess(name, allowed)
        if guess in allowed:
            hint = f"; did you mean '{guess}'?"
        return name, None if not name else (
            f"{where}: unknown column '{raw.strip()}' (expected "
            f"{', '.join(c for c in allowed_order(allowed))}{hint})")
    if unit is not None:
        si = si_unit(name)
        got = _norm_unit(unit)
        if si is not None and got != si:
            for spellings, why in _UNIT_HINTS:
                if got in spellings:
                    return name, f"{where}: column '{raw.strip()}': {why}"
            return name, (f"{where}: column '{raw.strip()}': unit '{unit.strip()}' is not "
                          f"'{si}', the SI unit of '{name}' (files are SI, angles in radians: "
                          "convert the column)")
    return name, None


def allowed_order(allowed):
    """The allowed names in the contract's order (for messages)."""
    order = (["t"] + POSE_COLUMNS + POSE_DOT_COLUMNS + POSE_DDOT_COLUMNS + JOINT_COLUMNS
             + JOINT_DOT_COLUMNS + JOINT_DDOT_COLUMNS + FORCE_COLUMNS + MOTOR_SPEED_COLUMNS
             + MOTOR_TORQUE_COLUMNS)
    known = [c for c in order if c in allowed]
    return known + sorted(set(allowed) - set(known))


def _split(line, delimiter):
    """Cells of one CSV line (double quotes as in RFC 4180, strict)."""
    try:
        return next(csv.reader([line], delimiter=delimiter, strict=True))
    except (csv.Error, StopIteration) as exc:
        raise ValueError(str(exc)) from None


def _detect_delimiter(line):
    """',', ';' or tab: the one the header row uses; None if it uses none of them."""
    present = [d for d in (",", ";", "\t") if d in line]
    if len(present) > 1:
        return present
    return present[0] if present else None


_NUMBER = re.compile(r"[ \t]*[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?[ \t]*")
_NONFINITE = re.compile(r"[ \t]*[+-]?(?:nan|inf|infinity)[ \t]*", re.IGNORECASE)


def parse_number(cell):
    """The double of one cell of the CSV language, or ValueError with the reason."""
    if _NUMBER.fullmatch(cell):
        v = float(cell)
        if not math.isfinite(v):
            raise ValueError("value must be finite (it overflows a double)")
        return v
    if _NONFINITE.fullmatch(cell):
        raise ValueError(f"value must be finite, got {cell.strip()!r}")
    s = cell.strip()
    if re.fullmatch(r"[+-]?[0-9]*,[0-9]+(?:[eE][+-]?[0-9]+)?", s):
        raise ValueError(f"not a number: {s!r} (a decimal comma? files use '.' as the decimal "
                         "separator; with ';' as the delimiter, '1,234' could also be a "
                         "thousands separator, so decimal commas are refused)")
    if "#" in s and _NUMBER.fullmatch(s.split("#", 1)[0]):
        raise ValueError(f"not a number: {s!r} (a '#' comment must be on a line of its own)")
    raise ValueError(f"not a number: {s!r}")


# --- reading ------------------------------------------------------------------------------------

class _Fallback(Exception):
    """The fast path cannot read (or check) a chunk: the exact parser takes over."""


class DataTable:
    """An open data file (CSV or Parquet) with a checked header; :meth:`chunks` streams rows.

    path : a file name, or ``-`` for standard input (CSV; spooled to a temporary file);
    groups : column-name lists that must all be present; optional : groups that may be absent
    as a whole.  ``names`` lists the file's columns (canonical names) in file order.
    """

    def __init__(self, path, groups, optional=()):
        self.path = path
        self.label = "<stdin>" if str(path) == "-" else str(path)
        self.required = [c for g in groups for c in g]
        self.optional = [list(g) for g in optional]
        self.allowed = set(self.required) | {c for g in optional for c in g}
        self.parquet = str(path) != "-" and str(path).lower().endswith(".parquet")
        self._fh = self._spool = None
        try:
            self._open()
            self._header()
        except BaseException:
            self.close()
            raise

    # -- opening and the header --

    def _open(self):
        if str(self.path) == "-":
            # a named file, so that pyarrow's reader opens a handle of its own
            try:
                fd, self._spool = tempfile.mkstemp(prefix="pp3rss-stdin-", suffix=".csv")
                self._data_path = self._spool
                self._fh = os.fdopen(fd, "w+b")
                src = sys.stdin.buffer
                while True:
                    block = src.read(1 << 20)
                    if not block:
                        break
                    self._fh.write(block)
                self._fh.flush()
                self._fh.seek(0)
            except OSError as exc:      # e.g. no space left in the temporary folder
                raise DataFileError(f"<stdin>: cannot spool standard input to a temporary file "
                                    f"in {tempfile.gettempdir()} ({exc.strerror or exc})") from exc
            return
        self._data_path = os.path.abspath(self.path)
        try:
            self._fh = open(self.path, "rb")
        except IsADirectoryError:
            raise DataFileError(f"{self.label}: is a directory, expected a file") from None
        except OSError as exc:
            raise DataFileError(f"{self.label}: cannot read file ({exc.strerror})") from None

    def close(self):
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        if self._spool is not None:
            with contextlib.suppress(OSError):
                os.unlink(self._spool)
            self._spool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _check_names(self, names, where):
        seen = {}
        for raw, n in names:
            if n in seen:
                also = f" (as '{seen[n]}' and '{raw.strip()}')" if seen[n] != raw.strip() else ""
                raise DataFileError(f"{where}: column '{n}' appears twice{also}")
            seen[n] = raw.strip()
        for c in self.required:
            if c not in seen:
                raise DataFileError(f"{where}: missing column '{c}'")
        for g in self.optional:
            present = [c for c in g if c in seen]
            if present and len(present) != len(g):
                missing = [c for c in g if c not in seen]
                raise DataFileError(f"{where}: column '{present[0]}' given without "
                                    f"'{missing[0]}' (give all of {', '.join(g)} or none)")
        self.names = [n for _, n in names]

    def _canonical(self, raws, where):
        out = []
        for raw in raws:
            name, err = _parse_name(raw, where, self.allowed)
            if err is not None:
                raise DataFileError(err)
            out.append((raw, name))
        return out

    def _header(self):
        if self.parquet:
            return self._parquet_header()
        fh, lineno = self._fh, 0
        while True:
            raw = fh.readline()
            if not raw:
                what = "no header row (only comment lines)" if lineno else \
                    "empty file (expected a header row)"
                raise DataFileError(f"{self.label}: {what}")
            lineno += 1
            try:
                line = raw.decode("utf-8-sig" if lineno == 1 else "utf-8")
            except UnicodeDecodeError:
                raise DataFileError(f"{self.label}: line {lineno}: not UTF-8 text (is this a "
                                    "CSV file?)") from None
            line = line.rstrip("\r\n")
            if line.strip() and not line.lstrip().startswith("#"):
                break
        where = f"{self.label}: line {lineno}"
        self.header_line = lineno
        self.data_offset = fh.tell()
        d = _detect_delimiter(line)
        if isinstance(d, list):
            # several candidates: the one that splits the header into known names
            ok = [c for c in d if all(_parse_name(r, where, self.allowed)[1] is None
                                      for r in _safe_split(line, c)[:-1] or ["?"])]
            if len(ok) != 1:
                names = " and ".join(repr(c).replace("'\\t'", "tab") for c in d)
                raise DataFileError(f"{where}: the header row mixes delimiters {names} "
                                    "(use one of ',', ';' or tab)")
            d = ok[0]
        if d is None:
            d = ","
            if len(line.split()) > 1:
                raise DataFileError(f"{where}: header '{line.strip()}' has no ',', ';' or tab "
                                    "between its names (columns separated by spaces are not "
                                    "read: use ',', ';' or tab)")
        self.delimiter = d
        try:
            raws = _split(line, d)
        except ValueError as exc:
            raise DataFileError(f"{where}: cannot parse the header row ({exc})") from None
        self.trailing = len(raws) > 1 and raws[-1].strip() == ""
        if self.trailing:
            raws = raws[:-1]
        for k, r in enumerate(raws):
            if not r.strip():
                raise DataFileError(f"{where}: column {k + 1} of the header has no name (two "
                                    "delimiters in a row?)")
        self._check_names(self._canonical(raws, where), where)

    def _parquet_header(self):
        try:
            import pyarrow.parquet as pq
            self._pq = pq.ParquetFile(self._fh)
        except Exception as exc:  # pyarrow raises its own errors for a file that is not Parquet
            raise DataFileError(f"{self.label}: not a Parquet file ({_short(exc)})") from None
        schema = self._pq.schema_arrow
        import pyarrow as pa
        where = f"{self.label}: schema"
        for f in schema:
            if not (pa.types.is_floating(f.type) or pa.types.is_integer(f.type)):
                raise DataFileError(f"{where}: column '{f.name}' has type {f.type}, expected "
                                    "numbers (float64)")
        self.header_line = 0
        self.trailing = False
        self._check_names(self._canonical(schema.names, where), where)

    # -- rows --

    def chunks(self, rows=CHUNK_ROWS):
        """Yield dicts column -> (n,) float64 arrays of consecutive rows: ``rows`` rows each,
        the last piece the rest.

        Every value is finite and ``t`` strictly increases across the whole file; any other
        content raises :class:`DataFileError` naming the file, line (or row), time and column.
        """
        if self.parquet:
            yield from self._parquet_chunks(rows)
            return
        parts, held = [], 0          # the rows of the next piece, from one or more blocks
        for cols in self._blocks():
            n, j = cols[self.names[0]].size, 0
            while j < n:
                take = min(rows - held, n - j)
                parts.append(cols if take == n else {c: v[j:j + take] for c, v in cols.items()})
                held += take
                j += take
                if held == rows:
                    yield _joined(parts)
                    parts, held = [], 0
        if parts:
            yield _joined(parts)

    def _blocks(self):
        """The data rows in consecutive checked blocks (dicts column -> (n,) float64).

        pyarrow's streaming reader reads from a line start; when it cannot read a block, or a
        block fails a check (a value not finite, ``t`` not increasing), the exact parser reads
        from that block's first row: it raises the located error, or reads about
        :data:`BLOCK_BYTES` (a comment line, quoted cells) and hands the rest back to pyarrow.
        """
        offset, lineno, last_t, total = self.data_offset, self.header_line, None, 0
        while offset is not None:
            skip = 0                 # rows that pyarrow read from ``offset``
            if FAST:
                with contextlib.closing(self._fast_blocks(offset, last_t)) as blocks:
                    try:
                        for cols in blocks:
                            n = cols[self.names[0]].size
                            skip += n
                            total += n
                            if "t" in cols:
                                last_t = float(cols["t"][-1])
                            yield cols
                        break        # pyarrow read to the end
                    except _Fallback:
                        pass
            exact = self._exact_blocks(offset, lineno, skip, last_t)
            with contextlib.closing(exact):
                while True:
                    try:
                        cols = next(exact)
                    except StopIteration as stop:
                        offset, lineno, last_t = stop.value
                        break
                    total += cols[self.names[0]].size
                    yield cols
        if total == 0:
            raise DataFileError(f"{self.label}: no data rows after the header")

    def _fast_blocks(self, offset, last_t):
        """pyarrow's streaming CSV reader (:func:`pyarrow.csv.open_csv`, on its own handle of
        the file, from byte ``offset``, a line start): yields its record batches as dicts
        column -> (n,) float64 (zero-copy views), each checked (no missing value, every value
        finite, ``t`` strictly increasing from ``last_t``); raises :class:`_Fallback` at the
        first block it cannot read or that fails a check."""
        try:
            import pyarrow as pa
            import pyarrow.csv as pcsv
        except ImportError:          # pragma: no cover - pyarrow is a core dependency
            raise _Fallback from None
        names = list(self.names) + (["\x00trailing"] if self.trailing else [])
        types = dict.fromkeys(self.names, pa.float64())
        if self.trailing:            # the empty cell after a trailing delimiter: a null column
            types["\x00trailing"] = pa.null()
        source = reader = None
        try:
            source = pa.OSFile(self._data_path)
            source.seek(offset)
            reader = pcsv.open_csv(
                source,
                read_options=pcsv.ReadOptions(column_names=names, block_size=BLOCK_BYTES,
                                              use_threads=True),
                parse_options=pcsv.ParseOptions(delimiter=self.delimiter, quote_char=False),
                convert_options=pcsv.ConvertOptions(
                    column_types=types, null_values=[""] if self.trailing else [],
                    strings_can_be_null=False, quoted_strings_can_be_null=False))
            while True:
                try:
                    batch = reader.read_next_batch()
                except StopIteration:
                    return
                if batch.num_rows == 0:
                    continue
                arrays = [batch.column(k) for k in range(len(self.names))]
                if any(a.null_count for a in arrays):       # an empty cell
                    raise _Fallback
                cols = {n: a.to_numpy() for n, a in zip(self.names, arrays)}
                if not all(np.isfinite(v).all() for v in cols.values()):
                    raise _Fallback
                t = cols.get("t")
                if t is not None:
                    if not (np.all(t[1:] > t[:-1]) and (last_t is None or t[0] > last_t)):
                        raise _Fallback
                    last_t = float(t[-1])
                yield cols
        except (pa.ArrowException, ValueError, OSError):
            raise _Fallback from None
        finally:
            if reader is not None:
                reader.close()
            if source is not None:
                source.close()

    def _exact_blocks(self, offset, lineno, skip, last_t):
        """The exact parser from byte ``offset`` (a line start after line ``lineno``), past
        ``skip`` data rows already read: yields dicts column -> (n,) float64 of the rows it
        reads, or raises the located diagnosis of the first malformed one.  With :data:`FAST`
        it stops at the first line end after :data:`BLOCK_BYTES` bytes of parsed rows, and
        returns (offset, line number, last time) there; at the end of the file, (None, ...)."""
        ncol = len(self.names)
        t_idx = self.names.index("t") if "t" in self.names else None
        self._fh.seek(offset)
        buf, parsed = [], 0
        for raw in _lines(self._fh):
            lineno += 1
            offset += len(raw)
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError:
                raise DataFileError(f"{self.label}: line {lineno}: not UTF-8 text") from None
            s = line.strip()
            if not s or s.startswith("#"):
                continue
            if skip:
                skip -= 1
                continue
            parsed += len(raw)
            line = line.rstrip("\r\n")
            try:
                cells = _split(line, self.delimiter)
            except ValueError as exc:
                raise DataFileError(f"{self.label}: line {lineno}: cannot parse ({exc})") \
                    from None
            if len(cells) == ncol + 1 and cells[-1].strip() == "":
                cells = cells[:-1]               # a trailing delimiter
            tlabel = ""
            if t_idx is not None and t_idx < len(cells):
                with contextlib.suppress(ValueError):
                    tlabel = f" (t = {parse_number(cells[t_idx])!r} s)"
            if len(cells) != ncol:
                hint = ""
                if len(cells) > ncol and self.delimiter == "," and re.search(r"\d,\d", line):
                    hint = "; decimal commas? files use '.' as the decimal separator"
                raise DataFileError(f"{self.label}: line {lineno}{tlabel}: {len(cells)} cells, "
                                    f"expected {ncol} (one per header column{hint})")
            values = []
            for j, cell in enumerate(cells):
                try:
                    values.append(parse_number(cell))
                except ValueError as exc:
                    raise DataFileError(f"{self.label}: line {lineno}{tlabel}, column "
                                        f"'{self.names[j]}': {exc}") from None
            if t_idx is not None:
                t = values[t_idx]
                if last_t is not None and not t > last_t:
                    raise DataFileError(f"{self.label}: line {lineno}, column 't': time must "
                                        f"strictly increase (t = {t!r} s after t = {last_t!r} s)")
                last_t = t
            buf.append(values)
            if len(buf) == CHUNK_ROWS:
                yield self._columns(buf)
                buf = []
            if FAST and parsed >= BLOCK_BYTES:
                break
        else:
            offset = None
        if buf:
            yield self._columns(buf)
        return offset, lineno, last_t

    def _columns(self, buf):
        a = np.array(buf, dtype=float).reshape(len(buf), len(self.names))
        return {n: np.ascontiguousarray(a[:, k]) for k, n in enumerate(self.names)}

    def _parquet_chunks(self, rows):
        import pyarrow as pa
        row0, last_t, any_rows = 0, None, False
        try:
            batches = self._pq.iter_batches(batch_size=rows)
            for batch in batches:
                n = batch.num_rows
                if n == 0:
                    continue
                any_rows = True
                cols = {}
                for k, name in enumerate(self.names):
                    col = batch.column(k)
                    if col.null_count:
                        r = row0 + int(np.flatnonzero(
                            np.asarray(col.is_null().to_numpy(zero_copy_only=False)))[0]) + 1
                        raise DataFileError(f"{self.label}: row {r}, column '{name}': missing "
                                            "value")
                    cols[name] = np.asarray(col.to_numpy(zero_copy_only=False), dtype=float)
                t = cols.get("t")
                for name, v in cols.items():
                    bad = np.flatnonzero(~np.isfinite(v))
                    if bad.size:
                        k = int(bad[0])
                        tl = f" (t = {float(t[k])!r} s)" if t is not None and name != "t" else ""
                        raise DataFileError(f"{self.label}: row {row0 + k + 1}{tl}, column "
                                            f"'{name}': value must be finite, got {v[k]!r}")
                if t is not None:
                    tt = t if last_t is None else np.concatenate([[last_t], t])
                    bad = np.flatnonzero(~(np.diff(tt) > 0))
                    if bad.size:
                        k = int(bad[0]) + (0 if last_t is None else -1) + 1
                        prev = tt[bad[0]]
                        raise DataFileError(f"{self.label}: row {row0 + k + 1}, column 't': time "
                                            f"must strictly increase (t = {float(t[k])!r} s after "
                                            f"t = {float(prev)!r} s)")
                    last_t = float(t[-1])
                yield cols
                row0 += n
        except (pa.ArrowException, OSError) as exc:
            raise DataFileError(f"{self.label}: cannot read Parquet data ({_short(exc)})") \
                from None
        if not any_rows:
            raise DataFileError(f"{self.label}: no data rows")

    def read(self):
        """All rows: dict column -> (N,) array."""
        parts = list(self.chunks())
        return {n: np.concatenate([p[n] for p in parts]) for n in self.names}


def _lines(fh):
    """The lines of a binary file with their line ends, which are ``\\n``, ``\\r\\n`` or a
    lone ``\\r``, as pyarrow's reader ends them (so that both parsers count the same rows)."""
    for raw in fh:
        end = 2 if raw.endswith(b"\r\n") else 1 if raw.endswith((b"\n", b"\r")) else 0
        if b"\r" in raw[:len(raw) - end]:
            yield from raw.splitlines(keepends=True)
        else:
            yield raw


def _joined(parts):
    """One dict of columns of consecutive parts (the part itself if there is one)."""
    if len(parts) == 1:
        return parts[0]
    return {c: np.concatenate([p[c] for p in parts]) for c in parts[0]}


def _safe_split(line, d):
    try:
        return _split(line, d) + [""]
    except ValueError:
        return []


def _short(exc):
    return str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__


def read_table(path, groups, optional=()):
    """Read a data file into a dict column -> (N,) float array (see the module doc).

    groups : list of column-name lists that must all be present;  optional : list of groups
    that may be absent as a whole.  Any other column, a partial optional group, a missing or
    non-numeric or non-finite cell, fewer than one data row, or a time column ``t`` that does
    not strictly increase, raises :class:`DataFileError` naming file, line, time and column.
    """
    with DataTable(path, groups, optional) as table:
        return table.read()


def _stack(cols, names):
    return np.stack([cols[c] for c in names], axis=-1)


# --- derivatives and angles along a stream ------------------------------------------------------

def _gradient(t, y, start, end):
    """Second-order finite-difference derivative dy/dt at the samples of ``t`` (n >= 3),
    on a possibly non-uniform grid: central three-point formula inside, one-sided three-point
    formulas where ``start`` (first sample) and ``end`` (last sample) are True, else those two
    samples are left out.  Returns (values, first index, last index + 1)."""
    dx = np.diff(t)
    dx1, dx2 = dx[:-1], dx[1:]
    s = (slice(None),) + (None,) * (y.ndim - 1)
    a = (-dx2 / (dx1 * (dx1 + dx2)))[s]
    b = ((dx2 - dx1) / (dx1 * dx2))[s]
    c = (dx1 / (dx2 * (dx1 + dx2)))[s]
    inner = a * y[:-2] + b * y[1:-1] + c * y[2:]
    parts = [inner]
    if start:
        d1, d2 = dx[0], dx[1]
        g0 = (-(2 * d1 + d2) / (d1 * (d1 + d2)) * y[0] + (d1 + d2) / (d1 * d2) * y[1]
              - d1 / (d2 * (d1 + d2)) * y[2])
        parts.insert(0, g0[None])
    if end:
        d1, d2 = dx[-2], dx[-1]
        gn = (d2 / (d1 * (d1 + d2)) * y[-3] - (d2 + d1) / (d1 * d2) * y[-2]
              + (2 * d2 + d1) / (d2 * (d1 + d2)) * y[-1])
        parts.append(gn[None])
    return np.concatenate(parts), (0 if start else 1), (t.size if end else t.size - 1)


def differentiate(t, y, source="motion"):
    """dy/dt (N, ...) by second-order finite differences on a possibly non-uniform grid
    (three-point formulas; one-sided at the two ends), for t (N,), y (N, ...)."""
    t = np.asarray(t, dtype=float)
    if t.size < 3:
        raise DataFileError(f"{source}: {t.size} sample(s); at least 3 are needed to compute "
                            "derivatives by finite differences (or give the rate columns)")
    return _gradient(t, np.asarray(y, dtype=float), True, True)[0]


class _Stream:
    """:func:`differentiate` of ``src`` into ``dst`` over a stream of chunks, bit for bit as
    on the whole array (same formulas, same operands): a sample is passed on once its right
    neighbour has arrived (lag of one sample), the last one by :meth:`finish`.  Chunks are
    dicts of aligned arrays with key ``t``."""

    def __init__(self, src, dst, on_short):
        self.src, self.dst, self.on_short = src, dst, on_short
        self.held = None      # the last (up to 3) samples seen; only the last is not passed on
        self.passed = 0       # samples of ``held`` already passed on

    def push(self, chunk):
        merged = chunk if self.held is None else \
            {k: np.concatenate([self.held[k], chunk[k]]) for k in chunk}
        n = merged["t"].size
        if n < 3:
            self.held = merged
            return None
        g, i0, i1 = _gradient(merged["t"], merged[self.src], self.passed == 0, False)
        # the window's rows i0 .. i1-1 have their value; rows before ``passed`` are done
        first = self.passed
        out = {k: v[first:i1] for k, v in merged.items()}
        out[self.dst] = g[first - i0:]
        keep = min(3, n)
        self.held = {k: v[n - keep:] for k, v in merged.items()}
        self.passed = keep - 1
        return out

    def finish(self):
        h, self.held = self.held, None
        if h is None:
            return None
        n = h["t"].size
        if n < 3:
            self.on_short(n)
        g, i0, _ = _gradient(h["t"], h[self.src], self.passed == 0, True)
        out = {k: v[self.passed:] for k, v in h.items()}
        out[self.dst] = g[self.passed - i0:]
        return out


def unwrap_angles(angles, carry=None):
    """Euler angles (n, 3) [rad] without 2 pi jumps: where a sample differs from the previous
    one by more than pi, whole turns are removed (an exact integer count of 2 pi per angle,
    so the result does not depend on how a file is split in chunks).

    carry : (last raw angles (3,), turns so far (3,) int) of the previous chunk, or None.
    Returns (unwrapped (n, 3), carry for the next chunk); the unwrapped angles are ``angles``
    itself where no turn is removed.
    """
    angles = np.asarray(angles, dtype=float)
    prev = angles[:1] if carry is None else carry[0][None]
    turns0 = np.zeros(angles.shape[1:], dtype=np.int64) if carry is None else carry[1]
    d = np.diff(np.concatenate([prev, angles]), axis=0)
    jump = np.abs(d) > np.pi
    if not jump.any():                  # the common case: no jump in this chunk
        if not turns0.any():            # nor before it: the angles as they are
            return angles, (angles[-1].copy(), turns0.copy())
        turns = np.broadcast_to(turns0, angles.shape)
    else:
        step = np.where(jump, np.round(d / (2 * np.pi)), 0.0).astype(np.int64)
        turns = turns0 + np.cumsum(step, axis=0)
    out = angles - (2 * np.pi) * turns
    return out, (angles[-1].copy(), turns[-1].copy())


# --- motion files -------------------------------------------------------------------------------

def iter_motion(path, rows=CHUNK_ROWS, check=True):
    """Read a motion file chunk by chunk: yields :class:`Motion` pieces in time order.

    Euler angles are unwrapped (a yaw written modulo 2 pi becomes continuous; every consumer
    sees the continuous motion); rates absent from the file are computed by finite differences
    of the unwrapped samples (:func:`differentiate`, with a :class:`DerivedRatesWarning`).
    With ``check``, implausible values (probably unit mistakes) give a
    :class:`~pp3rss.errors.PlausibilityWarning` (:func:`pp3rss.diagnostics.check_motion`).
    """
    from .diagnostics import MotionChecker
    label = "<stdin>" if str(path) == "-" else str(path)
    name = "stdin" if str(path) == "-" else Path(path).stem
    with DataTable(path, [["t"], POSE_COLUMNS],
                   optional=[POSE_DOT_COLUMNS, POSE_DDOT_COLUMNS]) as table:
        has_d = POSE_DOT_COLUMNS[0] in table.names
        has_dd = POSE_DDOT_COLUMNS[0] in table.names
        if has_dd and not has_d:
            raise DataFileError(f"{label}: line {table.header_line}: acceleration columns given "
                                "without the rate columns x_dot ... yaw_dot")

        def short(n, columns):
            raise DataFileError(f"{label}: {n} data row(s); at least 3 are needed to compute "
                                f"derivatives by finite differences (or give {columns})")

        stages, notes = [], []
        if not has_d:
            notes.append(f"{label}: no rate columns; pose_dot and pose_ddot computed from the "
                         "samples by second-order finite differences")
            stages.append(_Stream("pose", "pose_dot", lambda n: short(n, "the rate columns")))
        if not has_dd:
            if has_d:
                notes.append(f"{label}: no acceleration columns; pose_ddot computed from the "
                             "rates by second-order finite differences")
            stages.append(_Stream("pose_dot", "pose_ddot",
                                  lambda n: short(n, "the acceleration columns" if has_d
                                                  else "the rate columns")))
        checker = MotionChecker(label) if check else None
        carry = None

        def emit(piece):
            m = Motion(piece["t"], piece["pose"], piece["pose_dot"], piece["pose_ddot"],
                       name=name, source=label)
            if checker is not None:
                checker.update(m)
            return m

        def through(piece, k):
            for stage in stages[k:]:
                if piece is None:
                    return None
                piece = stage.push(piece)
            return piece

        for cols in table.chunks(rows):
            for note in notes:       # once the file reads (a malformed one only errs)
                warnings.warn(note, DerivedRatesWarning, stacklevel=2)
            notes = []
            pose = _stack(cols, POSE_COLUMNS)
            angles, carry = unwrap_angles(pose[:, 3:6], carry)
            if not np.may_share_memory(angles, pose):     # else: unchanged, in place
                pose[:, 3:6] = angles
            piece = {"t": cols["t"], "pose": pose}
            if has_d:
                piece["pose_dot"] = _stack(cols, POSE_DOT_COLUMNS)
            if has_dd:
                piece["pose_ddot"] = _stack(cols, POSE_DDOT_COLUMNS)
            piece = through(piece, 0)
            if piece is not None and piece["t"].size:
                yield emit(piece)
        for k, stage in enumerate(stages):     # flush the lagged samples, stage by stage
            piece = stage.finish()
            if piece is not None:
                piece = through(piece, k + 1)
            if piece is not None and piece["t"].size:
                yield emit(piece)
        if checker is not None:
            checker.finish()


def concat_motions(pieces, name="", source=""):
    """One :class:`Motion` of consecutive pieces."""
    pieces = list(pieces)
    if not pieces:
        raise DataFileError(f"{source}: no samples")
    return Motion(np.concatenate([m.t for m in pieces]),
                  np.concatenate([m.pose for m in pieces]),
                  np.concatenate([m.pose_dot for m in pieces]),
                  np.concatenate([m.pose_ddot for m in pieces]),
                  name=name or pieces[0].name, source=source or pieces[0].source)


def read_motion(path, check=True) -> Motion:
    """Read a whole motion file (see :func:`iter_motion`): unwrapped Euler angles, rates from
    the file or by finite differences (with a :class:`DerivedRatesWarning`)."""
    return concat_motions(iter_motion(path, rows=1 << 62, check=check))


# --- actuator and joint files -------------------------------------------------------------------

def _motor_groups():
    """Optional groups of the motor columns: one (speed, torque) pair per actuator."""
    return [[s, m] for s, m in zip(MOTOR_SPEED_COLUMNS, MOTOR_TORQUE_COLUMNS)]


def _motors(cols):
    """{"motor_speed": {actuator: (N,)}, "motor_torque": {...}} of the motor columns read."""
    out = {"motor_speed": {}, "motor_torque": {}}
    for a, s, m in zip(JOINT_COLUMNS, MOTOR_SPEED_COLUMNS, MOTOR_TORQUE_COLUMNS):
        if s in cols:
            out["motor_speed"][a] = cols[s]
            out["motor_torque"][a] = cols[m]
    return out


def _actuator_groups(need_rates):
    groups = [["t"], JOINT_COLUMNS, FORCE_COLUMNS]
    optional = [JOINT_DDOT_COLUMNS] + _motor_groups()
    if need_rates:
        groups.insert(2, JOINT_DOT_COLUMNS)
    else:
        optional.insert(0, JOINT_DOT_COLUMNS)
    return groups, optional


def read_actuators(path, need_rates=True):
    """Read an actuator file: dict with t (N,), q, qdot, qddot, Q (N, 6) (missing groups None),
    and motor_speed, motor_torque: {actuator name: (N,)} [rad/s, N m] of the motor columns the
    file has (robots with drives; one speed and torque pair per driven actuator, empty dicts
    without).

    ``need_rates``: the q_dot columns are required (``pp3rss simulate`` starts from the first
    row's q and q_dot); the q_ddot columns are always optional.
    """
    groups, optional = _actuator_groups(need_rates)
    cols = read_table(path, groups, optional=optional)
    get = lambda names: _stack(cols, names) if names[0] in cols else None  # noqa: E731
    return {"t": cols["t"], "q": get(JOINT_COLUMNS), "qdot": get(JOINT_DOT_COLUMNS),
            "qddot": get(JOINT_DDOT_COLUMNS), "Q": get(FORCE_COLUMNS), **_motors(cols)}


def _joint_groups():
    return [["t"], JOINT_COLUMNS], ([JOINT_DOT_COLUMNS, JOINT_DDOT_COLUMNS, FORCE_COLUMNS]
                                    + _motor_groups())


def iter_joints(path, rows=CHUNK_ROWS):
    """Read a joint file chunk by chunk (bounded memory): yields dicts like
    :func:`read_joints` of consecutive rows (t (n,), q, qdot, qddot (n, 6); an absent group
    None in every chunk)."""
    groups, optional = _joint_groups()
    with DataTable(path, groups, optional=optional) as table:
        for cols in table.chunks(rows):
            get = lambda names: _stack(cols, names) if names[0] in cols else None  # noqa: E731
            yield {"t": cols["t"], "q": get(JOINT_COLUMNS), "qdot": get(JOINT_DOT_COLUMNS),
                   "qddot": get(JOINT_DDOT_COLUMNS)}


def read_joints(path):
    """Read a joint file (t, q_x ... theta3 and optionally the rate columns): dict like
    :func:`read_actuators` without Q."""
    groups, optional = _joint_groups()
    cols = read_table(path, groups, optional=optional)
    get = lambda names: _stack(cols, names) if names[0] in cols else None  # noqa: E731
    return {"t": cols["t"], "q": get(JOINT_COLUMNS), "qdot": get(JOINT_DOT_COLUMNS),
            "qddot": get(JOINT_DDOT_COLUMNS)}


# --- writing ------------------------------------------------------------------------------------

def check_writable(path):
    """Raise :class:`DataFileError` now if ``path`` cannot be written later (a directory, or in
    a folder that does not exist), so that a long run does not fail at its end."""
    if str(path) == "-":
        return
    path = Path(path)
    if path.is_dir():
        raise DataFileError(f"{path}: is a directory, expected a file name")
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise DataFileError(f"{path}: directory {directory} does not exist")


#: extensions of the data files pp3rss writes: CSV (``.csv``, or ``.txt`` for CSV text) and
#: Parquet; a name without an extension, and ``-`` (standard output), are CSV
DATA_SUFFIXES = {".csv": "csv", ".txt": "csv", ".parquet": "parquet"}


def data_format(path):
    """"csv" or "parquet", the format a data file ``path`` is written in (by its extension,
    :data:`DATA_SUFFIXES`); any other extension (``.xlsx``, ``.tsv``, ``.gz`` ...) raises
    :class:`DataFileError` instead of silently writing CSV under that name."""
    if str(path) == "-":
        return "csv"
    suffix = Path(path).suffix
    if not suffix:
        return "csv"
    fmt = DATA_SUFFIXES.get(suffix.lower())
    if fmt is None:
        raise DataFileError(f"{path}: unknown data file extension '{suffix}' (pp3rss writes "
                            "CSV as .csv (or .txt) and Parquet as .parquet)")
    return fmt


def check_data_output(path):
    """:func:`check_writable` and :func:`data_format` of a data file to be written, before
    the work starts."""
    data_format(path)
    check_writable(path)


def check_folder(path):
    """Raise :class:`DataFileError` now if the output folder ``path`` cannot be made or used
    later (a file of that name, or no parent folder), so that a long run does not fail at its
    end."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise DataFileError(f"{path}: exists and is not a directory")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise DataFileError(f"{path}: directory {parent} does not exist")


def make_folder(path, *subfolders):
    """Create the output folder ``path`` (and ``subfolders`` in it) if missing, after
    :func:`check_folder`; an OS error (permissions, a read-only place) is a
    :class:`DataFileError` naming the folder.  Returns ``path`` as a Path."""
    path = Path(path)
    check_folder(path)
    for folder in (path,) + tuple(path / s for s in subfolders):
        try:
            folder.mkdir(exist_ok=True)
        except OSError as exc:
            raise DataFileError(f"{folder}: cannot create the folder ({exc.strerror})") from None
    return path


def current_umask():
    """The process's file-creation mask (to give temporary files normal permissions)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_write(path, mode="w"):
    """Open a temporary file next to ``path``; it replaces ``path`` only if the block succeeds.

    The data are flushed to disk (fsync) before the rename, so that a crash leaves either the
    old or the new file, never an empty one; the new file keeps the permission bits of the file
    it replaces (a new file gets those the umask allows).  ``path`` "-" is standard output.  A
    symbolic link to a file replaces the file it points to (the link stays); an existing path
    that is not a regular file (a device such as /dev/null, a FIFO, /dev/stdout) is written in
    place, never replaced.
    """
    if str(path) == "-":
        yield sys.stdout.buffer if "b" in mode else sys.stdout
        sys.stdout.flush()
        return
    check_writable(path)
    path = Path(path)
    try:
        st = path.stat()                        # follows symbolic links
    except OSError:
        st = None
    kw = {} if "b" in mode else {"newline": ""}
    if st is not None and not stat.S_ISREG(st.st_mode):
        try:
            with open(path, mode, **kw) as fh:
                yield fh
        except OSError as exc:
            raise DataFileError(f"{path}: cannot write ({exc.strerror or exc})") from None
        return
    target = Path(os.path.realpath(path)) if st is not None and path.is_symlink() else path
    old_mode = 0o666 & ~current_umask() if st is None else st.st_mode & 0o7777
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise DataFileError(f"{path}: cannot write ({exc.strerror or exc})") from None
    try:
        with os.fdopen(fd, mode, **kw) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, old_mode)
        os.replace(tmp, target)
        _fsync_dir(target.parent)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise DataFileError(f"{path}: cannot write ({exc.strerror or exc})") from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _fsync_dir(directory):
    """Make a rename in ``directory`` durable (where the platform allows it)."""
    with contextlib.suppress(OSError, AttributeError):
        fd = os.open(directory if str(directory) else ".", os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


class TableWriter:
    """Write a data file block by block: a header row, then rows of doubles, each in its
    shortest exact representation (CSV: pyarrow's writer; ``.parquet``: Parquet float64
    columns).  Use as a context manager inside which :meth:`write` takes (n, ncol) blocks; the
    file appears (atomically) only when the block ends without an error.
    """

    def __init__(self, path, columns):
        self.path, self.columns = path, list(columns)
        self.parquet = data_format(path) == "parquet"
        self.rows = 0

    def __enter__(self):
        import pyarrow as pa
        self._pa = pa
        self._ctx = atomic_write(self.path, "wb")
        fh = self._ctx.__enter__()
        self._fh = fh
        if self.parquet:
            import pyarrow.parquet as pq
            schema = pa.schema([(c, pa.float64()) for c in self.columns])
            self._pq = pq.ParquetWriter(fh, schema)
        else:
            import pyarrow.csv as pcsv
            self._pcsv = pcsv
            fh.write((",".join(self.columns) + "\n").encode())
            self._opts = pcsv.WriteOptions(include_header=False, quoting_style="none")
        return self

    def write(self, data):
        """Append rows ``data`` (n, ncol) [SI]; non-finite values raise DataFileError."""
        data = np.asarray(data, dtype=float)
        if data.ndim != 2 or data.shape[1] != len(self.columns):
            raise DataFileError(f"{self.path}: {data.shape} block for "
                                f"{len(self.columns)} columns")
        if not np.all(np.isfinite(data)):
            r = int(np.flatnonzero(~np.all(np.isfinite(data), axis=1))[0])
            c = int(np.flatnonzero(~np.isfinite(data[r]))[0])
            raise DataFileError(f"{self.path}: refusing to write non-finite values (row "
                                f"{self.rows + r + 1}, column '{self.columns[c]}')")
        if data.shape[0] == 0:
            return
        pa = self._pa
        table = pa.table([pa.array(np.ascontiguousarray(data[:, k])) for k in
                          range(data.shape[1])], names=self.columns)
        if self.parquet:
            self._pq.write_table(table)
        else:
            self._pcsv.write_csv(table, self._fh, write_options=self._opts)
        self.rows += data.shape[0]

    def __exit__(self, *exc):
        if self.parquet and exc[0] is None:
            self._pq.close()
        out = self._ctx.__exit__(*exc)
        if exc[0] is None:          # a sidecar of an earlier file of this name is stale now
            remove_meta(self.path)
        return out


def meta_path(path):
    """The provenance sidecar of a data file ``path`` (:mod:`pp3rss.provenance`): ``path`` +
    ``.meta.json``."""
    return Path(str(path) + ".meta.json")


def regular_output(path):
    """Whether ``path`` is a data output that gets a sidecar: not ``-`` and not an existing
    device or pipe (/dev/null, a FIFO: no ``/dev/null.meta.json``)."""
    if str(path) == "-":
        return False
    p = Path(path)
    return not p.exists() or p.is_file()


def remove_meta(path):
    """Remove a stale sidecar of ``path`` (after ``path`` was written without provenance)."""
    if regular_output(path):
        with contextlib.suppress(OSError):
            meta_path(path).unlink()


def write_table(path, columns, data):
    """Write (N, len(columns)) ``data`` with a header row, atomically, exact round trip."""
    data = np.asarray(data, dtype=float)
    with TableWriter(path, columns) as w:
        w.write(data.reshape(-1, len(columns)) if data.size else data.reshape(0, len(columns)))


def write_motion(path, motion: Motion):
    """Write a motion file with rate and acceleration columns."""
    write_table(path, MOTION_COLUMNS,
                np.column_stack([motion.t, motion.pose, motion.pose_dot, motion.pose_ddot]))


def actuator_columns(params=None):
    """The columns of an actuator file: :data:`ACTUATOR_COLUMNS`, then for a robot with drives
    (``params``) motor_speed_* and motor_torque_* of its driven actuators
    (:func:`pp3rss.drives.columns`)."""
    if params is None:
        return list(ACTUATOR_COLUMNS)
    return list(ACTUATOR_COLUMNS) + columns(params)


def actuator_block(t, q, qdot, qddot, Q, params=None):
    """The rows (N, ncol) of an actuator file in :func:`actuator_columns` order: the motor
    speed and torque of the driven actuators (:func:`pp3rss.drives.motor_motion`) follow the
    forces when ``params`` has drives."""
    parts = [np.asarray(t, dtype=float)[:, None], q, qdot, qddot, Q]
    if params is not None:
        if has_drives(params):
            parts += [motor_speed(params, qdot), motor_torque(params, qdot, qddot, Q)]
    return np.column_stack(parts)


def write_actuators(path, t, q, qdot, qddot, Q, params=None):
    """Write an actuator file (all columns of robot-model.md; with ``params`` of a robot with
    drives also its motor columns)."""
    write_table(path, actuator_columns(params), actuator_block(t, q, qdot, qddot, Q, params))


def write_joints(path, t, q, qdot=None, qddot=None):
    """Write joint coordinates (and rates) in the actuator-file columns, without forces."""
    cols, parts = ["t"] + JOINT_COLUMNS, [t, q]
    if qdot is not None:
        cols, parts = cols + JOINT_DOT_COLUMNS, parts + [qdot]
    if qddot is not None:
        cols, parts = cols + JOINT_DDOT_COLUMNS, parts + [qddot]
    write_table(path, cols, np.column_stack(parts))
