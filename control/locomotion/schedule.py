"""Walker stage 2, the gait's clock: the phase (stand / double support / single support) advanced every tick by the
velocity command (``gait.next_phase``), the odometry's contact schedule kept with it, and capture steps out of
standing or the last weight shift when the measured DCM error grows past what the ankle holds."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.config import ConfigError, Positive

from ..numeric import clamp
from . import gait as G


@dataclass
class CaptureConfig:
    """``walking.capture``: once the filtered DCM error (against the stand's reference, in the heading frame)
    exceeds (along, across) ``dcm_m`` while standing or in the last weight shift, the ZMP shifts onto the sole away
    from the error over ``shift_s`` and the other foot steps (where the step adjustment puts it); then the gait
    squares up and stands again. (0, 0): off."""

    dcm_m: tuple[float, float] = (0.06, 0.06)
    shift_s: Positive = 0.1

    def validate(self, path: str) -> None:
        if not all(x >= 0 for x in self.dcm_m):
            raise ConfigError(f"{path}.dcm_m: must be two numbers >= 0 (along, across; [0, 0]: off), got "
                              f"{list(self.dcm_m)}")


def heading_of(ph: G.Phase, t_in: float) -> float:
    """The walk's heading [rad]: half-way between the feet's yaws, the swing foot's interpolated over the swing."""
    yl, yr = ph.feet["left"][2], ph.feet["right"][2]
    if ph.kind == "ss":
        a = float(clamp(t_in / ph.dur, 0.0, 1.0))
        sw = G.OTHER[ph.to]
        y_sw = ph.swing_from[2] + a * G.wrap(ph.swing_to[2] - ph.swing_from[2])
        yl, yr = (y_sw, yr) if sw == "left" else (yl, y_sw)
    return yr + 0.5 * G.wrap(yl - yr)


class GaitSchedule:
    """The current phase and the time into it (``t_in``); counts steps and capture steps."""

    def __init__(self, gait: G.GaitParams, capture: CaptureConfig, dt_s: float):
        self.gait, self.capture, self.dt = gait, capture, dt_s

    def reset(self, feet: dict) -> None:
        self.phase = G.Phase("stand", np.inf, G.mid(feet), G.mid(feet), feet=feet)
        self.t_in = 0.0
        self.steps = 0
        self.captures = 0

    @property
    def heading(self) -> float:
        return heading_of(self.phase, self.t_in)

    def advance(self, command: np.ndarray, e_xi_filt: np.ndarray, odometry) -> bool:
        """One tick; True when a swing (single support) starts. The odometry's contacts follow the schedule: through
        double support the old stance foot stays the only anchor (the landing foot settles and may slide); at the
        old foot's lift-off the new stance foot is anchored where the kinematics from the old one put it."""
        ph = self.phase
        self.t_in += self.dt
        if self._capture_due(ph, e_xi_filt):
            self._start_capture(ph, e_xi_filt)
            return False
        if ph.kind == "stand":
            if not G.moving(command, self.gait):
                return False
            self.t_in = ph.dur = 0.0
        elif self.t_in < ph.dur - 1e-9:
            return False
        nxt = G.next_phase(ph, G.feet_after(ph), command, self.gait)
        if nxt.kind == "ss":
            odometry.set_contacts(True, True)
            odometry.set_contacts(nxt.to == "left", nxt.to == "right")  # lift-off
            self.steps += 1
        elif nxt.kind == "stand":
            odometry.set_contacts(True, True)
        self.t_in = self.t_in - ph.dur if nxt.kind != "stand" else 0.0
        self.phase = nxt
        return nxt.kind == "ss"

    def _capture_due(self, ph: G.Phase, e_xi_filt: np.ndarray) -> bool:
        thr = np.asarray(self.capture.dcm_m, float)
        if not (ph.kind == "stand" or (ph.kind == "ds" and ph.final)) or not np.all(thr > 0):
            return False
        el = G.rot(heading_of(ph, self.t_in)).T @ e_xi_filt
        return bool(np.any(np.abs(el) > thr))

    def _start_capture(self, ph: G.Phase, e_xi_filt: np.ndarray) -> None:
        """Replace standing (or the last weight shift) by a quick shift onto the sole away from the DCM error; the
        gait's next phase is then a step of the other foot."""
        el = G.rot(heading_of(ph, self.t_in)).T @ e_xi_filt
        st = "right" if el[1] > 0 else "left"  # an error to the left: the left foot steps
        feet = {k: v.copy() for k, v in ph.feet.items()}
        z0 = ph.zmp_at(min(self.t_in, ph.dur)) if ph.kind == "ds" else ph.zmp0
        self.phase = G.Phase("ds", self.capture.shift_s, np.array(z0, float), feet[st][:2].copy(), to=st, feet=feet)
        self.t_in = 0.0
        self.captures += 1
