"""Where the crawl steps: footholds toward a target pose, planned from the measured stance.

Poses are planar trunk poses ``(x, y, yaw)`` [m, m, rad] in W (the trunk level).
A pose's *nominal stance* is the rectangle ``nominal_feet_B`` placed at it.

Side poses
----------
Each side's two feet define the pose whose nominal stance puts them there
(:func:`side_pose`): the yaw is the direction hind -> front foot, the position
the midpoint shifted inwards by half the stance width. In a steady crawl the
side that stepped last is half a step ahead of the other.

Stepping (:func:`plan_steps`)
-----------------------------
Pair j of the plan moves the feet of its side to the nominal stance of a pose
``Y_j``; ``Y_-1`` is the pose of the other side (the one that stepped last)
in the stance the plan starts from. ``Y_j`` is ``Y_{j-1}`` moved toward the target of pair j by at
most half a crawl cycle (:func:`step_toward`): ``step_length / 2`` forward,
``lateral_step_length / 2`` sideways, ``turn_step_deg / 2`` of yaw, in the
frame of ``Y_{j-1}`` (the robot's heading frame). Far from a goal
(``turn_toward_goal_m``) the robot faces the goal and walks forward (no side
step: the heading takes a side offset out; a side step on a far goal's offset
left the robot straddling an unperceived board's edge), turning
before it translates when the goal is off its heading; near it, it steps
holonomically onto the goal pose. Turning in place and curved paths are the
same gait with rotated nominal stances.

The plan ends at rest in a square stance: the last pair closes onto the pose
of the pair before it (a half step), which is also how a walk ends at its
goal. A daemon replans at every lift-off, so only the closing pair of the
plan that reaches the goal is ever walked.

A nominal foothold with no acceptable foothold near it (height map) shortens
the step to half; if that fails too, the pair closes into a square stance
where the robot is and the plan ends there, ``StepPlan.blocked`` saying why
(a step in place would only mark time in front of the obstacle).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lddaemon.core import robot
from lddaemon.planning.footholds import (
    NoFootholdError,
    StepSequence,
    nominal_feet_B,
    select_foothold,
    side_legs,
)
from lddaemon.planning.params import PlannerConfig
from lddaemon.planning.terrain import HeightMap

# A pose this close to its target [m], [rad] needs no further step.
POSE_REACHED_M = 1e-3
POSE_REACHED_RAD = math.radians(0.2)
# Shortened steps tried when a foothold is missing: fractions of the step.
SHORTER_STEPS = (0.5,)
# Upper bound on the pairs of a plan without a horizon (a whole course).
MAX_PAIRS = 2000


def wrap_angle(a: float) -> float:
    """``a`` [rad] wrapped into [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def rot2(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class Target:
    """Where pair j of a plan should step toward: ``pose`` (x, y, yaw) [m, rad] in W;
    ``face``: walk facing the target's position while far from it (a goal), else
    hold the target's yaw (a velocity walk's moving target); ``final``: the walk
    ends on it (a goal; a velocity walk's pose at its end), so reaching it closes
    the plan. A moving target is never reached: a slow one stays within the
    reached tolerance of the pose stepped to, and the walk closed at its first pair."""

    pose: tuple[float, float, float]
    face: bool = True
    final: bool = True


def side_pose(p_WF: np.ndarray, side: float, cfg: PlannerConfig, yaw: float | None = None) -> np.ndarray:
    """Pose (3,) whose nominal stance holds ``side``'s two feet of ``p_WF`` (4, 3).

    ``yaw`` [rad]: the pose's yaw if known (the plan's); else the direction
    hind -> front foot, which a centimetre of foot placement error turns by
    degrees (the feet are 0.2 m apart).
    """
    hind, front = side_legs(side)
    h, f = p_WF[hind, :2], p_WF[front, :2]
    if yaw is None:
        d = f - h
        yaw = math.atan2(d[1], d[0])
    xy = 0.5 * (h + f) - rot2(yaw) @ np.array([0.0, side * 0.5 * cfg.stance_width])
    return np.array([xy[0], xy[1], yaw])


def nominal_stance_W(pose, cfg: PlannerConfig) -> np.ndarray:
    """Nominal foot xy (4, 2) [m] in W of a trunk at ``pose``."""
    return np.asarray(pose[:2]) + nominal_feet_B(cfg)[:, :2] @ rot2(pose[2]).T


def pose_error(a, b) -> tuple[float, float]:
    """(distance [m], |yaw difference| [rad]) between poses ``a`` and ``b``."""
    return float(math.hypot(b[0] - a[0], b[1] - a[1])), abs(wrap_angle(b[2] - a[2]))


def step_toward(pose, target: Target, cfg: PlannerConfig) -> np.ndarray:
    """``pose`` moved toward ``target`` by at most half a crawl cycle (see the module docstring)."""
    pose = np.asarray(pose, dtype=float)
    goal = np.asarray(target.pose, dtype=float)
    e = goal[:2] - pose[:2]
    dist = float(np.hypot(*e))
    facing = target.face and dist > cfg.turn_toward_goal_m
    yaw_des = pose[2] + wrap_angle(math.atan2(e[1], e[0]) - pose[2]) if facing else \
        pose[2] + wrap_angle(goal[2] - pose[2])
    max_turn = 0.5 * math.radians(cfg.turn_step_deg)
    dyaw = min(max(yaw_des - pose[2], -max_turn), max_turn)
    e_B = rot2(pose[2]).T @ e
    fwd, lat = 0.5 * cfg.step_length, 0.5 * cfg.lateral_step_length
    t = np.array([min(max(e_B[0], -0.5 * fwd), fwd), min(max(e_B[1], -lat), lat)])
    if facing:  # the heading takes the goal's side offset out: forward only, and only as
        # far as the heading already points at the goal
        t = np.array([min(max(e_B[0], 0.0), fwd) * max(0.0, math.cos(yaw_des - pose[2])), 0.0])
    xy = pose[:2] + rot2(pose[2]) @ t
    return np.array([xy[0], xy[1], pose[2] + dyaw])


@dataclass(frozen=True)
class StepPlan:
    """Output of :func:`plan_steps`: ``steps`` (StepSequence), ``poses`` (P, 3) the
    pose each pair stepped to, ``step_poses`` (N, 3) the pose of each step's pair,
    ``blocked`` a reason if a missing foothold shortened or cut the plan ("" otherwise),
    ``at_target`` True if the plan ends on the target of its last pair, ``stopped``
    True if a missing foothold ended it where the robot stands (no way forward)."""

    steps: StepSequence
    poses: np.ndarray
    step_poses: np.ndarray
    blocked: str
    at_target: bool
    stopped: bool = False


def _stance_yaw(p_WF: np.ndarray, cfg: PlannerConfig) -> float:
    """Trunk yaw [rad] of a stance from its feet: the mean of its two side poses' yaws."""
    a, b = side_pose(p_WF, +1.0, cfg)[2], side_pose(p_WF, -1.0, cfg)[2]
    return a + 0.5 * wrap_angle(b - a)


def plan_steps(p_WF: np.ndarray, next_leg: int, target_of: Callable[[int], Target], cfg: PlannerConfig,
               heightmap: HeightMap | None = None, max_pairs: int | None = None,
               yaw0: float | None = None, other_yaw: float | None = None,
               reached_tol: tuple[float, float] = (POSE_REACHED_M, POSE_REACHED_RAD),
               lift_off_poses: dict[int, tuple] | None = None) -> StepPlan:
    """Footholds of the next pairs from the stance ``p_WF`` (4, 3) [m, W].

    ``next_leg``: the leg that lifts off first (a front leg: its hind leg has
    already stepped this pair). ``target_of(j)``: the :class:`Target` of pair
    j. ``max_pairs``: plan horizon including the closing pair (None: until the
    target is reached). ``yaw0``: trunk yaw of the first stance (default: from
    the feet). ``other_yaw``: planned yaw [rad] of the pose the other side
    stepped to (default ``yaw0``; the feet's own direction if both are None).
    ``reached_tol``: (distance [m], yaw [rad]) within which a target counts as
    reached (the plan closes instead of stepping again). ``lift_off_poses``: step index
    (into the returned sequence) -> trunk poses at which that step's foot must also leave
    the ground (:func:`~lddaemon.planning.footholds.lift_off_fits`; from
    :func:`~lddaemon.planning.references.plan_walk`'s check of an earlier try).
    Without a height map the ground is flat at the stance's mean foot-centre
    height.
    """
    p_WF = np.asarray(p_WF, dtype=float).reshape(robot.NUM_LEGS, 3)
    side = float(robot.SIDE[next_leg])
    y_prev = side_pose(p_WF, -side, cfg, yaw0 if other_yaw is None else other_yaw)
    z_flat = float(np.mean(p_WF[:, 2]))
    legs, stances = [], [p_WF.copy()]
    yaws = [_stance_yaw(p_WF, cfg) if yaw0 is None else float(yaw0)]
    poses, step_poses, blocked, at_target, stopped = [], [], "", False, False
    pair = (next_leg,) if robot.IS_FRONT[next_leg] else side_legs(side)
    limit = MAX_PAIRS if max_pairs is None else max_pairs
    nominal_B = nominal_feet_B(cfg)
    for j in range(limit):
        target = target_of(j)
        here = stances[-1]
        d_goal, yaw_goal = pose_error(y_prev, target.pose)
        reached = target.final and d_goal <= reached_tol[0] and yaw_goal <= reached_tol[1]
        mine = side_pose(here, side, cfg, y_prev[2])
        d_side, yaw_side = pose_error(mine, y_prev)
        if reached and len(pair) == 2 and d_side <= POSE_REACHED_M and yaw_side <= POSE_REACHED_RAD:
            at_target = True  # square stance on the target: nothing left to do
            break
        closing = reached or j == limit - 1
        y_want = y_prev.copy() if closing else step_toward(y_prev, target, cfg)
        step, forced = None, False
        for frac in (1.0,) if closing else (1.0, *SHORTER_STEPS):
            y = y_prev + frac * (y_want - y_prev)
            try:
                step = _pair_footholds(pair, y, y_prev, here, nominal_B, z_flat, cfg, heightmap,
                                       _pair_lift_offs(lift_off_poses, len(legs), pair))
                break
            except NoFootholdError as e:
                blocked = str(e)
        if step is None and not closing:
            # No way forward: close into a square stance where the robot is, and end there
            # (stepping in place would only wait in front of the obstacle).
            forced = closing = True
            y = y_prev.copy()
            try:
                step = _pair_footholds(pair, y, y_prev, here, nominal_B, z_flat, cfg, heightmap)
            except NoFootholdError:
                step = None
        if step is None:
            stopped = True
            break
        stopped = stopped or forced
        if not forced and frac == 1.0:
            blocked = ""
        yaw_pair = y_prev[2] + 0.5 * wrap_angle(y[2] - y_prev[2])  # the mean of both sides' poses
        for leg, p in step:
            stance = stances[-1].copy()
            stance[leg] = p
            legs.append(leg)
            stances.append(stance)
            yaws.append(yaw_pair)
            step_poses.append(y)
        poses.append(y)
        at_target = closing and reached
        y_prev, side = y, -side
        pair = side_legs(side)
        if closing:
            break
    seq = StepSequence(np.array(legs, dtype=int), np.array(stances), _unwrap(np.array(yaws)))
    return StepPlan(seq, np.array(poses).reshape(-1, 3), np.array(step_poses).reshape(-1, 3), blocked,
                    at_target, stopped)


def _unwrap(yaws: np.ndarray) -> np.ndarray:
    """Yaws made continuous from the first one (the trunk turns the short way)."""
    out = yaws.copy()
    for k in range(1, len(out)):
        out[k] = out[k - 1] + wrap_angle(out[k] - out[k - 1])
    return out


def _pair_lift_offs(lift_off_poses: dict[int, tuple] | None, first_step: int, pair) -> tuple:
    """The lift-off poses of each leg of ``pair`` (its steps from ``first_step`` on)."""
    return tuple((lift_off_poses or {}).get(first_step + i, ()) for i in range(len(pair)))


def _pair_footholds(pair, y, y_prev, stance, nominal_B, z_flat, cfg, heightmap, lift_offs=None):
    """[(leg, foot centre (3,))] for the legs of ``pair`` stepping to pose ``y``
    (``lift_offs``: per leg of the pair, trunk poses of its next lift-off to check).

    Reach and the lower leg's clearance are checked from the trunk poses at both ends
    of the new stance, the other side's pose ``y_prev`` (lift-off) and ``y``
    extrapolated by a pair's step (the next pair's touch-down), and at ``y`` between
    them, where the trunk stands over the foot: there the leg is shortest and its knee
    sticks out furthest (a hind knee, ahead of the foot, into the face of a block ahead:
    docs/planning.md, "The blocks board").
    """
    out = []
    R = rot2(y[2])
    ahead = y + (y - y_prev)
    trunk = [(y_prev[0], y_prev[1], y_prev[2]), (y[0], y[1], y[2]), (ahead[0], ahead[1], ahead[2])]
    feet = stance.copy()
    for i, leg in enumerate(pair):
        xy = y[:2] + R @ nominal_B[leg, :2]
        if heightmap is None:
            p = np.array([xy[0], xy[1], z_flat])
        else:
            others = np.delete(feet, leg, axis=0)
            p = select_foothold(leg, xy, heightmap, trunk, cfg.trunk_height, cfg, others, stance[leg],
                                () if lift_offs is None else lift_offs[i])
        feet[leg] = p
        out.append((leg, p))
    return out
