"""Perceived terrain as a regular height grid (pure numpy, world frame W).

A :class:`HeightMap` stores ground heights ``z`` [m] of W on a grid aligned
with the x and y axes of W: cell ``(i, j)`` (row i along y, column j along
x) is at ``origin + (j, i) * resolution``. Between cells the height is
bilinear; outside the grid the nearest border cell is used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class HeightMap:
    """``origin`` (2,) [m] xy of cell (0, 0) in W; ``resolution`` [m]; ``heights`` (ny, nx) [m]."""

    origin: np.ndarray
    resolution: float
    heights: np.ndarray

    def __post_init__(self):
        h = np.asarray(self.heights, dtype=float)
        if h.ndim != 2 or min(h.shape) < 2:
            raise ValueError(f"heights must be a 2-D grid of at least 2x2, got shape {h.shape}")
        if not self.resolution > 0.0:
            raise ValueError(f"resolution must be > 0, got {self.resolution}")
        object.__setattr__(self, "heights", h)
        object.__setattr__(self, "origin", np.asarray(self.origin, dtype=float).reshape(2))

    @classmethod
    def flat(cls, z: float = 0.0, center=(0.0, 0.0), size: float = 4.0, resolution: float = 0.01) -> HeightMap:
        n = int(round(size / resolution)) + 1
        origin = np.asarray(center, dtype=float) - 0.5 * size
        return cls(origin, resolution, np.full((n, n), float(z)))

    def _grid_coords(self, xy) -> tuple[np.ndarray, np.ndarray]:
        xy = np.asarray(xy, dtype=float)
        ny, nx = self.heights.shape
        gx = np.clip((xy[..., 0] - self.origin[0]) / self.resolution, 0.0, nx - 1.0)
        gy = np.clip((xy[..., 1] - self.origin[1]) / self.resolution, 0.0, ny - 1.0)
        return gx, gy

    def height_at(self, xy) -> np.ndarray | float:
        """Bilinear ground height [m] at ``xy`` (..., 2) [m] of W."""
        gx, gy = self._grid_coords(xy)
        ny, nx = self.heights.shape
        j0 = np.minimum(np.floor(gx).astype(int), nx - 2)
        i0 = np.minimum(np.floor(gy).astype(int), ny - 2)
        fx, fy = gx - j0, gy - i0
        h = self.heights
        z = ((1 - fx) * (1 - fy) * h[i0, j0] + fx * (1 - fy) * h[i0, j0 + 1]
             + (1 - fx) * fy * h[i0 + 1, j0] + fx * fy * h[i0 + 1, j0 + 1])
        return float(z) if np.ndim(z) == 0 else z

    def slope_at(self, xy) -> float:
        """Ground slope |grad z| [m/m] at ``xy`` (2,), central differences over one cell."""
        d = self.resolution
        x, y = float(xy[0]), float(xy[1])
        gx = (self.height_at((x + d, y)) - self.height_at((x - d, y))) / (2 * d)
        gy = (self.height_at((x, y + d)) - self.height_at((x, y - d))) / (2 * d)
        return float(np.hypot(gx, gy))

    def patch(self, xy, radius: float, n: int = 5) -> np.ndarray:
        """Heights (n*n,) [m] sampled on a square of half-size ``radius`` [m] around ``xy``."""
        s = np.linspace(-radius, radius, n)
        X, Y = np.meshgrid(float(xy[0]) + s, float(xy[1]) + s)
        return self.height_at(np.stack([X.ravel(), Y.ravel()], axis=1))

    def roughness_at(self, xy, radius: float) -> float:
        """Roughness [m]: std of heights about their best plane in the foot patch (radius [m])."""
        s = np.linspace(-radius, radius, 5)
        X, Y = np.meshgrid(s, s)
        z = self.patch(xy, radius, 5)
        A = np.stack([np.ones(z.size), X.ravel(), Y.ravel()], axis=1)
        coef, *_ = np.linalg.lstsq(A, z, rcond=None)
        return float(np.std(z - A @ coef))

    def edge_at(self, xy, radius: float) -> float:
        """Edge measure [m]: largest height drop or rise from the centre within ``radius`` [m].

        Large near a step, a gap or a peak: a foot placed there may slip off.
        """
        z0 = self.height_at(xy)
        return float(np.max(np.abs(self.patch(xy, radius, 5) - z0)))
