"""The daemon's configuration: config/daemon.yaml as frozen dataclasses, and everything it loads.

:func:`load_configs` reads config/daemon.yaml, robot.yaml, controller.yaml and
planner.yaml strictly (an unknown key names the file and the key); SIGHUP
reloads the controller and planner parts (``Daemon.reload``).
"""

from __future__ import annotations

from dataclasses import dataclass

from lddaemon.control.controllers import ControllerConfig, ControllerSpec
from lddaemon.core import config as configlib
from lddaemon.core.robot import RobotConfig
from lddaemon.daemon.link import LinkConfig
from lddaemon.daemon.parameters import PARAMETERS
from lddaemon.daemon.realtime import RealtimeConfig
from lddaemon.estimation.estimator import EstimatorConfig
from lddaemon.estimation.falls import FallConfig
from lddaemon.model.model_error import ModelError
from lddaemon.planning.params import PlannerConfig


@dataclass(frozen=True)
class SafetyConfig:
    """Safety limits (config/daemon.yaml ``safety``).

    state_timeout_ms: robot state older than this -> SAFE (issue default 30 ms);
    mocap_timeout_ms: trunk pose older than this while standing or walking ->
    SAFE; hold_kp [N m/rad] / hold_kd [N m s/rad]: the damped posture hold of SAFE
    and of the command sent at exit; limp_after_s: time in SAFE after a fall
    or e-stop before the joints go limp; resume_within_s: a stale state that
    recovers within this time returns to the interrupted mode (stall tolerance).
    """

    state_timeout_ms: float
    mocap_timeout_ms: float
    hold_kp: float
    hold_kd: float
    limp_after_s: float
    resume_within_s: float

    def __post_init__(self):
        for name in ("state_timeout_ms", "mocap_timeout_ms", "limp_after_s", "resume_within_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        if self.hold_kp < 0 or self.hold_kd < 0:
            raise ValueError("hold gains must be >= 0")


@dataclass(frozen=True)
class BehaviourConfig:
    """What the daemon does by itself (config/daemon.yaml ``behaviour``).

    auto_stand: stand up as soon as the robot is seen; auto_walk: walk the
    course after balance_s [s] of balancing; walk_distance_m: length of the
    course, a goal straight ahead of the trunk (also the walk of a START that
    names no goal); speed_mps: desired speed (the planner's v-bar_x, the one
    source of it); goal_tolerance_m / goal_tolerance_deg: a walk that ends this
    close to its goal has reached it;
    standup_s / sit_s: duration of the stand-up / sit-down motions [s];
    sit_height_m: trunk origin above the feet when sitting [m];
    sit_after_walk: sit and go limp at the end of the course.
    """

    auto_stand: bool
    auto_walk: bool
    sit_after_walk: bool
    balance_s: float
    walk_distance_m: float
    speed_mps: float
    goal_tolerance_m: float
    goal_tolerance_deg: float
    standup_s: float
    sit_s: float
    sit_height_m: float

    def __post_init__(self):
        if not (self.standup_s > 0 and self.sit_s > 0 and self.balance_s >= 0):
            raise ValueError("standup_s and sit_s must be > 0, balance_s >= 0")
        # The run-time parameters' own check: one bound for the config and `ctl set`.
        for key, parameter in (("walk_distance_m", "walk_distance"), ("speed_mps", "speed")):
            try:
                PARAMETERS[parameter].check(getattr(self, key))
            except ValueError as e:
                raise ValueError(f"{key}: {e}") from None
        if not (self.goal_tolerance_m > 0 and self.goal_tolerance_deg > 0):
            raise ValueError("goal_tolerance_m and goal_tolerance_deg must be > 0")


@dataclass(frozen=True)
class StateLockConfig:
    """The real-time loop locked to the robot's states (config/daemon.yaml ``state_lock``,
    ``lddaemon.daemon.rate.PhaseLock``): each tick's deadline ``late_ms`` after its
    state's usual arrival; the tick starts as soon as its state is in, at most
    ``window_ms`` before that deadline."""

    late_ms: float
    window_ms: float

    def __post_init__(self):
        if not 0 <= self.late_ms <= self.window_ms:
            raise ValueError(f"need 0 <= late_ms <= window_ms, got {self.late_ms}, {self.window_ms}")


@dataclass(frozen=True)
class DaemonConfig:
    """config/daemon.yaml. ``period_s`` is the host control period (0.01: 100 Hz);
    ``state_lock``: in real time the loop follows the robot's states (None: a grid of
    its own phase)."""

    period_s: float
    state_lock: StateLockConfig | None
    controller: str
    standup_controller: str
    safety: SafetyConfig
    link: LinkConfig
    fall: FallConfig
    behaviour: BehaviourConfig
    estimator: EstimatorConfig
    realtime: RealtimeConfig

    def __post_init__(self):
        if not 0.001 <= self.period_s <= 0.1:
            raise ValueError(f"period_s must be in [0.001, 0.1], got {self.period_s}")
        if self.state_lock is not None and not self.state_lock.window_ms < 1e3 * self.period_s:
            raise ValueError(f"state_lock.window_ms must be < period_s, got {self.state_lock.window_ms} ms")
        ControllerSpec.parse(self.controller)
        ControllerSpec.parse(self.standup_controller)


@dataclass(frozen=True)
class Configs:
    """Everything the daemon loads at start-up (and partly reloads on SIGHUP)."""

    daemon: DaemonConfig
    robot: RobotConfig
    controller: ControllerConfig
    planner: PlannerConfig
    #: An experiment's deliberately wrong controller model (the simulator stays true);
    #: never set from YAML: a robot's daemon runs on its best model.
    model_error: ModelError | None = None


def load_configs(daemon_file: str = "daemon", overrides: dict | None = None) -> Configs:
    """Load config/daemon.yaml, robot.yaml, controller.yaml, planner.yaml (strict)."""
    return Configs(
        daemon=configlib.load(DaemonConfig, daemon_file, overrides),
        robot=configlib.load(RobotConfig, "robot"),
        controller=configlib.load(ControllerConfig, "controller"),
        planner=configlib.load(PlannerConfig, "planner"),
    )


def cli_overrides(sets: list[str], controller: str | None = None) -> dict:
    """The overrides of the command line: each ``--set KEY=VALUE``, and ``--controller NAME``
    as ``controller``; :class:`~lddaemon.core.config.ConfigError` for a malformed one."""
    overrides = configlib.parse_overrides(sets)
    if controller:
        overrides["controller"] = controller
    return overrides
