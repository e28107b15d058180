"""Telemetry: LCM traffic -> rerun recording (a separate subscriber, never in the 100 Hz tick).

The recorder listens to the robot protocol (``LD_STATE``, ``LD_COMMAND``,
``LD_MOCAP``, ``LD_HEIGHTMAP``), the daemon's ``LD_STATUS`` and the
simulator's ``SIM_TRUTH`` and ``SIM_TERRAIN``. Callbacks only append rows to preallocated numpy
columns; :meth:`TelemetryRecorder.flush` sends them in batches with
``send_columns`` (one call per entity per flush, instead of thousands of
``log`` calls). The entity tree and the dashboards that show it are defined
in :mod:`lddaemon.telemetry.dashboards`; the recording carries that blueprint, so
opening the .rrd (or a viewer it streams to) shows the dashboards.
docs/telemetry.md has the table of entity paths with frames and units.

Timeline ``time`` is the robot clock [s]. Robot states and simulator truth
carry it; a command is stamped with the state it answers (``state_utime``);
messages on the host clock (``LD_STATUS``, ``LD_MOCAP``) are stamped with
the robot time of the newest state received, i.e. their arrival to within
one 10 ms period, because on hardware the two clocks have unrelated epochs.
"""

from __future__ import annotations

import logging
import math
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import ldlcm
import numpy as np
import rerun as rr

from lddaemon.core import robot, transport
from lddaemon.telemetry import dashboards as dash
from lddaemon.telemetry.footholds import TouchdownJudge
from lddaemon.telemetry.robot_drawing import TRUNK_LINK, visual_urdf
from lddaemon.telemetry.viewer import VIEWER_PORT, check_viewer, spawn_viewer, viewer_url

log = logging.getLogger(__name__)

# [m] a cell of the true terrain (SIM_TERRAIN) this far from the perceived map's is drawn as
# unperceived: above the ray-cast noise of flat ground (0), below the course's 2 cm blocks.
UNPERCEIVED_MIN_M = 0.005
WORLD_FRAME = "tf#/world"  # the implicit frame of the entity `world` (rerun's named frames)
# [s] low-pass of the forward speeds: about one crawl cycle (0.9 s at 0.08 m/s), so the
# curve shows the walking speed rather than the surge and pause within each step.
SPEED_TIME_CONSTANT_S = 1.0
# Flush at the latest when a channel has buffered this many rows (10 s at 100 Hz), so the
# buffers stay bounded when the robot clock stands still (no LD_STATE: only status arrives).
MAX_BUFFERED_ROWS = 1000
CLOSE_TIMEOUT_S = 2.0  # [s] wait for the sinks at close: a viewer that went away must not hold the exit

# daemon_status_t scalar fields recorded as daemon/<field>; for the second set -1 means "none yet".
DAEMON_SCALARS = ("compute_ms", "compute_p99_ms", "lateness_ms", "period_ms", "state_age_ms",
                  "deadline_misses", "skipped_ticks", "rejected_messages", "watchdog_freezes",
                  "distance", "speed", "foothold_error", "friction_ratio", "state_loss", "command_loss",
                  "link_rtt_ms")
NONE_IF_NEGATIVE = frozenset({"state_age_ms", "foothold_error"})
# Feet around the support polygon (API leg order is FL, FR, HL, HR: not a cycle).
SUPPORT_ORDER = (robot.FL, robot.FR, robot.HR, robot.HL)
MEASURED = (31, 119, 180)  # blue: measured signals
REFERENCE = (255, 127, 14)  # orange: set points, desired values, plans
STANCE = (44, 160, 44)  # green: feet on the ground / in the planned support
SWING = REFERENCE
TRUTH = (140, 140, 140)  # grey: simulator truth
UNPERCEIVED_COLOR = (214, 39, 40)  # red: terrain the daemon was not shown
FLAG_COLOR = UNPERCEIVED_COLOR  # the same red: a joint the robot flags (saturated, at a motion limit)
# robot_state_t.joint_flags bit of each of dashboards.JOINT_FLAG_MARKS
FLAG_BITS = {"saturated": ldlcm.robot_state_t.TORQUE_SATURATED,
             "at_limit": ldlcm.robot_state_t.AT_MOTION_LIMIT}
# The two drawn robots [RGBA 0..1]: measured opaque blue, truth a translucent grey over it.
ROBOT_RGBA = {dash.ROBOT: (*(c / 255 for c in MEASURED), 1.0),
              dash.TRUTH_ROBOT: (*(c / 255 for c in TRUTH), 0.5)}
TERRAIN_LOW, TERRAIN_HIGH = np.array([90, 80, 70]), np.array([200, 185, 150])  # [RGB] by height
# State lanes [RGBA]: daemon_status_t mode names; green also for "no fault".
GOOD = 0x43A047FF
MODE_COLORS = {"WAITING": 0x9E9E9EFF, "STANDING_UP": 0x64B5F6FF, "BALANCING": 0x1E88E5FF, "WALKING": GOOD,
               "STOPPING": 0xFDD835FF, "SITTING": 0x8E24AAFF, "LIMP": 0x616161FF, "SAFE": 0xE53935FF}


@dataclass
class _Columns:
    """Growable per-channel buffers: times [s] and named value rows."""

    width: dict[str, int]
    capacity: int = 4096
    n: int = 0
    t: np.ndarray = field(init=False)
    data: dict[str, np.ndarray] = field(init=False)

    def __post_init__(self):
        self.t = np.empty(self.capacity)
        self.data = {k: np.empty((self.capacity, w)) for k, w in self.width.items()}

    def append(self, t: float, **values) -> None:
        if self.n == self.capacity:
            self.capacity *= 2
            self.t = np.resize(self.t, self.capacity)
            self.data = {k: np.resize(v, (self.capacity, v.shape[1])) for k, v in self.data.items()}
        self.t[self.n] = t
        for k, v in values.items():
            self.data[k][self.n] = v
        self.n += 1

    def take(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        n, self.n = self.n, 0
        return self.t[:n].copy(), {k: v[:n].copy() for k, v in self.data.items()}


class _LowPass:
    """First-order low-pass with time constant ``tau_s`` [s], exact for a held input over ``dt``."""

    def __init__(self, tau_s: float):
        self.tau_s = tau_s
        self.y = math.nan

    def update(self, x: float, dt: float) -> float:
        """Filter input ``x`` held over the last ``dt`` [s]; the first input sets the output."""
        if math.isnan(self.y):
            self.y = x
        elif dt > 0.0:
            self.y += (1.0 - math.exp(-dt / self.tau_s)) * (x - self.y)
        return self.y


def rotate(quat_xyzw: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R(quat) @ v`` over the leading axes: quaternions (..., 4) as (x, y, z, w), vectors (..., 3)."""
    u, w = quat_xyzw[..., :3], quat_xyzw[..., 3:]
    uv = np.cross(u, v)
    return v + 2.0 * (w * uv + np.cross(u, uv))


def _times(t: np.ndarray) -> list[rr.TimeColumn]:
    return [rr.TimeColumn("time", duration=t)]


def _rgba(rgb: tuple[int, int, int]) -> np.ndarray:
    return np.array([*rgb, 255], dtype=np.uint8)


def terrain_mesh(m: ldlcm.heightmap_t) -> rr.Mesh3D | None:
    """Triangle mesh of a height map in W (vertices at the cell centres, coloured by height)."""
    if m.nx < 2 or m.ny < 2:
        return None
    h = np.asarray(m.height, dtype=float)
    x = m.x0 + m.resolution * np.arange(m.nx)
    y = m.y0 + m.resolution * np.arange(m.ny)
    X, Y = np.meshgrid(x, y, indexing="ij")
    vertices = np.stack([X, Y, h], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(m.nx - 1), np.arange(m.ny - 1), indexing="ij")
    v00 = (i * m.ny + j).ravel()  # vertex (i, j); (i + 1, j) is m.ny further
    v10, v01 = v00 + m.ny, v00 + 1
    triangles = np.concatenate([np.stack([v00, v10, v10 + 1], axis=1), np.stack([v00, v10 + 1, v01], axis=1)])
    span = max(float(np.ptp(h)), 1e-3)  # [m]: a flat map gets one colour
    s = ((h.ravel() - h.min()) / span)[:, None]
    colors = ((1.0 - s) * TERRAIN_LOW + s * TERRAIN_HIGH).astype(np.uint8)
    return rr.Mesh3D(vertex_positions=vertices, triangle_indices=triangles, vertex_colors=colors)


def unperceived_boxes(true_height: np.ndarray, perceived_height: np.ndarray, x0: float, y0: float,
                      resolution: float, min_m: float = UNPERCEIVED_MIN_M) -> tuple[np.ndarray, np.ndarray]:
    """The cells of one grid (heightmap_t's) where the true terrain differs from the perceived
    map by more than ``min_m`` [m]: box centres and half sizes (n, 3) in W [m], each spanning
    the cell from the perceived height to the true one (an unseen block, or an unseen hole)."""
    i, j = np.nonzero(np.abs(true_height - perceived_height) > min_m)
    top, bottom = true_height[i, j], perceived_height[i, j]
    centres = np.stack([x0 + resolution * i, y0 + resolution * j, 0.5 * (top + bottom)], axis=1)
    half = np.stack([np.full(len(i), 0.5 * resolution), np.full(len(i), 0.5 * resolution),
                     0.5 * np.abs(top - bottom)], axis=1)
    return centres, half


class _DrawnRobot:
    """One drawn robot: the URDF with visuals (robot_drawing) loaded by rerun under ``path``,
    its frames prefixed; :meth:`send_pose` and :meth:`send_joints` pose it (X_WB, and the 12
    joint angles in API order)."""

    def __init__(self, rec: rr.RecordingStream, path: str):
        world, name = path.split("/")  # rerun's loader: entity prefix (one part) / robot name
        self.rec, self.path, prefix = rec, path, f"{name}/"
        with tempfile.TemporaryDirectory() as d:
            urdf = Path(d) / f"{name}.urdf"
            urdf.write_text(visual_urdf(robot.URDF_PATH.read_text(), name, ROBOT_RGBA[path]))
            tree = rr.urdf.UrdfTree.from_file_path(urdf, world, frame_prefix=prefix)
            tree.log_urdf_to_recording(rec)
        if tree.root_link().name != TRUNK_LINK:
            raise ValueError(f"{robot.URDF_PATH}: root link {tree.root_link().name!r}, not {TRUNK_LINK!r}")
        self.trunk_frame = prefix + TRUNK_LINK
        self.joints = [tree.get_joint_by_name(n) for n in robot.API_JOINT_NAMES]

    def send_pose(self, times: list[rr.TimeColumn], p_WB: np.ndarray, quat_WB_xyzw: np.ndarray) -> None:
        """X_WB rows: positions (n, 3) [m], quaternions (n, 4) (x, y, z, w)."""
        n = len(p_WB)
        self.rec.send_columns(dash.robot_pose_path(self.path), indexes=times, columns=rr.Transform3D.columns(
            translation=p_WB, quaternion=quat_WB_xyzw, parent_frame=[WORLD_FRAME] * n,
            child_frame=[self.trunk_frame] * n))

    def send_joints(self, times: list[rr.TimeColumn], q: np.ndarray) -> None:
        """Joint angle rows (n, 12) [rad], API order."""
        for i, joint in enumerate(self.joints):
            # clamp=False: draw what was measured, even past a limit (a warning per row otherwise).
            self.rec.send_columns(dash.robot_joint_path(self.path, joint.name), indexes=times,
                                  columns=joint.compute_transform_columns(q[:, i], clamp=False))



class TelemetryRecorder:
    """Subscribes to the LCM channels on ``tp`` and writes a rerun recording with the dashboards.

    Sinks, any combination but at least one: ``rrd_path`` a .rrd file;
    ``spawn`` a new viewer (:func:`~lddaemon.telemetry.viewer.spawn_viewer`) on
    ``viewer_port``, bound to loopback, with ``viewer_args`` (its process is
    :attr:`viewer`, None if one was already listening there); ``connect_url`` a
    running viewer (``rerun+http://HOST:PORT/proxy``); ``stdout`` the .rrd
    stream on standard output (``... | rerun -``). ``dashboard``: the tab shown
    first, one of :data:`lddaemon.telemetry.dashboards.DASHBOARDS`. Call :meth:`poll`
    often (it drains LCM and flushes every ``flush_s`` seconds of robot time)
    and :meth:`close` at the end. No viewer to stream to raises
    :class:`~lddaemon.telemetry.viewer.ViewerError` (one line).
    """

    def __init__(self, tp: transport.Transport, rrd_path: Path | None = None, spawn: bool = False, *,
                 connect_url: str | None = None, stdout: bool = False, dashboard: str = "overview",
                 flush_s: float = 1.0, application_id: str = "lddaemon", viewer_port: int = VIEWER_PORT,
                 viewer_args: tuple[str, ...] = ()):
        blueprint = dash.blueprint(dashboard)
        self.viewer = None
        if connect_url is not None:
            check_viewer(connect_url)
        if spawn:
            self.viewer = spawn_viewer(viewer_port, viewer_args)
            if self.viewer is None:
                log.info("a viewer already listens on port %d: streaming to it", viewer_port)
            else:
                log.info("spawned a rerun viewer (pid %d) on %s", self.viewer.pid, viewer_url(viewer_port))
        self.rec = rr.RecordingStream(application_id)
        sinks: list = []
        if rrd_path is not None:
            rrd_path.parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(rrd_path)))
        if stdout:
            sinks.append(rr.FileSink("/dev/stdout"))
        if spawn:
            sinks.append(rr.GrpcSink(viewer_url(viewer_port)))
        if connect_url is not None:
            sinks.append(rr.GrpcSink(connect_url))
        if not sinks:
            raise ValueError("TelemetryRecorder needs a sink: rrd_path, spawn, connect_url or stdout")
        # set_sinks(default_blueprint=...) waits for an unreachable viewer indefinitely; sending the
        # blueprint after the sinks are attached does not (and makes it the default and active one).
        self.rec.set_sinks(*sinks)
        self.rec.send_blueprint(blueprint, make_active=True, make_default=True)
        self.tp = tp
        self.flush_s = flush_s
        self._received_at_flush: Counter[str] = Counter()
        self._t = math.nan  # robot time of the newest state [s]
        self._last_flush_t = math.nan
        nj, nl = robot.NUM_JOINTS, robot.NUM_LEGS
        self.state = _Columns({"q": nj, "q_d": nj, "tau": nj, "ff": nj, "force": 3 * nl, "flags": nj})
        self.command = _Columns({"f_d": 3 * nl})
        self.status = _Columns({"v": len(DAEMON_SCALARS), "touchdown": 3, "trunk": 3, "swing": 1})
        # The daemon's trunk estimate (LD_STATUS), at the robot time of the state it was made from.
        self.estimate = _Columns({"p": 3, "quat": 4})
        self.footholds = _Columns({"error": 1})  # measured on truth (footholds.TouchdownJudge)
        self.mocap = _Columns({"p": 3, "quat": 4, "p_WL": 3 * nl, "quat_WL": 4 * nl, "seen": nl,
                               "swing": 1, "speed": 1})
        self.truth = _Columns({"qpos": robot.NQ, "p_WF": 3 * nl, "contact": nl, "speed": 1})
        self._buffers = (self.state, self.command, self.status, self.estimate, self.mocap, self.truth,
                         self.footholds)
        self._judge = TouchdownJudge()
        self._changes: dict[str, tuple[list[float], list[str]]] = {
            path: ([], []) for path in (dash.MODE, dash.PHASE, dash.FAULTS)}
        self._last_change_value: dict[str, str] = {}
        self._swing_leg = -1  # of the newest status
        self._vicon_x = self._vicon_capture_s = math.nan
        self._vicon_speed = _LowPass(SPEED_TIME_CONSTANT_S)
        self._truth_speed = _LowPass(SPEED_TIME_CONSTANT_S)
        self._truth_t = math.nan
        # The newest map per channel (LD_HEIGHTMAP, SIM_TERRAIN): ((x0, y0, resolution), heights).
        self._maps: dict[str, tuple[tuple[float, float, float], np.ndarray]] = {}
        subscriptions = ((transport.CH_STATE, ldlcm.robot_state_t, self._on_state),
                         (transport.CH_COMMAND, ldlcm.robot_command_t, self._on_command),
                         (transport.CH_MOCAP, ldlcm.mocap_t, self._on_mocap),
                         (transport.CH_STATUS, ldlcm.daemon_status_t, self._on_status),
                         (transport.CH_SIM_TRUTH, ldlcm.sim_truth_t, self._on_truth),
                         (transport.CH_HEIGHTMAP, ldlcm.heightmap_t, self._on_heightmap),
                         (transport.CH_SIM_TERRAIN, ldlcm.heightmap_t, self._on_sim_terrain))
        self.inboxes = {channel: tp.subscribe(channel, msg_type, on_message=handler)
                        for channel, msg_type, handler in subscriptions}
        self._log_static()

    @property
    def received(self) -> Counter[str]:
        """Messages accepted so far, per channel (in subscription order)."""
        return Counter({channel: inbox.count for channel, inbox in self.inboxes.items()})

    # -- static data, logged once -----------------------------------------

    def _log_static(self) -> None:
        self.robots = {path: _DrawnRobot(self.rec, path) for path in (dash.ROBOT, dash.TRUTH_ROBOT)}
        static = [
            (dash.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP),
            (dash.FEET, rr.Points3D.from_fields(radii=robot.FOOT_RADIUS)),
            (dash.TRUTH_FEET, rr.Points3D.from_fields(radii=robot.FOOT_RADIUS)),
            (dash.PLAN_TOUCHDOWN, rr.Points3D.from_fields(radii=0.012, colors=[REFERENCE])),
            (dash.PLAN_TRUNK, rr.Points3D.from_fields(radii=0.012, colors=[REFERENCE])),
            (dash.SUPPORT, rr.LineStrips3D.from_fields(radii=0.002, colors=[STANCE])),
            (dash.MODE, rr.StateConfiguration(values=list(MODE_COLORS), colors=list(MODE_COLORS.values()))),
            (dash.FAULTS, rr.StateConfiguration(values=["none"], colors=[GOOD])),
        ]
        # Plot legends: measured in blue, set points / desired values in orange.
        series = [(dash.daemon_path("speed"), "desired", REFERENCE),
                  (dash.TRUTH_FOOTHOLD_ERROR, "truth (simulator)", TRUTH),
                  (dash.daemon_path("foothold_error"), "daemon's estimate (VICON + kinematics)", MEASURED),
                  (dash.TRUNK_SPEED_VICON, "VICON", MEASURED), (dash.TRUNK_SPEED_TRUTH, "truth", TRUTH),
                  (dash.LCM_REJECTED, "recorder", TRUTH)]
        for leg in range(robot.NUM_LEGS):
            for j in range(robot.JOINTS_PER_LEG):
                series += [(dash.joint_path(leg, j, name), name, color) for name, color in
                           (("q", MEASURED), ("q_d", REFERENCE), ("tau", MEASURED), ("ff", REFERENCE))]
            for a in range(3):
                series += [(dash.foot_path(leg, "force", a), "measured", MEASURED),
                           (dash.foot_path(leg, "force_d", a), "desired", REFERENCE)]
        static += [(path, rr.SeriesLines(names=name, colors=[color])) for path, name, color in series]
        static += [(dash.joint_path(leg, j, flag), rr.SeriesPoints(names=label, colors=[FLAG_COLOR],
                                                                   markers="cross", marker_sizes=3.0))
                   for leg in range(robot.NUM_LEGS) for j in range(robot.JOINTS_PER_LEG)
                   for flag, (_, label) in dash.JOINT_FLAG_MARKS.items()]
        for path, archetype in static:
            self.rec.log(path, archetype, static=True)

    # -- callbacks: append one row, nothing else ---------------------------

    def _on_state(self, m: ldlcm.robot_state_t) -> None:
        self._t = m.utime * 1e-6
        if math.isnan(self._last_flush_t):  # the first state opens the first rate window
            self._last_flush_t = self._t
            self._received_at_flush = self.received
        self.state.append(self._t, q=m.q, q_d=m.q_d, tau=m.tau, ff=m.ff_d, force=np.ravel(m.foot_force),
                          flags=m.joint_flags)

    def _on_command(self, m: ldlcm.robot_command_t) -> None:
        if m.state_utime >= 0:
            self.command.append(m.state_utime * 1e-6, f_d=np.ravel(m.f_d))

    def _on_status(self, m: ldlcm.daemon_status_t) -> None:
        t = self._arrival_t()
        if not math.isnan(self._truth_t):  # touch-downs on the truth clock, as the harness's metrics
            self._judge.on_status(self._truth_t, m.swing_leg, m.touchdown_target, m.trunk_target)
        self._swing_leg = m.swing_leg
        self.status.append(t, v=[getattr(m, name) for name in DAEMON_SCALARS], touchdown=m.touchdown_target,
                           trunk=m.trunk_target, swing=m.swing_leg)
        if m.estimate_utime >= 0:
            self.estimate.append(m.estimate_utime * 1e-6, p=m.p_WB, quat=m.quat_WB)
        for path, value in ((dash.MODE, m.mode_name), (dash.PHASE, m.phase),
                            (dash.FAULTS, m.fault_names or "none")):
            if self._last_change_value.get(path) != value:
                self._last_change_value[path] = value
                times, values = self._changes[path]
                times.append(t)
                values.append(value)

    def _on_mocap(self, m: ldlcm.mocap_t) -> None:
        if m.trunk_age != 0:
            return  # stale (a repeat of the last pose) or never seen (meaningless)
        # Speed from the capture times: differences on one clock are valid whatever its epoch.
        capture_s, x = m.capture_utime * 1e-6, m.trunk_pos[0]
        dt = capture_s - self._vicon_capture_s
        speed = self._vicon_speed.update((x - self._vicon_x) / dt, dt) if dt > 0.0 else math.nan
        self._vicon_x, self._vicon_capture_s = x, capture_s
        self.mocap.append(self._arrival_t(), p=m.trunk_pos, quat=m.trunk_quat, p_WL=np.ravel(m.lower_leg_pos),
                          quat_WL=np.ravel(m.lower_leg_quat), seen=[a >= 0 for a in m.lower_leg_age],
                          swing=self._swing_leg, speed=speed)

    def _on_truth(self, m: ldlcm.sim_truth_t) -> None:
        t = m.utime * 1e-6
        speed = self._truth_speed.update(m.qvel[0], t - self._truth_t)
        self._truth_t = t
        self.truth.append(t, qpos=m.qpos, p_WF=np.ravel(m.p_WF), contact=m.foot_contact, speed=speed)
        for td in self._judge.on_truth(t, np.asarray(m.p_WF), np.asarray(m.qpos[robot.QPOS_P_WB])):
            self.footholds.append(t, error=td.error_m)

    def _new_map(self, channel: str, m: ldlcm.heightmap_t) -> bool:
        """Keep ``m`` as ``channel``'s newest map; False if it equals the previous one (the maps
        are republished unchanged at 1 Hz: drawn only when they change)."""
        origin, height = (m.x0, m.y0, m.resolution), np.asarray(m.height, dtype=float).reshape(m.nx, m.ny)
        old = self._maps.get(channel)
        if old is not None and old[0] == origin and np.array_equal(old[1], height):
            return False
        self._maps[channel] = (origin, height)
        return True

    def _on_heightmap(self, m: ldlcm.heightmap_t) -> None:
        if self._new_map(transport.CH_HEIGHTMAP, m):
            mesh = terrain_mesh(m)
            if mesh is not None:
                # Static: the newest map is the terrain at every time (the scenarios' maps never change).
                self.rec.log(dash.TERRAIN, mesh, static=True)
            self._log_unperceived()

    def _on_sim_terrain(self, m: ldlcm.heightmap_t) -> None:
        # Only the difference to the perceived map is drawn: the true terrain where it agrees
        # with the perceived map would hide it (two surfaces at one height).
        if self._new_map(transport.CH_SIM_TERRAIN, m):
            self._log_unperceived()

    def _log_unperceived(self) -> None:
        """Boxes where the true terrain differs from the perceived map (both maps needed; the
        simulator publishes them on one grid)."""
        perceived, true = self._maps.get(transport.CH_HEIGHTMAP), self._maps.get(transport.CH_SIM_TERRAIN)
        if perceived is None or true is None:
            return
        if perceived[0] != true[0] or perceived[1].shape != true[1].shape:
            log.warning("SIM_TERRAIN and LD_HEIGHTMAP are on different grids: unperceived terrain not drawn")
            return
        centres, half = unperceived_boxes(true[1], perceived[1], *true[0])
        boxes = rr.Boxes3D(centers=centres, half_sizes=half, colors=[UNPERCEIVED_COLOR], fill_mode="solid")
        self.rec.log(dash.UNPERCEIVED, boxes, static=True)

    def _arrival_t(self) -> float:
        """Robot time [s] for a message on the host clock: that of the newest state (0 before one)."""
        return 0.0 if math.isnan(self._t) else self._t

    # -- draining and flushing ---------------------------------------------

    def poll(self, timeout_s: float = 0.0) -> None:
        """Drain LCM (waiting up to ``timeout_s`` [s] for the first message); flush when due."""
        self.tp.drain(timeout_s)
        if (self._t - self._last_flush_t >= self.flush_s
                or max(b.n for b in self._buffers) >= MAX_BUFFERED_ROWS):
            self.flush()

    def flush(self) -> None:
        """Send every buffered row to the sinks (``send_columns``, one call per entity)."""
        self._flush_rates()
        self._flush_state()
        self._flush_command()
        self._flush_status()
        self._flush_estimate()
        self._flush_mocap()
        self._flush_truth()
        self._flush_footholds()

    # Each flush builds one time column per buffer and shares it among that buffer's entities.

    def _send_scalars(self, path: str, times: list[rr.TimeColumn], values: np.ndarray) -> None:
        self.rec.send_columns(path, indexes=times, columns=rr.Scalars.columns(scalars=values))

    def _send_points(self, path: str, times: list[rr.TimeColumn], p: np.ndarray, keep: np.ndarray,
                     colors: np.ndarray | None = None) -> None:
        """Rows of points ``p`` (n, k, 3) [m], the ones where ``keep`` (n, k); ``colors`` (n, k, 4)."""
        columns = rr.Points3D.columns(positions=p[keep], colors=None if colors is None else colors[keep])
        self.rec.send_columns(path, indexes=times, columns=columns.partition(keep.sum(axis=1)))

    def _flush_rates(self) -> None:
        # Over at least flush_s of robot time (not at the extra flushes of close() or a full
        # buffer, whose short windows would give noisy rates); NaN before the first state.
        window_s = self._t - self._last_flush_t
        if not window_s >= self.flush_s:
            return
        times = _times(np.array([self._t]))
        received = self.received
        for channel, count in received.items():  # silent channels too: a rate of 0 Hz
            rate_hz = (count - self._received_at_flush[channel]) / window_s
            self._send_scalars(dash.lcm_rate_path(channel), times, np.array([rate_hz]))
        self._send_scalars(dash.LCM_REJECTED, times, np.array([float(self.tp.rejected_total)]))
        self._received_at_flush = received
        self._last_flush_t = self._t

    def _flush_state(self) -> None:
        t, s = self.state.take()
        if not len(t):
            return
        times = _times(t)
        self.robots[dash.ROBOT].send_joints(times, s["q"])
        flags = s["flags"].astype(np.int64)  # robot_state_t.joint_flags bits, once per flush
        for leg in range(robot.NUM_LEGS):
            for j in range(robot.JOINTS_PER_LEG):
                i = robot.joint_index(leg, j)
                for name in dash.JOINT_SIGNALS:
                    self._send_scalars(dash.joint_path(leg, j, name), times, s[name][:, i])
                for flag, (signal, _) in dash.JOINT_FLAG_MARKS.items():
                    marked = (flags[:, i] & FLAG_BITS[flag]) != 0
                    if marked.any():  # the signal's value at the flagged samples only
                        self._send_scalars(dash.joint_path(leg, j, flag), _times(t[marked]),
                                           s[signal][marked, i])
            for a in range(3):
                self._send_scalars(dash.foot_path(leg, "force", a), times, s["force"][:, 3 * leg + a])

    def _flush_command(self) -> None:
        t, s = self.command.take()
        if not len(t):
            return
        times = _times(t)
        for leg in range(robot.NUM_LEGS):
            for a in range(3):
                self._send_scalars(dash.foot_path(leg, "force_d", a), times, s["f_d"][:, 3 * leg + a])

    def _flush_status(self) -> None:
        for path, (times, values) in self._changes.items():
            if times:
                self.rec.send_columns(path, indexes=_times(np.array(times)),
                                      columns=rr.StateChange.columns(state=values))
                times.clear()
                values.clear()
        t, s = self.status.take()
        if not len(t):
            return
        times = _times(t)
        for col, name in enumerate(DAEMON_SCALARS):
            v = s["v"][:, col]
            if name in NONE_IF_NEGATIVE:
                keep = v >= 0.0
                if keep.any():
                    self._send_scalars(dash.daemon_path(name), _times(t[keep]), v[keep])
            else:
                self._send_scalars(dash.daemon_path(name), times, v)
        # No swing leg / a target of all zeros means "none" (daemon_status_t): an empty row
        # clears the point.
        self._send_points(dash.PLAN_TOUCHDOWN, times, s["touchdown"][:, None], s["swing"] >= 0)
        self._send_points(dash.PLAN_TRUNK, times, s["trunk"][:, None],
                          np.any(s["trunk"] != 0.0, axis=1)[:, None])

    def _flush_estimate(self) -> None:
        t, s = self.estimate.take()
        if len(t):
            self.robots[dash.ROBOT].send_pose(_times(t), s["p"], s["quat"])

    def _flush_mocap(self) -> None:
        t, s = self.mocap.take()
        if not len(t):
            return
        times = _times(t)
        n, nl = len(t), robot.NUM_LEGS
        # Foot centre p_WF = p_WL + R_WL p_LF: the lower-leg link's origin is at the knee.
        p_WF = s["p_WL"].reshape(n, nl, 3) + rotate(s["quat_WL"].reshape(n, nl, 4), robot.P_KNEE_FOOT)
        seen = s["seen"] > 0.5
        swinging = np.arange(nl)[None, :] == s["swing"]
        colors = np.where(swinging[..., None], _rgba(SWING), _rgba(STANCE))
        self._send_points(dash.FEET, times, p_WF, seen, colors)
        strips = []
        for row in range(n):
            legs = [leg for leg in SUPPORT_ORDER if seen[row, leg] and not swinging[row, leg]]
            strips.append([p_WF[row, legs + legs[:1]]] if len(legs) >= 2 else [])
        self.rec.send_columns(dash.SUPPORT, indexes=times, columns=rr.LineStrips3D.columns(
            strips=[strip for row in strips for strip in row]).partition([len(row) for row in strips]))
        keep = np.isfinite(s["speed"][:, 0])  # NaN: the first frame, no speed yet
        if keep.any():
            self._send_scalars(dash.TRUNK_SPEED_VICON, _times(t[keep]), s["speed"][keep, 0])

    def _flush_truth(self) -> None:
        t, s = self.truth.take()
        if not len(t):
            return
        times = _times(t)
        qpos = s["qpos"]
        truth = self.robots[dash.TRUTH_ROBOT]
        truth.send_pose(times, qpos[:, robot.QPOS_P_WB], robot.quat_wxyz_to_xyzw(qpos[:, robot.QPOS_QUAT_WB]))
        truth.send_joints(times, qpos[:, robot.QPOS_JOINTS])
        contact = s["contact"] > 0.5
        colors = np.where(contact[..., None], _rgba(STANCE), _rgba(SWING))
        self._send_points(dash.TRUTH_FEET, times, s["p_WF"].reshape(len(t), robot.NUM_LEGS, 3),
                          np.ones_like(contact), colors)
        self._send_scalars(dash.TRUNK_SPEED_TRUTH, times, s["speed"][:, 0])

    def _flush_footholds(self) -> None:
        t, s = self.footholds.take()
        if len(t):
            self._send_scalars(dash.TRUTH_FOOTHOLD_ERROR, _times(t), s["error"][:, 0])

    def close(self) -> None:
        """Flush everything and detach the sinks (waits at most :data:`CLOSE_TIMEOUT_S` for them)."""
        self.flush()
        try:
            self.rec.flush(timeout_sec=CLOSE_TIMEOUT_S)
        except Exception as e:  # noqa: BLE001 - rerun raises a bare RuntimeError on timeout
            log.warning("rerun sinks not flushed within %.0f s: %s", CLOSE_TIMEOUT_S, e)
        self.rec.disconnect()
