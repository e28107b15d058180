"""Ground measures of the height map against analytic surfaces."""

from __future__ import annotations

import numpy as np
import pytest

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


# Normals from the precomputed cell gradients against the central differences of the
# bilinear height at the points themselves (the formula used before issue 16): the same
# in the interior, to rounding.
NORMAL_TOL = 1e-12


def _normals_by_differences(hm: HeightMap, xy: np.ndarray) -> np.ndarray:
    d, n = hm.resolution, len(xy)
    h = hm.height_at(np.concatenate([xy + (d, 0.0), xy - (d, 0.0), xy + (0.0, d), xy - (0.0, d)]))
    gx, gy = (h[:n] - h[n:2 * n]) / (2.0 * d), (h[2 * n:3 * n] - h[3 * n:]) / (2.0 * d)
    normal = np.stack([-gx, -gy, np.ones(n)], axis=1)
    return normal / np.linalg.norm(normal, axis=1, keepdims=True)


def test_normals_match_central_differences_of_the_bilinear_height():
    rng = np.random.default_rng(3)
    hm = grid(lambda x, y: 0.02 * np.sin(7 * x) * np.cos(5 * y) + 0.01 * rng.normal(size=x.shape))
    xy = rng.uniform(-0.48, 0.48, (200, 2))  # more than one cell from the border
    np.testing.assert_allclose(hm.normal_at(xy), _normals_by_differences(hm, xy), atol=NORMAL_TOL)
    # Through a turned view the normals are the map's, turned with the queries (the
    # differences along turned axes of a bilinear map are not, but for a plane).
    plane = grid(lambda x, y: 0.1 * x - 0.3 * y)
    seen = plane.seen_through((np.array([0.05, -0.02]), np.array([0.01, 0.03]), 0.4))
    xy = rng.uniform(-0.3, 0.3, (200, 2))
    np.testing.assert_allclose(seen.normal_at(xy), _normals_by_differences(seen, xy), atol=NORMAL_TOL)


def test_heights_are_the_bilinear_formula_bit_for_bit():
    rng = np.random.default_rng(4)
    hm = grid(lambda x, y: 0.03 * rng.normal(size=x.shape))
    xy = rng.uniform(-0.6, 0.6, (500, 2))  # some outside: clamped to the border
    gx, gy = hm._grid_coords(xy)
    ny, nx = hm.heights.shape
    j0, i0 = np.minimum(gx.astype(np.intp), nx - 2), np.minimum(gy.astype(np.intp), ny - 2)
    fx, fy, h = gx - j0, gy - i0, hm.heights
    want = ((1 - fx) * (1 - fy) * h[i0, j0] + fx * (1 - fy) * h[i0, j0 + 1]
            + (1 - fx) * fy * h[i0 + 1, j0] + fx * fy * h[i0 + 1, j0 + 1])
    assert np.array_equal(hm.height_at(xy), want)


def test_the_ceiling_bounds_the_ground_in_each_cell_where_the_bilinear_height_blends_a_face():
    """A 4 cm block from x = 0.105 m (its face inside the cell 0.10-0.12 of a 2 cm map):
    at x = 0.102 the bilinear height is 0.4 mm, the ceiling the block's top; both agree
    away from the face, and the ceiling is never below the bilinear height."""
    hm = grid(lambda x, y: np.where(x >= 0.105, 0.04, 0.0), res=0.02)
    assert hm.height_at((0.102, 0.0)) < 0.005 and hm.ceiling_at((0.102, 0.0)) == 0.04
    assert hm.ceiling_at((0.05, 0.0)) == 0.0 and hm.ceiling_at((0.2, 0.0)) == 0.04
    xy = np.random.default_rng(2).uniform(-0.6, 0.6, (500, 2))
    assert np.all(hm.ceiling_at(xy) >= hm.height_at(xy) - 1e-15)  # the weights sum to 1 to rounding


def test_the_floor_shows_a_pit_reaching_into_a_cell():
    """A pit 20 cm deep from x = 0.105 m on a 2 cm map: at x = 0.102 the bilinear height is
    still near the top, the floor the pit's; never above the bilinear height."""
    hm = grid(lambda x, y: np.where(x >= 0.105, -0.2, 0.0), res=0.02)
    assert hm.height_at((0.102, 0.0)) > -0.03 and hm.floor_at((0.102, 0.0)) == pytest.approx(-0.2)
    assert hm.floor_at((0.05, 0.0)) == 0.0 and hm.floor_at((0.2, 0.0)) == pytest.approx(-0.2)
    xy = np.random.default_rng(3).uniform(-0.6, 0.6, (500, 2))
    assert np.all(hm.floor_at(xy) <= hm.height_at(xy) + 1e-15)


def test_a_pickled_map_is_the_same_map_without_its_derived_arrays():
    import pickle

    rng = np.random.default_rng(8)
    hm = grid(lambda x, y: 0.02 * rng.normal(size=x.shape))
    hm.normal_at(np.zeros((1, 2)))  # caches the gradient
    data = pickle.dumps(hm.seen_through((np.zeros(2), np.ones(2), 0.3)))
    back = pickle.loads(data)
    assert len(data) < 1.2 * hm.heights.nbytes  # the heights once
    xy = rng.uniform(-0.6, 0.6, (50, 2))
    assert np.array_equal(back.height_at(xy), hm.seen_through(back.view).height_at(xy))
    assert np.array_equal(pickle.loads(pickle.dumps(hm)).normal_at(xy), hm.normal_at(xy))
