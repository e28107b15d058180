"""The least-tangential contact forces (lddaemon/control/force_distribution.py).

The redistribution must keep the motion (eq. 2 with the new torque and forces), leave
forces that fit ``friction_coefficient`` alone, bring those that do not down to it, and
not unload a foot; in full, on flat ground it removes the least-norm torque's inward lean
(docs/planning.md, pipeline item 7).

The load transfer (``WholeBodyController._transfer_load``): a stance foot with a load below
1 hands its force on, the solution blended with the one without that foot; eq. 2 must hold
and the ends must be the four-foot and the three-foot solutions.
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
FLAT = np.tile([0.0, 0.0, 1.0], (robot.NUM_LEGS, 1))
RAMP_NORMAL = np.array([-np.sin(SLOPE), 0.0, np.cos(SLOPE)])  # uphill towards +x


def _solve(distribution: str, stance_legs, normals, pitch: float = 0.0, load=None, support=None):
    """The controller's eq. 4 and 7 at rest with ``stance_legs`` fixed (``load`` (4,): the
    feet's shares), the trunk 70 % of the way to the centroid of the three ``support`` legs
    (default: the stance legs, if three)."""
    robot_cfg = config.load(robot.RobotConfig, "robot")
    ctrl = dataclasses.replace(config.load(ControllerConfig, "controller"), force_distribution=distribution)
    model = RigidBodyModel(robot_cfg)
    wbc = WholeBodyController(model, robot_cfg, ctrl)
    feet = nominal_feet_B(config.load(PlannerConfig, "planner")).copy()
    support = stance_legs if support is None and len(stance_legs) == 3 else support
    if support is not None:
        feet[:, :2] -= 0.7 * feet[list(support), :2].mean(axis=0)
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
    if load is not None:
        ref.load[:] = load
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


FOUR = (0, 1, 2, 3)


def _forces(stance_legs, support, load=None):
    wbc, model, ref, Jc = _solve("least_tangential", stance_legs, FLAT, load=load, support=support)
    return wbc.lam_W.copy(), wbc.result.tau.copy(), model, Jc


@pytest.mark.parametrize("leg", range(robot.NUM_LEGS))
def test_a_lifting_foot_hands_its_force_on(leg):
    """At load 0 the forces and torque are those the next tick computes with the foot in the
    air, at 1 the four-foot ones, in between the blend; eq. 2 holds throughout. Tolerance:
    rounding (the same solver on the same matrices)."""
    others = tuple(i for i in FOUR if i != leg)
    lam4, tau4, _, _ = _forces(FOUR, others)
    lam3, tau3, _, _ = _forces(others, others)
    assert np.all(lam3[leg] == 0.0) and lam4[leg, 2] > 1.0
    for a in (0.0, 0.3, 1.0):
        load = np.ones(robot.NUM_LEGS)
        load[leg] = a
        lam, tau, model, Jc = _forces(FOUR, others, load)
        np.testing.assert_allclose(lam, a * lam4 + (1.0 - a) * lam3, atol=1e-9)
        np.testing.assert_allclose(tau, a * tau4 + (1.0 - a) * tau3, atol=1e-9)
        g = Jc.T @ lam.ravel()  # eq. 2 at rest: S^T tau + J_c^T lambda = h
        g[robot.NV_BASE:] += tau
        np.testing.assert_allclose(g, model.h, atol=1e-9)


def test_inside_a_pair_the_load_moves_from_the_front_foot_to_the_hind_one():
    """Both ramps at once (a hind foot landed, its pair's front foot lifting, loads summing
    to 1): the blend of the two three-foot solutions, the four-foot one weighted 0."""
    hind, front = robot.HL, robot.FL
    without_h = tuple(i for i in FOUR if i != hind)
    without_f = tuple(i for i in FOUR if i != front)
    support = (robot.FR, robot.HR, robot.HL)  # the trunk over the diagonal both triangles share
    lam_h, tau_h, _, _ = _forces(without_h, support)
    lam_f, tau_f, _, _ = _forces(without_f, support)
    load = np.ones(robot.NUM_LEGS)
    load[hind], load[front] = 0.25, 0.75
    lam, tau, _, _ = _forces(FOUR, support, load)
    np.testing.assert_allclose(lam, 0.75 * lam_h + 0.25 * lam_f, atol=1e-9)
    np.testing.assert_allclose(tau, 0.75 * tau_h + 0.25 * tau_f, atol=1e-9)
