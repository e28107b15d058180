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

import numpy as np

# A normal force below this [N] counts as pulling (or no load): the ratio is infinite.
MIN_NORMAL_FORCE = 1e-3


def friction_ratio(lam_W: np.ndarray, stance: np.ndarray, normals_W: np.ndarray) -> float:
    """Largest ``|f_t| / f_n`` over the stance feet (0 with none).

    ``lam_W`` (4, 3) [N] contact forces on the feet in W; ``stance`` (4,) bool;
    ``normals_W`` (4, 3) unit ground normals at the feet. ``inf`` if a stance
    foot's normal force is below MIN_NORMAL_FORCE.
    """
    f = np.asarray(lam_W, dtype=float)[stance]
    if len(f) == 0:
        return 0.0
    n = np.asarray(normals_W, dtype=float)[stance]
    fn = np.einsum("ij,ij->i", f, n)
    ft = np.linalg.norm(f - fn[:, None] * n, axis=1)
    if np.any(fn < MIN_NORMAL_FORCE):
        return float("inf")
    return float(np.max(ft / fn))
