"""``g1-stack deploy SCENARIO --domain 0 --iface <nic>`` (and ``g1-stack run --robot dds``): the scenario's controller
on a robot over DDS, behind the safety layer, in one guarded path.

Dry run by default: subscribes only (no command writer exists), runs the controller on the robot's real LowState
and prints what it would have sent. ``--live`` (``run --robot dds`` is always live) follows this order:

1. preflight (``doctor``): interface, domain, CRC, mode_machine, one LowState publisher, no other command writer, the
   robot's own motion control released (motion switcher) and its loco FSM known and passive (or ``--takeover``);
2. confirmation (a typed "yes", or ``--yes``);
3. damping at the measured angles for ``PRELUDE_S`` (a steady stream first);
4. the controller runs; the safety layer ramps gains from damping over ``--gain-ramp-s`` (default 1 s, with
   ``--takeover`` too) and the DDS backend's own watchdog thread damps the robot whenever the controller's writes stop;
5. however the run ends (done, Ctrl-C, SIGTERM, SIGHUP, the robot not answering, an untrustworthy stream, an
   exception): in high-level mode the loco controller told to stand (velocity 0); damping at the measured angles for
   ``HOLD_S`` (after a fade from the controller's gains when it ended normally), then on ``rt/arm_sdk`` the blend
   weight ramped to 0; ``deploy.json`` says how it ended.

Exit status: 0 done, 1 preflight / not confirmed / robot fault / exception, 128 + signal for a signal (130 Ctrl-C).
"""

from __future__ import annotations

import signal
import sys
import traceback
from pathlib import Path

from models.config import to_dict

from .. import atomic
from ..provenance import provenance
from ..robot.factory import RobotOptions
from .doctor import run_checks
from .loco_rpc import FSM_DAMP, FSM_START, FSM_ZERO_TORQUE

PRELUDE_S = 0.3
RAMP_OUT_S = 1.0
HOLD_S = 0.5
SIGNALS = {signal.SIGINT: "sigint", signal.SIGTERM: "sigterm", signal.SIGHUP: "sighup"}


class Stopped(BaseException):
    """A signal asked the run to end (raised in the main thread by the handler)."""

    def __init__(self, signum: int):
        super().__init__(SIGNALS.get(signum, str(signum)))
        self.signum = signum


def _confirm(a) -> bool:
    if getattr(a, "yes", False):
        return True
    if not sys.stdin.isatty():
        print("live: needs confirmation; run it in a terminal or add --yes", file=sys.stderr)
        return False
    ans = input(f"LIVE: send commands to the robot on domain {a.domain}, interface {a.iface}. "
                f"Robot on a gantry or in a clear area, e-stop at hand? Type 'yes': ")
    return ans.strip() == "yes"


def _ownership(a, info: dict) -> str | None:
    """Why the robot is not ours to command (None: it is)."""
    if _highlevel(a):
        fsm = info.get("fsm")
        if fsm != FSM_START:
            return (f"--mode highlevel walks through the robot's own loco controller, which must be started "
                    f"(FSM {FSM_START}); it reports {fsm} (None: its service did not answer). Start it from the "
                    f"remote, or `LocoClient.start()`")
        return None
    if a.arm_sdk:
        return None  # arm_sdk blends with the robot's own controller by design
    mode = info.get("motion_mode")
    if mode and not a.takeover:
        return (f"the robot's motion control mode {mode!r} is active (motion switcher); release it first "
                f"(`g1-stack doctor --release`), or add --takeover (gantry or sim only)")
    fsm = info.get("fsm")
    if fsm is None and info.get("motion_mode") is None and not a.takeover:
        return ("the robot's loco FSM is unknown (its service did not answer) and the motion switcher says nothing: "
                "nothing shows its own controller is passive; add --takeover to go ahead anyway (gantry or sim only)")
    if fsm not in (None, FSM_DAMP, FSM_ZERO_TORQUE) and not a.takeover:
        return (f"the robot's own controller is active (FSM {fsm}); rt/lowcmd would override it at once. Put the robot "
                f"in damping / debug mode first, or add --takeover (gantry or sim only)")
    return None


def _highlevel(a) -> bool:
    return getattr(a, "mode", "lowlevel") == "highlevel"


def deploy(a, live: bool | None = None) -> int:
    """The guarded path; ``live`` overrides ``a.live`` (``run --robot dds`` is live)."""
    live = bool(a.live) if live is None else live
    if not a.iface:
        raise ValueError("deploy needs --iface: the NIC wired to the robot (lo for the sim server)")
    out = Path(a.out)
    report: dict = {"live": live, "ended_by": None, "exit_code": None, "provenance": provenance()}
    checks, info = run_checks(a.domain, a.iface)
    checks.print()
    report["preflight"] = info
    why = "preflight failed" if checks.failed else (_ownership(a, info) if live else None)
    if why is None and live and not _confirm(a):
        why = "not confirmed"
    if why is not None:
        print(f"deploy: {why}; nothing was sent", file=sys.stderr)
        return _write(out, {**report, "ended_by": why, "exit_code": 1}, None)
    return _run(a, live, out, report)


def _run(a, live: bool, out: Path, report: dict) -> int:
    from ..runner import run_one
    from ..scenario import load_scenario
    from .dds_robot import RobotFault, RobotNotAnswering

    holder: dict = {}
    ramp = a.gain_ramp_s if a.gain_ramp_s is not None else 1.0

    def on_create(robot):
        holder["robot"] = robot
        if live and not a.takeover:  # from damping: a steady damping stream first, then the gain ramp
            robot.hold_damping(PRELUDE_S)

    def stop(signum, frame):
        raise Stopped(signum)

    highlevel = _highlevel(a)
    opts = RobotOptions(backend="dds", domain=a.domain, iface=a.iface, safety=True, dry_run=not live,
                        arm_sdk=a.arm_sdk or highlevel, on_create=on_create, mode="highlevel" if highlevel else "lowlevel",
                        rt_priority=a.rt_priority)
    # through rt/arm_sdk the legs and pelvis are the robot's: the reach is planned with the waist and arms only, and
    # corrected from the palm estimate where the robot's controller moved the pelvis under it
    arm = ["ik.body=arms_and_waist", "reach.max_corrections=2"] if opts.arm_sdk else []
    overrides = arm + list(a.set) + [f"safety.gain_ramp_s={ramp}"]
    scn = load_scenario(a.scenario, overrides)
    report["safety_config"] = to_dict(scn.safety)
    report["provenance"] = provenance(scn, report["provenance"]["started_utc"])
    old = {s: signal.signal(s, stop) for s in SIGNALS}
    metrics, code, ended = None, 0, "completed"
    try:
        metrics = run_one(a.scenario, a.seed, str(out), overrides, robot_opts=opts, log=getattr(a, "log", False))
    except Stopped as e:
        code, ended = 128 + e.signum, str(e)
    except RobotNotAnswering as e:
        code, ended = 1, f"robot_not_answering: {e}"
    except RobotFault as e:
        code, ended = 1, f"robot_fault: {e}"
    except Exception as e:  # noqa: BLE001 - every ending damps the robot and writes deploy.json
        code, ended = 1, f"error: {type(e).__name__}: {e}"
        atomic.write_text(out / "error.txt", traceback.format_exc())
    finally:
        for s in SIGNALS:  # the exit path runs to its end: a second signal does not cut the damping short
            signal.signal(s, signal.SIG_IGN)
        try:
            _leave(holder.get("robot"), live, None if code == 0 else ended)
        finally:
            for s, h in old.items():
                signal.signal(s, h)
    if code:
        print(f"deploy: ended by {ended}: damping sent" if live else f"deploy: ended by {ended}", file=sys.stderr)
    report.update({"ended_by": ended, "exit_code": code, "estop": code == 130})
    return _write(out, report, holder.get("robot"), metrics)


def _leave(r, live: bool, abort: str | None) -> None:
    """Leave the robot damped: fade from the controller's gains when it ended normally, an e-stop latched when
    ``abort`` says why it did not, damping held, the arm_sdk weight released; every step is tried even when one
    fails (the robot may be gone)."""
    if r is None or not live:
        return
    first = (lambda: r.estop(abort)) if abort else (lambda: r.ramp_out(RAMP_OUT_S))
    steps = [first, lambda: r.hold_damping(HOLD_S)]
    if getattr(r.robot, "walking", False):  # high-level mode: the robot's loco controller stops walking first
        steps.insert(0, r.robot.stop_walking)
    if getattr(r.robot, "arm_sdk", False):
        steps.append(lambda: r.release_arm_sdk(r.robot.arm_weight_ramp_s))
    for step in steps:
        try:
            step()
        except Exception as e:  # noqa: BLE001 - the robot not answering must not skip the rest
            print(f"deploy: while leaving the robot damped: {type(e).__name__}: {e}", file=sys.stderr)
    stop = getattr(r.robot, "stop_watchdog", None)
    if callable(stop):
        stop()


def _write(out: Path, report: dict, r, metrics: dict | None = None) -> int:
    if r is not None:
        warn = r.timer.warning()
        if warn:
            print(f"deploy: WARNING {warn}", file=sys.stderr)
        report.update({"control_loop": r.timer.summary(), "safety": r.report(), "cmds_sent": r.cmds_sent,
                       "would_send": r.would_send if not report["live"] else None})
    report["metrics"] = ({k: metrics[k] for k in ("success", "hand_pos_error_m", "ground_truth", "real_time_factor")
                          if k in metrics} if metrics else None)
    atomic.write_json(out / "deploy.json", report)
    if not report["live"] and r is not None:
        w = r.would_send
        print(f"DRY RUN: nothing was sent. It would have sent {w['n']} LowCmd on {r.topic} "
              f"({w.get('enabled_motors', 0)} motors enabled, max |kp| {w.get('max_abs_kp')}, "
              f"max |tau| {w.get('max_abs_tau')} N m). Re-run with --live to send.")
    print(f"wrote {out / 'deploy.json'}")
    return report["exit_code"] or 0
