"""The DDS sim server over loopback, seen by a client written the way Unitree's SDK is
(cyclonedds' own serialiser, Unitree's IDL, Unitree's CRC), and fault injection through the
stack's DDS backend and safety layer. One server process serves the module; ``reset`` (the
sim-only service) puts the robot back between tests."""

from __future__ import annotations

import json
import time
from types import SimpleNamespace

import numpy as np
import pytest
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from control.kinematics import build_pin_model
from control.reach import ReachController
from g1_stack.bridge import codec, idl
from g1_stack.bridge.dds import TOPIC_ARM_SDK, TOPIC_LOWCMD, TOPIC_LOWSTATE, participant
from g1_stack.bridge.dds_robot import DdsRobot, RobotNotAnswering
from g1_stack.bridge.loco_rpc import ERR_PARAMETER, OK, LocoClient, VelocityStreamer
from g1_stack.bridge.sim_server import SIM_PARTITION, SIM_RESET, SIM_SERVICE
from g1_stack.robot.safety import SafetyConfig, SafetyLayer
from g1_stack.bridge.server_cli import scenario_scene
from g1_stack.sim.world import build_world
from models.g1 import constants as C

from .bridge_helpers import WireListener, private_domain, serve_scenario, start_server, unitree_crc, wait_for_truth

pytestmark = pytest.mark.serial  # real time over loopback: run alone (make test's second phase)


LEFT_SHOULDER_ROLL = 16  # outward is +: away from the body and the table
SCENARIO = "scenarios/pregrasp_table.yaml"


@pytest.fixture(scope="module")
def srv():
    dom = private_domain()
    proc, dp, truth = serve_scenario(dom, SCENARIO)
    ns = SimpleNamespace(domain=dom, dp=dp, truth=truth, proc=proc, sim=LocoClient(dp, SIM_SERVICE, timeout_s=5.0),
                         loco=LocoClient(dp, timeout_s=5.0), world=build_world(scenario_scene(SCENARIO, 0)))
    yield ns
    proc.terminate()
    out = proc.communicate(timeout=10)[0]
    if "error" in out.lower() or "Traceback" in out:
        print("sim server output:\n" + out[-3000:])


def latest_truth(srv) -> idl.SimTruth_:
    return wait_for_truth(srv.truth, 5.0)


def reset(srv, fsm: int = 500) -> None:
    assert srv.sim.call(SIM_RESET, {"fsm": fsm})[0] == OK
    time.sleep(0.3)
    srv.truth.take(256)


def unitree_cmd(q: np.ndarray, kp: float, kd: float, mode_machine: int, weight: float | None = None) -> idl.LowCmd_:
    cmd = idl.zero_lowcmd()
    cmd.mode_machine = mode_machine
    for i in range(29):
        m = cmd.motor_cmd[i]
        m.mode, m.q, m.kp, m.kd = 1, float(q[i]), kp, kd
    if weight is not None:
        cmd.motor_cmd[29].q = float(weight)
    return cmd


def test_unitree_style_client_reads_every_lowstate_with_valid_crc(srv):
    # a deep history keeps every sample (a listener, as Unitree's SDK uses, deadlocks cyclonedds'
    # receive thread here when the reader is garbage-collected while its callback runs). The rate the
    # server reaches in wall-clock time is a benchmark's (`g1-stack bench bridge`), not a test's: on
    # this shared machine it dropped under 400 Hz whenever other work ran beside the suite
    r = DataReader(srv.dp, Topic(srv.dp, TOPIC_LOWSTATE, idl.LowState_), qos=Qos(Policy.History.KeepLast(2000)))
    time.sleep(0.5)
    r.take(2000)
    time.sleep(1.0)
    got = [s for s in r.take(2000) if hasattr(s, "tick")]
    assert len(got) >= 50, f"the server published {len(got)} LowState in 1 s"
    span_s = (got[-1].tick - got[0].tick) / 1000.0  # robot time covered
    assert len(got) >= 0.98 * span_s * 500, "no LowState lost on the way (ticks are 2 ms apart)"
    for s in got[:: max(1, len(got) // 10)]:
        assert s.crc == unitree_crc(s), "every LowState carries Unitree's CRC"
    ticks = np.array([s.tick for s in got])
    assert np.all(np.diff(ticks) > 0), "ticks increase"
    assert got[-1].mode_machine == C.MODE_MACHINE_G1_29DOF


def test_wrong_crc_is_ignored_and_counted(srv):
    reset(srv)
    w = DataWriter(srv.dp, Topic(srv.dp, TOPIC_LOWCMD, idl.LowCmd_))
    time.sleep(0.3)
    before = latest_truth(srv)
    q0 = np.array(before.qpos[7:36])
    for _ in range(100):  # zero gains: would drop the robot if obeyed
        cmd = unitree_cmd(q0, 0.0, 0.0, C.MODE_MACHINE_G1_29DOF)
        cmd.crc = unitree_crc(cmd) ^ 0x1
        w.write(cmd)
        time.sleep(0.004)
    time.sleep(0.3)
    after = latest_truth(srv)
    assert after.cmds_dropped - before.cmds_dropped >= 90
    assert after.cmds_obeyed == before.cmds_obeyed
    assert after.qpos[2] > 0.7, "the robot still stands: the bad commands were not applied"


def test_arm_sdk_moves_an_arm_with_weight_blending(srv):
    reset(srv)
    w = DataWriter(srv.dp, Topic(srv.dp, TOPIC_ARM_SDK, idl.LowCmd_))
    time.sleep(0.3)
    q0 = np.array(latest_truth(srv).qpos[7:36])
    target = q0.copy()
    target[LEFT_SHOULDER_ROLL] += 0.4
    t0 = time.monotonic()
    first = True
    while (t := time.monotonic() - t0) < 2.5:
        cmd = unitree_cmd(target, 60.0, 1.5, C.MODE_MACHINE_G1_29DOF, weight=min(1.0, t / 0.5))
        cmd.crc = unitree_crc(cmd) if first else codec.lowcmd_crc(_as_stack(cmd))
        first = False
        w.write(cmd)
        time.sleep(0.01)
    q = np.array(latest_truth(srv).qpos[7:36])
    assert abs(q[LEFT_SHOULDER_ROLL] - target[LEFT_SHOULDER_ROLL]) < 0.1, q[LEFT_SHOULDER_ROLL]
    assert latest_truth(srv).qpos[2] > 0.7


def test_arm_sdk_as_unitree_examples_send_it_arms_only_no_mode_machine(srv):
    """Unitree's arm_sdk examples fill only the arm joints (mode, mode_machine left 0)."""
    reset(srv)
    w = DataWriter(srv.dp, Topic(srv.dp, TOPIC_ARM_SDK, idl.LowCmd_))
    time.sleep(0.3)
    q0 = np.array(latest_truth(srv).qpos[7:36])
    target = q0[LEFT_SHOULDER_ROLL] + 0.4
    t0 = time.monotonic()
    while (t := time.monotonic() - t0) < 2.5:
        cmd = idl.zero_lowcmd()
        for j in range(15, 29):
            m = cmd.motor_cmd[j]
            m.q, m.kp, m.kd = float(q0[j]), 60.0, 1.5
        cmd.motor_cmd[LEFT_SHOULDER_ROLL].q = float(target)
        cmd.motor_cmd[29].q = min(1.0, t / 0.5)
        cmd.crc = codec.lowcmd_crc(_as_stack(cmd))
        w.write(cmd)
        time.sleep(0.01)
    tr = latest_truth(srv)
    assert abs(tr.qpos[7 + LEFT_SHOULDER_ROLL] - target) < 0.1
    assert tr.qpos[2] > 0.7, "the waist (not in the command) stays the robot's: still standing"


def _as_stack(cmd: idl.LowCmd_):
    from models.g1.messages import LowCmd

    out = LowCmd(mode_pr=cmd.mode_pr, mode_machine=cmd.mode_machine)
    for i, m in enumerate(cmd.motor_cmd):
        for f in ("mode", "q", "dq", "tau", "kp", "kd", "reserve"):
            getattr(out.motor_cmd, f)[i] = getattr(m, f)
    return out


def test_loco_rpc_fsm_and_set_velocity_makes_it_walk(srv):
    reset(srv)
    assert srv.loco.get_fsm_id() == (OK, 500), "the sim starts like a started G1: balancing, ready to walk"
    assert srv.loco.set_fsm_id(99) == ERR_PARAMETER
    assert srv.loco.set_fsm_id(4) == OK
    assert srv.loco.set_velocity(0.2, 0.0, 0.0) == ERR_PARAMETER, "SetVelocity needs FSM 500"
    assert srv.loco.start() == OK
    assert srv.loco.get_fsm_id() == (OK, 500)
    assert srv.loco.call(7105, {"velocity": [0.1, "x", 0.0]})[0] == ERR_PARAMETER
    yaw0 = _yaw(latest_truth(srv).qpos)
    streamer = VelocityStreamer(srv.loco, period_s=0.3)  # Move() semantics: 1 s commands, re-sent
    streamer.set(0.0, 0.0, 0.4)  # turn in place (the table is in front)
    _sleep_robot_time(srv, 4.0)  # robot time: a loaded machine runs the sim server slower than the wall clock
    streamer.stop()
    _sleep_robot_time(srv, 1.5)
    tr = latest_truth(srv)
    turned = (_yaw(tr.qpos) - yaw0 + np.pi) % (2 * np.pi) - np.pi
    assert streamer.errors == 0
    assert turned > 0.6, f"turned {turned:.2f} rad in 4 s at 0.4 rad/s"
    assert tr.qpos[2] > 0.7, "still standing after the walk"


def _sleep_robot_time(srv, seconds: float, wall_limit_s: float = 60.0) -> None:
    """Wait until the sim server's clock has advanced ``seconds`` (its truth stream's time)."""
    t_end = latest_truth(srv).time_s + seconds
    wall_end = time.monotonic() + wall_limit_s
    while latest_truth(srv).time_s < t_end:
        assert time.monotonic() < wall_end, f"the sim server's clock did not advance {seconds} s in {wall_limit_s} s"
        time.sleep(0.05)


def _yaw(qpos) -> float:
    w, x, y, z = qpos[3:7]
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def _stand_loop(robot, ctrl, seconds, faults=None):
    k = 0
    t_end = robot.time_s + seconds
    while robot.time_s < t_end:
        st = robot.read()
        cmd = ctrl.step(st, robot.time_s)
        if faults:
            cmd = faults(k, cmd)
        if cmd is not None:
            robot.write(cmd)
        robot.advance(0.002)
        k += 1


def test_faults_drops_nan_out_of_range_then_stale_stream_to_damping(srv):
    reset(srv)
    raw = DdsRobot(srv.domain, "lo")
    safe = SafetyLayer(raw, SafetyConfig(gain_ramp_s=0.0, watchdog_s=0.1))
    ctrl = ReachController(build_pin_model(), srv.world.joints, srv.world.model, [], 0.002)
    ctrl.reset(safe.read(), (0.0, 0.0, 0.0))
    rng = np.random.default_rng(0)

    def faults(k, cmd):
        if rng.random() < 0.2:
            return None  # dropped
        if rng.random() < 0.03:
            time.sleep(0.02)  # delayed
        if k == 300:
            bad = cmd.copy()
            bad.motor_cmd.q[3] = np.nan
            return bad
        if k == 400:
            bad = cmd.copy()
            bad.motor_cmd.q[0] = 10.0
            bad.motor_cmd.tau[0] = 1e4
            return bad
        return cmd

    wire = WireListener(srv.dp)
    before = latest_truth(srv)
    try:
        _stand_loop(safe, ctrl, 2.0, faults)
        after = latest_truth(srv)
        assert after.qpos[2] > 0.7, "still standing through drops, delays and bad commands"
        assert after.cmds_rejected == before.cmds_rejected, "no NaN command reached the robot"
        c = safe.counts
        assert c["rejected_nonfinite"] == 1 and c["q_clipped"] >= 1 and c["tau_clipped"] >= 1
        # the controller stops: the backend's own watchdog thread damps within watchdog_s (+ 20 ms), on the wire
        t_stop = time.monotonic()
        time.sleep(0.4)
        t_damp = wire.first_damping_after(t_stop)
        assert t_damp is not None and t_damp - t_stop <= 0.1 + 0.02, "damping within watchdog_s of the last command"
        assert len(wire.since(t_damp)) >= 40, "damping is a steady stream (every 5 ms), not one command"
        assert wire.assert_safe(safe.kp_cap, safe.kd_cap) > 300  # 2 s at up to 500 Hz, a fifth dropped
    finally:
        wire.close()
        raw.stop_watchdog()


def test_a_one_way_partition_is_damped_by_the_robots_watchdog_then_control_resumes(srv):
    """Commands lost on the way (state still arriving) for 0.4 s: the robot's own watchdog damps within watchdog_s
    (+ 20 ms) of robot time, the stack keeps running, and its commands are obeyed again after the partition."""
    reset(srv)
    start = latest_truth(srv)  # the server's counters run on across tests
    raw = DdsRobot(srv.domain, "lo")
    safe = SafetyLayer(raw, SafetyConfig(gain_ramp_s=0.0, watchdog_s=0.1))
    ctrl = ReachController(build_pin_model(), srv.world.joints, srv.world.model, [], 0.002)
    ctrl.reset(safe.read(), (0.0, 0.0, 0.0))
    try:
        _stand_loop(safe, ctrl, 0.5)
        before = latest_truth(srv)
        assert before.cmds_obeyed - start.cmds_obeyed > 100 and before.watchdog_trips == start.watchdog_trips
        code, data = srv.sim.call(SIM_PARTITION, {"drop_s": 0.4})
        assert code == OK
        t_cut = json.loads(data)["time_s"] if isinstance(data, str) else data["time_s"]
        trips_at = None
        t_end = safe.time_s + 1.0
        while safe.time_s < t_end:
            _stand_loop(safe, ctrl, 0.01)
            for s in srv.truth.take(256):
                if hasattr(s, "time_s") and trips_at is None and s.watchdog_trips > before.watchdog_trips:
                    trips_at = s.time_s
        after = latest_truth(srv)
        assert trips_at is not None, "the robot's watchdog went to damping during the partition"
        assert trips_at - t_cut <= 0.1 + 0.02, f"damped {trips_at - t_cut:.3f} s after the cut"
        assert after.cmds_obeyed - before.cmds_obeyed > 100, "control resumed after the partition"
        assert after.qpos[2] > 0.7, "still standing"
    finally:
        raw.stop_watchdog()


def test_absurd_gains_with_a_valid_crc_meet_the_servers_torque_clamp(srv):
    """A client that is not this stack sends kp 1e9, kd 1e6 on every motor, CRC valid: the motor drivers clamp the
    torque to each joint's limit, and the physics stays finite and bounded."""
    reset(srv, fsm=1)
    w = DataWriter(srv.dp, Topic(srv.dp, TOPIC_LOWCMD, idl.LowCmd_))
    time.sleep(0.3)
    before = latest_truth(srv)
    q0 = np.array(before.qpos[7:36])
    top = 0.0
    for _ in range(150):  # 0.3 s at 500 Hz
        cmd = unitree_cmd(q0, 1e9, 1e6, C.MODE_MACHINE_G1_29DOF)
        cmd.crc = unitree_crc(cmd)
        w.write(cmd)
        time.sleep(0.002)
        for s in srv.truth.take(64):
            if hasattr(s, "qvel"):
                assert np.isfinite(s.qvel).all() and np.isfinite(s.qpos).all()
                top = max(top, float(np.abs(s.qvel[6:]).max()))
    after = latest_truth(srv)
    assert after.cmds_obeyed - before.cmds_obeyed >= 100, "valid CRC: the server obeys"
    assert after.torque_clamp_steps - before.torque_clamp_steps >= 50, "the drivers clamped the torque"
    assert top < 100.0, f"joint speeds stay bounded ({top:.1f} rad/s)"


def test_server_restart_is_a_clear_error_then_reconnects(srv):
    dom = srv.domain + 1
    proc = start_server(dom, "--duration", "60")
    robot = DdsRobot(dom, "lo", connect_timeout_s=30.0, stale_after_s=0.5)
    robot.advance(0.1)
    proc.kill()
    proc.wait()
    with pytest.raises(RobotNotAnswering, match="rt/lowstate stopped"):
        for _ in range(1000):
            robot.advance(0.01)
    proc = start_server(dom, "--duration", "60")
    try:
        robot2 = DdsRobot(dom, "lo", connect_timeout_s=30.0)
        robot2.advance(0.05)
        assert robot2.read().crc == codec.lowstate_crc(robot2.read())
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_no_robot_gives_a_clear_error():
    with pytest.raises(RobotNotAnswering, match="sim-server"):
        DdsRobot(231, "lo", connect_timeout_s=0.5)
    from g1_stack.bridge.dds import DdsSetupError
    with pytest.raises(DdsSetupError, match="no such network interface"):
        participant(230, "nonexistent0")


def _deploy(srv, *extra):
    import subprocess
    import sys
    return subprocess.Popen([sys.executable, "-m", "g1_stack.cli", "deploy", "scenarios/pregrasp_table.yaml",
                             "--domain", str(srv.domain), "--iface", "lo", "--set", "reach.max_duration_s=3.0", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _communicate_or_fail(p, timeout_s: float) -> str:
    """The process's output; a hang fails with what it printed so far (it hung once in ~4 fresh-clone runs)."""
    import subprocess
    try:
        return p.communicate(timeout=timeout_s)[0]
    except subprocess.TimeoutExpired:
        p.kill()
        pytest.fail(f"deploy still running after {timeout_s} s; its output:\n{p.communicate()[0][-3000:]}")


def test_deploy_dry_run_sends_nothing(srv, tmp_path):
    reset(srv)
    before = latest_truth(srv)
    p = _deploy(srv, "--out", str(tmp_path))
    out = _communicate_or_fail(p, 90)
    assert p.returncode == 0, out[-2000:]
    assert "DRY RUN: nothing was sent" in out
    after = latest_truth(srv)
    assert after.cmds_obeyed == before.cmds_obeyed and after.cmds_dropped == before.cmds_dropped
    import json
    rep = json.loads((tmp_path / "deploy.json").read_text())
    assert rep["would_send"]["n"] > 100 and rep["cmds_sent"] == 0


def test_deploy_live_estop_on_ctrl_c_goes_to_damping(srv, tmp_path):
    import json
    import signal
    reset(srv)
    before = latest_truth(srv)
    p = _deploy(srv, "--out", str(tmp_path), "--live", "--yes", "--takeover")
    t_end = time.monotonic() + 60
    while latest_truth(srv).cmds_obeyed < before.cmds_obeyed + 100:  # it is driving the robot
        assert time.monotonic() < t_end and p.poll() is None, p.communicate()[0][-2000:]
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=30)
    assert p.returncode == 130, out[-2000:]
    rep = json.loads((tmp_path / "deploy.json").read_text())
    assert rep["estop"] and rep["safety"]["counts"]["estop_damping"] == 1


def test_deploy_through_arm_sdk_reaches_with_the_arms_and_waist_ik(srv, tmp_path):
    """The robot's own controller (FSM 500) keeps the legs and balance; deploy --arm-sdk plans the reach with the
    waist and arms only, corrects it from its own palm estimate, and ends within 1 cm of the target (truth)."""
    import subprocess
    import sys
    reset(srv)
    p = subprocess.Popen([sys.executable, "-m", "g1_stack.cli", "deploy", SCENARIO, "--domain", str(srv.domain),
                          "--iface", "lo", "--arm-sdk", "--live", "--yes", "--out", str(tmp_path)],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = _communicate_or_fail(p, 150)
    assert p.returncode == 0, out[-2000:]
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["ground_truth"] and m["success"], {k: m.get(k) for k in ("hand_pos_error_m", "ik_reason", "ik_corrections")}
    assert m["hand_pos_error_m"] < 0.01 and m["collisions"] == 0 and not m["fell"]
    assert latest_truth(srv).qpos[2] > 0.7
    assert srv.loco.get_fsm_id() == (OK, 500), "the robot's own controller kept the legs throughout"


def test_highlevel_walk_then_reach_walks_with_the_robots_loco_controller_and_reaches_through_arm_sdk(srv, tmp_path):
    """--mode highlevel against a sim server of walk_then_reach seed 0: the robot's own loco controller walks (the
    stack sends only SetVelocity), the stack's rt/arm_sdk stream carries weight 0 until the reach, and the episode
    succeeds; nothing is ever written on rt/lowcmd."""
    import subprocess
    import sys
    dom = srv.domain + 3
    server, dp, _ = serve_scenario(dom, "scenarios/walk_then_reach.yaml", duration_s=200.0)
    wire, lowcmd = WireListener(dp, "rt/arm_sdk"), WireListener(dp, "rt/lowcmd")
    try:
        p = subprocess.Popen([sys.executable, "-m", "g1_stack.cli", "run", "scenarios/walk_then_reach.yaml", "--robot",
                              "dds", "--mode", "highlevel", "--domain", str(dom), "--iface", "lo", "--yes", "--out",
                              str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        out = _communicate_or_fail(p, 400)
        assert p.returncode == 0, out[-3000:]
        m = json.loads((tmp_path / "metrics.json").read_text())
        keys = ("status", "hand_pos_error_m", "collisions", "fell", "distance_m", "phases", "ik_corrections")
        assert m["success"] and m["ground_truth"], {k: m.get(k) for k in keys}
        assert m["distance_m"] > 1.5, "it walked to the table"
        got = wire.got
        assert got and not lowcmd.got, "arms through rt/arm_sdk only, never rt/lowcmd"
        t_reach = next(t for t, c, _ in got if c.motor_cmd.q[29] > 0)
        walking = [c for t, c, _ in got if t < t_reach]
        assert len(walking) > 1000 and all(c.motor_cmd.q[29] == 0 for c in walking), "weight 0 while walking"
        assert wire.assert_safe(np.inf, np.inf) > 1000  # finite, spare slots empty, targets within the rate limit
    finally:
        wire.close()
        lowcmd.close()
        server.terminate()
        server.communicate(timeout=10)


def test_pregrasp_through_dds_matches_in_process(srv):
    """The same controller code, once in process and once through the sim server: same outcome."""
    from g1_stack.robot.factory import RobotOptions
    from g1_stack.runner import run_one

    reset(srv, fsm=4)  # held by the standing balance controller until the stack takes over
    local = run_one(SCENARIO, 0, None)
    remote = run_one(SCENARIO, 0, None, robot_opts=RobotOptions(backend="dds", domain=srv.domain, iface="lo"))
    assert remote["ground_truth"] and remote["robot_backend"] == "dds"
    keys = ("success", "fell", "collisions", "hand_pos_error_m", "min_clearance_m", "safety", "real_time_factor")
    assert local["success"] and remote["success"], {k: remote[k] for k in keys}
    assert not remote["fell"] and remote["collisions"] == 0
    assert abs(remote["hand_pos_error_m"] - local["hand_pos_error_m"]) < 0.003
    assert abs(remote["hand_ori_error_rad"] - local["hand_ori_error_rad"]) < 0.02
    assert remote["safety"]["counts"]["watchdog_damping"] == 0
