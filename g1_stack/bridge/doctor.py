"""``g1-stack doctor``: preflight checks before talking to a robot. Each failed check says
what to do. Exit status 0 when every check passes, 1 otherwise."""

from __future__ import annotations

import time
from pathlib import Path

from models.g1 import constants as C

from . import idl
from .dds import (CYCLONEDDS_VERSION, ROBOT_DDS_SERIES, SPEAKS_ROBOT_DDS, TOPIC_ARM_SDK, TOPIC_LOWCMD, BytesReader,
                  DdsSetupError, interfaces, participant)
from .loco_rpc import OK, LocoClient, MotionSwitcherClient

IFF_UP, IFF_LOOPBACK, IFF_MULTICAST = 0x1, 0x8, 0x1000
FSM_NAMES = {0: "zero torque", 1: "damp", 2: "squat", 3: "sit", 4: "stand up", 200: "start (legacy)",
             500: "start (locomotion)", 702: "lie to stand", 706: "squat to stand", 801: "walk-run"}


class Check:
    def __init__(self):
        self.rows: list[tuple[str, str, str]] = []

    def ok(self, name: str, detail: str) -> None:
        self.rows.append(("PASS", name, detail))

    def warn(self, name: str, detail: str) -> None:
        self.rows.append(("WARN", name, detail))

    def fail(self, name: str, detail: str) -> None:
        self.rows.append(("FAIL", name, detail))

    @property
    def failed(self) -> bool:
        return any(r[0] == "FAIL" for r in self.rows)

    def print(self) -> None:
        for status, name, detail in self.rows:
            print(f"[{status}] {name}: {detail}")


def _flags(iface: str) -> int:
    try:
        return int(Path(f"/sys/class/net/{iface}/flags").read_text(), 16)
    except OSError:
        return 0


def run_checks(domain: int, iface: str, timeout_s: float = 3.0, release: bool = False) -> tuple[Check, dict]:
    """The preflight checks; ``release``: ask the robot's motion switcher to release its mode first."""
    c = Check()
    info: dict = {}
    if iface not in interfaces():
        c.fail("interface", f"{iface!r} does not exist; this machine has {', '.join(interfaces())}. Use the NIC "
                            f"wired to the G1 (it has an address in 192.168.123.0/24), or lo for the sim server")
        return c, info
    fl = _flags(iface)
    if not fl & IFF_UP:
        c.fail("interface", f"{iface} is down: `sudo ip link set {iface} up`")
        return c, info
    if fl & IFF_MULTICAST:
        c.ok("interface", f"{iface} is up and multicast-capable")
    elif fl & IFF_LOOPBACK:
        c.warn("interface", f"{iface} is loopback without the MULTICAST flag: CycloneDDS discovers peers on it by "
                            f"unicast (fine for the sim server on this machine, not for a robot)")
    else:
        c.fail("interface", f"{iface} is not multicast-capable; DDS discovery needs multicast: "
                            f"`sudo ip link set {iface} multicast on`")
    info["cyclonedds"] = CYCLONEDDS_VERSION
    if SPEAKS_ROBOT_DDS:
        c.ok("dds version", f"cyclonedds {CYCLONEDDS_VERSION}, the {ROBOT_DDS_SERIES}.x the G1 and Unitree's SDKs speak")
    else:
        c.warn("dds version", f"cyclonedds {CYCLONEDDS_VERSION}: a G1 (CycloneDDS {ROBOT_DDS_SERIES}.x) will not "
                              f"discover or understand it; only this stack's own sim server will. Install with make "
                              f"(it builds cyclonedds 0.10.2 against Debian's cyclonedds-dev)")
    try:
        dp = participant(domain, iface)
    except DdsSetupError as e:
        c.fail("dds", str(e))
        return c, info
    from .dds_robot import DdsRobot, RobotNotAnswering

    cmd_r = BytesReader(dp, TOPIC_LOWCMD, idl.LowCmd_)
    arm_r = BytesReader(dp, TOPIC_ARM_SDK, idl.LowCmd_)
    try:
        robot = DdsRobot(domain, iface, connect_timeout_s=timeout_s, dry_run=True)
    except RobotNotAnswering as e:
        c.fail("domain", str(e))
        return c, info
    t0, n0 = time.monotonic(), robot.states
    while time.monotonic() - t0 < 1.0:
        robot.read()
        time.sleep(0.01)
    rate = (robot.states - n0) / (time.monotonic() - t0)
    info["lowstate_hz"] = round(rate, 1)
    info["bad_crc_states"] = robot.bad_crc_states
    if rate < 400:
        c.warn("domain", f"rt/lowstate at {rate:.0f} Hz on domain {domain} (the G1 sends 500 Hz): a loaded machine "
                         f"or a lossy link; check the cable and CPU load")
    else:
        c.ok("domain", f"rt/lowstate at {rate:.0f} Hz on domain {domain}")
    writers = len(robot.state_writers)
    info["lowstate_writers"] = writers
    if writers > 1:
        c.fail("domain", f"{writers} writers publish rt/lowstate on domain {domain}: only the robot may (another sim "
                         f"server or robot on this domain?); the stack would read both")
    if robot.bad_crc_states:
        c.fail("crc", f"{robot.bad_crc_states} LowState messages with a wrong CRC: another publisher with a different "
                      f"message layout is on this domain")
    else:
        c.ok("crc", "every LowState CRC valid")
    st = robot.read()
    info["mode_machine"] = int(st.mode_machine)
    if st.mode_machine == C.MODE_MACHINE_G1_29DOF:
        c.ok("mode_machine", f"{st.mode_machine} (29-DoF G1, as the model)")
    else:
        c.fail("mode_machine", f"the robot reports mode_machine {st.mode_machine}, the model expects "
                               f"{C.MODE_MACHINE_G1_29DOF} (29-DoF G1): wrong robot variant or model; commands would "
                               f"be ignored by the robot")
    time.sleep(0.5)  # discovery of other writers
    for name, r in ((TOPIC_LOWCMD, cmd_r), (TOPIC_ARM_SDK, arm_r)):
        n = r.publishers()
        info[f"{name}_publishers"] = n
        if n:
            c.fail("publishers", f"{n} other writer(s) on {name}: stop them first (another g1-stack, a teleop, "
                                 f"Unitree's examples), two command streams fight over the motors")
        else:
            c.ok("publishers", f"nobody else publishes {name}")
    ms = MotionSwitcherClient(dp, timeout_s=1.0)
    if release:
        info["release_code"] = ms.release_mode()
        time.sleep(0.2)
    code, mode = ms.check_mode()
    info["motion_mode"] = mode
    if code != OK:
        c.warn("motion switcher", f"service 'motion_switcher' did not answer (code {code}): which motion control "
                                  f"mode owns the robot is unknown")
    elif mode:
        c.warn("motion switcher", f"the robot's motion control mode {mode!r} owns the motors: low-level control "
                                  f"needs it released (`g1-stack doctor --release`, or debug mode on the remote)")
    else:
        c.ok("motion switcher", "no motion control mode active: low-level control is free")
    loco = LocoClient(dp, timeout_s=1.0)
    loco.wait_for_service(1.5)
    code, fsm = loco.get_fsm_id()
    info["fsm"] = fsm
    if code == OK:
        c.ok("fsm", f"loco service 'sport' answers: FSM {fsm} ({FSM_NAMES.get(fsm, 'unknown')})")
    else:
        c.warn("fsm", f"loco service 'sport' did not answer (code {code}): the robot is in low-level (debug) mode "
                      f"or its service is down; low-level control still works, SetVelocity does not")
    return c, info


def doctor(domain: int, iface: str, timeout_s: float = 3.0, release: bool = False) -> int:
    c, info = run_checks(domain, iface, timeout_s, release)
    c.print()
    print(("FAILED: fix the checks above before deploying" if c.failed else "all checks passed") +
          f"  {info}")
    return 1 if c.failed else 0
