"""Whole-body references: exact IK, still stance feet, constraint-consistent vdot."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lddaemon.core import robot
from lddaemon.model.leg_ik import leg_fk, leg_jacobian
from lddaemon.model.rigid_body import RigidBodyModel
from lddaemon.planning import generalized_reference, plan_to_goal, plan_walk, references
from lddaemon.planning.gait import Target
from lddaemon.planning.swing import swing_min_durations
from lddaemon.planning.terrain import HeightMap

from .conftest import LOAD_TRANSFER_S, SPEED, course, standing, terrain

FK_TOL = 1e-6  # [m] issue: FK(q_d) reproduces the planned feet
# Stance feet, world frame, via FK of the joint references: still to rounding.
STANCE_VEL_TOL = 1e-9  # [m/s]
# J_c vdot + Jdot_c v = 0 with Pinocchio (independent of leg_ik): rounding only.
CONSTRAINT_TOL = 1e-6  # [m/s^2]
# Lumped leg mass model vs Pinocchio's COM: legs are 14 % of the mass and their
# COM lies within ~1 cm of the lumped point, so a few mm at most.
COM_TOL = 0.004  # [m]
# Finite differences of q_d, qd_d (h = 1e-6 s) against qd_d, qdd_d.
FD_H = 1e-6
FD_TOL_QD = 1e-4  # [rad/s]
FD_TOL_QDD = 1e-2  # [rad/s^2]
DISTANCE = 0.24




def ramp() -> HeightMap:
    """A ramp rising along x from x = 0.05 (0.15 m/m) whose side slope grows with x (up to
    0.1 m/m): the stance plane changes with every step, so the trunk pitches and rolls."""
    hm = HeightMap.flat(0.0, center=(0.5, 0.0), size=2.0, resolution=0.01)
    n = hm.heights.shape[0]
    x = hm.origin[0] + hm.resolution * np.arange(n)
    y = hm.origin[1] + hm.resolution * np.arange(n)
    X, Y = np.meshgrid(x, y)
    return HeightMap(hm.origin, hm.resolution,
                     0.15 * np.maximum(0.0, X - 0.05) + 0.1 * Y * np.clip(X / 0.2, 0.0, 1.0))


# A walk straight ahead, one that turns and side-steps onto a goal, and one up a ramp
# (the trunk tilted with the stance feet).
PLANS = {"straight": ((DISTANCE, 0.0, 0.0), None), "turning": ((0.3, 0.2, math.radians(60.0)), None),
         "ramp": ((0.3, 0.0, 0.0), ramp)}


@pytest.fixture(scope="module", params=sorted(PLANS))
def plan(cfg, request):
    p_WF, p_WB = standing(cfg)
    goal, terrain = PLANS[request.param]
    return plan_to_goal(p_WF, p_WB, 0.0, goal, cfg, SPEED, None if terrain is None else terrain())


def test_the_trunk_tilts_with_the_stance_feet_on_a_ramp(cfg):
    p_WF, p_WB = standing(cfg)
    plan = plan_to_goal(p_WF, p_WB, 0.0, PLANS["ramp"][0], cfg, SPEED, ramp())
    end = plan.sample(plan.duration)
    pitch = -math.asin(end.R_WB[2, 0])
    roll = math.atan2(end.R_WB[2, 1], end.R_WB[2, 2])
    # On the ramp the stance plane rises 0.15 m/m forward (-8.5 deg of pitch, nose up) and
    # 0.1 m/m to the left (+5.7 deg); the feet on either side of x = 0.2 and 0.05 see
    # less of both, so the angles lie between 0 and those slopes.
    print(f"trunk at the end: pitch {math.degrees(pitch):+.2f} deg, roll {math.degrees(roll):+.2f} deg")
    assert -math.atan(0.15) - 1e-3 <= pitch < -math.radians(3.0)
    assert math.radians(1.0) < roll <= math.atan(0.1) + 1e-3


@pytest.fixture(scope="module")
def model():
    return RigidBodyModel()


def test_fk_of_joint_references_reproduces_feet_and_stance_is_still(plan):
    for t in np.arange(0.0, plan.duration, 0.013):
        ref = plan.sample(t)
        for leg in range(robot.NUM_LEGS):
            sl = robot.leg_slice(leg)
            p = leg_fk(leg, ref.q_d[sl])
            np.testing.assert_allclose(ref.p_WB + ref.R_WB @ p, ref.p_WF[leg], atol=FK_TOL)
            # v_WF = v_WB + w x (R p_BF) + R J qd (the trunk turns on the turning walk)
            v_W = (ref.v_WB_W + np.cross(ref.w_WB_W, ref.R_WB @ p)
                   + ref.R_WB @ (leg_jacobian(leg, ref.q_d[sl]) @ ref.qd_d[sl]))
            if ref.stance[leg]:
                np.testing.assert_allclose(v_W, 0.0, atol=STANCE_VEL_TOL)
                np.testing.assert_allclose(ref.v_WF[leg], 0.0, atol=0.0)
            else:
                np.testing.assert_allclose(v_W, ref.v_WF[leg], atol=STANCE_VEL_TOL)


def test_stance_feet_do_not_move_between_touch_down_and_lift_off(plan):
    last = {}
    for t in np.arange(0.0, plan.duration, 0.01):
        ref = plan.sample(t)
        for leg in range(robot.NUM_LEGS):
            if ref.stance[leg]:
                if leg in last:
                    np.testing.assert_array_equal(ref.p_WF[leg], last[leg])
                last[leg] = ref.p_WF[leg].copy()
            else:
                last.pop(leg, None)


def test_generalized_reference_satisfies_the_contact_constraints(plan, model):
    worst_c, worst_com = 0.0, 0.0
    for t in np.arange(0.0, plan.duration, 0.037):
        ref = plan.sample(t)
        q, v, vdot = generalized_reference(ref, model.ordering)
        model.update(q, v)
        np.testing.assert_allclose(model.p_WF, ref.p_WF, atol=FK_TOL)
        J_c, Jdot_v_c = model.stance_jacobian(ref.stance)
        worst_c = max(worst_c, np.abs(J_c @ vdot + Jdot_v_c).max())
        np.testing.assert_allclose(J_c @ v, 0.0, atol=STANCE_VEL_TOL)
        worst_com = max(worst_com, np.linalg.norm(model.p_WCoM[:2] - ref.p_WCoG[:2]))
    print(f"max |J_c vdot + Jdot v| = {worst_c:.2e} m/s^2; max COM xy error {worst_com * 1e3:.2f} mm")
    assert worst_c <= CONSTRAINT_TOL
    assert worst_com <= COM_TOL


def test_joint_references_are_differentiable(plan):
    for t in np.linspace(0.05, plan.duration - 0.05, 40):
        a, b, c = plan.sample(t - FD_H), plan.sample(t + FD_H), plan.sample(t)
        np.testing.assert_allclose((b.q_d - a.q_d) / (2 * FD_H), c.qd_d, atol=FD_TOL_QD)
        np.testing.assert_allclose((b.qd_d - a.qd_d) / (2 * FD_H), c.qdd_d, atol=FD_TOL_QDD)


def test_joint_references_continuous_at_phase_switches(plan):
    """Position, velocity and acceleration continuous at every touch-down / lift-off."""
    eps = 1e-8
    jumps = np.zeros(3)
    for ph in plan.cog.phases[1:]:
        a, b = plan.sample(ph.t0 - eps), plan.sample(ph.t0 + eps)
        jumps = np.maximum(jumps, [np.abs(b.q_d - a.q_d).max(), np.abs(b.qd_d - a.qd_d).max(),
                                   np.abs(b.qdd_d - a.qdd_d).max()])
    print("joint jumps at phase switches (q, qd, qdd):", jumps)
    assert np.all(jumps <= [1e-6, 1e-5, 1e-2])


@pytest.mark.parametrize("walk", sorted(PLANS))
def test_the_load_ramps_down_before_each_lift_off_and_up_after_each_touch_down(cfg, walk):
    """Each foot's share of its force (WalkPlan.load) is 0 in the air, 1 on the ground but in
    four-leg support: nothing at a lift-off and at a touch-down, a quintic ramp of
    ``load_transfer_s`` (or the whole support, if shorter) in between, continuous but where a
    swing follows a swing; inside a pair the two shares sum to 1. Without the transfer
    (load_transfer_s 0), 1 on the ground throughout."""
    p_WF, p_WB = standing(cfg)
    goal, ground = PLANS[walk]
    hm = None if ground is None else ground()
    plan = plan_to_goal(p_WF, p_WB, 0.0, goal, dataclasses.replace(cfg, load_transfer_s=0.0), SPEED, hm)
    for t in np.linspace(0.0, plan.duration, 200):
        assert np.all(plan.load(t)[plan.sample(t).stance] == 1.0)
    cfg = dataclasses.replace(cfg, load_transfer_s=LOAD_TRANSFER_S)
    plan = plan_to_goal(p_WF, p_WB, 0.0, goal, cfg, SPEED, hm)
    phases = plan.cog.phases
    swings = [ph for ph in phases if ph.swing_leg >= 0]
    eps = 1e-9
    supports = []  # (start, end, landed leg, lifting leg) of each four-leg support between swings
    for a, b in zip(swings[:-1], swings[1:], strict=True):
        assert plan.load(a.t1 - eps)[a.swing_leg] == 0.0 and plan.load(b.t0 + eps)[b.swing_leg] == 0.0
        if b.t0 > a.t1:
            supports.append((a.t1, b.t0, a.swing_leg, b.swing_leg))
    assert supports
    ramp = min(cfg.load_transfer_s, min(t1 - t0 for t0, t1, _, _ in supports))
    for t0, t1, landed, lifting in supports:
        assert plan.load(t0 + eps)[landed] < 1e-6 and plan.load(t1 - eps)[lifting] < 1e-6
        ts = np.linspace(t0, t1, max(3, int((t1 - t0) / 1e-3) + 1))
        loads = np.array([plan.load(t) for t in ts])
        assert loads.min() >= 0.0 and loads.max() <= 1.0
        # Quintic ramps: a slope of at most 15/8 per ramp time (1e-3 s samples, rounding).
        assert np.abs(np.diff(loads, axis=0)).max() <= 1.875 * (ts[1] - ts[0]) / ramp + 1e-9
        mid = loads[len(ts) // 2]
        assert mid[landed] + mid[lifting] >= 1.0 - 1e-9  # never less than one foot's share handed on
        others = [i for i in range(robot.NUM_LEGS) if i not in (landed, lifting)]
        assert np.all(loads[:, others] == 1.0)
    for ph in swings:
        expected = np.ones(robot.NUM_LEGS)
        expected[ph.swing_leg] = 0.0
        np.testing.assert_array_equal(plan.load(0.5 * (ph.t0 + ph.t1)), expected)


def test_starts_and_ends_at_rest(plan):
    for t in (0.0, plan.duration):
        ref = plan.sample(t)
        assert ref.stance.all() and ref.phase == "four_leg" and ref.swing_leg == -1
        np.testing.assert_allclose(ref.v_WB_W, 0.0, atol=1e-12)
        np.testing.assert_allclose(ref.qd_d, 0.0, atol=1e-9)
    assert plan.duration > 0


def test_ends_on_the_goal(plan):
    """The final square stance is the goal's nominal stance (the trunk on the goal)."""
    goal = next(g for g, _ in PLANS.values() if np.allclose(plan.step_plan.poses[-1], g, atol=1e-3))
    ref = plan.sample(plan.duration)
    np.testing.assert_allclose(ref.p_WB[:2], goal[:2], atol=1e-9 + 1e-3)
    assert math.atan2(ref.R_WB[1, 0], ref.R_WB[0, 0]) == pytest.approx(goal[2], abs=1e-3)


# A replan joins its predecessor up to rounding of the spline evaluation (q [rad],
# qd [rad/s], qdd [rad/s^2]): the new COG spline starts from the old one's state and
# the stance is the old reference's.
JOIN_TOL = (1e-9, 1e-7, 1e-4)


@pytest.mark.parametrize("lift_off", [0, 1, 4, 5])
def test_a_replan_at_a_lift_off_joins_the_reference_c2(cfg, lift_off):
    old = course(cfg, 1.0)
    swings = [ph for ph in old.cog.phases if ph.swing_leg >= 0]
    ph = swings[lift_off]  # hind (even) and front (odd) lift-offs
    t = ph.t0  # a daemon replans at the lift-off instant (lddaemon.daemon.walking)
    a = old.sample(t)
    goal = Target((1.0, 0.0, 0.0))
    new = plan_walk(a.p_WF, old.cog_state(t), ph.swing_leg, lambda _j: goal, cfg, SPEED, max_pairs=3)
    b = new.sample(0.0)
    jumps = [np.abs(b.q_d - a.q_d).max(), np.abs(b.qd_d - a.qd_d).max(), np.abs(b.qdd_d - a.qdd_d).max()]
    print(f"lift-off {lift_off} ({ph.name}): joint jumps (q, qd, qdd) {jumps}")
    assert np.all(np.array(jumps) <= JOIN_TOL)
    assert new.phase_at(0.0).swing_leg in (ph.swing_leg, -1)  # the same leg lifts (or waits)


def test_a_half_turn_has_a_quaternion(cfg, model):
    """Shepperd's method: the generalized reference of a trunk turned 180 deg."""
    p_WF, p_WB = standing(cfg)
    walk = plan_to_goal(p_WF, p_WB, 0.0, (0.0, 0.0, math.pi), cfg, SPEED)
    ref = walk.sample(walk.duration)
    q, _, _ = generalized_reference(ref, model.ordering)
    x, y, z, w = q[3:7]
    assert abs(z) == pytest.approx(1.0, abs=1e-6) and abs(w) < 1e-3




def test_early_touch_down_raises_that_foot_until_its_next_lift_off(cfg):
    walk = course(cfg, 0.5)  # a fresh plan: touch_down_early changes it
    ph = next(ph for ph in walk.cog.phases if ph.swing_leg >= 0)
    leg, t = ph.swing_leg, ph.t0 + 0.8 * (ph.t1 - ph.t0)  # lowering
    z = walk.sample(t).p_WF[leg][2] + 0.02  # the foot met something 2 cm above its path
    contact = np.zeros(robot.NUM_LEGS, dtype=bool)
    contact[leg] = True
    feet = walk.sample(t).p_WF.copy()
    feet[leg, 2] = z
    assert walk.touch_down_early(t, contact, feet)
    # Lowering stops at the contact, the stance that follows keeps the foot there,
    # and its next swing starts from it.
    assert walk.sample(ph.t1).p_WF[leg][2] == pytest.approx(z)
    nxt = next(p for p in walk.cog.phases if p.swing_leg == leg and p.t0 > ph.t1)
    assert walk.sample(0.5 * (ph.t1 + nxt.t0)).p_WF[leg][2] == pytest.approx(z)
    assert walk.sample(nxt.t0).p_WF[leg][2] == pytest.approx(z)
    # No contact, or a foot on its planned height: nothing changes.
    assert not walk.touch_down_early(t, np.zeros(robot.NUM_LEGS, dtype=bool), feet)


def test_the_swing_aim_takes_the_estimate_onto_the_reference_within_its_bound():
    from lddaemon.planning.references import swing_aim

    ref, est, p1 = (0.2, 0.0, 0.1), (0.198, 0.001, 0.1 + math.radians(0.2)), np.array([0.3, 0.1])
    A, b = swing_aim(ref, est, p1, 0.005)  # a small offset: the full rigid map
    assert np.allclose(A @ np.array(est[:2]) + b, ref[:2], atol=1e-12)
    d = math.radians(-0.2)
    assert np.allclose(A, [[math.cos(d), -math.sin(d)], [math.sin(d), math.cos(d)]], atol=1e-12)
    # Far off: the angle and the offset scaled down together, so that p1 moves by the bound to
    # first order (the rotation's second-order term makes it a little less: 4.94 mm here).
    far = (0.15, 0.04, 0.1 - math.radians(10.0))
    A, b = swing_aim(ref, far, p1, 0.005)
    assert 0.0045 <= float(np.hypot(*(A @ p1 + b - p1))) <= 0.005
    # the estimate's yaw wraps at +-pi, the reference's does not
    A, _ = swing_aim((0.0, 0.0, 2 * math.pi + 0.01), (0.0, 0.0, 0.0), p1, 1.0)
    assert A[1, 0] == pytest.approx(math.sin(0.01))


def test_a_stance_foot_that_sank_is_followed_down_step_by_step_to_the_ground(cfg):
    from lddaemon.planning.references import SETTLE_MIN_M, SETTLE_STEP_M

    walk = course(cfg, 0.5)
    ph = next(ph for ph in walk.cog.phases if ph.swing_leg >= 0)
    leg, t_low = ph.swing_leg, ph.t0 + 0.8 * (ph.t1 - ph.t0)
    contact = np.ones(robot.NUM_LEGS, dtype=bool)
    feet = walk.sample(t_low).p_WF.copy()
    z_floor = feet[leg, 2]
    feet[leg, 2] += 0.03  # touched down early on something 3 cm up ...
    assert walk.touch_down_early(t_low, contact, feet)
    nxt = next(p for p in walk.cog.phases if p.swing_leg == leg and p.t0 > ph.t1)
    t = 0.5 * (ph.t1 + nxt.t0)  # ... and, standing on it, slid off onto the floor
    feet = walk.sample(t).p_WF.copy()
    assert feet[leg, 2] == pytest.approx(z_floor + 0.03)
    feet[leg, 2] = z_floor
    assert not walk.settle(t, np.zeros(robot.NUM_LEGS, dtype=bool), feet)  # no contact: nothing
    assert walk.settle(t, contact, feet)
    assert walk.sample(t).p_WF[leg][2] == pytest.approx(z_floor + 0.03 - SETTLE_STEP_M)  # one step
    for _ in range(round(0.03 / SETTLE_STEP_M)):
        walk.settle(t, contact, feet)
    # Followed to within SETTLE_MIN_M of where it stands, for the rest of its stance and
    # the start of its next swing; the other feet as planned.
    z = walk.sample(t).p_WF[leg][2]
    assert z_floor <= z <= z_floor + SETTLE_MIN_M
    assert walk.sample(nxt.t0).p_WF[leg][2] == pytest.approx(z)
    assert not walk.settle(t, contact, feet)
    # Never below the height map's ground: a map 1 cm above the floor it slid onto stops it there.
    walk = course(cfg, 0.5)
    walk.touch_down_early(t_low, contact, np.where(np.arange(4)[:, None] == leg, feet + [0, 0, 0.03], feet))
    walk.heightmap = HeightMap.flat(z_floor + 0.01 - robot.FOOT_RADIUS, center=(0.25, 0.0), size=2.0)
    for _ in range(round(0.03 / SETTLE_STEP_M) + 2):
        walk.settle(t, contact, feet)
    assert walk.sample(t).p_WF[leg][2] == pytest.approx(z_floor + 0.01)


def test_a_new_plan_starts_from_the_heights_its_predecessor_moved_the_feet_to(cfg):
    walk = course(cfg, 0.5)
    feet = walk.steps.stances[0].copy()
    moved = feet.copy()
    moved[1, 2] -= 0.02  # FR settled 2 cm lower (slid off an edge)
    moved[2, 2] += 0.0365  # HL touched down early on a block 3.65 cm up
    walk.join_heights(moved)
    assert walk.steps.stances[0][1, 2] == pytest.approx(feet[1, 2] - 0.02)
    assert walk.steps.stances[0][2, 2] == pytest.approx(feet[2, 2] + 0.0365)
    assert np.array_equal(walk.steps.stances[0][[0, 3]], feet[[0, 3]])
    # HL stands there until its next lift-off, and its next swing starts from there.
    k = int(np.flatnonzero(walk.steps.legs == 2)[0])
    assert np.all(walk.steps.stances[:k + 1, 2, 2] == pytest.approx(feet[2, 2] + 0.0365))
    assert walk.swing(k).p0[2] == pytest.approx(feet[2, 2] + 0.0365)


def test_a_stance_foot_moved_where_it_was_measured_gets_there_c2_and_the_next_plan_goes_on(cfg):
    """``stand_at`` (the daemon's stance legs following the real feet): the foot's
    reference moves to the new xy over STAND_BLEND_S with continuous position, velocity and
    acceleration, q_d, qd_d, qdd_d differentiable through it; ``feet_at`` gives where it
    goes (a replanning's stance); a plan that replaces it mid-blend goes on with the blend."""
    from lddaemon.planning.references import STAND_BLEND_S

    old = course(cfg, 1.0)
    swings = [ph for ph in old.cog.phases if ph.swing_leg >= 0]
    ph = swings[2]
    t = ph.t0 - 0.05  # four-leg support before the third lift-off
    leg = next(lg for lg in range(robot.NUM_LEGS) if lg != ph.swing_leg)
    before = old.sample(t)
    xy = before.p_WF[leg, :2] + np.array([0.004, -0.003])
    old.stand_at(leg, t, xy)
    at = old.sample(t)
    for k in range(3):  # tolerance: the smoothstep's value and slopes at 0, exactly 0
        np.testing.assert_allclose([at.q_d, at.qd_d, at.qdd_d][k], [before.q_d, before.qd_d, before.qdd_d][k],
                                   atol=1e-12)
    np.testing.assert_allclose(old.feet_at(t)[leg, :2], xy, atol=0.0)
    for s in np.linspace(t + 0.01, t + STAND_BLEND_S - 0.01, 7):  # finite differences, FD_* tolerances
        a, b, c = old.sample(s - FD_H), old.sample(s + FD_H), old.sample(s)
        np.testing.assert_allclose((b.q_d - a.q_d) / (2 * FD_H), c.qd_d, atol=FD_TOL_QD)
        np.testing.assert_allclose((b.qd_d - a.qd_d) / (2 * FD_H), c.qdd_d, atol=FD_TOL_QDD)
    t_join = ph.t0  # the replanning's lift-off, 50 ms into the 200 ms blend
    a = old.sample(t_join)
    goal = Target((1.0, 0.0, 0.0))
    new = plan_walk(old.feet_at(t_join), old.cog_state(t_join), ph.swing_leg, lambda _j: goal, cfg, SPEED,
                    max_pairs=3)
    new.join(old, t_join)
    b = new.sample(0.0)
    jumps = [np.abs(b.q_d - a.q_d).max(), np.abs(b.qd_d - a.qd_d).max(), np.abs(b.qdd_d - a.qdd_d).max()]
    assert np.all(np.array(jumps) <= JOIN_TOL), jumps
    np.testing.assert_allclose(new.sample(STAND_BLEND_S).p_WF[leg, :2], xy, atol=1e-12)


@pytest.mark.parametrize("step_x", [0.27, 0.33, 0.39])
def test_a_hind_foothold_is_placed_so_that_its_knee_clears_a_step_up_at_lift_off(cfg, monkeypatch, step_x):
    """A 5 cm step up across the path (2 cm cells, as the scenarios' maps): the foothold
    search alone, checking reach and the shank at the pair poses, puts a hind foot where,
    at its next lift-off as the COG plan moves the trunk, its knee meets the step's face
    (the blocks board's first row); plan_walk's second try moves that foothold so that
    it clears (a hind foot 2 cm further back, or the next one elsewhere as the trunk then
    moves)."""
    hm = terrain(lambda xs: np.where(xs >= step_x, 0.05, 0.0), resolution=0.02)
    p_WF, p_WB = standing(cfg)
    monkeypatch.setattr(references, "LIFT_OFF_TRIES", 1)
    first = plan_to_goal(p_WF, p_WB, 0.0, (0.5, 0.0, 0.0), cfg, SPEED, hm)
    conflicts = references.lift_off_conflicts(first, hm, cfg)
    assert conflicts and all(not robot.IS_FRONT[first.steps.legs[k]] for k in conflicts)
    monkeypatch.undo()
    plan = plan_to_goal(p_WF, p_WB, 0.0, (0.5, 0.0, 0.0), cfg, SPEED, hm)
    assert references.lift_off_conflicts(plan, hm, cfg) == {}
    moved = [k for k in conflicts if np.any(plan.steps.stances[k + 1] != first.steps.stances[k + 1])]
    assert moved  # a foot that would have met the face stands elsewhere


# Sampled peaks against swing_max_accel: the split of a pair lies on the 1 ms grid of its
# feasibility scan, so a swing may be up to 0.5 ms shorter than its minimum (under 1 %).
SWING_ACCEL_TOL = 0.02
SWING_MAX_ACCEL = 70.0  # [m/s^2] the bound measured (docs/planning.md, "Swing time")


@pytest.mark.parametrize("bound", [SWING_MAX_ACCEL, 0.0])
def test_a_swing_gets_the_time_its_path_needs(cfg, bound):
    """With ``swing_max_accel`` set (70 m/s^2, measured; off in config/planner.yaml): on flat
    ground at the configured speed every swing keeps ``swing_min_duration`` (the bound does
    not bind on the nominal crawl); over a 6 cm step up the swings that climb it lift higher
    and get longer, and no swing of either plan accelerates the foot by more than the bound
    along an axis (sampled). Off (0), every swing's least time is ``swing_min_duration`` and
    the climbing swings exceed 70 m/s^2 (the paper's timing)."""
    cfg = dataclasses.replace(cfg, swing_max_accel=bound)
    p_WF, p_WB = standing(cfg)
    flat = plan_to_goal(p_WF, p_WB, 0.0, (0.5, 0.0, 0.0), cfg, SPEED, terrain(lambda xs: 0.0 * xs))
    np.testing.assert_array_equal(swing_min_durations(flat.steps, cfg, flat.heightmap),
                                  cfg.swing_min_duration)
    hm = terrain(lambda xs: np.where(xs >= 0.3, 0.06, 0.0), resolution=0.02)
    step = plan_to_goal(p_WF, p_WB, 0.0, (0.5, 0.0, 0.0), cfg, SPEED, hm)
    need = swing_min_durations(step.steps, cfg, hm)
    peaks = []
    for plan in (flat, step):
        for ph in plan.cog.phases:
            if ph.swing_leg >= 0:
                sw = plan.swing(ph.step)
                peaks.append(np.abs(np.array([sw(t)[2] for t in np.linspace(ph.t0, ph.t1, 2001)])).max())
    if bound > 0.0:
        assert need.max() > 1.2 * cfg.swing_min_duration
        assert max(peaks) <= bound * (1 + SWING_ACCEL_TOL)
    else:
        np.testing.assert_array_equal(need, cfg.swing_min_duration)
        assert max(peaks) > 2.0 * SWING_MAX_ACCEL
