"""Unitree G1 (29 DoF) constants, keyed by joint name, in Unitree's motor order.

Sources:
- Motor order, ``mode_pr`` and the 35 motor slots: Unitree's ``unitree_hg`` IDL and
  ``unitree_sdk2_python`` G1 examples (motor 0 is the left hip pitch, 28 the right wrist yaw).
- Joint and torque limits: MuJoCo Menagerie ``unitree_g1/g1.xml`` (``range`` and
  ``actuatorfrcrange``). ``models.g1.model`` checks them against the loaded file, so a changed
  asset package fails loudly instead of silently using other limits.
- Velocity limits: Unitree's ``g1_29dof`` URDF ``<limit velocity=...>`` in rad/s.
- Default gains: ``unitree_rl_gym``'s G1 legs (kp 100/100/100/150/40/40, kd 2/2/2/4/2/2) and
  the ``arm_sdk`` examples for the arms (kp 60, kd 1.5); waist and wrists chosen here from the
  joints' load (see ``control.gains`` for the natural-frequency derivation).
"""

from __future__ import annotations

from dataclasses import dataclass

NUM_MOTOR_SLOTS = 35  # unitree_hg LowCmd_/LowState_ carry 35 motor slots; the G1 uses 29.
NUM_MOTORS = 29
ARM_SDK_WEIGHT_SLOT = 29  # rt/arm_sdk: motor_cmd[29].q is the blend weight.


@dataclass(frozen=True)
class JointSpec:
    """One actuated joint of the G1.

    Attributes:
        name: joint name as in the G1 model files (MJCF and URDF agree).
        motor: Unitree motor index (0..28), the slot in LowCmd/LowState.
        q_min_rad, q_max_rad: position limits [rad].
        tau_max_nm: torque limit [N m] (symmetric).
        dq_max_rad_s: velocity limit [rad/s].
        kp, kd: default motor-driver gains [N m/rad], [N m s/rad].
    """

    name: str
    motor: int
    q_min_rad: float
    q_max_rad: float
    tau_max_nm: float
    dq_max_rad_s: float
    kp: float
    kd: float


def _j(motor, name, lo, hi, tau, vel, kp, kd):
    return JointSpec(name, motor, lo, hi, tau, vel, kp, kd)


# fmt: off
JOINTS: tuple[JointSpec, ...] = (
    _j(0,  "left_hip_pitch_joint",       -2.5307,  2.8798,  88, 32, 100, 2.0),
    _j(1,  "left_hip_roll_joint",        -0.5236,  2.9671, 139, 20, 100, 2.0),
    _j(2,  "left_hip_yaw_joint",         -2.7576,  2.7576,  88, 32, 100, 2.0),
    _j(3,  "left_knee_joint",            -0.087267, 2.8798, 139, 20, 150, 4.0),
    _j(4,  "left_ankle_pitch_joint",     -0.87267, 0.5236,  50, 37,  40, 2.0),
    _j(5,  "left_ankle_roll_joint",      -0.2618,  0.2618,  50, 37,  40, 2.0),
    _j(6,  "right_hip_pitch_joint",      -2.5307,  2.8798,  88, 32, 100, 2.0),
    _j(7,  "right_hip_roll_joint",       -2.9671,  0.5236, 139, 20, 100, 2.0),
    _j(8,  "right_hip_yaw_joint",        -2.7576,  2.7576,  88, 32, 100, 2.0),
    _j(9,  "right_knee_joint",           -0.087267, 2.8798, 139, 20, 150, 4.0),
    _j(10, "right_ankle_pitch_joint",    -0.87267, 0.5236,  50, 37,  40, 2.0),
    _j(11, "right_ankle_roll_joint",     -0.2618,  0.2618,  50, 37,  40, 2.0),
    _j(12, "waist_yaw_joint",            -2.618,   2.618,   88, 32, 150, 3.0),
    _j(13, "waist_roll_joint",           -0.52,    0.52,    50, 37, 150, 3.0),
    _j(14, "waist_pitch_joint",          -0.52,    0.52,    50, 37, 150, 3.0),
    _j(15, "left_shoulder_pitch_joint",  -3.0892,  2.6704,  25, 37,  60, 1.5),
    _j(16, "left_shoulder_roll_joint",   -1.5882,  2.2515,  25, 37,  60, 1.5),
    _j(17, "left_shoulder_yaw_joint",    -2.618,   2.618,   25, 37,  60, 1.5),
    _j(18, "left_elbow_joint",           -1.0472,  2.0944,  25, 37,  60, 1.5),
    _j(19, "left_wrist_roll_joint",      -1.97222, 1.97222, 25, 37,  40, 1.0),
    _j(20, "left_wrist_pitch_joint",     -1.61443, 1.61443,  5, 22,  20, 0.5),
    _j(21, "left_wrist_yaw_joint",       -1.61443, 1.61443,  5, 22,  20, 0.5),
    _j(22, "right_shoulder_pitch_joint", -3.0892,  2.6704,  25, 37,  60, 1.5),
    _j(23, "right_shoulder_roll_joint",  -2.2515,  1.5882,  25, 37,  60, 1.5),
    _j(24, "right_shoulder_yaw_joint",   -2.618,   2.618,   25, 37,  60, 1.5),
    _j(25, "right_elbow_joint",          -1.0472,  2.0944,  25, 37,  60, 1.5),
    _j(26, "right_wrist_roll_joint",     -1.97222, 1.97222, 25, 37,  40, 1.0),
    _j(27, "right_wrist_pitch_joint",    -1.61443, 1.61443,  5, 22,  20, 0.5),
    _j(28, "right_wrist_yaw_joint",      -1.61443, 1.61443,  5, 22,  20, 0.5),
)
# fmt: on

JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in JOINTS)  # Unitree motor order
JOINT_BY_NAME: dict[str, JointSpec] = {j.name: j for j in JOINTS}

LEG_JOINTS = JOINT_NAMES[0:12]
WAIST_JOINTS = JOINT_NAMES[12:15]
LEFT_ARM_JOINTS = JOINT_NAMES[15:22]
RIGHT_ARM_JOINTS = JOINT_NAMES[22:29]
ARM_JOINTS = LEFT_ARM_JOINTS + RIGHT_ARM_JOINTS

# Unitree LowCmd mode_pr: 0 = ankles commanded as pitch/roll (PR), 1 = A/B motor space.
MODE_PR_PITCH_ROLL = 0
# LowState.mode_machine reported by a 29-DoF G1 (rev 1.0). The bridge copies whatever the
# robot reports; the simulator reports this value.
MODE_MACHINE_G1_29DOF = 5

# Frames the project adds to the model (see models.g1.model).
FLOATING_BASE_JOINT = "floating_base_joint"
BASE_BODY = "pelvis"
TORSO_BODY = "torso_link"
IMU_SITE = "imu_in_pelvis"  # LowState.imu_state is the pelvis IMU on the G1
IMU_POS_IN_PELVIS_M = (0.04525, 0.0, -0.08339)  # that site in the pelvis frame (g1.xml; checked in tests)
FOOT_SITES = {"left": "left_foot", "right": "right_foot"}  # ankle roll link origins
FOOT_BODIES = {"left": "left_ankle_roll_link", "right": "right_ankle_roll_link"}
HAND_BODIES = {"left": "left_wrist_yaw_link", "right": "right_wrist_yaw_link"}
PALM_SITES = {"left": "left_palm", "right": "right_palm"}
HEAD_CAMERA = "head_camera"

# Sole geometry (in the ankle roll link frame): Menagerie's foot spheres sit at
# x in {-0.05, 0.12}, y in {+-0.025, +-0.03}, z = -0.03 with radius 0.005.
SOLE_Z_M = -0.035  # sole plane below the ankle roll origin [m]
SOLE_X_RANGE_M = (-0.05, 0.12)  # support patch along the foot [m]
SOLE_Y_HALF_M = 0.025  # support patch half width [m]
SOLE_CENTER_M = (0.035, 0.0, SOLE_Z_M)  # centre of the support patch in the ankle roll frame

# Palm frame (in the wrist yaw link frame): the rubber hand spans x 0.041..0.173 m; its
# palm centre is about 0.10 m out. Axes: x along the fingers; the palm faces +y on the
# right hand and -y on the left hand (the right palm frame keeps the body axes, the left
# one is turned half a turn about x so that on both hands +y is the palm normal).
PALM_POS_IN_HAND_M = {"left": (0.10, 0.0, 0.01), "right": (0.10, 0.0, 0.01)}
PALM_QUAT_IN_HAND_WXYZ = {"left": (0.0, 1.0, 0.0, 0.0), "right": (1.0, 0.0, 0.0, 0.0)}

# Hand collision box (the rubber hand is a visual mesh only in Menagerie): centre and half
# sizes in the wrist yaw link frame, mirrored in y for the left hand.
HAND_BOX_POS_M = {"left": (0.107, -0.0115, 0.01), "right": (0.107, 0.0115, 0.01)}
HAND_BOX_HALF_M = (0.066, 0.034, 0.053)

# Head camera: Unitree's D435 mount, URDF d435_joint relative to torso_link.
HEAD_CAMERA_POS_IN_TORSO_M = (0.0576235, 0.01753, 0.41987)
HEAD_CAMERA_PITCH_RAD = 0.8307767  # nose-down pitch about the torso's y axis
# Rendered intrinsics: a square image with the D435 depth stream's vertical field of view.
HEAD_CAMERA_FOVY_DEG = 58.0
HEAD_CAMERA_SIZE_PX = 64

# Standing posture: unitree_rl_gym's G1 default leg angles (knees bent 0.3 rad, feet flat:
# hip pitch + knee + ankle pitch = 0), arms relaxed beside the body.
STAND_JOINT_POS: dict[str, float] = {
    "left_hip_pitch_joint": -0.1, "left_knee_joint": 0.3, "left_ankle_pitch_joint": -0.2,
    "right_hip_pitch_joint": -0.1, "right_knee_joint": 0.3, "right_ankle_pitch_joint": -0.2,
    "left_shoulder_pitch_joint": 0.2, "left_shoulder_roll_joint": 0.2, "left_elbow_joint": 1.28,
    "right_shoulder_pitch_joint": 0.2, "right_shoulder_roll_joint": -0.2, "right_elbow_joint": 1.28,
}


def default_kp() -> list[float]:
    """Default kp per motor [N m/rad], motor order."""
    return [j.kp for j in JOINTS]


def default_kd() -> list[float]:
    """Default kd per motor [N m s/rad], motor order."""
    return [j.kd for j in JOINTS]
