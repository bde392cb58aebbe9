"""Scenario files (YAML): the task, the scene generator and its parameters, and the settings
of every part. ``load_scenario`` validates everything and raises ``ScenarioError`` naming the
file, the field and what is allowed."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from control.balance import BalanceConfig
from control.ik import IkConfig
from control.locomotion.commands import CommandLimits, PathFollowerConfig, PoseApproachConfig
from control.locomotion.walking import WalkingConfig
from control.smoothing import SmoothingConfig

from .robot.safety import SafetyConfig
from models.config import ConfigError, apply_overrides, from_dict
from .sim.scene import GENERATORS

TASKS = ("pregrasp", "walk", "follow_path", "goal_nav", "explore", "ref_goal", "walk_then_reach")
HANDS = ("auto", "left", "right")


class ScenarioError(ConfigError):
    """A scenario file is malformed."""


@dataclass
class SceneConfig:
    kind: str = "table"
    params: dict = field(default_factory=dict)

    def validate(self, path: str) -> None:
        if self.kind not in GENERATORS:
            raise ConfigError(f"{path}.kind: unknown scene generator {self.kind!r}; allowed: {', '.join(GENERATORS)}")
        self.params_obj = from_dict(GENERATORS[self.kind][0], self.params, f"{path}.params")


@dataclass
class DepthCameraConfig:
    """The head camera's depth stream (a D435 on the G1) as the simulator renders it, with an
    assumed D435-like error model (``g1_stack.perception.tabletop``)."""

    size_px: int = 128  # square depth image (the D435 streams up to 848x480)
    sigma_at_1m_m: float = 0.003  # depth noise sigma = this * z^2
    dropout: float = 0.02  # fraction of pixels without depth

    def validate(self, path: str) -> None:
        if not 16 <= self.size_px <= 512:
            raise ConfigError(f"{path}.size_px: must be in [16, 512], got {self.size_px}")
        if self.sigma_at_1m_m < 0 or not 0 <= self.dropout < 1:
            raise ConfigError(f"{path}: sigma_at_1m_m must be >= 0 and dropout in [0, 1), "
                              f"got {self.sigma_at_1m_m}, {self.dropout}")


@dataclass
class PregraspConfig:
    """Where the palm goes: beside the target, palm facing it, ``standoff_m`` from its surface."""

    hand: str = "auto"  # auto: the hand on the target's side
    standoff_m: float = 0.08  # palm centre to the object's surface along the approach axis
    palm_above_table_m: float = 0.075  # lowest palm-centre height above the table top
    target: str = "truth"  # truth: from the object's true pose; vision: the diffusion planner on the head camera
    looks: int = 1  # vision: plans of the image whose median approach point is the target
    # vision: "depth": the head camera's depth stream measures the table top and the object around
    # the planner's approach point, and the target is built from that geometry (``g1_stack.perception.tabletop``);
    # "none": the planner's approach point alone
    refine: str = "none"
    depth: DepthCameraConfig = field(default_factory=lambda: DepthCameraConfig())

    def validate(self, path: str) -> None:
        if self.target not in ("truth", "vision"):
            raise ConfigError(f"{path}.target: {self.target!r} is not allowed; allowed: truth, vision")
        if self.refine not in ("none", "depth"):
            raise ConfigError(f"{path}.refine: {self.refine!r} is not allowed; allowed: none, depth")
        if self.hand not in HANDS:
            raise ConfigError(f"{path}.hand: {self.hand!r} is not allowed; allowed: {', '.join(HANDS)}")
        if not 0.0 < self.standoff_m < 0.5:
            raise ConfigError(f"{path}.standoff_m: must be in (0, 0.5) m, got {self.standoff_m}")


@dataclass
class SimConfig:
    max_duration_s: float = 12.0  # hard stop of the closed loop [s of sim time]
    stand_before_s: float = 0.5  # balance only, before the reach starts
    control_dt_s: float = 0.002  # balance + smoothing period (physics is 0.002)
    settle_speed_m_s: float = 0.005  # palm speed under which the reach counts as settled
    settle_hold_s: float = 0.5  # ... for this long
    metrics_dt_s: float = 0.02  # clearance sampling period

    def validate(self, path: str) -> None:
        if self.control_dt_s < 0.002 or abs(self.control_dt_s / 0.002 - round(self.control_dt_s / 0.002)) > 1e-9:
            raise ConfigError(f"{path}.control_dt_s: must be a multiple of the 0.002 s physics step, "
                              f"got {self.control_dt_s}")
        if self.max_duration_s <= self.stand_before_s:
            raise ConfigError(f"{path}.max_duration_s: must exceed stand_before_s")


@dataclass
class SuccessConfig:
    pos_tol_m: float = 0.02
    ori_tol_rad: float = 0.15


@dataclass
class WalkCommand:
    """One velocity command (heading frame), held for ``duration_s``."""

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0
    duration_s: float = 1.0

    def validate(self, path: str) -> None:
        if self.duration_s <= 0:
            raise ConfigError(f"{path}.duration_s: must be > 0, got {self.duration_s}")


@dataclass
class Push:
    """An instant change of the base's linear velocity (world frame) at ``t_s``: a disturbance."""

    t_s: float
    dv_mps: tuple[float, float, float]


RANDOM_COMMAND_KINDS = ("forward", "backward", "lateral", "turn", "mixed", "stop")


@dataclass
class RandomCommands:
    """A walk's command sequence and pushes drawn from the run's seed (``count`` > 0), for checks with sequences that
    are in no file. Each command is one of ``kinds`` (chosen uniformly), held for a duration in ``duration_s``:
    forward (vx in [0.1, max_vx]), backward (vx in [-max_backward, -0.05]), lateral (|vy| in [0.05, max_vy]),
    turn (|wz| in [0.2, max_wz]), mixed (vx, |vy|, |wz| each 0.3-0.8 of their limits, random signs) or
    stop. ``pushes`` pushes of ``push_mps`` in random horizontal directions fall at random times of the sequence
    (at least ``push_gap_s`` apart and after the first command began). The drawn sequence is in metrics.json."""

    count: int = 0  # 0: off (the scenario's own commands and pushes)
    kinds: tuple = ("forward", "lateral", "turn", "mixed", "stop")
    duration_s: tuple = (3.0, 4.5)
    max_vx: float = 0.5
    max_backward: float = 0.0
    max_vy: float = 0.2
    max_wz: float = 0.6
    pushes: int = 2
    push_mps: float = 0.3
    push_gap_s: float = 4.0

    def validate(self, path: str) -> None:
        if self.count < 0:
            raise ConfigError(f"{path}.count: must be >= 0 (0: off), got {self.count}")
        bad = [k for k in self.kinds if k not in RANDOM_COMMAND_KINDS]
        if bad or not self.kinds:
            raise ConfigError(f"{path}.kinds: unknown {bad or 'empty list'}; allowed: {', '.join(RANDOM_COMMAND_KINDS)}")
        if len(self.duration_s) != 2 or not 0 < self.duration_s[0] <= self.duration_s[1]:
            raise ConfigError(f"{path}.duration_s: [min, max] with 0 < min <= max, got {list(self.duration_s)}")
        for k in ("max_vx", "max_backward", "max_vy", "max_wz", "push_mps", "push_gap_s"):
            if getattr(self, k) < 0:
                raise ConfigError(f"{path}.{k}: must be >= 0, got {getattr(self, k)}")
        if self.pushes < 0:
            raise ConfigError(f"{path}.pushes: must be >= 0, got {self.pushes}")


@dataclass
class PathSpec:
    """follow_path: waypoints (x, y) in the world frame, the robot starting at the scene's start pose."""

    waypoints: list[list[float]] = field(default_factory=lambda: [[1.0, 0.0]])  # [[x, y], ...]
    final_heading_rad: float | None = None
    goal_tolerance_m: float = 0.15  # success radius (the follower stops at its own, tighter tolerance)
    timeout_s: float = 40.0


@dataclass
class NavConfig:
    """Vision navigation (goal_nav, ref_goal, explore, walk_then_reach): the planner in the loop."""

    planner: str = "diffusion"  # diffusion | gt_attention (baseline) | straight (baseline: line to the true goal)
    plan_hz: float = 10.0  # of robot time
    max_duration_s: float = 30.0
    arrive_m: float = 0.15  # goal_nav ends this close to the (frozen) goal estimate, by the robot's own estimate
    freeze_m: float = 1.0  # the goal estimate is frozen once this close
    # near the goal estimate (within near_goal_m) with no plan passing the check (near a table the
    # footprint check sees the table): "freeze": the last goal estimate is frozen and walked to
    # blind; "stop": the robot counts as arrived where it stands (walk_then_reach: the approach,
    # with its own looks, takes over); "none": it keeps standing until plans pass
    near_goal_no_plan: str = "none"
    near_goal_m: float = 1.6
    goal_filter_n: int = 5  # the goal estimate: median of the last n planned goals
    stop_short_m: float = 0.2  # stop this far before the frozen goal estimate (its error is ~0.2 m; the table is behind it)
    success_m: float = 0.5  # goal_nav success radius (truth), as in the paper
    max_off_floor_m: float = 0.25  # plan check: lifted waypoints on the floor plane
    min_traversability: float = 0.5  # plan check: predicted traversable at each waypoint
    footprint_half_width_m: float = 0.35  # plan check: and this far either side of the path (the hands reach 0.28 m; 0: off)
    min_goal_attention: float = 0.05  # goal modes: an attention peak under this is "goal not visible"
    stop_after_rejects: int = 5
    on_reject: str = "stop"  # stop: after keep_rejects, slow to a stand until plans pass; keep: follow the previous path
    keep_rejects: int = 2  # rejections in a row through which the last accepted path is still followed
    resume_accepts: int = 2  # after a stop, plans in a row that must pass before walking on
    search_turn_rad_s: float = 0.0  # explore: turn in place at this rate while no plan passes (0: stand)
    # goal_nav: "depth": the goal point measured by the head camera's depth stream
    # (``perception.tabletop.table_approach_point``: 0.45 m in front of the table top the planner's goal
    # points at, toward where the robot started), from depth_within_m on, until within
    # refine_until_m of it; once frozen the robot walks only to the measurement (median of the
    # last goal_filter_n), never blind. "none": the planner's goal estimate alone. (ref_goal's
    # goals may have no horizontal top: leave it at none there)
    goal_refine: str = "none"
    refine_until_m: float = 0.3
    depth_within_m: float = 1.6  # depth looks once the planner's goal estimate is this near (from the head
    # camera a 0.65 m table top is in view only within about 1.6 m)
    depth: DepthCameraConfig = field(default_factory=DepthCameraConfig)
    # ... and a measured goal is walked to holonomically, ending face-on to the table (pure pursuit
    # turns to walk forward: past the goal it turned about next to the table, seed 2009's hand hit it)
    final_move: PoseApproachConfig = field(default_factory=lambda: PoseApproachConfig(max_speed_m_s=0.2,
                                                                                      turn_first_rad=0.12))

    def validate(self, path: str) -> None:
        if self.planner not in ("diffusion", "gt_attention", "straight"):
            raise ConfigError(f"{path}.planner: {self.planner!r} is not allowed; allowed: diffusion, gt_attention, "
                              f"straight")
        if self.on_reject not in ("stop", "keep"):
            raise ConfigError(f"{path}.on_reject: {self.on_reject!r} is not allowed; allowed: stop, keep")
        if self.near_goal_no_plan not in ("none", "freeze", "stop"):
            raise ConfigError(f"{path}.near_goal_no_plan: {self.near_goal_no_plan!r} is not allowed; "
                              f"allowed: none, freeze, stop")
        if not 0.5 <= self.plan_hz <= 50:
            raise ConfigError(f"{path}.plan_hz: must be in [0.5, 50], got {self.plan_hz}")
        if self.goal_refine not in ("none", "depth"):
            raise ConfigError(f"{path}.goal_refine: {self.goal_refine!r} is not allowed; allowed: none, depth")
        self.depth.validate(f"{path}.depth")


@dataclass
class ApproachConfig:
    """walk_then_reach: from where navigation stops to the stance for the reach. The planner in
    pre-grasp mode locates the target object; the stance puts it where reaches start (the
    pre-grasp training views: table edge 0.20-0.26 m ahead, object 0.26-0.38 m ahead, 0.10-0.22 m
    aside)."""

    object_forward_m: float = 0.35  # approach point ahead of the pelvis at the stance (heading frame); the
    # object sits 0.06-0.12 m behind the table's edge, so the pelvis stays 0.23-0.29 m from it (the knees
    # rise to a 0.6 m table top when stepping closer)
    object_lateral_m: tuple[float, float] = (0.10, 0.17)  # |aside| of the approach point, clamped into this range
    plan_hz: float = 5.0  # pre-grasp looks while standing still (robot time)
    filter_n: int = 5  # the object estimate: median of the last n
    correct_m: float = 0.05  # after a step, looking again: step again if the stance is off by more
    correct_yaw_rad: float = 0.08  # ... or its heading (square_to_table)
    max_corrections: int = 1
    max_duration_s: float = 25.0
    settle_s: float = 0.5  # standing still before each look and before the controller switch
    move: PoseApproachConfig = field(default_factory=PoseApproachConfig)
    # with pregrasp.refine: depth, looks that see no object on the table (the depth stream finds
    # none near the planner's point) turn the robot in place to search: this far, then twice as far
    # toward the side where more of the table shows, then this far to the other side (max_searches)
    search_turn_rad: float = 0.6
    max_searches: int = 3
    square_to_table: bool = True  # step to the stance facing the measured table edge squarely
    min_edge_m: float = 0.22  # depth tracking while stepping: the stance's pelvis at least this far from the edge
    backoff_m: float = 0.08  # the edge out of the camera's view (nearer than that): step back at least this far
    track_top_tolerance_m: float = 0.01  # ... a measurement counts if its top is this close to the looks' top
    track_jump_m: float = 0.05  # ... and its object point this close to the last one
    # a step to the stance that carries the robot away (its odometry this much further from the
    # stance than it has been on this move) is stopped: the robot stands, settles and looks again
    # (seed 2017: slow sideways steps mixed with turning drifted 1.2 m the wrong way, then it fell)
    diverge_m: float = 0.15
    # the reach starts only this close to the stance (by the robot's own odometry); further off
    # (the steps used up) the task ends standing, status stance_not_reached (seed 2017 reached from
    # 0.29 m off, the IK stalled and the robot fell)
    max_stance_error_m: float = 0.10

    def validate(self, path: str) -> None:
        if self.diverge_m <= 0 or self.max_stance_error_m < 0:
            raise ConfigError(f"{path}: diverge_m must be > 0 and max_stance_error_m >= 0, "
                              f"got {self.diverge_m}, {self.max_stance_error_m}")
        lo, hi = self.object_lateral_m
        if not 0.0 <= lo <= hi:
            raise ConfigError(f"{path}.object_lateral_m: need 0 <= min <= max, got {self.object_lateral_m}")
        if not 0.1 <= self.object_forward_m <= 0.6:
            raise ConfigError(f"{path}.object_forward_m: must be in [0.1, 0.6] m, got {self.object_forward_m}")


@dataclass
class SimSensors:
    """Errors of the simulated accelerometer (MuJoCo's is ideal), in the IMU frame."""

    acc_bias_mps2: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    acc_noise_mps2: float = 0.0  # white noise, standard deviation per 2 ms sample
    seed: int = 0

    def validate(self, path: str) -> None:
        b = self.acc_bias_mps2
        if not (isinstance(b, (list, tuple)) and len(b) == 3 and all(isinstance(v, (int, float)) for v in b)):
            raise ConfigError(f"{path}.acc_bias_mps2: need 3 numbers [x, y, z], got {b!r}")
        if not self.acc_noise_mps2 >= 0:
            raise ConfigError(f"{path}.acc_noise_mps2: must be >= 0, got {self.acc_noise_mps2}")


@dataclass
class WalkSim:
    stand_before_s: float = 1.0  # standing before the first command
    stand_after_s: float = 2.0  # standing after the last command (metrics include it)
    control_dt_s: float = 0.002
    metrics_dt_s: float = 0.02
    sensors: SimSensors = field(default_factory=SimSensors)


@dataclass
class Scenario:
    task: str
    scene: SceneConfig = field(default_factory=SceneConfig)
    description: str = ""
    pregrasp: PregraspConfig = field(default_factory=PregraspConfig)
    ik: IkConfig = field(default_factory=IkConfig)
    balance: BalanceConfig = field(default_factory=BalanceConfig)
    smoothing: SmoothingConfig = field(default_factory=SmoothingConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    success: SuccessConfig = field(default_factory=SuccessConfig)
    safety: SafetyConfig = field(default_factory=lambda: SafetyConfig(gain_ramp_s=0.0))
    commands: list[WalkCommand] = field(default_factory=list)
    pushes: list[Push] = field(default_factory=list)
    random_commands: RandomCommands = field(default_factory=RandomCommands)
    path: PathSpec = field(default_factory=PathSpec)
    walking: WalkingConfig = field(default_factory=WalkingConfig)
    command_limits: CommandLimits = field(default_factory=CommandLimits)
    follower: PathFollowerConfig = field(default_factory=PathFollowerConfig)
    walk_sim: WalkSim = field(default_factory=WalkSim)
    nav: NavConfig = field(default_factory=NavConfig)
    approach: ApproachConfig = field(default_factory=ApproachConfig)
    name: str = ""

    def validate(self, path: str) -> None:
        if self.task not in TASKS:
            raise ConfigError(f"task: unknown task {self.task!r}; allowed: {', '.join(TASKS)}")


def load_scenario(path: str | Path, overrides: list[str] | None = None) -> Scenario:
    """Read and validate a scenario file; ``overrides`` are ``key=value`` strings (``--set``)."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such scenario file")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ScenarioError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(raw, dict):
        raise ScenarioError(f"{path}: a scenario file is a mapping with at least 'task' and 'scene'")
    if "task" not in raw:
        raise ScenarioError(f"{path}: missing required field 'task'; allowed tasks: {', '.join(TASKS)}")
    try:
        raw = apply_overrides(raw, overrides or [])
        sc = from_dict(Scenario, raw, "")
    except ConfigError as e:
        raise ScenarioError(f"{path}: {str(e).lstrip('.')}") from None
    sc.name = sc.name or path.stem
    return sc
