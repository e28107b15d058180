"""Eq. 9 end to end: the daemon's mapping, on the wire, through sim_robot's on-board servo.

The daemon computes lambda (eq. 7) and the per-leg force gains
``k_F J^T R_WL`` with desired forces ``R_WL^T lambda``; the command goes
through the real encoder/decoder and the simulator's servo. With the joints
exactly at their set points (PD term zero), the torque the servo adds beyond
the feedforward must be ``k_F J_leg^T (F_m - lambda)`` in W for each stance
leg: measured minus predicted, as robot_command_t documents.
"""

from __future__ import annotations

import ldlcm
import numpy as np

from lddaemon.control.controllers import ControllerConfig, ControllerSpec
from lddaemon.control.whole_body import WholeBodyController, WholeBodyReference
from lddaemon.core import config, protocol, robot
from lddaemon.model.rigid_body import RigidBodyModel
from lddaemon.planning.footholds import nominal_feet_B
from lddaemon.planning.params import PlannerConfig
from lddaemon.planning.posture import joint_angles_for_feet
from sim_robot.protocol import command_from_msg
from sim_robot.servo import Servo

# Float64 round-off through the QR, the mapping and the servo's compiled matrix.
TORQUE_TOL = 1e-9  # [N m]
RNG = np.random.default_rng(9)


def test_servo_adds_kF_JT_times_measured_minus_predicted_force():
    robot_cfg = config.load(robot.RobotConfig, "robot")
    ctrl_cfg = config.load(ControllerConfig, "controller")
    model = RigidBodyModel(robot_cfg)
    wbc = WholeBodyController(model, robot_cfg, ctrl_cfg)
    q_joints = joint_angles_for_feet(nominal_feet_B(config.load(PlannerConfig, "planner")))
    for stance_legs in ((0, 1, 2, 3), (0, 1, 3), (1, 2, 3)):
        stance = np.zeros(robot.NUM_LEGS, dtype=bool)
        stance[list(stance_legs)] = True
        q, v = robot.pinocchio_state(RNG.uniform(-0.05, 0.05, 3) + [0, 0, 0.15], [0, 0, 0, 1],
                                     np.zeros(3), np.zeros(3), q_joints, np.zeros(12), model.ordering)
        model.update(q, v)
        ref = WholeBodyReference.zeros()
        ref.q_d[:] = q_joints
        ref.stance[:] = stance
        out = wbc.compute(ref, ControllerSpec.parse("LG-F/ID"))
        msg = protocol.fill_command(protocol.new_command(seq=1), servo_type=ldlcm.robot_command_t.PD,
                                    q_d=out.q_d, qd_d=out.qd_d, k=out.k, b=out.b, ff_d=out.ff_d,
                                    force_gain=out.force_gain, f_d=out.f_d)
        servo = Servo(torque_limit=np.full(12, 1e3), q_min=robot.Q_MIN, q_max=robot.Q_MAX,
                      watchdog_timeout=1.0, frozen_k=0.0, frozen_b=0.0, motion_limit_margin=0.0)
        assert servo.receive(command_from_msg(ldlcm.robot_command_t.decode(msg.encode())), 0.0)
        # Measured forces: the prediction plus a known error, expressed in the sensor frame L.
        dF_W = RNG.normal(0.0, 2.0, (robot.NUM_LEGS, 3))
        F_m_W = wbc.lam_W + dF_W
        F_m_L = np.einsum("lji,lj->li", model.R_WL, F_m_W)  # R_WL^T F_W
        tau = servo.update(0.0, np.asarray(msg.q_d), np.asarray(msg.qd_d), F_m_L).copy()
        added = tau - np.asarray(msg.ff_d)
        k_F = ctrl_cfg.k_F
        for leg in range(robot.NUM_LEGS):
            sl = robot.leg_slice(leg)
            cols = slice(robot.NV_BASE + sl.start, robot.NV_BASE + sl.stop)
            expected = k_F * model.J_WF[leg][:, cols].T @ dF_W[leg] if stance[leg] else np.zeros(3)
            np.testing.assert_allclose(added[robot.leg_slice(leg)], expected, atol=TORQUE_TOL)
