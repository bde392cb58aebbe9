"""``g1-stack sim-server``: build the scene (a scenario's, or a flat floor) and serve it over DDS."""

from __future__ import annotations

import json
from pathlib import Path

from ..scenario import load_scenario
from ..sim.scene import FlatParams, generate_scene
from ..sim.world import build_world
from .sim_server import ServerConfig, SimServer
from .timing import check_rt_priority


def scenario_scene(scenario: str, seed: int):
    if not scenario:
        return generate_scene("flat", FlatParams(), seed)
    scn = load_scenario(scenario)
    return scn.scene.build(seed)


def walking_config(overrides: list[str]):
    """The loco controller's walker: the defaults with ``walking.*`` overrides (``--set``)."""
    from control.locomotion.walking import WalkingConfig
    from models.config import ConfigError, apply_overrides, from_dict

    bad = [o for o in overrides if not o.startswith("walking.")]
    if bad:
        raise ConfigError(f"--set {bad[0]!r}: the sim server takes walking.* settings only (its walker's)")
    return from_dict(WalkingConfig, apply_overrides({}, overrides).get("walking", {}), "walking")


def serve(a) -> int:
    walking = walking_config(a.set)
    check_rt_priority(a.rt_priority)
    scene = scenario_scene(a.scenario, a.seed)
    world = build_world(scene)
    cfg = ServerConfig(watchdog_s=a.watchdog_s, start_fsm=a.start_fsm, rt_priority=a.rt_priority)
    srv = SimServer(world, a.domain, a.iface or None, scene.robot_start_xy_yaw, cfg, walking=walking)
    if not a.quiet:
        print(f"[sim-server] serving the G1 ({a.scenario or 'flat floor'}, seed {a.seed}) on DDS domain {a.domain}, "
              f"interface {a.iface or 'auto'}: rt/lowstate at {cfg.rate_hz:.0f} Hz, rt/lowcmd + rt/arm_sdk (CRC "
              f"checked), loco RPC 'sport'; Ctrl-C stops", flush=True)
    stats = srv.run(a.duration, Path(a.stats) if a.stats else None, quiet=a.quiet)
    print(json.dumps(stats, indent=2))
    warn = srv.timer.warning()
    if warn:
        print(f"[sim-server] WARNING {warn}")
    return 0
