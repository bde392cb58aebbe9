"""``g1-stack bench bridge``: what the DDS bridge costs and achieves on this machine.

- codec: encode / decode / CRC per message, the numpy codecs beside cyclonedds' own
  serialiser (ratio from the same run);
- round trip: a LowCmd_ sent to an echo process on loopback and back, at 500 Hz;
- closed loop: the sim server (subprocess) and the stack's standing controller over DDS
  (DdsRobot + safety layer) for ``seconds``: achieved LowState and LowCmd rates, the
  server's loop rate and jitter, the client's control loop period.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ..bench import timeit
from models.g1.messages import LowCmd, LowState
from . import codec, idl
from .dds import BytesReader, BytesWriter, participant

PING, PONG = "bench/ping", "bench/pong"


def echo_main(domain: int, seconds: float) -> None:
    """The echo end of the round-trip measurement (run as a subprocess)."""
    dp = participant(domain, "lo")
    r = BytesReader(dp, PING, idl.LowCmd_)
    w = BytesWriter(dp, PONG, idl.LowCmd_)
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        for data in r.take():
            w.write(data)
        time.sleep(0.0001)


def _codec_costs() -> dict:
    cmd, st = LowCmd(), LowState()
    ref_cmd, ref_st = idl.zero_lowcmd(), idl.zero_lowstate()
    b_cmd, b_st = codec.encode_lowcmd(cmd), codec.encode_lowstate(st)
    res = {
        "encode_lowcmd_us": timeit(lambda: codec.encode_lowcmd(cmd), 2000)["median_us"],
        "decode_lowstate_us": timeit(lambda: codec.decode_lowstate(b_st), 2000)["median_us"],
        "encode_lowstate_us": timeit(lambda: codec.encode_lowstate(st), 2000)["median_us"],
        "decode_lowcmd_us": timeit(lambda: codec.decode_lowcmd(b_cmd), 2000)["median_us"],
        "crc_lowcmd_us": timeit(lambda: codec.lowcmd_crc(cmd), 2000)["median_us"],
        "crc_lowstate_us": timeit(lambda: codec.lowstate_crc(st), 2000)["median_us"],
        # what the 500 Hz loops run: one pack with the CRC, and the CRC checked from the wire bytes
        "crc_and_encode_lowcmd_us": timeit(lambda: (codec.lowcmd_crc(cmd), codec.encode_lowcmd(cmd)), 2000)["median_us"],
        "encode_lowcmd_with_crc_us": timeit(lambda: codec.encode_lowcmd_with_crc(cmd), 2000)["median_us"],
        "decode_and_crc_lowstate_us": timeit(lambda: codec.lowstate_crc(codec.decode_lowstate(b_st)), 2000)["median_us"],
        "decode_lowstate_checked_us": timeit(lambda: codec.decode_lowstate_checked(b_st), 2000)["median_us"],
        "cyclonedds_serialize_lowstate_us": timeit(ref_st.serialize, 300)["median_us"],
        "cyclonedds_deserialize_lowstate_us": timeit(lambda: idl.LowState_.deserialize(b_st), 300)["median_us"],
        "cyclonedds_serialize_lowcmd_us": timeit(ref_cmd.serialize, 300)["median_us"],
    }
    res["speedup_lowstate_decode"] = res["cyclonedds_deserialize_lowstate_us"] / res["decode_lowstate_us"]
    return {k: round(v, 2) for k, v in res.items()}


def _round_trip(domain: int, n: int = 1000) -> dict:
    proc = subprocess.Popen([sys.executable, "-c", f"from g1_stack.bridge.bench import echo_main; "
                             f"echo_main({domain}, 60.0)"])
    try:
        dp = participant(domain, "lo")
        w = BytesWriter(dp, PING, idl.LowCmd_)
        r = BytesReader(dp, PONG, idl.LowCmd_)
        t_end = time.monotonic() + 30
        while (w.matched() == 0 or r.publishers() == 0) and time.monotonic() < t_end:
            time.sleep(0.05)
        cmd = LowCmd()
        rtt = []
        for i in range(n):
            cmd.reserve[0] = i
            cmd.crc = codec.lowcmd_crc(cmd)
            t0 = time.perf_counter()
            w.write(codec.encode_lowcmd(cmd))
            got = False
            while not got and time.perf_counter() - t0 < 0.05:
                for data in r.take():
                    got = got or codec.decode_lowcmd(data).reserve[0] == i
            if got:
                rtt.append(time.perf_counter() - t0)
            time.sleep(max(0.0, 0.002 - (time.perf_counter() - t0)))
        a = np.array(rtt) * 1e6
        return {"n": n, "received": len(rtt), "rtt_us_p50": round(float(np.median(a)), 1),
                "rtt_us_p99": round(float(np.percentile(a, 99)), 1), "rtt_us_max": round(float(a.max()), 1)}
    finally:
        proc.kill()
        proc.wait()


def _closed_loop(domain: int, seconds: float, out_dir: Path) -> dict:
    from control.kinematics import build_pin_model
    from control.reach import ReachController
    from ..robot.safety import SafetyConfig, SafetyLayer
    from ..sim.scene import FlatParams, generate_scene
    from ..sim.world import build_world
    from .dds_robot import DdsRobot
    from .timing import LoopTimer

    stats = out_dir / "sim_server_stats.json"
    proc = subprocess.Popen([sys.executable, "-m", "g1_stack.cli", "sim-server", "--domain", str(domain), "--iface",
                             "lo", "--duration", str(seconds + 8), "--quiet", "--stats", str(stats)],
                            stdout=subprocess.DEVNULL)
    try:
        world = build_world(generate_scene("flat", FlatParams(), 0))
        raw = DdsRobot(domain, "lo", world=world, connect_timeout_s=30.0)
        robot = SafetyLayer(raw, SafetyConfig(gain_ramp_s=0.0))
        ctrl = ReachController(build_pin_model(), world.joints, world.model, [], 0.002)
        ctrl.reset(robot.read(), (0.0, 0.0, 0.0))
        timer = LoopTimer("client", 500.0)
        s0, t0 = raw.states, time.monotonic()
        t_end = robot.time_s + seconds
        while robot.time_s < t_end:
            st = robot.read()
            robot.write(ctrl.step(st, robot.time_s))
            robot.advance(0.002)
            timer.tick()
        wall = time.monotonic() - t0
        standing = raw.data is not None and float(raw.data.qpos[2]) > 0.6  # ground truth, at the end of the loop
        client = {"lowstate_rx_hz": round((raw.states - s0) / wall, 1), "lowcmd_tx_hz": round(raw.cmds_sent / wall, 1),
                  "bad_crc_states": raw.bad_crc_states, "loop": timer.summary()}
    finally:
        proc.wait(timeout=seconds + 30)
    server = json.loads(stats.read_text())
    return {"seconds": seconds, "client": client, "server_loop": server["loop"], "server_counters": server["counters"],
            "robot_standing": standing}


def _server_walking(domain: int, seconds: float, out_dir: Path, vx: float = 0.3, walking: list[str] | None = None,
                    rt_priority: int = 0) -> dict:
    """The sim server with its loco controller walking at ``vx`` (SetVelocity, re-sent every 0.2 s as a G1 owner's
    script does) while a client reads every ``rt/lowstate`` sample: the server's loop over its last ``seconds``
    (rate, period, overruns over 1.5 periods), the samples the client received and the ticks it missed."""
    from .dds import TOPIC_LOWSTATE
    from .loco_rpc import LocoClient, VelocityStreamer

    stats = out_dir / "sim_server_walking_stats.json"
    warmup_s = 3.0  # connecting and starting to walk; the server's timer keeps the last 60 s of periods
    proc = subprocess.Popen([sys.executable, "-m", "g1_stack.cli", "sim-server", "--domain", str(domain), "--iface",
                             "lo", "--duration", str(seconds + warmup_s), "--quiet", "--stats", str(stats)]
                            + [f"--set={o}" for o in walking or []] + ["--rt-priority", str(rt_priority)],
                            stdout=subprocess.DEVNULL)
    try:
        dp = participant(domain, "lo")
        r = BytesReader(dp, TOPIC_LOWSTATE, idl.LowState_, depth=256)
        t_end = time.monotonic() + 60
        while not r.take() and time.monotonic() < t_end:
            time.sleep(0.01)
        streamer = VelocityStreamer(LocoClient(dp))
        streamer.set(vx, 0.0, 0.0)
        t_end = time.monotonic() + warmup_s - 1.0
        while time.monotonic() < t_end:
            r.take(256)
            time.sleep(0.001)
        ticks, bad = [], 0
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            for data in r.take(256):
                st, ok = codec.decode_lowstate_checked(data)
                bad += not ok
                ticks.append(int(st.tick))
            time.sleep(0.001)
        streamer.stop()
    finally:
        proc.wait(timeout=seconds + 60)
    server = json.loads(stats.read_text())
    steps = np.diff(np.array(ticks, int))  # 2 ms a state
    return {"seconds": seconds, "vx": vx, "server_loop": server["loop"], "fsm": server["fsm"],
            "walked_m": round(float(np.hypot(*server["base_xy_m"])), 2),  # ground truth, from the start at (0, 0)
            "client": {"samples": len(ticks), "bad_crc": bad, "rate_hz": round(len(ticks) / seconds, 1),
                       "ticks_missed": int(np.sum(np.maximum(steps // 2 - 1, 0))), "ticks_in_order": bool(np.all(steps > 0))},
            "command_limiter": server.get("command_limiter"), "scheduler": server.get("scheduler")}


def run_bridge_bench(out_dir: Path, seconds: float = 5.0, walking_s: float = 60.0,
                     walking: list[str] | None = None, rt_priority: int = 0) -> dict:
    """``walking``: ``walking.*`` settings of the sim server's walker for the walking measurement; ``rt_priority``:
    its loop's SCHED_FIFO priority (0: the normal scheduler)."""
    from .server_cli import walking_config
    from .timing import check_rt_priority

    check_rt_priority(rt_priority)  # bad settings fail here, before any traffic
    walking_config(walking or [])
    out_dir.mkdir(parents=True, exist_ok=True)
    base = 150 + os.getpid() % 60
    res = {"codec": _codec_costs(), "round_trip": _round_trip(base), "closed_loop": _closed_loop(base + 1, seconds, out_dir)}
    if walking_s > 0:
        res["server_walking"] = {**_server_walking(base + 2, walking_s, out_dir, walking=walking,
                                                   rt_priority=rt_priority),
                                 "walking_settings": list(walking or [])}
    (out_dir / "bridge_bench.json").write_text(json.dumps(res, indent=2))
    return res


def format_bridge_bench(r: dict) -> str:
    c, rt, cl = r["codec"], r["round_trip"], r["closed_loop"]
    sl, cli = cl["server_loop"], cl["client"]
    return "\n".join([
        "DDS bridge on this machine (loopback)",
        f"  codec  LowState decode {c['decode_lowstate_us']:.0f} us (cyclonedds {c['cyclonedds_deserialize_lowstate_us']:.0f} us, "
        f"{c['speedup_lowstate_decode']:.0f}x), encode {c['encode_lowstate_us']:.0f} us; LowCmd encode "
        f"{c['encode_lowcmd_us']:.0f} us; CRC LowCmd {c['crc_lowcmd_us']:.0f} us, LowState {c['crc_lowstate_us']:.0f} us",
        f"  500 Hz path  LowCmd CRC + encode in one pack {c['encode_lowcmd_with_crc_us']:.0f} us (two packs "
        f"{c['crc_and_encode_lowcmd_us']:.0f} us); LowState decode + CRC from the wire bytes "
        f"{c['decode_lowstate_checked_us']:.0f} us (with a repack {c['decode_and_crc_lowstate_us']:.0f} us)",
        f"  round trip LowCmd at 500 Hz: p50 {rt['rtt_us_p50']:.0f} us, p99 {rt['rtt_us_p99']:.0f} us, max "
        f"{rt['rtt_us_max']:.0f} us ({rt['received']}/{rt['n']} returned)",
        f"  closed loop {cl['seconds']:.0f} s: server {sl['rate_hz']:.0f} Hz (p99 period {sl['period_ms_p99']} ms, "
        f"{sl['overruns']} overruns); client rx LowState {cli['lowstate_rx_hz']:.0f} Hz, tx LowCmd "
        f"{cli['lowcmd_tx_hz']:.0f} Hz, loop p99 {cli['loop'].get('period_ms_p99')} ms; dropped "
        f"{cl['server_counters']['dropped']}, standing {cl['robot_standing']}",
    ] + ([_walking_line(r["server_walking"])] if "server_walking" in r else []))


def _walking_line(w: dict) -> str:
    sl, c = w["server_loop"], w["client"]
    pct = 100.0 * sl["overruns"] / max(sl["ticks"] - 1, 1)
    settings = f" with {', '.join(w['walking_settings'])}" if w.get("walking_settings") else ""
    settings += f", its loop {w['scheduler']}" if w.get("scheduler") not in (None, "normal") else ""
    return (f"  sim server walking {w['vx']} m/s{settings} (FSM {w['fsm']}, {w['walked_m']} m), {w['seconds']:.0f} s: "
            f"{sl['rate_hz']:.0f} Hz, period "
            f"p50 {sl['period_ms_p50']} ms p99 {sl['period_ms_p99']} ms max {sl['period_ms_max']} ms, overruns "
            f"{sl['overruns']} ({pct:.2f} %); a 0.10.2 client read {c['samples']} samples ({c['rate_hz']:.0f} Hz, "
            f"{c['ticks_missed']} ticks missed, {c['bad_crc']} bad CRC)")
