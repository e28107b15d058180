"""MuJoCo model of LittleDog and its world, built with ``mujoco.MjSpec``.

The robot comes from the one shared description (``description/littledog.urdf``);
everything the simulator needs around it (free joint, floor, terrain, collision
geometry, sites, motor effects, actuators) is added here programmatically.

Collision filtering: robot geoms collide with terrain only (no self-collision;
the real legs cannot reach each other in the postures used). Geom groups:
``GROUP_PERCEIVED`` and ``GROUP_UNPERCEIVED`` terrain, ``GROUP_ROBOT``; the
heightmap ray-casts the perceived group only.
"""

from __future__ import annotations

import mujoco
import numpy as np

from lddaemon.core.robot import (
    API_JOINT_NAMES,
    FOOT_NAMES,
    FOOT_RADIUS,
    FOOT_X,
    FORE,
    GRAVITY,
    LEGS,
    NUM_LEGS,
    SHANK_CENTRE_Z,
    SHANK_LENGTH,
    SHANK_RADIUS,
    TRUNK_HALF_SIZE,
    URDF_PATH,
    RobotConfig,
)

from .scenarios import (
    BlocksFeature,
    BoxFeature,
    CylinderFeature,
    GapFeature,
    RampFeature,
    RocksFeature,
    ScatterFeature,
    Scenario,
)
from .sim_config import PhysicsConfig

ROOT_JOINT = "root"
TRUNK_BODY = "trunk"
TRUNK_GEOM = "trunk_box"
IMU_SITE = "imu"
GROUP_PERCEIVED, GROUP_UNPERCEIVED, GROUP_ROBOT = 0, 1, 2
# contype/conaffinity bits: robot (1) touches terrain (2) and nothing else.
_ROBOT_BITS = (1, 2)
_TERRAIN_BITS = (2, 1)
FLOOR_HALF_SIZE = 20.0  # [m]
RAMP_THICKNESS = 0.04  # [m] of a ramp's plank, perpendicular to its incline


def foot_geom_name(leg: int) -> str:
    return f"{LEGS[leg].lower()}_foot_sphere"


def shank_geom_name(leg: int) -> str:
    return f"{LEGS[leg].lower()}_shank"


def lower_leg_name(leg: int) -> str:
    return f"{LEGS[leg].lower()}_lower_leg"


def upper_leg_name(leg: int) -> str:
    return f"{LEGS[leg].lower()}_upper_leg"


def load_robot_spec() -> mujoco.MjSpec:
    """The URDF robot as an MjSpec with a free joint on the trunk (no world yet).

    MuJoCo's URDF import makes the root link a fixed child of the world; the
    free joint turns it into the floating base. Foot links stay bodies because
    the URDF sets ``fusestatic="false"``.
    """
    spec = mujoco.MjSpec.from_file(str(URDF_PATH))
    spec.body("trunk").add_freejoint(name=ROOT_JOINT)
    return spec


def _quat_about(axis: str, angle: float) -> list[float]:
    """(w, x, y, z) rotation by ``angle`` [rad] about a world axis."""
    c, s = np.cos(angle / 2), np.sin(angle / 2)
    return {"x": [c, s, 0, 0], "y": [c, 0, s, 0], "z": [c, 0, 0, s]}[axis]


def rocks_heights(f: RocksFeature) -> np.ndarray:
    """Heights (nrow along y, ncol along x) in [0, max_height] of a rock field.

    Seeded uniform noise, box-filtered ``smoothing`` times, normalised, with a
    border ramp so the field meets the floor without a step.
    """
    rng = np.random.default_rng(f.seed)
    ncol = max(3, round(f.length / f.cell) + 1)
    nrow = max(3, round(f.width / f.cell) + 1)
    h = rng.random((nrow, ncol))
    for _ in range(f.smoothing):
        p = np.pad(h, 1, mode="edge")
        h = (
            sum(
                p[1 + di : 1 + di + nrow, 1 + dj : 1 + dj + ncol]
                for di in (-1, 0, 1)
                for dj in (-1, 0, 1)
            )
            / 9.0
        )
    h = (h - h.min()) / max(h.max() - h.min(), 1e-12)
    ramp_r = np.minimum(np.arange(nrow), np.arange(nrow)[::-1]) / 2.0
    ramp_c = np.minimum(np.arange(ncol), np.arange(ncol)[::-1]) / 2.0
    h *= np.clip(np.minimum.outer(ramp_r, ramp_c), 0.0, 1.0)
    return h * f.max_height


def scatter_boxes(f: ScatterFeature) -> list[BoxFeature]:
    """The seeded blocks of a scatter feature as boxes."""
    rng = np.random.default_rng(f.seed)
    boxes = []
    for _ in range(f.count):
        side = rng.uniform(*f.size_range)
        boxes.append(
            BoxFeature(
                type="box",
                x=float(rng.uniform(*f.x_range)),
                y=float(rng.uniform(*f.y_range)),
                length=float(side),
                width=float(side),
                height=float(rng.uniform(*f.height_range)),
                base=0.0,
                yaw_deg=float(rng.uniform(0, 90)),
                perceived=f.perceived,
            )
        )
    return boxes


def blocks_heights(f: BlocksFeature) -> np.ndarray:
    """Heights above ``base`` (nx along x, ny along y) [m] of a blocks board, seeded."""
    lo, hi = f.height_range
    return np.random.default_rng(f.seed).uniform(lo, hi, size=f.shape)


def blocks_boxes(f: BlocksFeature) -> list[BoxFeature]:
    """The blocks of a board as boxes, block (i, j) centred at
    (x + (i + 1/2) cell, y - width/2 + (j + 1/2) cell)."""
    h = blocks_heights(f)
    nx, ny = f.shape
    return [
        BoxFeature(
            type="box",
            x=f.x + (i + 0.5) * f.cell,
            y=f.y - f.width / 2 + (j + 0.5) * f.cell,
            length=f.cell,
            width=f.cell,
            height=float(h[i, j]),
            base=f.base,
            yaw_deg=0.0,
            perceived=f.perceived,
        )
        for i in range(nx)
        for j in range(ny)
    ]


def gap_boxes(f: GapFeature, floor_z: float) -> list[BoxFeature]:
    """The near and far platforms of a gap, from the floor (the pit's bottom) to ``top``."""
    near, far = (f.x_from, f.x), (f.x + f.width, f.x_to)
    return [
        BoxFeature(
            type="box",
            x=(a + b) / 2,
            y=f.y,
            length=b - a,
            width=f.across,
            height=f.top - floor_z,
            base=floor_z,
            yaw_deg=0.0,
            perceived=f.perceived,
        )
        for a, b in (near, far)
    ]


def _add_terrain_geom(spec: mujoco.MjSpec, physics: PhysicsConfig, perceived: bool, **kw):
    return spec.worldbody.add_geom(
        group=GROUP_PERCEIVED if perceived else GROUP_UNPERCEIVED,
        contype=_TERRAIN_BITS[0],
        conaffinity=_TERRAIN_BITS[1],
        condim=3,
        friction=list(physics.friction),
        solref=list(physics.solref),
        solimp=list(physics.solimp) + [0.5, 2.0],
        rgba=[0.55, 0.5, 0.45, 1] if perceived else [0.6, 0.3, 0.1, 1],
        **kw,
    )


def _add_box(spec, physics, name: str, f: BoxFeature) -> None:
    _add_terrain_geom(
        spec,
        physics,
        f.perceived,
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[f.length / 2, f.width / 2, f.height / 2],
        pos=[f.x, f.y, f.base + f.height / 2],
        quat=_quat_about("z", np.radians(f.yaw_deg)),
    )


def add_terrain(spec: mujoco.MjSpec, scenario: Scenario, physics: PhysicsConfig) -> None:
    """Floor and scenario features into ``spec``'s world body."""
    floor = scenario.floor
    _add_terrain_geom(
        spec,
        physics,
        floor.perceived,
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[FLOOR_HALF_SIZE, FLOOR_HALF_SIZE, 0.1],
        pos=[0, 0, floor.z],
        quat=_quat_about("y", -np.radians(floor.slope_deg)),
    )
    for name, f in scenario.features.items():
        gname = f"terrain_{name}"
        if isinstance(f, BoxFeature):
            _add_box(spec, physics, gname, f)
        elif isinstance(f, ScatterFeature):
            for i, box in enumerate(scatter_boxes(f)):
                _add_box(spec, physics, f"{gname}_{i}", box)
        elif isinstance(f, BlocksFeature):
            for i, box in enumerate(blocks_boxes(f)):
                _add_box(spec, physics, f"{gname}_{i}", box)
        elif isinstance(f, GapFeature):
            near, far = gap_boxes(f, floor.z)
            _add_box(spec, physics, f"{gname}_near", near)
            _add_box(spec, physics, f"{gname}_far", far)
        elif isinstance(f, RampFeature):
            # A plank pitched by the slope (rotation about y by -slope lifts +x); its top
            # face's centre is the run's midpoint on the incline.
            th = np.radians(f.slope_deg)
            top_mid = np.array([f.x + f.length / 2, f.y, (f.z + f.z_end) / 2])
            n = np.array([-np.sin(th), 0.0, np.cos(th)])  # the top face's normal
            _add_terrain_geom(
                spec,
                physics,
                f.perceived,
                name=gname,
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[f.length / (2 * np.cos(th)), f.width / 2, RAMP_THICKNESS / 2],
                pos=(top_mid - n * RAMP_THICKNESS / 2).tolist(),
                quat=_quat_about("y", -th),
            )
        elif isinstance(f, CylinderFeature):
            # MuJoCo cylinders lie along their local z: rotate z onto y, then yaw.
            q_axis = _quat_about("x", np.pi / 2)
            q = np.zeros(4)
            mujoco.mju_mulQuat(
                q, np.array(_quat_about("z", np.radians(f.yaw_deg))), np.array(q_axis)
            )
            _add_terrain_geom(
                spec,
                physics,
                f.perceived,
                name=gname,
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[f.radius, f.length / 2, 0],
                pos=[f.x, f.y, f.z],
                quat=q,
            )
        elif isinstance(f, RocksFeature):
            h = rocks_heights(f)
            top = max(float(h.max()), 1e-4)
            nrow, ncol = h.shape
            spec.add_hfield(
                name=f"hfield_{name}",
                size=[f.length / 2, f.width / 2, top, 0.01],
                nrow=nrow,
                ncol=ncol,
                userdata=(h / top).ravel().tolist(),
            )
            _add_terrain_geom(
                spec,
                physics,
                f.perceived,
                name=gname,
                type=mujoco.mjtGeom.mjGEOM_HFIELD,
                hfieldname=f"hfield_{name}",
                pos=[f.x, f.y, floor.z],
            )
        else:  # pragma: no cover - the config types are closed
            raise TypeError(f"unknown feature {name}: {f!r}")


def add_robot_collision_and_motors(
    spec: mujoco.MjSpec, robot: RobotConfig, physics: PhysicsConfig
) -> None:
    """Foot spheres, shank capsules, trunk box, IMU site, motor effects, motors."""
    contact = dict(
        contype=_ROBOT_BITS[0],
        conaffinity=_ROBOT_BITS[1],
        group=GROUP_ROBOT,
        friction=list(physics.friction),
        solref=list(physics.solref),
        solimp=list(physics.solimp) + [0.5, 2.0],
        mass=0.0,
        density=0.0,
    )
    trunk = spec.body(TRUNK_BODY)
    trunk.add_geom(
        name=TRUNK_GEOM,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(TRUNK_HALF_SIZE),
        condim=3,
        rgba=[0.3, 0.3, 0.35, 1],
        **contact,
    )
    trunk.add_site(name=IMU_SITE, pos=[0, 0, 0])
    for leg in range(NUM_LEGS):
        spec.body(FOOT_NAMES[leg]).add_geom(
            name=foot_geom_name(leg),
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[FOOT_RADIUS, 0, 0],
            condim=physics.foot_condim,
            rgba=[0.1, 0.1, 0.1, 1],
            **contact,
        )
        # littledog.md: capsule radius 0.012 m, 0.09 m long overall (caps included),
        # centred at (-+0.0265, 0, -0.048) from the knee.
        x = -FORE[leg] * FOOT_X
        half = SHANK_LENGTH / 2 - SHANK_RADIUS
        spec.body(lower_leg_name(leg)).add_geom(
            name=shank_geom_name(leg),
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[SHANK_RADIUS, 0, 0],
            fromto=[x, 0, -SHANK_CENTRE_Z + half, x, 0, -SHANK_CENTRE_Z - half],
            condim=3,
            rgba=[0.7, 0.7, 0.75, 1],
            **contact,
        )
    rotor = robot.per_joint("rotor_inertia")
    damping = robot.per_joint("damping")
    friction = robot.per_joint("friction")
    for i, name in enumerate(API_JOINT_NAMES):
        j = spec.joint(name)
        j.armature = float(rotor[i])
        j.damping = [float(damping[i]), 0.0, 0.0]
        j.frictionloss = float(friction[i])
        # Torque motor, gear 1, unlimited: the servo (servo.py) saturates.
        spec.add_actuator(
            name=name,
            target=name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
        )


def set_options(spec: mujoco.MjSpec, physics: PhysicsConfig, timestep: float) -> None:
    spec.option.timestep = timestep
    spec.option.gravity = [0.0, 0.0, -GRAVITY]
    spec.option.cone = (
        mujoco.mjtCone.mjCONE_ELLIPTIC
        if physics.cone == "elliptic"
        else mujoco.mjtCone.mjCONE_PYRAMIDAL
    )
    spec.option.impratio = physics.impratio
    # implicitfast: joint damping and the stiff small-link dynamics integrate stably.
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.iterations = physics.iterations
    spec.option.ls_iterations = physics.ls_iterations
    spec.option.tolerance = physics.tolerance


def build_world(
    scenario: Scenario, robot: RobotConfig, physics: PhysicsConfig, timestep: float
) -> mujoco.MjSpec:
    """The full simulation spec: robot + collision + motors + terrain + options."""
    spec = load_robot_spec()
    set_options(spec, physics, timestep)
    add_robot_collision_and_motors(spec, robot, physics)
    add_terrain(spec, scenario, physics)
    return spec
