"""Whole-robot postures and joint-space moves between them (stand up, sit down).

Pure numpy. Joint vectors (12,) are in API order [rad].
"""

from __future__ import annotations

import numpy as np

from lddaemon.core import robot
from lddaemon.model.leg_ik import leg_ik
from lddaemon.planning.footholds import nominal_feet_B
from lddaemon.planning.params import PlannerConfig
from lddaemon.planning.splines import smoothstep5


def joint_angles_for_feet(p_BF_B: np.ndarray) -> np.ndarray:
    """Joint angles (12,) placing the feet at ``p_BF_B`` (4, 3) [m, trunk frame]."""
    q = np.empty(robot.NUM_JOINTS)
    for leg in range(robot.NUM_LEGS):
        q[robot.leg_slice(leg)] = leg_ik(leg, p_BF_B[leg])
    return q


def standing_joint_angles(cfg: PlannerConfig) -> np.ndarray:
    """The planner's nominal stance: feet on its rectangle, ``trunk_height`` below B."""
    return joint_angles_for_feet(nominal_feet_B(cfg))


def sitting_joint_angles(cfg: PlannerConfig, sit_height: float) -> np.ndarray:
    """Feet on the stance rectangle, the trunk ``sit_height`` [m] above them."""
    p = nominal_feet_B(cfg)
    p[:, 2] = -sit_height
    return joint_angles_for_feet(p)


class JointTrajectory:
    """Rest-to-rest quintic move from ``q0`` to ``q1`` (12,) in ``duration`` [s].

    Zero velocity and acceleration at both ends, so the ID feedforward starts
    and ends without a jump. ``t`` is the time of the last sample.
    """

    def __init__(self, q0: np.ndarray, q1: np.ndarray, duration: float):
        if not duration > 0:
            raise ValueError(f"duration must be > 0, got {duration}")
        self.q0 = np.array(q0, dtype=float)
        self.dq = np.array(q1, dtype=float) - self.q0
        self.duration = duration
        self.t = 0.0

    @property
    def done(self) -> bool:
        return self.t >= self.duration

    def sample(self, t: float, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> None:
        """Fill ``q``, ``qd``, ``qdd`` (12,) at time ``t`` (clamped to the move)."""
        self.t = min(max(t, 0.0), self.duration)
        s, ds, dds = smoothstep5(self.t / self.duration)
        np.multiply(self.dq, s, out=q)
        q += self.q0
        np.multiply(self.dq, ds / self.duration, out=qd)
        np.multiply(self.dq, dds / self.duration**2, out=qdd)
