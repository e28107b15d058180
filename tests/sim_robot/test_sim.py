"""SimRobot in one process (no LCM): model constants, sensors, watchdog, posture hold."""

import mujoco
import numpy as np
import pytest

from lddaemon.core.robot import API_JOINT_NAMES, FOOT_NAMES, FOOT_RADIUS, GRAVITY, TOTAL_MASS
from sim_robot.protocol import state_msg
from sim_robot.scenarios import load_scenario
from sim_robot.servo import pd_hold
from sim_robot.sim import SimRobot, nominal_posture
from sim_robot.world import foot_geom_name

HOLD_K, HOLD_B = 20.0, 0.1  # "high gains" PD posture hold [N m/rad], [N m s/rad]
SETTLE_S = 0.5  # the robot sinks into its PD/contact compliance first
HOLD_S = 10.0
HEIGHT_TOL = 0.005  # [m] issue 4: trunk height within 5 mm for 10 s
WEIGHT_TOL = 0.03  # relative: foot force noise/bias and dynamics at rest
ACC_TOL = 0.3  # [m/s^2] IMU bias + noise + residual motion


def make(sim_cfg, robot_cfg, scenario="flat", seed=0):
    return SimRobot(sim_cfg, robot_cfg, load_scenario(scenario), seed)


def hold(sim, sim_cfg, seconds, on_period=None):
    q0 = nominal_posture(sim_cfg.initial.hip_rx, sim_cfg.initial.hip_ry, sim_cfg.initial.knee_ry)
    for i in range(round(seconds / sim_cfg.host_period)):
        cmd = pd_hold(q0, HOLD_K, HOLD_B)
        cmd.seq = sim.servo.applied_seq + 1
        sim.receive(cmd)
        sim.step(sim_cfg.ticks_per_host_period)
        if on_period:
            on_period(i)


def test_constants_reach_the_model(sim_cfg, robot_cfg):
    sim = make(sim_cfg, robot_cfg)
    m = sim.model
    assert m.opt.timestep <= 1e-3 and m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert abs(m.opt.timestep * sim_cfg.physics.substeps - 1 / 400) < 1e-15
    for leg in range(4):
        g = m.geom(foot_geom_name(leg))
        assert g.size[0] == FOOT_RADIUS and g.bodyid[0] == m.body(FOOT_NAMES[leg]).id
    for i, name in enumerate(API_JOINT_NAMES):
        dof = m.jnt_dofadr[m.joint(name).id]
        assert m.dof_armature[dof] == robot_cfg.per_joint("rotor_inertia")[i]
        assert m.dof_damping[dof] == robot_cfg.per_joint("damping")[i]
        assert m.dof_frictionloss[dof] == robot_cfg.per_joint("friction")[i]
    np.testing.assert_allclose(sum(m.body_mass), TOTAL_MASS, rtol=1e-9)


def test_standing_sensors(sim_cfg, robot_cfg):
    sim = make(sim_cfg, robot_cfg)
    hold(sim, sim_cfg, 1.0)
    st = state_msg(sim, 0, 0, 0, 0, 45.0)
    # Foot force in the lower-leg frame L: rotate to W with the true R_WL and sum.
    R = sim.data.xmat[sim.foot_body].reshape(4, 3, 3)
    f_W = np.einsum("lij,lj->li", R, np.array(st.foot_force))
    np.testing.assert_allclose(f_W.sum(axis=0)[2], TOTAL_MASS * GRAVITY, rtol=WEIGHT_TOL)
    np.testing.assert_allclose(st.imu_acc, [0, 0, GRAVITY], atol=ACC_TOL)
    assert abs(np.linalg.norm(st.imu_quat) - 1) < 1e-12
    np.testing.assert_allclose(st.q, sim.q_true(), atol=sim_cfg.sensors.joints.resolution)
    assert st.status & 1 and not st.status & 2  # CALIBRATED, not FROZEN
    _, contact, fallen = sim.contacts()
    assert contact.all() and not fallen


def test_watchdog_in_sim(sim_cfg, robot_cfg):
    sim = make(sim_cfg, robot_cfg)
    hold(sim, sim_cfg, 0.2)
    t_last = sim.servo.last_command_time
    while not sim.servo.frozen:
        sim.step_tick()
    assert (
        abs((sim.servo.frozen_at - t_last) - sim_cfg.watchdog_timeout)
        <= sim_cfg.servo_period + 1e-12
    )
    z = sim.p_WB()[2]
    sim.step(200)  # 0.5 s frozen: the damped hold keeps the robot up
    assert sim.servo.frozen and abs(sim.p_WB()[2] - z) < 0.03


@pytest.mark.parametrize("scenario", ["flat", "slope"])
def test_posture_hold(sim_cfg, robot_cfg, scenario):
    sim = make(sim_cfg, robot_cfg, scenario)
    z = []
    hold(sim, sim_cfg, SETTLE_S + HOLD_S, lambda i: z.append(sim.p_WB()[2]))
    z = np.array(z[round(SETTLE_S / sim_cfg.host_period) :])
    assert np.max(np.abs(z - z[0])) < HEIGHT_TOL


def test_lying_start_is_limp(sim_cfg, robot_cfg):
    """Before any command every joint is LIMP: the robot sits down."""
    sim = make(sim_cfg, robot_cfg)
    z0 = sim.p_WB()[2]
    sim.step(400)
    assert np.all(sim.servo.tau == 0.0) and sim.p_WB()[2] < z0 - 0.02
