"""Procedural scenes: floor, walls, tables, objects of several shapes, sizes and colours,
obstacles. Every scene is a pure function of (generator, params, seed).

A ``Scene`` is plain data (what the world holds and where); ``add_scene_to_spec`` writes it
into a G1 ``MjSpec``. The same scene builds the simulated world (objects as free bodies)
and the controller's planning world (objects static), so both agree by construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Callable

import mujoco
import numpy as np

from models.config import ConfigError, IntSpan, Span

SHAPES = ("box", "cylinder", "sphere", "capsule")
_MJ_SHAPE = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
}
PALETTE = {
    "red": (0.85, 0.15, 0.15), "green": (0.15, 0.7, 0.25), "blue": (0.15, 0.35, 0.85),
    "yellow": (0.95, 0.85, 0.15), "orange": (0.95, 0.5, 0.1), "purple": (0.55, 0.2, 0.7),
    "cyan": (0.1, 0.75, 0.8), "white": (0.92, 0.92, 0.92),
}


@dataclass
class SceneGeom:
    """One geom of a scene item, posed in the item's frame. ``size`` follows MuJoCo's meaning."""

    shape: str
    size: tuple[float, ...]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.6, 0.6, 0.6, 1.0)
    name: str = ""


@dataclass
class SceneItem:
    """A rigid thing in the world. ``kind`` in {table, object, obstacle, wall}."""

    name: str
    kind: str
    pos: tuple[float, float, float]
    yaw_rad: float
    geoms: list[SceneGeom]
    movable: bool = False  # objects are free bodies in the simulated world
    mass_kg: float = 0.2
    color: str = ""
    top_z_m: float = 0.0  # for tables: height of the top surface

    def half_extent_xy_m(self) -> float:
        """Half size of a single-geom object along the robot's lateral axis [m] (the radius
        of round shapes; a target box is axis-aligned, so its y half size)."""
        g = self.geoms[0]
        return float(g.size[0]) if g.shape != "box" else float(g.size[1])

    def half_height_m(self) -> float:
        """Half height of a single-geom object [m]."""
        g = self.geoms[0]
        if g.shape == "box":
            return float(g.size[2])
        if g.shape == "sphere":
            return float(g.size[0])
        if g.shape == "cylinder":
            return float(g.size[1])
        return float(g.size[1] + g.size[0])  # capsule: half length of the axis + radius


@dataclass
class Scene:
    """Everything in one world, from one seed."""

    kind: str
    seed: int
    items: list[SceneItem] = field(default_factory=list)
    floor_rgba: tuple[float, float, float, float] = (0.35, 0.38, 0.42, 1.0)
    robot_start_xy_yaw: tuple[float, float, float] = (0.0, 0.0, 0.0)
    target: str | None = None  # name of the target object, when the task has one

    def item(self, name: str) -> SceneItem:
        for it in self.items:
            if it.name == name:
                return it
        raise KeyError(f"scene has no item {name!r}; items: {[i.name for i in self.items]}")

    def of_kind(self, kind: str) -> list[SceneItem]:
        return [it for it in self.items if it.kind == kind]


# ---------------------------------------------------------------- generators and their params


@dataclass
class FlatParams:
    """An empty floor."""


@dataclass
class TableParams:
    """A table in front of the robot with a target object (and distractors) on it.

    Ranges are [min, max], sampled uniformly. Distances are from the robot's pelvis origin
    (at the world origin, facing +x) to the table's front edge.
    """

    table_distance_m: Span = (0.20, 0.26)
    table_height_m: Span = (0.60, 0.70)
    table_depth_m: Span = (0.5, 0.7)
    table_width_m: Span = (0.9, 1.3)
    object_shapes: tuple[str, ...] = ("box", "cylinder", "sphere", "capsule")
    object_radius_m: Span = (0.025, 0.04)
    object_half_height_m: Span = (0.03, 0.06)
    object_depth_m: Span = (0.06, 0.12)  # from the table's front edge
    object_lateral_m: Span = (0.10, 0.22)  # |y| of the target
    n_distractors: IntSpan = (0, 2)
    walls: bool = False  # a room around the robot and the table (1.5 m margin behind and beside)
    robot_lateral_m: Span = (0.0, 0.0)  # start offset across the table's axis
    robot_yaw_rad: Span = (0.0, 0.0)  # start heading away from facing the table

    def validate(self, path: str) -> None:
        bad = [s for s in self.object_shapes if s not in SHAPES]
        if bad or not self.object_shapes:
            raise ConfigError(f"{path}.object_shapes: {bad or 'empty'} not allowed; allowed: {', '.join(SHAPES)}")


@dataclass
class RoomParams:
    """A walled room with box/cylinder obstacles and tables, the robot at the origin."""

    room_size_m: Span = (6.0, 8.0)
    n_obstacles: IntSpan = (3, 6)
    obstacle_size_m: Span = (0.15, 0.35)
    n_tables: IntSpan = (1, 2)
    keep_clear_m: float = 0.8  # free radius around the robot's start


def _u(rng: np.random.Generator, lo_hi) -> float:
    lo, hi = lo_hi
    return float(rng.uniform(lo, hi))


def _ui(rng, lo_hi) -> int:
    return int(rng.integers(lo_hi[0], lo_hi[1] + 1))


def _color(rng) -> tuple[str, tuple[float, float, float, float]]:
    name = list(PALETTE)[rng.integers(len(PALETTE))]
    rgb = np.clip(np.array(PALETTE[name]) + rng.uniform(-0.05, 0.05, 3), 0, 1)
    return name, (*map(float, rgb), 1.0)


def _object_geom(shape: str, r: float, hh: float, rgba) -> SceneGeom:
    size = {"box": (r, r, hh), "cylinder": (r, hh), "sphere": (r,), "capsule": (r, max(hh - r, 0.005))}[shape]
    return SceneGeom(shape, size, rgba=rgba)


def make_table(name: str, center_xy, yaw: float, depth: float, width: float, height: float, rgba) -> SceneItem:
    """A table: a 3 cm top and four legs; ``pos`` is the floor point under the top's centre."""
    t = 0.015  # half thickness of the top
    geoms = [SceneGeom("box", (depth / 2, width / 2, t), (0, 0, height - t), rgba, "top")]
    leg_rgba = (0.3, 0.25, 0.2, 1.0)
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        lx, ly = sx * (depth / 2 - 0.04), sy * (width / 2 - 0.04)
        geoms.append(SceneGeom("box", (0.02, 0.02, (height - 2 * t) / 2), (lx, ly, (height - 2 * t) / 2), leg_rgba, f"leg{i}"))
    return SceneItem(name, "table", (float(center_xy[0]), float(center_xy[1]), 0.0), yaw, geoms, top_z_m=height)


def _table_scene(p: TableParams, rng: np.random.Generator, seed: int) -> Scene:
    scene = Scene("table", seed)
    dist, height = _u(rng, p.table_distance_m), _u(rng, p.table_height_m)
    depth, width = _u(rng, p.table_depth_m), _u(rng, p.table_width_m)
    _, trgba = _color(rng)
    trgba = (0.55 + 0.2 * trgba[0], 0.45 + 0.2 * trgba[1], 0.35 + 0.2 * trgba[2], 1.0)
    scene.items.append(make_table("table0", (dist + depth / 2, 0.0), 0.0, depth, width, height, trgba))
    side = 1.0 if rng.uniform() < 0.5 else -1.0
    placed: list[tuple[float, float, float]] = []
    n_obj = 1 + _ui(rng, p.n_distractors)
    for k in range(n_obj):
        for _attempt in range(50):
            shape = p.object_shapes[rng.integers(len(p.object_shapes))]
            r, hh = _u(rng, p.object_radius_m), _u(rng, p.object_half_height_m)
            if shape == "sphere":
                hh = r
            if k == 0:
                x = dist + _u(rng, p.object_depth_m)
                y = side * _u(rng, p.object_lateral_m)
            else:  # distractors: elsewhere on the table, clear of the target and its approach side
                x = dist + rng.uniform(0.08, depth - 0.08)
                y = rng.uniform(-width / 2 + 0.08, width / 2 - 0.08)
            if all(np.hypot(x - px, y - py) > pr + r + 0.14 for px, py, pr in placed):
                break
        else:
            continue
        cname, rgba = _color(rng)
        yaw = float(rng.uniform(-np.pi, np.pi)) if shape == "box" else 0.0
        if k == 0:
            yaw = 0.0  # the target box is axis-aligned so its side faces the palm
        geom = _object_geom(shape, r, hh, rgba)
        item = SceneItem(f"obj{k}", "object", (x, y, 0.0), yaw, [geom], movable=True, color=cname)
        item.pos = (x, y, height + item.half_height_m())
        scene.items.append(item)
        placed.append((x, y, r))
    scene.target = "obj0"
    if p.walls:
        far = dist + depth
        _add_walls(scene, (far + 3.0, max(width + 3.0, 6.0)), centre_xy=(far / 2, 0.0))
    if p.robot_lateral_m != (0.0, 0.0) or p.robot_yaw_rad != (0.0, 0.0):  # drawn last: other scenes unchanged
        scene.robot_start_xy_yaw = (0.0, _u(rng, p.robot_lateral_m), _u(rng, p.robot_yaw_rad))
    return scene


@dataclass
class CourseParams:
    """A flat floor with box obstacles at (x, y, half size) [m], each moved by up to ``jitter_m`` per seed."""

    obstacles: list[tuple[float, float, float]] = field(default_factory=lambda: [(1.2, 0.0, 0.2)])
    jitter_m: float = 0.05
    height_m: float = 0.6
    # the robot's start pose moved by up to this much per seed (x and y [m], yaw [rad]), so that each seed is its own
    # closed-loop walk and not only another box position for the same one
    start_jitter_m: float = 0.0
    start_jitter_rad: float = 0.0


def _course_scene(p: CourseParams, rng: np.random.Generator, seed: int) -> Scene:
    scene = Scene("course", seed)
    for k, (x, y, s) in enumerate(p.obstacles):
        dx, dy = rng.uniform(-p.jitter_m, p.jitter_m, 2)
        _, rgba = _color(rng)
        scene.items.append(SceneItem(f"obstacle{k}", "obstacle", (x + dx, y + dy, 0.0), 0.0,
                                     [SceneGeom("box", (s, s, p.height_m / 2), (0, 0, p.height_m / 2), rgba)]))
    start = np.random.default_rng([seed, 0x57A]).uniform(-1.0, 1.0, 3)  # its own stream: the boxes stay as they were
    scene.robot_start_xy_yaw = (float(start[0] * p.start_jitter_m), float(start[1] * p.start_jitter_m),
                                float(start[2] * p.start_jitter_rad))
    return scene


def _add_walls(scene: Scene, size_xy, centre_xy=(0.0, 0.0)) -> None:
    lx, ly = size_xy[0] / 2, size_xy[1] / 2
    cx, cy = centre_xy
    rgba = (0.8, 0.78, 0.72, 1.0)
    for i, (x, y, hx, hy) in enumerate(((lx, 0, 0.05, ly), (-lx, 0, 0.05, ly), (0, ly, lx, 0.05), (0, -ly, lx, 0.05))):
        scene.items.append(SceneItem(f"wall{i}", "wall", (cx + x, cy + y, 0.0), 0.0,
                                     [SceneGeom("box", (hx, hy, 1.0), (0, 0, 1.0), rgba)]))


def _room_scene(p: RoomParams, rng: np.random.Generator, seed: int) -> Scene:
    scene = Scene("room", seed)
    L = _u(rng, p.room_size_m)
    _add_walls(scene, (L, L))
    free = []

    def clear(x, y, r):
        return np.hypot(x, y) > p.keep_clear_m + r and all(np.hypot(x - a, y - b) > r + c + 0.3 for a, b, c in free)

    for k in range(_ui(rng, p.n_tables)):
        for _ in range(100):
            x, y = rng.uniform(-L / 2 + 0.8, L / 2 - 0.8, 2)
            if clear(x, y, 0.6):
                _, rgba = _color(rng)
                scene.items.append(make_table(f"table{k}", (x, y), float(rng.uniform(-np.pi, np.pi)), 0.6, 1.0,
                                              _u(rng, (0.6, 0.7)), rgba))
                free.append((x, y, 0.6))
                break
    for k in range(_ui(rng, p.n_obstacles)):
        for _ in range(100):
            x, y = rng.uniform(-L / 2 + 0.4, L / 2 - 0.4, 2)
            s = _u(rng, p.obstacle_size_m)
            if clear(x, y, s):
                shape = "box" if rng.uniform() < 0.5 else "cylinder"
                h = _u(rng, (0.3, 1.0))
                _, rgba = _color(rng)
                size = (s, s, h) if shape == "box" else (s, h)
                scene.items.append(SceneItem(f"obstacle{k}", "obstacle", (x, y, 0.0), float(rng.uniform(-np.pi, np.pi)),
                                             [SceneGeom(shape, size, (0, 0, h), rgba)]))
                free.append((x, y, s))
                break
    return scene


GENERATORS: dict[str, tuple[type, Callable]] = {
    "flat": (FlatParams, lambda p, rng, seed: Scene("flat", seed)),
    "table": (TableParams, _table_scene),
    "room": (RoomParams, _room_scene),
    "course": (CourseParams, _course_scene),
}


def generate_scene(kind: str, params, seed: int) -> Scene:
    """Build a scene from its generator name, its params dataclass and a seed."""
    if kind not in GENERATORS:
        raise ValueError(f"scene.kind: unknown generator {kind!r}; allowed: {', '.join(GENERATORS)}")
    params_cls, fn = GENERATORS[kind]
    if not isinstance(params, params_cls):
        raise TypeError(f"scene.params for {kind!r} must be {params_cls.__name__}")
    rng = np.random.default_rng(seed)
    scene = fn(params, rng, seed)
    g = rng.uniform(0.25, 0.5)
    scene.floor_rgba = (g, g + rng.uniform(-0.05, 0.05), g + rng.uniform(-0.05, 0.08), 1.0)
    return scene


def params_fields(kind: str) -> list[str]:
    return [f.name for f in fields(GENERATORS[kind][0])]


# ---------------------------------------------------------------- writing a scene into MjSpec


def add_scene_to_spec(spec: mujoco.MjSpec, scene: Scene, static_objects: bool = False) -> None:
    """Add floor, light and the scene's items to a G1 spec. Geom names: ``<item>/<geom>``."""
    spec.option.timestep = 0.002
    tex = spec.add_texture(name="floor_tex", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=256, height=256,
                           rgb1=list(scene.floor_rgba[:3]), rgb2=[c * 0.8 for c in scene.floor_rgba[:3]])
    mat = spec.add_material(name="floor_mat", texrepeat=[4, 4], texuniform=True)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], material="floor_mat",
                            friction=[1.0, 0.005, 0.0001])
    spec.worldbody.add_light(name="key_light", pos=[0.5, -0.5, 3.0], dir=[0, 0.2, -1], diffuse=[0.7, 0.7, 0.7])
    for it in scene.items:
        quat = [np.cos(it.yaw_rad / 2), 0, 0, np.sin(it.yaw_rad / 2)]
        body = spec.worldbody.add_body(name=it.name, pos=list(it.pos), quat=quat)
        if it.movable and not static_objects:
            body.add_freejoint(name=f"{it.name}/free")
        for gi, g in enumerate(it.geoms):
            kw = dict(name=f"{it.name}/{g.name or gi}", type=_MJ_SHAPE[g.shape], size=list(g.size) + [0] * (3 - len(g.size)),
                      pos=list(g.pos), rgba=list(g.rgba), group=0)
            if it.movable:
                kw["mass"] = it.mass_kg
                kw["friction"] = [1.0, 0.005, 0.0001]
            body.add_geom(**kw)
