"""Rerun dashboards of a LittleDog run: the entity tree and the views that show it.

Pure layout: this module only builds ``rerun.blueprint`` objects (no I/O).
:func:`blueprint` returns one blueprint with three tabs, the names in
:data:`DASHBOARDS`:

* ``overview``: the world in 3D (the robot drawn from the URDF twice, posed by what
  the daemon measures, VICON trunk and joint encoders, and by simulator truth; feet,
  support polygon, planned touch-down and trunk targets; the perceived height map, and
  apart from it the terrain as it is with the obstacles the daemon was not shown), the
  daemon's mode / planner phase / faults as state lanes, distance walked, forward speed
  and the foothold error at touch-down, on truth and as the daemon estimates it.
* ``legs``: one sub-tab per leg: joint angle q against its set point q_d,
  motor torque tau against the feedforward ff, per joint, with red marks where the
  robot flags the joint at a motion limit or its torque saturated; the three axes of
  the foot force sensor, measured against the force the daemon asked for.
* ``timing``: the daemon's compute time, wake-up lateness, tick period,
  robot state age, deadline misses / skipped ticks / watchdog freezes,
  dropped messages, the link's state and command loss and round trip, and the
  message rate per channel seen by the recorder.

The entity paths are defined here, next to the views that read them;
:mod:`lddaemon.telemetry.recorder` writes them (docs/telemetry.md has the table with
frames and units). tests/telemetry/test_recorder.py checks on a recorded walk that
every path a view refers to is written and every recorded series is shown.
"""

from __future__ import annotations

import rerun.blueprint as rrb

from lddaemon.core.robot import JOINTS, JOINTS_PER_LEG, LEGS, NUM_LEGS
from lddaemon.telemetry.robot_drawing import TRUNK_LINK

DASHBOARDS = ("overview", "legs", "timing")
AXES = "xyz"

# --- entity paths (frames: W world, B trunk, L lower-leg link = foot force sensor frame)
WORLD = "world"  # W, z up
# The robot drawn from the URDF (lddaemon/telemetry/robot_drawing.py), twice: posed by
# the daemon's estimate (its trunk pose in LD_STATUS, the joint encoders), and by
# simulator truth. Below each: visual_geometries/<link>/visual_0 (rerun's URDF loader),
# pose (X_WB), joints/<joint> (the joint transforms).
ROBOT = "world/robot_estimate"
TRUTH_ROBOT = "world/robot_truth"
FEET = "world/feet"  # p_WF from the VICON lower-leg poses
SUPPORT = "world/support"  # polygon of the planned stance feet (all but the swing leg)
PLAN_TOUCHDOWN = "world/plan/touchdown"  # planned touch-down of the swing leg
PLAN_TRUNK = "world/plan/trunk"  # planned p_WB at the tick
TERRAIN = "world/terrain"  # perceived height map (LD_HEIGHTMAP)
# The true terrain (SIM_TERRAIN) where it differs from the perceived map: boxes per cell.
UNPERCEIVED = "world/truth/unperceived"
TRUTH_FEET = "world/truth/feet"
TRUTH_FOOTHOLD_ERROR = "truth/foothold_error"  # |truth foot - planned foothold| at touch-down [m]
MODE = "daemon/mode"  # StateChange: daemon_status_t.mode_name
PHASE = "daemon/phase"  # StateChange: planner phase
FAULTS = "daemon/faults"  # StateChange: active fault names, "none"
TRUNK_SPEED_VICON = "trunk_speed/vicon"  # forward speed, x of v_WB_W [m/s]
TRUNK_SPEED_TRUTH = "trunk_speed/truth"
LCM_RATES = "lcm/rate_hz"  # one child per channel
LCM_REJECTED = "lcm/rejected"  # messages the recorder's transport dropped (cumulative)

# [m] in W: where the 3D camera starts, behind and left of the robot's start, looking at it;
# it then follows the trunk.
EYE_START = (-0.55, 0.65, 0.45)

JOINT_SIGNALS = ("q", "q_d", "tau", "ff")
# The robot's per-joint flags (robot_state_t.joint_flags) as markers on the joint's plots,
# only at the samples that have them: flag name -> (the signal marked, the plot's label).
JOINT_FLAG_MARKS = {"saturated": ("tau", "torque saturated"), "at_limit": ("q", "at a motion limit")}
FOOT_SIGNALS = ("force", "force_d")  # measured, desired (robot_command_t.f_d)


def daemon_path(field: str) -> str:
    """Path of a daemon_status_t scalar field, e.g. ``daemon/compute_ms``."""
    return f"daemon/{field}"


def joint_path(leg: int, joint: int, signal: str) -> str:
    """Path of a joint scalar (one of :data:`JOINT_SIGNALS` or :data:`JOINT_FLAG_MARKS`), e.g.
    ``joints/FL/HIP_RX/q``."""
    return f"joints/{LEGS[leg]}/{JOINTS[joint]}/{signal}"


def foot_path(leg: int, signal: str, axis: int) -> str:
    """Path of one axis (0..2 = x, y, z of L) of a foot force signal, e.g. ``feet/FL/force/z``."""
    return f"feet/{LEGS[leg]}/{signal}/{AXES[axis]}"


def robot_link_path(robot_path: str, link: str) -> str:
    """Path of a drawn link's geometry (rerun's URDF loader), e.g. the trunk's."""
    return f"{robot_path}/visual_geometries/{link}/visual_0"


def robot_pose_path(robot_path: str) -> str:
    """Path of the drawn robot's X_WB (Transform3D, world -> its trunk frame)."""
    return f"{robot_path}/pose"


def robot_joint_path(robot_path: str, joint_name: str) -> str:
    """Path of one joint's transform of a drawn robot (``joint_name`` as in the URDF)."""
    return f"{robot_path}/joints/{joint_name}"


def lcm_rate_path(channel: str) -> str:
    """Path of the receive rate of ``channel`` [Hz]."""
    return f"{LCM_RATES}/{channel}"


def _plot(name: str, *paths: str) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(name=name, contents=list(paths))


def overview() -> rrb.Container:
    world = rrb.Spatial3DView(
        name="World W: blue robot the daemon's estimate, grey simulator truth; "
             "red: terrain the daemon was not shown",
        origin=WORLD, eye_controls=rrb.EyeControls3D(position=EYE_START, look_target=(0.0, 0.0, 0.1),
                                                     tracking_entity=robot_link_path(ROBOT, TRUNK_LINK)))
    lanes = rrb.StateTimelineView(name="Daemon mode, planner phase, faults", contents=[MODE, PHASE, FAULTS])
    side = rrb.Vertical(
        lanes,
        _plot("Distance walked (daemon) [m]", daemon_path("distance")),
        _plot("Forward speed: desired, VICON, truth [m/s]", daemon_path("speed"), TRUNK_SPEED_VICON,
              TRUNK_SPEED_TRUTH),
        _plot("Foothold error at touch-down [m]: truth, daemon's estimate", TRUTH_FOOTHOLD_ERROR,
              daemon_path("foothold_error")),
        _plot("Friction eq. 7's forces need, |f_t| / f_n at the stance feet", daemon_path("friction_ratio")),
    )
    return rrb.Horizontal(world, side, column_shares=[3, 2], name="Overview")


def _leg(leg: int) -> rrb.Container:
    name = LEGS[leg]
    joints = range(JOINTS_PER_LEG)
    angles = [_plot(f"{name} {JOINTS[j]}: q, q_d [rad]; marks: at a motion limit", joint_path(leg, j, "q"),
                    joint_path(leg, j, "q_d"), joint_path(leg, j, "at_limit"))
              for j in joints]
    torques = [_plot(f"{name} {JOINTS[j]}: tau, ff [N m]; marks: torque saturated", joint_path(leg, j, "tau"),
                     joint_path(leg, j, "ff"), joint_path(leg, j, "saturated"))
               for j in joints]
    forces = [_plot(f"{name} foot force {AXES[a]} in L: measured, desired [N]", foot_path(leg, "force", a),
                    foot_path(leg, "force_d", a))
              for a in range(3)]
    return rrb.Grid(*angles, *torques, *forces, grid_columns=3, name=name)


def legs() -> rrb.Container:
    return rrb.Tabs(*(_leg(leg) for leg in range(NUM_LEGS)), name="Legs")


def timing() -> rrb.Container:
    return rrb.Grid(
        _plot("Compute time, p99 over 1000 ticks [ms]", daemon_path("compute_ms"),
              daemon_path("compute_p99_ms")),
        _plot("Wake-up lateness [ms]", daemon_path("lateness_ms")),
        _plot("Tick period [ms]", daemon_path("period_ms")),
        _plot("Robot state age at the tick [ms]", daemon_path("state_age_ms")),
        _plot("Deadline misses, skipped ticks, watchdog freezes (cumulative)", daemon_path("deadline_misses"),
              daemon_path("skipped_ticks"), daemon_path("watchdog_freezes")),
        _plot("Dropped messages: daemon, recorder (cumulative)", daemon_path("rejected_messages"),
              LCM_REJECTED),
        _plot("Link: state loss, command loss [1] (running means)", daemon_path("state_loss"),
              daemon_path("command_loss")),
        _plot("Link round trip [ms]", daemon_path("link_rtt_ms")),
        rrb.TimeSeriesView(name="Messages received by the recorder [Hz]", origin=LCM_RATES),
        grid_columns=2, name="Timing",
    )


def blueprint(active: str = "overview", time_panel: str = "expanded") -> rrb.Blueprint:
    """The three dashboards as tabs, ``active`` (one of :data:`DASHBOARDS`) shown first;
    ``time_panel`` "expanded" (the streams below the timeline) or "collapsed" (the timeline's
    controls only: more room for the dashboards, tools/screenshots.py)."""
    if active not in DASHBOARDS:
        raise ValueError(f"unknown dashboard {active!r}; one of {', '.join(DASHBOARDS)}")
    tabs = rrb.Tabs(overview(), legs(), timing(), active_tab=DASHBOARDS.index(active))
    return rrb.Blueprint(tabs, rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state=time_panel))
