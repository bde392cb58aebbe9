"""Whole-body reach controller: standing balance + whole-body IK path + ruckig smoothing.

Reads only LowState (through leg odometry) and its own world model (the planning model: the
scene with objects where the task says they are). Pipeline per control tick:

    LowState -> LegOdometry -> estimate
    IK path (planned once per target) --time--> ruckig target -> (q*, dq*) smoothed
    StandingBalance(estimate, q*, dq*, CoM ref along the path) -> LowCmd
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin

from models.g1.messages import MOTOR_MODE_ENABLED, LowCmd, LowState
from models.g1 import constants as C
from models.g1.joint_table import JointTable

from .balance import BalanceConfig, StandingBalance
from .estimation import BaseEstimate, LegOdometry
from .ik import IkConfig, IkResult, PreGraspIK
from .kinematics import PALM_FRAMES, SOLE_FRAMES, pin_to_mj_qpos
from .numeric import cross3
from .smoothing import JointSmoother, SmoothingConfig


class ReachController:
    def __init__(self, pin_model: pin.Model, table: JointTable, plan_model: mujoco.MjModel,
                 obstacle_geoms: list[int], control_dt_s: float, ik_cfg: IkConfig | None = None,
                 balance_cfg: BalanceConfig | None = None, smoothing_cfg: SmoothingConfig | None = None,
                 mode_machine: int = C.MODE_MACHINE_G1_29DOF):
        self.pin_model = pin_model
        self.pin_data = pin_model.createData()
        self.table = table
        self.plan_model = plan_model
        self.obstacles = list(obstacle_geoms)
        self.dt = control_dt_s
        self.ik_cfg = ik_cfg or IkConfig()
        self.odometry = LegOdometry(pin_model, table)
        self.balance = StandingBalance(pin_model, table, balance_cfg)
        self.smoother = JointSmoother.for_g1(control_dt_s, smoothing_cfg)
        self.mode_machine = mode_machine
        self.cmd = LowCmd(mode_pr=C.MODE_PR_PITCH_ROLL, mode_machine=mode_machine)
        self.cmd.motor_cmd.mode[table.motor] = MOTOR_MODE_ENABLED
        self.estimate: BaseEstimate | None = None
        self._path_q: np.ndarray | None = None  # (T, 29) joint path, motor order
        self._path_com: np.ndarray | None = None  # (T, 3)
        self._path_t0 = 0.0
        self._path_dt = self.ik_cfg.dt_s
        self.lookahead_steps = 2.0  # path samples
        self.com_ref = np.zeros(3)
        self.hold_q = np.zeros(C.NUM_MOTORS)
        self.last_ik: IkResult | None = None
        self._still_since: float | None = None
        self._t_last: float | None = None  # the last tick's time: the smoother keeps to the clock

    # -- lifecycle -----------------------------------------------------------------------

    def reset(self, state: LowState, start_xy_yaw: tuple[float, float, float]) -> None:
        """Start standing where the robot is: hold its current joint angles, CoM over the soles."""
        self.odometry.reset(state, start_xy_yaw)
        est = self.odometry.update(state)
        self.estimate = est
        self.hold_q = est.q_motor.copy()
        self.smoother.reset(est.q_motor)
        self.com_ref = self._com_of(est.q)
        self._path_q = None
        self._t_last = None

    def set_collision_model(self, plan_model: mujoco.MjModel, obstacle_geoms: list[int]) -> None:
        """The model the IK plans in and its geoms to keep clear of, for the next plan (what the robot measured
        may be known only after its looks)."""
        self.plan_model, self.obstacles = plan_model, list(obstacle_geoms)

    def plan_reach(self, p_target_world: np.ndarray, R_target_world: np.ndarray, hand: str,
                   t_now_s: float) -> IkResult:
        """Plan the whole-body path from the current estimate; execution starts now."""
        plan = self.solve_reach(p_target_world, R_target_world, hand)
        self.start_path(plan, t_now_s)
        return plan[0]

    def solve_reach(self, p_target_world: np.ndarray, R_target_world: np.ndarray, hand: str):
        """The whole-body IK path from the current estimate, and the CoM along it. Touches no
        control state, so it can run in a thread while ``step`` keeps the robot balanced."""
        if self.estimate is None:
            raise RuntimeError("ReachController.reset() first")
        qpos0 = pin_to_mj_qpos(self.table, self.estimate.q, self.plan_model.nq)
        ik = PreGraspIK(self.plan_model, hand, self.ik_cfg, self.obstacles)
        res = ik.solve(qpos0, p_target_world, R_target_world)
        joints = res.path[:, self.table.mj_qpos]  # (T, 29) motor order
        data = mujoco.MjData(self.plan_model)
        coms = np.zeros((len(res.path), 3))
        for i, qpos in enumerate(res.path):
            data.qpos[:] = qpos
            mujoco.mj_kinematics(self.plan_model, data)
            mujoco.mj_comPos(self.plan_model, data)
            coms[i] = data.subtree_com[1]
        return res, joints, coms

    def start_path(self, plan, t_now_s: float) -> None:
        """Execute a ``solve_reach`` result from ``t_now_s`` on."""
        res, joints, coms = plan
        self._path_q, self._path_com, self._path_t0 = joints, coms, t_now_s
        self._path_dt = res.dt_s
        self.last_ik = res

    # -- control tick --------------------------------------------------------------------

    def step(self, state: LowState, t_s: float) -> LowCmd:
        est = self.odometry.update(state)
        self.estimate = est
        if self._path_q is not None:
            # Chase the path point a little ahead with zero target velocity: a moving target
            # given with its velocity makes a time-optimal generator overshoot from rest.
            s = (t_s - self._path_t0) / self._path_dt + self.lookahead_steps
            n = len(self._path_q) - 1
            i = int(np.clip(np.floor(s), 0, n))
            a = float(np.clip(s - i, 0.0, 1.0)) if i < n else 0.0
            j = min(i + 1, n)
            self.smoother.set_target((1 - a) * self._path_q[i] + a * self._path_q[j])
            self.com_ref = (1 - a) * self._path_com[i] + a * self._path_com[j]
        # a loop that missed ticks (a busy computer on a real-time robot) advances the
        # reference by the time that passed, not by one period: the path keeps its timing
        periods = 1 if self._t_last is None else int(np.clip(round((t_s - self._t_last) / self.dt), 1, 50))
        self._t_last = t_s
        q_ref, dq_ref, ddq_ref = self.smoother.update(periods)
        out = self.balance.compute(est, q_ref, dq_ref, self.com_ref, ddq_ref)
        out.fill(self.cmd, self.table.motor)
        self.last_balance = out
        return self.cmd

    @property
    def path_done(self) -> bool:
        return self._path_q is not None and self.smoother.finished

    def settled(self, t_s: float, hand: str, speed_m_s: float, hold_s: float) -> bool:
        """True once the path is done and the palm (by the estimate) has moved slower than
        ``speed_m_s`` for ``hold_s``."""
        if not self.path_done or self.palm_estimate(hand)[2] >= speed_m_s:
            self._still_since = None
            return False
        self._still_since = t_s if self._still_since is None else self._still_since
        return t_s - self._still_since >= hold_s

    def palm_estimate(self, hand: str) -> tuple[np.ndarray, np.ndarray, float]:
        """Estimated palm position (3,), rotation (3, 3) and speed [m/s] from the last LowState. The speed is the
        palm's relative to the left sole (standing, both soles stay put), by the encoders alone: through the base's
        estimated velocity a gyro bias of 0.005 rad/s would read as 5-9 mm/s of a still palm."""
        m, d = self.pin_model, self.pin_data
        est = self.estimate
        v = est.v.copy()
        v[0:6] = 0.0
        pin.forwardKinematics(m, d, est.q, v)
        f, s = m.getFrameId(PALM_FRAMES[hand]), m.getFrameId(SOLE_FRAMES["left"])
        T, S = pin.updateFramePlacement(m, d, f), pin.updateFramePlacement(m, d, s)
        vp = pin.getFrameVelocity(m, d, f, pin.LOCAL_WORLD_ALIGNED)
        vs = pin.getFrameVelocity(m, d, s, pin.LOCAL_WORLD_ALIGNED)
        rel = vp.linear - vs.linear - cross3(vs.angular, T.translation - S.translation)
        return T.translation.copy(), T.rotation.copy(), float(np.linalg.norm(rel))

    def _com_of(self, q: np.ndarray) -> np.ndarray:
        return pin.centerOfMass(self.pin_model, self.pin_data, q).copy()
