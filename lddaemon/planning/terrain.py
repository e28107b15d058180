"""Perceived terrain as a regular height grid (pure numpy, world frame W).

A :class:`HeightMap` stores ground heights ``z`` [m] of W on a grid aligned
with the x and y axes of W: cell ``(i, j)`` (row i along y, column j along
x) is at ``origin + (j, i) * resolution``. Between cells the height is
bilinear; outside the grid the nearest border cell is used.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

PATCH_SAMPLES = 5  # samples per side of the foot patch


@dataclass(frozen=True)
class HeightMap:
    """``origin`` (2,) [m] xy of cell (0, 0) in W; ``resolution`` [m]; ``heights`` (ny, nx) [m].

    ``view``: None, or a planar rigid motion (to (2,), from (2,), theta [rad])
    through which queries are seen: a point ``p`` is looked up at ``to + R(theta)
    (p - from)`` of W (:meth:`seen_through`; a planner whose reference has
    drifted from the robot looks up the ground where the robot will step).
    """

    origin: np.ndarray
    resolution: float
    heights: np.ndarray
    view: tuple | None = None

    def seen_through(self, view) -> HeightMap:
        """This map with its queries seen through ``view`` (see the class docstring)."""
        return HeightMap(self.origin, self.resolution, self.heights, view)

    def __post_init__(self):
        h = np.asarray(self.heights, dtype=float)
        if h.ndim != 2 or min(h.shape) < 2:
            raise ValueError(f"heights must be a 2-D grid of at least 2x2, got shape {h.shape}")
        if not self.resolution > 0.0:
            raise ValueError(f"resolution must be > 0, got {self.resolution}")
        object.__setattr__(self, "heights", h)
        object.__setattr__(self, "origin", np.asarray(self.origin, dtype=float).reshape(2))
        object.__setattr__(self, "_flat", h.ravel())  # for the lookups' flat indexing

    def __getstate__(self) -> dict:
        # Sent to the planner process at every replanning: without what is derived from
        # the heights (the flat view, the cached gradient), half the bytes.
        state = self.__dict__.copy()
        state.pop("_flat", None)
        state.pop("_gradient", None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        object.__setattr__(self, "_flat", self.heights.ravel())

    @classmethod
    def flat(cls, z: float = 0.0, center=(0.0, 0.0), size: float = 4.0,
             resolution: float = 0.01) -> HeightMap:
        n = int(round(size / resolution)) + 1
        origin = np.asarray(center, dtype=float) - 0.5 * size
        return cls(origin, resolution, np.full((n, n), float(z)))

    def _grid_coords(self, xy) -> tuple[np.ndarray, np.ndarray]:
        xy = np.asarray(xy, dtype=float)
        x, y = xy[..., 0], xy[..., 1]
        if self.view is not None:
            to, frm, theta = self.view
            c, s = np.cos(theta), np.sin(theta)
            x, y = x - frm[0], y - frm[1]
            x, y = to[0] + c * x - s * y, to[1] + s * x + c * y
        ny, nx = self.heights.shape
        # np.minimum(np.maximum()): what np.clip computes, without its wrapper's cost
        gx = np.minimum(np.maximum((x - self.origin[0]) / self.resolution, 0.0), nx - 1.0)
        gy = np.minimum(np.maximum((y - self.origin[1]) / self.resolution, 0.0), ny - 1.0)
        return gx, gy

    def _cells(self, xy):
        """Flat index ``k`` of the lower-left cell corner and the bilinear weights
        (w00, w10, w01, w11) of its corners k, k + 1, k + nx, k + nx + 1 at ``xy`` (..., 2)."""
        gx, gy = self._grid_coords(xy)
        ny, nx = self.heights.shape
        # gx, gy >= 0: truncation is the floor
        j0 = np.minimum(gx.astype(np.intp), nx - 2)
        i0 = np.minimum(gy.astype(np.intp), ny - 2)
        fx, fy = gx - j0, gy - i0
        ex, ey = 1 - fx, 1 - fy
        return i0 * nx + j0, (ex * ey, fx * ey, ex * fy, fx * fy)

    def height_at(self, xy) -> np.ndarray | float:
        """Bilinear ground height [m] at ``xy`` (..., 2) [m] of W."""
        k, (w00, w10, w01, w11) = self._cells(xy)
        h, nx = self._flat, self.heights.shape[1]
        z = w00 * h[k] + w10 * h[k + 1] + w01 * h[k + nx] + w11 * h[k + nx + 1]
        return float(z) if np.ndim(z) == 0 else z

    def _corners(self, xy) -> tuple[np.ndarray, ...]:
        """The four grid heights [m] around ``xy`` (..., 2) [m] of W."""
        k, _ = self._cells(xy)
        h, nx = self._flat, self.heights.shape[1]
        return h[k], h[k + 1], h[k + nx], h[k + nx + 1]

    def ceiling_at(self, xy) -> np.ndarray | float:
        """The highest of the four grid heights [m] around ``xy`` (..., 2) [m] of W: a bound
        on the ground anywhere in the cell (for clearance checks), where :meth:`height_at`
        blends a block's top into the floor across the cell its face crosses."""
        a, b, c, d = self._corners(xy)
        z = np.maximum(np.maximum(a, b), np.maximum(c, d))
        return float(z) if np.ndim(z) == 0 else z

    def floor_at(self, xy) -> np.ndarray | float:
        """The lowest of the four grid heights [m] around ``xy`` (..., 2) [m] of W: where a
        pit's floor reaches into the cell (the bilinear height there is neither top nor floor)."""
        a, b, c, d = self._corners(xy)
        z = np.minimum(np.minimum(a, b), np.minimum(c, d))
        return float(z) if np.ndim(z) == 0 else z

    @functools.cached_property
    def _gradient(self) -> list[tuple[float, float]]:
        """(dz/dx, dz/dy) [m/m] per cell, in the flat order of ``heights``: central
        differences over one cell, one-sided at the border (where the lookups clamp).
        Computed once per map (the friction check asks for the normals under the feet
        every tick), as floats for :meth:`normal_at`."""
        h, d = self.heights, self.resolution
        g = np.empty((*h.shape, 2))
        for axis in (1, 0):  # x along the columns, y along the rows
            ahead = np.take(h, np.r_[1:h.shape[axis], h.shape[axis] - 1], axis=axis)
            behind = np.take(h, np.r_[0, 0:h.shape[axis] - 1], axis=axis)
            g[..., 1 - axis] = (ahead - behind) / (2.0 * d)
        return [tuple(row) for row in g.reshape(-1, 2).tolist()]

    def normal_at(self, xy) -> np.ndarray:
        """Unit ground normals (N, 3) in W at points ``xy`` (N, 2) [m]: the height's
        gradient from central differences over one cell at the cells (:attr:`_gradient`),
        bilinear between them (in the interior the same as the central differences of the
        bilinear height at ``xy``, to rounding); through a view, turned with the queries.

        On Python floats, point by point, for the few points of a tick (the feet):
        numpy's per-operation cost on four points is larger than the arithmetic. The cell
        and its weights are those of :meth:`_cells`.
        """
        g, (ny, nx) = self._gradient, self.heights.shape
        ox, oy = self.origin.tolist()
        res = self.resolution
        view = self.view
        if view is not None:
            (tx, ty), (fx0, fy0) = np.asarray(view[0], dtype=float).tolist(), \
                np.asarray(view[1], dtype=float).tolist()
            c, s = math.cos(view[2]), math.sin(view[2])
        normals = []
        for x, y in np.asarray(xy, dtype=float).reshape(-1, 2).tolist():
            if view is not None:
                x, y = x - fx0, y - fy0
                x, y = tx + c * x - s * y, ty + s * x + c * y
            gx = min(max((x - ox) / res, 0.0), nx - 1.0)
            gy = min(max((y - oy) / res, 0.0), ny - 1.0)
            j0, i0 = min(int(gx), nx - 2), min(int(gy), ny - 2)
            fx, fy = gx - j0, gy - i0
            ex, ey = 1 - fx, 1 - fy
            k = i0 * nx + j0
            (a0, b0), (a1, b1), (a2, b2), (a3, b3) = g[k], g[k + 1], g[k + nx], g[k + nx + 1]
            w00, w10, w01, w11 = ex * ey, fx * ey, ex * fy, fx * fy
            dzx = w00 * a0 + w10 * a1 + w01 * a2 + w11 * a3
            dzy = w00 * b0 + w10 * b1 + w01 * b2 + w11 * b3
            if view is not None:  # along the query's axes: R(theta)^T grad
                dzx, dzy = c * dzx + s * dzy, -s * dzx + c * dzy
            n = math.sqrt(dzx * dzx + dzy * dzy + 1.0)
            normals.append((-dzx / n, -dzy / n, 1.0 / n))
        return np.array(normals).reshape(-1, 3)

    def measures(self, xy, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Ground measures at points ``xy`` (N, 2) [m], from one batched lookup (the foothold
        search's cost, evaluated for every candidate at every replanning):

        * ``z`` (N,) [m] height;
        * ``slope`` (N,) [m/m] |grad z|, central differences over one cell;
        * ``roughness`` (N,) [m] std of the heights on a square of half-size
          ``radius`` [m] about their least-squares plane;
        * ``edge`` (N,) [m] the largest height drop or rise from the centre on that
          square: large near a step, a gap or a peak, where a foot may slip off.
        """
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        N, d = len(xy), self.resolution
        off, projection = _patch(float(radius))
        pts = np.concatenate([xy, xy + (d, 0.0), xy - (d, 0.0), xy + (0.0, d), xy - (0.0, d),
                              (xy[:, None, :] + off[None]).reshape(-1, 2)])
        h = self.height_at(pts)
        z = h[:N]
        slope = np.hypot(h[N:2 * N] - h[2 * N:3 * N], h[3 * N:4 * N] - h[4 * N:5 * N]) / (2.0 * d)
        patch = h[5 * N:].reshape(N, len(off))
        roughness = (patch - patch @ projection).std(axis=1)
        edge = np.max(np.abs(patch - z[:, None]), axis=1)
        return z, slope, roughness, edge


@functools.lru_cache(maxsize=8)
def _patch(radius: float, n: int = PATCH_SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """(n*n, 2) offsets [m] of a square of half-size ``radius``, and the (n*n, n*n) matrix
    that projects heights on them onto their least-squares plane."""
    s = np.linspace(-radius, radius, n)
    X, Y = np.meshgrid(s, s)
    off = np.stack([X.ravel(), Y.ravel()], axis=1)
    A = np.column_stack([np.ones(len(off)), off])
    return off, (A @ np.linalg.pinv(A)).T
