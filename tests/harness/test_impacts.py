"""The unexpected contact's peaks (lddaemon/harness/impacts.py): the simulator's leg force
truth in a real MuJoCo world, and which contact and window a run's summary takes."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lddaemon.core import config, robot, transport
from lddaemon.core.robot import RobotConfig
from lddaemon.daemon.config import load_configs
from lddaemon.harness.failures import ContactEvent
from lddaemon.harness.impacts import WINDOW_S, ImpactLog, impact_summary
from lddaemon.harness.lockstep import lockstep_pair
from sim_robot.scenarios import load_scenario
from sim_robot.sim import SimRobot
from sim_robot.sim_config import SimConfig
from sim_robot.world import foot_geom_name, shank_geom_name

FL = robot.LEGS.index("FL")
WALL_X0 = 0.30  # box_3cm's board near face [m], raised here to a 20 cm wall
SINK = 0.002  # [m] the shank pressed into the wall: a contact with a force


def _contact_force_W(m, d, geoms: set[int]) -> np.ndarray:
    """The terrain's force on ``geoms`` from MuJoCo's contact list (mj_contactForce in each
    contact's frame, rotated to W): an independent sum to cfrc_ext."""
    total, f = np.zeros(3), np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        if (g1 in geoms) == (g2 in geoms):
            continue
        mujoco.mj_contactForce(m, d, i, f)
        f_W = c.frame.reshape(3, 3).T @ f[:3]  # the force on geom 2 (frame rows: normal, tangents)
        total += f_W if g2 in geoms else -f_W
    return total


def test_the_leg_force_is_the_feet_and_shanks_contacts_a_shank_included():
    """The robot pushed into a 20 cm wall: shanks, feet and the trunk touch it. Each leg's
    force is the sum of its foot's and shank's contact forces; with the feet's collisions off
    (the solver may otherwise leave the shank's share at zero: the two are one rigid body)
    FL's force is its shank's, which the foot sensor's force does not see."""
    sim = SimRobot(config.load(SimConfig, "sim"), config.load(RobotConfig, "robot"),
                   load_scenario("box_3cm", {"features.obstacle.height": 0.2}))
    m, d = sim.model, sim.data
    mujoco.mj_forward(m, d)
    g = m.geom(shank_geom_name(FL)).id
    target = np.array([WALL_X0 - float(m.geom_size[g][0]) + SINK, d.geom_xpos[g][1], 0.1])
    d.qpos[0:3] += target - d.geom_xpos[g]  # robot lifted off the floor, FL's shank in the wall
    mujoco.mj_forward(m, d)
    sim.tick += 1  # a new state: the cached constraint forces are stale
    leg = sim.leg_contact_force_W()
    for i in range(robot.NUM_LEGS):
        foot, shank = m.geom(foot_geom_name(i)).id, m.geom(shank_geom_name(i)).id
        # cfrc_ext and the contact list are two sums of the same solver forces.
        np.testing.assert_allclose(leg[i], _contact_force_W(m, d, {foot, shank}), atol=1e-9)
    for i in range(robot.NUM_LEGS):
        foot = m.geom(foot_geom_name(i)).id
        m.geom_contype[foot] = m.geom_conaffinity[foot] = 0
    mujoco.mj_forward(m, d)
    sim.tick += 1
    leg = sim.leg_contact_force_W()
    foot_sensor, _, _ = sim.contacts()
    assert np.linalg.norm(leg[FL]) > 1.0 and leg[FL][0] < 0.0  # [N] the wall pushes the shank back
    np.testing.assert_allclose(leg[FL], _contact_force_W(m, d, {g}), atol=1e-9)
    assert np.all(foot_sensor == 0.0)


def test_standing_the_leg_forces_carry_the_robots_weight():
    """Independent check of the force truth: balancing on flat ground, the terrain's
    vertical forces on the four legs add up to m g (within 5 %: the trunk still sways)."""
    tp = transport.Transport("memq://")
    log = ImpactLog()
    try:
        for _ in lockstep_pair(tp, load_configs("daemon", {"behaviour.auto_walk": False}), "flat",
                               duration_s=5.0, on_tick=log.sample):
            pass
    finally:
        tp.close()
    assert len(log.t) == round(5.0 * 400)  # every servo tick sampled
    assert np.all(np.diff(log.t) > 0)
    weight = robot.TOTAL_MASS * robot.GRAVITY
    last = np.asarray(log.force_N[-40:]).sum(axis=1)  # the last 0.1 s, standing
    np.testing.assert_allclose(last, weight, rtol=0.05)


def _event(t, part="foot", leg=FL, perceived=False, on=True):
    return ContactEvent(t, on, part, leg, "terrain_obstacle", "face", 0.0, perceived)


def _log(n=400, dt=0.0025):
    log = ImpactLog()
    for i in range(n):
        log.t.append(i * dt)
        log.force_N.append(np.full(robot.NUM_LEGS, 1.0))
        log.pitch_rate.append(0.0)
    return log


def test_the_first_unperceived_contact_and_the_peaks_in_its_window():
    log = _log()
    log.force_N[200][FL] = 30.0  # t = 0.5: in the window of a contact at 0.45
    log.force_N[200][2] = 99.0  # another leg: not counted
    log.pitch_rate[210] = -math.radians(40.0)
    log.force_N[399][FL] = 500.0  # t = 0.9975: after the window
    events = [_event(0.2, perceived=True), _event(0.45), _event(0.6, leg=2)]
    s = impact_summary(events, log)
    assert s == {"t_s": 0.45, "part": "foot", "leg": "FL", "where": "face", "peak_force_N": 30.0,
                 "peak_pitch_rate_deg_s": 40.0}
    assert 0.45 + WINDOW_S < 0.9975


def test_the_trunk_takes_the_largest_leg_force_and_no_contact_gives_none():
    log = _log()
    log.force_N[100][3] = 12.0
    assert impact_summary([_event(0.24, part="trunk", leg=-1)], log)["peak_force_N"] == pytest.approx(12.0)
    assert impact_summary([_event(0.24, perceived=True)], log) is None
    assert impact_summary([], log) is None
