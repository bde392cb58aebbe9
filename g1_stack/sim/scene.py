"""Procedural scenes: floor, walls, tables, objects of several shapes, sizes and colours,
obstacles. Every scene is a pure function of (generator, params, seed).

A ``Scene`` is plain data (what the world holds and where); ``add_scene_to_spec`` writes it
into a G1 ``MjSpec``. The same scene builds the simulated world (objects as free bodies)
and the controller's planning world (objects static), so both agree by construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Callable

import cv2
import mujoco
import numpy as np

from models.config import ConfigError, Fraction, IntSpan, NonNegative, Span

from .appearance import Appearance, add_material, sample_appearance

PRIMITIVES = ("box", "cylinder", "sphere", "capsule")
# object shapes: the primitives; ``block``: a box of random aspect (training); ``mug`` (a cylinder with a handle) and
# ``bottle`` (a body with a neck): the held-out family's. The first geom is the body: its size is the object's
SHAPES = PRIMITIVES + ("block", "mug", "bottle")
FURNITURE = ("chair", "shelf")  # held-out rooms' obstacles, built from boxes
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
    appearance: Appearance | None = None  # textures, lights, camera effects (None: the plain flat-shaded look)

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
    # clutter: the chance that a distractor stands where the target may (its depth and lateral ranges, on either
    # side: within reach) and that it has the target's colour; the least gap between objects' footprints [m]
    distractor_in_reach: Fraction = 0.0
    distractor_same_colour: Fraction = 0.0
    object_gap_m: NonNegative = 0.14
    walls: bool = False  # a room around the robot and the table (1.5 m margin behind and beside)
    robot_lateral_m: Span = (0.0, 0.0)  # start offset across the table's axis
    robot_yaw_rad: Span = (0.0, 0.0)  # start heading away from facing the table

    def validate(self, path: str) -> None:
        bad = [s for s in self.object_shapes if s not in SHAPES]
        if bad or not self.object_shapes:
            raise ConfigError(f"{path}.object_shapes: {bad or 'empty'} not allowed; allowed: {', '.join(SHAPES)}")


@dataclass
class RoomParams:
    """A walled room with box/cylinder obstacles and tables, the robot at the origin; ``n_clutter`` small things
    on the floor (obstacles too: the planner must walk around them)."""

    room_size_m: Span = (6.0, 8.0)
    n_obstacles: IntSpan = (3, 6)
    obstacle_size_m: Span = (0.15, 0.35)
    n_tables: IntSpan = (1, 2)
    keep_clear_m: float = 0.8  # free radius around the robot's start
    n_clutter: IntSpan = (0, 0)
    clutter_size_m: Span = (0.04, 0.08)  # half size


@dataclass
class CorridorParams:
    """A corridor along +x (the robot at the origin, near one end) with chairs and shelves along its walls and a
    table: a room shape and furniture the training rooms never have."""

    length_m: Span = (8.0, 9.5)
    width_m: Span = (2.2, 3.0)
    n_furniture: IntSpan = (2, 4)
    n_tables: IntSpan = (1, 1)
    keep_clear_m: float = 0.8


@dataclass
class LRoomParams:
    """An L-shaped room (two arms of ``arm_width_m`` meeting at a corner, the robot in one arm facing along it)
    with chairs, shelves and a table."""

    arm_length_m: Span = (5.0, 7.0)
    arm_width_m: Span = (2.5, 3.5)
    n_furniture: IntSpan = (2, 4)
    n_tables: IntSpan = (1, 2)
    keep_clear_m: float = 0.8


def _u(rng: np.random.Generator, lo_hi) -> float:
    lo, hi = lo_hi
    return float(rng.uniform(lo, hi))


def _ui(rng, lo_hi) -> int:
    return int(rng.integers(lo_hi[0], lo_hi[1] + 1))


def _color(rng) -> tuple[str, tuple[float, float, float, float]]:
    name = list(PALETTE)[rng.integers(len(PALETTE))]
    rgb = np.clip(np.array(PALETTE[name]) + rng.uniform(-0.05, 0.05, 3), 0, 1)
    return name, (*map(float, rgb), 1.0)


def _object_geoms(shape: str, r: float, hh: float, rgba, rng: np.random.Generator) -> list[SceneGeom]:
    """An object's geoms, its body first, centred on the item (a mug's handle points along +x: away from a robot
    facing +x)."""
    if shape in PRIMITIVES:
        size = {"box": (r, r, hh), "cylinder": (r, hh), "sphere": (r,), "capsule": (r, max(hh - r, 0.005))}[shape]
        return [SceneGeom(shape, size, rgba=rgba)]
    if shape == "block":
        a, b = rng.uniform(0.6, 1.4, 2)
        return [SceneGeom("box", (r * a, r * b, hh), rgba=rgba)]
    if shape == "mug":
        t = 0.006  # the handle's half thickness
        return [SceneGeom("cylinder", (r, hh), rgba=rgba, name="body"),
                SceneGeom("box", (0.012, t, 0.6 * hh), (r + 0.012, 0.0, 0.0), rgba, "handle")]
    if shape == "bottle":
        return [SceneGeom("cylinder", (r, hh), rgba=rgba, name="body"),
                SceneGeom("cylinder", (0.35 * r, 0.35 * hh), (0.0, 0.0, 1.35 * hh), rgba, "neck")]
    raise ValueError(f"object shape {shape!r}: allowed {', '.join(SHAPES)}")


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
            elif p.distractor_in_reach > 0 and rng.uniform() < p.distractor_in_reach:  # where a target could be
                x = dist + _u(rng, p.object_depth_m)
                y = (1.0 if rng.uniform() < 0.5 else -1.0) * _u(rng, p.object_lateral_m)
            else:  # distractors: elsewhere on the table, clear of the target and its approach side
                x = dist + rng.uniform(0.08, depth - 0.08)
                y = rng.uniform(-width / 2 + 0.08, width / 2 - 0.08)
            if all(np.hypot(x - px, y - py) > pr + r + p.object_gap_m for px, py, pr in placed):
                break
        else:
            continue
        cname, rgba = _color(rng)
        if k == 0:
            target_colour = cname, rgba
        elif p.distractor_same_colour > 0 and rng.uniform() < p.distractor_same_colour:
            cname, rgba = target_colour
        yaw = float(rng.uniform(-np.pi, np.pi)) if shape == "box" else 0.0  # the target: axis-aligned, faces the palm
        if k == 0 or shape in ("mug", "bottle"):
            yaw = 0.0  # a mug's handle away from the robot
        item = SceneItem(f"obj{k}", "object", (x, y, 0.0), yaw, _object_geoms(shape, r, hh, rgba, rng), movable=True,
                         color=cname)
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


def _add_wall_polygon(scene: Scene, corners: np.ndarray) -> None:
    """Walls along the closed polygon ``corners`` (n, 2), each a 10 cm thick box lengthened to close the corners."""
    rgba = (0.8, 0.78, 0.72, 1.0)
    for i in range(len(corners)):
        a, b = corners[i], corners[(i + 1) % len(corners)]
        c, d = 0.5 * (a + b), b - a
        scene.items.append(SceneItem(f"wall{i}", "wall", (float(c[0]), float(c[1]), 0.0), float(np.arctan2(d[1], d[0])),
                                     [SceneGeom("box", (float(np.linalg.norm(d)) / 2 + 0.05, 0.05, 1.0), (0, 0, 1.0),
                                                rgba)]))


def _inside(corners: np.ndarray, x: float, y: float, margin: float) -> bool:
    """(x, y) inside the polygon and at least ``margin`` from its edges."""
    return cv2.pointPolygonTest(corners.astype(np.float32).reshape(-1, 1, 2), (float(x), float(y)), True) >= margin


def _furniture(name: str, kind: str, xy, yaw: float, rng: np.random.Generator) -> SceneItem:
    """A chair (seat, four legs, a back) or a shelf (two sides, three boards) of random size; the first geom spans
    the footprint (what the occupancy maps read)."""
    _, rgba = _color(rng)
    if kind == "chair":
        hx, hy, h = rng.uniform(0.2, 0.26), rng.uniform(0.2, 0.26), rng.uniform(0.42, 0.5)
        geoms = [SceneGeom("box", (hx, hy, 0.02), (0, 0, h), rgba, "seat")]
        for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
            geoms.append(SceneGeom("box", (0.02, 0.02, h / 2), (sx * (hx - 0.02), sy * (hy - 0.02), h / 2), rgba,
                                   f"leg{i}"))
        geoms.append(SceneGeom("box", (0.02, hy, 0.22), (-hx + 0.02, 0, h + 0.22), rgba, "back"))
    else:
        hx, hy, h = rng.uniform(0.15, 0.22), rng.uniform(0.35, 0.6), rng.uniform(0.8, 1.6)
        geoms = [SceneGeom("box", (hx, hy, 0.015), (0, 0, 0.05), rgba, "board0")]
        geoms += [SceneGeom("box", (hx, hy, 0.015), (0, 0, z), rgba, f"board{k + 1}") for k, z in
                  enumerate((h / 2, h - 0.015))]
        geoms += [SceneGeom("box", (hx, 0.015, h / 2), (0, s * (hy - 0.015), h / 2), rgba, f"side{k}")
                  for k, s in enumerate((1, -1))]
    return SceneItem(name, "obstacle", (float(xy[0]), float(xy[1]), 0.0), float(yaw), geoms)


def _furnish(scene: Scene, corners: np.ndarray, rng, n_furniture, n_tables, keep_clear_m: float) -> None:
    """Tables and furniture at random free places and headings inside the walls, clear of the start and of each
    other."""
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    free: list[tuple[float, float, float]] = []

    def place(r: float, margin: float):
        for _ in range(200):
            x, y = rng.uniform(lo, hi)
            if _inside(corners, x, y, margin) and np.hypot(x, y) > keep_clear_m + r and \
                    all(np.hypot(x - a, y - b) > r + c + 0.3 for a, b, c in free):
                free.append((x, y, r))
                return x, y
        return None

    for k in range(_ui(rng, n_tables)):
        xy = place(0.6, 0.7)
        if xy is not None:
            _, rgba = _color(rng)
            scene.items.append(make_table(f"table{k}", xy, float(rng.uniform(-np.pi, np.pi)), 0.6, 1.0,
                                          _u(rng, (0.6, 0.7)), rgba))
    for k in range(_ui(rng, n_furniture)):
        kind = FURNITURE[rng.integers(len(FURNITURE))]
        xy = place(0.45, 0.5)
        if xy is not None:
            scene.items.append(_furniture(f"obstacle{k}", kind, xy, float(rng.uniform(-np.pi, np.pi)), rng))


def _corridor_scene(p: CorridorParams, rng: np.random.Generator, seed: int) -> Scene:
    scene = Scene("corridor", seed)
    L, W = _u(rng, p.length_m), _u(rng, p.width_m)
    x0, y0 = -rng.uniform(0.8, 1.5), rng.uniform(-0.3, 0.3)  # the robot near one end, off the middle
    corners = np.array([[x0, y0 - W / 2], [x0 + L, y0 - W / 2], [x0 + L, y0 + W / 2], [x0, y0 + W / 2]])
    _add_wall_polygon(scene, corners)
    _furnish(scene, corners, rng, p.n_furniture, p.n_tables, p.keep_clear_m)
    return scene


def _lroom_scene(p: LRoomParams, rng: np.random.Generator, seed: int) -> Scene:
    scene = Scene("lroom", seed)
    a, w = _u(rng, p.arm_length_m), _u(rng, p.arm_width_m)
    # the arm along +x from behind the robot, the other arm turning left (+y) at its far end
    x0, y0 = -rng.uniform(0.8, 1.5), -w / 2 + rng.uniform(-0.3, 0.3)
    corners = np.array([[x0, y0], [x0 + a, y0], [x0 + a, y0 + a], [x0 + a - w, y0 + a], [x0 + a - w, y0 + w],
                        [x0, y0 + w]])
    _add_wall_polygon(scene, corners)
    _furnish(scene, corners, rng, p.n_furniture, p.n_tables, p.keep_clear_m)
    return scene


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
    # drawn last, and nothing drawn without clutter: the rest of the room (and the floor colour after it) as before
    for k in range(_ui(rng, p.n_clutter) if p.n_clutter[1] > 0 else 0):
        for _ in range(100):
            x, y = rng.uniform(-L / 2 + 0.3, L / 2 - 0.3, 2)
            s = _u(rng, p.clutter_size_m)
            if clear(x, y, s):
                shape = PRIMITIVES[rng.integers(len(PRIMITIVES))]
                _, rgba = _color(rng)
                g = _object_geoms(shape, s, s, rgba, rng)[0]
                g.pos = (0.0, 0.0, s)
                scene.items.append(SceneItem(f"clutter{k}", "obstacle", (x, y, 0.0), float(rng.uniform(-np.pi, np.pi)),
                                             [g]))
                free.append((x, y, s))
                break
    return scene


GENERATORS: dict[str, tuple[type, Callable]] = {
    "flat": (FlatParams, lambda p, rng, seed: Scene("flat", seed)),
    "table": (TableParams, _table_scene),
    "room": (RoomParams, _room_scene),
    "course": (CourseParams, _course_scene),
    "corridor": (CorridorParams, _corridor_scene),
    "lroom": (LRoomParams, _lroom_scene),
}


def generate_scene(kind: str, params, seed: int, appearance: str = "plain") -> Scene:
    """Build a scene from its generator name, its params dataclass, a seed and an appearance family
    (``sim.appearance``: ``plain``, ``train`` or ``novel``; the geometry does not depend on it)."""
    if kind not in GENERATORS:
        raise ValueError(f"scene.kind: unknown generator {kind!r}; allowed: {', '.join(GENERATORS)}")
    params_cls, fn = GENERATORS[kind]
    if not isinstance(params, params_cls):
        raise TypeError(f"scene.params for {kind!r} must be {params_cls.__name__}")
    rng = np.random.default_rng(seed)
    scene = fn(params, rng, seed)
    g = rng.uniform(0.25, 0.5)
    scene.floor_rgba = (g, g + rng.uniform(-0.05, 0.05), g + rng.uniform(-0.05, 0.08), 1.0)
    scene.appearance = sample_appearance(scene, appearance, seed)
    return scene


def params_fields(kind: str) -> list[str]:
    return [f.name for f in fields(GENERATORS[kind][0])]


# ---------------------------------------------------------------- writing a scene into MjSpec


def add_scene_to_spec(spec: mujoco.MjSpec, scene: Scene, static_objects: bool = False) -> None:
    """Add floor, light and the scene's items to a G1 spec. Geom names: ``<item>/<geom>``."""
    spec.option.timestep = 0.002
    app = scene.appearance
    if app is None:
        tex = spec.add_texture(name="floor_tex", type=mujoco.mjtTexture.mjTEXTURE_2D,
                               builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=256, height=256,
                               rgb1=list(scene.floor_rgba[:3]), rgb2=[c * 0.8 for c in scene.floor_rgba[:3]])
        mat = spec.add_material(name="floor_mat", texrepeat=[4, 4], texuniform=True)
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
        spec.worldbody.add_light(name="key_light", pos=[0.5, -0.5, 3.0], dir=[0, 0.2, -1], diffuse=[0.7, 0.7, 0.7])
    else:
        add_material(spec, "floor_mat", app.floor)
        add_material(spec, "wall_mat", app.walls)
        for i, li in enumerate(app.lights):  # directional, from far along -dir
            spec.worldbody.add_light(name="key_light" if i == 0 else f"light{i}", pos=list(-4.0 * np.array(li.dir)),
                                     dir=list(li.dir), diffuse=list(li.diffuse), castshadow=app.shadows,
                                     type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], material="floor_mat",
                            friction=[1.0, 0.005, 0.0001])
    for it in scene.items:
        material = None
        if app is not None:
            material = "wall_mat" if it.kind == "wall" else (
                add_material(spec, f"{it.name}_mat", app.items[it.name]) if it.name in app.items else None)
        quat = [np.cos(it.yaw_rad / 2), 0, 0, np.sin(it.yaw_rad / 2)]
        body = spec.worldbody.add_body(name=it.name, pos=list(it.pos), quat=quat)
        if it.movable and not static_objects:
            body.add_freejoint(name=f"{it.name}/free")
        for gi, g in enumerate(it.geoms):
            kw = dict(name=f"{it.name}/{g.name or gi}", type=_MJ_SHAPE[g.shape], size=list(g.size) + [0] * (3 - len(g.size)),
                      pos=list(g.pos), group=0)
            if material is not None:
                kw["material"] = material  # the geom's own colour left unset: the material's texture shows
            else:
                kw["rgba"] = list(g.rgba)
            if it.movable:
                kw["mass"] = it.mass_kg
                kw["friction"] = [1.0, 0.005, 0.0001]
            body.add_geom(**kw)
