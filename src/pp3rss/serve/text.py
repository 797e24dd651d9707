"""Text set-points for DIY controllers (``pp3rss serve --text``): scaled integer positions in a
template, over a serial port (pyserial, the ``serve`` extra) or UDP.

The template (``serve.text``, a TOML string: ``\\n``, ``\\r`` as usual) is literal text with
fields in angle brackets, in the manner of SimTools' and FlyPT Mover's output strings::

    text = "A<q_x:0..4095>B<q_y:0..4095>C<q_z:0..4095>D<theta1:0..4095:-3.1416..3.1416>\\n"

- ``<NAME:LO..HI>``: the quantity NAME mapped linearly from its range onto the integers LO..HI
  (n = LO + (v - MIN) / (MAX - MIN) (HI - LO), rounded to the nearest; HI < LO inverts the
  axis); beyond the range it is clamped to LO or HI and counted (``clipped``);
- ``<NAME:LO..HI:MIN..MAX>``: the same with the range MIN..MAX given (SI: m, rad, m/s, rad/s);
- NAME: an actuator's position ``q_x``, ``q_y``, ``q_z``, ``theta1`` .. ``theta3``, its speed
  (``q_x_dot`` ..), or the pose ``x``, ``y``, ``z``, ``roll``, ``pitch``, ``yaw``.  The default
  range of q_x, q_y, q_z is their stroke, of a speed plus and minus its speed limit; the
  rotary angles (continuous: unlimited yaw) and the pose need MIN..MAX;
- ``<state>``, ``<flags>``, ``<seq>``: the set-point datagram's integers as they are;
- digits: ``0000..4095`` (LO written with leading zeros) pads to that many digits; ``0x000..0xFFF``
  writes upper-case hexadecimal padded to HI's digits; otherwise plain decimal;
- ``<<`` is a literal ``<``.

A line is made from every k-th set-point, k = round(serve.rate / serve.text_rate), and written
by a thread of its own: the loop only hands it the datagram it has just sent.  When the port is
slower than the lines (a serial line at 115200 baud carries about 11 kB/s), the line waiting is
replaced by the newer one (``dropped``), never queued.
"""
from __future__ import annotations

import math
import re
import socket
import threading

from ..errors import Pp3rssError
from ..names import ACTUATORS, DOF_NAMES

_FIELD = re.compile(r"<<|<([^<>]*)>")
_INT = r"(-?(?:0x[0-9A-Fa-f]+|\d+))"
_NUM = r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"
_SPEC = re.compile(rf"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?::\s*{_INT}\s*\.\.\s*{_INT}\s*"
                   rf"(?::\s*{_NUM}\s*\.\.\s*{_NUM}\s*)?)?$")
RAW = ("state", "flags", "seq")


def names():
    """The names a field may take."""
    return list(ACTUATORS) + [f"{a}_dot" for a in ACTUATORS] + list(DOF_NAMES) + list(RAW)


class Field:
    """One ``<...>`` of a template: ``render(d)`` the text of a decoded set-point ``d``."""

    def __init__(self, name, key, j, lo, hi, vmin, vmax, width, hexa):
        self.name, self.key, self.j = name, key, j
        self.lo, self.hi, self.vmin, self.vmax = lo, hi, vmin, vmax
        self.width, self.hex = width, hexa

    def value(self, d):
        """(integer, clipped) of the decoded set-point d."""
        if self.key in RAW:
            return int(d[self.key]), False
        v = float(d[self.key][self.j])
        x = self.lo + (v - self.vmin) / (self.vmax - self.vmin) * (self.hi - self.lo)
        a, b = min(self.lo, self.hi), max(self.lo, self.hi)
        n = int(math.floor(x + 0.5)) if math.isfinite(x) else a
        return min(b, max(a, n)), not a <= n <= b

    def format(self, n):
        if self.hex:
            return ("-" if n < 0 else "") + format(abs(n), "X").zfill(self.width)
        return str(n).zfill(self.width) if self.width else str(n)


def parse_template(text, robot, source="serve.text"):
    """The template as a list of literal strings and :class:`Field` (see the module's doc);
    a :class:`Pp3rssError` naming the field for anything else."""
    out, pos = [], 0
    L = robot.params.limits
    for m in _FIELD.finditer(text):
        if m.start() > pos:
            out.append(text[pos:m.start()])
        pos = m.end()
        if m.group(0) == "<<":
            out.append("<")
            continue
        spec = m.group(1)
        where = f"{source}: field <{spec}>"
        s = _SPEC.match(spec)
        if s is None:
            raise Pp3rssError(f"{where}: expected <NAME:LO..HI> or <NAME:LO..HI:MIN..MAX> "
                              f"(e.g. <q_x:0..4095>)")
        name, lo_s, hi_s, mn, mx = s.groups()
        if name not in names():
            raise Pp3rssError(f"{where}: unknown name {name!r} (expected one of "
                              f"{', '.join(names())})")
        if name in RAW:
            if lo_s is not None:
                raise Pp3rssError(f"{where}: <{name}> is written as it is (no range)")
            out.append(Field(name, name, 0, 0, 0, 0.0, 1.0, 0, False))
            continue
        if lo_s is None:
            raise Pp3rssError(f"{where}: give the integer range, e.g. <{name}:0..4095>")
        hexa = lo_s.lower().lstrip("-").startswith("0x")
        if hexa != hi_s.lower().lstrip("-").startswith("0x"):
            raise Pp3rssError(f"{where}: LO and HI must both be hexadecimal (0x..) or both "
                              f"decimal")
        lo, hi = int(lo_s, 0 if hexa else 10), int(hi_s, 0 if hexa else 10)
        if lo == hi:
            raise Pp3rssError(f"{where}: LO and HI must differ")
        digits = lo_s.lstrip("-")
        width = (len(hi_s.lstrip("-")) - 2 if hexa else
                 len(digits) if len(digits) > 1 and digits.startswith("0") else 0)
        if name in ACTUATORS:
            key, j = "q", ACTUATORS.index(name)
        elif name.endswith("_dot"):
            key, j = "q_dot", ACTUATORS.index(name[:-4])
        else:
            key, j = "pose", DOF_NAMES.index(name)
        if mn is not None:
            vmin, vmax = float(mn), float(mx)
        else:
            rec = L.actuator(j) if key != "pose" else None
            if key == "q" and j < 3 and rec is not None and rec["stroke"] is not None:
                vmin, vmax = (float(x) for x in rec["stroke"])
            elif key == "q_dot" and rec is not None and rec["speed"] is not None:
                vmin, vmax = -float(rec["speed"]), float(rec["speed"])
            else:
                raise Pp3rssError(f"{where}: {name} has no stroke to map from: give its range, "
                                  f"e.g. <{name}:{lo_s}..{hi_s}:-3.1416..3.1416>")
        if not (math.isfinite(vmin) and math.isfinite(vmax) and vmin != vmax):
            raise Pp3rssError(f"{where}: MIN..MAX must be finite and differ")
        out.append(Field(name, key, j, lo, hi, vmin, vmax, width, hexa))
    if pos < len(text):
        out.append(text[pos:])
    if not any(isinstance(p, Field) for p in out):
        raise Pp3rssError(f"{source}: the template {text!r} has no field <...>")
    return out


def render(parts, d):
    """(text, clipped fields) of the template ``parts`` for a decoded set-point ``d``."""
    out, clipped = [], 0
    for p in parts:
        if isinstance(p, str):
            out.append(p)
        else:
            n, c = p.value(d)
            clipped += c
            out.append(p.format(n))
    return "".join(out), clipped


def parse_destination(text, option="--text"):
    """("serial", port, baud) of ``serial:PORT:BAUD`` (PORT a device or a pyserial URL such as
    ``loop://``) or ("udp", host, port) of ``udp:HOST:PORT``."""
    s = str(text)
    if s.startswith("serial:"):
        port, sep, baud = s[len("serial:"):].rpartition(":")
        if not sep or not port or not (baud.isascii() and baud.isdigit()) or int(baud) <= 0:
            raise Pp3rssError(f"{option} {text}: expected serial:PORT:BAUD, e.g. "
                              f"serial:/dev/ttyUSB0:115200")
        return "serial", port, int(baud)
    if s.startswith("udp:"):
        from .telemetry import parse_address
        host, port = parse_address(s, option, scheme="udp")
        if port == 0:
            raise Pp3rssError(f"{option} {text}: the receiver's port cannot be 0")
        return "udp", host, port
    raise Pp3rssError(f"{option} {text}: expected serial:PORT:BAUD or udp:HOST:PORT")


class TextOutput:
    """The lines of a template to a destination (:func:`parse_destination`), written by a
    thread; :meth:`offer` hands it a set-point datagram (bytes-like), newest wins."""

    def __init__(self, parts, destination, option="--text"):
        self.parts = parts
        self.kind = destination[0]
        self.port = self.sock = None
        where = f"{option} {destination[0]}:{destination[1]}:{destination[2]}"
        if self.kind == "serial":
            try:
                import serial
            except ImportError:
                raise Pp3rssError(f"{option}: a serial port needs pyserial: "
                                  f"pip install 'pp3rss[serve]'") from None
            try:
                self.port = serial.serial_for_url(destination[1], baudrate=destination[2],
                                                  write_timeout=1.0)
            except (serial.SerialException, ValueError, OSError) as exc:
                raise Pp3rssError(f"{where}: cannot open the serial port ({exc})") from None
        else:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.dest = destination[1:]
        self.n = {"lines": 0, "dropped": 0, "clipped": 0, "errors": 0}
        self.error = None
        self._slot = None
        self._event = threading.Event()
        self._done = False
        self._busy = False
        self.thread = threading.Thread(target=self._run, name="pp3rss-serve-text", daemon=True)
        self.thread.start()

    def offer(self, datagram):
        """The loop's hand-over: a copy of the datagram just sent (the one waiting, if any,
        is dropped)."""
        if self._slot is not None:
            self.n["dropped"] += 1
        self._slot = bytes(datagram)
        self._event.set()

    def _run(self):
        from .protocol import decode_setpoint
        while True:
            self._event.wait()
            self._event.clear()
            data, self._slot = self._slot, None
            self._busy = data is not None
            if data is not None:
                text, clipped = render(self.parts, decode_setpoint(data))
                self.n["clipped"] += clipped
                try:
                    if self.port is not None:
                        self.port.write(text.encode("ascii", "replace"))
                    else:
                        self.sock.sendto(text.encode("ascii", "replace"), self.dest)
                    self.n["lines"] += 1
                except Exception as exc:                   # noqa: BLE001 - counted, said once
                    self.n["errors"] += 1
                    self.error = self.error or str(exc)
                self._busy = False
            if self._done and self._slot is None:
                return

    def wait_idle(self, timeout=5.0):
        """Wait until the line handed over last is written (tests)."""
        import time
        end = time.monotonic() + timeout
        while (self._slot is not None or self._busy) and time.monotonic() < end:
            time.sleep(1e-3)

    def close(self):
        """Write the line waiting, stop the thread, close the port (the port object stays
        readable for a loop:// test until then)."""
        self._done = True
        self._event.set()
        self.thread.join(5.0)
        if self.port is not None:
            self.port.close()
        if self.sock is not None:
            self.sock.close()

    def stats(self):
        return dict(self.n, error=self.error)
