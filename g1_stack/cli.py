"""``g1-stack`` command line: run, validate, sweep, bench."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def _info(text: str) -> None:
    """What a command did ("wrote ..."): on stderr, so stdout carries only the result."""
    print(text, file=sys.stderr)


def _add_json_arg(p, what: str) -> None:
    p.add_argument("--json", action="store_true",
                   help=f"print {what} as one JSON document on stdout; everything else goes to stderr")


def _add_scale_args(p) -> None:
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: the cores this may use)")
    p.add_argument("--backend", default="local", choices=("local", "ray"),
                   help="local: a process pool; ray: Ray tasks on the cluster RAY_ADDRESS names, else a local one "
                   "(pip install 'g1-stack[ray]'; --out on a file system every node sees)")
    p.add_argument("--shard", default="", metavar="I/N",
                   help="run only every N-th seed from the I-th (0 <= I < N), e.g. for job arrays; merge the parts")
    p.add_argument("--resume", action="store_true", help="keep an earlier run's finished seeds in --out, run the rest")
    p.add_argument("--force", action="store_true", help="delete an earlier run's results in --out first")


@contextlib.contextmanager
def _stdout_for(args):
    """``args.emit(doc, text)``: with ``--json`` the one JSON document ``doc`` goes to stdout and everything else
    printed meanwhile (by Python or by C libraries, in this process or its workers) to stderr; else ``text``."""
    if not getattr(args, "json", False):
        yield lambda doc, text: print(text)
        return
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield lambda doc, text: os.write(saved, (json.dumps(doc, indent=2, default=str) + "\n").encode())
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def _add_device_arg(p) -> None:
    p.add_argument("--device", default="auto", help="torch device: auto (a GPU when torch sees one, else the CPU), "
                   "cpu, cuda, cuda:N")


def _robot_opts(a):
    from .robot.factory import RobotOptions

    return RobotOptions(backend=a.robot, domain=a.domain, iface=a.iface or None, safety=not a.no_safety,
                        mode=a.mode, rt_priority=a.rt_priority)


def _add_robot_args(p, default_backend: str = "sim", default_domain: int = 1, default_iface: str = "lo") -> None:
    p.add_argument("--robot", default=default_backend, choices=("sim", "dds"),
                   help="sim: in-process MuJoCo; dds: a robot over DDS (the sim server or the G1)")
    p.add_argument("--domain", type=int, default=default_domain, help="DDS domain (robot 0, sim server 1)")
    p.add_argument("--iface", default=default_iface, help="network interface for DDS (lo for the sim server)")
    p.add_argument("--no-safety", action="store_true", help="bypass the safety layer (debugging only)")
    p.add_argument("--mode", default="lowlevel", choices=("lowlevel", "highlevel"),
                   help="with --robot dds: lowlevel: this stack commands the motors (rt/lowcmd); highlevel: the "
                        "robot's own loco controller walks (SetVelocity) and the arms reach through rt/arm_sdk")
    p.add_argument("--rt-priority", type=int, default=0, metavar="1-99",
                   help="with --robot dds: the control loop under SCHED_FIFO at this priority (needs CAP_SYS_NICE or "
                        "root; 0, the default: the normal scheduler)")


RUN_KEYS = ("success", "fell", "collisions", "min_clearance_m", "hand_pos_error_m", "hand_ori_error_rad",
            "vel_tracking_rms", "yaw_rate_tracking_rms", "distance_m", "max_tilt_rad", "foot_slip_m", "goal_error_m",
            "real_time_factor", "wall_time_s", "ik_reason")


def _cmd_run(a) -> int:
    from .runner import run_one

    if a.robot == "dds":  # a robot: the one guarded live path (preflight, confirmation, damping on every end)
        if a.no_safety:
            raise ValueError("--no-safety: refused with --robot dds; the safety layer is always on with a robot")
        if a.video or a.viewer:
            raise ValueError("--video/--viewer: refused with --robot dds (rendering would stall the 500 Hz loop); "
                             "record with --log and render afterwards with `g1-stack replay RUN --video`")
        from .bridge.deploy import deploy

        live = argparse.Namespace(scenario=a.scenario, seed=a.seed, out=a.out, set=a.set, domain=a.domain,
                                  iface=a.iface, arm_sdk=False, takeover=False, gain_ramp_s=None, yes=a.yes, live=True,
                                  mode=a.mode, log=a.log, rt_priority=a.rt_priority)
        code = deploy(live, live=True)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)  # as deploy: past cyclonedds' teardown
    m = run_one(a.scenario, a.seed, a.out, a.set, video=a.video, viewer=a.viewer, robot_opts=_robot_opts(a),
                log=a.log)
    a.emit(m, json.dumps({k: m[k] for k in RUN_KEYS if k in m}, indent=2))
    _info(f"wrote {Path(a.out) / 'metrics.json'}" + (f" and {Path(a.out) / 'video.mp4'}" if a.video else ""))
    return 0 if m.get("success") else 1


def _validate_code(s: dict, fail_under: float | None) -> int:
    """1 when a seed raised, or the success rate is below ``fail_under`` (without it: 1, every seed)."""
    return 1 if s["errors"] or s["success_rate"] < (1.0 if fail_under is None else fail_under) else 0


def _cmd_validate(a) -> int:
    from .runner import format_summary, parse_seeds, parse_shard, validate

    if a.fail_under is not None and not 0.0 <= a.fail_under <= 1.0:
        raise ValueError(f"--fail-under {a.fail_under}: a success rate in [0, 1]")
    s = validate(a.scenario, parse_seeds(a.seeds), Path(a.out), a.set, a.jobs, a.video, resume=a.resume,
                 force=a.force, backend=a.backend, shard=parse_shard(a.shard), log=a.log)
    a.emit(s, format_summary(s))
    _info(f"wrote {Path(a.out) / 'summary.json'}")
    code = _validate_code(s, a.fail_under)
    if code and not s["errors"]:
        _info(f"validate: success rate {s['success_rate']:.3f} is below "
              + (f"--fail-under {a.fail_under}" if a.fail_under is not None else "1 (every seed; --fail-under RATE)"))
    return code


def _cmd_replay(a) -> int:
    from .replay import export_rerun, render_video, view

    if not (a.video or a.viewer or a.rerun):
        raise ValueError("replay: say what to make: --video [PATH], --rerun [PATH] and/or --viewer")
    if a.rerun:
        _info(f"wrote {export_rerun(Path(a.run), Path(a.rerun) if a.rerun != '-' else None)}")
    if a.video:
        path = render_video(Path(a.run), Path(a.video) if a.video != "-" else None)
        _info(f"wrote {path}")
    if a.viewer:
        view(Path(a.run), a.speed)
    return 0


def _cmd_robustness(a) -> int:
    from .robustness import format_robustness, robustness
    from .runner import parse_seeds

    res = robustness(a.scenario, a.profile, parse_seeds(a.seeds), Path(a.out), a.only.split(",") if a.only else None,
                     a.jobs, a.set, a.resume, a.until_break)
    a.emit(res, format_robustness(res))
    _info(f"wrote {Path(a.out) / 'robustness.json'}, robustness.md and robustness.png")
    return 0


def _cmd_merge(a) -> int:
    from .runner import format_summary, merge

    s = merge([Path(d) for d in a.dirs], Path(a.out), a.force)
    a.emit(s, format_summary(s))
    _info(f"wrote {Path(a.out) / 'summary.json'}")
    return 0


def _cmd_sweep(a) -> int:
    from .runner import parse_seeds, sweep

    rows = sweep(a.scenario, a.set, parse_seeds(a.seeds), Path(a.out), a.base, a.jobs, a.resume, a.force)
    keys = list(rows[0].keys())
    show = [k for k in keys if k in ("success_rate", "hand_pos_error_m_mean", "min_clearance_m_mean",
                                      "real_time_factor_mean") or "." in k]
    print("  ".join(f"{k:>24}" for k in show))
    for r in rows:
        print("  ".join(f"{r[k]:>24.4g}" if isinstance(r[k], float) else f"{str(r[k]):>24}" for k in show))
    print(f"wrote {Path(a.out) / 'sweep.csv'} and {Path(a.out) / 'sweep.png'}")
    return 0


def _cmd_bench(a) -> int:
    if a.what == "closed-loop":
        from .bench.closed_loop import format_closed_loop_bench, run_closed_loop_bench

        res = run_closed_loop_bench(Path(a.out))
        print(format_closed_loop_bench(res))
        print(f"wrote {Path(a.out) / 'closed_loop_bench.json'}")
        return 0
    if a.what == "walking":
        from .bench.walking import format_walking_bench, run_walking_bench

        from .bench.walking import DEFAULT_RUNGS

        rungs = tuple(a.rungs.split(",")) if a.rungs else DEFAULT_RUNGS
        res = run_walking_bench(Path(a.out), quick=a.quick, rungs=rungs, overrides=a.set,
                                jobs=a.jobs or min(os.cpu_count() or 1, 2))
        print(format_walking_bench(res))
        print(f"wrote {Path(a.out) / 'walking_bench.json'}")
        return 0
    if a.what == "bridge":
        from .bridge.bench import format_bridge_bench, run_bridge_bench

        res = run_bridge_bench(Path(a.out), a.seconds, a.walking_s, a.set, a.rt_priority)
        print(format_bridge_bench(res))
        print(f"wrote {Path(a.out) / 'bridge_bench.json'}")
        return 0
    from .bench.stack import format_bench, run_bench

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


def _cmd_planner_data(a) -> int:
    from planner.data import DEFAULT_SUBSETS, SUBSETS
    from planner.simdata.generate import generate

    from .runner import default_jobs

    tasks = a.tasks.split(",") if a.tasks else list(DEFAULT_SUBSETS)
    bad = [t for t in tasks if t not in SUBSETS]
    if bad:
        raise ValueError(f"--tasks {bad}: allowed {', '.join(SUBSETS)}")
    m = generate(Path(a.out), {t: range(a.first_seed, a.first_seed + a.scenes) for t in tasks},
                 {t: a.views for t in tasks}, workers=a.jobs or default_jobs(), family=a.family)
    print(json.dumps(m, indent=2))
    return 0


def _cmd_planner_train(a) -> int:
    from planner.train import TrainConfig, train

    from planner.model import PlannerConfig

    allowed = ("spatial_film", "depth_scale_conditioning", "attention", "learned_scale_weights")
    bad = [x for x in a.ablate if x not in allowed]
    if bad:
        raise ValueError(f"--ablate {bad[0]!r}: allowed {', '.join(allowed)}")
    from planner.label_noise import LabelNoiseConfig

    model = PlannerConfig(**{x: False for x in a.ablate})
    meta = train([Path(p) for p in a.data], Path(a.out), TrainConfig(steps=a.steps, batch=a.batch, lr=a.lr, model=model,
                                                        threads=a.threads, device=a.device,
                                                        label_noise=LabelNoiseConfig() if a.label_noise else None),
                 Path(a.init) if a.init else None, tuple(a.tasks.split(",")) if a.tasks else None)
    print(json.dumps(meta, indent=2))
    print(f"wrote {a.out} and {Path(a.out).with_suffix('.losses.png')}")
    return 0


def _cmd_planner_train_nomad(a) -> int:
    from planner.nomad import train_nomad

    meta = train_nomad([Path(p) for p in a.data], Path(a.out), steps=a.steps, batch=a.batch, lr=a.lr,
                       threads=a.threads)
    print(json.dumps(meta, indent=2))
    print(f"wrote {a.out}")
    return 0


def _cmd_planner_eval(a) -> int:
    from planner.bench import bench_subprocess
    from planner.simdata.evaluate import evaluate
    from planner.nomad import DEFAULT_NOMAD
    from planner.policy import DEFAULT_CHECKPOINT

    from .runner import parse_seeds

    ck = Path(a.checkpoint) if a.checkpoint else DEFAULT_CHECKPOINT
    abl = dict(x.split("=", 1) for x in a.ablation) if a.ablation else None
    nomad = Path(a.nomad) if a.nomad else (DEFAULT_NOMAD if DEFAULT_NOMAD.is_file() and not a.no_baselines else None)
    s = evaluate(ck, parse_seeds(a.seeds), Path(a.out), a.views, not a.no_baselines,
                 {k: Path(v) for k, v in abl.items()} if abl else None, a.device, a.family, nomad)
    b = bench_subprocess(ck, device=a.device)
    s["plan_hz"], s["peak_rss_mb"] = b["plan_hz"], b["peak_rss_mb"]  # the planner alone, 2 threads
    (Path(a.out) / "summary.json").write_text(json.dumps(s, indent=2))
    keys = ("family", "explore", "goal_nav", "ref_goal", "pregrasp", "plan_hz", "peak_rss_mb", "nomad")
    print(json.dumps({k: s[k] for k in keys if k in s}, indent=2))
    print(f"wrote {Path(a.out) / 'summary.json'} and {Path(a.out) / 'examples.png'}")
    return 0


def _cmd_planner_bench(a) -> int:
    from planner.bench import bench_subprocess
    from planner.policy import DEFAULT_CHECKPOINT

    res = bench_subprocess(Path(a.checkpoint) if a.checkpoint else DEFAULT_CHECKPOINT, n=a.n, device=a.device)
    Path(a.out).mkdir(parents=True, exist_ok=True)
    (Path(a.out) / "planner_bench.json").write_text(json.dumps(res, indent=2))
    print(json.dumps(res, indent=2))
    return 0


def _cmd_robustness_table(a) -> int:
    from .robustness import format_breaking_points

    res = {}
    for d in a.dirs:
        f = Path(d) / "robustness.json"
        if not f.is_file():
            raise ValueError(f"{d}: no robustness.json (the --out of g1-stack robustness)")
        r = json.loads(f.read_text())
        res[Path(r["scenario"]).stem] = r
    a.emit(res, format_breaking_points(res))
    return 0


def _cmd_report(a) -> int:
    from .report import report

    path = report([Path(d) for d in a.dirs], Path(a.out) if a.out else None)
    a.emit(json.loads(path.with_name("report.json").read_text()), path.read_text().split("\n\n![errors]")[0])
    _info(f"wrote {path}")
    return 0


def _cmd_compare(a) -> int:
    from .compare import compare, format_comparison

    res = compare(Path(a.a), Path(a.b), a.rel_tol)
    print(format_comparison(res))
    return 0 if all(not r["differences"] for r in res.values()) else 1


def _cmd_diag_walking(a) -> int:
    from .diag import diag_walking, format_steps

    m = diag_walking(a.scenario, a.seed, Path(a.out), a.set)
    print(format_steps(m["step_rows"], a.tail, m["fall_time_s"]))
    print(f"{m['steps']} steps, fell: {m['fell']}" + (f" at {m['fall_time_s']:.2f} s" if m["fell"] else ""))
    print(f"wrote {Path(a.out) / 'diag.npz'}, steps.csv and diag.png")
    return 0


def _cmd_results(a) -> int:
    from .results import run_results

    rows = run_results(Path(a.spec), Path(a.runs), Path(a.out), a.jobs, a.rerun, a.only.split(",") if a.only else None,
                       Path(a.readme) if a.readme else None)
    for r in rows:
        print(f"{r['label']:<60} {r['successes']:>3}/{r['n']:<3} [{r['ci95'][0]:.2f}, {r['ci95'][1]:.2f}]")
    print(f"wrote {a.out}")
    return 0


def _cmd_schema(a) -> int:
    from .scenario import scenario_schema

    text = json.dumps(scenario_schema(), indent=1)
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(text + "\n")
        print(f"wrote {a.out}")
    else:
        print(text)
    return 0


def _cmd_sim_server(a) -> int:
    from .bridge.server_cli import serve

    return serve(a)


def _cmd_doctor(a) -> int:
    from .bridge.doctor import doctor

    return doctor(a.domain, a.iface, a.timeout, a.release)


def _cmd_deploy(a) -> int:
    from .bridge.deploy import deploy

    code = deploy(a)
    # everything is sent and written: exit without CycloneDDS' teardown, which hung once in ~6 fresh-clone test runs
    # after "wrote deploy.json" (deleting the domain waits on a receive thread, cyclonedds issue #1916)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="g1-stack", description="Whole-body execution stack for the Unitree G1")
    sub = p.add_subparsers(dest="cmd", required=True)

    r = sub.add_parser("run", help="run one scenario seed closed loop; writes OUT/metrics.json")
    r.add_argument("scenario")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--out", required=True)
    r.add_argument("--video", action="store_true", help="write OUT/video.mp4 and OUT/reach.png")
    r.add_argument("--viewer", action="store_true", help="open MuJoCo's interactive viewer (needs a display)")
    r.add_argument("--log", action="store_true", help="write OUT/runlog.npz: the run at the control rate, for replay")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario field")
    r.add_argument("--yes", action="store_true", help="with --robot dds: skip the interactive confirmation")
    _add_json_arg(r, "all the run's metrics")
    _add_robot_args(r)
    r.set_defaults(fn=_cmd_run)

    v = sub.add_parser("validate", help="run many seeds; writes OUT/seed_<N>/ and OUT/summary.json")
    v.add_argument("scenario")
    v.add_argument("--seeds", required=True, help="A:B (A included, B excluded), N, or a,b,c")
    v.add_argument("--out", required=True)
    v.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    _add_scale_args(v)
    v.add_argument("--video", action="store_true", help="a video.mp4 (and plots) per seed")
    v.add_argument("--log", action="store_true", help="a runlog.npz per seed (g1-stack replay)")
    v.add_argument("--fail-under", type=float, default=None, metavar="RATE",
                   help="exit 1 when the success rate is below RATE (default: when any seed fails)")
    _add_json_arg(v, "the summary")
    v.set_defaults(fn=_cmd_validate)

    rl = sub.add_parser("replay", help="a logged run (run --log) again: a video after the fact, or the viewer")
    rl.add_argument("run", help="a run folder with runlog.npz and metrics.json")
    rl.add_argument("--video", nargs="?", const="-", default=None, metavar="PATH",
                    help="render the run's video (default RUN/replay.mp4): the live --video's camera and markers")
    rl.add_argument("--rerun", nargs="?", const="-", default=None, metavar="PATH",
                    help="write a rerun.io recording (default RUN/replay.rrd; needs g1-stack[rerun]): robot, camera, "
                    "plans, markers")
    rl.add_argument("--viewer", action="store_true", help="play it in MuJoCo's interactive viewer (needs a display)")
    rl.add_argument("--speed", type=float, default=1.0, help="viewer playback speed (x real time)")
    rl.set_defaults(fn=_cmd_replay)

    rb = sub.add_parser("robustness", help="success against each sim.perturb perturbation and a whole profile")
    rb.add_argument("scenario")
    rb.add_argument("--profile", default="robot_like", help="robot_like (default) or stress")
    rb.add_argument("--seeds", required=True)
    rb.add_argument("--out", required=True)
    rb.add_argument("--only", default="", help="sweep only these perturbations (comma list of sim.perturb fields)")
    rb.add_argument("--jobs", type=int, default=None)
    rb.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="an override for every run")
    rb.add_argument("--resume", action="store_true", help="keep finished seeds of an earlier call into --out")
    rb.add_argument("--until-break", action="store_true",
                    help="stop each sweep at its breaking point (the larger magnitudes are not run)")
    _add_json_arg(rb, "the results")
    rb.set_defaults(fn=_cmd_robustness)

    mg = sub.add_parser("merge", help="combine validate outputs (shards) into one folder and one summary.json")
    mg.add_argument("dirs", nargs="+", help="validate output folders of the same scenario and overrides")
    mg.add_argument("--out", required=True)
    mg.add_argument("--force", action="store_true", help="delete results already in --out first")
    _add_json_arg(mg, "the merged summary")
    mg.set_defaults(fn=_cmd_merge)

    rt = sub.add_parser("robustness-table", help="each perturbation's breaking point over several robustness runs")
    rt.add_argument("dirs", nargs="+", help="--out folders of g1-stack robustness (one column each)")
    _add_json_arg(rt, "the robustness results by scenario")
    rt.set_defaults(fn=_cmd_robustness_table)

    rp = sub.add_parser("report", help="Markdown report of validate outputs (several dirs: one table)")
    rp.add_argument("dirs", nargs="+", help="validate output directories (e.g. the planner and its baselines)")
    rp.add_argument("--out", default="", help="where report.md goes (default: the first directory)")
    _add_json_arg(rp, "the table's rows (report.json)")
    rp.set_defaults(fn=_cmd_report)

    c = sub.add_parser("compare", help="are two sets of runs the same? every metric and trace, timings left out")
    c.add_argument("a", help="a run folder or a tree of them (validate outputs)")
    c.add_argument("b", help="the same layout, from the other version or setting")
    c.add_argument("--rel-tol", type=float, default=0.0, help="numbers within this relative tolerance count as equal")
    c.set_defaults(fn=_cmd_compare)

    dg = sub.add_parser("diag", help="diagnostics: the controller's view tick by tick beside the truth")
    dsub = dg.add_subparsers(dest="diag_cmd", required=True)
    dw = dsub.add_parser("walking", help="a walk scenario: diag.npz per tick, steps.csv per touchdown, diag.png")
    dw.add_argument("scenario")
    dw.add_argument("--seed", type=int, default=0)
    dw.add_argument("--out", default="runs/diag")
    dw.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    dw.add_argument("--tail", type=float, default=None, help="print only the steps this long before a fall [s]")
    dw.set_defaults(fn=_cmd_diag_walking)

    rs = sub.add_parser("results", help="the documentation's results table from the reporting seed sets")
    rs.add_argument("--spec", default="docs/results.yaml", help="the rows: scenario, reporting seeds, overrides, label")
    rs.add_argument("--runs", default="runs/results", help="where each row's validate output goes (kept and reused)")
    rs.add_argument("--out", default="docs/results.md")
    rs.add_argument("--jobs", type=int, default=None)
    rs.add_argument("--rerun", action="store_true", help="run every row again, even where its runs are there")
    rs.add_argument("--only", default="", help="run only these rows (comma list of keys); the table has all")
    rs.add_argument("--readme", default="README.md", help="also fill this file's results block ('' : none)")
    rs.set_defaults(fn=_cmd_results)

    sc = sub.add_parser("schema", help="JSON Schema of the scenario files (for editors: completion and checks)")
    sc.add_argument("--out", default="", help="write it here instead of printing it")
    sc.set_defaults(fn=_cmd_schema)

    s = sub.add_parser("sweep", help="grid over settings; writes OUT/sweep.csv and OUT/sweep.png")
    s.add_argument("scenario")
    s.add_argument("--set", action="append", required=True, metavar="KEY=V1,V2,...")
    s.add_argument("--base", action="append", default=[], metavar="KEY=VALUE", help="fixed overrides")
    s.add_argument("--seeds", required=True)
    s.add_argument("--out", required=True)
    s.add_argument("--jobs", type=int, default=None, help="worker processes (default: the cores)")
    s.add_argument("--resume", action="store_true", help="keep the settings' finished seeds, run the rest")
    s.add_argument("--force", action="store_true", help="delete earlier results in --out first")
    s.set_defaults(fn=_cmd_sweep)

    b = sub.add_parser("bench", help="timings and real-time factors: the stack (default) or the DDS bridge")
    b.add_argument("what", nargs="?", default="stack", choices=("stack", "bridge", "walking", "closed-loop"))
    b.add_argument("--quick", action="store_true", help="walking: a short smoke version of the ladders")
    b.add_argument("--rungs", default="", help="walking: comma list of forward, lateral, yaw, push_standing, "
                   "push_walking, nominal (the default set), push_sweep, fast")
    b.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="walking: override for every run; bridge: a walking.* setting of the sim server's walker")
    b.add_argument("--jobs", type=int, default=None, help="walking: processes for push_sweep and fast")
    b.add_argument("--out", default="runs/bench")
    b.add_argument("--seconds", type=float, default=5.0, help="bridge: seconds of traffic per measurement")
    b.add_argument("--walking-s", type=float, default=60.0,
                   help="bridge: seconds of the sim server walking at 0.3 m/s with a client reading every sample "
                        "(0: skip)")
    b.add_argument("--rt-priority", type=int, default=0, metavar="1-99",
                   help="bridge: the walking sim server's loop under SCHED_FIFO at this priority (0: normal)")
    b.add_argument("--scenario", default="scenarios/pregrasp_table.yaml")
    b.add_argument("--seeds", type=int, default=3, help="reach runs for the real-time factor")
    b.set_defaults(fn=_cmd_bench)
    ss = sub.add_parser("sim-server", help="the MuJoCo G1 over DDS, answering like the robot")
    ss.add_argument("--scenario", default="", help="build this scenario's scene (default: flat floor)")
    ss.add_argument("--seed", type=int, default=0)
    ss.add_argument("--domain", type=int, default=1)
    ss.add_argument("--iface", default="lo")
    ss.add_argument("--duration", type=float, default=None, help="stop after this many wall seconds")
    ss.add_argument("--start-fsm", type=int, default=500,
                    help="loco FSM at start: 500 start (default: walking controller, balancing), 4 stand, 1 damp, 0 zero torque")
    ss.add_argument("--watchdog-s", type=float, default=0.1)
    ss.add_argument("--stats", default="", help="write loop and counter statistics to this JSON on exit")
    ss.add_argument("--quiet", action="store_true")
    ss.add_argument("--set", action="append", default=[], metavar="walking.KEY=VALUE",
                    help="a setting of the loco controller's walker, e.g. walking.ik.period_ticks=2")
    ss.add_argument("--rt-priority", type=int, default=0, metavar="1-99",
                    help="run the physics loop under SCHED_FIFO at this priority, as a robot's control loop runs "
                         "(needs CAP_SYS_NICE or root; 0, the default: the normal scheduler)")
    ss.set_defaults(fn=_cmd_sim_server)
    dr = sub.add_parser("doctor", help="preflight: interface, domain, publishers, mode_machine, FSM")
    dr.add_argument("--domain", type=int, default=0)
    dr.add_argument("--iface", required=True)
    dr.add_argument("--timeout", type=float, default=3.0)
    dr.add_argument("--release", action="store_true", help="ask the robot's motion switcher to release its motion "
                    "control mode first (the robot damps; low-level control is then free)")
    dr.set_defaults(fn=_cmd_doctor)
    de = sub.add_parser("deploy", help="run a scenario's controller on a robot over DDS (dry run by default)")
    de.add_argument("scenario")
    de.add_argument("--seed", type=int, default=0)
    de.add_argument("--out", default="runs/deploy")
    de.add_argument("--live", action="store_true", help="actually send commands (asks for confirmation)")
    de.add_argument("--yes", action="store_true", help="with --live: skip the interactive confirmation")
    de.add_argument("--gain-ramp-s", type=float, default=None, help="gain ramp from damping [s] (default 1)")
    de.add_argument("--arm-sdk", action="store_true",
                    help="command arms and waist only through rt/arm_sdk (weight ramped in and out); legs stay the robot's")
    de.add_argument("--takeover", action="store_true",
                    help="with --live: override an active loco controller (gantry or sim server only)")
    de.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    de.add_argument("--log", action="store_true", help="write OUT/runlog.npz: the run at the control rate, for replay")
    _add_robot_args(de, default_backend="dds", default_domain=0, default_iface="")
    de.set_defaults(fn=_cmd_deploy)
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
    pl = sub.add_parser("planner", help="the diffusion planner: data, train, eval, bench")
    psub = pl.add_subparsers(dest="planner_cmd", required=True)
    pd = psub.add_parser("data", help="generate the self-supervised dataset (sharded, resumable)")
    pd.add_argument("--out", default="data/planner")
    pd.add_argument("--scenes", type=int, default=150, help="scenes per task")
    pd.add_argument("--views", type=int, default=20, help="views per scene")
    pd.add_argument("--first-seed", type=int, default=0)
    pd.add_argument("--tasks", default="", help="comma list of subsets (explore, goal_nav, goal_table, pregrasp, "
                    "pregrasp_far); default: explore, goal_nav, goal_table, pregrasp")
    pd.add_argument("--jobs", type=int, default=None, help="worker processes (default: the cores)")
    pd.add_argument("--family", choices=("plain", "train"), default="plain",
                    help="scenes: plain (flat-shaded) or train (randomised appearance, clutter); novel is held out")
    pd.set_defaults(fn=_cmd_planner_data)
    pt = psub.add_parser("train", help="train (or fine-tune with --init) a planner checkpoint")
    pt.add_argument("--data", nargs="+", default=["data/planner"],
                    help="data folders (planner data; several: e.g. the plain and the train family's)")
    pt.add_argument("--out", default="planner/checkpoints/planner.pt")
    pt.add_argument("--steps", type=int, default=4000)
    pt.add_argument("--batch", type=int, default=32)
    pt.add_argument("--lr", type=float, default=3e-4)
    pt.add_argument("--init", default="", help="checkpoint to fine-tune from")
    pt.add_argument("--threads", type=int, default=2, help="torch threads (1 when something else runs beside it: "
                    "two threads on a busy 2-core machine run many times slower)")
    pt.add_argument("--tasks", default="", help="train on these tasks only (comma list)")
    pt.add_argument("--ablate", action="append", default=[], help="switch a component off (repeatable): "
                    "spatial_film, depth_scale_conditioning, attention, learned_scale_weights")
    pt.add_argument("--label-noise", action="store_true", help="label-quality ablation: train on labels degraded as "
                    "foundation models would give them (mask boundaries, holes, a 5-15 %% depth scale error; "
                    "planner.label_noise)")
    _add_device_arg(pt)
    pt.set_defaults(fn=_cmd_planner_train)
    pn = psub.add_parser("train-nomad", help="train the NoMaD-style baseline on the navigation subsets")
    pn.add_argument("--data", nargs="+", default=["data/planner"], help="data folders (planner data)")
    pn.add_argument("--out", default="planner/checkpoints/nomad.pt")
    pn.add_argument("--steps", type=int, default=6000)  # the shipped baseline's
    pn.add_argument("--batch", type=int, default=32)
    pn.add_argument("--lr", type=float, default=1e-4)
    pn.add_argument("--threads", type=int, default=2)
    pn.set_defaults(fn=_cmd_planner_train_nomad)
    pe = psub.add_parser("eval", help="held-out evaluation; writes OUT/summary.json")
    pe.add_argument("--checkpoint", default="")
    pe.add_argument("--seeds", required=True)
    pe.add_argument("--out", required=True)
    pe.add_argument("--views", type=int, default=2, help="views per scene and task")
    pe.add_argument("--no-baselines", action="store_true")
    pe.add_argument("--ablation", action="append", default=[], metavar="NAME=CHECKPOINT")
    pe.add_argument("--nomad", default="", help="NoMaD-style baseline checkpoint (default: the shipped one, "
                    "planner/checkpoints/nomad.pt, unless --no-baselines)")
    pe.add_argument("--family", choices=("plain", "train", "novel"), default="plain",
                    help="the scenes: plain, train (the training ranges, untouched seeds) or novel (held out)")
    _add_device_arg(pe)
    pe.set_defaults(fn=_cmd_planner_eval)
    pb = psub.add_parser("bench", help="plans per second with 2 threads and peak memory")
    pb.add_argument("--checkpoint", default="")
    pb.add_argument("--n", type=int, default=50)
    pb.add_argument("--out", default="runs/planner_bench")
    _add_device_arg(pb)
    pb.set_defaults(fn=_cmd_planner_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from models.config import ConfigError

    with _stdout_for(args) as emit:
        args.emit = emit
        try:
            return args.fn(args)
        except (ConfigError, ValueError, FileNotFoundError, ConnectionError) as e:
            print(f"g1-stack {args.cmd}: error: {e}", file=sys.stderr)
            return 2
        except ModuleNotFoundError as e:
            if e.name not in ("torch", "ray"):
                raise
            print(f"g1-stack {args.cmd}: error: {e}", file=sys.stderr)
            return 2


if __name__ == "__main__":
    sys.exit(main())
