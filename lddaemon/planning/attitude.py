"""Trunk attitude that follows the ground under the support (pure numpy / floats).

The trunk's orientation is ``R_WB = Rz(yaw) Ry(pitch) Rx(roll)`` (Z-Y-X Euler
angles, [rad]). Yaw is planned by :mod:`lddaemon.planning.gait`; pitch and roll
follow the ground under the support (:func:`trunk_attitude`): on a slope, a step
or a barrier the trunk tilts with it, so that front and hind (left and right)
legs keep about the length they have on flat ground instead of one pair folding
up and the other stretching out of reach (a barrier of 8 cm with the trunk
level leaves the front legs 7 cm and the hind legs 15 cm between hip and foot;
tilted with the ground, both about 11 cm).

The ground is the least-squares plane of the perceived height map over the
nominal stance rectangle at the stance's centre (:func:`ground_attitude`),
corrected by the plane of the feet's heights above the map (what the map does
not show: a foot on an unperceived block), or, without a height map, the plane
of the four feet (:func:`stance_attitude`). The map's fit changes smoothly as
the support moves over a step; the feet's plane jumps with every foot that
steps up (a hind foot on a step and the other still below roll the feet's plane
by 9 deg, back and forth with each pair).

Sign conventions: positive pitch turns the trunk's nose down (a rotation about
+y of B), so walking uphill along the heading the trunk pitches negative;
positive roll lifts the left side.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from lddaemon.core import robot
from lddaemon.planning.params import PlannerConfig
from lddaemon.planning.terrain import HeightMap

# Samples per side of the nominal stance rectangle on which the ground is fitted.
GROUND_SAMPLES = 5


def stance_attitude(p_WF: np.ndarray, yaw: float, gain: float, max_tilt: float) -> tuple[float, float]:
    """(pitch, roll) [rad] of the plane through the points ``p_WF`` (N >= 3, 3) [m, W]
    (the feet, or ground samples).

    The least-squares plane ``z = a + b f + c l`` in the heading frame (``f``
    forward and ``l`` left of ``yaw`` [rad], about the points' centroid) gives
    ``pitch = -atan(b)`` and ``roll = atan(c)`` (the roll about the pitched x
    axis: ``atan(c cos(pitch))``), each scaled by ``gain`` and clamped to
    ``max_tilt`` [rad]. Three feet of a crawl never lie on one line, so the fit
    is always defined.
    """
    p = np.asarray(p_WF, dtype=float)
    d = p - p.mean(axis=0)
    cy, sy = math.cos(yaw), math.sin(yaw)
    f = d[:, 0] * cy + d[:, 1] * sy
    lat = -d[:, 0] * sy + d[:, 1] * cy
    # Normal equations of the 2-parameter fit (the centroid removes the offset).
    sff, sfl, sll = float(f @ f), float(f @ lat), float(lat @ lat)
    sfz, slz = float(f @ d[:, 2]), float(lat @ d[:, 2])
    det = sff * sll - sfl * sfl
    b = (sll * sfz - sfl * slz) / det
    c = (sff * slz - sfl * sfz) / det
    pitch = -math.atan(b)
    roll = math.atan(c * math.cos(pitch))
    return (min(max(gain * pitch, -max_tilt), max_tilt), min(max(gain * roll, -max_tilt), max_tilt))


def rotation_zyx(yaw: float, pitch: float, roll: float) -> list[list[float]]:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` as rows (nested lists of floats)."""
    cz, sz = math.cos(yaw), math.sin(yaw)
    cy, sy = math.cos(pitch), math.sin(pitch)
    cx, sx = math.cos(roll), math.sin(roll)
    return [[cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
            [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
            [-sy, cy * sx, cy * cx]]


def body_rates_zyx(angles, rates, accels) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Angular velocity ``w_WB_B`` [rad/s] and acceleration ``dw_WB_B`` [rad/s^2] in B of
    Z-Y-X angles ``(yaw, pitch, roll)`` with their rates and accelerations.

    ``w_B = (dphi - dpsi s_th, dth c_ph + dpsi c_th s_ph, -dth s_ph + dpsi c_th c_ph)``
    and its time derivative (which is also ``R^T dw_W``: ``d/dt R^T`` applied to
    ``w_W`` gives ``-w_B x w_B = 0``).
    """
    _, th, ph = angles
    dps, dth, dph = rates
    aps, ath, aph = accels
    st, ct, sp, cp = math.sin(th), math.cos(th), math.sin(ph), math.cos(ph)
    w = (dph - dps * st, dth * cp + dps * ct * sp, -dth * sp + dps * ct * cp)
    dw = (aph - aps * st - dps * dth * ct,
          ath * cp - dth * dph * sp + aps * ct * sp - dps * dth * st * sp + dps * dph * ct * cp,
          -ath * sp - dth * dph * cp + aps * ct * cp - dps * dth * st * cp - dps * dph * ct * sp)
    return w, dw


def ground_attitude(center, yaw: float, hm: HeightMap, length: float, width: float,
                    deepest: float = -math.inf) -> tuple[float, float]:
    """(pitch, roll) [rad] of the height map's ground over a rectangle ``length`` x
    ``width`` [m] centred at ``center`` (2,) [m, W] with yaw ``yaw`` [rad]: the plane of
    GROUND_SAMPLES^2 ground points (:func:`stance_attitude`, unscaled).

    A sample whose map cell reaches below ``deepest`` [m] (:meth:`HeightMap.floor_at`) is
    left out: a pit no foot of the support can stand in is not ground the trunk follows
    (a 3 cm gap's floor 20 cm down, one column of samples, pitched the trunk by 9 deg and
    put the next front foot's shank on the far edge). Level (0, 0) if the samples left do
    not span the rectangle both ways.
    """
    F, L = _rectangle(float(length), float(width))
    c, s = math.cos(yaw), math.sin(yaw)
    xy = np.stack([center[0] + c * F - s * L, center[1] + s * F + c * L], axis=1)
    keep = hm.floor_at(xy) >= deepest
    if not keep.all():
        if not keep.any() or np.ptp(F[keep]) < 0.5 * length or np.ptp(L[keep]) < 0.5 * width:
            return 0.0, 0.0
        xy = xy[keep]
    return stance_attitude(np.column_stack([xy, hm.height_at(xy)]), yaw, 1.0, math.pi / 2)


@functools.lru_cache(maxsize=4)
def _rectangle(length: float, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Forward and left offsets (GROUND_SAMPLES^2,) [m] of the samples of a rectangle."""
    f = np.linspace(-0.5 * length, 0.5 * length, GROUND_SAMPLES)
    lat = np.linspace(-0.5 * width, 0.5 * width, GROUND_SAMPLES)
    F, L = np.meshgrid(f, lat)
    return F.ravel(), L.ravel()


def support_floor(p_WF: np.ndarray, trunk_height: float) -> float:
    """[m] of W: ground below this height under the stance ``p_WF`` (N, 3) [m, W] is a pit,
    not support: deeper than the trunk stands above the lowest foot, out of every leg's reach."""
    return float(np.min(np.asarray(p_WF)[:, 2])) - robot.FOOT_RADIUS - trunk_height


def trunk_attitude(p_WF: np.ndarray, yaw: float, cfg: PlannerConfig,
                   hm: HeightMap | None = None) -> tuple[float, float]:
    """(pitch, roll) [rad] the plan gives a trunk with yaw ``yaw`` [rad] over the stance
    ``p_WF`` (4, 3) [m, W], scaled by ``trunk_tilt_gain``, at most ``max_trunk_tilt_deg``.

    With a height map: the ground of ``hm`` over the nominal stance rectangle at the
    stance's centre (:func:`ground_attitude`; ground more than ``trunk_height`` below the
    lowest foot left out), corrected by where the feet stand: plus
    the plane of the feet's heights above the map (zero on perceived terrain; a foot
    on an unperceived block tilts the trunk as the feet's own plane would). Without
    one: the plane of the feet (:func:`stance_attitude`).
    """
    tilt = math.radians(cfg.max_trunk_tilt_deg)
    p = np.asarray(p_WF, dtype=float)
    if hm is None:
        return stance_attitude(p, yaw, cfg.trunk_tilt_gain, tilt)
    pitch, roll = ground_attitude(p[:, :2].mean(axis=0), yaw, hm, cfg.stance_length, cfg.stance_width,
                                  support_floor(p, cfg.trunk_height))
    residual = np.column_stack([p[:, :2], p[:, 2] - robot.FOOT_RADIUS - hm.height_at(p[:, :2])])
    d_pitch, d_roll = stance_attitude(residual, yaw, 1.0, math.pi / 2)
    g = cfg.trunk_tilt_gain
    return (min(max(g * (pitch + d_pitch), -tilt), tilt), min(max(g * (roll + d_roll), -tilt), tilt))
