"""Ground-truth monitors for metrics: falls, collisions and clearance. Controllers never see these."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from models.g1 import constants as C

from .world import World

FALL_PELVIS_HEIGHT_M = 0.45
FALL_TILT_RAD = 0.8


@dataclass
class CollisionEvent:
    t_s: float
    geom_a: str
    geom_b: str
    kind: str  # "self" | "table" | "object" | "wall" | "obstacle" | "floor"

    def as_dict(self) -> dict:
        return {"t_s": round(self.t_s, 3), "geoms": [self.geom_a, self.geom_b], "kind": self.kind}


@dataclass
class ContactMonitor:
    """Counts collision events: a robot geom (other than a sole on the floor) starting to touch
    anything. A pair touching over consecutive checks is one event."""

    world: World
    events: list[CollisionEvent] = field(default_factory=list)
    fell: bool = False
    fall_time_s: float | None = None
    max_tilt_rad: float = 0.0

    def __post_init__(self):
        m = self.world.model
        self._robot = np.zeros(m.ngeom, dtype=bool)
        self._robot[self.world.robot_geoms] = True
        self._foot = np.zeros(m.ngeom, dtype=bool)
        self._foot[self.world.foot_geoms] = True
        self._kind = {}
        for kind, ids in self.world.scene_geoms.items():
            for g in ids:
                self._kind[int(g)] = kind
        self._kind[self.world.floor_geom] = "floor"
        self._active: set[tuple[int, int]] = set()
        self._pelvis = m.body(C.BASE_BODY).id

    def update(self, data: mujoco.MjData) -> None:
        m = self.world.model
        now: set[tuple[int, int]] = set()
        g = data.contact.geom[: data.ncon]  # (ncon, 2); screened in numpy, the few left in Python
        r1, r2 = self._robot[g[:, 0]], self._robot[g[:, 1]]
        mine = np.where(r1, g[:, 0], g[:, 1])
        other = np.where(r1, g[:, 1], g[:, 0])
        keep = (r1 | r2) & ~(self._foot[mine] & (other == self.world.floor_geom))
        for (g1, g2), mine, other, r1, r2 in zip(g[keep].tolist(), mine[keep].tolist(), other[keep].tolist(),
                                                 r1[keep].tolist(), r2[keep].tolist()):
            pair = (min(g1, g2), max(g1, g2))
            now.add(pair)
            if pair not in self._active:
                kind = "self" if (r1 and r2) else self._kind.get(other, "scene")
                self.events.append(CollisionEvent(float(data.time), m.geom(mine).name or f"geom{mine}",
                                                  m.geom(other).name or f"geom{other}", kind))
                if kind == "floor" and not self.fell:
                    self.fell, self.fall_time_s = True, float(data.time)
        self._active = now
        R = data.xmat[self._pelvis].reshape(3, 3)
        tilt = float(np.arccos(np.clip(R[2, 2], -1, 1)))
        self.max_tilt_rad = max(self.max_tilt_rad, tilt)
        f = self.world.floor_geom  # the pelvis's height above the floor plane (``sim.perturb`` may tilt it)
        height = float((data.xpos[self._pelvis] - data.geom_xpos[f]) @ data.geom_xmat[f].reshape(3, 3)[:, 2])
        if not self.fell and (height < FALL_PELVIS_HEIGHT_M or tilt > FALL_TILT_RAD):
            self.fell, self.fall_time_s = True, float(data.time)

    @property
    def collisions(self) -> int:
        """Every contact event but the fall itself: the scene's and the robot's own (self)."""
        return sum(1 for e in self.events if e.kind != "floor")

    @property
    def scene_collisions(self) -> int:
        """Contacts with the scene (tables, objects, walls, obstacles): what navigation counts."""
        return sum(1 for e in self.events if e.kind not in ("floor", "self"))

    @property
    def self_contacts(self) -> int:
        """The robot touching itself (e.g. a hand brushing a thigh while walking)."""
        return sum(1 for e in self.events if e.kind == "self")


class ClearanceMonitor:
    """Minimum distance between robot geoms (default: the arms, hands included) and scene items
    of ``scene_kinds`` (default: tables and objects) [m], capped at ``max_distance_m``."""

    def __init__(self, world: World, max_distance_m: float = 0.5, robot_geoms=None,
                 scene_kinds: tuple[str, ...] = ("table", "object")):
        self.world = world
        self.distmax = max_distance_m
        if robot_geoms is None:
            robot_geoms = np.concatenate([world.arm_geoms["left"], world.arm_geoms["right"]])
        scene = np.concatenate([world.scene_geoms.get(k, np.zeros(0, int)) for k in scene_kinds])
        self.pairs = [(int(a), int(b)) for a in robot_geoms for b in scene]
        self.min_clearance_m = float(max_distance_m)
        self._fromto = np.zeros(6)

    def update(self, data: mujoco.MjData) -> float:
        m = self.world.model
        best = self.distmax
        for a, b in self.pairs:
            # bounding-sphere prefilter: skip pairs that cannot be closer than the current best
            if np.linalg.norm(data.geom_xpos[a] - data.geom_xpos[b]) - m.geom_rbound[a] - m.geom_rbound[b] > best:
                continue
            d = mujoco.mj_geomDistance(m, data, a, b, best, self._fromto)
            best = min(best, d)
        self.min_clearance_m = min(self.min_clearance_m, best)
        return best


class SlipMonitor:
    """Horizontal travel of each foot while it touches the floor (ground truth)."""

    def __init__(self, world):
        m = world.model
        self.world = world
        self.site = {s: m.site(C.FOOT_SITES[s]).id for s in ("left", "right")}
        self.body = {s: m.body(C.FOOT_BODIES[s]).id for s in ("left", "right")}
        self.start = {"left": None, "right": None}
        self.max_slip = 0.0
        self.total = 0.0
        self._last = {"left": None, "right": None}

    def update(self, data) -> None:
        m = self.world.model
        touching = {"left": False, "right": False}
        for i in range(data.ncon):
            c = data.contact[i]
            for s, b in self.body.items():
                if (m.geom_bodyid[c.geom1] == b and c.geom2 == self.world.floor_geom) or \
                   (m.geom_bodyid[c.geom2] == b and c.geom1 == self.world.floor_geom):
                    touching[s] = True
        for s in ("left", "right"):
            p = data.site_xpos[self.site[s]][:2].copy()
            if touching[s]:
                if self.start[s] is None:
                    self.start[s] = p
                else:
                    self.max_slip = max(self.max_slip, float(np.linalg.norm(p - self.start[s])))
                    self.total += float(np.linalg.norm(p - self._last[s]))
                self._last[s] = p
            else:
                self.start[s] = None


def tracking_rms(t, v_true, cmd, change_times, window_s, exclude_s=1.0):
    """(window-averaged, instantaneous) RMS of the true velocity ``v_true`` (n, d) against the command ``cmd`` (n, d)
    sampled at times ``t`` (n,) [s]: the velocity averaged over ``window_s`` (a centred window; a walking robot's
    pelvis sways and surges within each step by design, and the command is a mean velocity). Samples within
    ``exclude_s`` after a command change, or whose window reaches back across one, are left out."""
    t = np.asarray(t)
    n = len(t)
    if n < 3:
        return float("nan"), float("nan")
    dt = float(np.median(np.diff(t)))
    half = max(1, int(round(0.5 * window_s / dt)))
    csum = np.concatenate([np.zeros((1, v_true.shape[1])), np.cumsum(v_true, axis=0)])
    keep, avg = [], []
    for i in range(half, n - half):
        ti = t[i]
        if any(tc - 1e-9 <= ti < tc + exclude_s or (tc <= ti + 0.5 * window_s and ti - 0.5 * window_s < tc)
               for tc in change_times):
            continue
        keep.append(i)
        avg.append((csum[i + half + 1] - csum[i - half]) / (2 * half + 1))
    if not keep:
        return float("nan"), float("nan")
    keep = np.array(keep)
    e_avg = np.array(avg) - cmd[keep]
    e_raw = v_true[keep] - cmd[keep]
    return float(np.sqrt(np.mean(np.sum(e_avg**2, axis=1)))), float(np.sqrt(np.mean(np.sum(e_raw**2, axis=1))))
