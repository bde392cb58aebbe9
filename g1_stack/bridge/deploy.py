"""``g1-stack deploy SCENARIO --robot dds --domain 0 --iface <nic>``: the scenario's controller
on a robot over DDS, behind the safety layer.

Dry run by default: subscribes only (no command writer exists), runs the controller on the
robot's real LowState and prints what it would have sent. ``--live`` asks for confirmation
(or ``--yes``), then follows this start order:

1. preflight (``doctor``): interface, domain, CRC, mode_machine, no other publisher, FSM;
2. damping at the measured angles for ``PRELUDE_S`` (a steady stream first);
3. the controller starts; the safety layer ramps gains from damping over ``--gain-ramp-s``
   (default 1 s; with ``--takeover`` from a robot its own controller holds standing, the
   prelude is skipped and the ramp defaults to 0: the stack's gains replace the robot's at once);
4. when the scenario ends: gains fade to damping over ``RAMP_OUT_S``, damping held, stop.

Ctrl-C at any time is the e-stop: damping at once, held for ``PRELUDE_S``, exit status 130.
"""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path

from ..robot.factory import RobotOptions
from ..runner import run_one
from .doctor import run_checks
from .loco_rpc import FSM_DAMP, FSM_ZERO_TORQUE

PRELUDE_S = 0.3
RAMP_OUT_S = 1.0


def _confirm(a) -> bool:
    if a.yes:
        return True
    if not sys.stdin.isatty():
        print("deploy --live: needs confirmation; run it in a terminal or add --yes", file=sys.stderr)
        return False
    ans = input(f"LIVE: send rt/lowcmd to the robot on domain {a.domain}, interface {a.iface}. "
                f"Robot on a gantry or in a clear area, e-stop at hand? Type 'yes': ")
    return ans.strip() == "yes"


def deploy(a) -> int:
    if not a.iface:
        raise ValueError("deploy needs --iface: the NIC wired to the robot (lo for the sim server)")
    checks, info = run_checks(a.domain, a.iface)
    checks.print()
    if checks.failed:
        print("deploy: preflight failed; nothing was sent", file=sys.stderr)
        return 1
    fsm = info.get("fsm")
    if a.live and not a.arm_sdk and fsm not in (None, FSM_DAMP, FSM_ZERO_TORQUE) and not a.takeover:
        print(f"deploy: the robot's own controller is active (FSM {fsm}); rt/lowcmd would override it at once. "
              f"Put the robot in damping / debug mode first, or add --takeover (gantry or sim only)", file=sys.stderr)
        return 1
    if a.live and not _confirm(a):
        print("deploy: not confirmed; nothing was sent")
        return 1
    out = Path(a.out)
    holder: dict = {}

    takeover = a.live and (a.arm_sdk or fsm not in (None, FSM_DAMP, FSM_ZERO_TORQUE))
    ramp = a.gain_ramp_s if a.gain_ramp_s is not None else (0.0 if takeover else 1.0)

    def on_create(robot):
        holder["robot"] = robot
        if a.live and not takeover:  # from damping: a steady damping stream first, then the gain ramp
            robot.hold_damping(PRELUDE_S)

    def estop(signum, frame):
        r = holder.get("robot")
        if r is not None:
            r.estop("Ctrl-C")
        raise KeyboardInterrupt

    opts = RobotOptions(backend="dds", domain=a.domain, iface=a.iface, safety=True, dry_run=not a.live,
                        arm_sdk=a.arm_sdk, on_create=on_create)
    overrides = list(a.set) + [f"safety.gain_ramp_s={ramp}"]
    old = signal.signal(signal.SIGINT, estop)
    code = 0
    metrics = None
    try:
        metrics = run_one(a.scenario, a.seed, str(out), overrides, robot_opts=opts)
        if a.live:
            holder["robot"].ramp_out(RAMP_OUT_S)
            holder["robot"].hold_damping(PRELUDE_S)
    except KeyboardInterrupt:
        r = holder.get("robot")
        if r is not None:
            r.hold_damping(PRELUDE_S)
        print("deploy: E-STOP (Ctrl-C): damping sent", file=sys.stderr)
        code = 130
    finally:
        signal.signal(signal.SIGINT, old)
    r = holder.get("robot")
    loop = r.timer.summary() if r is not None else None
    warn = r.timer.warning() if r is not None else None
    if warn:
        print(f"deploy: WARNING {warn}", file=sys.stderr)
    report = {"live": bool(a.live), "preflight": info, "estop": code == 130, "control_loop": loop,
              "safety": r.report() if r is not None else None,
              "would_send": r.would_send if r is not None and not a.live else None,
              "cmds_sent": r.cmds_sent if r is not None else 0,
              "metrics": {k: metrics[k] for k in ("success", "hand_pos_error_m", "ground_truth", "real_time_factor")
                          if k in metrics} if metrics else None}
    out.mkdir(parents=True, exist_ok=True)
    (out / "deploy.json").write_text(json.dumps(report, indent=2))
    if not a.live and r is not None:
        w = r.would_send
        print(f"DRY RUN: nothing was sent. It would have sent {w['n']} LowCmd on {r.topic} "
              f"({w.get('enabled_motors', 0)} motors enabled, max |kp| {w.get('max_abs_kp')}, "
              f"max |tau| {w.get('max_abs_tau')} N m). Re-run with --live to send.")
    print(f"wrote {out / 'deploy.json'}")
    return code
