"""The constants of lddaemon.core.robot reach the compiled Pinocchio and MuJoCo models.

Both engines load description/littledog.urdf; these tests read the compiled
models back by name and compare with the constants, so an edit to either the
URDF or robot.py that breaks their agreement fails here.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from lddaemon.core import robot
from lddaemon.core.robot import JointOrdering
from sim_robot.world import load_robot_spec

# Masses go through float parsing and one sum in each engine: a few ulp of 2.7 kg.
MASS_TOL = 1e-12  # [kg]
# Offsets and limits are parsed from the same decimal strings as the constants.
GEOMETRY_TOL = 1e-12  # [m] or [rad]
# Rotational inertias are ~1e-5 kg m^2; MuJoCo's eigen-decomposition rounds them.
INERTIA_TOL = 1e-15  # [kg m^2]
# Conversions are a rotation and permutations: rounding only.
ROUND_TRIP_TOL = 1e-12
SEED = 20240611


@pytest.fixture(scope="module")
def pin_model() -> pin.Model:
    return pin.buildModelFromUrdf(str(robot.URDF_PATH), pin.JointModelFreeFlyer())


@pytest.fixture(scope="module")
def mj_model() -> mujoco.MjModel:
    return load_robot_spec().compile()


def pin_joint_names(model: pin.Model) -> list[str]:
    joints = sorted(range(2, model.njoints), key=lambda j: model.idx_vs[j])
    return [model.names[j] for j in joints]


def mj_joint_names(model: mujoco.MjModel) -> list[str]:
    hinges = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    return [model.joint(j).name for j in sorted(hinges, key=lambda j: model.jnt_dofadr[j])]


@pytest.fixture(scope="module")
def pin_ordering(pin_model) -> JointOrdering:
    return JointOrdering.from_engine_names(pin_joint_names(pin_model))


@pytest.fixture(scope="module")
def mj_ordering(mj_model) -> JointOrdering:
    return JointOrdering.from_engine_names(mj_joint_names(mj_model))


def link_masses() -> dict[str, float]:
    masses = {"trunk": robot.TRUNK_MASS}
    for leg in robot.LEGS:
        masses[f"{leg.lower()}_hip"] = robot.HIP_MASS
        masses[f"{leg.lower()}_upper_leg"] = robot.UPPER_LEG_MASS
        masses[f"{leg.lower()}_lower_leg"] = robot.LOWER_LEG_MASS
        masses[f"{leg.lower()}_foot"] = 0.0
    return masses


# --- masses -----------------------------------------------------------------


def test_total_mass_constant():
    assert robot.TOTAL_MASS == pytest.approx(2.7464, abs=MASS_TOL)


def test_total_mass_pinocchio(pin_model):
    assert pin.computeTotalMass(pin_model) == pytest.approx(robot.TOTAL_MASS, abs=MASS_TOL)


def test_total_mass_mujoco(mj_model):
    assert float(np.sum(mj_model.body_mass)) == pytest.approx(robot.TOTAL_MASS, abs=MASS_TOL)


def test_link_masses_pinocchio(pin_model):
    # Pinocchio lumps each link's inertia into its parent joint; the massless
    # foot links are fixed to the lower legs. So per joint: the child link's mass.
    masses = link_masses()
    assert pin_model.inertias[1].mass == pytest.approx(masses["trunk"], abs=MASS_TOL)
    for leg in range(robot.NUM_LEGS):
        prefix = robot.LEGS[leg].lower()
        for joint, link in zip(robot.JOINTS, ("hip", "upper_leg", "lower_leg"), strict=True):
            jid = pin_model.getJointId(f"{prefix}_{joint.lower()}")
            assert pin_model.inertias[jid].mass == pytest.approx(masses[f"{prefix}_{link}"],
                                                                 abs=MASS_TOL), (prefix, link)


def test_link_masses_mujoco(mj_model):
    for name, mass in link_masses().items():
        assert mj_model.body(name).mass[0] == pytest.approx(mass, abs=MASS_TOL), name


def test_link_inertias_agree_between_engines(pin_model, mj_model):
    """Centres of mass and rotational inertias (not in robot.py) agree across engines."""
    for leg in robot.LEGS:
        for joint, link in zip(robot.JOINTS, ("hip", "upper_leg", "lower_leg"), strict=True):
            inertia = pin_model.inertias[pin_model.getJointId(f"{leg.lower()}_{joint.lower()}")]
            body = mj_model.body(f"{leg.lower()}_{link}")
            np.testing.assert_allclose(inertia.lever, body.ipos, atol=GEOMETRY_TOL)
            # MuJoCo stores principal moments in a principal frame (iquat, w x y z).
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, body.iquat)
            R = R.reshape(3, 3)
            np.testing.assert_allclose(R @ np.diag(body.inertia) @ R.T, inertia.inertia,
                                       atol=INERTIA_TOL)


# --- kinematics and limits ---------------------------------------------------


def test_joint_limits_pinocchio(pin_model, pin_ordering):
    lower = pin_ordering.to_api(pin_model.lowerPositionLimit[robot.NQ_BASE:])
    upper = pin_ordering.to_api(pin_model.upperPositionLimit[robot.NQ_BASE:])
    np.testing.assert_allclose(lower, robot.Q_MIN, atol=GEOMETRY_TOL)
    np.testing.assert_allclose(upper, robot.Q_MAX, atol=GEOMETRY_TOL)


def test_joint_limits_mujoco(mj_model):
    for i, name in enumerate(robot.API_JOINT_NAMES):
        joint = mj_model.joint(name)
        assert joint.limited[0] == 1, name
        np.testing.assert_allclose(joint.range, [robot.Q_MIN[i], robot.Q_MAX[i]],
                                   atol=GEOMETRY_TOL, err_msg=name)


def test_limits_contain_zero_and_front_hind_mirror():
    assert np.all(robot.Q_MIN < 0) and np.all(robot.Q_MAX > 0)
    for j in (robot.HIP_RY, robot.KNEE_RY):  # pitch limits mirror front <-> hind
        i_f, i_h = robot.joint_index(robot.FL, j), robot.joint_index(robot.HL, j)
        assert robot.Q_MIN[i_f] == -robot.Q_MAX[i_h] and robot.Q_MAX[i_f] == -robot.Q_MIN[i_h]


def offsets_from_parent(leg: int) -> dict[str, np.ndarray]:
    """Expected offsets (zero configuration) of each body of ``leg`` from its parent, [m]."""
    prefix = robot.LEGS[leg].lower()
    return {
        f"{prefix}_hip": robot.P_B_HIPRX[leg],
        f"{prefix}_upper_leg": robot.P_HIPRX_HIPRY[leg],
        f"{prefix}_lower_leg": robot.P_HIPRY_KNEE[leg],
        f"{prefix}_foot": robot.P_KNEE_FOOT[leg],
    }


def test_offsets_and_axes_pinocchio(pin_model):
    for leg in range(robot.NUM_LEGS):
        expected = list(offsets_from_parent(leg).values())
        for j, axis in enumerate(("RX", "RY", "RY")):
            jid = pin_model.getJointId(robot.joint_name(leg, j))
            np.testing.assert_allclose(pin_model.jointPlacements[jid].translation, expected[j],
                                       atol=GEOMETRY_TOL)
            np.testing.assert_allclose(pin_model.jointPlacements[jid].rotation, np.eye(3))
            assert pin_model.joints[jid].shortname() == f"JointModel{axis}"
        foot = pin_model.frames[pin_model.getFrameId(robot.foot_name(leg))]
        assert pin_model.names[foot.parentJoint] == robot.joint_name(leg, robot.KNEE_RY)
        np.testing.assert_allclose(foot.placement.translation, expected[3], atol=GEOMETRY_TOL)


def test_offsets_and_axes_mujoco(mj_model):
    for leg in range(robot.NUM_LEGS):
        for name, offset in offsets_from_parent(leg).items():
            body = mj_model.body(name)
            np.testing.assert_allclose(body.pos, offset, atol=GEOMETRY_TOL, err_msg=name)
            np.testing.assert_allclose(body.quat, [1, 0, 0, 0], atol=GEOMETRY_TOL, err_msg=name)
        for j, axis in enumerate(([1, 0, 0], [0, 1, 0], [0, 1, 0])):
            np.testing.assert_allclose(mj_model.joint(robot.joint_name(leg, j)).axis, axis)


def test_foot_geometry_constants():
    # The foot centre lies behind the front knees and ahead of the hind knees.
    np.testing.assert_array_equal(np.sign(robot.P_KNEE_FOOT[:, 0]), -robot.FORE)
    np.testing.assert_array_equal(robot.KNEE_BEND_SIGN, [-1, -1, 1, 1])


# --- orderings and conversions ------------------------------------------------


def test_api_names_and_indices():
    assert robot.API_JOINT_NAMES[robot.joint_index(robot.HL, robot.KNEE_RY)] == "hl_knee_ry"
    assert robot.API_JOINT_NAMES[robot.leg_slice(robot.FR)] == ("fr_hip_rx", "fr_hip_ry",
                                                                "fr_knee_ry")
    assert robot.FOOT_NAMES == ("fl_foot", "fr_foot", "hl_foot", "hr_foot")


@pytest.mark.parametrize("engine", ["pinocchio", "mujoco"])
def test_joint_ordering_from_engine(engine, pin_model, mj_model):
    names = pin_joint_names(pin_model) if engine == "pinocchio" else mj_joint_names(mj_model)
    ordering = JointOrdering.from_engine_names(names)
    x_api = np.arange(robot.NUM_JOINTS, dtype=float)
    x_engine = ordering.to_engine(x_api)
    for k, name in enumerate(names):  # engine slot k holds the API joint of that name
        assert robot.API_JOINT_NAMES[int(x_engine[k])] == name
    np.testing.assert_array_equal(ordering.to_api(x_engine), x_api)


def test_joint_ordering_shuffled_and_batched():
    rng = np.random.default_rng(SEED)
    names = list(rng.permutation(robot.API_JOINT_NAMES))
    ordering = JointOrdering.from_engine_names(names)
    x_api = rng.normal(size=(5, robot.NUM_JOINTS))
    x_engine = ordering.to_engine(x_api)
    for k, name in enumerate(names):
        np.testing.assert_array_equal(x_engine[:, k], x_api[:, robot.API_JOINT_NAMES.index(name)])
    np.testing.assert_array_equal(ordering.to_api(x_engine), x_api)


def test_joint_ordering_rejects_wrong_names():
    with pytest.raises(ValueError, match="not the LittleDog joints"):
        JointOrdering.from_engine_names(list(robot.API_JOINT_NAMES[:-1]) + ["fl_hip_rx"])


def random_pinocchio_state(rng, pin_ordering) -> tuple[np.ndarray, np.ndarray]:
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    q_api = rng.uniform(robot.Q_MIN, robot.Q_MAX)
    q = np.concatenate([rng.normal(size=3), quat, pin_ordering.to_engine(q_api)])
    return q, rng.normal(size=robot.NV)


def test_pinocchio_mujoco_round_trip(pin_ordering, mj_ordering):
    rng = np.random.default_rng(SEED)
    for _ in range(20):
        q, v = random_pinocchio_state(rng, pin_ordering)
        qpos, qvel = robot.pinocchio_to_mujoco(q, v, pin_ordering, mj_ordering)
        q2, v2 = robot.mujoco_to_pinocchio(qpos, qvel, mj_ordering, pin_ordering)
        np.testing.assert_allclose(q2, q, atol=ROUND_TRIP_TOL)
        np.testing.assert_allclose(v2, v, atol=ROUND_TRIP_TOL)


def test_pinocchio_state_matches_mujoco_to_pinocchio(pin_ordering, mj_ordering):
    rng = np.random.default_rng(SEED + 1)
    quat_xyzw = rng.normal(size=4)
    quat_xyzw /= np.linalg.norm(quat_xyzw)
    p_WB, v_WB_W, w_WB_B = rng.normal(size=(3, 3))
    q_api, qd_api = rng.normal(size=(2, robot.NUM_JOINTS))
    q, v = robot.pinocchio_state(p_WB, quat_xyzw, v_WB_W, w_WB_B, q_api, qd_api, pin_ordering)
    qpos = np.concatenate([p_WB, robot.quat_xyzw_to_wxyz(quat_xyzw), mj_ordering.to_engine(q_api)])
    qvel = np.concatenate([v_WB_W, w_WB_B, mj_ordering.to_engine(qd_api)])
    q2, v2 = robot.mujoco_to_pinocchio(qpos, qvel, mj_ordering, pin_ordering)
    np.testing.assert_allclose(q2, q, atol=ROUND_TRIP_TOL)
    np.testing.assert_allclose(v2, v, atol=ROUND_TRIP_TOL)


def test_converted_states_move_the_trunk_alike(pin_model, mj_model, pin_ordering, mj_ordering):
    """Independent check of the conventions: both engines report the same trunk twist."""
    rng = np.random.default_rng(SEED + 2)
    pdata, mdata = pin_model.createData(), mujoco.MjData(mj_model)
    trunk = pin_model.getFrameId("trunk")
    vel = np.zeros(6)
    for _ in range(5):
        q, v = random_pinocchio_state(rng, pin_ordering)
        mdata.qpos[:], mdata.qvel[:] = robot.pinocchio_to_mujoco(q, v, pin_ordering, mj_ordering)
        mujoco.mj_forward(mj_model, mdata)
        pin.forwardKinematics(pin_model, pdata, q, v)
        pin.updateFramePlacements(pin_model, pdata)
        twist = pin.getFrameVelocity(pin_model, pdata, trunk, pin.LOCAL_WORLD_ALIGNED)
        mujoco.mj_objectVelocity(mj_model, mdata, mujoco.mjtObj.mjOBJ_XBODY,
                                 mj_model.body("trunk").id, vel, 0)  # [rot, lin] in W
        np.testing.assert_allclose(twist.linear, vel[3:], atol=ROUND_TRIP_TOL)
        np.testing.assert_allclose(twist.angular, vel[:3], atol=ROUND_TRIP_TOL)
        np.testing.assert_allclose(pdata.oMf[trunk].rotation, mdata.xmat[1].reshape(3, 3),
                                   atol=ROUND_TRIP_TOL)
        np.testing.assert_allclose(robot.rotation_from_quat_xyzw(q[3:7]),
                                   pdata.oMf[trunk].rotation, atol=ROUND_TRIP_TOL)


def test_generalized_force_conversion_preserves_power(pin_ordering, mj_ordering):
    rng = np.random.default_rng(SEED + 3)
    q, v = random_pinocchio_state(rng, pin_ordering)
    f_pin = rng.normal(size=robot.NV)
    _, qvel = robot.pinocchio_to_mujoco(q, v, pin_ordering, mj_ordering)
    f_mj = robot.pinocchio_to_mujoco_generalized_force(f_pin, q, pin_ordering, mj_ordering)
    assert f_mj @ qvel == pytest.approx(f_pin @ v, abs=ROUND_TRIP_TOL)


def test_robot_config_per_joint_is_api_order():
    params = [robot.MotorParams(torque_limit=1.0 + j, rotor_inertia=0.0, damping=0.0, friction=0.0)
              for j in range(robot.JOINTS_PER_LEG)]
    config = robot.RobotConfig(*params)
    limits = config.per_joint("torque_limit")
    for leg in range(robot.NUM_LEGS):
        np.testing.assert_array_equal(limits[robot.leg_slice(leg)], [1.0, 2.0, 3.0])


def test_rotation_from_quat_is_the_array_formula_bit_for_bit():
    """The float path of rotation_from_quat_xyzw gives the array expression's values exactly
    (the daemon's commands must not change with it; issue 16)."""
    from lddaemon.core.robot import rotation_from_quat_xyzw

    rng = np.random.default_rng(6)
    for quat in rng.normal(size=(500, 4)):
        x, y, z, w = quat / np.linalg.norm(quat)
        want = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        assert np.array_equal(rotation_from_quat_xyzw(quat), want)
