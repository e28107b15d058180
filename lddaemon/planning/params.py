"""Planner parameters (loaded from ``config/planner.yaml`` by :func:`lddaemon.config.load`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields


@dataclass(frozen=True)
class PlannerConfig:
    """Crawl, COG planner (paper IV.B) and swing parameters. SI units.

    No defaults: every value comes from ``config/planner.yaml`` (one source).

    Paper parameters: ``m_s`` [m] static stability margin; ``g`` [s] gain of
    the velocity dependent margin ``m = m_s - g |v_x|`` and of the sway
    boundary condition ``|v_y| = |v_x| (1 - g |v_x| / m_s)``. The desired
    speed v-bar_x is an operator parameter (``config/daemon.yaml``
    ``behaviour.speed_mps``), passed to the planner with each plan.

    Step sequence: ``step_length`` [m] forward advance of each foot per crawl
    cycle; nominal foot rectangle relative to the trunk origin, ``stance_length``
    [m] (front-hind foot distance) and ``stance_width`` [m] (left-right);
    ``trunk_height`` [m] trunk origin above the mean foot-centre height;
    ``trunk_tilt_gain`` fraction of the stance feet's plane slope the trunk's
    pitch and roll follow (:mod:`lddaemon.planning.attitude`; 0: level trunk),
    at most ``max_trunk_tilt_deg`` [deg].

    Stepping (:mod:`lddaemon.planning.gait`): ``lateral_step_length`` [m]
    sideways advance per crawl cycle; ``turn_step_deg`` [deg] yaw per crawl
    cycle; ``turn_toward_goal_m`` [m] beyond this distance the robot faces its
    goal, nearer it steps onto the goal pose holonomically; ``horizon_pairs``
    pairs planned at each replanning, the last of them closing into a square
    stance (at least 3: the COG plan of pair 0 needs the diagonal of pair 1);
    ``drift_step_m`` [m] and ``drift_turn_deg`` [deg]: the most by which the
    drift of the robot from its reference taken out changes per replanning (a
    fast correction, from a foot that slid off an unperceived edge, swings
    the plan round; docs/planning.md); ``swing_aim_max_m`` [m] the most a
    swing foot's target is moved to aim it from the trunk as estimated rather
    than from the reference trunk; ``stance_measured_max_m`` [m]: a stance foot
    measured within this of its reference after its touch-down stands there in the
    plan (the stance legs follow the real feet); one farther off (caught on a
    face, sliding off an edge) keeps its foothold.

    Timing: ``swing_min_duration`` [s] shortest swing of one leg; ``swing_max_accel``
    [m/s^2] the most a swing foot accelerates along each axis, which lengthens a swing
    that lifts high or steps far (:meth:`~lddaemon.planning.swing.SwingTrajectory.min_duration`;
    0: off, the swing's time is the COG plan's alone; docs/planning.md, "Swing time");
    ``four_leg_min_duration`` [s] shortest four-leg support between pairs;
    ``load_transfer_s`` [s] four-leg support between a pair's hind touch-down and its
    front lift-off (where the COG allows and both swings keep ``swing_min_duration``),
    and the time over which a foot's load ramps up after its touch-down and down before
    its lift-off in every four-leg support (0: the paper's split, the load switched in
    one tick; docs/planning.md, "Load transfer");
    ``start_stop_min_duration`` [s] shortest start (rest -> first SI) and stop
    (last SO -> rest) segment.

    Swing: ``swing_clearance`` [m] vertical clearance of the foot sphere over
    the convex hull of the terrain profile while the foot moves horizontally;
    ``swing_lift_fraction`` (0..0.5) fraction of the swing spent lifting (and
    as much lowering), ``swing_lift_fraction_flat`` the same where the map shows
    flat ground (perceived relief at most ``swing_flat_relief``);
    ``swing_move_delay`` (0.5..1) fraction of the lift phase before the foot
    starts moving horizontally (1: straight up, across, straight down),
    ``swing_move_delay_relief`` the same over perceived relief of more than
    ``swing_relief`` [m] (:func:`~lddaemon.planning.swing.perceived_relief`);
    ``swing_step_height`` [m] least height of the swing top above the higher end where
    the perceived relief is at most ``swing_flat_relief`` [m] (the map shows flat ground,
    to its noise), the margin for unperceived obstacles;
    ``terrain_profile_samples`` samples of the profile.

    Foothold search (only with a height map): ``foothold_search_radius`` [m],
    ``foothold_search_step`` [m] candidate grid spacing, ``foothold_search_along``
    [m] reach of the coarser band of candidates ahead and behind, ``foot_patch_radius``
    [m] patch for roughness and edges; cost weights ``w_slope`` [1/(m/m)],
    ``w_roughness`` [1/m], ``w_edge`` [1/m], ``w_distance`` [1/m];
    ``max_foothold_cost`` candidates above it are rejected; ``shank_clearance`` [m]
    least height of a stance leg's lower leg above the ground.
    """

    m_s: float
    g: float
    step_length: float
    stance_length: float
    stance_width: float
    trunk_height: float
    trunk_tilt_gain: float
    max_trunk_tilt_deg: float
    lateral_step_length: float
    turn_step_deg: float
    turn_toward_goal_m: float
    horizon_pairs: int
    drift_step_m: float
    swing_aim_max_m: float
    stance_measured_max_m: float
    drift_turn_deg: float
    swing_min_duration: float
    swing_max_accel: float
    four_leg_min_duration: float
    load_transfer_s: float
    start_stop_min_duration: float
    swing_clearance: float
    swing_lift_fraction: float
    swing_lift_fraction_flat: float
    swing_move_delay: float
    swing_move_delay_relief: float
    swing_relief: float
    swing_step_height: float
    swing_flat_relief: float
    terrain_profile_samples: int
    foothold_search_radius: float
    foothold_search_step: float
    foothold_search_along: float
    foot_patch_radius: float
    w_slope: float
    w_roughness: float
    w_edge: float
    w_distance: float
    max_foothold_cost: float
    shank_clearance: float

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ValueError(f"{f.name} must be finite, got {value}")
        positive = ("step_length", "lateral_step_length", "turn_step_deg",
                    "stance_length", "stance_width", "trunk_height",
                    "swing_min_duration", "four_leg_min_duration", "start_stop_min_duration",
                    "foothold_search_step", "foot_patch_radius")
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("drift_step_m", "drift_turn_deg", "swing_aim_max_m", "stance_measured_max_m", "m_s", "g",
                     "load_transfer_s", "swing_max_accel",
                     "swing_clearance", "swing_step_height", "swing_flat_relief", "swing_relief",
                     "foothold_search_radius",
                     "foothold_search_along", "w_slope", "w_roughness", "w_edge", "w_distance",
                     "max_foothold_cost", "shank_clearance"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.m_s == 0.0 and self.g != 0.0:
            raise ValueError("m_s must be > 0 when g != 0 (sway boundary condition divides by m_s)")
        if not 0.0 <= self.trunk_tilt_gain <= 1.0:
            raise ValueError(f"trunk_tilt_gain must be in [0, 1], got {self.trunk_tilt_gain}")
        if not 0.0 <= self.max_trunk_tilt_deg < 90.0:
            raise ValueError(f"max_trunk_tilt_deg must be in [0, 90), got {self.max_trunk_tilt_deg}")
        for name in ("swing_lift_fraction", "swing_lift_fraction_flat"):
            if not 0.0 < getattr(self, name) < 0.5:
                raise ValueError(f"{name} must be in (0, 0.5), got {getattr(self, name)}")
        for name in ("swing_move_delay", "swing_move_delay_relief"):
            if not 0.5 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0.5, 1], got {getattr(self, name)}")
        if self.turn_toward_goal_m < 0.0:
            raise ValueError(f"turn_toward_goal_m must be >= 0, got {self.turn_toward_goal_m}")
        if self.horizon_pairs < 3:
            raise ValueError(f"horizon_pairs must be >= 3, got {self.horizon_pairs}")
        if self.terrain_profile_samples < 2:
            raise ValueError(f"terrain_profile_samples must be >= 2, got {self.terrain_profile_samples}")

    def margin(self, v_x: float) -> float:
        """Velocity dependent stability margin ``m = max(0, m_s - g |v_x|)`` [m] (step 3)."""
        return max(0.0, self.m_s - self.g * abs(v_x))

    def sway_speed(self, v_x: float) -> float:
        """Sway boundary speed ``|v_y| = max(0, |v_x| (1 - g |v_x| / m_s))`` [m/s] (step 4)."""
        if self.m_s == 0.0:
            return abs(v_x)
        return max(0.0, abs(v_x) * (1.0 - self.g * abs(v_x) / self.m_s))
