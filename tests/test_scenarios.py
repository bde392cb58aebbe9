"""Every scenario file loads, steps and stays finite; malformed files give documented errors;
scenes are reproducible from their seed."""

from pathlib import Path

import numpy as np
import pytest

from g1_stack.scenario import ScenarioError, load_scenario
from models.config import ConfigError
from g1_stack.sim.scene import generate_scene

SCENARIOS = sorted(Path(__file__).resolve().parents[1].joinpath("scenarios").glob("*.yaml"))


def test_there_are_scenarios():
    assert SCENARIOS


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_scenario_loads_steps_and_stays_finite(path):
    from control.kinematics import build_pin_model
    from control.reach import ReachController
    from g1_stack.robot.mujoco_backend import MujocoRobot
    from g1_stack.sim.world import build_world

    from control.locomotion.walking import WalkingController

    scn = load_scenario(path)
    scene = generate_scene(scn.scene.kind, scn.scene.params_obj, 0)
    world = build_world(scene)
    robot = MujocoRobot(world)
    if hasattr(scn, "walking"):  # the scenario's first controller: the walker, or the reach's balance
        ctrl = WalkingController(build_pin_model(), world.joints, scn.sim.control_dt_s, scn.walking)
    else:
        ctrl = ReachController(build_pin_model(), world.joints, build_world(scene, static_objects=True).model, [],
                               scn.sim.control_dt_s, scn.ik, scn.balance, scn.smoothing)
    ctrl.reset(robot.read(), scene.robot_start_xy_yaw)
    for _ in range(100):  # 0.2 s closed loop
        robot.write(ctrl.step(robot.read(), robot.time_s))
        robot.advance(scn.sim.control_dt_s)
    assert np.all(np.isfinite(robot.data.qpos)) and np.all(np.isfinite(robot.data.qvel))
    assert robot.data.qpos[2] > 0.7


BAD = [
    ("scene: {kind: table}\n", "missing required field 'task'"),
    ("task: juggle\n", "unknown task 'juggle'; allowed tasks: pregrasp"),
    ("task: walkk\n", "unknown task 'walkk'; did you mean 'walk'?"),
    ("task: pregrasp\nscene: {kind: tabel}\n", "scene.kind: unknown scene generator 'tabel'; did you mean 'table'?; "
     "allowed: flat, table, room"),
    ("task: pregrasp\nscene: {kind: table, params: {table_hieght_m: [0.6, 0.7]}}\n",
     "scene.params: unknown field 'table_hieght_m'; did you mean 'table_height_m'?; allowed fields: table_distance_m"),
    ("task: pregrasp\nscene: {kind: table, params: {table_height_m: [0.8, 0.6]}}\n", "needs min <= max"),
    ("task: pregrasp\nscene: {kind: table, params: {object_shapes: [box, donut]}}\n",
     "scene.params.object_shapes: ['donut'] not allowed; allowed: box, cylinder, sphere, capsule"),
    ("task: pregrasp\npregrasp: {hand: both}\n", "pregrasp.hand: 'both' is not allowed; allowed: auto, left, right"),
    ("task: pregrasp\nik: {max_iters: lots}\n", "ik.max_iters: expected an integer, got 'lots'"),
    ("task: pregrasp\nsim: {control_dt_s: 0.003}\n", "sim.control_dt_s: must be a multiple of the 0.002 s physics step"),
    ("task: pregrasp\nsim: {control_dt_s: 0.001}\n", "sim.control_dt_s: must be >= 0.002, got 0.001"),
    ("task: pregrasp\nbalance: 3\n", "balance: expected a mapping of fields"),
    ("task: pregrasp\npregrasp: {refine: lidar}\n", "pregrasp.refine: 'lidar' is not allowed; allowed: none, depth"),
    ("task: pregrasp\npregrasp: {depth: {size_px: 4}}\n", "pregrasp.depth.size_px: must be in [16, 512]"),
    ("task: pregrasp\nreach: {max_duration_s: 0.2}\n", "reach.max_duration_s: must exceed stand_before_s"),
    ("task: pregrasp\nwalking: {}\n", "walking: not a section of a pregrasp scenario (it belongs to walk"),
    ("task: walk\nik: {max_iters: 3}\n", "ik: not a section of a walk scenario (it belongs to pregrasp, walk_then_reach)"),
    ("task: goal_nav\nnav: {near_goal_no_plan: jump}\n",
     "nav.near_goal_no_plan: 'jump' is not allowed; allowed: none, freeze, stop"),
    ("task: goal_nav\nnav: {goal_refine: sonar}\n", "nav.goal_refine: 'sonar' is not allowed; allowed: none, depth"),
    ("task: goal_nav\nnav: {plan_hz: 100}\n", "nav.plan_hz: must be in [0.5, 50], got 100.0"),
    ("task: walk_then_reach\nscene: {kind: table}\napproach: {diverge_m: 0}\n", "approach.diverge_m: must be > 0, got 0.0"),
    ("task: goal_nav\nnav: {depth: {dropout: 1.5}}\n", "nav.depth.dropout: must be in [0, 1), got 1.5"),
    ("task: walk\nsim: {sensors: {acc_bias_mps2: [0.1, 0.2]}}\n",
     "sim.sensors.acc_bias_mps2: expected a list of 3 values, got [0.1, 0.2]"),
    ("task: walk\nwalking: {estimator: {imu: {slip_gate: 0}}}\n", "walking.estimator.imu.slip_gate: must be > 0, got 0"),
    ("task: walk\nwalking: {cop: {margin_y_m: 0.03}}\n", "walking.cop.margin_y_m: must be in [0, 0.025)"),
    ("task: walk\nwalking: {cop: {corner_cut: 2}}\n", "walking.cop.corner_cut: must be in [0, 1], got 2.0"),
    ("task: walk\nwalking: {com_plan: lipm}\n", "walking: unknown field 'com_plan'"),
    ("task: walk\nwalking: {k_step_across: 0.5}\n", "walking: unknown field 'k_step_across'; it is now "
     "walking.step_adjust.k_across"),
    ("task: walk\nwalking: {step_adjust: {k_acros: 0.3}}\n", "walking.step_adjust: unknown field 'k_acros'; did you "
     "mean 'k_across'?"),
    ("task: walk\nwalking: {capture: {dcm_m: [0.1]}}\n", "walking.capture.dcm_m: expected a list of 2 values"),
    ("task: walk\nwalking: {capture: {dcm_m: [0.1, -0.1]}}\n", "walking.capture.dcm_m: must be two numbers >= 0"),
    ("task: walk\nwalking: {estimator: {vel_slew_m_s2: -1}}\n",
     "walking.estimator.vel_slew_m_s2: must be >= 0 (0: off: the kinematic velocity)"),
    ("task: walk\nwalking: {step_adjust: {k_back: -0.5}}\n", "walking.step_adjust.k_back: must be >= 0 (0: k)"),
    ("task: walk\nwalking: {step_adjust: {k_across: -0.7}}\n", "walking.step_adjust.k_across: must be >= 0 (0: k)"),
    ("task: walk\nwalking: {step_adjust: {timing_max_speed_m_s: -0.3}}\n",
     "walking.step_adjust.timing_max_speed_m_s: must be >= 0 (0: any speed)"),
    ("task: walk\nwalking: {step_adjust: {k_back_fast: -0.6}}\n", "walking.step_adjust.k_back_fast: must be >= 0"),
    ("task: walk\nwalking: {step_adjust: {deadband_m: [0.06, -0.04]}}\n", "walking.step_adjust.deadband_m: must be two"),
    ("task: walk\nwalking: {gait: {fast_speed_m_s: [0.6, 0.5]}}\n", "walking.gait.fast_speed_m_s: must be two speeds"),
    ("task: walk\ncommand_limits: {max_acc: [1.0, 0.8]}\n", "command_limits.max_acc: expected a list of 3 values"),
    ("task: walk\ncommand_limits: {max_acc: [1.0, 0.0, 1.0]}\n", "command_limits.max_acc[1]: must be > 0, got 0.0"),
    ("task: walk\ncommand_limits: {fast_vx_m_s: -0.45}\n", "command_limits.fast_vx_m_s: must be >= 0 (0: off)"),
    ("task: pregrasp\nsafety: {max_kp: .nan}\n", "safety.max_kp: must be >= 0, got nan"),
    ("task: pregrasp\nsafety: {watchdog_s: .inf}\n", "safety.watchdog_s: must be > 0, got inf"),
    ("task: pregrasp\nsafety: {damping_kd: -1}\n", "safety.damping_kd: must be >= 0, got -1.0"),
    ("task: pregrasp\nik: {solver: cvxopt}\n", "ik.solver: 'cvxopt' is not allowed; allowed: daqp"),
    ("- just\n- a list\n", "a scenario file is a mapping"),
    ("task: [unclosed\n", "not valid YAML"),
]


@pytest.mark.parametrize("text,message", BAD, ids=[m[:30] for _, m in BAD])
def test_malformed_scenarios_name_the_field_and_allowed_values(tmp_path, text, message):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    assert message in str(e.value)
    assert str(p) in str(e.value)


def test_overrides_apply_and_are_validated():
    path = Path(__file__).resolve().parents[1] / "scenarios" / "pregrasp_table.yaml"
    s = load_scenario(path, ["ik.hand_position_cost=7", "scene.params.n_distractors=[1, 1]"])
    assert s.ik.hand_position_cost == 7.0
    with pytest.raises(ScenarioError, match="ik: unknown field 'nope'"):
        load_scenario(path, ["ik.nope=1"])


def test_overriding_one_odometry_fusion_field_keeps_the_others_default():
    """``--set walking.estimator.imu.slip_gate=9`` builds the nested config from that one field: the fusion stays
    on."""
    path = Path(__file__).resolve().parents[1] / "scenarios" / "walk_velocity.yaml"
    s = load_scenario(path, ["walking.estimator.imu.slip_gate=9"])
    assert s.walking.estimator.imu.enabled and s.walking.estimator.imu.slip_gate == 9.0
    assert load_scenario(path).walking.estimator.imu.enabled


def test_a_nested_config_given_in_part_keeps_its_factory_defaults():
    """The scenario's factory sets ``safety.gain_ramp_s=0`` (the class default is 1 s) and ``nav.final_move``'s
    speed and turn; a file or ``--set`` that gives one other field of them must keep those, at any depth."""
    from dataclasses import dataclass, field

    from models.config import from_dict
    from g1_stack.robot.safety import SafetyConfig
    from g1_stack.scenario import scenario_from_dict

    plain = scenario_from_dict({"task": "goal_nav"})
    part = scenario_from_dict({"task": "goal_nav", "safety": {"max_kp": 300}, "nav": {"final_move": {"pos_tolerance_m": 0.05}}})
    assert SafetyConfig().gain_ramp_s == 1.0 and plain.safety.gain_ramp_s == 0.0
    assert part.safety.gain_ramp_s == 0.0 and part.safety.max_kp == 300.0
    for k in ("max_speed_m_s", "turn_first_rad"):
        assert getattr(part.nav.final_move, k) == getattr(plain.nav.final_move, k)
    assert part.nav.final_move.pos_tolerance_m == 0.05

    @dataclass
    class Inner:
        a: float = 1.0
        b: float = 2.0

    @dataclass
    class Mid:
        inner: Inner = field(default_factory=lambda: Inner(a=10.0))
        c: float = 3.0

    @dataclass
    class Outer:
        mid: Mid = field(default_factory=lambda: Mid(inner=Inner(a=20.0, b=30.0), c=40.0))

    o = from_dict(Outer, {"mid": {"inner": {"b": 5}}}, "")
    assert (o.mid.inner.a, o.mid.inner.b, o.mid.c) == (20.0, 5.0, 40.0)
    assert from_dict(Outer, {}, "").mid.inner.a == 20.0
    assert from_dict(Mid, {"inner": {"b": 5}}, "").inner.a == 10.0


@pytest.mark.parametrize("kind", ["flat", "table", "room", "course"])
def test_scenes_are_reproducible_from_seed(kind):
    from g1_stack.sim.scene import GENERATORS

    params = GENERATORS[kind][0]()
    a, b, c = generate_scene(kind, params, 5), generate_scene(kind, params, 5), generate_scene(kind, params, 6)
    assert a == b
    if kind != "flat":
        assert a != c and len(a.items) > 0


def test_course_start_jitter_moves_only_the_robot_within_its_bounds():
    from g1_stack.sim.scene import CourseParams

    still, moved = CourseParams(), CourseParams(start_jitter_m=0.05, start_jitter_rad=0.1)
    starts = []
    for seed in range(20):
        a, b = generate_scene("course", still, seed), generate_scene("course", moved, seed)
        assert a.items == b.items and a.robot_start_xy_yaw == (0.0, 0.0, 0.0)
        x, y, yaw = b.robot_start_xy_yaw
        assert max(abs(x), abs(y)) <= 0.05 and abs(yaw) <= 0.1
        starts.append(b.robot_start_xy_yaw)
    assert len(set(starts)) == 20 and np.ptp(np.array(starts), axis=0).min() > 0.02


def test_table_scene_places_target_on_table_within_reach_ranges():
    from g1_stack.sim.scene import TableParams

    p = TableParams()
    for seed in range(20):
        sc = generate_scene("table", p, seed)
        table, obj = sc.item("table0"), sc.item(sc.target)
        assert obj.pos[2] == pytest.approx(table.top_z_m + obj.half_height_m())
        assert p.object_lateral_m[0] <= abs(obj.pos[1]) <= p.object_lateral_m[1]


def test_a_seed_that_raises_is_reported_and_the_other_seeds_are_summarised(tmp_path, monkeypatch, capsys):
    """validate over three seeds whose middle one raises in its task runner (as walk_random seed 4 did in ruckig):
    the summary keeps the two that ran (their metric means), counts the third as failed with its exception, writes its
    traceback beside it, and the command exits 1."""
    import json

    from g1_stack import runner
    from g1_stack.cli import main

    def fake(scn, seed, out_dir, **kw):
        if seed == 1:
            raise RuntimeError("ruckig failed on the command limiter\nsecond line")
        return {"seed": seed, "success": True, "vel_tracking_rms": 0.05 + 0.01 * seed}

    monkeypatch.setitem(runner.TASK_RUNNERS, "walk", fake)
    out = tmp_path / "val"
    assert main(["validate", "scenarios/walk_velocity.yaml", "--seeds", "0:3", "--out", str(out), "--jobs", "1"]) == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["n"] == 3 and s["success_rate"] == pytest.approx(2 / 3) and s["failed_seeds"] == [1]
    assert s["vel_tracking_rms"]["mean"] == pytest.approx(0.06)  # seeds 0 and 2
    assert s["errors"] == {"1": "RuntimeError: ruckig failed on the command limiter"}
    assert "second line" in (out / "seed_1" / "error.txt").read_text()
    assert "seed 1 raised" in capsys.readouterr().out


def test_every_scenario_file_validates_against_the_generated_schema_and_bad_ones_do_not():
    """``g1-stack schema`` describes the files the loader accepts: each shipped scenario validates against it (an
    independent validator, jsonschema), and a misspelt field, a value out of its choices or range, and a section of
    another task are refused by both."""
    import jsonschema
    import yaml

    from g1_stack.cli import main
    from g1_stack.scenario import scenario_schema

    schema = scenario_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    for path in SCENARIOS:
        errors = list(validator.iter_errors(yaml.safe_load(path.read_text())))
        assert not errors, (path.name, [e.message for e in errors[:3]])
    base = yaml.safe_load(SCENARIOS[0].read_text())
    for bad in ({"nav": {"planer": "diffusion"}}, {"nav": {"on_reject": "panic"}}, {"nav": {"plan_hz": 100}},
                {"ik": {"max_iters": 3}}, {"sim": {"sensors": {"acc_bias_mps2": [0, 0]}}}):
        raw = {**base, **bad}
        assert not validator.is_valid(raw), bad
        with pytest.raises(Exception):
            from g1_stack.scenario import scenario_from_dict
            scenario_from_dict(raw)
    assert main(["schema"]) == 0


def test_the_schema_describes_choices_ranges_and_defaults():
    from g1_stack.scenario import scenario_schema

    walk = next(v for v in scenario_schema()["oneOf"] if v["properties"]["task"].get("enum") == ["walk"])
    sa = walk["properties"]["walking"]["properties"]["step_adjust"]["properties"]
    assert sa["k_across"]["minimum"] == 0.0 and sa["k_across"]["default"] == 0.5 and "0: k" in sa["k_across"]["description"]
    cop = walk["properties"]["walking"]["properties"]["cop"]["properties"]
    assert cop["corner_cut"]["maximum"] == 1.0
    assert walk["properties"]["scene"]["properties"]["kind"]["enum"] == ["flat", "table", "room", "course", "corridor",
                                                                        "lroom"]


def test_results_table_gives_each_row_its_wilson_interval_and_reuses_fresh_runs(tmp_path, monkeypatch):
    """Two rows of a spec on a stand-in task runner: the table has each row's success count and its 95 % Wilson
    interval (19 of 20: [0.764, 0.991], the closed form), a second call reuses the runs (the runner is not called),
    and a row whose overrides changed is run again."""
    from g1_stack import runner
    from g1_stack.results import run_results, wilson_interval

    calls = []

    def fake(scn, seed, out_dir, **kw):
        calls.append(seed)
        m = {"seed": seed, "success": seed != 5003, "fell": False, "collisions": 0, "hand_pos_error_m": 0.01 * seed,
             "scenario": scn.name}
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "metrics.json").write_text(__import__("json").dumps(m))
        return m

    monkeypatch.setitem(runner.TASK_RUNNERS, "pregrasp", fake)
    spec = tmp_path / "results.yaml"
    spec.write_text("rows:\n  - {key: a, label: row a, scenario: scenarios/pregrasp_table.yaml, seeds: '5000:5020'}\n"
                    "  - {key: b, label: row b, scenario: scenarios/pregrasp_table.yaml, seeds: '5000:5002', "
                    "set: [ik.com_cost=5]}\n")
    out = tmp_path / "results.md"
    readme = tmp_path / "README.md"
    readme.write_text("# x\n<!-- results: generated -->\nold\n<!-- /results -->\nafter\n")
    rows = run_results(spec, tmp_path / "runs", out, jobs=1, readme=readme)
    assert [r["successes"] for r in rows] == [19, 2] and rows[0]["ci95"] == [0.764, 0.991]
    filled = readme.read_text()
    assert "old" not in filled and "| row a |" in filled and filled.endswith("<!-- /results -->\nafter\n")
    assert wilson_interval(19, 20) == pytest.approx((0.7639, 0.9911), abs=1e-4)
    text = out.read_text()
    assert "| row a | `scenarios/pregrasp_table.yaml` | 5000:5020 | 19/20 = 0.95 [0.76, 0.99] |" in text
    assert "`--set ik.com_cost=5`" in text
    n = len(calls)
    run_results(spec, tmp_path / "runs", out, jobs=1)
    assert len(calls) == n  # fresh: reused
    spec.write_text(spec.read_text().replace("ik.com_cost=5", "ik.com_cost=6"))
    run_results(spec, tmp_path / "runs", out, jobs=1)
    assert len(calls) == n + 2  # row b's overrides changed: run again


def test_results_run_only_reporting_seeds_and_sweeps_only_development_seeds(tmp_path):
    """g1_stack/eval_sets.yaml: a results row on development seeds and a sweep on reporting seeds are refused
    before anything runs, naming the set; a seed-sets file whose sets overlap is refused."""
    from g1_stack import eval_sets
    from g1_stack.results import run_results
    from g1_stack.runner import sweep

    spec = tmp_path / "results.yaml"
    spec.write_text("rows:\n  - {key: a, label: a, scenario: scenarios/pregrasp_table.yaml, seeds: '4990:5010'}\n")
    with pytest.raises(ValueError, match=r"row a: seeds \[4990, .*not reporting seeds; reporting.closed_loop is 5000:10000"):
        run_results(spec, tmp_path / "runs", tmp_path / "r.md", jobs=1)
    with pytest.raises(ValueError, match="sweep: seeds .*not development seeds"):
        sweep("scenarios/pregrasp_table.yaml", ["ik.com_cost=1,2"], [5000], tmp_path / "sw")
    assert not (tmp_path / "runs").exists() and not (tmp_path / "sw").exists()
    bad = tmp_path / "sets.yaml"
    bad.write_text("development: {closed_loop: '0:6000', planner_scenes: '0:10'}\n"
                   "reporting: {closed_loop: '5000:10000', planner_scenes: '10:20'}\n")
    with pytest.raises(ConfigError, match="overlap"):
        eval_sets.load(bad)


def test_compare_finds_a_changed_metric_or_trace_and_ignores_timings_and_additions(tmp_path):
    """Two trees of runs: a timing that differs and a key only B has leave them identical; one changed metric deep
    in a dict, a changed trace array and a run missing from B are each reported, and the command exits 1."""
    import json

    from g1_stack.cli import main
    from g1_stack.compare import compare

    def run(root, name, m, trace):
        d = root / name
        d.mkdir(parents=True)
        (d / "metrics.json").write_text(json.dumps(m))
        np.savez(d / "trace.npz", xy=trace)

    m = {"success": True, "wall_time_s": 1.0, "safety": {"counts": {"q_clipped": 3}}, "steps": [1, 2]}
    tr = np.arange(6.0).reshape(3, 2)
    a, b = tmp_path / "a", tmp_path / "b"
    run(a, "seed_0", m, tr)
    run(b, "seed_0", {**m, "wall_time_s": 9.0, "new_metric": 1}, tr)
    assert compare(a, b) == {"seed_0": {"differences": [], "added": ["new_metric"]}}
    assert main(["compare", str(a), str(b)]) == 0
    run(a, "seed_1", m, tr)
    run(b, "seed_1", {**m, "safety": {"counts": {"q_clipped": 4}}}, tr + 1e-12)
    run(a, "seed_2", m, tr)
    res = compare(a, b)
    assert res["seed_1"]["differences"] == ["safety.counts.q_clipped: 3 against 4", "trace.npz[xy]: differs (shape (3, 2) "
                                            "against (3, 2))"]
    assert res["seed_2"]["differences"] == ["missing in B"]
    assert main(["compare", str(a), str(b)]) == 1
