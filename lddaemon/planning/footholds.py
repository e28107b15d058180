"""Crawl step sequences and foothold selection (paper IV.A and IV.B).

The swing order is ``robot.CRAWL_SWING_ORDER`` = [LH, LF, RH, RF]: on each side
first the hind then the front leg. The two legs of one side form a *pair*;
pairs alternate sides. Where the pairs step to is decided by
:mod:`lddaemon.planning.gait` (toward a goal, in the robot's heading frame);
this module holds the step sequence type and the foothold search.

Foothold selection (height map)
-------------------------------
Around each nominal foothold, candidates on a grid of ``foothold_search_step``
within ``foothold_search_radius``, and beyond it a band along the heading up to
``foothold_search_along`` ahead and behind (a step shortened or lengthened
over a gap, onto a barrier, off an edge), get the cost::

    J = w_slope * slope + w_roughness * roughness + w_edge * edge + w_distance * |p - p_nominal|

(:class:`~lddaemon.planning.terrain.HeightMap` measures over a patch of
``foot_patch_radius``). Candidates with ``J > max_foothold_cost`` are
rejected; with the other feet given, so is ground in a pit
(:func:`~lddaemon.planning.attitude.support_floor`); and so are the unreachable
ones: the leg must reach the foothold by IK from the planned trunk poses at both
ends and the middle of the foot's stance, the trunk ``trunk_height`` above the
mean foot height of the stance with the candidate and tilted as the COG plan
tilts it over the stance with the nominal foothold
(:func:`~lddaemon.planning.attitude.trunk_attitude`; with the cheapest candidate
where the nominal lies in a pit), and its lower leg must stay
``shank_clearance`` above the height map (:func:`leg_fits`). The cheapest
candidate wins. A hind foot is also checked where the trunk will be at its next
lift-off, as the plan made with it predicts (``lift_off_poses``, from
:func:`~lddaemon.planning.references.plan_walk`'s second try): lifted by
``LIFT_OFF_CHECK_DZ``, its knee bent further and forward, under the capsule's whole
footprint (:func:`lift_off_fits`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from lddaemon.core import robot
from lddaemon.model.leg_ik import UnreachableError, leg_ik, shank_top_fk
from lddaemon.planning.attitude import rotation_zyx, support_floor, trunk_attitude
from lddaemon.planning.params import PlannerConfig
from lddaemon.planning.terrain import HeightMap


class NoFootholdError(ValueError):
    """No acceptable foothold for ``leg`` near ``p_nominal`` (3,) [m] of W."""

    def __init__(self, leg: int, p_nominal: np.ndarray, reason: str):
        self.leg = leg
        self.p_nominal = np.array(p_nominal, dtype=float)
        super().__init__(f"leg {robot.LEGS[leg]}: no foothold near "
                         f"({p_nominal[0]:+.3f}, {p_nominal[1]:+.3f}) m: {reason}")


@dataclass(frozen=True)
class StepSequence:
    """A crawl as footholds.

    ``legs`` (N,) int: swinging leg of step k, crawl order; ``stances``
    (N + 1, 4, 3) [m] foot centres in W after k steps (``stances[0]`` the
    stance the plan starts from). Steps come in pairs (hind then front leg of
    one side), except that the first step may be the front leg of a pair whose
    hind leg already stepped (a plan made in the middle of a pair).
    ``yaws`` (N + 1,) [rad]: trunk yaw in W planned for each stance.
    """

    legs: np.ndarray
    stances: np.ndarray
    yaws: np.ndarray

    @property
    def num_steps(self) -> int:
        return len(self.legs)

    def groups(self) -> list[tuple[int, ...]]:
        """Step indices of each pair in order: ``(k,)`` for a first front-only pair, else ``(k, k + 1)``."""
        out, k = [], 0
        if self.num_steps and robot.IS_FRONT[self.legs[0]]:
            out.append((0,))
            k = 1
        while k + 1 < self.num_steps:
            out.append((k, k + 1))
            k += 2
        return out


def swing_pairs() -> tuple[tuple[int, int], tuple[int, int]]:
    """The two (hind, front) leg pairs in swing order, from ``robot.CRAWL_SWING_ORDER``."""
    o = robot.CRAWL_SWING_ORDER
    pairs = ((o[0], o[1]), (o[2], o[3]))
    for hind, front in pairs:
        if robot.IS_FRONT[hind] or not robot.IS_FRONT[front] or robot.SIDE[hind] != robot.SIDE[front]:
            raise ValueError(f"CRAWL_SWING_ORDER {o} is not (hind, front) per side")
    return pairs


def side_legs(side: float) -> tuple[int, int]:
    """(hind, front) legs of ``side`` (+1 left, -1 right, as ``robot.SIDE``)."""
    return next(p for p in swing_pairs() if robot.SIDE[p[0]] == side)


def nominal_feet_B(cfg: PlannerConfig) -> np.ndarray:
    """Nominal foot centres (4, 3) [m] in B: the stance rectangle, ``trunk_height`` below B."""
    return np.stack([robot.FORE * 0.5 * cfg.stance_length, robot.SIDE * 0.5 * cfg.stance_width,
                     np.full(robot.NUM_LEGS, -cfg.trunk_height)], axis=1)


def foothold_cost(hm: HeightMap, xy: np.ndarray, xy_nominal: np.ndarray,
                  cfg: PlannerConfig) -> tuple[np.ndarray, np.ndarray]:
    """The documented foothold cost J (N,) (dimensionless) of ground points ``xy`` (N, 2) [m],
    and their ground heights (N,) [m]."""
    z, slope, roughness, edge = hm.measures(xy, cfg.foot_patch_radius)
    return (cfg.w_slope * slope + cfg.w_roughness * roughness + cfg.w_edge * edge
            + cfg.w_distance * np.linalg.norm(xy - xy_nominal, axis=1)), z


# Points along the shank capsule's axis, foot centre (0) to its upper end (1), kept above
# the ground.
SHANK_SAMPLES = (0.3, 0.5, 0.75, 1.0)
# Offsets (5, 2) [m] of the capsule's width from its axis, for leg_fits' footprint.
_FOOTPRINT = np.array([(0.0, 0.0), (robot.SHANK_RADIUS, 0.0), (-robot.SHANK_RADIUS, 0.0),
                       (0.0, robot.SHANK_RADIUS), (0.0, -robot.SHANK_RADIUS)])


def leg_fits(leg: int, p_WF: np.ndarray, trunk_poses, hm: HeightMap | None = None,
             clearance: float = 0.0, footprint: bool = False) -> bool:
    """True if ``leg`` reaches foot centre ``p_WF`` (3,) [m, W] from each trunk pose
    ``(x, y, z, yaw, pitch, roll)`` [m, rad] (Z-Y-X angles) and, with a height map
    ``hm``, its lower leg (the shank capsule, radius ``robot.SHANK_RADIUS``) stays
    ``clearance`` [m] above the ground: a hind foot close to the face of a step up,
    or a front foot just past the edge of a step down, would rest its shank on the edge.
    The ground is the map's cell ceiling (:meth:`HeightMap.ceiling_at`): the bilinear
    height let a hind shank into the face of a 2 cm cell's block (docs/planning.md,
    "The blocks board"). ``footprint``: the ceiling under the capsule's whole width (its
    radius either side of the axis along x and y), not only under its axis: a block's face
    within the radius ahead of the axis but in the next cell is seen."""
    try:
        for x, y, z, yaw, pitch, roll in trunk_poses:
            R = rotation_zyx(yaw, pitch, roll)
            d = (p_WF[0] - x, p_WF[1] - y, p_WF[2] - z)
            q = leg_ik(leg, np.array([R[0][i] * d[0] + R[1][i] * d[1] + R[2][i] * d[2] for i in range(3)]))
            if hm is None:
                continue
            k = np.asarray(R) @ shank_top_fk(leg, q) + (x, y, z)
            pts = p_WF + np.outer(SHANK_SAMPLES, k - p_WF)
            if footprint:
                under = hm.ceiling_at((pts[:, None, :2] + _FOOTPRINT).reshape(-1, 2))
                ground = under.reshape(len(pts), -1).max(axis=1)
            else:
                ground = hm.ceiling_at(pts[:, :2])
            if np.any(ground > pts[:, 2] - robot.SHANK_RADIUS - clearance):
                return False
    except UnreachableError:
        return False
    return True


# [m] A lifting foot is checked this high above its foothold: as a foot lifts, its knee
# bends and (a hind knee) moves forward; 3 cm of lift swept a hind shank's top 1.3 cm
# forward, into a block's face (docs/planning.md, "The blocks board: the knee at lift-off").
LIFT_OFF_CHECK_DZ = 0.03
# [m] The trunk pose a plan predicts at a foot's next lift-off, moved this far ahead along
# its heading: the plan's horizon ends in a closing half step, and the real lift-off came
# 0.9 cm further on average (1-3 cm in a quarter of the steps) on the blocks board.
LIFT_OFF_AHEAD_M = 0.01


def lift_off_fits(leg: int, p_WF: np.ndarray, trunk_poses, hm: HeightMap, cfg: PlannerConfig) -> bool:
    """True if ``leg``'s foot at ``p_WF`` (3,) [m, W], lifted by LIFT_OFF_CHECK_DZ, fits
    (:func:`leg_fits`, ``shank_clearance``, under the capsule's footprint) at each trunk
    pose ``(x, y, z, yaw, pitch, roll)`` [m, rad] moved LIFT_OFF_AHEAD_M along its yaw:
    the knee as the foot leaves the ground."""
    lifted = np.array([p_WF[0], p_WF[1], p_WF[2] + LIFT_OFF_CHECK_DZ])
    ahead = [(x + LIFT_OFF_AHEAD_M * math.cos(yaw), y + LIFT_OFF_AHEAD_M * math.sin(yaw), z, yaw, pitch, roll)
             for x, y, z, yaw, pitch, roll in trunk_poses]
    return not ahead or leg_fits(leg, lifted, ahead, hm, cfg.shank_clearance, footprint=True)


# A candidate must advance the foot by this fraction of its nominal step (if that step is
# longer than MIN_ADVANCE_STEP [m]; a turn in place moves the feet less).
MIN_ADVANCE = 0.25
MIN_ADVANCE_STEP = 0.01


@functools.lru_cache(maxsize=4)
def _search_grid(radius: float, step: float, along: float) -> np.ndarray:
    """Candidate offsets (K, 2) [m] in the heading frame (x forward): a grid of ``step``
    within ``radius`` of the nominal foothold, then a band of ``2 step`` spacing up to
    ``along`` ahead and behind, ``radius`` wide."""
    n = int(math.floor(radius / step))
    disc = [(i * step, j * step) for i in range(-n, n + 1) for j in range(-n, n + 1)
            if (i * step) ** 2 + (j * step) ** 2 <= radius * radius + 1e-12]
    coarse = 2.0 * step
    m, w = int(math.floor(along / coarse)), int(math.floor(radius / coarse))
    band = [(i * coarse, j * coarse) for i in range(-m, m + 1) for j in range(-w, w + 1)
            if abs(i * coarse) > radius + 1e-12]
    return np.array(disc + band)


def select_foothold(leg: int, xy_nominal: np.ndarray, hm: HeightMap, trunk_xy_yaw, z_trunk_above: float,
                    cfg: PlannerConfig, other_feet=None, p_from=None, lift_off_poses=()) -> np.ndarray:
    """Best foot centre (3,) [m] in W near ``xy_nominal`` (see the module docstring).

    ``trunk_xy_yaw``: trunk poses (k, 3) ``(x, y, yaw)`` [m, rad] from which the
    foothold must be reachable (the search band runs along the last one's yaw), the
    trunk ``z_trunk_above`` [m] above the foot centre and level, or, with
    ``other_feet`` (3, 3) [m, W] (the other three foot centres), above the mean foot
    height with the candidate and tilted with those four feet, as the COG plan puts
    the trunk (a foot in a valley then needs a longer leg). ``p_from`` (3,) [m, W]: where
    the foot stands now; a candidate must then advance it by at least MIN_ADVANCE of the
    nominal step (a band candidate behind it would only mark time). ``lift_off_poses``:
    trunk poses ``(x, y, z, yaw, pitch, roll)`` [m, rad] at which the foot, lifted by
    ``LIFT_OFF_CHECK_DZ``, must fit as well (:func:`lift_off_fits`).
    """
    c, s = math.cos(trunk_xy_yaw[-1][2]), math.sin(trunk_xy_yaw[-1][2])
    grid = _search_grid(cfg.foothold_search_radius, cfg.foothold_search_step, cfg.foothold_search_along)
    xy = xy_nominal + grid @ np.array([[c, s], [-s, c]])
    cost, z = foothold_cost(hm, xy, xy_nominal, cfg)
    z = z + robot.FOOT_RADIUS
    if p_from is not None:
        d = xy_nominal - np.asarray(p_from, dtype=float)[:2]
        n = float(np.hypot(*d))
        if n > MIN_ADVANCE_STEP:
            cost = np.where((xy - p_from[:2]) @ (d / n) >= MIN_ADVANCE * n, cost, np.inf)
    reason = "every candidate costs more than max_foothold_cost or lies in a pit"
    others = None if other_feet is None else np.asarray(other_feet, dtype=float).reshape(3, 3)
    if others is not None:
        # Ground in a pit is out of reach (a gap's floor, 20 cm down, costs no more than a
        # platform: its patch is flat).
        floor = support_floor(others, z_trunk_above)
        cost = np.where(z - robot.FOOT_RADIUS >= floor, cost, np.inf)
        # The trunk's tilt over the stance with the foot at the nominal foothold (a candidate
        # moves the stance's centre by a quarter of its offset at most); where that lies in a
        # pit, at the cheapest candidate instead: a 5 cm gap's floor tilted the trunk by 15 deg
        # for every candidate beyond it.
        if hm.floor_at(xy_nominal) < floor:
            k0 = int(np.argmin(cost))
            foot = [xy[k0, 0], xy[k0, 1], z[k0]]
        else:
            foot = [*xy_nominal, float(hm.height_at(xy_nominal)) + robot.FOOT_RADIUS]
        attitudes = [trunk_attitude(np.vstack([others, foot]), t[2], cfg, hm) for t in trunk_xy_yaw]
    # Cheapest first (a stable sort keeps the grid order among equal costs); the
    # first reachable one is the best.
    for k in np.argsort(cost, kind="stable"):
        if cost[k] > cfg.max_foothold_cost:
            break
        p = np.array([xy[k, 0], xy[k, 1], z[k]])
        if others is None:
            poses = [(t[0], t[1], z[k] + z_trunk_above, t[2], 0.0, 0.0) for t in trunk_xy_yaw]
        else:
            z_trunk = (float(others[:, 2].sum()) + z[k]) / robot.NUM_LEGS + z_trunk_above
            poses = [(t[0], t[1], z_trunk, t[2], *a) for t, a in zip(trunk_xy_yaw, attitudes, strict=True)]
        if (leg_fits(leg, p, poses, hm, cfg.shank_clearance)
                and lift_off_fits(leg, p, lift_off_poses, hm, cfg)):
            return p
        reason = "acceptable candidates are out of reach or put the lower leg on the ground"
    raise NoFootholdError(leg, np.array([*xy_nominal, 0.0]), reason)
