"""The least-tangential contact forces (lddaemon/control/force_distribution.py).

The redistribution must keep the motion (eq. 2 with the new torque and forces), leave
forces that fit ``friction_coefficient`` alone, bring those that do not down to it, and
not unload a foot; in full, on flat ground it removes the least-norm torque's inward lean
(docs/planning.md, pipeline item 7).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lddaemon.control.controllers import ControllerConfig, ControllerSpec
from lddaemon.control.force_distribution import MIN_NORMAL_N, least_tangential
from lddaemon.control.friction import friction_ratio
from lddaemon.control.whole_body import WholeBodyController, WholeBodyReference
from lddaemon.core import config, robot
from lddaemon.model.rigid_body import RigidBodyModel
from lddaemon.planning.footholds import nominal_feet_B
from lddaemon.planning.params import PlannerConfig
from lddaemon.planning.posture import joint_angles_for_feet

RNG = np.random.default_rng(14)
SLOPE = np.radians(15.0)
RAMP_NORMAL = np.array([-np.sin(SLOPE), 0.0, np.cos(SLOPE)])  # uphill towards +x


def _solve(distribution: str, stance_legs, normals, pitch: float = 0.0):
    robot_cfg = config.load(robot.RobotConfig, "robot")
    ctrl = dataclasses.replace(config.load(ControllerConfig, "controller"), force_distribution=distribution)
    model = RigidBodyModel(robot_cfg)
    wbc = WholeBodyController(model, robot_cfg, ctrl)
    feet = nominal_feet_B(config.load(PlannerConfig, "planner")).copy()
    if len(stance_legs) == 3:  # the trunk 70 % of the way to the support triangle's centroid
        feet[:, :2] -= 0.7 * feet[list(stance_legs), :2].mean(axis=0)
    q_joints = joint_angles_for_feet(feet)
    quat = [0.0, np.sin(pitch / 2), 0.0, np.cos(pitch / 2)]  # xyzw, about y
    q, v = robot.pinocchio_state(np.array([0.0, 0.0, 0.15]), quat, np.zeros(3), np.zeros(3),
                                 q_joints, np.zeros(12), model.ordering)
    model.update(q, v)
    ref = WholeBodyReference.zeros()
    ref.q_d[:] = q_joints
    ref.vdot_d[:] = 0.0
    ref.stance[:] = False
    ref.stance[list(stance_legs)] = True
    wbc.compute(ref, ControllerSpec.parse("LG-F/ID"), normals)
    Jc, _ = model.stance_jacobian(ref.stance)
    return wbc, model, ref, Jc


@pytest.mark.parametrize("stance_legs", [(0, 1, 2, 3), (0, 1, 3), (1, 2, 3)])
@pytest.mark.parametrize("on_ramp", [False, True])
def test_motion_kept_friction_need_lowered(stance_legs, on_ramp):
    normals = np.tile(RAMP_NORMAL if on_ramp else [0.0, 0.0, 1.0], (robot.NUM_LEGS, 1))
    pitch = -SLOPE if on_ramp else 0.0  # the trunk tilted with the ramp (nose up)
    base, _, _, _ = _solve("least_norm", stance_legs, normals, pitch)
    lam0, tau0 = base.lam_W.copy(), base.result.tau.copy()
    wbc, model, ref, Jc = _solve("least_tangential", stance_legs, normals, pitch)
    lam, tau = wbc.lam_W, wbc.result.tau
    # Eq. 2 holds with both: S^T tau + Jc^T lambda is the same generalized force.
    stacked0 = lam0[ref.stance].ravel()
    stacked = lam[ref.stance].ravel()
    g0 = Jc.T @ stacked0
    g0[robot.NV_BASE:] += tau0
    g = Jc.T @ stacked
    g[robot.NV_BASE:] += tau
    np.testing.assert_allclose(g, g0, atol=1e-9)
    need0 = friction_ratio(lam0, ref.stance, normals)
    need = friction_ratio(lam, ref.stance, normals)
    fn0 = np.einsum("ij,ij->i", lam0, normals)[ref.stance]
    fn = np.einsum("ij,ij->i", lam, normals)[ref.stance]
    assert np.all(fn >= np.minimum(fn0, MIN_NORMAL_N) - 1e-9)
    mu = wbc.config.friction_coefficient
    if need0 <= mu:  # the paper's forces fit the friction counted on: kept
        np.testing.assert_allclose(lam, lam0, atol=1e-12)
    else:  # moved as far as needed
        assert need == pytest.approx(mu, abs=1e-3), (need0, need)
    # In full, every foot needs the ramp's own tan 15 deg = 0.27 (at rest: vertical forces;
    # a little more at a foot loaded below WEIGHT_FLOOR_N), nothing on flat ground; the
    # least-norm torque leans the forces inward (~21 deg on flat ground, item 7).
    full = lam0[ref.stance].ravel() + least_tangential(Jc, lam0[ref.stance].ravel(), normals[ref.stance])
    need_full = friction_ratio(full.reshape(-1, 3), np.ones(len(stance_legs), bool), normals[ref.stance])
    assert need0 > 0.3
    assert need_full <= (np.tan(SLOPE) + 0.03 if on_ramp else 0.01), (need0, need_full)
    if on_ramp and len(stance_legs) == 4:
        assert need_full == pytest.approx(np.tan(SLOPE), abs=0.005)


def test_fewer_than_three_feet_unchanged():
    Jc = RNG.normal(size=(6, robot.NV))
    lam = RNG.normal(size=6)
    assert np.all(least_tangential(Jc, lam, np.tile([0.0, 0.0, 1.0], (2, 1))) == 0.0)
