"""How much friction the predicted contact forces need (pure numpy).

Eq. 7's contact forces ``lambda`` hold the robot on its stance feet; on a slope
or a step they push along the ground as well as into it. A foot holds only
while its force lies inside the friction cone about the ground's normal ``n``:
``|f - (f . n) n| <= mu (f . n)``. :func:`friction_ratio` returns the largest
``|f_t| / f_n`` over the stance feet, the friction coefficient the plan needs;
the daemon reports it and raises a status flag when it passes the configured
coefficient (or a foot would have to pull).
"""

from __future__ import annotations

import math
from itertools import compress

import numpy as np

from lddaemon.core import robot

# A normal force below this [N] counts as pulling (or no load): the ratio is infinite.
MIN_NORMAL_FORCE = 1e-3
# Unit ground normals (4, 3) at the feet without a height map: vertical.
FLAT_NORMALS = np.tile([0.0, 0.0, 1.0], (robot.NUM_LEGS, 1))


def friction_ratio(lam_W: np.ndarray, stance: np.ndarray, normals_W: np.ndarray) -> float:
    """Largest ``|f_t| / f_n`` over the stance feet (0 with none).

    ``lam_W`` (4, 3) [N] contact forces on the feet in W; ``stance`` (4,) bool;
    ``normals_W`` (4, 3) unit ground normals at the feet. ``inf`` if a stance
    foot's normal force is below MIN_NORMAL_FORCE.
    """
    on = np.asarray(stance, dtype=bool).tolist()
    return friction_need(compress(np.asarray(lam_W, dtype=float).tolist(), on),
                         compress(np.asarray(normals_W, dtype=float).tolist(), on))


def friction_need(forces, normals) -> float:
    """:func:`friction_ratio` of feet all in stance: ``forces`` and ``normals`` iterables of
    float triples [N], [1] (W). Scalar floats: numpy's masking, einsum and norm on (4, 3)
    cost several times the arithmetic (this runs every tick, and a dozen times in a
    redistribution's bisection, force_distribution)."""
    worst = 0.0
    for (fx, fy, fz), (nx, ny, nz) in zip(forces, normals, strict=True):
        fn = fx * nx + fy * ny + fz * nz
        if fn < MIN_NORMAL_FORCE:
            return float("inf")
        tx, ty, tz = fx - fn * nx, fy - fn * ny, fz - fn * nz
        ratio = math.sqrt(tx * tx + ty * ty + tz * tz) / fn
        if not ratio <= worst:  # a nan propagates, as np.max would
            worst = ratio
    return worst
