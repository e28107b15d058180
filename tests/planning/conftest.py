"""Shared fixtures for the planning tests: the configured planner and a standing robot."""

from __future__ import annotations

import numpy as np
import pytest

from lddaemon.core import config, robot
from lddaemon.planning import PlannerConfig, standing_stance


@pytest.fixture(scope="session")
def cfg() -> PlannerConfig:
    return config.load(PlannerConfig, "planner")


def standing(cfg: PlannerConfig, x: float = 0.0):
    """(p_WF (4, 3), p_WB (3,)) of the nominal stance on flat ground z = 0."""
    p_WB = np.array([x, 0.0, cfg.trunk_height + robot.FOOT_RADIUS])
    return standing_stance(cfg, p_WB), p_WB
