"""Swing foot trajectories over the convex hull of the terrain (paper IV.B, last paragraph).

A swing from lift-off ``p0`` to touch-down ``p1`` (foot centres, W) of duration
``T`` in normalised time ``s = (t - t0) / T``:

* horizontal: ``xy = p0 + (p1 - p0) u(s)``, ``u = S((s - a) / (1 - 2 a))``,
  ``a = beta * swing_move_delay``,
* vertical: up ``z = z0 + (Z - z0) S(s / beta)`` for s <= 1/2, down
  ``z = z1 + (Z - z1) S((1 - s) / beta)`` for s > 1/2,

with ``S`` the quintic smoothstep (:func:`~lddaemon.planning.splines.smoothstep5`)
and ``beta = swing_lift_fraction`` (``swing_lift_fraction_flat`` where the map shows
flat ground, below). With ``swing_move_delay`` = 1 the foot
lifts straight up, moves at the top height and comes straight down, so it
does not run into the face of an unperceived step near either end; 0.5
starts the horizontal motion when the foot is half lifted. Over perceived
relief (:func:`perceived_relief` above ``swing_relief``: a step, a ramp, a log
in the height map under the swing) the delay is ``swing_move_delay_relief`` instead: the
foot comes down more steeply onto ground that rises or falls, where a low-gain
swing that lags would meet it early and short. Every piece joins with zero velocity and
acceleration, so the trajectory is C2, and the foot is at rest (zero velocity
*and* acceleration, like the stance feet) at lift-off and touch-down.

Clearance: the terrain profile under the straight line p0 -> p1 (sampled from
the height map, or the straight ground line on flat ground) is replaced by its
upper convex hull ``H(u)``. With a height map the profile first takes in the
lower leg: the shank rises from the foot at an angle (ahead of a hind foot, its
knee forward; behind a front foot), and would meet the edge of a step or a log
that the foot sphere clears. Each inner sample is raised so that the shank's
axis, placed as in the nominal stance (:func:`shank_offset`) and thickened by
its radius, clears the ground under it as the foot clears its own.
The top height ``Z`` is the smallest value with
``z(s) >= H(u(s)) + FOOT_RADIUS + swing_clearance`` for every s at which the
foot moves horizontally (``0 < u < 1``), checked on a dense grid of s, and
at least ``swing_step_height`` above the higher end where the map shows no relief
(``swing_flat_relief``)
(the margin for unperceived obstacles, which no height map shows; over perceived relief
the swing is shaped by what is perceived alone).

Early touch-down: :meth:`SwingTrajectory.touch_down` (the foot met the ground
while lowering, e.g. on an unperceived obstacle) floors the vertical motion
at the contact height from then on: the foot stays where it touched instead
of being pushed down through the obstacle.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from lddaemon.core import robot
from lddaemon.model.leg_ik import leg_ik, shank_top_fk
from lddaemon.planning.footholds import StepSequence, nominal_feet_B
from lddaemon.planning.params import PlannerConfig
from lddaemon.planning.splines import smoothstep5
from lddaemon.planning.terrain import HeightMap

# Samples of s on which the clearance is imposed (denser than the hull's kinks).
CLEARANCE_SAMPLES = 401
# Peak of the quintic smoothstep's second derivative: S''((3 - sqrt 3) / 6) = 10 / sqrt 3.
SMOOTHSTEP5_PEAK_ACCEL = 10.0 / math.sqrt(3.0)


@functools.lru_cache(maxsize=16)
def _shank_offset_B(leg: int, cfg: PlannerConfig) -> tuple[float, float, float]:
    """Upper end of the shank's axis minus the foot centre (3,) [m] in B, in the nominal stance."""
    foot = nominal_feet_B(cfg)[leg]
    return tuple(float(v) for v in shank_top_fk(leg, leg_ik(leg, foot)) - foot)


def shank_offset(leg: int, yaw: float, cfg: PlannerConfig) -> np.ndarray:
    """Upper end of ``leg``'s shank axis relative to its foot centre (3,) [m] in W, for a
    level trunk with yaw ``yaw`` [rad] in the nominal stance (about 6.6 cm along the
    heading, ahead for a hind leg and behind for a front one, and 5 cm up)."""
    x, y, z = _shank_offset_B(leg, cfg)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * x - s * y, s * x + c * y, z])


def upper_hull(u: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices of the upper convex hull of points (u_k, z_k), u increasing (monotone chain)."""
    hull: list[int] = []
    for k in range(len(u)):
        while len(hull) >= 2:
            i, j = hull[-2], hull[-1]
            # Drop j if it lies on or below the chord i -> k.
            if (u[j] - u[i]) * (z[k] - z[i]) - (z[j] - z[i]) * (u[k] - u[i]) >= 0.0:
                hull.pop()
            else:
                break
        hull.append(k)
    return u[hull], z[hull]


def terrain_profile(p0: np.ndarray, p1: np.ndarray, n: int, heightmap: HeightMap | None,
                    shank: np.ndarray | None = None):
    """(u (n',), ground z (n',)) under the line p0 -> p1; the ends are the feet's ground points.

    With a height map the profile is sampled at least every half cell, so that
    the hull of the samples bounds the bilinear surface (up to its curvature
    inside a cell). ``shank`` (3,) [m, W]: the upper end of the shank's axis
    relative to the foot centre (:func:`shank_offset`); each sample, the ends
    included (the foot starts and ends moving across there), is then at least
    the foot-ground height at which that axis, thickened by the shank's radius,
    clears the ground under it (see the module docstring).
    """
    if heightmap is not None:
        length = float(np.linalg.norm(p1[:2] - p0[:2]))
        n = max(n, int(np.ceil(2.0 * length / heightmap.resolution)) + 1)
    u = np.linspace(0.0, 1.0, n)
    ground0, ground1 = p0[2] - robot.FOOT_RADIUS, p1[2] - robot.FOOT_RADIUS
    if heightmap is None:
        z = ground0 + (ground1 - ground0) * u
    else:
        xy = p0[:2] + (p1[:2] - p0[:2]) * u[:, None]
        z = np.asarray(heightmap.height_at(xy), dtype=float)
        z[0], z[-1] = max(z[0], ground0), max(z[-1], ground1)
        if shank is not None:  # the ends too: the foot starts across where its shank is
            z = np.maximum(z, _shank_floor(xy, shank, heightmap))
    return u, z


def perceived_relief(p0: np.ndarray, p1: np.ndarray, n: int,
                     heightmap: HeightMap | None) -> tuple[float, float]:
    """[m] how far the perceived ground under the line p0 -> p1 departs from flat: the larger
    of the height map's height difference between the ends and the rise of its profile's
    upper hull above their chord; and how deep the profile dips below that chord (a gap's
    pit). (0, 0) without a height map. Heights the feet found that the map does not show
    (a foot on an unperceived block) do not count."""
    if heightmap is None:
        return 0.0, 0.0
    u = np.linspace(0.0, 1.0, n)
    z = np.asarray(heightmap.height_at(p0[:2] + (p1[:2] - p0[:2]) * u[:, None]), dtype=float)
    hu, hz = upper_hull(u, z)
    dz = z[-1] - z[0]  # the chord: z[0] + dz u
    return float(max(abs(dz), np.max(hz - (z[0] + dz * hu)))), float(np.max(z[0] + dz * u - z))


# Points along the shank's axis at which the ground is compared (fractions of its length).
SHANK_PROFILE_SAMPLES = np.linspace(0.25, 1.0, 4)


def _shank_floor(xy: np.ndarray, shank: np.ndarray, hm: HeightMap) -> np.ndarray:
    """(N,) [m] the least ground height under feet at ``xy`` (N, 2) for which their shanks
    (offset ``shank`` (3,), radius robot.SHANK_RADIUS, vertically thicker by the axis'
    slope) clear the ground by as much as the foot sphere does."""
    f = SHANK_PROFILE_SAMPLES
    horizontal = float(np.hypot(shank[0], shank[1]))
    thick = robot.SHANK_RADIUS * math.hypot(1.0, shank[2] / horizontal) if horizontal > 0 else 0.0
    pts = xy[:, None, :] + f[None, :, None] * shank[None, None, :2]
    ground = np.asarray(hm.height_at(pts.reshape(-1, 2))).reshape(len(xy), len(f))
    # foot ground z_g: axis at z_g + FOOT_RADIUS + f dz must stay thick above the ground.
    return np.max(ground - f[None, :] * shank[2] + thick - robot.FOOT_RADIUS, axis=1)


class SwingTrajectory:
    """Foot centre trajectory of one swing (see the module docstring).

    ``p0``, ``p1`` (3,) [m] lift-off and touch-down foot centres in W; ``t0``
    [s] lift-off time, ``T`` [s] duration; ``shank`` (3,) [m, W] the leg's
    :func:`shank_offset` (None: the foot sphere alone clears the terrain).
    """

    def __init__(self, p0, p1, t0: float, T: float, cfg: PlannerConfig,
                 heightmap: HeightMap | None = None, shank: np.ndarray | None = None):
        self.p0 = np.asarray(p0, dtype=float).copy()
        self.p1 = np.asarray(p1, dtype=float).copy()
        self.t0, self.T = float(t0), float(T)
        self.clearance = cfg.swing_clearance
        self.z_touch = -np.inf  # contact height floor after an early touch-down [m]
        u, z = terrain_profile(self.p0, self.p1, cfg.terrain_profile_samples, heightmap, shank)
        self.hull_u, self.hull_z = upper_hull(u, z)
        self.relief, dip = perceived_relief(self.p0, self.p1, cfg.terrain_profile_samples, heightmap)
        # Where the map shows flat ground: the margin for unperceived obstacles and a gentler
        # lift and descent, but not over a pit (deeper than trunk_height below the chord, as
        # the trunk's ground fit counts one: a gap), whose edges the foot then crosses faster;
        # over relief the swing follows what is perceived (docs/planning.md, "Swing policy").
        flat = self.relief <= cfg.swing_flat_relief
        self.step_height = cfg.swing_step_height if flat else 0.0
        gentle = flat and dip <= cfg.trunk_height
        self.beta = cfg.swing_lift_fraction_flat if gentle else cfg.swing_lift_fraction
        delay = cfg.swing_move_delay_relief if self.relief > cfg.swing_relief else cfg.swing_move_delay
        self.a = self.beta * delay  # horizontal motion on [a, 1 - a]
        self.Z = self._top_height()

    def hull(self, u) -> np.ndarray:
        """Convex hull height [m] of the ground at profile parameter ``u`` in [0, 1]."""
        return np.interp(u, self.hull_u, self.hull_z)

    def _u(self, s: float) -> tuple[float, float, float]:
        """u and its derivatives with respect to s."""
        k = 1.0 / (1.0 - 2.0 * self.a)
        S, dS, ddS = smoothstep5((s - self.a) * k)
        return S, dS * k, ddS * k * k

    def _rho(self, s: float) -> tuple[float, float, float]:
        """Lift fraction rho(s) in [0, 1] (1 at the top) and its derivatives with respect to s."""
        k = 1.0 / self.beta
        if s <= 0.5:
            S, dS, ddS = smoothstep5(s * k)
            return S, dS * k, ddS * k * k
        S, dS, ddS = smoothstep5((1.0 - s) * k)
        return S, -dS * k, ddS * k * k

    def _top_height(self) -> float:
        need = self.clearance + robot.FOOT_RADIUS
        # The foot moves horizontally for s in (a, 1 - a); include the ends.
        s = np.linspace(self.a, 1.0 - self.a, CLEARANCE_SAMPLES)
        u = smoothstep5((s - self.a) / (1.0 - 2.0 * self.a))[0]
        rho = smoothstep5(np.minimum(s, 1.0 - s) / self.beta)[0]
        z_end = np.where(s <= 0.5, self.p0[2], self.p1[2])
        Z = z_end + (self.hull(u) + need - z_end) / rho
        lowest = max(self.p0[2], self.p1[2]) + max(self.clearance, self.step_height)
        return float(max(lowest, Z.max()))

    def min_duration(self, a_max: float) -> float:
        """[s] the shortest duration at which the foot accelerates by at most ``a_max`` [m/s^2]
        along each axis: vertically over the lift and the descent (each ``beta T``), horizontally
        over ``(1 - 2 a) T``. The path (its top ``Z`` too) does not depend on the duration, so a
        swing that lifts 6 cm or steps 14 cm gets the time it needs; the peaks are
        ``SMOOTHSTEP5_PEAK_ACCEL h / tau^2`` for a rise ``h`` over ``tau``."""
        rise = max(self.Z - self.p0[2], self.Z - self.p1[2], 0.0) / self.beta ** 2
        move = math.hypot(*(self.p1[:2] - self.p0[:2])) / (1.0 - 2.0 * self.a) ** 2
        return math.sqrt(SMOOTHSTEP5_PEAK_ACCEL * max(rise, move) / a_max)

    def lowering(self, t: float) -> bool:
        """True while the foot is coming down (second half of the swing) at ``t`` [s]."""
        return (t - self.t0) / self.T > 0.5

    def touch_down(self, z: float) -> None:
        """Early touch-down at foot-centre height ``z`` [m]: no lower for the rest of the swing."""
        self.z_touch = max(self.z_touch, float(z))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Foot centre position, velocity, acceleration (3,) each in W at time ``t`` [s]."""
        s = min(max((t - self.t0) / self.T, 0.0), 1.0)
        u, du, ddu = self._u(s)
        rho, drho, ddrho = self._rho(s)
        z_end = self.p0[2] if s <= 0.5 else self.p1[2]
        dz = self.Z - z_end
        d = self.p1 - self.p0
        iT = 1.0 / self.T
        z, vz, az = z_end + dz * rho, dz * drho * iT, dz * ddrho * iT * iT
        if s > 0.5 and z < self.z_touch:  # after an early touch-down: stay on the contact
            z, vz, az = self.z_touch, 0.0, 0.0
        p = np.array([self.p0[0] + d[0] * u, self.p0[1] + d[1] * u, z])
        v = np.array([d[0] * du * iT, d[1] * du * iT, vz])
        a = np.array([d[0] * ddu * iT * iT, d[1] * ddu * iT * iT, az])
        return p, v, a


def step_swing(steps: StepSequence, step: int, t0: float, T: float, cfg: PlannerConfig,
               heightmap: HeightMap | None) -> SwingTrajectory:
    """The swing of ``step`` of ``steps``, lifting off at ``t0`` [s] for ``T`` [s]."""
    leg = int(steps.legs[step])
    return SwingTrajectory(steps.stances[step][leg], steps.stances[step + 1][leg], t0, T, cfg, heightmap,
                           shank_offset(leg, float(steps.yaws[step + 1]), cfg))


def swing_min_durations(steps: StepSequence, cfg: PlannerConfig, heightmap: HeightMap | None) -> np.ndarray:
    """(steps,) [s] the shortest time of each step's swing: ``swing_min_duration``, or longer
    where its path would accelerate the foot by more than ``swing_max_accel`` (if > 0:
    :meth:`SwingTrajectory.min_duration`; on the blocks board a
    hind foot lifted 6 cm in 40 ms, about 200 m/s^2, and its reaction at the hip rocked the
    trunk off the third stance foot; docs/planning.md, "Swing time")."""
    if cfg.swing_max_accel <= 0.0:
        return np.full(len(steps.legs), cfg.swing_min_duration)
    return np.array([max(cfg.swing_min_duration,
                         step_swing(steps, k, 0.0, 1.0, cfg, heightmap).min_duration(cfg.swing_max_accel))
                     for k in range(len(steps.legs))])
