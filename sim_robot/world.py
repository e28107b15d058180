"""MuJoCo model of LittleDog and its world, built with ``mujoco.MjSpec``.

The robot comes from the one shared description (``description/littledog.urdf``);
everything the simulator needs around it (free joint, floor, terrain, collision
geometry, sensors, actuators) is added here programmatically.
"""

from __future__ import annotations

import mujoco

from lddaemon.robot import URDF_PATH

ROOT_JOINT = "root"


def load_robot_spec() -> mujoco.MjSpec:
    """The URDF robot as an MjSpec with a free joint on the trunk (no world yet).

    MuJoCo's URDF import makes the root link a fixed child of the world; the
    free joint turns it into the floating base. Foot links stay bodies because
    the URDF sets ``fusestatic="false"``.
    """
    spec = mujoco.MjSpec.from_file(str(URDF_PATH))
    spec.body("trunk").add_freejoint(name=ROOT_JOINT)
    return spec
