"""Crawl step sequence and foothold selection."""

from __future__ import annotations

import numpy as np
import pytest

from lddaemon.core import robot
from lddaemon.model.leg_ik import leg_ik, shank_top_fk
from lddaemon.planning.footholds import NoFootholdError, select_foothold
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
