"""Fixtures of the sim_robot tests (LCM URLs: tests/conftest.py)."""

import pytest

from lddaemon.core import config
from lddaemon.core.robot import RobotConfig
from sim_robot.sim_config import SimConfig


@pytest.fixture
def sim_cfg() -> SimConfig:
    return config.load(SimConfig, "sim")


@pytest.fixture
def robot_cfg() -> RobotConfig:
    return config.load(RobotConfig, "robot")
