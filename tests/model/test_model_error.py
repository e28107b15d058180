"""The deliberately wrong controller model: its draws, and the perturbed model against MuJoCo
perturbed the same way (an independent implementation of the same wrong robot)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lddaemon.core import robot
from lddaemon.core.config import load
from lddaemon.core.robot import RobotConfig
from lddaemon.model.model_error import DRIVE_FIELDS, ModelError
from lddaemon.model.rigid_body import RigidBodyModel
from sim_robot.world import load_robot_spec
from tests.model.test_rigid_body import (
    DYNAMICS_REL_TOL,
    mujoco_joint_ordering,
    mujoco_terms,
    random_state,
    rel_err,
)

BOUNDS = ModelError(mass=0.3, com_m=0.005, drive=0.5, seed=7)


@pytest.fixture(scope="module")
def robot_config() -> RobotConfig:
    return load(RobotConfig, "robot")


def test_draw_stays_in_its_bounds_and_repeats_for_a_seed():
    d = BOUNDS.draw(robot.NUM_BODIES)
    assert np.all(np.abs(d.mass_scale - 1.0) <= BOUNDS.mass)
    assert np.all(np.abs(d.com_offset_m) <= BOUNDS.com_m)
    assert all(abs(s - 1.0) <= BOUNDS.drive for s in d.drive_scale.values())
    again = ModelError(mass=0.3, com_m=0.005, drive=0.5, seed=7).draw(robot.NUM_BODIES)
    np.testing.assert_array_equal(d.mass_scale, again.mass_scale)
    np.testing.assert_array_equal(d.com_offset_m, again.com_offset_m)
    assert d.drive_scale == again.drive_scale
    other = ModelError(mass=0.3, com_m=0.005, drive=0.5, seed=8).draw(robot.NUM_BODIES)
    assert not np.array_equal(d.mass_scale, other.mass_scale)
    # Each quantity has its own stream: the mass draw does not move when the drive bound does.
    no_drive = ModelError(mass=0.3, com_m=0.005, drive=0.0, seed=7).draw(robot.NUM_BODIES)
    np.testing.assert_array_equal(d.mass_scale, no_drive.mass_scale)
    assert set(no_drive.drive_scale.values()) == {1.0}


@pytest.mark.parametrize("kwargs", [{"mass": 1.0}, {"mass": -0.1}, {"drive": 1.5}, {"com_m": 0.2}])
def test_bounds_out_of_range_are_refused(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        ModelError(**kwargs)


def test_drive_estimates_scaled_per_joint_type_and_torque_limits_true(robot_config):
    d = BOUNDS.draw(robot.NUM_BODIES)
    wrong = d.robot_config(robot_config)
    for joint in robot.JOINTS:
        true, believed = getattr(robot_config, joint.lower()), getattr(wrong, joint.lower())
        assert believed.torque_limit == true.torque_limit
        for f in DRIVE_FIELDS:
            assert getattr(believed, f) == pytest.approx(getattr(true, f) * d.drive_scale[(joint.lower(), f)],
                                                         rel=1e-15)
    # the armature of the wrong model is the wrong rotor inertia
    rb = RigidBodyModel(wrong, d)
    np.testing.assert_allclose(rb.ordering.to_api(rb.model.armature[robot.NV_BASE:]),
                               wrong.per_joint("rotor_inertia"), rtol=1e-15)


def test_zero_error_is_the_true_model(robot_config):
    zero = ModelError(seed=3)
    assert zero.is_zero
    d = zero.draw(robot.NUM_BODIES)
    true, same = RigidBodyModel(robot_config), RigidBodyModel(d.robot_config(robot_config), d)
    q, v = random_state(np.random.default_rng(1), true.ordering)
    true.update(q, v)
    same.update(q, v)
    np.testing.assert_array_equal(same.M, true.M)
    np.testing.assert_array_equal(same.h, true.h)


def test_wrong_model_matches_mujoco_perturbed_the_same_way(robot_config):
    """The draw applied to Pinocchio's bodies and, independently, to MuJoCo's (body_mass,
    body_inertia scaled, body_ipos moved; the feet are massless bodies of their own there,
    merged into the lower legs in Pinocchio): M and h agree, and the total mass is the sum
    of the scaled masses."""
    d = BOUNDS.draw(robot.NUM_BODIES)
    wrong = RigidBodyModel(robot_config, d)
    m = load_robot_spec().compile()
    mj_ordering = mujoco_joint_ordering(m)
    m.dof_armature[robot.NV_BASE:] = mj_ordering.to_engine(robot_config.per_joint("rotor_inertia"))
    pin_model = wrong.model
    for i in range(robot.NUM_BODIES):
        joint = pin_model.names[i + 1]
        body = m.body("trunk").id if i == 0 else int(m.joint(joint).bodyid[0])
        assert m.body_jntnum[body] == 1 and np.allclose(m.jnt_pos[m.body_jntadr[body]], 0.0)
        m.body_mass[body] *= d.mass_scale[i]
        m.body_inertia[body] *= d.mass_scale[i]
        m.body_ipos[body] += d.com_offset_m[i]  # body frame = joint frame (joint at the origin)
    data = mujoco.MjData(m)
    assert wrong.total_mass == pytest.approx(float(m.body_mass.sum()), rel=1e-12)
    assert wrong.total_mass != pytest.approx(robot.TOTAL_MASS, rel=1e-3)
    rng = np.random.default_rng(11)
    for _ in range(10):
        q, v = random_state(rng, wrong.ordering)
        wrong.update(q, v)
        M, h = mujoco_terms(m, data, mj_ordering, wrong.ordering, q, v)
        assert rel_err(wrong.M, M) < DYNAMICS_REL_TOL
        assert rel_err(wrong.h, h) < DYNAMICS_REL_TOL


def test_a_wrong_robot_refuses_a_draw_for_another_body_count(robot_config):
    with pytest.raises(ValueError, match="bodies"):
        RigidBodyModel(robot_config, BOUNDS.draw(robot.NUM_BODIES - 1))
