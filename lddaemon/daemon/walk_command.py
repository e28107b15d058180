"""What a walk is sent to do: a goal pose, or a velocity that moves a target pose along.

Pure arithmetic in W (x, y [m], yaw [rad]); the :class:`~lddaemon.daemon.walking.Walker`
turns a :class:`WalkCommand` into the planner's targets, seen through the drift of
the reference from the world (``view``: to, from, theta; see ``Walker.to_world``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lddaemon.planning.gait import Target, wrap_angle


@dataclass(frozen=True)
class WalkCommand:
    """Where a walk goes, in W. ``goal`` (x, y, yaw) [m, rad] for a GOTO; for a
    velocity walk ``twist`` (forward, sideways [m/s], yaw rate [rad/s]) in the
    heading frame from the pose ``origin`` (the trunk when it was given), for
    ``duration`` [s] (``math.inf``: until STOP)."""

    goal: tuple[float, float, float] | None = None
    twist: tuple[float, float, float] | None = None
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    duration: float = math.inf

    def target_at(self, t: float) -> np.ndarray:
        """Target pose (3,) at walk time ``t`` [s]: the goal, or ``origin`` moved by the twist."""
        if self.twist is None:
            return np.array(self.goal, dtype=float)
        return integrate_twist(self.origin, self.twist, min(max(t, 0.0), self.duration))

    @property
    def final(self) -> np.ndarray | None:
        """The pose the walk ends on, None for a velocity walk until STOP."""
        if self.twist is None:
            return np.array(self.goal, dtype=float)
        return None if math.isinf(self.duration) else self.target_at(self.duration)


@dataclass(frozen=True)
class Targets:
    """``target_of(j)`` for the planner: the command's target for pair j in the reference's
    frame (through the inverse of the drift ``view`` in force when the plan was asked
    for). A value, not a closure: it is sent to the planner process."""

    command: WalkCommand
    view: tuple
    t0: float  # [s] walk time when the plan was asked for
    t_pair: float  # [s] a pair's time at the desired speed

    def __call__(self, j: int) -> Target:
        cmd = self.command
        if cmd.twist is None:
            return Target(tuple(pose_in_reference(self.view, cmd.goal)), face=True)
        t = self.t0 + (j + 1) * self.t_pair
        return Target(tuple(pose_in_reference(self.view, cmd.target_at(t))), face=False,
                      final=t >= cmd.duration)


def pose_in_reference(view: tuple, pose) -> np.ndarray:
    """A pose (3,) of W in the reference's frame: the inverse of the drift ``view``."""
    to, frm, theta = view
    c, s = math.cos(theta), math.sin(theta)
    x, y = pose[0] - to[0], pose[1] - to[1]
    return np.array([frm[0] + c * x + s * y, frm[1] - s * x + c * y, pose[2] - theta])


def point_in_world(view: tuple, p) -> np.ndarray:
    """A point (3,) of the reference in W, through the drift ``view`` (z unchanged)."""
    to, frm, theta = view
    c, s = math.cos(theta), math.sin(theta)
    x, y = p[0] - frm[0], p[1] - frm[1]
    return np.array([to[0] + c * x - s * y, to[1] + s * x + c * y, p[2]])


def drift_toward(view: tuple, c_m: np.ndarray, c_r: np.ndarray, theta: float, step_m: float,
                 turn_rad: float) -> tuple:
    """The drift ``view`` moved toward a fit (measured and reference stance centres ``c_m``,
    ``c_r`` (2,) [m], rotation ``theta`` [rad]: ``references.stance_drift``) by at most
    ``step_m`` and ``turn_rad`` (inf: in full)."""
    theta_old = view[2]
    theta = theta_old + min(max(wrap_angle(theta - theta_old), -turn_rad), turn_rad)
    p_old = point_in_world(view, np.array([c_r[0], c_r[1], 0.0]))[:2]
    d = c_m - p_old
    n = float(np.hypot(*d))
    return (p_old + (d if n <= step_m else d * (step_m / n)), c_r, theta)


def integrate_twist(origin, twist, t: float) -> np.ndarray:
    """Pose (3,) reached from ``origin`` (x, y, yaw) moving at the constant body ``twist``
    (vx, vy [m/s], wz [rad/s]) for ``t`` [s] (an arc; a line when wz = 0)."""
    x, y, yaw = (float(a) for a in origin)
    vx, vy, wz = (float(a) for a in twist)
    dyaw = wz * t
    if abs(dyaw) < 1e-9:
        fx, fy = vx * t, vy * t
    else:  # integral of R(yaw + wz s) (vx, vy) ds in the frame of the origin
        s, c = math.sin(dyaw), 1.0 - math.cos(dyaw)
        fx, fy = (vx * s - vy * c) / wz, (vx * c + vy * s) / wz
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([x + cy * fx - sy * fy, y + sy * fx + cy * fy, yaw + dyaw])


def trunk_yaw(quat_WB_xyzw) -> float:
    """Yaw [rad] of a trunk orientation quaternion (x, y, z, w)."""
    x, y, z, w = (float(a) for a in quat_WB_xyzw)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
