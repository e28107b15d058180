"""Geometry used by several planning tests (independent of the planner's own code)."""

from __future__ import annotations

import numpy as np

from lddaemon.core import robot


def triangle_margin(c_xy: np.ndarray, tri: np.ndarray) -> float:
    """Signed distance [m] of point c to the boundary of triangle tri (3, 2); > 0 inside."""
    area2 = ((tri[1, 0] - tri[0, 0]) * (tri[2, 1] - tri[0, 1])
             - (tri[1, 1] - tri[0, 1]) * (tri[2, 0] - tri[0, 0]))
    sign = 1.0 if area2 > 0 else -1.0
    d = np.inf
    for i in range(3):
        a, b = tri[i], tri[(i + 1) % 3]
        e = b - a
        cross = e[0] * (c_xy[1] - a[1]) - e[1] * (c_xy[0] - a[0])
        d = min(d, sign * cross / np.linalg.norm(e))
    return d


def support_triangle(stance_feet: np.ndarray, stance_mask: np.ndarray) -> np.ndarray:
    assert stance_mask.sum() == 3
    return stance_feet[stance_mask, :2]


def three_leg_margins(steps, cog, dt: float = 0.005):
    """(times, min margin over the support triangle) at every ``dt`` of each three-leg phase."""
    times, margins = [], []
    for ph in cog.phases:
        if ph.swing_leg < 0:
            continue
        feet = steps.stances[ph.stance_index]
        mask = np.ones(robot.NUM_LEGS, dtype=bool)
        mask[ph.swing_leg] = False
        tri = support_triangle(feet, mask)
        for t in np.arange(ph.t0, ph.t1 + 1e-12, dt):
            c = cog.spline(t)[0]
            times.append(t)
            margins.append(triangle_margin(c[:2], tri))
    return np.array(times), np.array(margins)
