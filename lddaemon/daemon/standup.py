"""Stand-up and sit-down: the joint-space moves of STANDING_UP and SITTING.

STANDING_UP moves the joints from where they are measured to the stance
posture of the planner (``standing_joint_angles``) in ``behaviour.standup_s``;
SITTING moves them from the set points last commanded to the sitting posture
(trunk ``behaviour.sit_height_m`` above the feet) in ``behaviour.sit_s``. Both
are quintic rest-to-rest moves on four feet, quasi-static (the inverse dynamics
carries the weight), and run with ``standup_controller`` (config/daemon.yaml,
HG-ID) whatever the walking controller is: with LG gains and no feedforward
the robot could not lift its own weight.
"""

from __future__ import annotations

import numpy as np

from lddaemon.control.controllers import ControllerSpec
from lddaemon.control.whole_body import WholeBodyReference
from lddaemon.core import robot
from lddaemon.daemon.config import BehaviourConfig
from lddaemon.planning.params import PlannerConfig
from lddaemon.planning.posture import JointTrajectory, sitting_joint_angles, standing_joint_angles


class PostureMove:
    """The stand-up or sit-down move in progress (see the module docstring).

    ``spec``: the controller both moves run with; ``period`` [s]: the tick.
    """

    def __init__(self, planner: PlannerConfig, behaviour: BehaviourConfig, spec: ControllerSpec,
                 period: float):
        self.behaviour = behaviour
        self.spec = spec
        self.period = period
        self.stand_q = standing_joint_angles(planner)
        self.sit_q = sitting_joint_angles(planner, behaviour.sit_height_m)
        self.traj: JointTrajectory | None = None

    @property
    def done(self) -> bool:
        """True once the move started last has ended."""
        return self.traj is not None and self.traj.done

    def stand_up(self, q_measured: np.ndarray) -> None:
        """Start standing up from the measured joint angles ``q_measured`` (12,) [rad]."""
        self.traj = JointTrajectory(q_measured, self.stand_q, self.behaviour.standup_s)

    def sit_down(self, q_commanded: np.ndarray) -> None:
        """Start sitting down from the joint set points last commanded (12,) [rad]."""
        self.traj = JointTrajectory(q_commanded, self.sit_q, self.behaviour.sit_s)

    def reference(self, ref: WholeBodyReference) -> None:
        """Fill ``ref`` with the move's sample one period on, on four feet."""
        self.traj.sample(self.traj.t + self.period, ref.q_d, ref.qd_d, ref.joint_accelerations())
        ref.vdot_d[:robot.NV_BASE] = 0.0  # quasi-static: the ID carries the weight on four feet
        ref.on_four_feet()
