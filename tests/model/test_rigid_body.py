"""RigidBodyModel against MuJoCo (an independent implementation) and finite differences."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from lddaemon.core import robot
from lddaemon.core.config import load
from lddaemon.core.robot import JointOrdering, MotorParams, RobotConfig
from lddaemon.model.rigid_body import RigidBodyModel
from sim_robot.world import load_robot_spec

SEED = 1234
NUM_STATES = 50
# M and h from two different recursive algorithms (CRBA/RNEA vs MuJoCo's
# composite-rigid-body and RNE) in double precision: ~2e-15 relative observed.
DYNAMICS_REL_TOL = 1e-8
# Forward kinematics in both engines: rounding of ~0.3 m chains.
FOOT_POSITION_TOL = 1e-9  # [m]
FOOT_VELOCITY_TOL = 1e-9  # [m/s]
ROTATION_TOL = 1e-12
# Central differences on the manifold with step FD_STEP: truncation ~ h^2 |f'''|
# ~ 1e-12, rounding ~ 1e-16 / h ~ 1e-10; tolerance relative to the value scale.
FD_STEP = 1e-6
FD_TOL = 1e-7
# Distinct rotor inertias per joint type [kg m^2], so a wrong mapping shows.
ROTOR_INERTIA = (1.0e-4, 2.0e-4, 3.0e-4)


def motor(rotor_inertia: float) -> MotorParams:
    return MotorParams(torque_limit=2.5, rotor_inertia=rotor_inertia, damping=0.0, friction=0.0)


@pytest.fixture(scope="module")
def robot_config() -> RobotConfig:
    return RobotConfig(*(motor(r) for r in ROTOR_INERTIA))


@pytest.fixture(scope="module")
def model(robot_config) -> RigidBodyModel:
    return RigidBodyModel(robot_config)


def mujoco_joint_ordering(m: mujoco.MjModel) -> JointOrdering:
    hinges = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    return JointOrdering.from_engine_names(
        [m.joint(j).name for j in sorted(hinges, key=lambda j: m.jnt_dofadr[j])])


@pytest.fixture(scope="module")
def mj(robot_config):
    m = load_robot_spec().compile()
    ordering = mujoco_joint_ordering(m)
    m.dof_armature[robot.NV_BASE:] = ordering.to_engine(robot_config.per_joint("rotor_inertia"))
    return m, mujoco.MjData(m), ordering


def random_state(rng: np.random.Generator, ordering: JointOrdering
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Random Pinocchio (q, v): any trunk pose, joints within limits, brisk velocities."""
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    q_api = rng.uniform(robot.Q_MIN, robot.Q_MAX)
    q = np.concatenate([rng.uniform(-1, 1, 3), quat, ordering.to_engine(q_api)])
    v = np.concatenate([rng.normal(size=3), 3 * rng.normal(size=3),
                        5 * rng.normal(size=robot.NUM_JOINTS)])
    return q, v


def velocity_map(R_WB: np.ndarray, pin_ordering: JointOrdering,
                 mj_ordering: JointOrdering) -> np.ndarray:
    """T (18, 18) with qvel_mujoco = T @ v_pinocchio, built independently of robot.py's helpers."""
    T = np.zeros((robot.NV, robot.NV))
    T[0:3, 0:3] = R_WB  # v_WB_W = R_WB v_WB_B
    T[3:6, 3:6] = np.eye(3)  # both engines: w_WB_B
    for i in range(robot.NUM_JOINTS):
        T[6 + mj_ordering.engine_from_api[i], 6 + pin_ordering.engine_from_api[i]] = 1.0
    return T


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def mujoco_terms(m: mujoco.MjModel, d: mujoco.MjData, mj_ordering: JointOrdering,
                 pin_ordering: JointOrdering, q: np.ndarray, v: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's M and h at the Pinocchio state (q, v), in Pinocchio's coordinates (``d`` is
    left at that state, forward-evaluated)."""
    R_WB = robot.rotation_from_quat_xyzw(q[3:7])
    T = velocity_map(R_WB, pin_ordering, mj_ordering)
    d.qpos[:] = np.concatenate([q[0:3], robot.quat_xyzw_to_wxyz(q[3:7]),
                                mj_ordering.to_engine(pin_ordering.to_api(q[7:]))])
    d.qvel[:] = T @ v
    mujoco.mj_forward(m, d)
    M_mj = np.zeros((robot.NV, robot.NV))
    mujoco.mj_fullM(m, d, M_mj)  # MuJoCo 4: (model, data, dst)
    # Kinetic energy v^T M v / 2 is coordinate-free: M_pin = T^T M_mj T.
    # M_mj (T vdot + Tdot v) + h_mj = tau_mj and tau_pin = T^T tau_mj give
    # h_pin = T^T (h_mj + M_mj Tdot v), Tdot v = (R_WB (w_WB_B x v_WB_B), 0, 0).
    Tdot_v = np.zeros(robot.NV)
    Tdot_v[0:3] = R_WB @ np.cross(v[3:6], v[0:3])
    return T.T @ M_mj @ T, T.T @ (d.qfrc_bias + M_mj @ Tdot_v)


def test_dynamics_and_kinematics_match_mujoco(model, mj):
    m, d, mj_ordering = mj
    rng = np.random.default_rng(SEED)
    vel = np.zeros(6)
    for _ in range(NUM_STATES):
        q, v = random_state(rng, model.ordering)
        model.update(q, v)
        M, h = mujoco_terms(m, d, mj_ordering, model.ordering, q, v)
        assert rel_err(model.M, M) < DYNAMICS_REL_TOL
        np.testing.assert_array_equal(model.M, model.M.T)
        assert rel_err(model.h, h) < DYNAMICS_REL_TOL

        np.testing.assert_allclose(model.R_WB, d.xmat[m.body("trunk").id].reshape(3, 3),
                                   atol=ROTATION_TOL)
        for leg in range(robot.NUM_LEGS):
            foot = m.body(robot.FOOT_NAMES[leg]).id
            np.testing.assert_allclose(model.p_WF[leg], d.xpos[foot], atol=FOOT_POSITION_TOL)
            # XBODY: at the body frame origin (BODY would be at its centre of mass); W axes.
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, foot, vel, 0)
            np.testing.assert_allclose(model.v_WF[leg], vel[3:], atol=FOOT_VELOCITY_TOL)
            lower = m.body(f"{robot.LEGS[leg].lower()}_lower_leg").id
            np.testing.assert_allclose(model.R_WL[leg], d.xmat[lower].reshape(3, 3),
                                       atol=ROTATION_TOL)
            # the knee joint: the lower leg's body frame origin in both engines
            np.testing.assert_allclose(model.p_WK[leg], d.xpos[lower], atol=FOOT_POSITION_TOL)
        np.testing.assert_allclose(model.p_WCoM, d.subtree_com[m.body("trunk").id],
                                   atol=FOOT_POSITION_TOL)


def test_armature_reaches_the_joint_diagonal(model, robot_config):
    bare = RigidBodyModel()
    q, v = random_state(np.random.default_rng(SEED), model.ordering)
    model.update(q, v)
    bare.update(q, v)
    added = model.ordering.to_api(np.diag(model.M - bare.M)[robot.NV_BASE:])
    np.testing.assert_allclose(added, robot_config.per_joint("rotor_inertia"), atol=1e-15)
    assert np.all(np.diag(model.M - bare.M)[:robot.NV_BASE] == 0.0)


def test_loads_with_the_configured_robot():
    config = load(RobotConfig, "robot")
    rb = RigidBodyModel(config)
    np.testing.assert_allclose(rb.ordering.to_api(rb.model.armature[robot.NV_BASE:]),
                               config.per_joint("rotor_inertia"))
    assert rb.total_mass == pytest.approx(robot.TOTAL_MASS, abs=1e-12)


def central_difference(f, q: np.ndarray, dv: np.ndarray, model: pin.Model) -> np.ndarray:
    """d/dt f(q (+) t dv) at t = 0 on the configuration manifold."""
    return (f(pin.integrate(model, q, FD_STEP * dv))
            - f(pin.integrate(model, q, -FD_STEP * dv))) / (2 * FD_STEP)


def test_jacobians_vs_finite_differences(model):
    rng = np.random.default_rng(SEED + 1)
    probe = RigidBodyModel()  # separate instance: FD evaluations must not disturb `model`
    zero_v = np.zeros(robot.NV)

    def feet(qq):
        probe.update(qq, zero_v)
        return probe.p_WF.copy()

    def com(qq):
        probe.update(qq, zero_v)
        return probe.p_WCoM.copy()

    for _ in range(5):
        q, v = random_state(rng, model.ordering)
        model.update(q, v)
        for k in range(robot.NV):
            e = np.zeros(robot.NV)
            e[k] = 1.0
            np.testing.assert_allclose(model.J_WF[:, :, k],
                                       central_difference(feet, q, e, probe.model), atol=FD_TOL)
            np.testing.assert_allclose(model.J_CoM[:, k],
                                       central_difference(com, q, e, probe.model), atol=FD_TOL)

        # Along q(t) = q (+) t v with v constant (vdot = 0): d/dt v_WF = Jdot v.
        def foot_velocities(qq, v=v):
            probe.update(qq, v)
            return probe.v_WF.copy()

        fd = central_difference(foot_velocities, q, v, probe.model)
        scale = max(1.0, float(np.abs(model.Jdot_v_WF).max()))
        np.testing.assert_allclose(model.Jdot_v_WF, fd, atol=FD_TOL * scale)
        np.testing.assert_allclose(model.v_WF, np.einsum("fij,j->fi", model.J_WF, v), atol=1e-12)


def test_stance_jacobian_stacks_stance_legs_in_order(model):
    q, v = random_state(np.random.default_rng(SEED + 2), model.ordering)
    model.update(q, v)
    mask = np.array([True, False, True, True])
    J_c, Jdot_v_c = model.stance_jacobian(mask)
    assert J_c.shape == (9, robot.NV) and Jdot_v_c.shape == (9,)
    for row, leg in enumerate((robot.FL, robot.HL, robot.HR)):
        np.testing.assert_array_equal(J_c[3 * row:3 * row + 3], model.J_WF[leg])
        np.testing.assert_array_equal(Jdot_v_c[3 * row:3 * row + 3], model.Jdot_v_WF[leg])
    out = (np.empty((9, robot.NV)), np.empty(9))
    J_out, Jdot_out = model.stance_jacobian(mask, out=out)
    assert J_out is out[0] and Jdot_out is out[1]
    np.testing.assert_array_equal(J_out, J_c)
    assert model.stance_jacobian(np.zeros(4, dtype=bool))[0].shape == (0, robot.NV)
    with pytest.raises(ValueError, match="do not fit"):
        model.stance_jacobian(mask, out=(np.empty((6, robot.NV)), np.empty(6)))
    with pytest.raises(ValueError, match="shape"):
        model.stance_jacobian(np.ones(3, dtype=bool))


def test_update_reuses_buffers(model):
    buffers = [model.M, model.h, model.p_WF, model.v_WF, model.J_WF, model.Jdot_v_WF,
               model.p_WCoM, model.J_CoM, model.R_WL, model.R_WB, model.p_WK]
    q, v = random_state(np.random.default_rng(SEED + 3), model.ordering)
    model.update(q, v)
    after = [model.M, model.h, model.p_WF, model.v_WF, model.J_WF, model.Jdot_v_WF,
             model.p_WCoM, model.J_CoM, model.R_WL, model.R_WB, model.p_WK]
    assert all(a is b for a, b in zip(buffers, after, strict=True))


def test_pinocchio_joint_order_is_api_order_or_the_model_refuses(model, monkeypatch):
    # The controller uses Pinocchio-ordered joint torques as API order (control/whole_body.py).
    np.testing.assert_array_equal(model.ordering.engine_from_api, np.arange(robot.NUM_JOINTS))
    real = JointOrdering.from_engine_names.__func__

    def as_if_pinocchio_swapped_two(cls, names):  # FL hip_rx <-> FR hip_rx
        names = list(names)
        names[0], names[3] = names[3], names[0]
        return real(cls, names)

    monkeypatch.setattr(JointOrdering, "from_engine_names", classmethod(as_if_pinocchio_swapped_two))
    with pytest.raises(ValueError, match="is not the API order"):
        RigidBodyModel()
