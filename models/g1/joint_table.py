"""One table that maps every G1 joint by name across Unitree, MuJoCo and Pinocchio indices.

Joint-order confusion between the simulator, the SDK and controllers is the failure users of
G1 stacks report most. The table is built from the loaded models and checked when they load;
any disagreement raises ``JointTableMismatch`` listing every offending joint.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from . import constants as C


class JointTableMismatch(RuntimeError):
    """MuJoCo, Pinocchio and Unitree's motor order disagree about a joint."""


@dataclass(frozen=True)
class JointRow:
    name: str
    motor: int  # Unitree motor index (LowCmd/LowState slot)
    mj_qpos: int  # MuJoCo qpos address
    mj_qvel: int  # MuJoCo qvel (dof) address
    mj_ctrl: int  # MuJoCo actuator index
    pin_q: int  # Pinocchio configuration index
    pin_v: int  # Pinocchio velocity index


@dataclass(frozen=True)
class JointTable:
    """Rows in Unitree motor order, plus vectorised index arrays (each shape (29,))."""

    rows: tuple[JointRow, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.rows)

    def _col(self, attr: str) -> np.ndarray:
        """The index array of one column, built once (read-only: the 500 Hz path indexes with it every tick)."""
        cache = self.__dict__.setdefault("_cols", {})  # frozen dataclass: its fields stay immutable
        if attr not in cache:
            a = np.array([getattr(r, attr) for r in self.rows], dtype=np.intp)
            a.flags.writeable = False
            cache[attr] = a
        return cache[attr]

    @property
    def motor(self) -> np.ndarray:
        return self._col("motor")

    @property
    def mj_qpos(self) -> np.ndarray:
        return self._col("mj_qpos")

    @property
    def mj_qvel(self) -> np.ndarray:
        return self._col("mj_qvel")

    @property
    def mj_ctrl(self) -> np.ndarray:
        return self._col("mj_ctrl")

    @property
    def pin_q(self) -> np.ndarray:
        return self._col("pin_q")

    @property
    def pin_v(self) -> np.ndarray:
        return self._col("pin_v")

    def row(self, name: str) -> JointRow:
        for r in self.rows:
            if r.name == name:
                return r
        raise KeyError(f"unknown G1 joint {name!r}; joints are: {', '.join(self.names)}")


def build_joint_table(mj_model: mujoco.MjModel, pin_model=None) -> JointTable:
    """Build and check the joint table.

    Checks: every constant joint exists in MuJoCo (and Pinocchio if given) as a 1-DoF hinge;
    each MuJoCo actuator drives the joint of the same name; position limits agree across
    constants, MuJoCo and Pinocchio to 1e-3 rad.
    """
    problems: list[str] = []
    act_by_joint = {}
    for a in range(mj_model.nu):
        if mj_model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
            act_by_joint[int(mj_model.actuator_trnid[a, 0])] = a
    rows = []
    for js in C.JOINTS:
        jid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, js.name)
        if jid < 0:
            problems.append(f"{js.name} (motor {js.motor}): missing in the MuJoCo model")
            continue
        if mj_model.jnt_type[jid] != mujoco.mjtJoint.mjJNT_HINGE:
            problems.append(f"{js.name}: MuJoCo joint is not a hinge")
        act = act_by_joint.get(jid, -1)
        if act < 0:
            problems.append(f"{js.name}: no MuJoCo actuator drives it")
        elif mj_model.actuator(act).name != js.name:
            problems.append(f"{js.name}: driven by MuJoCo actuator {mj_model.actuator(act).name!r}")
        lo, hi = mj_model.jnt_range[jid]
        if abs(lo - js.q_min_rad) > 1e-3 or abs(hi - js.q_max_rad) > 1e-3:
            problems.append(f"{js.name}: MuJoCo range [{lo:.4f}, {hi:.4f}] != constants "
                            f"[{js.q_min_rad}, {js.q_max_rad}]")
        pin_q = pin_v = -1
        if pin_model is not None:
            if not pin_model.existJointName(js.name):
                problems.append(f"{js.name}: missing in the Pinocchio model")
            else:
                pj = pin_model.getJointId(js.name)
                if pin_model.nqs[pj] != 1 or pin_model.nvs[pj] != 1:
                    problems.append(f"{js.name}: Pinocchio joint is not 1-DoF")
                pin_q, pin_v = pin_model.idx_qs[pj], pin_model.idx_vs[pj]
                plo = pin_model.lowerPositionLimit[pin_q]
                phi = pin_model.upperPositionLimit[pin_q]
                if abs(plo - lo) > 1e-3 or abs(phi - hi) > 1e-3:
                    problems.append(f"{js.name}: Pinocchio limits [{plo:.4f}, {phi:.4f}] != MuJoCo "
                                    f"[{lo:.4f}, {hi:.4f}]")
        rows.append(JointRow(js.name, js.motor, int(mj_model.jnt_qposadr[jid]), int(mj_model.jnt_dofadr[jid]),
                             int(act), int(pin_q), int(pin_v)))
    if sorted(r.motor for r in rows) != list(range(len(rows))):
        problems.append("motor indices are not 0..28 in order")
    if problems:
        raise JointTableMismatch("G1 joint table check failed:\n  " + "\n  ".join(problems))
    return JointTable(tuple(rows))
