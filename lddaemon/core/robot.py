"""LittleDog constants and the one definition of leg and joint ordering.

Sources: ``../shared/reference/littledog.md`` (public LittleDog facts: MIT Robot
Locomotion Group rigid-body description, LittleDog host API 1.1.2) and the paper,
section III.A. The numbers here are the ones written into
``description/littledog.urdf``; ``tests/core/test_robot.py`` checks that they reach the
compiled Pinocchio and MuJoCo models.

Orderings
---------
*API order* (the LittleDog host API, used on the wire and everywhere in this
project): legs FL=0, FR=1, HL=2, HR=3; joints in a leg HIP_RX=0, HIP_RY=1,
KNEE_RY=2; flat joint index ``3 * leg + joint``.

*Pinocchio* (free flyer): ``q = [p_WB (3), quat_WB (x, y, z, w), joints]`` and
``v = [v_WB_B (3), w_WB_B (3), joint rates]``: base velocities in the trunk
frame B.

*MuJoCo* (free joint): ``qpos = [p_WB (3), quat_WB (w, x, y, z), joints]`` and
``qvel = [v_WB_W (3), w_WB_B (3), joint rates]``: linear velocity in the world
frame W, angular velocity in B.

Joint orders inside each engine are read from the compiled model by name
(:class:`JointOrdering`), never assumed.

Frames: W world (x forward, y left, z up), B trunk, F foot centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[2]  # lddaemon/core/robot.py -> the repository
URDF_PATH = REPO_ROOT / "description" / "littledog.urdf"
CONFIG_DIR = REPO_ROOT / "config"

LEGS = ("FL", "FR", "HL", "HR")
JOINTS = ("HIP_RX", "HIP_RY", "KNEE_RY")
NUM_LEGS = len(LEGS)
JOINTS_PER_LEG = len(JOINTS)
NUM_JOINTS = NUM_LEGS * JOINTS_PER_LEG
NUM_BODIES = 1 + NUM_JOINTS  # the trunk and one link per joint (the URDF's fixed links merged)
FL, FR, HL, HR = range(NUM_LEGS)
HIP_RX, HIP_RY, KNEE_RY = range(JOINTS_PER_LEG)

NQ_BASE = 7  # Pinocchio free flyer: position + quaternion
NV_BASE = 6  # linear + angular velocity
NQ = NQ_BASE + NUM_JOINTS
NV = NV_BASE + NUM_JOINTS
# MuJoCo qpos as sim_truth_t carries it (joints in API order): p_WB, quat_WB (w, x, y, z), q.
QPOS_P_WB = slice(0, 3)
QPOS_QUAT_WB = slice(3, NQ_BASE)
QPOS_JOINTS = slice(NQ_BASE, NQ)

GRAVITY = 9.81  # [m/s^2], same value configured in MuJoCo and Pinocchio


def joint_index(leg: int, joint: int) -> int:
    """Flat API index of ``joint`` (HIP_RX..KNEE_RY) in ``leg`` (FL..HR)."""
    return JOINTS_PER_LEG * leg + joint


def leg_slice(leg: int) -> slice:
    """Slice of the three API joints of ``leg`` in a 12-vector."""
    return slice(JOINTS_PER_LEG * leg, JOINTS_PER_LEG * (leg + 1))


def per_joint_type(by_type) -> np.ndarray:
    """Values given per joint type (HIP_RX, HIP_RY, KNEE_RY) for the 12 joints, API order."""
    return np.tile(np.asarray(by_type, dtype=float), NUM_LEGS)


def joint_name(leg: int, joint: int) -> str:
    """Name of an API joint in the URDF, e.g. ``fl_hip_rx``."""
    return f"{LEGS[leg].lower()}_{JOINTS[joint].lower()}"


def foot_name(leg: int) -> str:
    """Name of the foot-centre link of ``leg`` in the URDF, e.g. ``fl_foot``."""
    return f"{LEGS[leg].lower()}_foot"


API_JOINT_NAMES = tuple(joint_name(leg, j) for leg in range(NUM_LEGS) for j in range(JOINTS_PER_LEG))
FOOT_NAMES = tuple(foot_name(leg) for leg in range(NUM_LEGS))

# +1 for front legs, -1 for hind legs; +1 for left legs, -1 for right legs.
FORE = np.array([+1.0, +1.0, -1.0, -1.0])
SIDE = np.array([+1.0, -1.0, +1.0, -1.0])
IS_FRONT = FORE > 0
IS_LEFT = SIDE > 0

# --- masses [kg] and inertias [kg m^2] (littledog.md, "Body") -----------------
TRUNK_MASS = 1.8
HIP_MASS = 0.0623
UPPER_LEG_MASS = 0.1279
LOWER_LEG_MASS = 0.0464
TOTAL_MASS = TRUNK_MASS + NUM_LEGS * (HIP_MASS + UPPER_LEG_MASS + LOWER_LEG_MASS)  # 2.7464

# --- kinematics [m] (littledog.md, joint chain; zero configuration) -----------
HIP_RX_X = 0.101  # |x| of the hip_rx joint from the trunk origin
HIP_RX_Y = 0.03625  # |y| of the hip_rx joint from the trunk origin
HIP_RY_Y = 0.0236  # |y| of hip_ry from hip_rx (taken symmetric, see the sheet)
UPPER_LEG_LENGTH = 0.0751  # hip_ry to knee, straight down
FOOT_X = 0.0265  # |x| of the foot centre from the knee (behind front knees, ahead of hind)
FOOT_Z = 0.0985  # foot centre below the knee
FOOT_RADIUS = 0.0103
SHANK_RADIUS = 0.012
SHANK_LENGTH = 0.09
SHANK_CENTRE_Z = 0.048  # below the knee; x offset as the foot
# Trunk collision box half-sizes (x, y, z) in B, centred on the trunk origin
# (estimate: the body between the hips; the hip_rx joints sit at x = +-0.101,
# y = +-0.036). The simulator's collision box and the daemon's fall check use it.
TRUNK_HALF_SIZE = (0.12, 0.045, 0.03)

# Per-leg offsets in the trunk frame B, shape (4, 3).
P_B_HIPRX = np.stack([FORE * HIP_RX_X, SIDE * HIP_RX_Y, np.zeros(NUM_LEGS)], axis=1)
P_HIPRX_HIPRY = np.stack([np.zeros(NUM_LEGS), SIDE * HIP_RY_Y, np.zeros(NUM_LEGS)], axis=1)
P_HIPRY_KNEE = np.tile([0.0, 0.0, -UPPER_LEG_LENGTH], (NUM_LEGS, 1))
P_KNEE_FOOT = np.stack([-FORE * FOOT_X, np.zeros(NUM_LEGS), np.full(NUM_LEGS, -FOOT_Z)], axis=1)

# Knee bend direction: front knees bend rearward (knee angle negative), hind
# knees forward (positive), so the knees point towards each other (littledog.md).
KNEE_BEND_SIGN = -FORE

# --- joint limits [rad], API order (littledog.md) ----------------------------
_FRONT_LIMITS = ((-0.6, 0.6), (-3.5, 2.4), (-3.1, 1.0))
_HIND_LIMITS = ((-0.6, 0.6), (-2.4, 3.5), (-1.0, 3.1))
Q_MIN = np.array([(_FRONT_LIMITS if IS_FRONT[leg] else _HIND_LIMITS)[j][0]
                  for leg in range(NUM_LEGS) for j in range(JOINTS_PER_LEG)])
Q_MAX = np.array([(_FRONT_LIMITS if IS_FRONT[leg] else _HIND_LIMITS)[j][1]
                  for leg in range(NUM_LEGS) for j in range(JOINTS_PER_LEG)])

# Crawl swing order of the paper (section IV.B): [LH, LF, RH, RF].
CRAWL_SWING_ORDER = (HL, FL, HR, FR)


@dataclass(frozen=True)
class JointOrdering:
    """Permutation between API joint order and an engine's internal joint order.

    ``engine_from_api[i]`` is the engine's joint slot of API joint ``i``;
    ``api_from_engine[k]`` the API index of engine slot ``k``. Then
    ``x_engine = x_api[api_from_engine]`` and ``x_api = x_engine[engine_from_api]``.
    """

    engine_from_api: np.ndarray
    api_from_engine: np.ndarray

    @classmethod
    def from_engine_names(cls, names: list[str] | tuple[str, ...]) -> JointOrdering:
        """Build from the engine's actuated joint names in its own order."""
        names = list(names)
        if sorted(names) != sorted(API_JOINT_NAMES):
            raise ValueError(f"engine joints {names} are not the LittleDog joints {API_JOINT_NAMES}")
        engine_from_api = np.array([names.index(n) for n in API_JOINT_NAMES])
        api_from_engine = np.argsort(engine_from_api)
        return cls(engine_from_api, api_from_engine)

    def to_engine(self, x_api: np.ndarray) -> np.ndarray:
        return x_api[..., self.api_from_engine]

    def to_api(self, x_engine: np.ndarray) -> np.ndarray:
        return x_engine[..., self.engine_from_api]


def quat_xyzw_to_wxyz(quat: np.ndarray) -> np.ndarray:
    return np.array([quat[3], quat[0], quat[1], quat[2]])


def quat_wxyz_to_xyzw(quat: np.ndarray) -> np.ndarray:
    """(w, x, y, z) -> (x, y, z, w) over the last axis: one quaternion (4,) or rows (n, 4)."""
    return np.asarray(quat)[..., [1, 2, 3, 0]]


def rotation_from_quat_xyzw(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix R_WB of a unit quaternion (x, y, z, w)."""
    # Python floats after the norm (as np.linalg.norm: the square root of the dot
    # product): numpy's cost per scalar operation is several times the arithmetic.
    quat = np.asarray(quat, dtype=float)
    n = math.sqrt(float(np.dot(quat, quat)))
    x, y, z, w = (c / n for c in quat.tolist())
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def pinocchio_state(p_WB, quat_WB_xyzw, v_WB_W, w_WB_B, q_api, qd_api, ordering: JointOrdering):
    """Pinocchio ``(q, v)`` from API-order joint state and base pose/twist.

    ``v_WB_W`` is the trunk's linear velocity in W, ``w_WB_B`` its angular
    velocity in B; Pinocchio wants both in B.
    """
    R_WB = rotation_from_quat_xyzw(np.asarray(quat_WB_xyzw, dtype=float))
    q = np.concatenate([p_WB, quat_WB_xyzw, ordering.to_engine(np.asarray(q_api, dtype=float))])
    v = np.concatenate([R_WB.T @ v_WB_W, w_WB_B, ordering.to_engine(np.asarray(qd_api, dtype=float))])
    return q, v


def mujoco_to_pinocchio(qpos, qvel, mj_ordering: JointOrdering, pin_ordering: JointOrdering):
    """Convert MuJoCo ``(qpos, qvel)`` of the free-floating robot to Pinocchio ``(q, v)``."""
    return pinocchio_state(qpos[0:3], quat_wxyz_to_xyzw(qpos[3:7]), qvel[0:3], qvel[3:6],
                           mj_ordering.to_api(qpos[7:]), mj_ordering.to_api(qvel[6:]),
                           pin_ordering)


def pinocchio_to_mujoco(q, v, pin_ordering: JointOrdering, mj_ordering: JointOrdering):
    """Convert Pinocchio ``(q, v)`` to MuJoCo ``(qpos, qvel)``."""
    R_WB = rotation_from_quat_xyzw(q[3:7])
    qpos = np.concatenate([q[0:3], quat_xyzw_to_wxyz(q[3:7]),
                           mj_ordering.to_engine(pin_ordering.to_api(q[7:]))])
    qvel = np.concatenate([R_WB @ v[0:3], v[3:6], mj_ordering.to_engine(pin_ordering.to_api(v[6:]))])
    return qpos, qvel


def pinocchio_to_mujoco_generalized_force(f_pin, q, pin_ordering: JointOrdering,
                                          mj_ordering: JointOrdering):
    """Map a generalized force (dual of v) from Pinocchio's to MuJoCo's coordinates.

    Power is invariant: ``f_pin . v_pin = f_mj . qvel``. With
    ``v_pin_lin = R^T qvel_lin`` this gives ``f_mj_lin = R f_pin_lin``.
    """
    R_WB = rotation_from_quat_xyzw(q[3:7])
    return np.concatenate([R_WB @ f_pin[0:3], f_pin[3:6],
                           mj_ordering.to_engine(pin_ordering.to_api(f_pin[6:]))])


@dataclass(frozen=True)
class MotorParams:
    """Estimated drive properties of one joint type (config/robot.yaml).

    torque_limit [N m] (motor saturation), rotor_inertia [kg m^2] (reflected
    through the gear, added to the joint's diagonal inertia), damping
    [N m s/rad] (viscous), friction [N m] (Coulomb).
    """

    torque_limit: float
    rotor_inertia: float
    damping: float
    friction: float

    def __post_init__(self):
        for name in ("torque_limit", "rotor_inertia", "damping", "friction"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
        if self.torque_limit <= 0.0:
            raise ValueError(f"torque_limit must be > 0, got {self.torque_limit}")


class PerJointType:
    """Base of the config dataclasses with one field per joint type (hip_rx, hip_ry, knee_ry)."""

    def per_joint(self, attribute: str) -> np.ndarray:
        """``attribute`` of the per-type values for the 12 joints, API order."""
        return per_joint_type([getattr(getattr(self, j.lower()), attribute) for j in JOINTS])


@dataclass(frozen=True)
class RobotConfig(PerJointType):
    """Estimated (not published) LittleDog drive data, per joint type."""

    hip_rx: MotorParams
    hip_ry: MotorParams
    knee_ry: MotorParams
