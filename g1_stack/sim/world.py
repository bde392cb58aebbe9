"""A compiled MuJoCo world: the project's G1 plus one procedural scene, with named geom groups."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from control.kinematics import build_pin_model
from models.g1 import constants as C
from models.g1.joint_table import JointTable, build_joint_table
from models.g1.model import HAND_GEOM, build_g1_spec

from .scene import Scene, add_scene_to_spec

ARM_LINK_PREFIXES = ("shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")


@dataclass
class World:
    """Model, scene and the geom id sets that monitors and IK need."""

    model: mujoco.MjModel
    scene: Scene
    joints: JointTable
    robot_geoms: np.ndarray  # (n,) collision geoms of the G1 (contype/conaffinity set)
    foot_geoms: np.ndarray
    arm_geoms: dict[str, np.ndarray] = field(default_factory=dict)  # per side: forearm..hand colliders
    scene_geoms: dict[str, np.ndarray] = field(default_factory=dict)  # per item kind
    floor_geom: int = -1
    item_geoms: dict[str, tuple[int, ...]] = field(default_factory=dict)  # per scene item name


def build_world(scene: Scene, static_objects: bool = False) -> World:
    """Compile G1 + scene. ``static_objects`` welds objects in place (the planning world)."""
    spec = build_g1_spec()
    add_scene_to_spec(spec, scene, static_objects=static_objects)
    # The stand keyframe must cover the objects' free joints too: they start where built.
    key = spec.keys[0]
    qpos = list(key.qpos)
    for it in scene.items:
        if it.movable and not static_objects:
            qpos += list(it.pos) + [np.cos(it.yaw_rad / 2), 0.0, 0.0, np.sin(it.yaw_rad / 2)]
    key.qpos = qpos
    model = spec.compile()
    if model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE or model.joint(0).name != C.FLOATING_BASE_JOINT:
        raise RuntimeError("the G1 free joint must be the model's first joint")
    joints = build_joint_table(model, build_pin_model())
    robot_root = model.body(C.BASE_BODY).id
    robot_bodies = {b for b in range(model.nbody) if model.body_rootid[b] == robot_root}
    collide = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    robot_geoms = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] in robot_bodies and collide[g]])
    feet = {model.body(C.FOOT_BODIES[s]).id for s in ("left", "right")}
    foot_geoms = np.array([g for g in robot_geoms if model.geom_bodyid[g] in feet])
    arm_geoms = {}
    for side in ("left", "right"):
        bodies = {model.body(f"{side}_{p}_link").id for p in ARM_LINK_PREFIXES}
        arm_geoms[side] = np.array([g for g in robot_geoms if model.geom_bodyid[g] in bodies])
        assert model.geom(HAND_GEOM[side]).id in arm_geoms[side]
    names = [model.geom(g).name or "" for g in range(model.ngeom)]
    item_geoms = {it.name: tuple(g for g, n in enumerate(names) if n.startswith(it.name + "/")) for it in scene.items}
    kinds: dict[str, list[int]] = {}
    for it in scene.items:
        kinds.setdefault(it.kind, []).extend(item_geoms[it.name])
    return World(model, scene, joints, robot_geoms, foot_geoms, arm_geoms,
                 {k: np.array(v, dtype=int) for k, v in kinds.items()}, model.geom("floor").id, item_geoms)


def place_robot(world: World, data: mujoco.MjData, qpos_robot: np.ndarray | None = None) -> None:
    """Reset ``data`` to the stand keyframe at the scene's start pose (objects where built)."""
    mujoco.mj_resetData(world.model, data)
    mujoco.mj_resetDataKeyframe(world.model, data, world.model.key("stand").id)
    q = data.qpos[:36].copy() if qpos_robot is None else np.array(qpos_robot[:36], dtype=float)
    x, y, yaw = world.scene.robot_start_xy_yaw
    q[0:2] = [x, y]
    q[3:7] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
    data.qpos[:36] = q
    mujoco.mj_forward(world.model, data)
