import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from control.kinematics import build_pin_model  # noqa: E402
from g1_stack.sim.scene import FlatParams, TableParams, generate_scene  # noqa: E402
from g1_stack.sim.world import build_world  # noqa: E402


@pytest.fixture(scope="session")
def flat_world():
    return build_world(generate_scene("flat", FlatParams(), 0))


@pytest.fixture(scope="session")
def table_scene():
    return generate_scene("table", TableParams(), 3)


@pytest.fixture(scope="session")
def plan_world(table_scene):
    return build_world(table_scene, static_objects=True)


@pytest.fixture()
def pin_model():
    return build_pin_model()


def random_qpos(model: mujoco.MjModel, rng: np.random.Generator, spread: float = 0.6) -> np.ndarray:
    """A random G1 configuration within joint limits, base pose random too."""
    q = model.key_qpos[model.key("stand").id].copy()
    q[0:3] += rng.uniform(-0.3, 0.3, 3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    for j in range(1, model.njnt):
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        lo, hi = model.jnt_range[j]
        a = model.jnt_qposadr[j]
        q[a] = np.clip(q[a] + rng.uniform(-spread, spread), lo, hi)
    return q
