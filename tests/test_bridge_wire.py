"""Wire format of the bridge: the numpy codecs agree byte for byte with cyclonedds' own
serialiser of Unitree's IDL types, and the CRC with a bitwise reference over Unitree's
``struct.pack`` formats (unitree_sdk2_python utils/crc.py)."""

from __future__ import annotations

import numpy as np
import pytest

from g1_stack.bridge import codec, idl
from models.g1.messages import LowCmd, LowState

from .bridge_helpers import crc_bitwise, unitree_pack_cmd, unitree_pack_state

def random_cmd(rng) -> LowCmd:
    cmd = LowCmd(mode_pr=int(rng.integers(0, 2)), mode_machine=int(rng.integers(0, 256)))
    m = cmd.motor_cmd
    m.mode[:] = rng.integers(0, 2, 35)
    for f in ("q", "dq", "tau", "kp", "kd"):
        getattr(m, f)[:] = rng.normal(0, 10, 35)
    m.reserve[:] = rng.integers(0, 2**32, 35, dtype=np.uint64)
    cmd.reserve[:] = rng.integers(0, 2**32, 4, dtype=np.uint64)
    return cmd


def random_state(rng) -> LowState:
    st = LowState(mode_pr=1, mode_machine=int(rng.integers(0, 256)), tick=int(rng.integers(0, 2**32)))
    st.version[:] = rng.integers(0, 2**32, 2, dtype=np.uint64)
    imu = st.imu_state
    imu.quaternion[:] = rng.normal(size=4)
    imu.gyroscope[:] = rng.normal(size=3)
    imu.accelerometer[:] = rng.normal(size=3)
    imu.rpy[:] = rng.normal(size=3)
    imu.temperature = int(rng.integers(-100, 100))
    ms = st.motor_state
    ms.mode[:] = rng.integers(0, 256, 35)
    for f in ("q", "dq", "ddq", "tau_est", "vol"):
        getattr(ms, f)[:] = rng.normal(size=35)
    ms.temperature[:] = rng.integers(-300, 300, (35, 2))
    ms.sensor[:] = rng.integers(0, 2**32, (35, 2), dtype=np.uint64)
    ms.motorstate[:] = rng.integers(0, 2**32, 35, dtype=np.uint64)
    ms.reserve[:] = rng.integers(0, 2**32, (35, 4), dtype=np.uint64)
    st.wireless_remote[:] = rng.integers(0, 256, 40)
    st.reserve[:] = rng.integers(0, 2**32, 4, dtype=np.uint64)
    return st


def idl_cmd(c: LowCmd) -> idl.LowCmd_:
    m = c.motor_cmd
    return idl.LowCmd_(c.mode_pr, c.mode_machine,
                       [idl.MotorCmd_(int(m.mode[i]), float(m.q[i]), float(m.dq[i]), float(m.tau[i]), float(m.kp[i]),
                                      float(m.kd[i]), int(m.reserve[i])) for i in range(35)],
                       [int(x) for x in c.reserve], int(c.crc))


def idl_state(s: LowState) -> idl.LowState_:
    i, ms = s.imu_state, s.motor_state
    return idl.LowState_(
        [int(x) for x in s.version], s.mode_pr, s.mode_machine, s.tick,
        idl.IMUState_([float(x) for x in i.quaternion], [float(x) for x in i.gyroscope],
                      [float(x) for x in i.accelerometer], [float(x) for x in i.rpy], int(i.temperature)),
        [idl.MotorState_(int(ms.mode[k]), float(ms.q[k]), float(ms.dq[k]), float(ms.ddq[k]), float(ms.tau_est[k]),
                         [int(x) for x in ms.temperature[k]], float(ms.vol[k]), [int(x) for x in ms.sensor[k]],
                         int(ms.motorstate[k]), [int(x) for x in ms.reserve[k]]) for k in range(35)],
        [int(x) for x in s.wireless_remote], [int(x) for x in s.reserve], int(s.crc))


def test_crc_check_value_and_bitwise_reference():
    # CRC-32/MPEG-2 check value: "123456789" -> 0x0376E6E7; as words (big-endian bytes) here
    words = np.frombuffer(b"12345678", dtype=">u4")
    assert codec.crc32_words(words) == crc_bitwise(words)
    rng = np.random.default_rng(0)
    w = rng.integers(0, 2**32, 50, dtype=np.uint64).astype(np.uint32)
    assert codec.crc32_words(w) == crc_bitwise(w)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lowcmd_cdr_matches_cyclonedds_and_crc_matches_unitree_pack(seed):
    rng = np.random.default_rng(seed)
    cmd = random_cmd(rng)
    ref = idl_cmd(cmd)
    assert codec.encode_lowcmd(cmd) == ref.serialize()
    back = codec.decode_lowcmd(ref.serialize())
    for f in ("mode", "q", "dq", "tau", "kp", "kd", "reserve"):
        np.testing.assert_array_equal(getattr(back.motor_cmd, f), getattr(cmd.motor_cmd, f))
    assert (back.mode_pr, back.mode_machine) == (cmd.mode_pr, cmd.mode_machine)
    packed = unitree_pack_cmd(ref)
    assert len(packed) == 1004
    assert codec.lowcmd_crc(cmd) == crc_bitwise(np.frombuffer(packed, dtype="<u4")[:-1])


@pytest.mark.parametrize("seed", [0, 1])
def test_lowstate_cdr_matches_cyclonedds_and_crc_matches_unitree_pack(seed):
    rng = np.random.default_rng(seed)
    st = random_state(rng)
    ref = idl_state(st)
    assert codec.encode_lowstate(st) == ref.serialize()
    back = codec.decode_lowstate(ref.serialize())
    np.testing.assert_array_equal(back.motor_state.temperature, st.motor_state.temperature)
    np.testing.assert_array_equal(back.imu_state.quaternion, st.imu_state.quaternion)
    assert back.tick == st.tick and back.imu_state.temperature == st.imu_state.temperature
    packed = unitree_pack_state(ref)
    assert len(packed) == 2092
    assert codec.lowstate_crc(st) == crc_bitwise(np.frombuffer(packed, dtype="<u4")[:-1])


@pytest.mark.parametrize("kind", ["cmd", "state"])
def test_one_pack_encode_and_wire_crc_check_match_unitree(kind):
    """The 500 Hz path packs once and checks CRCs from the wire bytes: the same bytes as
    cyclonedds with Unitree's CRC, and a flipped byte anywhere in the payload is caught."""
    rng = np.random.default_rng(7)
    msg, pack, to_idl = ((random_cmd(rng), unitree_pack_cmd, idl_cmd) if kind == "cmd"
                         else (random_state(rng), unitree_pack_state, idl_state))
    encode, decode = ((codec.encode_lowcmd_with_crc, codec.decode_lowcmd_checked) if kind == "cmd"
                      else (codec.encode_lowstate_with_crc, codec.decode_lowstate_checked))
    wire = encode(msg)
    assert msg.crc == crc_bitwise(np.frombuffer(pack(to_idl(msg)), dtype="<u4")[:-1])
    assert wire == to_idl(msg).serialize()
    back, ok = decode(wire)
    assert ok and back.crc == msg.crc
    layout = codec.CMD_WIRE if kind == "cmd" else codec.STATE_WIRE
    payload = np.setdiff1d(layout.cdr_idx, layout.cdr.fields["crc"][1])  # field bytes (CDR padding is not sent to the CRC)
    for i in rng.choice(payload, 20, replace=False) + 4:  # + the encapsulation header
        bad = bytearray(wire)
        bad[i] ^= 0x10
        assert not decode(bytes(bad))[1]


def test_truncated_longer_or_big_endian_bytes_are_rejected():
    """The messages have no sequences: a payload of any other length than the message's is malformed, a CRC-valid
    body with bytes after it included."""
    data = codec.encode_lowcmd_with_crc(LowCmd())
    assert codec.decode_lowcmd_checked(data)[1]
    for bad in (data[:100], data + b"\x00" * 4, data + data):
        with pytest.raises(codec.WireError, match="bytes, expected 1004"):
            codec.decode_lowcmd_checked(bad)
    state = codec.encode_lowstate_with_crc(LowState())
    with pytest.raises(codec.WireError, match="expected 2092"):
        codec.decode_lowstate_checked(state + b"\x00" * 8)
    with pytest.raises(codec.WireError, match="encapsulation"):
        codec.decode_lowcmd(b"\x00\x00" + data[2:])


def _odometry_reference(t, pos, vel, wz, imu, mode=1):
    """The same odometry message built through the IDL classes (cyclonedds serialises it)."""
    sec = int(t)
    f = [float(x) for x in np.float32(pos)]
    return idl.SportModeState_(
        idl.TimeSpec_(sec, int((t - sec) * 1e9)), 0,
        idl.GoIMUState_(*([float(x) for x in getattr(imu, k)] for k in ("quaternion", "gyroscope", "accelerometer",
                                                                          "rpy")), 0),
        mode, 0.0, 0, 0.0, f, f[2], [float(x) for x in np.float32(vel)], wz, [0.0] * 4, [0] * 4, [0.0] * 12,
        [0.0] * 12, [idl.PathPoint_(0, 0, 0, 0, 0, 0, 0) for _ in range(10)])


def test_odometry_cdr_matches_cyclonedds():
    rng = np.random.default_rng(3)
    st = LowState()
    st.imu_state.quaternion[:] = rng.normal(size=4)
    st.imu_state.rpy[:] = rng.normal(size=3)
    pos, vel = rng.normal(size=3), rng.normal(size=3)
    data = codec.OdometryEncoder().encode(12.25, pos, vel, 0.3, st.imu_state)
    assert data == _odometry_reference(12.25, pos, vel, 0.3, st.imu_state).serialize()
    back = idl.SportModeState_.deserialize(data)
    np.testing.assert_allclose(back.position, np.float32(pos))


def test_odometry_encoder_writes_the_whole_message_each_time():
    """The sim server's odometry encoder (the fields it fills, into a zeroed body) against cyclonedds' serialiser of
    the same message, twice in a row with different values (nothing of the first message stays)."""
    rng = np.random.default_rng(8)
    enc = codec.OdometryEncoder()
    for t, mode in ((3.75, 1), (1234.002, 0)):
        st = LowState()
        for f in ("quaternion", "gyroscope", "accelerometer", "rpy"):
            getattr(st.imu_state, f)[:] = rng.normal(size=getattr(st.imu_state, f).size)
        pos, vel, wz = rng.normal(size=3), rng.normal(size=3), float(rng.normal())
        ref = _odometry_reference(t, pos, vel, float(np.float32(wz)), st.imu_state, mode)
        assert enc.encode(t, pos, vel, wz, st.imu_state, mode=mode) == ref.serialize()


def test_sim_truth_cdr_matches_cyclonedds():
    """The sim server's ground-truth message, encoded by hand, against cyclonedds' serialiser, and read back by it."""
    rng = np.random.default_rng(4)
    qpos, qvel = rng.normal(size=36), rng.normal(size=35)
    counters = (7, 0, 3, 1, 12)
    ref = idl.SimTruth_(12.346, qpos.tolist(), qvel.tolist(), *counters)
    data = codec.encode_sim_truth(12.346, qpos, qvel, counters)
    assert data == ref.serialize()
    back = idl.SimTruth_.deserialize(data)
    np.testing.assert_array_equal(back.qvel, qvel)
    assert back.torque_clamp_steps == 12


def test_sim_server_walker_settings_take_walking_keys_only():
    """``sim-server --set``: a walking.* setting reaches its walker's config; anything else is refused by name."""
    from g1_stack.bridge.server_cli import walking_config
    from models.config import ConfigError

    assert walking_config([]).ik.period_ticks == 3
    assert walking_config(["walking.ik.period_ticks=1"]).ik.period_ticks == 1
    with pytest.raises(ConfigError, match="ik.com_cost"):
        walking_config(["ik.com_cost=3"])
    with pytest.raises(ConfigError, match="period_ticks"):
        walking_config(["walking.ik.period_ticks=0"])


def test_realtime_priority_sets_this_thread_only_or_says_it_was_refused():
    """``--rt-priority``: the calling thread goes under SCHED_FIFO (others keep their scheduler), or, without the
    privilege, stays and the answer says it was refused; out-of-range priorities are an error naming the flag."""
    import os
    import threading

    from g1_stack.bridge.timing import realtime_priority

    assert realtime_priority(0) == "normal"
    for bad in (-1, 100):
        with pytest.raises(ValueError, match="--rt-priority"):
            realtime_priority(bad)
    seen = {}

    def loop_thread():
        seen["answer"] = realtime_priority(10)
        seen["policy"] = os.sched_getscheduler(0)

    t = threading.Thread(target=loop_thread)
    t.start()
    t.join()
    if seen["answer"] == "SCHED_FIFO 10":
        assert seen["policy"] == os.SCHED_FIFO
    else:
        assert "refused" in seen["answer"] and seen["policy"] != os.SCHED_FIFO
    assert os.sched_getscheduler(0) != os.SCHED_FIFO  # the test's own thread is untouched


def test_rt_priority_is_for_a_robot_over_dds_and_in_range():
    """``run/deploy --rt-priority``: only with ``--robot dds`` (the in-process simulator keeps no wall-clock rate),
    1-99; each refusal names the flag."""
    from g1_stack.robot.factory import RobotOptions

    assert RobotOptions(backend="dds", rt_priority=50).rt_priority == 50
    with pytest.raises(ValueError, match="--rt-priority: a robot over DDS only"):
        RobotOptions(backend="sim", rt_priority=50)
    with pytest.raises(ValueError, match="--rt-priority: must be 1-99"):
        RobotOptions(backend="dds", rt_priority=100)
