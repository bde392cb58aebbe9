"""Walker stage 8, torso stabilisation: stance-hip torques against the pelvis tilt (IMU against the reference
robot's pelvis), shared by the soles' loads, and the swing hip counter-rotating the tilt so the swing foot stays
level."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from models.config import NonNegative

from ..numeric import clamp
from . import gait as G


@dataclass
class TorsoConfig:
    """``walking.torso``."""

    kp: NonNegative = 300.0  # stance-hip torque per rad of pelvis roll/pitch error [N m/rad]
    kd: NonNegative = 30.0  # ... per rad/s of pelvis angular rate (IMU gyro) [N m s/rad]
    swing_tilt_comp: bool = True  # the swing hip counter-rotates the measured pelvis tilt (the foot stays level)


class TorsoStabiliser:
    def __init__(self, cfg: TorsoConfig, estimator):
        self.cfg, self.est = cfg, estimator

    def load_share(self, ph: G.Phase, cop) -> dict:
        """Each sole's share of the weight: the stance sole's in single support, else by where the CoP lies."""
        if ph.kind == "ss":
            return {ph.to: 1.0, G.OTHER[ph.to]: 0.0}
        pl, _ = self.est.sole_pose("left")
        pr, _ = self.est.sole_pose("right")
        dlr = pl - pr
        t = float(clamp((np.asarray(cop) - pr) @ dlr / max(dlr @ dlr, 1e-9), 0.0, 1.0))
        return {"left": t, "right": 1.0 - t}

    def apply(self, ph: G.Phase, cop, R_ref: np.ndarray, est, swing_side, tau: np.ndarray, q_des: np.ndarray) -> None:
        """Adds to ``tau`` and ``q_des`` (motor order) in place; ``R_ref``: the reference pelvis rotation."""
        cfg = self.cfg
        R_meas = pin.Quaternion(np.array(est.q[3:7])).toRotationMatrix()  # from a vector: xyzw
        tilt = pin.log3(R_ref.T @ R_meas)  # pelvis tilt relative to the reference: rotation vector, pelvis frame
        gyro = est.v[3:6]
        load = self.load_share(ph, cop)
        for s, i0 in (("left", 0), ("right", 6)):
            # hip pitch = motor i0, hip roll = i0 + 1
            tau[i0] += load[s] * (cfg.kp * tilt[1] + cfg.kd * gyro[1])
            tau[i0 + 1] += load[s] * (cfg.kp * tilt[0] + cfg.kd * gyro[0])
            if cfg.swing_tilt_comp and s == swing_side:
                q_des[i0] -= tilt[1]
                q_des[i0 + 1] -= tilt[0]
