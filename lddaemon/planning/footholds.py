"""Static crawl step sequence and foothold selection (paper IV.A and IV.B).

The swing order is ``robot.CRAWL_SWING_ORDER`` = [LH, LF, RH, RF]: on each side
first the hind then the front leg. The two legs of one side form a *pair*;
pairs alternate sides. The walk goes along +x of W with the trunk's yaw 0.

Gait (flat ground)
------------------
Feet start anywhere under the robot and end on the nominal rectangle
(``stance_length`` x ``stance_width``) centred ``distance`` ahead of the
initial trunk position. Pair ``j`` (j = 0, 1, ...) moves its side's feet to
the nominal rectangle advanced by ``a_j = min((j + 1) L / 2, distance)``,
``L`` being ``step_length`` shrunk so that ``distance`` is a whole number of
half steps. The first pair thus steps L/2 (from a square stance into the
staggered crawl, one side L/2 ahead), every middle pair steps L, and the last
pair steps L/2 back into a square stance.

Foothold selection (height map)
-------------------------------
Around each nominal foothold, candidates on a grid of ``foothold_search_step``
within ``foothold_search_radius`` get the cost::

    J = w_slope * slope + w_roughness * roughness + w_edge * edge + w_distance * |p - p_nominal|

(:class:`~lddaemon.planning.terrain.HeightMap` measures over a patch of
``foot_patch_radius``). Candidates with ``J > max_foothold_cost`` are
rejected, and so are the unreachable ones: the leg must reach the foothold by
IK with the nominal trunk pose at both ends of the foot's stance (half a step
before and after its touch-down), the trunk ``trunk_height`` above the mean
foot height of the stance with the candidate (as the COG plan puts it). The cheapest candidate wins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lddaemon.core import robot
from lddaemon.model.leg_ik import UnreachableError, leg_ik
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
    initial stance). Steps 2i and 2i + 1 form pair i (hind then front leg of
    one side). ``advances`` (N,) [m]: nominal trunk advance of each step's pair.
    """

    legs: np.ndarray
    stances: np.ndarray
    advances: np.ndarray

    @property
    def num_steps(self) -> int:
        return len(self.legs)

    @property
    def num_pairs(self) -> int:
        return len(self.legs) // 2


def swing_pairs() -> tuple[tuple[int, int], tuple[int, int]]:
    """The two (hind, front) leg pairs in swing order, from ``robot.CRAWL_SWING_ORDER``."""
    o = robot.CRAWL_SWING_ORDER
    pairs = ((o[0], o[1]), (o[2], o[3]))
    for hind, front in pairs:
        if robot.IS_FRONT[hind] or not robot.IS_FRONT[front] or robot.SIDE[hind] != robot.SIDE[front]:
            raise ValueError(f"CRAWL_SWING_ORDER {o} is not (hind, front) per side")
    return pairs


def nominal_feet_B(cfg: PlannerConfig) -> np.ndarray:
    """Nominal foot centres (4, 3) [m] in B: the stance rectangle, ``trunk_height`` below B."""
    return np.stack([robot.FORE * 0.5 * cfg.stance_length, robot.SIDE * 0.5 * cfg.stance_width,
                     np.full(robot.NUM_LEGS, -cfg.trunk_height)], axis=1)


def foothold_cost(hm: HeightMap, xy: np.ndarray, xy_nominal: np.ndarray, cfg: PlannerConfig) -> np.ndarray:
    """The documented foothold cost J (N,) (dimensionless) of ground points ``xy`` (N, 2) [m]."""
    r = cfg.foot_patch_radius
    return (cfg.w_slope * hm.slope_at(xy) + cfg.w_roughness * hm.roughness_at(xy, r)
            + cfg.w_edge * hm.edge_at(xy, r) + cfg.w_distance * np.linalg.norm(xy - xy_nominal, axis=1))


def reachable(leg: int, p_WF: np.ndarray, p_WB_list) -> bool:
    """True if ``leg`` reaches foot centre ``p_WF`` (3,) from each trunk position (trunk yaw 0)."""
    try:
        for p_WB in p_WB_list:
            leg_ik(leg, np.asarray(p_WF) - np.asarray(p_WB))
    except UnreachableError:
        return False
    return True


def select_foothold(leg: int, xy_nominal: np.ndarray, hm: HeightMap, trunk_xy, z_trunk_above: float,
                    cfg: PlannerConfig, z_other_feet=None) -> np.ndarray:
    """Best foot centre (3,) [m] in W near ``xy_nominal`` (see the module docstring).

    ``trunk_xy``: trunk positions (k, 2) [m] from which the foothold must be
    reachable, the trunk ``z_trunk_above`` [m] above the foot centre, or, with
    ``z_other_feet`` (the other three foot-centre heights [m]), above the mean
    foot height with the candidate, as the COG plan puts the trunk (a foot in
    a valley then needs a longer leg).
    """
    R, h = cfg.foothold_search_radius, cfg.foothold_search_step
    n = int(math.floor(R / h))
    offsets = np.array([(i * h, j * h) for i in range(-n, n + 1) for j in range(-n, n + 1)
                        if (i * h) ** 2 + (j * h) ** 2 <= R * R + 1e-12])
    xy = xy_nominal + offsets
    cost = foothold_cost(hm, xy, xy_nominal, cfg)
    z = hm.height_at(xy) + robot.FOOT_RADIUS
    reason = "every candidate costs more than max_foothold_cost"
    # Cheapest first (a stable sort keeps the grid order among equal costs); the
    # first reachable one is the best.
    for k in np.argsort(cost, kind="stable"):
        if cost[k] > cfg.max_foothold_cost:
            break
        p = np.array([xy[k, 0], xy[k, 1], z[k]])
        z_feet = z[k] if z_other_feet is None else (float(np.sum(z_other_feet)) + z[k]) / robot.NUM_LEGS
        if reachable(leg, p, [(t[0], t[1], z_feet + z_trunk_above) for t in trunk_xy]):
            return p
        reason = "acceptable candidates are out of reach"
    raise NoFootholdError(leg, np.array([*xy_nominal, 0.0]), reason)


def crawl_sequence(p_WF0: np.ndarray, p_WB0: np.ndarray, distance: float, cfg: PlannerConfig,
                   heightmap: HeightMap | None = None, perturb_xy: np.ndarray | None = None,
                   step_length: float | None = None) -> StepSequence:
    """Footholds of a crawl over ``distance`` [m] along +x of W.

    ``p_WF0`` (4, 3) [m] the current foot centres (a four-leg stance),
    ``p_WB0`` (3,) [m] the current trunk position. ``perturb_xy`` (N, 2) [m]
    optional offsets added to each nominal foothold (tests; applied before the
    search). ``step_length`` overrides ``cfg.step_length``. Without a height
    map the ground is flat at the mean initial foot-centre height.
    """
    p_WF0 = np.asarray(p_WF0, dtype=float).reshape(robot.NUM_LEGS, 3)
    p_WB0 = np.asarray(p_WB0, dtype=float).reshape(3)
    if distance < 0.0:
        raise ValueError(f"distance must be >= 0 (forward walk only), got {distance}")
    L = cfg.step_length if step_length is None else step_length
    nominal = nominal_feet_B(cfg)
    z_flat = float(np.mean(p_WF0[:, 2]))
    if distance <= 1e-9:
        return StepSequence(np.zeros(0, dtype=int), p_WF0[None].copy(), np.zeros(0))
    n_half = max(1, math.ceil(2.0 * distance / L - 1e-9))
    L_eff = 2.0 * distance / n_half
    pairs = swing_pairs()
    legs, stances, advances = [], [p_WF0.copy()], []
    for j in range(n_half + 1):
        a = min((j + 1) * 0.5 * L_eff, distance)
        for leg in pairs[j % 2]:
            k = len(legs)
            xy = p_WB0[:2] + nominal[leg, :2] + np.array([a, 0.0])
            if perturb_xy is not None:
                xy = xy + np.asarray(perturb_xy)[k]
            if heightmap is None:
                p = np.array([xy[0], xy[1], z_flat])
            else:
                trunk = [p_WB0[:2] + np.array([a + da, 0.0]) for da in (-0.5 * L_eff, 0.5 * L_eff)]
                others = np.delete(stances[-1][:, 2], leg)
                p = select_foothold(leg, xy, heightmap, trunk, cfg.trunk_height, cfg, others)
            stance = stances[-1].copy()
            stance[leg] = p
            legs.append(leg)
            stances.append(stance)
            advances.append(a)
    return StepSequence(np.array(legs), np.array(stances), np.array(advances))
