"""Choose the robot a scenario runs on: the in-process simulator or a robot over DDS (the
DDS sim server or the real G1), always behind the safety layer unless told otherwise."""

from __future__ import annotations

from dataclasses import dataclass

from ..bridge.timing import check_rt_priority, realtime_priority
from .safety import SafetyConfig, SafetyLayer

BACKENDS = ("sim", "dds")
MODES = ("lowlevel", "highlevel")


@dataclass
class RobotOptions:
    backend: str = "sim"  # sim: in process; dds: over DDS (sim server or robot)
    domain: int = 1  # DDS domain: Unitree uses 0 for the robot, 1 for the simulator
    iface: str | None = "lo"
    arm_sdk: bool = False  # publish rt/arm_sdk (arms and waist only) instead of rt/lowcmd
    safety: bool = True
    dry_run: bool = False  # dds: subscribe only, record what would be sent
    on_create: object = None  # called with the robot once made (deploy uses it for its start order and e-stop)
    # dds: "highlevel" walks through the robot's own loco controller (SetVelocity) and reaches through rt/arm_sdk,
    # whose weight stays 0 until the reach engages it; "lowlevel": this stack commands every motor (or arm_sdk)
    mode: str = "lowlevel"
    # dds: this process's control loop (and the DDS and watchdog threads started after it) under SCHED_FIFO at this
    # priority, as a robot's control loop runs (needs CAP_SYS_NICE or root; 0: the normal scheduler)
    rt_priority: int = 0

    def __post_init__(self):
        if self.backend not in BACKENDS:
            raise ValueError(f"--robot {self.backend!r}: allowed {', '.join(BACKENDS)}")
        if self.mode not in MODES:
            raise ValueError(f"--mode {self.mode!r}: allowed {', '.join(MODES)}")
        if self.mode == "highlevel":
            if self.backend != "dds":
                raise ValueError("--mode highlevel: a robot over DDS only (--robot dds); the in-process simulator "
                                 "has no loco service")
            self.arm_sdk = True
        if check_rt_priority(self.rt_priority) and self.backend != "dds":
            raise ValueError("--rt-priority: a robot over DDS only (--robot dds); the in-process simulator keeps no "
                             "wall-clock rate")
        if self.backend != "sim" and not self.safety:
            raise ValueError("--no-safety: the simulator only; a robot over DDS always runs behind the safety layer")


def make_robot(world, opts: RobotOptions | None = None, safety: SafetyConfig | None = None, sim_sensors=None,
               sim_perturb=None):
    """The robot for ``world``: ``MujocoRobot`` or ``DdsRobot``, wrapped in ``SafetyLayer``. ``sim_sensors``
    (``g1_stack.scenario.SimSensors``): the simulated accelerometer's errors; ``sim_perturb``
    (``g1_stack.sim.perturb.PerturbConfig``): its motor drivers' latency, IMU and encoder errors (sim only)."""
    opts = opts or RobotOptions()
    if opts.backend == "sim":
        from .mujoco_backend import MujocoRobot
        ss = sim_sensors
        robot = MujocoRobot(world) if ss is None else MujocoRobot(
            world, acc_bias_mps2=ss.acc_bias_mps2, acc_noise_mps2=ss.acc_noise_mps2, noise_seed=ss.seed,
            perturb=sim_perturb)
    else:
        from ..bridge.dds_robot import DdsRobot

        realtime_priority(opts.rt_priority)  # before the robot: its DDS and watchdog threads inherit it
        robot = DdsRobot(opts.domain, opts.iface, arm_sdk=opts.arm_sdk, world=world, dry_run=opts.dry_run,
                         arm_engage_at_first_write=opts.mode != "highlevel")
    robot = SafetyLayer(robot, safety) if opts.safety else robot
    if opts.on_create is not None:
        opts.on_create(robot)
    return robot
