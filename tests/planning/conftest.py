"""Shared fixtures for the planning tests: the configured planner and a standing robot."""

from __future__ import annotations

import numpy as np
import pytest

from lddaemon.core import config, robot
from lddaemon.planning import PlannerConfig, plan_to_goal, standing_stance
from lddaemon.planning.gait import Target, plan_steps
from lddaemon.planning.terrain import HeightMap

# The configured desired speed (config/daemon.yaml behaviour.speed_mps) [m/s].
SPEED = 0.08
# [s] a load transfer inside each pair (config/planner.yaml load_transfer_s, off there:
# docs/planning.md, "Load transfer"), for the tests of it.
LOAD_TRANSFER_S = 0.04


@pytest.fixture(scope="session")
def cfg() -> PlannerConfig:
    return config.load(PlannerConfig, "planner")


def standing(cfg: PlannerConfig, x: float = 0.0):
    """(p_WF (4, 3), p_WB (3,)) of the nominal stance on flat ground z = 0."""
    p_WB = np.array([x, 0.0, cfg.trunk_height + robot.FOOT_RADIUS])
    return standing_stance(cfg, p_WB), p_WB


def steps_to(cfg: PlannerConfig, p_WF, goal, heightmap=None):
    """The StepSequence of a whole walk from the stance ``p_WF`` to ``goal`` (x, y, yaw)."""
    return plan_steps(p_WF, robot.CRAWL_SWING_ORDER[0], lambda _j: Target(tuple(goal)), cfg, heightmap).steps


def course(cfg: PlannerConfig, distance: float, v: float = SPEED):
    """The WalkPlan of a straight walk of ``distance`` [m] along +x from :func:`standing`."""
    p_WF, p_WB = standing(cfg)
    return plan_to_goal(p_WF, p_WB, 0.0, (distance, 0.0, 0.0), cfg, v)


def terrain(fill, resolution: float = 0.005) -> HeightMap:
    """A 1.2 m square height map centred at x = 0.4 m (5 mm cells unless given) with heights
    ``fill(xs)`` along x."""
    hm = HeightMap.flat(0.0, center=(0.4, 0.0), size=1.2, resolution=resolution)
    xs = hm.origin[0] + np.arange(hm.heights.shape[1]) * hm.resolution
    return HeightMap(hm.origin, hm.resolution, np.tile(fill(xs), (hm.heights.shape[0], 1)))
