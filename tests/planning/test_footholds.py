"""Crawl step sequence and foothold selection."""

from __future__ import annotations

import numpy as np
import pytest

from lddaemon.core import robot
from lddaemon.model.leg_ik import leg_ik, shank_top_fk
from lddaemon.planning.footholds import (
    LIFT_OFF_AHEAD_M,
    LIFT_OFF_CHECK_DZ,
    NoFootholdError,
    leg_fits,
    lift_off_fits,
    select_foothold,
)
from lddaemon.planning.terrain import HeightMap

from .conftest import standing, steps_to, terrain


def test_sequence_order_steps_and_final_square(cfg):
    p_WF, p_WB = standing(cfg)
    seq = steps_to(cfg, p_WF, (0.4, 0.0, 0.0))
    order = list(robot.CRAWL_SWING_ORDER)
    assert list(seq.legs) == (order * seq.num_steps)[: seq.num_steps]
    steps = np.array([seq.stances[k + 1][leg] - seq.stances[k][leg] for k, leg in enumerate(seq.legs)])
    assert np.all(steps[:, 0] <= cfg.step_length + 1e-12) and np.all(steps[:, 0] > 0)
    np.testing.assert_allclose(steps[:, 1:], 0.0, atol=1e-15)
    np.testing.assert_allclose(seq.stances[-1], p_WF + [0.4, 0, 0], atol=1e-12)


def test_foothold_avoids_an_edge_and_rejects_unreachable(cfg):
    hm = HeightMap.flat(0.0, size=0.6, resolution=0.005)
    h = hm.heights.copy()
    xs = hm.origin[0] + np.arange(h.shape[1]) * hm.resolution
    h[:, xs > 0.10] = 0.03  # a 3 cm step edge at x = 0.10
    hm = HeightMap(hm.origin, hm.resolution, h)
    nominal = np.array([0.10, 0.075])
    p = select_foothold(robot.FL, nominal, hm, [(0.0, 0.0, 0.0)], cfg.trunk_height, cfg)
    assert abs(p[0] - 0.10) > cfg.foot_patch_radius - 1e-9  # off the edge
    assert np.linalg.norm(p[:2] - nominal) <= cfg.foothold_search_radius + 1e-12
    with pytest.raises(NoFootholdError):  # 0.3 m away from the trunk: out of reach
        select_foothold(robot.FL, np.array([0.40, 0.075]), HeightMap.flat(size=1.0), [(0.0, 0.0, 0.0)],
                        cfg.trunk_height, cfg)


def test_walk_on_a_height_map_reaches_the_goal(cfg):
    rng = np.random.default_rng(1)
    hm = HeightMap.flat(0.0, center=(0.3, 0.0), size=1.0, resolution=0.01)
    hm = HeightMap(hm.origin, hm.resolution, rng.uniform(0.0, 0.004, hm.heights.shape))
    p_WF, p_WB = standing(cfg)
    seq = steps_to(cfg, p_WF, (0.24, 0.0, 0.0), hm)
    final = seq.stances[-1]
    assert np.all(np.linalg.norm(final[:, :2] - (p_WF[:, :2] + [0.24, 0]), axis=1)
                  <= cfg.foothold_search_radius)
    np.testing.assert_allclose(final[:, 2], hm.height_at(final[:, :2]) + robot.FOOT_RADIUS, atol=1e-12)


def shank_height_above_ground(leg, p, trunk, hm) -> float:
    """Least height [m] of the shank capsule's surface (its axis, 50 points) above the
    ground, the leg placed by IK from a level trunk at ``trunk`` (x, y, z, yaw = 0)."""
    q = leg_ik(leg, p - np.asarray(trunk))
    k = shank_top_fk(leg, q) + trunk
    pts = p + np.outer(np.linspace(0.2, 1.0, 50), k - p)
    return float(np.min(pts[:, 2] - robot.SHANK_RADIUS - hm.height_at(pts[:, :2])))


def test_a_hind_foot_keeps_its_shank_off_the_face_of_a_step_up(cfg):
    """The hind knee points forward: a foot 2 cm before a 5 cm step would rest its shank
    on the edge (its foot patch is flat: the edge measure alone accepts it)."""
    hm = terrain(lambda xs: np.where(xs >= 0.45, 0.05, 0.0))
    nominal, trunk_xy = np.array([0.43, 0.075]), (0.53, 0.0, 0.0)
    trunk = np.array([0.53, 0.0, robot.FOOT_RADIUS + cfg.trunk_height])
    assert shank_height_above_ground(robot.HL, np.array([0.43, 0.075, robot.FOOT_RADIUS]), trunk, hm) < 0.0
    p = select_foothold(robot.HL, nominal, hm, [trunk_xy], cfg.trunk_height, cfg)
    trunk[2] = p[2] + cfg.trunk_height
    clear = shank_height_above_ground(robot.HL, p, trunk, hm)
    print(f"foothold x = {p[0]:.3f} m, z = {p[2]:.3f} m; lower leg {1e3 * clear:.1f} mm above the ground")
    # The planner samples the shank at 4 points against a 5 mm clearance; 50 points here
    # see at most the ground between them, on a 5 mm grid.
    assert clear >= 0.0


def test_a_foothold_in_a_gap_moves_along_the_heading(cfg):
    """A nominal foothold in the middle of a 15 cm gap, 20 cm deep (out of reach with the
    other feet on the platform): the candidates of the search band ahead or behind,
    beyond the search radius, find ground."""
    hm = terrain(lambda xs: np.where((xs > 0.35) & (xs < 0.50), -0.2, 0.0))
    nominal = np.array([0.425, 0.075])
    others = np.delete(standing(cfg, 0.33)[0], robot.FL, axis=0)
    p = select_foothold(robot.FL, nominal, hm, [(0.33, 0.0, 0.0)], cfg.trunk_height, cfg, others)
    assert p[0] <= 0.35 - cfg.foot_patch_radius + 1e-9 or p[0] >= 0.50 + cfg.foot_patch_radius - 1e-9
    assert p[2] == pytest.approx(robot.FOOT_RADIUS)
    assert abs(p[1] - nominal[1]) <= cfg.foothold_search_radius + 1e-12
    assert abs(p[0] - nominal[0]) <= cfg.foothold_search_along + 1e-12


@pytest.mark.parametrize("width", [0.05, 0.07])
def test_a_front_foot_steps_over_a_narrow_gap_with_the_trunk_as_planned(cfg, width):
    """A front foot whose nominal foothold lies in a 5 or 7 cm gap (20 cm deep) finds
    ground beyond it, reached from the trunk the COG plan gives the stance with that
    foothold (level). Tilted as over the nominal foothold, in the pit, every candidate
    failed the reach or shank check (every seed of the `gap` scenario at 5 cm blocked); at
    7 cm the cheapest candidate was the pit's flat floor. The scenarios' 2 cm cells."""
    hm = terrain(lambda xs: np.where((xs > 0.35) & (xs < 0.35 + width), -0.2, 0.0), resolution=0.02)
    p_WF, _ = standing(cfg, 0.24)
    p_WF[robot.FL, 0] = 0.31  # close to the near edge: ground before it advances it too little
    nominal = np.array([0.39, 0.075])
    others = np.delete(p_WF, robot.FL, axis=0)
    trunk = [(0.24, 0.0, 0.0), (0.26, 0.0, 0.0), (0.28, 0.0, 0.0)]  # lift-off, middle, next pair
    p = select_foothold(robot.FL, nominal, hm, trunk, cfg.trunk_height, cfg, others, p_WF[robot.FL])
    assert p[0] >= 0.35 + width + cfg.foot_patch_radius - 1e-9  # beyond the gap, off its edge
    assert p[2] == pytest.approx(robot.FOOT_RADIUS)


def test_the_footprint_check_sees_a_face_within_the_capsule_radius_of_its_axis(cfg):
    """On the scenarios' 2 cm cells, a hind shank's top 6 mm behind a grid node, a block
    from the next node on (its face between the two, as on the blocks board): the ceiling
    under the axis has no block corner; the capsule's 1.2 cm radius reaches into the
    block's cell (the hind knee on the board's first row)."""
    foot_B = np.array([-0.5 * cfg.stance_length, 0.075, -cfg.trunk_height])
    top_B = shank_top_fk(robot.HL, leg_ik(robot.HL, foot_B))
    resolution, node = 0.02, 0.30  # a grid node (the map's nodes: 2 cm apart from -0.2)
    trunk = np.array([node - 0.006 - top_B[0], 0.0, robot.FOOT_RADIUS + cfg.trunk_height])
    p, top = trunk + foot_B, trunk + top_B
    hm = terrain(lambda xs: np.where(xs >= node + resolution - 1e-9, top[2], 0.0), resolution)
    assert hm.ceiling_at(top[:2]) == 0.0 and hm.ceiling_at(top[:2] + (robot.SHANK_RADIUS, 0.0)) > 0.0
    pose = [(*trunk, 0.0, 0.0, 0.0)]
    assert leg_fits(robot.HL, p, pose, hm, cfg.shank_clearance)
    assert not leg_fits(robot.HL, p, pose, hm, cfg.shank_clearance, footprint=True)
    # The block one more cell away: it fits either way.
    far = terrain(lambda xs: np.where(xs >= node + 2 * resolution - 1e-9, top[2], 0.0), resolution)
    assert leg_fits(robot.HL, p, pose, far, cfg.shank_clearance, footprint=True)


def test_a_lifting_hind_foot_moves_its_knee_forward(cfg):
    """lift_off_fits checks the leg as the foot leaves the ground: a hind knee bends further
    and moves forward, by about 1 cm for the 3 cm checked (what touched a block's face on the
    blocks board while the standing leg cleared it)."""
    trunk = np.array([0.20, 0.0, robot.FOOT_RADIUS + cfg.trunk_height])
    p = np.array([0.20 - 0.5 * cfg.stance_length, 0.075, robot.FOOT_RADIUS])
    standing_top = shank_top_fk(robot.HL, leg_ik(robot.HL, p - trunk))
    lifted = p + (0.0, 0.0, LIFT_OFF_CHECK_DZ)
    lifted_top = shank_top_fk(robot.HL, leg_ik(robot.HL, lifted - trunk))
    sweep = lifted_top[0] - standing_top[0]
    print(f"shank top moves {1e3 * sweep:.1f} mm forward as the foot lifts {1e3 * LIFT_OFF_CHECK_DZ:.0f} mm")
    assert 0.005 < sweep < 0.02
    # A face just beyond the standing knee's reach: standing fits, lifting does not.
    # (one 2 mm cell of margin: the ceiling of the cell the capsule's front reaches)
    edge = trunk[0] + standing_top[0] + robot.SHANK_RADIUS + 0.004
    hm = terrain(lambda xs: np.where(xs >= edge, 0.10, 0.0), resolution=0.002)
    pose = (*trunk, 0.0, 0.0, 0.0)
    pose_back = (trunk[0] - LIFT_OFF_AHEAD_M, *trunk[1:], 0.0, 0.0, 0.0)  # lift_off_fits moves it ahead
    assert leg_fits(robot.HL, p, [pose], hm, cfg.shank_clearance, footprint=True)
    assert not lift_off_fits(robot.HL, p, [pose_back], hm, cfg)
    assert lift_off_fits(robot.HL, p - (0.03, 0.0, 0.0), [pose_back], hm, cfg)  # 3 cm further back
