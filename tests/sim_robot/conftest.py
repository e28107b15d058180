import itertools

import pytest

from lddaemon import config
from lddaemon.robot import RobotConfig
from sim_robot.sim_config import SimConfig

_ports = itertools.count(7801)


@pytest.fixture
def sim_cfg() -> SimConfig:
    return config.load(SimConfig, "sim")


@pytest.fixture
def robot_cfg() -> RobotConfig:
    return config.load(RobotConfig, "robot")


@pytest.fixture
def lcm_url() -> str:
    """A udpm URL on a port of its own, so tests never hear each other."""
    return f"udpm://239.255.76.67:{next(_ports)}?ttl=0"
