"""Failure causes (lddaemon/harness/failures.py): where a contact is on a feature, from a real
MuJoCo world, and the cause a sequence of contact changes gives."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lddaemon.core import config, robot
from lddaemon.core.robot import RobotConfig
from lddaemon.harness.failures import ContactEvent, ContactLog, classify
from sim_robot.scenarios import load_scenario
from sim_robot.sim import SimRobot
from sim_robot.sim_config import SimConfig

FL = robot.LEGS.index("FL")
# box_3cm's board: x 0.30-0.40 m, 3 cm high.
BOARD_X0, BOARD_X1, BOARD_TOP = 0.30, 0.40, 0.03
SINK = 0.001  # [m] the foot sphere pressed into the board: a contact, whatever the margin


def _foot_at(sim: SimRobot, p_W) -> None:
    """Move the whole robot (its free joint) so that FL's foot centre is at ``p_W`` (other
    parts may touch the floor: floor contacts are not features' and are not logged)."""
    mujoco.mj_forward(sim.model, sim.data)
    sim.data.qpos[0:3] += np.asarray(p_W) - sim.data.xpos[sim.foot_body[FL]]
    mujoco.mj_forward(sim.model, sim.data)


@pytest.fixture
def sim() -> SimRobot:
    return SimRobot(config.load(SimConfig, "sim"), config.load(RobotConfig, "robot"),
                    load_scenario("box_3cm"))


def _fl_events(log: ContactLog):
    return [e for e in log.events if e.part == "foot" and e.leg == FL]


@pytest.mark.parametrize(("where", "p_W"), [
    ("top", (0.35, 0.0, BOARD_TOP + robot.FOOT_RADIUS - SINK)),
    ("edge", (BOARD_X0 + 0.3 * robot.FOOT_RADIUS, 0.0, BOARD_TOP + robot.FOOT_RADIUS - SINK)),
    ("face", (BOARD_X0 - robot.FOOT_RADIUS + SINK, 0.0, 0.5 * BOARD_TOP)),
])
def test_where_a_foot_touches_the_board(sim, where, p_W):
    log = ContactLog()
    _foot_at(sim, p_W)
    log.sample(sim)
    (e,) = _fl_events(log)
    assert e.on and e.where == where and e.feature == "terrain_obstacle" and not e.perceived


def test_a_foot_leaving_the_board_downwards_is_recorded_with_its_speed(sim):
    log = ContactLog()
    _foot_at(sim, (0.35, 0.0, BOARD_TOP + robot.FOOT_RADIUS - SINK))
    log.sample(sim)
    _foot_at(sim, (0.35, 0.0, BOARD_TOP + robot.FOOT_RADIUS + 0.01))
    sim.data.qvel[2] = -0.3  # the trunk (and the foot with it) moving down at 0.3 m/s
    mujoco.mj_forward(sim.model, sim.data)
    log.sample(sim)
    on, off = _fl_events(log)
    assert on.on and not off.on and off.where == "top"
    assert off.vz == pytest.approx(-0.3, abs=1e-9)  # [m/s] the free joint's rate alone


def ev(t, on, part, where="top", vz=0.0, leg=FL):
    return ContactEvent(t, on, part, leg, "terrain_obstacle", where, vz, False)


@pytest.mark.parametrize(("events", "cause"), [
    ([ev(9.0, True, "foot", "top"), ev(9.2, True, "shank", "face")], "tripped"),
    ([ev(9.0, True, "foot", "face")], "tripped"),
    ([ev(9.0, True, "foot", "top"), ev(9.3, False, "foot", "edge", vz=-0.4)], "slipped off"),
    ([ev(9.0, True, "foot", "edge"), ev(9.3, False, "foot", "edge", vz=0.2)], "landed on edge"),
    ([ev(9.0, True, "foot", "top"), ev(9.3, False, "foot", "top", vz=0.2)], "tipped over after landing"),
    ([ev(2.0, True, "foot", "top")], "fell, no feature touched"),  # long before the window
    ([], "fell before the feature"),
])
def test_the_cause_of_a_fall(events, cause):
    assert classify(events, 10.0, {})["cause"] == cause


@pytest.mark.parametrize(("summary", "cause"), [
    ({"final_faults": "CONTROL_ERROR", "reached": False}, "stopped"),
    ({"final_faults": "", "walk_reason": "blocked: leg FR: no foothold", "reached": False}, "blocked"),
    ({"final_faults": "", "walk_reason": "", "reached": False}, "stalled"),
    ({"final_faults": "", "walk_reason": "", "reached": True}, "none"),
    ({"final_faults": "", "walk_ended": True}, "none"),  # a course, no goal
])
def test_the_cause_without_a_fall(summary, cause):
    assert classify([ev(1.0, True, "shank", "face")], None, summary)["cause"] == cause
