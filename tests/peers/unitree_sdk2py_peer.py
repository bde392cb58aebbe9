"""A G1 client and a G1 'robot' written with Unitree's own Python SDK (PyPI unitree-sdk2 1.0.1 on
cyclonedds 0.10.2, the DDS the robot speaks), run by a Python 3.10 interpreter in its own venv. The
stack's tests start it against `g1-stack sim-server` (role ``client``) or drive it with the stack's
DDS backend (role ``robot``); it prints one JSON line of what it measured and exits.

Only Unitree's IDL, channel, RPC and CRC classes are used (the wheel's package __init__ imports a
module it lacks, so the subpackages are loaded without it)."""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import sys
import threading
import time
import types
from pathlib import Path

import cyclonedds

_pkg_dir = Path(cyclonedds.__file__).parent.parent / "unitree_sdk2py"
_pkg = types.ModuleType("unitree_sdk2py")
_pkg.__path__ = [str(_pkg_dir)]
sys.modules["unitree_sdk2py"] = _pkg

from unitree_sdk2py.core.channel import ChannelFactoryInitialize, ChannelPublisher, ChannelSubscriber  # noqa: E402
from unitree_sdk2py.idl.default import unitree_hg_msg_dds__LowCmd_, unitree_hg_msg_dds__LowState_  # noqa: E402
from unitree_sdk2py.idl.unitree_go.msg.dds_ import SportModeState_  # noqa: E402
from unitree_sdk2py.idl.unitree_hg.msg.dds_ import LowCmd_, LowState_  # noqa: E402
from unitree_sdk2py.rpc.client import Client  # noqa: E402
from unitree_sdk2py.rpc.server import Server  # noqa: E402
import unitree_sdk2py.utils.crc as unitree_crc  # noqa: E402

# the wheel lacks its CRC library (utils/lib/crc_amd64.so): Unitree's CRC class then falls back to its own
# pure-Python crc32 (_crc_py), which is what it does off Linux. That takes 7 ms a LowState, so messages are packed
# with Unitree's pack format and the same crc32 is computed with a byte table, checked against _crc_py at start.
unitree_crc.platform = types.SimpleNamespace(system=lambda: "no-crc-library", machine=lambda: "")
_UCRC = unitree_crc.CRC()
_POLY = 0x04C11DB7
_TABLE = []
for _i in range(256):
    _c = _i << 24
    for _ in range(8):
        _c = ((_c << 1) ^ _POLY) & 0xFFFFFFFF if _c & 0x80000000 else (_c << 1) & 0xFFFFFFFF
    _TABLE.append(_c)


def _words(msg) -> list[int]:
    if msg.__idl_typename__ == "unitree_hg.msg.dds_.LowCmd_":
        return _UCRC._CRC__PackHGLowCmd(msg)
    return _UCRC._CRC__PackHGLowState(msg)


def _crc_table(words) -> int:
    crc = 0xFFFFFFFF
    for w in words:
        for sh in (24, 16, 8, 0):
            crc = ((crc << 8) & 0xFFFFFFFF) ^ _TABLE[((crc >> 24) ^ (w >> sh)) & 0xFF]
    return crc


def crc(msg) -> int:
    return _crc_table(_words(msg))

LEFT_SHOULDER_ROLL = 16
MODE_MACHINE = 5  # G1 29-DoF
GET_FSM_ID, SET_VELOCITY = 7001, 7105


class StateLog:
    """Every LowState heard: count, ticks, the newest sample; the samples of a ``window`` are kept and their CRCs
    checked with Unitree's CRC after it (in Python the CRC costs about as much as the 2 ms period, so checking it in
    the callback would lose samples on a slow machine, which is the peer's cost, not the server's)."""

    def __init__(self):
        self.n = self.bad_crc = 0
        self.ticks: list[int] = []
        self.latest = None
        self.kept: list | None = None  # the current window's samples
        self.lock = threading.Lock()

    def __call__(self, msg: LowState_) -> None:
        with self.lock:
            self.n += 1
            self.ticks.append(msg.tick)
            self.latest = msg
            if self.kept is not None:
                self.kept.append(msg)

    def window(self, seconds: float) -> dict:
        with self.lock:
            n0, t0, self.kept = self.n, time.monotonic(), []
        time.sleep(seconds)
        with self.lock:
            n, ticks, kept, self.kept = self.n - n0, self.ticks[n0:], self.kept, None
        wall = time.monotonic() - t0
        self.bad_crc += sum(crc(m) != m.crc for m in kept)
        span = (ticks[-1] - ticks[0]) / 1000.0 if len(ticks) > 1 else 0.0
        return {"samples": n, "wall_s": round(wall, 3), "rate_hz": round(n / wall, 1), "crc_checked": len(kept),
                "tick_span_s": round(span, 3), "ticks_increase": all(b > a for a, b in zip(ticks, ticks[1:]))}


def hold_cmd(q, kp: float, kd: float, slots, weight: float | None = None) -> LowCmd_:
    cmd = unitree_hg_msg_dds__LowCmd_()
    cmd.mode_machine = MODE_MACHINE
    for i in slots:
        m = cmd.motor_cmd[i]
        m.mode, m.q, m.dq, m.tau, m.kp, m.kd = 1, float(q[i]), 0.0, 0.0, kp, kd
    if weight is not None:
        cmd.motor_cmd[29].q = weight
    cmd.crc = crc(cmd)
    return cmd


def client(a) -> dict:
    """As a G1 owner's script: read rt/lowstate, call loco RPC, move an arm through rt/arm_sdk
    (weight ramped in and out, as Unitree's g1_arm_sdk example), then take the robot with rt/lowcmd."""
    ChannelFactoryInitialize(a.domain, a.iface)
    log = StateLog()
    sub = ChannelSubscriber("rt/lowstate", LowState_)
    sub.Init(log, 10)
    odom = []
    odom_sub = ChannelSubscriber("rt/odommodestate", SportModeState_)
    odom_sub.Init(lambda m: odom.append((m.position[0], m.position[1])), 10)
    t_end = time.monotonic() + 10.0
    while log.n == 0 and time.monotonic() < t_end:
        time.sleep(0.01)
    out: dict = {"first_state_s": round(10.0 - (t_end - time.monotonic()), 3)}
    if log.n == 0:
        return out
    out["lowstate"] = log.window(a.seconds)
    out["lowstate"]["bad_crc"] = log.bad_crc
    out["lowstate"]["mode_machine"] = log.latest.mode_machine

    rpc = Client("sport")
    rpc._SetApiVerson("1.0.0.0")
    for api in (GET_FSM_ID, SET_VELOCITY):
        rpc._RegistApi(api, 0)
    rpc.SetTimeout(2.0)
    code, data = rpc._Call(GET_FSM_ID, json.dumps({}))
    out["get_fsm_id"] = {"code": code, "data": json.loads(data)["data"] if code == 0 else None}
    x0 = odom[-1] if odom else None
    code, _ = rpc._Call(SET_VELOCITY, json.dumps({"velocity": [0.3, 0.0, 0.0], "duration": 2.0}))
    time.sleep(2.5)
    out["set_velocity"] = {"code": code, "odom_samples": len(odom),
                           "walked_m": round(odom[-1][0] - x0[0], 3) if x0 and odom else None}

    q0 = list(log.latest.motor_state[i].q for i in range(29))
    target = list(q0)
    target[LEFT_SHOULDER_ROLL] += 0.3
    arm = ChannelPublisher("rt/arm_sdk", LowCmd_)
    arm.Init()
    slots = range(15, 29)  # arms only, as the example
    t0 = time.monotonic()
    sent = 0
    while (t := time.monotonic() - t0) < 3.0:  # 1 s in, 1 s hold, 1 s out
        w = min(1.0, t) if t < 2.0 else max(0.0, 3.0 - t)
        arm.Write(hold_cmd(target if t < 2.0 else q0, 60.0, 1.5, slots, weight=w))
        sent += 1
        if abs(t - 1.9) < 0.011:
            out["arm_sdk"] = {"shoulder_err_rad": round(abs(log.latest.motor_state[LEFT_SHOULDER_ROLL].q
                                                            - target[LEFT_SHOULDER_ROLL]), 4)}
        time.sleep(0.01)
    out.setdefault("arm_sdk", {})["sent"] = sent

    low = ChannelPublisher("rt/lowcmd", LowCmd_)
    low.Init()
    qh = [log.latest.motor_state[i].q for i in range(29)]
    t0, sent = time.monotonic(), 0
    while time.monotonic() - t0 < 1.0:
        low.Write(hold_cmd(qh, 80.0, 2.0, range(29)))
        sent += 1
        time.sleep(0.002)
    out["lowcmd"] = {"sent": sent}
    return out


def robot(a) -> dict:
    """A robot the stack did not write: rt/lowstate at --rate-hz (Unitree's CRC), joints that follow
    valid rt/lowcmd PD targets, and the loco service's GetFsmId."""
    ChannelFactoryInitialize(a.domain, a.iface)
    q = [0.0] * 35
    got = {"lowcmd": 0, "bad_crc": 0, "wrong_mode_machine": 0, "max_kp": 0.0}
    lock = threading.Lock()

    def on_cmd(msg: LowCmd_) -> None:
        with lock:
            if crc(msg) != msg.crc:
                got["bad_crc"] += 1
                return
            if msg.mode_machine != MODE_MACHINE:
                got["wrong_mode_machine"] += 1
                return
            got["lowcmd"] += 1
            for i in range(29):
                m = msg.motor_cmd[i]
                got["max_kp"] = max(got["max_kp"], m.kp)
                if m.mode == 1 and m.kp > 0:
                    q[i] += 0.05 * (m.q - q[i])  # a stiff joint: a first-order follow of the target

    cmd_sub = ChannelSubscriber("rt/lowcmd", LowCmd_)
    cmd_sub.Init(on_cmd, 10)
    srv = Server("sport")
    srv._SetApiVersion("1.0.0.0")
    srv._RegistHandler(GET_FSM_ID, lambda p: (0, json.dumps({"data": 500})), False)
    srv.Start(False)
    pub = ChannelPublisher("rt/lowstate", LowState_)
    pub.Init()
    st = unitree_hg_msg_dds__LowState_()
    st.mode_machine = MODE_MACHINE
    st.imu_state.quaternion = [1.0, 0.0, 0.0, 0.0]
    st.imu_state.accelerometer = [0.0, 0.0, 9.81]
    t0, k = time.monotonic(), 0
    while time.monotonic() - t0 < a.seconds:
        with lock:
            for i in range(35):
                st.motor_state[i].q = q[i]
                st.motor_state[i].mode = 1
        st.tick = int(k * 1000 / a.rate_hz)
        st.crc = crc(st)
        pub.Write(st)
        k += 1
        time.sleep(max(0.0, t0 + k / a.rate_hz - time.monotonic()))
    with lock:
        return {**got, "published": k, "q_left_shoulder_roll": round(q[LEFT_SHOULDER_ROLL], 4)}


def _check_crc() -> None:
    import random
    rnd = random.Random(0)
    for make in (unitree_hg_msg_dds__LowCmd_, unitree_hg_msg_dds__LowState_):
        words = [rnd.getrandbits(32) for _ in range(len(_words(make())))]
        assert _crc_table(words) == _UCRC._crc_py(words), "table crc32 differs from Unitree's _crc_py"


def main() -> None:
    _check_crc()
    p = argparse.ArgumentParser()
    p.add_argument("role", choices=["client", "robot"])
    p.add_argument("--domain", type=int, required=True)
    p.add_argument("--iface", default="lo")
    p.add_argument("--seconds", type=float, default=2.0)
    p.add_argument("--rate-hz", type=float, default=500.0, help="robot: the rt/lowstate rate (Python packs and CRCs "
                                                                 "each one in about 1 ms)")
    a = p.parse_args()
    out = {"cyclonedds": importlib.metadata.version("cyclonedds"),
           **(client(a) if a.role == "client" else robot(a))}
    print(json.dumps(out), flush=True)
    os._exit(0)  # past cyclonedds' teardown of listener threads


if __name__ == "__main__":
    main()
