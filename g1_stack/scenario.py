"""Scenario files (YAML): a union keyed by ``task``. Each task's scenario carries only its own sections: the scene, the
settings of the phases it runs and of the controllers behind them, the simulator (``sim``) and the safety layer.
``load_scenario`` validates everything and raises ``ScenarioError`` naming the file, the field path and what is
allowed; ``scenario_schema`` is the JSON Schema of every task's file (``g1-stack schema``).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Annotated, Literal

import yaml

from control.balance import BalanceConfig
from control.ik import IkConfig
from control.locomotion.commands import CommandLimits, PathFollowerConfig, PoseApproachConfig
from control.locomotion.walking import WalkingConfig
from control.smoothing import SmoothingConfig
from models.config import ConfigError, NonNegative, Positive, Range, Span, apply_overrides, from_dict, json_schema
from models.g1.pregrasp import PALM_ABOVE_TABLE_M, STANDOFF_M

from .robot.safety import SafetyConfig
from .sim.perturb import PerturbConfig
from .sim.scene import GENERATORS, generate_scene


class ScenarioError(ConfigError):
    """A scenario file is malformed."""


# -- sections every task has ----------------------------------------------------------------------------------


@dataclass
class SceneConfig:
    """The procedural scene: a generator (``kind``) and its parameters (ranges are [min, max], drawn per seed)."""

    kind: str = "table"
    params: dict = field(default_factory=dict)
    # the look (``sim.appearance``): plain (flat-shaded), train (the planner's training ranges), novel (held out)
    appearance: Literal["plain", "train", "novel"] = "plain"

    def validate(self, path: str) -> None:
        if self.kind not in GENERATORS:
            close = difflib.get_close_matches(self.kind, GENERATORS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(f"{path}.kind: unknown scene generator {self.kind!r}{hint}; allowed: "
                              f"{', '.join(GENERATORS)}")
        from_dict(GENERATORS[self.kind][0], self.params, f"{path}.params")

    @property
    def params_obj(self):
        """The generator's parameters (its dataclass), checked."""
        return from_dict(GENERATORS[self.kind][0], self.params, "scene.params")

    def build(self, seed: int):
        """The scene of ``seed``."""
        return generate_scene(self.kind, self.params_obj, seed, self.appearance)


@dataclass
class SimSensors:
    """Errors of the simulated accelerometer (MuJoCo's is ideal), in the IMU frame."""

    acc_bias_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    acc_noise_mps2: NonNegative = 0.0  # white noise, standard deviation per 2 ms sample
    seed: int = 0  # added to the run's seed


@dataclass
class SimConfig:
    """The simulator: control period (a multiple of the 2 ms physics step), metrics sampling, sensor errors."""

    control_dt_s: Annotated[float, Range(lo=0.002)] = 0.002
    metrics_dt_s: Positive = 0.02  # truth sampling period (clearance, traces)
    sensors: SimSensors = field(default_factory=SimSensors)
    perturb: PerturbConfig = field(default_factory=PerturbConfig)  # the simulated robot differs from the model

    def validate(self, path: str) -> None:
        if abs(self.control_dt_s / 0.002 - round(self.control_dt_s / 0.002)) > 1e-9:
            raise ConfigError(f"{path}.control_dt_s: must be a multiple of the 0.002 s physics step, "
                              f"got {self.control_dt_s}")


# -- the reach ----------------------------------------------------------------------------------------------


@dataclass
class DepthCameraConfig:
    """The head camera's depth stream (a D435 on the G1) as the simulator renders it, with an assumed D435-like error
    model (``g1_stack.perception.tabletop``)."""

    size_px: Annotated[int, Range(16, 512)] = 128  # square depth image (the D435 streams up to 848x480)
    sigma_at_1m_m: NonNegative = 0.003  # depth noise sigma = this * z^2
    dropout: Annotated[float, Range(0.0, 1.0, hi_open=True)] = 0.02  # fraction of pixels without depth


@dataclass
class PregraspConfig:
    """Where the palm goes: beside the target, palm facing it, ``standoff_m`` from its surface
    (``models.g1.pregrasp``)."""

    hand: Literal["auto", "left", "right"] = "auto"  # auto: the hand on the target's side
    standoff_m: Annotated[float, Range(0.0, 0.5, lo_open=True, hi_open=True)] = STANDOFF_M
    palm_above_table_m: float = PALM_ABOVE_TABLE_M  # lowest palm-centre height above the table top
    # truth: the object's true pose; vision: the planner's look; heuristic: the planner-free baseline, a fixed point
    # ahead (heuristic_point_m) for the depth stream to measure the table and object around
    target: Literal["truth", "vision", "heuristic"] = "truth"
    looks: Annotated[int, Range(lo=1)] = 1  # vision: plans of the image whose median approach point is the target
    # vision: "depth": the depth stream measures the table top and the object around the planner's approach point
    # and the target is built from that geometry; "none": the planner's approach point alone
    refine: Literal["none", "depth"] = "none"
    depth: DepthCameraConfig = field(default_factory=DepthCameraConfig)
    heuristic_point_m: tuple[float, float, float] = (0.35, 0.0, 0.72)  # (ahead, left, height) from the base
    # vision: how the target is named. image: the object the head camera sees (a table with one object); reference:
    # the object shown once in a reference image (rendered at the start from another viewpoint, or the PNG at
    # reference_png), its attention matched by the planner (``attention_from_reference``)
    by: Literal["image", "reference"] = "image"
    reference_png: str | None = None
    reference_distance_m: Span = (0.7, 1.1)  # the rendered reference's viewpoint, from the object [m]

    def validate(self, path: str) -> None:
        if self.target == "heuristic" and self.refine != "depth":
            raise ConfigError(f"{path}.refine: target heuristic needs refine: depth (the fixed point is only where "
                              "the depth stream looks)")
        if self.by == "reference" and self.target != "vision":
            raise ConfigError(f"{path}.by: reference names the target for the planner; it needs target: vision "
                              f"(got {self.target!r})")
        if self.reference_png is not None and self.by != "reference":
            raise ConfigError(f"{path}.reference_png: only read with by: reference")


@dataclass
class ReachPhaseConfig:
    """The reach phase: standing balance for ``stand_before_s``, then the IK path through ruckig until the palm is
    still (slower than ``settle_speed_m_s`` for ``settle_hold_s``), at most ``max_duration_s`` (from its start)."""

    stand_before_s: NonNegative = 0.5
    max_duration_s: Positive = 12.0
    settle_speed_m_s: Positive = 0.005
    settle_hold_s: NonNegative = 0.5
    # once settled, re-plan from the robot's own palm estimate while it is more than correction_tol_m from the
    # commanded target, at most this many times (a robot whose own controller moves the pelvis under the reach)
    max_corrections: Annotated[int, Range(lo=0, zero="no corrections")] = 0
    correction_tol_m: Positive = 0.005
    # a plan whose final pose tilts the torso more than this from upright is not executed: the robot stands and the
    # phase ends "target_unreachable" (folded over a table for an object out of reach, the standing balance does
    # not hold it: docs/planner.md, pregrasp_clutter)
    max_torso_tilt_rad: Annotated[float, Range(lo=0.0, zero="no limit")] = 0.6

    def validate(self, path: str) -> None:
        if self.max_duration_s <= self.stand_before_s:
            raise ConfigError(f"{path}.max_duration_s: must exceed stand_before_s")


@dataclass
class SuccessConfig:
    pos_tol_m: Positive = 0.02  # palm position error [m]
    ori_tol_rad: Positive = 0.15  # palm orientation error [rad]


# -- walking --------------------------------------------------------------------------------------------------


@dataclass
class WalkCommand:
    """One velocity command (heading frame), held for ``duration_s``."""

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0
    duration_s: Positive = 1.0


@dataclass
class Push:
    """An instant change of the base's linear velocity (world frame) at ``t_s``: a disturbance by the simulator."""

    t_s: float
    dv_mps: tuple[float, float, float]


RandomKind = Literal["forward", "backward", "lateral", "turn", "mixed", "stop"]


@dataclass
class RandomCommands:
    """A walk's command sequence and pushes drawn from the run's seed (``count`` > 0), for checks with sequences that
    are in no file. Each command is one of ``kinds`` (chosen uniformly), held for a duration in ``duration_s``:
    forward (vx in [0.1, max_vx]), backward (vx in [-max_backward, -0.05]), lateral (|vy| in [0.05, max_vy]),
    turn (|wz| in [0.2, max_wz]), mixed (vx, |vy|, |wz| each 0.3-0.8 of their limits, random signs) or
    stop. ``pushes`` pushes of ``push_mps`` in random horizontal directions fall at random times of the sequence
    (at least ``push_gap_s`` apart and after the first command began). The drawn sequence is in metrics.json."""

    count: Annotated[int, Range(lo=0, zero="off: the scenario's own commands and pushes")] = 0
    kinds: tuple[RandomKind, ...] = ("forward", "lateral", "turn", "mixed", "stop")
    duration_s: Span = (3.0, 4.5)
    max_vx: NonNegative = 0.5
    max_backward: NonNegative = 0.0
    max_vy: NonNegative = 0.2
    max_wz: NonNegative = 0.6
    pushes: Annotated[int, Range(lo=0)] = 2
    push_mps: NonNegative = 0.3
    push_gap_s: NonNegative = 4.0

    def validate(self, path: str) -> None:
        if not self.kinds:
            raise ConfigError(f"{path}.kinds: empty list; allowed: {', '.join(RandomKind.__args__)}")
        if not self.duration_s[0] > 0:
            raise ConfigError(f"{path}.duration_s: [min, max] with 0 < min <= max, got {list(self.duration_s)}")


@dataclass
class WalkPhaseConfig:
    """The walk: standing ``stand_before_s`` before the first command and ``stand_after_s`` after the last (the
    metrics include both)."""

    stand_before_s: NonNegative = 1.0
    stand_after_s: NonNegative = 2.0


@dataclass
class PathSpec:
    """follow_path: waypoints (x, y) in the world frame, the robot starting at the scene's start pose."""

    waypoints: list[list[float]] = field(default_factory=lambda: [[1.0, 0.0]])  # [[x, y], ...]
    final_heading_rad: float | None = None
    goal_tolerance_m: Positive = 0.15  # success radius (the follower stops at its own, tighter tolerance)
    timeout_s: Positive = 40.0  # after stand_before_s
    stand_before_s: NonNegative = 1.0  # standing before following


# -- vision ---------------------------------------------------------------------------------------------------


@dataclass
class NavConfig:
    """Vision navigation (goal_nav, ref_goal, explore, walk_then_reach): the planner in the loop."""

    # baselines: gt_attention and straight (oracles: they read the truth); heuristic (planner-free: a straight line
    # to heuristic_ahead_m in front of the start, then as nav.goal_refine says); nomad (the NoMaD-style policy,
    # planner.nomad: its waypoints followed unchecked, the goal given as a picture of the target seen from
    # elsewhere, on goal_nav too; goal_nav, ref_goal and explore only)
    planner: Literal["diffusion", "gt_attention", "straight", "heuristic", "nomad"] = "diffusion"
    heuristic_ahead_m: Positive = 2.5
    plan_hz: Annotated[float, Range(0.5, 50.0)] = 10.0  # of robot time
    stand_before_s: NonNegative = 1.0  # standing before the first plan
    max_duration_s: Positive = 30.0
    arrive_m: Positive = 0.15  # goal_nav ends this close to the (frozen) goal estimate, by the robot's own estimate
    freeze_m: NonNegative = 1.0  # the goal estimate is frozen once this close
    # near the goal estimate (within near_goal_m) with no plan passing the check (near a table the footprint check
    # sees the table): "freeze": the last goal estimate is frozen and walked to; "stop": the robot counts as arrived
    # where it stands (walk_then_reach: the approach, with its own looks, takes over); "none": it stands until plans
    # pass
    near_goal_no_plan: Literal["none", "freeze", "stop"] = "none"
    near_goal_m: NonNegative = 1.6
    goal_filter_n: Annotated[int, Range(lo=1)] = 5  # the goal estimate: median of the last n planned goals
    stop_short_m: NonNegative = 0.2  # stop this far before the frozen goal estimate (the table is behind it)
    success_m: Positive = 0.5  # goal_nav success radius (truth), as in the paper
    # explore success: no collision, no fall, and the base walked at least this far (standing still is not exploring)
    explore_min_distance_m: NonNegative = 1.5
    coverage_radius_m: Positive = 0.5  # explore's area covered: the floor within this of the base's path
    max_off_floor_m: Positive = 0.25  # plan check: lifted waypoints on the floor plane
    min_traversability: NonNegative = 0.5  # plan check: predicted traversable at each waypoint (> 1: none passes)
    # plan check: and this far either side of the path (the hands reach 0.28 m)
    footprint_half_width_m: Annotated[float, Range(lo=0.0, zero="off")] = 0.35
    min_goal_attention: NonNegative = 0.05  # goal modes: a lower attention peak is "goal not visible" (> 1: always)
    stop_after_rejects: Annotated[int, Range(lo=1)] = 5
    on_reject: Literal["stop", "keep"] = "stop"  # stop: after keep_rejects, slow to a stand; keep: follow the last path
    keep_rejects: Annotated[int, Range(lo=0)] = 2  # rejections in a row through which the last path is followed
    resume_accepts: Annotated[int, Range(lo=1)] = 2  # after a stop, plans in a row that must pass before walking on
    search_turn_rad_s: Annotated[float, Range(zero="stand")] = 0.0  # explore: turn in place while no plan passes
    # goal_nav: "depth": the goal point measured by the head camera's depth stream
    # (``perception.tabletop.table_approach_point``: 0.45 m in front of the table top the planner's goal points at,
    # toward where the robot started), from depth_within_m on, until within refine_until_m of it; once frozen the
    # robot walks only to the measurement, never blind. "none": the planner's goal estimate alone (ref_goal's goals
    # may have no horizontal top)
    goal_refine: Literal["none", "depth"] = "none"
    refine_until_m: NonNegative = 0.3
    depth_within_m: NonNegative = 1.6  # from the head camera a 0.65 m table top is in view only within ~1.6 m
    depth: DepthCameraConfig = field(default_factory=DepthCameraConfig)
    # a measured goal is walked to holonomically, ending face-on to the table (pure pursuit turns to walk forward)
    final_move: PoseApproachConfig = field(default_factory=lambda: PoseApproachConfig(max_speed_m_s=0.2,
                                                                                      turn_first_rad=0.12))


@dataclass
class ApproachConfig:
    """walk_then_reach: from where navigation stops to the stance for the reach. The planner in pre-grasp mode
    locates the target object; the stance puts it where reaches start (the pre-grasp training views: table edge
    0.20-0.26 m ahead, object 0.26-0.38 m ahead, 0.10-0.22 m aside)."""

    # approach point ahead of the pelvis at the stance (heading frame): the object sits 0.06-0.12 m behind the
    # table's edge, so the pelvis stays 0.23-0.29 m from it (the knees rise to a 0.6 m table top when closer)
    object_forward_m: Annotated[float, Range(0.1, 0.6)] = 0.35
    object_lateral_m: Span = (0.10, 0.17)  # |aside| of the approach point, clamped into this range
    plan_hz: Positive = 5.0  # pre-grasp looks while standing still (robot time)
    filter_n: Annotated[int, Range(lo=1)] = 5  # the object estimate: median of the last n
    correct_m: NonNegative = 0.05  # after a step, looking again: step again if the stance is off by more
    correct_yaw_rad: NonNegative = 0.08  # ... or its heading (square_to_table)
    max_corrections: Annotated[int, Range(lo=0)] = 1
    max_duration_s: Positive = 25.0
    settle_s: NonNegative = 0.5  # standing still before each look and before the controller switch
    move: PoseApproachConfig = field(default_factory=PoseApproachConfig)
    # with pregrasp.refine: depth, looks that see no object on the table turn the robot in place to search: this
    # far, then twice as far toward the side where more of the table shows, then this far to the other side
    search_turn_rad: NonNegative = 0.6
    max_searches: Annotated[int, Range(lo=0)] = 3
    square_to_table: bool = True  # step to the stance facing the measured table edge squarely
    min_edge_m: NonNegative = 0.22  # depth tracking while stepping: the stance's pelvis at least this far from the edge
    backoff_m: NonNegative = 0.08  # the edge out of the camera's view (nearer than that): step back at least this far
    track_top_tolerance_m: NonNegative = 0.01  # ... a measurement counts if its top is this close to the looks' top
    track_jump_m: NonNegative = 0.05  # ... and its object point this close to the last one
    # a step to the stance that carries the robot this much further from it than it has been on this move is
    # stopped: the robot stands, settles and looks again
    diverge_m: Positive = 0.15
    # the reach starts only this close to the stance (by the robot's own odometry); further off the task ends
    # standing, status stance_not_reached
    max_stance_error_m: NonNegative = 0.10

    def validate(self, path: str) -> None:
        if self.object_lateral_m[0] < 0:
            raise ConfigError(f"{path}.object_lateral_m: need 0 <= min <= max, got {list(self.object_lateral_m)}")


# -- the scenarios, one per task ------------------------------------------------------------------------------


@dataclass
class _Scenario:
    task: str
    scene: SceneConfig = field(default_factory=SceneConfig)
    description: str = ""
    name: str = ""  # the file's stem unless given
    sim: SimConfig = field(default_factory=SimConfig)
    safety: SafetyConfig = field(default_factory=lambda: SafetyConfig(gain_ramp_s=0.0))


@dataclass
class _Reaching:
    pregrasp: PregraspConfig = field(default_factory=PregraspConfig)
    reach: ReachPhaseConfig = field(default_factory=ReachPhaseConfig)
    ik: IkConfig = field(default_factory=IkConfig)
    balance: BalanceConfig = field(default_factory=BalanceConfig)
    smoothing: SmoothingConfig = field(default_factory=SmoothingConfig)
    success: SuccessConfig = field(default_factory=SuccessConfig)


@dataclass
class _Walking:
    walking: WalkingConfig = field(default_factory=WalkingConfig)
    command_limits: CommandLimits = field(default_factory=CommandLimits)


@dataclass
class PregraspScenario(_Reaching, _Scenario):
    """Standing whole-body reach to the pre-grasp pose (target from the object's true pose or from the planner)."""

    task: Literal["pregrasp"] = "pregrasp"


@dataclass
class WalkScenario(_Walking, _Scenario):
    """Velocity commands held in order (or drawn from the seed), optional pushes."""

    task: Literal["walk"] = "walk"
    scene: SceneConfig = field(default_factory=lambda: SceneConfig(kind="flat"))
    commands: list[WalkCommand] = field(default_factory=list)
    pushes: list[Push] = field(default_factory=list)
    random_commands: RandomCommands = field(default_factory=RandomCommands)
    walk: WalkPhaseConfig = field(default_factory=WalkPhaseConfig)


@dataclass
class FollowPathScenario(_Walking, _Scenario):
    """Waypoints in the world frame, obstacles in the scene; the path follower on the robot's own odometry."""

    task: Literal["follow_path"] = "follow_path"
    scene: SceneConfig = field(default_factory=lambda: SceneConfig(kind="course"))
    path: PathSpec = field(default_factory=PathSpec)
    follower: PathFollowerConfig = field(default_factory=PathFollowerConfig)


@dataclass
class NavScenario(_Walking, _Scenario):
    """The planner in the loop: walk to the table it picks (goal_nav), to an object shown in a reference image
    (ref_goal), or explore."""

    task: Literal["goal_nav", "ref_goal", "explore"] = "goal_nav"
    scene: SceneConfig = field(default_factory=lambda: SceneConfig(kind="room"))
    nav: NavConfig = field(default_factory=NavConfig)
    follower: PathFollowerConfig = field(default_factory=PathFollowerConfig)


@dataclass
class WalkThenReachScenario(_Reaching, _Walking, _Scenario):
    """Walk to a table where the planner points, step into a stance it locates, reach the object it sees."""

    task: Literal["walk_then_reach"] = "walk_then_reach"
    nav: NavConfig = field(default_factory=NavConfig)
    follower: PathFollowerConfig = field(default_factory=PathFollowerConfig)
    approach: ApproachConfig = field(default_factory=ApproachConfig)


SCENARIOS: dict[str, type] = {"pregrasp": PregraspScenario, "walk": WalkScenario, "follow_path": FollowPathScenario,
                              "goal_nav": NavScenario, "ref_goal": NavScenario, "explore": NavScenario,
                              "walk_then_reach": WalkThenReachScenario}
TASKS = tuple(SCENARIOS)
Scenario = PregraspScenario | WalkScenario | FollowPathScenario | NavScenario | WalkThenReachScenario


def scenario_from_dict(raw: dict, path: str = ""):
    """The scenario of ``raw["task"]``, every field checked."""
    task = raw.get("task")
    if task not in SCENARIOS:
        close = difflib.get_close_matches(str(task), TASKS, n=1) if isinstance(task, str) else []
        hint = f"; did you mean {close[0]!r}?" if close else ""
        what = "missing required field 'task'" if task is None else f"task: unknown task {task!r}{hint}"
        raise ConfigError(f"{what}; allowed tasks: {', '.join(TASKS)}")
    cls = SCENARIOS[task]
    allowed = [f.name for f in fields(cls)]
    for k in raw:
        if k not in allowed:
            other = [t for t, c in SCENARIOS.items() if k in {f.name for f in fields(c)}]
            if other:
                raise ConfigError(f"{k}: not a section of a {task} scenario (it belongs to {', '.join(other)}); "
                                  f"allowed sections: {', '.join(allowed)}")
    return from_dict(cls, raw, path)


def shipped_scenarios() -> Path:
    """The scenario files that come with the stack: ``g1_stack/scenarios`` in an installed wheel, ``scenarios/`` in
    a source checkout."""
    here = Path(__file__).resolve().parent
    for d in (here / "scenarios", here.parent / "scenarios"):
        if d.is_dir():
            return d
    return here.parent / "scenarios"


def find_scenario(path: str | Path) -> Path:
    """``path`` if it is a file; else a shipped scenario of that name (``walk_random``, ``walk_random.yaml`` or
    ``scenarios/walk_random.yaml``, so the README's commands work from an installed wheel too)."""
    path = Path(path)
    if path.is_file():
        return path
    if path.parent in (Path("."), Path("scenarios")):
        shipped = shipped_scenarios() / (path.name if path.suffix else f"{path.name}.yaml")
        if shipped.is_file():
            return shipped
    names = ", ".join(sorted(p.stem for p in shipped_scenarios().glob("*.yaml")))
    raise ScenarioError(f"{path}: no such scenario file (shipped scenarios, by name: {names})")


def load_scenario(path: str | Path, overrides: list[str] | None = None):
    """Read and validate a scenario file (or a shipped one by name); ``overrides`` are ``key=value`` strings
    (``--set``)."""
    path = find_scenario(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ScenarioError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(raw, dict):
        raise ScenarioError(f"{path}: a scenario file is a mapping with at least 'task' and 'scene'")
    try:
        raw = apply_overrides(raw, overrides or [])
        sc = scenario_from_dict(raw)
    except ConfigError as e:
        raise ScenarioError(f"{path}: {str(e).lstrip('.')}") from None
    sc.name = sc.name or path.stem
    sc.source, sc.overrides = str(path), list(overrides or [])  # for the results' provenance
    return sc


def scenario_schema() -> dict:
    """JSON Schema of a scenario file: one variant per task (chosen by ``task``), each scene generator's params."""
    variants = []
    for cls in dict.fromkeys(SCENARIOS.values()):
        s = json_schema(cls)
        s["required"] = ["task"]
        s["properties"]["scene"]["properties"]["kind"]["enum"] = list(GENERATORS)
        s["properties"]["scene"]["properties"]["params"] = {
            "anyOf": [json_schema(GENERATORS[k][0]) for k in GENERATORS],
            "description": "the generator's fields (by scene.kind)"}
        variants.append(s)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": "g1-stack scenario",
            "oneOf": variants}
