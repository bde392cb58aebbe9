"""Shared pieces of the DDS tests: a sim server subprocess on a private domain, and a client
in Unitree's style (cyclonedds' own serialiser, Unitree's IDL, CRC from Unitree's pack format)."""

from __future__ import annotations

import os
import struct
import subprocess
import sys
import time

import numpy as np

from g1_stack.bridge import idl

HG_LOWCMD_FMT = "<2B2x" + "B3x5fI" * 35 + "5I"
HG_LOWSTATE_FMT = "<2I2B2xI" + "13fh2x" + "B3x4f2hf7I" * 35 + "40B5I"


def crc_bitwise(words) -> int:
    """Unitree's crc32 as its C code states it: MSB first, poly 0x04C11DB7, init all ones."""
    crc = 0xFFFFFFFF
    for w in words:
        w = int(w)
        for b in range(32):
            bit = (w >> (31 - b)) & 1
            top = crc >> 31
            crc = (crc << 1) & 0xFFFFFFFF
            if top ^ bit:
                crc ^= 0x04C11DB7
    return crc


def unitree_pack_cmd(c: idl.LowCmd_) -> bytes:
    vals = [c.mode_pr, c.mode_machine]
    for m in c.motor_cmd:
        vals += [m.mode, m.q, m.dq, m.tau, m.kp, m.kd, m.reserve]
    return struct.pack(HG_LOWCMD_FMT, *vals, *c.reserve, c.crc)


def unitree_pack_state(s: idl.LowState_) -> bytes:
    i = s.imu_state
    vals = [*s.version, s.mode_pr, s.mode_machine, s.tick, *i.quaternion, *i.gyroscope, *i.accelerometer, *i.rpy,
            i.temperature]
    for m in s.motor_state:
        vals += [m.mode, m.q, m.dq, m.ddq, m.tau_est, *m.temperature, m.vol, *m.sensor, m.motorstate, *m.reserve]
    return struct.pack(HG_LOWSTATE_FMT, *vals, *s.wireless_remote, *s.reserve, s.crc)


def unitree_crc(msg) -> int:
    packed = unitree_pack_cmd(msg) if isinstance(msg, idl.LowCmd_) else unitree_pack_state(msg)
    return crc_bitwise(np.frombuffer(packed, dtype="<u4")[:-1])


def private_domain() -> int:
    return 20 + os.getpid() % 200


def start_server(domain: int, *extra: str, duration_s: float = 240.0) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "g1_stack.cli", "sim-server", "--domain", str(domain), "--iface", "lo",
           "--duration", str(duration_s), "--quiet", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def wait_for_truth(reader, timeout_s: float = 30.0):
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        got = [s for s in reader.take(64) if hasattr(s, "qpos")]  # skip InvalidSample (disposals)
        if got:
            return got[-1]
        time.sleep(0.02)
    raise TimeoutError("the sim server did not come up")
