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


def serve_scenario(domain: int, scenario: str, seed: int = 0, duration_s: float = 240.0):
    """A sim server of ``scenario``'s scene on ``domain``, up and publishing: (process, participant, sim/truth
    reader); raises with the server's output when it does not come up."""
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from g1_stack.bridge.dds import TOPIC_SIM_TRUTH, participant

    proc = start_server(domain, "--scenario", scenario, "--seed", str(seed), duration_s=duration_s)
    dp = participant(domain, "lo")
    truth = DataReader(dp, Topic(dp, TOPIC_SIM_TRUTH, idl.SimTruth_))
    try:
        wait_for_truth(truth)
    except TimeoutError:
        proc.kill()
        raise RuntimeError(f"sim server did not start: {proc.communicate()[0][-2000:]}") from None
    return proc, dp, truth


def wait_for_truth(reader, timeout_s: float = 30.0):
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        got = [s for s in reader.take(64) if hasattr(s, "qpos")]  # skip InvalidSample (disposals)
        if got:
            return got[-1]
        time.sleep(0.02)
    raise TimeoutError("the sim server did not come up")


class WireListener:
    """Every LowCmd on a topic as the robot receives it (decoded by the project's codec, CRC checked), with the host
    time it arrived: what the motors are sent, measured on the wire."""

    def __init__(self, dp, topic: str = "rt/lowcmd"):
        import threading

        from g1_stack.bridge.dds import BytesReader

        self.reader = BytesReader(dp, topic, idl.LowCmd_, depth=1024)
        self.got: list = []  # (t_monotonic, LowCmd, crc_ok)
        self.writers: list[int] = []  # the writer of each of got (its instance handle)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        from g1_stack.bridge import codec

        while not self._stop.wait(0.001):
            for data, writer in self.reader.take_with_writers(256):
                cmd, ok = codec.decode_lowcmd_checked(data)
                self.writers.append(writer)
                self.got.append((time.monotonic(), cmd, ok))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)

    def since(self, t: float) -> list:
        return [g for g in list(self.got) if g[0] >= t]

    def first_damping_after(self, t: float):
        """Host time of the first command after ``t`` whose 29 motors all have kp 0 (damping), or None."""
        for tg, cmd, _ in self.since(t):
            if cmd.motor_cmd.kp[:29].max() == 0.0:
                return tg
        return None

    def assert_safe(self, kp_cap, kd_cap, max_rate_rad_s: float = 12.0) -> int:
        """Over everything received: every field finite, gains within the caps, the spare slots empty, and no
        target step beyond the rate limit between two commands of the same writer; returns how many were checked."""
        last: dict[int, tuple] = {}
        for (t, cmd, ok), writer in zip(list(self.got), list(self.writers)):
            m = cmd.motor_cmd
            fields = np.stack([m.q, m.dq, m.tau, m.kp, m.kd])
            assert ok and np.isfinite(fields).all(), f"a non-finite or CRC-invalid command on the wire at {t}"
            assert np.all(m.kp[:29] <= kp_cap + 1e-3) and np.all(m.kd[:29] <= kd_cap + 1e-3), "gain over its cap"
            assert not fields[:, 30:].any(), "a spare slot carried a value"
            prev = last.get(writer)
            if prev is not None and m.kp[:29].max() > 0 and prev[1].motor_cmd.kp[:29].max() > 0:
                dt = max(t - prev[0], 0.002)
                step = np.abs(m.q[:29] - prev[1].motor_cmd.q[:29]).max()
                assert step <= max_rate_rad_s * (dt + 0.02) + 1e-3, f"target jumped {step:.3f} rad in {dt:.3f} s"
            last[writer] = (t, cmd)
        return len(self.got)
