"""Where the crawl steps: toward a goal in the heading frame, within the step limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lddaemon.core import robot
from lddaemon.planning.gait import (
    Target,
    nominal_stance_W,
    plan_steps,
    pose_error,
    side_pose,
    step_toward,
    wrap_angle,
)
from lddaemon.planning.references import stance_drift
from lddaemon.planning.terrain import HeightMap

from .conftest import standing

# Poses and feet come out of a few trigonometric operations: rounding only [m], [rad].
GEOM_TOL = 1e-9
GOALS = [(2.0, 0.0, 0.0), (1.0, 1.0, math.pi / 2), (0.0, 0.0, math.pi), (1.0, -0.5, -math.pi / 4),
         (-0.3, 0.2, 0.5)]


def steps_to(cfg, goal, heightmap=None):
    p_WF, _ = standing(cfg)
    return plan_steps(p_WF, robot.CRAWL_SWING_ORDER[0], lambda _j: Target(goal), cfg, heightmap)


def test_side_pose_is_the_pose_of_its_nominal_stance(cfg):
    pose = np.array([0.3, -0.2, 0.7])
    feet = np.zeros((robot.NUM_LEGS, 3))
    feet[:, :2] = nominal_stance_W(pose, cfg)
    for side in (+1.0, -1.0):
        np.testing.assert_allclose(side_pose(feet, side, cfg), pose, atol=GEOM_TOL)
        np.testing.assert_allclose(side_pose(feet, side, cfg, yaw=pose[2]), pose, atol=GEOM_TOL)


def test_a_far_goal_is_faced_and_walked_to_forward(cfg):
    pose = np.zeros(3)
    beside = step_toward(pose, Target((0.0, 1.0, 0.0)), cfg)  # 90 deg to the left
    assert beside[2] == pytest.approx(math.radians(cfg.turn_step_deg) / 2)  # turns first ...
    assert np.hypot(*beside[:2]) < 0.1 * cfg.step_length  # ... hardly translating
    ahead = step_toward(pose, Target((1.0, 0.05, 0.0)), cfg)  # ahead, a little to the side
    e_B = np.array([math.cos(-pose[2]), math.sin(-pose[2])])
    # a half step, shortened by the cosine of the 3 deg still to turn
    assert float(ahead[:2] @ e_B) == pytest.approx(0.5 * cfg.step_length * math.cos(math.atan2(0.05, 1.0)))
    # no side step: the heading takes the offset out (a side step here straddled a board's edge)
    assert abs(ahead[1]) < 0.5 * cfg.step_length * abs(math.sin(ahead[2])) + GEOM_TOL


def test_a_near_goal_is_stepped_onto(cfg):
    goal = (0.02, -0.015, 0.05)
    np.testing.assert_allclose(step_toward(np.zeros(3), Target(goal), cfg), goal, atol=GEOM_TOL)


@pytest.mark.parametrize("goal", GOALS)
def test_a_walk_ends_square_on_its_goal_within_the_step_limits(cfg, goal):
    sp = steps_to(cfg, goal)
    assert sp.at_target and not sp.blocked
    final = sp.steps.stances[-1]
    np.testing.assert_allclose(final[:, :2], nominal_stance_W(goal, cfg), atol=2e-3)  # POSE_REACHED
    poses = np.vstack([np.zeros(3), sp.poses])
    for a, b in zip(poses[:-1], poses[1:], strict=True):
        d, yaw = pose_error(a, b)
        assert d <= 0.5 * math.hypot(cfg.step_length, cfg.lateral_step_length) + GEOM_TOL
        assert yaw <= 0.5 * math.radians(cfg.turn_step_deg) + GEOM_TOL
    order = list(robot.CRAWL_SWING_ORDER)
    assert list(sp.steps.legs) == (order * len(sp.steps.legs))[: len(sp.steps.legs)]


def test_a_missing_foothold_shortens_the_walk_and_says_why(cfg):
    """A trench 0.4 m wide and 0.5 m deep from x = 0.35 m: nothing to step on, no loop."""
    hm = HeightMap.flat(0.0, center=(0.5, 0.0), size=2.0, resolution=0.01)
    h = hm.heights.copy()
    xs = hm.origin[0] + np.arange(h.shape[1]) * hm.resolution
    h[:, (xs > 0.35) & (xs < 0.75)] = -0.5
    sp = steps_to(cfg, (1.5, 0.0, 0.0), HeightMap(hm.origin, hm.resolution, h))
    assert sp.blocked and "no foothold" in sp.blocked
    assert not sp.at_target
    final = sp.steps.stances[-1]
    assert np.all(final[:, 0] < 0.35)  # every foot stays before the trench
    assert np.all(np.abs(final[:, 2] - robot.FOOT_RADIUS) < 1e-9)


def test_stance_drift_recovers_a_rigid_motion(cfg):
    ref, _ = standing(cfg)
    theta, t = 0.07, np.array([0.03, -0.02])
    R = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    meas = ref.copy()
    meas[:, :2] = ref[:, :2] @ R.T + t
    c_m, c_r, th = stance_drift(ref, meas)
    assert th == pytest.approx(theta, abs=GEOM_TOL)
    np.testing.assert_allclose(c_m + (ref[:, :2] - c_r) @ R.T, meas[:, :2], atol=GEOM_TOL)
    # A height map seen through the drift looks up the ground where the measured feet are.
    hm = HeightMap(np.array([-1.0, -1.0]), 0.01, np.random.default_rng(0).uniform(0, 0.02, (201, 201)))
    seen = hm.seen_through((c_m, c_r, th))
    np.testing.assert_allclose(seen.height_at(ref[:, :2]), hm.height_at(meas[:, :2]), atol=GEOM_TOL)


def test_wrap_angle():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-math.pi) == pytest.approx(-math.pi)
