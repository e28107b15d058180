"""Perceived terrain as a regular height grid (pure numpy, world frame W).

A :class:`HeightMap` stores ground heights ``z`` [m] of W on a grid aligned
with the x and y axes of W: cell ``(i, j)`` (row i along y, column j along
x) is at ``origin + (j, i) * resolution``. Between cells the height is
bilinear; outside the grid the nearest border cell is used.
"""

from __future__ import annotations

import functools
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

    def height_at(self, xy) -> np.ndarray | float:
        """Bilinear ground height [m] at ``xy`` (..., 2) [m] of W."""
        gx, gy = self._grid_coords(xy)
        ny, nx = self.heights.shape
        # gx, gy >= 0: truncation is the floor
        j0 = np.minimum(gx.astype(np.intp), nx - 2)
        i0 = np.minimum(gy.astype(np.intp), ny - 2)
        fx, fy = gx - j0, gy - i0
        h = self._flat
        k = i0 * nx + j0
        z = ((1 - fx) * (1 - fy) * h[k] + fx * (1 - fy) * h[k + 1]
             + (1 - fx) * fy * h[k + nx] + fx * fy * h[k + nx + 1])
        return float(z) if np.ndim(z) == 0 else z

    def normal_at(self, xy) -> np.ndarray:
        """Unit ground normals (N, 3) in W at points ``xy`` (N, 2) [m], from central
        differences of the height over one cell."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        d = self.resolution
        h = self.height_at(np.concatenate([xy + (d, 0.0), xy - (d, 0.0), xy + (0.0, d), xy - (0.0, d)]))
        n = len(xy)
        gx, gy = (h[:n] - h[n:2 * n]) / (2.0 * d), (h[2 * n:3 * n] - h[3 * n:]) / (2.0 * d)
        normal = np.stack([-gx, -gy, np.ones(n)], axis=1)
        return normal / np.linalg.norm(normal, axis=1, keepdims=True)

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
