"""Walker stage 7, the feed-forward torques: tau = g(q) - J^T w for the planned ground wrench (vertical m g,
horizontal m c_ddot_ref) at the reference ZMP moved by DCM feedback (the ankle strategy), clipped to the stance
sole's support patch and split between the soles in double support; with the inverse dynamics of the swing leg's and
the waist's and arms' reference accelerations (``control.balance.contact_torques``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.config import ConfigError, Fraction, NonNegative, Positive
from models.g1 import constants as C

from ..balance import GRAVITY, contact_torques
from ..numeric import clamp, index_or_slice
from . import gait as G

SOLE_HALF_X_M = 0.5 * (C.SOLE_X_RANGE_M[1] - C.SOLE_X_RANGE_M[0])  # the sole's support patch, half its length


@dataclass
class CopConfig:
    """``walking.cop``: the commanded centre of pressure."""

    k_dcm: NonNegative = 2.5  # CoP offset = k_dcm * (DCM error) [m/m]
    margin_x_m: NonNegative = 0.015  # the CoP stays this far inside the sole's support patch, along it
    margin_y_m: NonNegative = 0.01  # ... and across it
    # ... and off its corners: in the patch's half sizes (u, v in [-1, 1]) the CoP keeps |u| + |v| <= 2 - cut (0: the
    # rectangle; 1: the diamond); a sole on its corner stands on one contact sphere, which holds no yaw moment. Faded
    # to 0 over the gait's fast-walking speeds, where the toe is needed
    corner_cut: Fraction = 0.3

    def validate(self, path: str) -> None:
        for k, half in (("margin_x_m", SOLE_HALF_X_M), ("margin_y_m", C.SOLE_Y_HALF_M)):
            v = getattr(self, k)
            if not 0.0 <= v < half:
                raise ConfigError(f"{path}.{k}: must be in [0, {half:g}) (the sole's support patch half size), got {v}")

    @property
    def half_m(self) -> np.ndarray:
        """Half sizes (along, across) of the rectangle the commanded CoP is clipped to, in the sole's frame."""
        return np.array([SOLE_HALF_X_M - self.margin_x_m, C.SOLE_Y_HALF_M - self.margin_y_m])


@dataclass
class FeedForwardConfig:
    """``walking.feedforward``: which reference accelerations enter the inverse dynamics."""

    swing_id: bool = True  # the swing leg's
    upper_id: bool = True  # the waist's and arms' (the momentum task's counter-swing; the PD alone lags it)
    acc_filter_hz: Positive = 25.0  # low-pass on the reference accelerations (differenced reference velocities)


class ContactFeedForward:
    def __init__(self, cop: CopConfig, ff: FeedForwardConfig, gait: G.GaitParams, estimator, table, dt_s: float):
        self.cop_cfg, self.cfg, self.gait, self.est, self.table, self.dt = cop, ff, gait, estimator, table, dt_s
        self._a_acc = 1.0 - np.exp(-2 * np.pi * ff.acc_filter_hz * dt_s)  # the acceleration filter's gain
        if table is not None:  # None: the CoP law alone (cop, clip_to_sole, split), as its tests use it
            self._qvel_ix, self._pin_v = index_or_slice(table.mj_qvel), index_or_slice(table.pin_v)

    def reset(self) -> None:
        self.v_prev = np.zeros(C.NUM_MOTORS)
        self.acc = np.zeros(C.NUM_MOTORS)
        self.acc_filt = np.zeros(C.NUM_MOTORS)

    def cop(self, zmp_ref, dcm) -> np.ndarray:
        """The commanded CoP (2,): the reference ZMP moved with the measured support (turned with the stance sole
        where the DCM is compared in its frame) plus ``k_dcm`` times the DCM error."""
        if dcm.turn:
            return dcm.off_meas + G.rot(dcm.turn) @ (zmp_ref - dcm.off_ref) + self.cop_cfg.k_dcm * dcm.e_xi
        return zmp_ref + (dcm.off_meas - dcm.off_ref) + self.cop_cfg.k_dcm * dcm.e_xi

    def torques(self, ph: G.Phase, cop, cdd_ref, v_ref, est, swing_side, command, v_ref_new: int = 1) -> np.ndarray:
        """Feed-forward torques (29,) in motor order. ``v_ref_new``: the reference velocity was solved this tick,
        the last one having been held this many ticks (0: not solved this tick)."""
        mass = self.est.mass
        force = np.array([mass * cdd_ref[0], mass * cdd_ref[1], mass * GRAVITY])
        if ph.kind == "ss":
            st = ph.to
            contacts = [(self.est.sole[st], force, self.clip_to_sole(cop, st, command))]
        else:
            contacts = self.split(cop, force, command)
        if v_ref_new:  # the reference velocity's change over its period, held until the next solve
            self.acc = (v_ref[self._qvel_ix] - self.v_prev) / (v_ref_new * self.dt)
            self.v_prev = v_ref[self._qvel_ix].copy()
        self.acc_filt += self._a_acc * (self.acc - self.acc_filt)
        ddq = None
        if self.cfg.swing_id and swing_side is not None:
            ddq = np.zeros(C.NUM_MOTORS)
            legs = slice(0, 6) if swing_side == "left" else slice(6, 12)
            ddq[legs] = self.acc_filt[legs]
        if self.cfg.upper_id:
            ddq = np.zeros(C.NUM_MOTORS) if ddq is None else ddq
            upper = slice(len(C.LEG_JOINTS), C.NUM_MOTORS)  # waist and arms
            ddq[upper] = self.acc_filt[upper]
        return contact_torques(self.est.m, self.est.d, est.q, est.v, self._pin_v, contacts, ddq)

    def clip_to_sole(self, p, side, command) -> np.ndarray:
        """``p`` (2,) clipped into the sole's support patch, off its corners by ``corner_cut``."""
        center, yaw = self.est.sole_pose(side)
        R = G.rot(yaw)
        rel = R.T @ (np.asarray(p) - center)
        half = self.cop_cfg.half_m
        rel = rel.clip(-half, half)
        cut = self.cop_cfg.corner_cut * (1.0 - self.gait.fast_share(command))  # faded out at speed
        if cut > 0:
            u = np.abs(rel) / half
            over = u.sum() - (2.0 - cut)
            if over > 0:  # both axes give up the same share of their half size (the patch's aspect kept; over <=
                rel = np.sign(rel) * (u - 0.5 * over) * half  # u - 1 + cut, so u - over / 2 >= 0)
        return center + R @ rel

    def split(self, cop, force, command):
        """Two-sole contacts: the load split by where the CoP lies between the soles."""
        pl, _ = self.est.sole_pose("left")
        pr, _ = self.est.sole_pose("right")
        dlr = pl - pr
        t = float(clamp((cop - pr) @ dlr / max(dlr @ dlr, 1e-9), 0.0, 1.0))
        offset = cop - (pr + t * dlr)
        out = []
        for s, a in (("left", t), ("right", 1.0 - t)):
            if a > 1e-6:
                p0, _ = self.est.sole_pose(s)
                out.append((self.est.sole[s], a * force, self.clip_to_sole(p0 + offset, s, command)))
        return out
