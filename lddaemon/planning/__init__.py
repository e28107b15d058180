"""Trajectory generation for the LittleDog crawl (paper section IV), pure numpy.

* :mod:`.params`: :class:`PlannerConfig` (``config/planner.yaml``).
* :mod:`.terrain`: :class:`HeightMap`, perceived ground heights.
* :mod:`.footholds`: crawl step sequence [LH, LF, RH, RF] and foothold search.
* :mod:`.gait`: where the pairs step: toward a target pose, from the measured stance.
* :mod:`.cog`: the line-based COG planner (IV.B, seven steps).
* :mod:`.splines`: quintic segments.
* :mod:`.swing`: swing foot trajectories over the terrain's convex hull.
* :mod:`.references`: :func:`plan_walk` -> :class:`WalkPlan` -> :class:`Reference`.

See ``docs/planning.md``.
"""

from lddaemon.planning.params import PlannerConfig
from lddaemon.planning.references import (
    Reference,
    WalkPlan,
    generalized_reference,
    plan_to_goal,
    plan_walk,
    standing_stance,
)
from lddaemon.planning.terrain import HeightMap

__all__ = ["HeightMap", "PlannerConfig", "Reference", "WalkPlan", "generalized_reference",
           "plan_to_goal", "plan_walk", "standing_stance"]
