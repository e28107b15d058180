"""tools/push.py: one push sent over udpm (inside tools/netns) reaches a simulator."""

from __future__ import annotations

import pytest

from lddaemon.core import config, transport
from lddaemon.core.robot import RobotConfig
from sim_robot.main import SimRunner
from sim_robot.scenarios import load_scenario
from sim_robot.sim_config import SimConfig

from .tool_module import load_tool

push = load_tool("push")


def test_a_push_reaches_the_simulator(udpm_url):
    tp = transport.Transport(udpm_url)
    try:
        runner = SimRunner(config.load(SimConfig, "sim"), config.load(RobotConfig, "robot"),
                           load_scenario("flat"), "lockstep", tp, seed=0)
        assert push.main(["0", "-2", "0", "--duration", "0.1", "--url", udpm_url]) == 0
        for _ in range(20):  # the datagram is on its way through the loopback
            tp.drain(0.05)
            if runner.sim.pushes is not None:
                break
        runner.advance_period()
        assert runner.sim.pushes.started_s == [0.0]
        assert runner.sim.data.xfrc_applied[runner.sim.trunk_id][1] == pytest.approx(-20.0)  # N
    finally:
        tp.close()

