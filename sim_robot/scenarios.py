"""Scenarios: the terrain around the robot, from ``config/scenarios/<name>.yaml``.

A scenario is a floor plane plus named terrain features. Every piece of
terrain says whether it is *perceived*: only perceived terrain goes into the
heightmap published to the daemon (LD_HEIGHTMAP); an unperceived obstacle is
physically there and invisible to the controller (the paper's test, V.A).

World frame W: x forward (walking direction), y left, z up; the robot starts
near the origin facing +x unless ``start`` says otherwise. Lengths [m].

Every scenario has a goal, the trunk pose in W that tools and tests send the
robot to (:attr:`Scenario.goal_pose`): ``goal: {x, y, yaw_deg}`` as written, or
``goal: null`` for "``GOAL_PAST_M`` beyond the far end of the last feature
along x" (:meth:`Scenario.features_end_x`), at the start's y and yaw. The
computed form follows the geometry when a sweep overrides a size (a wider gap
moves the goal with its far edge). The heightmap must cover the ground around
the goal (``GOAL_CLEARANCE_M``), so the robot can stand there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from lddaemon.core import config
from lddaemon.core.robot import CONFIG_DIR

SCENARIO_DIR = CONFIG_DIR / "scenarios"
# A computed goal lies this far beyond the far end of the last feature [m] (issue 14).
GOAL_PAST_M = 0.3
# The heightmap must reach this far beyond the goal along x and to each side [m]: the
# stance around a trunk at the goal (feet at +-0.10 m along x, +-0.075 m across; planner
# stance_length / stance_width) plus a next step and a margin.
GOAL_CLEARANCE_M = (0.25, 0.15)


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

    def x_end(self) -> float:
        """Largest x [m] of the footprint (yawed rectangle)."""
        c, s = abs(math.cos(math.radians(self.yaw_deg))), abs(math.sin(math.radians(self.yaw_deg)))
        return self.x + 0.5 * (self.length * c + self.width * s)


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

    def x_end(self) -> float:
        """Largest x [m] of the footprint (axis along y before yaw)."""
        c, s = abs(math.cos(math.radians(self.yaw_deg))), abs(math.sin(math.radians(self.yaw_deg)))
        return self.x + self.radius * c + 0.5 * self.length * s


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

    def x_end(self) -> float:
        return self.x + 0.5 * self.length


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

    def x_end(self) -> float:
        """An upper bound of the blocks' largest x [m]: a centre at the end of x_range
        plus the half-diagonal of the largest block (any yaw)."""
        return self.x_range[1] + self.size_range[1] / math.sqrt(2.0)


@dataclass(frozen=True)
class RampFeature:
    """An inclined plank across the path: its top surface rises (``slope_deg`` > 0) or falls
    (< 0) linearly towards +x from height ``z`` at ``x`` over the run ``length``.

    Built as a box of thickness ``world.RAMP_THICKNESS`` pitched by ``slope_deg``; its
    end faces are perpendicular to the incline, so at the high end the box's lower edge
    reaches ``RAMP_THICKNESS * sin(slope)`` beyond the top surface, below it: put a
    plateau (a box up to the high end's height) there, or the floor at the low end, as
    ``slope_15`` does, and the surface is exactly the plane. No yaw: the incline is along x.
    """

    type: Literal["ramp"]
    x: float  # x of the ramp's start [m]
    y: float  # centre across [m]
    length: float  # horizontal run along x [m]
    width: float  # extent along y [m]
    z: float  # height of the top surface at x [m]
    slope_deg: float  # incline of the top surface, > 0 rising towards +x
    perceived: bool

    def __post_init__(self):
        if self.length <= 0 or self.width <= 0:
            raise ValueError(f"ramp length and width must be > 0, got {self.length, self.width}")
        if not 0.0 < abs(self.slope_deg) <= 45.0:
            raise ValueError(f"ramp slope_deg must be in [-45, 0) or (0, 45], got {self.slope_deg}")

    @property
    def z_end(self) -> float:
        """Height of the top surface at the end of the run, x + length [m]."""
        return self.z + self.length * math.tan(math.radians(self.slope_deg))

    def x_end(self) -> float:
        return self.x + self.length


@dataclass(frozen=True)
class GapFeature:
    """A gap of ``width`` along x between two platforms with their top at ``top``: the near
    platform from ``x_from`` to the near edge ``x``, the far one from ``x + width`` to
    ``x_to``, both ``across`` wide (along y) and standing on the floor, whose plane is the
    pit's bottom (``top - floor.z`` deep; Scenario checks that it is below ``top``).
    The gap is one number so a sweep can override it (``features.<name>.width``)."""

    type: Literal["gap"]
    x: float  # near edge [m]
    width: float  # gap along x [m]
    top: float  # platform top z [m]
    y: float  # centre across [m]
    across: float  # platform extent along y [m]
    x_from: float  # near platform's back end [m]
    x_to: float  # far platform's far end [m]
    perceived: bool

    def __post_init__(self):
        if self.width <= 0 or self.across <= 0:
            raise ValueError(f"gap width and across must be > 0, got {self.width, self.across}")
        if not self.x_from < self.x < self.x + self.width < self.x_to:
            raise ValueError(
                f"gap needs x_from < x < x + width < x_to, got {self.x_from}, {self.x}, "
                f"{self.x + self.width}, {self.x_to}"
            )

    def x_end(self) -> float:
        """The far edge of the gap (the far platform is the ground beyond it)."""
        return self.x + self.width


@dataclass(frozen=True)
class BlocksFeature:
    """A terrain board of square blocks (the LittleDog program's boards): a grid of
    ``cell``-sided blocks from ``base`` up to seeded heights drawn uniformly from
    ``height_range``, the board from ``x`` to ``x + length`` along x, ``width`` wide
    centred on ``y``. Both sizes must be whole multiples of ``cell``."""

    type: Literal["blocks"]
    x: float  # near edge of the board [m]
    y: float  # centre across [m]
    length: float  # along x [m]
    width: float  # along y [m]
    cell: float  # block side [m]
    base: float  # z of the blocks' bottom [m]
    height_range: tuple[float, float]  # block heights above base [m], drawn uniformly
    seed: int
    perceived: bool

    def __post_init__(self):
        if min(self.length, self.width, self.cell) <= 0:
            raise ValueError(f"blocks length, width and cell must be > 0, got "
                             f"{self.length, self.width, self.cell}")
        for name, size in (("length", self.length), ("width", self.width)):
            n = size / self.cell
            if abs(n - round(n)) > 1e-6:
                raise ValueError(f"blocks {name} {size} is not a whole number of cells {self.cell}")
        lo, hi = self.height_range
        if not 0.0 < lo <= hi:
            raise ValueError(f"blocks height_range needs 0 < low <= high, got {self.height_range}")

    @property
    def shape(self) -> tuple[int, int]:
        """Blocks along x and along y."""
        return round(self.length / self.cell), round(self.width / self.cell)

    def x_end(self) -> float:
        return self.x + self.length


Feature = (BoxFeature | CylinderFeature | RocksFeature | ScatterFeature | RampFeature | GapFeature
           | BlocksFeature)


@dataclass(frozen=True)
class StartConfig:
    x: float  # trunk start position in W [m] (z: feet placed on the terrain)
    y: float
    yaw_deg: float


@dataclass(frozen=True)
class GoalConfig:
    x: float  # trunk goal position in W [m]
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
    goal: GoalConfig | None  # None: GOAL_PAST_M beyond the last feature (module docstring)
    heightmap: HeightmapConfig

    def __post_init__(self):
        if self.goal is None and not self.features:
            raise ValueError("a scenario without features needs an explicit goal {x, y, yaw_deg}")
        for name, f in self.features.items():
            if isinstance(f, GapFeature):
                if self.floor.slope_deg != 0.0 or not self.floor.z < f.top:
                    raise ValueError(
                        f"feature {name}: a gap needs a level floor (the pit's bottom) below its "
                        f"top {f.top}, got floor z {self.floor.z}, slope {self.floor.slope_deg} deg"
                    )
        x, y, _ = self.goal_pose
        hm, (dx, dy) = self.heightmap, GOAL_CLEARANCE_M
        if not (hm.x_min <= x - dx and x + dx <= hm.x_max and hm.y_min <= y - dy and y + dy <= hm.y_max):
            raise ValueError(
                f"the heightmap x {hm.x_min}..{hm.x_max}, y {hm.y_min}..{hm.y_max} does not cover "
                f"the goal ({x:.3f}, {y:.3f}) +- {GOAL_CLEARANCE_M} m"
            )

    def features_end_x(self) -> float | None:
        """The largest x [m] of any feature's footprint (None without features)."""
        return max((f.x_end() for f in self.features.values()), default=None)

    @property
    def goal_pose(self) -> tuple[float, float, float]:
        """The goal (x [m], y [m], yaw [deg]) in W: ``goal`` as written, else
        ``GOAL_PAST_M`` beyond :meth:`features_end_x` at the start's y and yaw."""
        if self.goal is not None:
            return self.goal.x, self.goal.y, self.goal.yaw_deg
        return self.features_end_x() + GOAL_PAST_M, self.start.y, self.start.yaw_deg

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
