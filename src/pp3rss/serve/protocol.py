"""The datagrams of the live loop (robot-model.md, "Live loop"): little-endian, CRC-32 (zlib).

Set-point datagram, one per control tick, :data:`SETPOINT_SIZE` = 268 bytes:

    offset  field    type          meaning
    0       magic    4 bytes       ASCII ``PP3S``
    4       version  uint16        1
    6       state    uint16        0 parked, 1 starting, 2 running, 3 fading, 4 stopping, 5 e-stop
    8       flags    uint32        bit 0 the safety layer changed this set-point; bit 1 telemetry
                                   stale; bit 2 a telemetry packet was refused since the previous
                                   tick; bit 3 this tick was sent late (more than one period
                                   after its time)
    12      seq      uint32        +1 per datagram, from 0
    16      t        float64       s, the tick's time on a monotonic clock from the start of serve
    24      q        6 x float64   q_x, q_y, q_z [m], theta1..3 [rad] (continuous)
    72      q_dot    6 x float64   their rates
    120     q_ddot   6 x float64   their accelerations
    168     Q        6 x float64   feed-forward F_x, F_y, F_z [N], tau1..3 [N m]
    216     pose     6 x float64   x, y, z, roll, pitch, yaw of M (yaw continuous)
    264     crc      uint32        zlib.crc32 of bytes 0..263

Control datagram (to serve's control port), :data:`CONTROL_SIZE` = 12 bytes: ``PP3C``, uint16
version 1, uint16 command (1 start, 2 stop, 3 e-stop), uint32 CRC-32 of bytes 0..7.  Anything
else is refused (:class:`ProtocolError`).
"""
from __future__ import annotations

import struct
import zlib

import numpy as np

from ..errors import Pp3rssError

MAGIC_SETPOINT = b"PP3S"
MAGIC_CONTROL = b"PP3C"
VERSION = 1
SETPOINT_SIZE = 268
CONTROL_SIZE = 12

#: the states, by their number in the datagram
STATES = ("parked", "starting", "running", "fading", "stopping", "e-stop")
PARKED, STARTING, RUNNING, FADING, STOPPING, ESTOP = range(6)
#: control commands
START, STOP, ESTOP_COMMAND = 1, 2, 3
COMMANDS = {START: "start", STOP: "stop", ESTOP_COMMAND: "e-stop"}

#: flag bits
FLAG_LIMITED, FLAG_STALE, FLAG_REFUSED, FLAG_LATE = 1, 2, 4, 8

_HEAD = struct.Struct("<4sHHIId")               # magic, version, state, flags, seq, t: 24 B
_BODY = struct.Struct("<30d")                   # q, q_dot, q_ddot, Q, pose: 240 B
_CRC = struct.Struct("<I")
_CONTROL = struct.Struct("<4sHH")


class ProtocolError(Pp3rssError):
    """A datagram that does not follow the contract (size, magic, version, CRC, field)."""


def encode_setpoint(state, flags, seq, t, q, q_dot, q_ddot, Q, pose, out=None):
    """The 268-byte set-point datagram (bytes; into the bytearray ``out`` when given)."""
    buf = bytearray(SETPOINT_SIZE) if out is None else out
    _HEAD.pack_into(buf, 0, MAGIC_SETPOINT, VERSION, int(state), int(flags) & 0xFFFFFFFF,
                    int(seq) & 0xFFFFFFFF, float(t))
    _BODY.pack_into(buf, 24, *q, *q_dot, *q_ddot, *Q, *pose)
    _CRC.pack_into(buf, 264, zlib.crc32(memoryview(buf)[:264]))
    return buf if out is not None else bytes(buf)


def decode_setpoint(data):
    """dict of the fields of a set-point datagram (state, flags, seq, t, and q, q_dot, q_ddot,
    Q, pose as (6,) arrays); :class:`ProtocolError` for a wrong size, magic, version or CRC."""
    if len(data) != SETPOINT_SIZE:
        raise ProtocolError(f"set-point datagram of {len(data)} bytes, expected {SETPOINT_SIZE}")
    magic, version, state, flags, seq, t = _HEAD.unpack_from(data, 0)
    if magic != MAGIC_SETPOINT:
        raise ProtocolError(f"set-point datagram magic {magic!r}, expected {MAGIC_SETPOINT!r}")
    if version != VERSION:
        raise ProtocolError(f"set-point datagram version {version}, expected {VERSION}")
    crc = _CRC.unpack_from(data, 264)[0]
    if crc != zlib.crc32(bytes(data[:264])):
        raise ProtocolError("set-point datagram CRC mismatch")
    if state >= len(STATES):
        raise ProtocolError(f"set-point datagram state {state}, expected 0..5")
    v = np.array(_BODY.unpack_from(data, 24)).reshape(5, 6)
    return {"state": state, "flags": flags, "seq": seq, "t": t, "q": v[0], "q_dot": v[1],
            "q_ddot": v[2], "Q": v[3], "pose": v[4]}


def encode_control(command):
    """The 12-byte control datagram of ``command`` (1 start, 2 stop, 3 e-stop, or its name)."""
    if isinstance(command, str):
        names = {v: k for k, v in COMMANDS.items()}
        if command not in names:
            raise ProtocolError(f"unknown control command {command!r} (start, stop, e-stop)")
        command = names[command]
    head = _CONTROL.pack(MAGIC_CONTROL, VERSION, int(command))
    return head + _CRC.pack(zlib.crc32(head))


def decode_control(data):
    """The command (1, 2 or 3) of a control datagram; :class:`ProtocolError` for anything
    else (size, magic, version, CRC, unknown command)."""
    if len(data) != CONTROL_SIZE:
        raise ProtocolError(f"control datagram of {len(data)} bytes, expected {CONTROL_SIZE}")
    magic, version, command = _CONTROL.unpack_from(data, 0)
    if magic != MAGIC_CONTROL:
        raise ProtocolError(f"control datagram magic {magic!r}, expected {MAGIC_CONTROL!r}")
    if version != VERSION:
        raise ProtocolError(f"control datagram version {version}, expected {VERSION}")
    if _CRC.unpack_from(data, 8)[0] != zlib.crc32(bytes(data[:8])):
        raise ProtocolError("control datagram CRC mismatch")
    if command not in COMMANDS:
        raise ProtocolError(f"control datagram command {command}, expected 1, 2 or 3")
    return command
