"""Scenarios: the terrain around the robot, from ``config/scenarios/<name>.yaml``.

A scenario is a floor plane plus named terrain features. Every piece of
terrain says whether it is *perceived*: only perceived terrain goes into the
heightmap published to the daemon (LD_HEIGHTMAP); an unperceived obstacle is
physically there and invisible to the controller (the paper's test, V.A).

World frame W: x forward (walking direction), y left, z up; the robot starts
near the origin facing +x unless ``start`` says otherwise. Lengths [m].
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from lddaemon.core import config
from lddaemon.core.robot import CONFIG_DIR

SCENARIO_DIR = CONFIG_DIR / "scenarios"


@dataclass(frozen=True)
class FloorConfig:
    z: float  # floor height at x = 0 [m]
    slope_deg: float  # incline, uphill towards +x (the plane is rotated about y)
    perceived: bool


@dataclass(frozen=True)
class BoxFeature:
    """An axis-aligned (up to yaw) block from z = base to z = base + height."""

    type: Literal["box"]
    x: float  # centre [m]
    y: float
    length: float  # extent along x before yaw [m]
    width: float  # extent along y [m]
    height: float  # [m]
    base: float  # z of the bottom face [m]
    yaw_deg: float
    perceived: bool

    def __post_init__(self):
        if min(self.length, self.width, self.height) <= 0:
            raise ValueError(f"box sizes must be > 0, got {self.length, self.width, self.height}")


@dataclass(frozen=True)
class CylinderFeature:
    """A log lying on the ground, axis along y before yaw."""

    type: Literal["cylinder"]
    x: float
    y: float
    z: float  # axis height [m] (below the radius: partly buried)
    radius: float
    length: float
    yaw_deg: float
    perceived: bool

    def __post_init__(self):
        if self.radius <= 0 or self.length <= 0:
            raise ValueError(
                f"cylinder radius and length must be > 0, got {self.radius, self.length}"
            )


@dataclass(frozen=True)
class RocksFeature:
    """A seeded random heightfield: smoothed noise, 0 at its border, up to max_height."""

    type: Literal["rocks"]
    x: float  # centre [m]
    y: float
    length: float  # along x [m]
    width: float  # along y [m]
    max_height: float  # [m]
    cell: float  # grid spacing [m]
    smoothing: int  # box-filter passes (larger: rounder rocks)
    seed: int
    perceived: bool

    def __post_init__(self):
        if min(self.length, self.width, self.max_height, self.cell) <= 0:
            raise ValueError("rocks length, width, max_height and cell must be > 0")


@dataclass(frozen=True)
class ScatterFeature:
    """``count`` seeded random blocks (height and square side drawn uniformly)."""

    type: Literal["scatter"]
    seed: int
    count: int
    x_range: tuple[float, float]
    y_range: tuple[float, float]
    height_range: tuple[float, float]
    size_range: tuple[float, float]
    perceived: bool


Feature = BoxFeature | CylinderFeature | RocksFeature | ScatterFeature


@dataclass(frozen=True)
class StartConfig:
    x: float  # trunk start position in W [m] (z: feet placed on the terrain)
    y: float
    yaw_deg: float


@dataclass(frozen=True)
class HeightmapConfig:
    x_min: float
    x_max: float
    y_min: float
    y_max: float
    resolution: float  # [m]

    def __post_init__(self):
        if self.resolution <= 0 or self.x_max <= self.x_min or self.y_max <= self.y_min:
            raise ValueError("heightmap needs resolution > 0 and max > min")


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    floor: FloorConfig
    features: dict[str, Feature]
    start: StartConfig
    heightmap: HeightmapConfig

    @property
    def perceived_anything(self) -> bool:
        """A heightmap is published only if some terrain is perceived."""
        return self.floor.perceived or any(f.perceived for f in self.features.values())


def scenario_names() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def load_scenario(name: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load ``config/scenarios/<name>.yaml`` (or a path) strictly.

    ``overrides`` are dotted keys, e.g. ``{"features.obstacle.height": 0.05}``.
    """
    p = Path(name)
    path = p if p.suffix in (".yaml", ".yml") and p.exists() else SCENARIO_DIR / f"{name}.yaml"
    if not path.exists():
        raise config.ConfigError(f"{path}: no such scenario (known: {scenario_names()})")
    return config.load(Scenario, path, overrides)
