"""Byte layouts of ``unitree_hg`` LowCmd_/LowState_: CDR (what DDS carries) and the packed C
struct (what Unitree's CRC runs over), both computed from one field list, and vectorised
encode/decode between those bytes and the stack's struct-of-arrays ``LowCmd``/``LowState``.

Why not cyclonedds' own (de)serialiser: it walks 35 nested Python objects per message and
costs about 0.35 ms per LowState here; at 500 Hz in both directions that is a third of the
control period. These codecs gather/scatter precomputed byte offsets with numpy. They are
checked against cyclonedds' serialiser and Unitree's CRC pack formats in tests/test_bridge_wire.py.

Layout rules (no 8-byte members in these types, so XCDR1 and XCDR2 agree):
- CDR: each primitive aligned to its size, relative to the start of the body; structs add
  no padding of their own.
- C (Unitree's ``struct.pack`` formats): each struct aligned to its largest member, and its
  size rounded up to that alignment.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import numpy as np

from models.g1.messages import LowCmd, LowState

# (name, dtype, element shape) or (name, [sub-fields], count)
MOTOR_CMD = [("mode", "u1", ()), ("q", "f4", ()), ("dq", "f4", ()), ("tau", "f4", ()), ("kp", "f4", ()),
             ("kd", "f4", ()), ("reserve", "u4", ())]
LOW_CMD = [("mode_pr", "u1", ()), ("mode_machine", "u1", ()), ("motor_cmd", MOTOR_CMD, 35),
           ("reserve", "u4", (4,)), ("crc", "u4", ())]
IMU_STATE = [("quaternion", "f4", (4,)), ("gyroscope", "f4", (3,)), ("accelerometer", "f4", (3,)),
             ("rpy", "f4", (3,)), ("temperature", "i2", ())]
MOTOR_STATE = [("mode", "u1", ()), ("q", "f4", ()), ("dq", "f4", ()), ("ddq", "f4", ()), ("tau_est", "f4", ()),
               ("temperature", "i2", (2,)), ("vol", "f4", ()), ("sensor", "u4", (2,)), ("motorstate", "u4", ()),
               ("reserve", "u4", (4,))]
LOW_STATE = [("version", "u4", (2,)), ("mode_pr", "u1", ()), ("mode_machine", "u1", ()), ("tick", "u4", ()),
             ("imu_state", IMU_STATE, None), ("motor_state", MOTOR_STATE, 35), ("wireless_remote", "u1", (40,)),
             ("reserve", "u4", (4,)), ("crc", "u4", ())]

# unitree_go SportModeState_ (rt/odommodestate)
TIME_SPEC = [("sec", "i4", ()), ("nanosec", "u4", ())]
GO_IMU_STATE = [("quaternion", "f4", (4,)), ("gyroscope", "f4", (3,)), ("accelerometer", "f4", (3,)),
                ("rpy", "f4", (3,)), ("temperature", "u1", ())]
PATH_POINT = [(n, "f4", ()) for n in ("t_from_start", "x", "y", "yaw", "vx", "vy", "vyaw")]
SPORT_MODE_STATE = [("stamp", TIME_SPEC, None), ("error_code", "u4", ()), ("imu_state", GO_IMU_STATE, None),
                    ("mode", "u1", ()), ("progress", "f4", ()), ("gait_type", "u1", ()),
                    ("foot_raise_height", "f4", ()), ("position", "f4", (3,)), ("body_height", "f4", ()),
                    ("velocity", "f4", (3,)), ("yaw_speed", "f4", ()), ("range_obstacle", "f4", (4,)),
                    ("foot_force", "i2", (4,)), ("foot_position_body", "f4", (12,)),
                    ("foot_speed_body", "f4", (12,)), ("path_point", PATH_POINT, 10)]

CDR_LE = b"\x00\x01\x00\x00"  # encapsulation header: XCDR1, little endian
CDR_ACCEPTED = (b"\x00\x01", b"\x00\x07", b"\x00\x09")  # XCDR1 LE, XCDR2 LE (final/delimited): same layout here


class WireError(ValueError):
    """Bytes that are not a valid message of the expected type."""


def _align(off: int, a: int) -> int:
    return (off + a - 1) // a * a


def _max_align(spec) -> int:
    return max(np.dtype(t).itemsize if isinstance(t, str) else _max_align(t) for _, t, _ in spec)


def _layout(spec, c_rules: bool, off: int, prefix: str, out: dict) -> int:
    """Walk ``spec`` from byte ``off``; fill ``out[path] = (dtype, offsets)`` with each scalar's
    byte offset, shaped (count..., *element shape). Returns the end offset."""
    for name, t, shape in spec:
        path = prefix + name
        if isinstance(t, str):
            dt = np.dtype("<" + t)
            off = _align(off, dt.itemsize)
            n = int(np.prod(shape)) if shape else 1
            out[path] = (dt, (off + dt.itemsize * np.arange(n)).reshape(shape))
            off += n * dt.itemsize
        else:
            count = shape
            a = _max_align(t)
            elems = []
            for _ in range(1 if count is None else count):
                if c_rules:
                    off = _align(off, a)
                sub: dict = {}
                off = _layout(t, c_rules, off, "", sub)
                if c_rules:
                    off = _align(off, a)
                elems.append(sub)
            for k in elems[0]:
                dt = elems[0][k][0]
                offs = np.stack([e[k][1] for e in elems])
                out[f"{path}.{k}"] = (dt, offs[0] if count is None else offs)
    return off


@dataclass
class Layout:
    size: int
    fields: dict  # path -> (dtype, flat byte index array, shape)

    @classmethod
    def of(cls, spec, c_rules: bool) -> "Layout":
        raw: dict = {}
        size = _layout(spec, c_rules, 0, "", raw)
        if c_rules:
            size = _align(size, _max_align(spec))
        fields = {}
        for path, (dt, offs) in raw.items():
            idx = (offs.reshape(-1)[:, None] + np.arange(dt.itemsize)).reshape(-1)
            fields[path] = (dt, idx, offs.shape)
        return cls(size, fields)

    def __post_init__(self):
        # (parents, leaf, dtype, byte index, shape) per field, the path split once
        self._steps = [(tuple(p.split(".")[:-1]), p.split(".")[-1], dt, idx, shape)
                       for p, (dt, idx, shape) in self.fields.items()]

    def pack(self, msg) -> np.ndarray:
        buf = np.zeros(self.size, dtype=np.uint8)
        for parents, leaf, dt, idx, _ in self._steps:
            buf[idx] = np.ascontiguousarray(getattr(_walk(msg, parents), leaf), dtype=dt).reshape(-1).view(np.uint8)
        return buf

    def unpack_into(self, buf: np.ndarray, msg) -> None:
        for parents, leaf, dt, idx, shape in self._steps:
            _set(_walk(msg, parents), leaf, buf[idx].view(dt).reshape(shape))


def _walk(msg, parents: tuple):
    for p in parents:
        msg = getattr(msg, p)
    return msg


def _set(msg, leaf: str, val: np.ndarray) -> None:
    cur = getattr(msg, leaf)
    if isinstance(cur, np.ndarray):
        cur[...] = val
    else:
        setattr(msg, leaf, val.item())


CMD_CDR, CMD_C = Layout.of(LOW_CMD, c_rules=False), Layout.of(LOW_CMD, c_rules=True)
STATE_CDR, STATE_C = Layout.of(LOW_STATE, c_rules=False), Layout.of(LOW_STATE, c_rules=True)
ODOM_CDR = Layout.of(SPORT_MODE_STATE, c_rules=False)
assert CMD_C.size == 1004 and STATE_C.size == 2092, (CMD_C.size, STATE_C.size)

# -- Unitree's CRC ----------------------------------------------------------------------------

_REV8 = np.array([int(f"{i:08b}"[::-1], 2) for i in range(256)], dtype=np.uint8)


def crc32_words(words: np.ndarray) -> int:
    """Unitree's crc32 over uint32 words: polynomial 0x04C11DB7, init 0xFFFFFFFF, each word fed
    MSB first, no reflection, no final xor (CRC-32/MPEG-2 of the words written big-endian).

    Computed with zlib's reflected CRC-32 on bit-reversed bytes: with an all-ones initial
    value, reflecting input and register turns one into the other; zlib's final xor is undone
    and the register bit-reversed back.
    """
    be = np.ascontiguousarray(words, dtype=">u4").view(np.uint8)
    r = zlib.crc32(_REV8[be].tobytes()) ^ 0xFFFFFFFF
    return int(f"{r:032b}"[::-1], 2)


def _crc_of(layout: Layout, msg) -> int:
    buf = layout.pack(msg)
    return crc32_words(buf[:-4].view("<u4"))  # all words but the crc itself


@dataclass
class Wire:
    """One message type on the wire: its CDR and C layouts and the byte map between them.

    Both layouts hold the same fields in the same order, so the C struct's bytes are one
    gather from the CDR body's (padding stays zero). The CRC of a received message is then
    computed straight from its wire bytes, and an outgoing one is packed once, into the C
    struct, and scattered from there into CDR, instead of being packed twice.
    """

    cdr: Layout
    c: Layout

    def __post_init__(self):
        paths = list(self.cdr.fields)
        self.cdr_idx = np.concatenate([self.cdr.fields[p][1] for p in paths])
        self.c_idx = np.concatenate([self.c.fields[p][1] for p in paths])
        self.crc_c = self.c.fields["crc"][1]
        assert self.crc_c[-1] == self.c.size - 1, "crc must be the C struct's last word"

    def crc_of_body(self, body: np.ndarray) -> int:
        """Unitree's CRC of a message given as its CDR body (the bytes after the header)."""
        buf = np.zeros(self.c.size, dtype=np.uint8)
        buf[self.c_idx] = body[self.cdr_idx]
        return crc32_words(buf[:-4].view("<u4"))

    def encode_with_crc(self, msg) -> bytes:
        """Set ``msg.crc`` to Unitree's CRC and return the CDR bytes, packing the fields once."""
        buf = self.c.pack(msg)
        crc = crc32_words(buf[:-4].view("<u4"))
        msg.crc = crc
        buf[self.crc_c] = np.array([crc], dtype="<u4").view(np.uint8)
        body = np.zeros(self.cdr.size, dtype=np.uint8)
        body[self.cdr_idx] = buf[self.c_idx]
        return CDR_LE + body.tobytes()


def lowcmd_crc(cmd: LowCmd) -> int:
    return _crc_of(CMD_C, cmd)


def lowstate_crc(state: LowState) -> int:
    return _crc_of(STATE_C, state)


# -- CDR encode / decode ---------------------------------------------------------------------


CMD_WIRE, STATE_WIRE = Wire(CMD_CDR, CMD_C), Wire(STATE_CDR, STATE_C)


def encode_lowcmd(cmd: LowCmd) -> bytes:
    return CDR_LE + CMD_CDR.pack(cmd).tobytes()


def encode_lowstate(state: LowState) -> bytes:
    return CDR_LE + STATE_CDR.pack(state).tobytes()


def _body(data: bytes, layout: Layout, what: str) -> np.ndarray:
    if len(data) != 4 + layout.size:  # the message has no sequences: one exact size
        raise WireError(f"{what}: {len(data)} bytes, expected {4 + layout.size}")
    if bytes(data[:2]) not in CDR_ACCEPTED:
        raise WireError(f"{what}: unsupported CDR encapsulation {bytes(data[:2]).hex()} (little-endian XCDR expected)")
    return np.frombuffer(data, dtype=np.uint8, count=layout.size, offset=4)


def decode_lowcmd(data: bytes) -> LowCmd:
    cmd = LowCmd()
    CMD_CDR.unpack_into(_body(data, CMD_CDR, "LowCmd_"), cmd)
    return cmd


def decode_lowstate(data: bytes) -> LowState:
    st = LowState()
    STATE_CDR.unpack_into(_body(data, STATE_CDR, "LowState_"), st)
    return st


def encode_lowcmd_with_crc(cmd: LowCmd) -> bytes:
    """``cmd.crc = lowcmd_crc(cmd)``, then ``encode_lowcmd(cmd)``, in one pack."""
    return CMD_WIRE.encode_with_crc(cmd)


def encode_lowstate_with_crc(state: LowState) -> bytes:
    """``state.crc = lowstate_crc(state)``, then ``encode_lowstate(state)``, in one pack."""
    return STATE_WIRE.encode_with_crc(state)


def decode_lowcmd_checked(data: bytes) -> tuple[LowCmd, bool]:
    """The LowCmd and whether its CRC is right (computed from the wire bytes, no repack)."""
    body = _body(data, CMD_CDR, "LowCmd_")
    cmd = LowCmd()
    CMD_CDR.unpack_into(body, cmd)
    return cmd, cmd.crc == CMD_WIRE.crc_of_body(body)


def decode_lowstate_checked(data: bytes) -> tuple[LowState, bool]:
    """The LowState and whether its CRC is right (computed from the wire bytes, no repack)."""
    body = _body(data, STATE_CDR, "LowState_")
    st = LowState()
    STATE_CDR.unpack_into(body, st)
    return st, st.crc == STATE_WIRE.crc_of_body(body)


def encode_sim_truth(time_s: float, qpos: np.ndarray, qvel: np.ndarray, counters) -> bytes:
    """``idl.SimTruth_`` as CDR (XCDR1, little endian; its float64 members 8-aligned from the body's start): the time,
    the two sequences (length, padding, values), then its five uint32 counters. Byte for byte what cyclonedds'
    serialiser gives, at a tenth of its cost."""
    return (CDR_LE + struct.pack("<dI4x", time_s, len(qpos)) + np.ascontiguousarray(qpos, "<f8").tobytes()
            + struct.pack("<I4x", len(qvel)) + np.ascontiguousarray(qvel, "<f8").tobytes()
            + struct.pack("<5I", *counters))


class OdometryEncoder:
    """``SportModeState_`` (the robot's odometry topic) as CDR: the fields the sim server fills (stamp, IMU, mode,
    position, body height, velocity, yaw speed; the rest zero) written into a zeroed body at their offsets (each a
    contiguous run of bytes in CDR), a few microseconds where building and packing the message takes about fifty."""

    FIELDS = ("stamp.sec", "stamp.nanosec", "imu_state.quaternion", "imu_state.gyroscope", "imu_state.accelerometer",
              "imu_state.rpy", "mode", "position", "body_height", "velocity", "yaw_speed")

    def __init__(self) -> None:
        self._body = bytearray(ODOM_CDR.size)
        self._at = {}
        for f in self.FIELDS:
            dt, idx, _ = ODOM_CDR.fields[f]
            assert np.array_equal(idx, idx[0] + np.arange(idx.size)), f  # contiguous
            self._at[f] = (dt, int(idx[0]), int(idx.size))

    def _put(self, field: str, value) -> None:
        dt, off, n = self._at[field]
        self._body[off:off + n] = np.asarray(value, dt).tobytes()

    def encode(self, t_s: float, position, velocity, yaw_speed: float, imu, mode: int = 1) -> bytes:
        sec = int(t_s)
        for f, v in (("stamp.sec", sec), ("stamp.nanosec", int((t_s - sec) * 1e9)), ("imu_state.quaternion", imu.quaternion),
                     ("imu_state.gyroscope", imu.gyroscope), ("imu_state.accelerometer", imu.accelerometer),
                     ("imu_state.rpy", imu.rpy), ("mode", mode), ("position", position), ("body_height", position[2]),
                     ("velocity", velocity), ("yaw_speed", yaw_speed)):
            self._put(f, v)
        return CDR_LE + bytes(self._body)
