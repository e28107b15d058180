"""Ground measures of the height map against analytic surfaces."""

from __future__ import annotations

import numpy as np

from lddaemon.planning.terrain import HeightMap

# Bilinear interpolation of a plane is exact: rounding only.
PLANE_TOL = 1e-9


def grid(fn, size=1.0, res=0.01) -> HeightMap:
    n = int(round(size / res)) + 1
    xs = -0.5 * size + res * np.arange(n)
    X, Y = np.meshgrid(xs, xs)
    return HeightMap(np.array([-0.5 * size, -0.5 * size]), res, fn(X, Y))


def test_a_plane_has_its_slope_no_roughness_and_no_edge():
    hm = grid(lambda x, y: 0.1 * x + 0.2 * y)
    xy = np.array([[0.0, 0.0], [0.1, -0.13], [-0.2, 0.05]])
    z, slope, rough, edge = hm.measures(xy, 0.015)
    np.testing.assert_allclose(z, 0.1 * xy[:, 0] + 0.2 * xy[:, 1], atol=PLANE_TOL)
    np.testing.assert_allclose(slope, np.hypot(0.1, 0.2), atol=PLANE_TOL)
    np.testing.assert_allclose(rough, 0.0, atol=PLANE_TOL)
    np.testing.assert_allclose(edge, np.hypot(0.1, 0.2) * 0.015 * np.sqrt(2) * np.cos(
        np.arctan2(0.2, 0.1) - np.pi / 4), atol=1e-6)  # the square's far corner


def test_a_step_is_an_edge_near_it_only():
    hm = grid(lambda x, y: np.where(x > 0.1, 0.03, 0.0))
    _, _, rough, edge = hm.measures(np.array([[0.1, 0.0], [0.0, 0.0], [0.2, 0.0]]), 0.015)
    assert edge[0] > 0.02 and rough[0] > 0.005
    np.testing.assert_allclose(edge[1:], 0.0, atol=PLANE_TOL)
