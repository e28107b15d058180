"""The friction the predicted contact forces need, against the ground's normal."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lddaemon.control.friction import friction_ratio
from lddaemon.planning.terrain import HeightMap

STANCE = np.array([True, True, True, False])


def slope_map(deg: float) -> HeightMap:
    """A plane rising along x at ``deg`` degrees."""
    hm = HeightMap.flat(0.0, size=1.0, resolution=0.01)
    xs = hm.origin[0] + hm.resolution * np.arange(hm.heights.shape[1])
    return HeightMap(hm.origin, hm.resolution, np.tile(math.tan(math.radians(deg)) * xs,
                                                        (hm.heights.shape[0], 1)))


@pytest.mark.parametrize("deg", [0.0, 10.0, 15.0])
def test_weight_carried_vertically_on_a_slope_needs_its_tangent(deg):
    """Vertical forces on a plane of slope theta need mu = tan(theta) (the robot standing
    still on the incline): the check must see the slope through the map's normals."""
    normals = slope_map(deg).normal_at(np.zeros((4, 2)))
    lam = np.tile([0.0, 0.0, 9.0], (4, 1))
    # central differences of a plane are exact up to rounding
    assert friction_ratio(lam, STANCE, normals) == pytest.approx(math.tan(math.radians(deg)), abs=1e-9)


def test_a_pulling_foot_needs_infinite_friction_and_a_swing_foot_is_ignored():
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    lam = np.array([[1.0, 0.0, 5.0], [0.0, 0.0, 5.0], [0.0, 0.0, 5.0], [100.0, 0.0, -5.0]])
    assert friction_ratio(lam, STANCE, normals) == pytest.approx(0.2)
    lam[2, 2] = -1.0
    assert friction_ratio(lam, STANCE, normals) == math.inf
    assert friction_ratio(lam, np.zeros(4, dtype=bool), normals) == 0.0


# Against the array formula (einsum, norm) the scalar loop differs by rounding only.
RATIO_TOL = 1e-12


def test_ratio_matches_the_array_formula():
    rng = np.random.default_rng(5)
    for _ in range(200):
        lam = rng.normal(size=(4, 3)) + [0.0, 0.0, 6.0]
        normals = rng.normal(size=(4, 3)) * 0.2 + [0.0, 0.0, 1.0]
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        stance = rng.random(4) < 0.8
        f, n = lam[stance], normals[stance]
        fn = np.einsum("ij,ij->i", f, n)
        want = (0.0 if len(f) == 0 else math.inf if np.any(fn < 1e-3)
                else float(np.max(np.linalg.norm(f - fn[:, None] * n, axis=1) / fn)))
        assert friction_ratio(lam, stance, normals) == pytest.approx(want, rel=RATIO_TOL, abs=RATIO_TOL)
