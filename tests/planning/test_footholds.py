"""Crawl step sequence and foothold selection."""

from __future__ import annotations

import numpy as np
import pytest

from lddaemon.core import robot
from lddaemon.planning.footholds import NoFootholdError, select_foothold
from lddaemon.planning.terrain import HeightMap

from .conftest import standing, steps_to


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
