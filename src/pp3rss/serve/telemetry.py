"""Telemetry that cannot hurt the rig: every packet validated before the loop may use it.

Two sources with one interface (:meth:`poll` once per tick, then :attr:`sample`, :attr:`t_valid`,
:attr:`refused_new`, :meth:`counts`):

- :class:`OutSimInput`: Live for Speed's OutSim packets on a UDP port, decoded by the reader of
  ``pp3rss record`` (:func:`pp3rss.cueing.telemetry.parse_outsim`: size, header, finite fields)
  and converted to the vehicle frame (:func:`~pp3rss.cueing.telemetry.to_body`);
- :class:`ReplayInput`: a vehicle motion file streamed in real time (demos, tests).

Each packet, in order: **refused** (counted, bit 2 of the next set-point, never used) when
malformed (wrong size or header, a non-finite field) or implausible (a specific-force
component beyond ``serve.max_f``, an angular rate beyond ``serve.max_omega``, |pitch| or
|roll| beyond pi); then **dropped** (counted, not a refusal) when its time (OutSim's Time [ms],
else its bytes for a packet without a time) repeats the newest accepted one (a duplicate) or
is older (out of order).  A sender whose times run behind, increasing, for ``serve.resync`` s
has restarted: its clock is taken (``resyncs``).  Of a burst only the newest valid packet is
used (the loop takes the newest telemetry, not a queue).

Arrival times: the loop waits for its next tick in :meth:`OutSimInput.wait`, which reads each
datagram as it arrives and stamps it with the loop's clock (the datagrams that arrive during the
loop's last spin before the tick are read, and stamped, by the tick's :meth:`poll`);
:attr:`arrival` is the stamp of the newest valid packet and :attr:`unused` says that no set-point
has used it yet (the loop's latency from a packet's arrival to the first set-point that uses it).
A replayed row arrives at its own time (the replay's start plus its time in the file).
"""
from __future__ import annotations

import math
import select
import socket
import time

import numpy as np

from ..cueing.telemetry import TelemetryError, parse_outsim, to_body
from ..errors import Pp3rssError

#: at most this many datagrams are read per tick (a flood cannot stall the loop)
MAX_PER_TICK = 512


def parse_address(text, option, default_host="127.0.0.1", scheme=None):
    """(host, port) of ``HOST:PORT`` (``scheme:HOST:PORT`` when ``scheme`` is given); a
    :class:`Pp3rssError` naming the option otherwise.  Port 0 (any free port) is allowed."""
    s = str(text)
    if scheme is not None:
        prefix = scheme + ":"
        if not s.startswith(prefix):
            raise Pp3rssError(f"{option} {text}: expected {scheme}:HOST:PORT")
        s = s[len(prefix):]
    host, sep, port = s.rpartition(":")
    if not sep or not (port.isascii() and port.isdigit()) or not 0 <= int(port) <= 65535:
        raise Pp3rssError(f"{option} {text}: expected {scheme + ':' if scheme else ''}HOST:PORT "
                          f"with a port number 0..65535")
    host = host.strip("[]") or default_host
    try:
        socket.getaddrinfo(host, int(port), socket.AF_INET, socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise Pp3rssError(f"{option} {text}: unknown host {host!r} ({exc})") from None
    return host, int(port)


def udp_listener(host, port, option):
    """A non-blocking UDP socket bound to host:port; a clear error when it cannot be."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, int(port)))
    except OSError as exc:
        sock.close()
        raise Pp3rssError(f"{option} {host}:{port}: cannot listen on UDP "
                          f"({exc.strerror or exc})") from None
    sock.setblocking(False)
    return sock


class _Validator:
    """Plausibility, time order, duplicates and the counters shared by the sources."""

    def __init__(self, cfg):
        self.max_f = float(cfg["max_f"])
        self.max_omega = float(cfg["max_omega"])
        self.resync = float(cfg["resync"])
        self.sample = None                  # (f (3,), omega (3,)) of the newest valid packet
        self.t_valid = None                 # arrival [s, loop clock] of the newest valid packet
        self.arrival = None                 # the same, for the latency
        self.unused = False                 # no set-point has used the newest valid packet yet
        self.t_refused = None               # arrival of the newest refused packet
        self.refused_new = 0                # refusals since the previous poll
        self._last_key = None               # time [ms] (or bytes) of the newest accepted
        self._behind = None                 # (first arrival, last key) of packets behind it
        self.n = dict(received=0, accepted=0, malformed=0, implausible=0, duplicates=0,
                      out_of_order=0, resyncs=0)
        self.reasons = {}

    def refuse(self, kind, why, now):
        self.n[kind] += 1
        self.refused_new += 1
        self.t_refused = now
        if len(self.reasons) < 20:
            self.reasons[why] = self.reasons.get(why, 0) + 1

    def plausible(self, f, w, angles=()):
        """'' when plausible, else the reason."""
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(w))):
            return "a non-finite value"
        if np.any(np.abs(f) > self.max_f):
            return f"specific force beyond serve.max_f = {self.max_f:g} m/s^2"
        if np.any(np.abs(w) > self.max_omega):
            return f"angular velocity beyond serve.max_omega = {self.max_omega:g} rad/s"
        for a in angles:
            if not abs(a) <= math.pi:
                return "pitch or roll beyond pi"
        return ""

    def order(self, key, now):
        """True to accept a packet of time key [ms] (or None: no time); counts the drops."""
        last = self._last_key
        if key is None or last is None or key > last:
            self._behind = None
            return True
        if key == last:
            self.n["duplicates"] += 1
            return False
        # behind the newest accepted: out of order, unless the sender has restarted
        if self._behind is None or key <= self._behind[1]:
            self._behind = (now, key)
        else:
            self._behind = (self._behind[0], key)
            if now - self._behind[0] >= self.resync:
                self.n["resyncs"] += 1
                self._behind = None
                return True
        self.n["out_of_order"] += 1
        return False

    def accept(self, key, f, w, now):
        self._last_key = key
        self.sample = (f, w)
        self.t_valid = now
        self.arrival = now
        self.unused = True
        self.n["accepted"] += 1

    def counts(self):
        out = dict(self.n)
        out["refused"] = out["malformed"] + out["implausible"]
        out["reasons"] = dict(self.reasons)
        return out


class OutSimInput(_Validator):
    """OutSim packets on UDP host:port (``opts``, ``frame`` as ``pp3rss record``)."""

    def __init__(self, host, port, cfg, opts=0, frame="world", option="--telemetry"):
        super().__init__(cfg)
        self.opts, self.frame = int(opts), frame
        self.sock = udp_listener(host, port, option)
        self.address = self.sock.getsockname()
        self._last_bytes = None
        self._pending = []                  # (datagram, arrival) read, not yet validated

    def receive(self, now):
        """Read the datagrams waiting on the socket (up to :data:`MAX_PER_TICK` held), each
        stamped with ``now`` [s, the loop's clock], for the next :meth:`poll`."""
        pend = self._pending
        while len(pend) < MAX_PER_TICK:
            try:
                data = self.sock.recv(2048)
            except (BlockingIOError, InterruptedError, OSError):
                return
            pend.append((data, now))

    def wait(self, timeout, now):
        """Sleep for ``timeout`` [s], reading (:meth:`receive`) each datagram as it arrives,
        stamped with ``now()`` (the loop's clock [s])."""
        end = time.perf_counter() + timeout
        while True:
            rem = end - time.perf_counter()
            if rem <= 0:
                return
            if len(self._pending) >= MAX_PER_TICK:
                time.sleep(rem)              # a flood: the rest waits in the socket's buffer
                return
            try:
                ready = select.select([self.sock], [], [], rem)[0]
            except (OSError, ValueError):
                time.sleep(max(0.0, end - time.perf_counter()))
                return
            if ready:
                self.receive(now())

    def poll(self, now):
        """Validate the datagrams read since the previous poll and those pending now (at most
        :data:`MAX_PER_TICK`); the newest valid one becomes :attr:`sample`.  now : the loop's
        clock [s]."""
        self.refused_new = 0
        newest = None
        self.receive(now)
        pend, self._pending = self._pending, []
        for data, now in pend:
            self.n["received"] += 1
            try:
                p = parse_outsim(data, self.opts)
            except TelemetryError as exc:
                self.refuse("malformed", str(exc), now)
                continue
            except Exception as exc:                       # noqa: BLE001 - never crash on a packet
                self.refuse("malformed", f"undecodable packet ({type(exc).__name__})", now)
                continue
            with np.errstate(all="ignore"):
                f, w = to_body(p["heading"], p["pitch"], p["roll"], p["accel"], p["angvel"],
                               frame=self.frame)
            why = self.plausible(f, w, (p["pitch"], p["roll"]))
            if why:
                self.refuse("implausible", why, now)
                continue
            key = p["time_ms"]
            if key is None:
                if data == self._last_bytes:
                    self.n["duplicates"] += 1
                    continue
                self._last_bytes = bytes(data)
            if not self.order(key, now):
                continue
            newest = (key, f, w)
            self.accept(key, f, w, now)
        return newest is not None

    def close(self):
        self.sock.close()


class ReplayInput(_Validator):
    """A :class:`~pp3rss.cueing.vehicle.VehicleMotion` streamed in real time: at loop time
    ``now`` the newest sample with ``t - t[0] <= now - start``; silent after its end."""

    def __init__(self, vehicle, cfg, start=0.0):
        super().__init__(cfg)
        self.v = vehicle
        self.t = np.asarray(vehicle.t, float) - float(vehicle.t[0])
        self.start = float(start)
        self.k = -1
        self.address = None

    def poll(self, now):
        self.refused_new = 0
        k = int(np.searchsorted(self.t, now - self.start, side="right")) - 1
        fresh = False
        for j in range(max(self.k + 1, k), k + 1):       # the newest only (a skipped tick)
            self.n["received"] += 1
            f, w = self.v.f[j], self.v.omega[j]
            why = self.plausible(f, w)
            if why:
                self.refuse("implausible", f"row {j + 1}: {why}", now)
                continue
            self.accept(float(self.t[j]), np.array(f, float), np.array(w, float), now)
            fresh = True
            self.arrival = self.start + float(self.t[j])     # the row's own time
        self.k = max(self.k, k)
        return fresh

    def wait(self, timeout, now):
        time.sleep(timeout)

    @property
    def finished(self):
        return self.k >= self.t.size - 1

    def close(self):
        pass
