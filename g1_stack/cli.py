"""``g1-stack`` command line: run, validate, sweep, bench."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def _cmd_run(a) -> int:
    from .runner import run_one

    m = run_one(a.scenario, a.seed, a.out, a.set, video=a.video, viewer=a.viewer)
    keys = ["success", "fell", "collisions", "min_clearance_m", "hand_pos_error_m", "hand_ori_error_rad",
            "real_time_factor", "wall_time_s", "ik_reason"]
    print(json.dumps({k: m[k] for k in keys if k in m}, indent=2))
    print(f"wrote {Path(a.out) / 'metrics.json'}" + (f" and {Path(a.out) / 'video.mp4'}" if a.video else ""))
    return 0


def _cmd_validate(a) -> int:
    from .runner import format_summary, parse_seeds, validate

    s = validate(a.scenario, parse_seeds(a.seeds), Path(a.out), a.set, a.jobs)
    print(format_summary(s))
    print(f"wrote {Path(a.out) / 'summary.json'}")
    return 0


def _cmd_sweep(a) -> int:
    from .runner import parse_seeds, sweep

    rows = sweep(a.scenario, a.set, parse_seeds(a.seeds), Path(a.out), a.base, a.jobs)
    keys = list(rows[0].keys())
    show = [k for k in keys if k in ("success_rate", "hand_pos_error_m_mean", "min_clearance_m_mean",
                                      "real_time_factor_mean") or "." in k]
    print("  ".join(f"{k:>24}" for k in show))
    for r in rows:
        print("  ".join(f"{r[k]:>24.4g}" if isinstance(r[k], float) else f"{str(r[k]):>24}" for k in show))
    print(f"wrote {Path(a.out) / 'sweep.csv'} and {Path(a.out) / 'sweep.png'}")
    return 0


def _cmd_bench(a) -> int:
    from .bench import format_bench, run_bench

    res = run_bench(Path(a.out), a.scenario, a.seeds)
    print(format_bench(res))
    print(f"wrote {Path(a.out) / 'bench.json'}")
    return 0


def _cmd_tune_gains(a) -> int:
    from control.gains import derive_gains, format_gains

    from .sim.scene import FlatParams, generate_scene
    from .sim.world import build_world

    world = build_world(generate_scene("flat", FlatParams(), 0))
    qpos = world.model.key_qpos[world.model.key("stand").id]
    rows = derive_gains(world.model, qpos, a.omega_hz, a.zeta, a.reflected_only)
    print(format_gains(rows, a.omega_hz, a.zeta, a.reflected_only))
    return 0


def _cmd_tune_step(a) -> int:
    from .tune import step_response

    s = step_response(a.joint, a.step, Path(a.out), a.kp, a.kd)
    print(json.dumps(s, indent=2))
    print(f"wrote {Path(a.out) / f'step_{a.joint}.png'} and .json")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="g1-stack", description="Whole-body execution stack for the Unitree G1")
    sub = p.add_subparsers(dest="cmd", required=True)

    r = sub.add_parser("run", help="run one scenario seed closed loop; writes OUT/metrics.json")
    r.add_argument("scenario")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--out", required=True)
    r.add_argument("--video", action="store_true", help="write OUT/video.mp4 and OUT/reach.png")
    r.add_argument("--viewer", action="store_true", help="open MuJoCo's interactive viewer (needs a display)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario field")
    r.set_defaults(fn=_cmd_run)

    v = sub.add_parser("validate", help="run many seeds; writes OUT/seed_<N>/ and OUT/summary.json")
    v.add_argument("scenario")
    v.add_argument("--seeds", required=True, help="A:B (A included, B excluded)")
    v.add_argument("--out", required=True)
    v.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    v.add_argument("--jobs", type=int, default=None, help="worker processes (default: min(cores, 2))")
    v.set_defaults(fn=_cmd_validate)

    s = sub.add_parser("sweep", help="grid over settings; writes OUT/sweep.csv and OUT/sweep.png")
    s.add_argument("scenario")
    s.add_argument("--set", action="append", required=True, metavar="KEY=V1,V2,...")
    s.add_argument("--base", action="append", default=[], metavar="KEY=VALUE", help="fixed overrides")
    s.add_argument("--seeds", required=True)
    s.add_argument("--out", required=True)
    s.add_argument("--jobs", type=int, default=None)
    s.set_defaults(fn=_cmd_sweep)

    b = sub.add_parser("bench", help="timings and real-time factors; writes OUT/bench.json")
    b.add_argument("--out", default="runs/bench")
    b.add_argument("--scenario", default="scenarios/pregrasp_table.yaml")
    b.add_argument("--seeds", type=int, default=3, help="reach runs for the real-time factor")
    b.set_defaults(fn=_cmd_bench)
    t = sub.add_parser("tune", help="gain tools: derived PD gains, joint step response")
    tsub = t.add_subparsers(dest="tune_cmd", required=True)
    tg = tsub.add_parser("gains", help="print kp/kd derived from joint inertia, natural frequency and damping")
    tg.add_argument("--omega-hz", type=float, default=4.0)
    tg.add_argument("--zeta", type=float, default=0.7)
    tg.add_argument("--reflected-only", action="store_true", help="use the motor armature alone as J")
    tg.set_defaults(fn=_cmd_tune_gains)
    ts = tsub.add_parser("step", help="step one joint's target on the standing robot; plot and metrics")
    ts.add_argument("--joint", required=True)
    ts.add_argument("--step", type=float, default=0.2, help="[rad]")
    ts.add_argument("--kp", type=float, default=None)
    ts.add_argument("--kd", type=float, default=None)
    ts.add_argument("--out", default="runs/tune")
    ts.set_defaults(fn=_cmd_tune_step)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from .config import ConfigError

    try:
        return args.fn(args)
    except (ConfigError, ValueError, FileNotFoundError) as e:
        print(f"g1-stack {args.cmd}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
