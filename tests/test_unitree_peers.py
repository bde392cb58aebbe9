"""The bridge against peers built from Unitree's side, on CycloneDDS 0.10 (the DDS the G1 and Unitree's
SDKs speak): Unitree's own Python SDK (PyPI unitree-sdk2 1.0.1 on cyclonedds 0.10.2, Python 3.10, its own
venv: `make peers`) and a C client built here with idlc and gcc against Debian's cyclonedds-dev. Each reads
`g1-stack sim-server`'s rt/lowstate (CRC checked with Unitree's algorithm), calls loco RPC, drives rt/arm_sdk
and rt/lowcmd; and the stack's own DDS backend drives a robot written with Unitree's SDK."""

from __future__ import annotations

import json
import shutil
import subprocess
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from g1_stack.bridge import idl
from g1_stack.bridge.dds import CYCLONEDDS_VERSION, ROBOT_DDS_SERIES, SPEAKS_ROBOT_DDS
from g1_stack.bridge.dds_robot import DdsRobot
from g1_stack.bridge.doctor import run_checks
from g1_stack.bridge.loco_rpc import ERR_TIMEOUT, OK, LocoClient
from g1_stack.bridge.sim_server import SIM_RESET, SIM_SERVICE
from models.g1 import constants as C
from models.g1.messages import LowCmd

from .bridge_helpers import private_domain, serve_scenario, wait_for_truth

pytestmark = pytest.mark.serial

ROOT = Path(__file__).resolve().parents[1]
PEERS = ROOT / "tests" / "peers"
PY_PEER = ROOT / "build" / "unitree-peer" / "bin" / "python"
LEFT_SHOULDER_ROLL = 16

needs_010 = pytest.mark.skipif(not SPEAKS_ROBOT_DDS,
                               reason=f"this venv's cyclonedds is {CYCLONEDDS_VERSION}; Unitree's side speaks "
                                      f"{ROBOT_DDS_SERIES}.x (make builds 0.10.2)")
needs_py_peer = pytest.mark.skipif(not PY_PEER.exists(), reason="no unitree_sdk2py peer venv: `make peers` (needs "
                                                                 "a Python 3.10)")


@pytest.fixture(scope="module")
def srv():
    dom = private_domain() + 1
    proc, dp, truth = serve_scenario(dom, "scenarios/pregrasp_table.yaml")
    yield SimpleNamespace(domain=dom, truth=truth, sim=LocoClient(dp, SIM_SERVICE, timeout_s=5.0))
    proc.terminate()
    proc.communicate(timeout=10)


@pytest.fixture(scope="module")
def c_peer(tmp_path_factory) -> Path:
    """The C client, built from tests/peers with Debian's CycloneDDS 0.10 (idlc, libddsc)."""
    if not (shutil.which("idlc") and shutil.which("gcc") and Path("/usr/include/dds/dds.h").exists()):
        pytest.skip("no CycloneDDS 0.10 C toolchain (apt-get install cyclonedds-dev cyclonedds-tools gcc)")
    out = tmp_path_factory.mktemp("c_peer")
    subprocess.run(["idlc", "-l", "c", str(PEERS / "unitree_hg.idl")], cwd=out, check=True, capture_output=True)
    subprocess.run(["gcc", "-O2", "-Wall", "-Werror", "-o", "unitree_c_peer", str(PEERS / "unitree_c_peer.c"),
                    "unitree_hg.c", "-I.", "-lddsc"], cwd=out, check=True)
    return out / "unitree_c_peer"


def _json_line(out: str) -> dict:
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    assert lines, f"the peer printed no result:\n{out[-3000:]}"
    return json.loads(lines[-1])


def _fresh(srv) -> idl.SimTruth_:
    code = srv.sim.call(SIM_RESET, {"fsm": 500})[0]
    if code == ERR_TIMEOUT:  # the first call after start-up: the reply can leave before discovery matched its reader
        code = srv.sim.call(SIM_RESET, {"fsm": 500})[0]
    assert code == OK
    time.sleep(0.3)
    srv.truth.take(256)
    return wait_for_truth(srv.truth, 5.0)


# LowState samples a peer must hear of those the server published in its window. The C peer reads in C: 98 %.
# Unitree's Python SDK deserialises each sample in Python on its listener thread; on this 2-core machine with the
# server and pytest running it heard 95.4-100 % (4 runs beside one busy core), so its check is 90 %.
HEARD_C, HEARD_PY = 0.98, 0.90


def _check_client(res: dict, before: idl.SimTruth_, after: idl.SimTruth_, heard: float) -> None:
    st = res["lowstate"]
    assert st["samples"] >= 50, res
    assert st["samples"] >= heard * st["tick_span_s"] * 500, f"LowState lost between server and peer: {st}"
    assert st["bad_crc"] == 0 and st["mode_machine"] == C.MODE_MACHINE_G1_29DOF, st
    assert st.get("crc_checked", st["samples"]) == st["samples"], st  # the Python peer: every sample's CRC
    assert res["get_fsm_id"]["code"] == OK and "500" in str(res["get_fsm_id"]["data"]), res["get_fsm_id"]
    assert res["arm_sdk"]["shoulder_err_rad"] < 0.1, f"rt/arm_sdk did not move the arm: {res['arm_sdk']}"
    sent = res["arm_sdk"]["sent"] + res["lowcmd"]["sent"]
    assert after.cmds_dropped == before.cmds_dropped, "every command from the peer passed the server's checks"
    assert after.cmds_obeyed - before.cmds_obeyed >= 0.95 * sent, (after.cmds_obeyed - before.cmds_obeyed, sent)


@needs_010
@needs_py_peer
def test_unitree_sdk2py_client_reads_lowstate_calls_loco_and_drives_arm_sdk_and_lowcmd(srv):
    before = _fresh(srv)
    r = subprocess.run([str(PY_PEER), str(PEERS / "unitree_sdk2py_peer.py"), "client", "--domain", str(srv.domain)],
                       capture_output=True, text=True, timeout=90)
    res = _json_line(r.stdout + r.stderr)
    time.sleep(0.3)
    after = wait_for_truth(srv.truth, 5.0)
    assert res["cyclonedds"] == "0.10.2"
    _check_client(res, before, after, HEARD_PY)
    assert res["set_velocity"]["code"] == OK
    assert res["set_velocity"]["odom_samples"] > 100, "rt/odommodestate read with Unitree's SportModeState_"
    assert res["set_velocity"]["walked_m"] > 0.05, f"SetVelocity 0.3 m/s for 2 s walked {res['set_velocity']}"


@needs_010
def test_c_client_on_cyclonedds_010_reads_every_lowstate_and_drives_arm_sdk_and_lowcmd(srv, c_peer):
    before = _fresh(srv)
    r = subprocess.run([str(c_peer), str(srv.domain), "lo", "2"], capture_output=True, text=True, timeout=60)
    res = _json_line(r.stdout)
    time.sleep(0.3)
    after = wait_for_truth(srv.truth, 5.0)
    assert r.returncode == 0, r.stderr[-2000:]
    assert res["lowstate"]["non_increasing"] == 0 and res["bad_crc_total"] == 0, res
    _check_client(res, before, after, HEARD_C)


@needs_010
@needs_py_peer
def test_the_stack_drives_a_robot_written_with_unitree_sdk2py():
    """A robot the stack did not write (Unitree's channel, RPC server and CRC classes publish rt/lowstate and
    answer GetFsmId): doctor passes its checks, and DdsRobot's commands reach it with Unitree-valid CRCs and the
    robot's mode_machine, and move its joint."""
    dom = private_domain() + 2
    peer = subprocess.Popen([str(PY_PEER), str(PEERS / "unitree_sdk2py_peer.py"), "robot", "--domain", str(dom),
                             "--seconds", "12", "--rate-hz", "250"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(3.0)
        checks, info = run_checks(dom, "lo", timeout_s=5.0)
        assert not checks.failed, checks.rows
        assert info["fsm"] == 500 and info["bad_crc_states"] == 0 and info["lowstate_writers"] == 1, info
        robot = DdsRobot(dom, "lo")
        slots = np.arange(29)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 2.0:
            st = robot.read()
            cmd = LowCmd.damping(st.motor_state.q[:29].astype(np.float32), 1.0, slots)
            cmd.motor_cmd.q[LEFT_SHOULDER_ROLL], cmd.motor_cmd.kp[LEFT_SHOULDER_ROLL] = 0.3, 40.0
            robot.write(cmd)
            robot.advance(0.002)
        q_seen = float(robot.read().motor_state.q[LEFT_SHOULDER_ROLL])
        assert robot.bad_crc_states == 0 and not any(robot.clock_faults.values()), robot.clock_faults
        res = _json_line(peer.communicate(timeout=30)[0])
    finally:
        peer.kill()
    assert res["bad_crc"] == 0 and res["wrong_mode_machine"] == 0, res
    # Unitree's subscriber takes one sample per callback from a keep-last-1 reader, so a busy Python peer hears only
    # some of the 500 Hz stream; every one it heard was valid
    assert res["lowcmd"] >= 100 and res["lowcmd"] <= robot.cmds_sent, (res["lowcmd"], robot.cmds_sent)
    assert res["max_kp"] == pytest.approx(40.0)
    assert abs(res["q_left_shoulder_roll"] - 0.3) < 0.02 and abs(q_seen - 0.3) < 0.02, (res, q_seen)
