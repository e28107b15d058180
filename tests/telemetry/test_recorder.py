"""The rerun recording and its dashboards, read back with rerun's own reader.

A short lockstep walk (lddaemon.harness.lockstep.lockstep_pair over memq://) is recorded
once; the tests read the .rrd with ``rerun.chunk.RrdReader`` and check the
entities against physics and against each other, and the blueprint the file
carries against the entities. The live process, ``lddaemon-telemetry``, is
tested end to end over real LCM (udpm, inside the network namespace).
"""

from __future__ import annotations

import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import ldlcm
import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from lddaemon.core import robot, transport
from lddaemon.daemon.config import load_configs
from lddaemon.daemon.supervisor import Mode
from lddaemon.harness.experiment import WalkMonitor
from lddaemon.harness.lockstep import lockstep_pair
from lddaemon.telemetry import dashboards as dash
from lddaemon.telemetry.recorder import MODE_COLORS, TelemetryRecorder, unperceived_boxes
from lddaemon.telemetry.robot_drawing import TRUNK_LINK

# [s] of simulated time: stand-up (2 s) + balancing (0.5 s) + 2.5 s of walking, about
# 2.5 crawl cycles (each leg swings two or three times).
SIM_S = 5.0
OVERRIDES = {"behaviour.auto_walk": True, "behaviour.balance_s": 0.5}
FLUSH_S = 0.5  # [s] several flushes in the run, so rows are split over batches
WEIGHT_N = robot.TOTAL_MASS * robot.GRAVITY
# Sensor bias 0.1 N per axis on each foot, the noise and the trunk still settling after
# the stand-up leave the sum of the four force norms a few per cent above m g (+4 % here).
WEIGHT_TOLERANCE = 0.10
# Wiring check, not a controller benchmark (tests/test_walking.py does that): the LG
# walk tracks to 0.03-0.06 rad RMS per joint; a wrong index (another joint's or leg's set
# point) would be off by > 0.5 rad.
Q_TRACKING_RMS_RAD = 0.1
# VICON feet (lower-leg pose + knee-to-foot offset) against MuJoCo's foot sites: VICON
# noise 0.2 mm + 2 mrad x 0.1 m, its 5 ms latency and the recorder's arrival stamping
# (< one 10 ms period) give at most ~1.3 mm here, swing feet included.
VICON_FOOT_ERROR_M = 0.003
# The daemon's trunk estimate against truth: VICON noise (0.2 mm) and the error of
# extrapolating over its 5 ms latency with the filtered velocity; measured max 2.2 mm.
ESTIMATE_TRUNK_M = 0.005
# The feet of the robot posed by the estimate against the VICON feet: the estimate's trunk
# error, its orientation's (2 mrad x 0.2 m), and VICON's own foot error (above); measured
# max 2.8 mm.
ESTIMATE_FOOT_M = 0.006
FLOAT32_M = 1e-6  # rerun stores the transforms as float32 (6e-8 relative)
SPEED_AGREEMENT_MPS = 0.01  # VICON vs truth forward speed, both through the same low-pass
# The drawn robot's feet (URDF joint transforms composed as rerun composes them) against
# the analytic leg kinematics: the same geometry, sent as float32 (6e-8 relative).
DRAWN_TRUTH_FOOT_M = 1e-5
# Mid-swing foot force z: sensor bias and noise (0.1 N each) against ~9 N (m g / 3) on a
# stance foot.
SWING_FORCE_N = 0.1 * WEIGHT_N


class Recording:
    """A .rrd read with rerun's reader: temporal rows per (entity path, component) and the blueprint."""

    def __init__(self, path: Path):
        self.reader = RrdReader(path)
        self.parts: dict[tuple[str, str], list[tuple[np.ndarray, list]]] = {}
        self.static: dict[str, set[str]] = {}
        for chunk in self.reader.stream():
            batch = chunk.to_record_batch()
            entity = str(chunk.entity_path)
            components = [name for name in batch.schema.names if ":" in name]
            if chunk.is_static:
                self.static.setdefault(entity, set()).update(components)
                continue
            t = batch.column("time").cast(pa.int64()).to_numpy() * 1e-9
            for name in components:
                self.parts.setdefault((entity, name), []).append((t, batch.column(name).to_pylist()))

    def static_values(self, path: str, component: str) -> list:
        """The values of one static component of ``path``."""
        for chunk in self.reader.stream():
            if chunk.is_static and str(chunk.entity_path) == "/" + path:
                batch = chunk.to_record_batch()
                if component in batch.schema.names:
                    return batch.column(component).to_pylist()
        raise KeyError((path, component))

    @property
    def temporal_paths(self) -> set[str]:
        return {entity for entity, _ in self.parts}

    @property
    def paths(self) -> set[str]:
        return self.temporal_paths | set(self.static)

    def rows(self, path: str, component: str) -> tuple[np.ndarray, list]:
        """Times [s] and values of one component of ``path`` (e.g. "world/feet"), sorted by time."""
        parts = self.parts[("/" + path, component)]
        t = np.concatenate([p[0] for p in parts])
        values = [v for p in parts for v in p[1]]
        order = np.argsort(t, kind="stable")
        return t[order], [values[i] for i in order]

    def scalars(self, path: str) -> tuple[np.ndarray, np.ndarray]:
        t, values = self.rows(path, "Scalars:scalars")
        return t, np.array([v[0] for v in values])

    def states(self, path: str) -> list[tuple[float, str]]:
        t, values = self.rows(path, "StateChange:state")
        return [(float(ti), v[0]) for ti, v in zip(t, values, strict=True)]

    def blueprint_rows(self) -> dict[str, dict[str, list]]:
        """Blueprint store: entity (e.g. /view/<id>/ViewContents) -> component -> values of its last row."""
        (store,) = self.reader.blueprints()
        rows: dict[str, dict[str, list]] = {}
        for chunk in self.reader.stream(store=store):
            batch = chunk.to_record_batch()
            for name in batch.schema.names:
                if ":" in name:
                    rows.setdefault(str(chunk.entity_path), {})[name] = batch.column(name).to_pylist()[-1]
        return rows


def state_at(lanes: list[tuple[float, str]], t: np.ndarray) -> np.ndarray:
    """The state of a StateChange lane in force at each time ``t`` ("" before the first)."""
    index = np.searchsorted([ti for ti, _ in lanes], t, side="right") - 1
    return np.array([lanes[i][1] if i >= 0 else "" for i in index])


def leg_forces(rec: Recording, signal_name: str) -> tuple[np.ndarray, np.ndarray]:
    """Times and forces (n, leg, xyz) [N] of ``signal_name`` ("force" or "force_d")."""
    axes = [[rec.scalars(dash.foot_path(leg, signal_name, a)) for a in range(3)]
            for leg in range(robot.NUM_LEGS)]
    return axes[0][0][0], np.array([[values for _, values in leg] for leg in axes]).transpose(2, 0, 1)


@pytest.fixture(scope="module")
def walk_and_monitor(tmp_path_factory) -> tuple[Recording, int, WalkMonitor, dict[float, np.ndarray],
                                                 dict[float, np.ndarray]]:
    """The recording of a short lockstep walk on flat ground, the number of periods, the
    harness's walk metrics (summary.json's) of the same run, each truth qpos by time [s], and
    each trunk estimate of LD_STATUS (p_WB, quat_WB: 7 numbers) by its estimate time [s]."""
    rrd = tmp_path_factory.mktemp("telemetry") / "walk.rrd"
    tp = transport.Transport("memq://")
    recorder = TelemetryRecorder(tp, rrd, flush_s=FLUSH_S, dashboard="legs")
    monitor = WalkMonitor(tp)
    qpos: dict[float, np.ndarray] = {}
    tp.subscribe(transport.CH_SIM_TRUTH, ldlcm.sim_truth_t,
                 on_message=lambda m: qpos.__setitem__(round(m.utime * 1e-6, 6), np.array(m.qpos)))
    estimates: dict[float, np.ndarray] = {}
    tp.subscribe(transport.CH_STATUS, ldlcm.daemon_status_t, on_message=lambda m: m.estimate_utime < 0 or
                 estimates.__setitem__(round(m.estimate_utime * 1e-6, 6), np.r_[m.p_WB, m.quat_WB]))
    periods = 0
    for _ in lockstep_pair(tp, load_configs("daemon", OVERRIDES), scenario="flat", duration_s=SIM_S):
        recorder.poll(0.0)
        periods += 1
    recorder.close()
    tp.close()
    return Recording(rrd), periods, monitor, qpos, estimates


@pytest.fixture(scope="module")
def walk(walk_and_monitor) -> tuple[Recording, int]:
    return walk_and_monitor[:2]


def test_every_state_reaches_the_joint_and_foot_channels(walk):
    rec, periods = walk
    for leg in range(robot.NUM_LEGS):
        for j in range(robot.JOINTS_PER_LEG):
            for name in dash.JOINT_SIGNALS:
                t, _ = rec.scalars(dash.joint_path(leg, j, name))
                assert len(t) == periods, (leg, j, name)  # one row per state, none lost at close
        for a in range(3):
            assert len(rec.scalars(dash.foot_path(leg, "force", a))[0]) == periods
            assert len(rec.scalars(dash.foot_path(leg, "force_d", a))[0]) >= periods - 1  # answers to states


def test_the_feet_carry_the_weight_while_balancing(walk):
    rec, _ = walk
    t, force = leg_forces(rec, "force")
    balancing = state_at(rec.states(dash.MODE), t) == "BALANCING"
    assert balancing.sum() > 20
    norms = np.linalg.norm(force[balancing], axis=2)  # (n, leg): the sensor frame tilts with the shank
    assert abs(norms.sum(axis=1).mean() / WEIGHT_N - 1.0) < WEIGHT_TOLERANCE
    # Standing square on four feet, each carries about a quarter of the weight.
    share = norms.mean(axis=0) / WEIGHT_N
    assert np.all((share > 0.15) & (share < 0.35)), share
    assert np.all(force[balancing][..., 2].mean(axis=0) > 0.0)  # the ground pushes along +z of L


def test_the_swing_foot_is_unloaded_and_its_force_set_point_is_zero(walk):
    rec, _ = walk
    t, force = leg_forces(rec, "force")
    t_d, force_d = leg_forces(rec, "force_d")
    swing = state_at(rec.states(dash.PHASE), t)
    for leg, name in enumerate(robot.LEGS):
        # The middle half of each swing: the phase boundaries lie within a period of lift-off
        # and touch-down.
        runs = np.split(in_swing := np.flatnonzero(swing == f"swing_{name}"),
                        np.flatnonzero(np.diff(in_swing) > 1) + 1)
        assert len(runs) >= 2, name
        mid = np.concatenate([run[len(run) // 4: 3 * len(run) // 4] for run in runs])
        assert np.abs(force[mid, leg, 2]).max() < SWING_FORCE_N, name
        d = np.isin(t_d, t[mid])
        assert np.abs(force_d[d, leg]).max() < 1e-9, name


def test_joint_angles_track_their_set_points(walk):
    rec, _ = walk
    for leg in range(robot.NUM_LEGS):
        for j in range(robot.JOINTS_PER_LEG):
            t, q = rec.scalars(dash.joint_path(leg, j, "q"))
            _, q_d = rec.scalars(dash.joint_path(leg, j, "q_d"))
            commanded = state_at(rec.states(dash.MODE), t) != "WAITING"  # before: the robot's own set point
            rms = np.sqrt(np.mean((q - q_d)[commanded] ** 2))
            assert rms < Q_TRACKING_RMS_RAD, (robot.LEGS[leg], robot.JOINTS[j], rms)


def test_vicon_feet_match_the_simulator_feet(walk):
    rec, _ = walk
    t_v, p_v = rec.rows(dash.FEET, "Points3D:positions")
    t_s, p_s = rec.rows(dash.TRUTH_FEET, "Points3D:positions")
    common, i_v, i_s = np.intersect1d(np.round(t_v, 6), np.round(t_s, 6), return_indices=True)
    assert len(common) > 0.9 * len(t_s)
    error = np.linalg.norm(np.array([p_v[i] for i in i_v]) - np.array([p_s[i] for i in i_s]), axis=2)
    assert error.max() < VICON_FOOT_ERROR_M, error.max()


def test_support_polygon_and_touchdown_target_follow_the_swing_phases(walk):
    rec, _ = walk
    t, strips = rec.rows(dash.SUPPORT, "LineStrips3D:strips")
    phase = state_at(rec.states(dash.PHASE), t)
    swinging = np.char.startswith(phase.astype(str), "swing_")
    assert swinging.sum() > 50
    vertices = np.array([len(row[0]) for row in strips])  # one closed strip per row
    assert np.all(vertices[swinging] == 4) and np.all(vertices[~swinging] == 5)
    t_td, touchdown = rec.rows(dash.PLAN_TOUCHDOWN, "Points3D:positions")
    td_phase = state_at(rec.states(dash.PHASE), t_td)
    has_target = np.array([len(p) for p in touchdown]) == 1
    assert np.array_equal(has_target, np.char.startswith(td_phase.astype(str), "swing_"))
    # The planned foothold lies on the flat floor (foot centre one foot radius up).
    z = np.array([p[0][2] for p, keep in zip(touchdown, has_target, strict=True) if keep])
    assert np.allclose(z, robot.FOOT_RADIUS, atol=1e-3)


def test_distance_speed_and_rates_are_plausible(walk):
    rec, _ = walk
    t, distance = rec.scalars(dash.daemon_path("distance"))
    assert distance[-1] > 0.1 and np.all(np.diff(distance) > -0.005)  # walked forward
    _, desired = rec.scalars(dash.daemon_path("speed"))
    t_v, v_vicon = rec.scalars(dash.TRUNK_SPEED_VICON)
    t_s, v_truth = rec.scalars(dash.TRUNK_SPEED_TRUTH)
    late = 4.0  # [s] walking for 1.5 s: the 1 s low-pass has settled
    assert abs(v_vicon[t_v > late].mean() - v_truth[t_s > late].mean()) < SPEED_AGREEMENT_MPS
    assert 0.5 * desired[-1] < v_truth[t_s > late].mean() < 1.5 * desired[-1]
    # One state per 10 ms period of robot time in lockstep.
    _, rate = rec.scalars(dash.lcm_rate_path(transport.CH_STATE))
    assert np.allclose(rate, 100.0, atol=1.0), rate
    _, compute = rec.scalars(dash.daemon_path("compute_ms"))
    assert compute[0] == 0.0 and np.all(compute[1:] > 0.0)  # the work of the previous tick; none at first
    assert [state for _, state in rec.states(dash.MODE)] == ["WAITING", "STANDING_UP", "BALANCING", "WALKING"]


def _transforms(rec: Recording, path: str) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] and homogeneous transforms (n, 4, 4) of a Transform3D entity's rows."""
    t, p = rec.rows(path, "Transform3D:translation")
    t_q, q = rec.rows(path, "Transform3D:quaternion")
    assert np.array_equal(t, t_q)
    T = np.tile(np.eye(4), (len(t), 1, 1))
    T[:, :3, :3] = [robot.rotation_from_quat_xyzw(np.asarray(qi[0])) for qi in q]
    T[:, :3, 3] = [pi[0] for pi in p]
    return t, T


def _at(t: np.ndarray, T: np.ndarray, when: np.ndarray) -> np.ndarray:
    """The row of each time in ``when`` (the newest at or before it)."""
    return T[np.searchsorted(t, when + 1e-9, side="right") - 1]


def _drawn_feet(rec: Recording, robot_path: str, when: np.ndarray) -> np.ndarray:
    """p_WF (n, 4, 3) of a drawn robot at times ``when``: its recorded pose and joint transforms
    composed along each leg, then the URDF's fixed foot joint (an independent chain: numpy,
    not rerun's transform resolver)."""
    import rerun as rr

    tree = rr.urdf.UrdfTree.from_file_path(robot.URDF_PATH)
    t, X_WB = _transforms(rec, dash.robot_pose_path(robot_path))
    feet = np.empty((len(when), robot.NUM_LEGS, 3))
    for leg in range(robot.NUM_LEGS):
        X = _at(t, X_WB, when)
        for j in range(robot.JOINTS_PER_LEG):
            t_j, T_j = _transforms(rec, dash.robot_joint_path(robot_path, robot.joint_name(leg, j)))
            X = X @ _at(t_j, T_j, when)
        foot_joint = next(jt for jt in tree.joints() if jt.child_link == robot.foot_name(leg))
        feet[:, leg] = X[:, :3, :3] @ np.asarray(foot_joint.origin_xyz) + X[:, :3, 3]
    return feet


def test_the_truth_robot_is_drawn_where_the_simulator_has_it(walk_and_monitor):
    """Against the analytic leg kinematics (lddaemon.model.leg_ik.leg_fk) at the truth qpos.
    (Not against sim_truth_t.p_WF: MuJoCo's foot sites lag qpos by one physics step, up to
    1.7 mm at swing speed.)"""
    from lddaemon.model.leg_ik import leg_fk

    rec, _, _, qpos, _ = walk_and_monitor
    t = np.array(sorted(qpos))
    drawn = _drawn_feet(rec, dash.TRUTH_ROBOT, t)
    for k, tk in enumerate(t):
        q = qpos[tk]
        R_WB = robot.rotation_from_quat_xyzw(robot.quat_wxyz_to_xyzw(q[robot.QPOS_QUAT_WB]))
        joints = q[robot.QPOS_JOINTS]
        for leg in range(robot.NUM_LEGS):
            p_WF = q[robot.QPOS_P_WB] + R_WB @ leg_fk(leg, joints[robot.leg_slice(leg)])
            assert np.linalg.norm(drawn[k, leg] - p_WF) < DRAWN_TRUTH_FOOT_M, (tk, robot.LEGS[leg])


def test_the_blue_robot_is_the_daemons_estimate(walk_and_monitor):
    """Its trunk is posed by every estimate the daemon published, at the estimate's time, and
    that estimate is near truth; its feet, posed by the encoders too, land near the VICON feet
    (lower-leg poses): the estimate and a second measurement of one robot."""
    rec, _, _, qpos, estimates = walk_and_monitor
    t, X_WB = _transforms(rec, dash.robot_pose_path(dash.ROBOT))
    assert len(t) == len(estimates) > 100
    for tk, X in zip(t, X_WB, strict=True):
        e = estimates[round(float(tk), 6)]
        assert np.allclose(X[:3, 3], e[:3], atol=FLOAT32_M)
        assert np.allclose(X[:3, :3], robot.rotation_from_quat_xyzw(e[3:]), atol=FLOAT32_M)
    walking = t > 1.0  # after the stand-up's first second
    truth = np.array([qpos[round(float(tk), 6)][robot.QPOS_P_WB] for tk in t[walking]])
    error = np.linalg.norm(X_WB[walking, :3, 3] - truth, axis=1)
    assert error.max() < ESTIMATE_TRUNK_M, error.max()
    t_f, p_WF = rec.rows(dash.FEET, "Points3D:positions")
    keep = (t_f > 1.0) & np.array([len(p) == robot.NUM_LEGS for p in p_WF])  # states and poses both in
    drawn = _drawn_feet(rec, dash.ROBOT, t_f[keep])
    error = np.linalg.norm(drawn - np.array([p for p, k in zip(p_WF, keep, strict=True) if k]), axis=2)
    assert keep.sum() > 100 and error.max() < ESTIMATE_FOOT_M, error.max()


def test_foothold_error_on_truth_is_the_summarys_and_labelled_apart_from_the_estimate(walk_and_monitor):
    rec, _, monitor, _, _ = walk_and_monitor
    t, truth = rec.scalars(dash.TRUTH_FOOTHOLD_ERROR)
    assert len(truth) >= 4 and len(truth) == len(monitor.errors_m)  # every touch-down, once
    assert np.allclose(truth, monitor.errors_m)  # summary.json's foothold_error_mm is their mean
    _, estimate = rec.scalars(dash.daemon_path("foothold_error"))
    assert not np.allclose(np.unique(estimate), np.unique(truth))  # two figures, not one twice
    names = {p: rec.static_values(p, "SeriesLines:names") for p in
             (dash.TRUTH_FOOTHOLD_ERROR, dash.daemon_path("foothold_error"))}
    assert "truth" in names[dash.TRUTH_FOOTHOLD_ERROR][0][0]
    assert "estimate" in names[dash.daemon_path("foothold_error")][0][0]


def test_unperceived_boxes_span_the_difference_of_the_maps():
    perceived = np.zeros((4, 5))
    true = perceived.copy()
    true[1, 2] = 0.03  # a block the map does not show
    true[3, 0] = -0.02  # a hole it does not show
    true[0, 0] = 0.004  # below the threshold: ray-cast noise, not an obstacle
    centres, half = unperceived_boxes(true, perceived, x0=1.0, y0=-0.5, resolution=0.02)
    order = np.argsort(centres[:, 0])
    assert np.allclose(centres[order], [[1.02, -0.46, 0.015], [1.06, -0.5, -0.01]])
    assert np.allclose(half[order], [[0.01, 0.01, 0.015], [0.01, 0.01, 0.01]])


def test_the_recorder_draws_what_the_map_does_not_show(tmp_path):
    """LD_HEIGHTMAP flat, SIM_TERRAIN with a 3 cm block on four cells: four red boxes."""
    def heightmap(h: np.ndarray) -> ldlcm.heightmap_t:
        m = ldlcm.heightmap_t()
        m.nx, m.ny, m.x0, m.y0, m.resolution = *h.shape, 0.5, -0.1, 0.02
        m.height = h.tolist()
        return m

    flat = np.zeros((10, 11))
    block = flat.copy()
    block[4:6, 5:7] = 0.03
    rrd = tmp_path / "terrain.rrd"
    with transport.Transport("memq://") as tp:
        recorder = TelemetryRecorder(tp, rrd)
        tp.publish(transport.CH_SIM_TERRAIN, heightmap(block))
        tp.publish(transport.CH_HEIGHTMAP, heightmap(flat))
        recorder.poll(0.0)
        recorder.close()
    (centres,) = Recording(rrd).static_values(dash.UNPERCEIVED, "Boxes3D:centers")
    assert np.allclose(sorted(map(tuple, centres)), [(0.58, 0.0, 0.015), (0.58, 0.02, 0.015),
                                                     (0.6, 0.0, 0.015), (0.6, 0.02, 0.015)], atol=1e-6)


def test_flagged_joints_are_marked_at_their_samples_only(tmp_path):
    """FR KNEE_RY torque-saturated in states 3-5 of 10, HL HIP_RX at a motion limit in state 7:
    marks at those samples, on the torque and the angle (exact: the values are copied)."""
    from lddaemon.core import protocol

    knee, hip = robot.joint_index(robot.FR, robot.KNEE_RY), robot.joint_index(robot.HL, robot.HIP_RX)
    rrd = tmp_path / "flags.rrd"
    with transport.Transport("memq://") as tp:
        recorder = TelemetryRecorder(tp, rrd)
        for k in range(10):
            m = protocol.new_state()
            m.seq, m.utime = k + 1, 1_000_000 + 10_000 * k
            m.tau = [0.1 * k + 0.01 * i for i in range(robot.NUM_JOINTS)]
            m.q = [0.2 + 0.001 * k] * robot.NUM_JOINTS
            flags = [0] * robot.NUM_JOINTS
            if 3 <= k <= 5:
                flags[knee] = ldlcm.robot_state_t.TORQUE_SATURATED
            if k == 7:
                flags[hip] = ldlcm.robot_state_t.AT_MOTION_LIMIT | ldlcm.robot_state_t.USER_LIMIT
            m.joint_flags = flags
            tp.publish(transport.CH_STATE, m)
            recorder.poll(0.0)
        recorder.close()
    rec = Recording(rrd)
    t, v = rec.rows(dash.joint_path(robot.FR, robot.KNEE_RY, "saturated"), "Scalars:scalars")
    assert np.allclose(t, [1.03, 1.04, 1.05])
    assert np.allclose(np.ravel(v), [0.1 * k + 0.01 * knee for k in (3, 4, 5)])
    t, v = rec.rows(dash.joint_path(robot.HL, robot.HIP_RX, "at_limit"), "Scalars:scalars")
    assert np.allclose(t, [1.07]) and np.allclose(np.ravel(v), [0.207])
    marked = {p for p in rec.temporal_paths if p.endswith(("/saturated", "/at_limit"))}
    assert marked == {"/" + dash.joint_path(robot.FR, robot.KNEE_RY, "saturated"),
                      "/" + dash.joint_path(robot.HL, robot.HIP_RX, "at_limit")}
    # every joint's marks are declared (named, red), flagged or not
    assert "/" + dash.joint_path(robot.FL, robot.HIP_RX, "saturated") in rec.static


def test_every_daemon_mode_has_a_lane_colour():
    assert set(MODE_COLORS) == {mode.name for mode in Mode}


def _entity(path: str) -> str:
    return "/" + path.strip("/")


def _query_paths(origin: str, query: list[str]) -> list[str]:
    # A query line is "[+ |- ]path": the path may start with $origin and end with /**.
    return [_entity(line.lstrip("+ ").replace("$origin", origin)) for line in query
            if not line.startswith("-")]


def test_the_blueprint_shows_what_the_recorder_writes(walk):
    """Both ways: every path a view names exists, every recorded time series is in some view."""
    rec, _ = walk
    rows = rec.blueprint_rows()
    views = {entity: components["ViewBlueprint:space_origin"][0] for entity, components in rows.items()
             if "ViewBlueprint:space_origin" in components}
    assert len(views) > 40
    shown: list[str] = []
    for view, origin in views.items():
        shown += _query_paths(_entity(origin), rows[f"{view}/ViewContents"]["ViewContents:query"])
    tracked = [_entity(c["EyeControls3D:tracking_entity"][0]) for c in rows.values()
               if "EyeControls3D:tracking_entity" in c]
    assert tracked == [_entity(dash.robot_link_path(dash.ROBOT, TRUNK_LINK))]
    for path in shown + tracked:
        if path.endswith("/**"):
            assert any(p.startswith(path[:-2]) for p in rec.paths), path
        else:
            assert path in rec.paths, f"a view shows {path}, which the recorder never writes"
    for path in rec.temporal_paths:
        assert any(path == s or (s.endswith("/**") and path.startswith(s[:-2])) for s in shown), \
            f"{path} is recorded but no dashboard shows it"
    # The tab the recorder was asked for ("legs") is the active one.
    (active,) = [c["ContainerBlueprint:active_tab"][0] for c in rows.values()
                 if "ContainerBlueprint:active_tab" in c]
    assert rows[_entity(active)]["ContainerBlueprint:display_name"] == ["Legs"]


# -- the live process over real LCM ----------------------------------------

START_TIMEOUT_S = 30.0  # [s] imports of rerun and numpy in a niced process on a loaded 2-core VM
LOG_TIMEOUT_S = 10.0
N_STATES = 60


class LogLines:
    """The stderr lines of a process, read by a thread (a hung process must not hang the test)."""

    def __init__(self, proc: subprocess.Popen):
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=lambda: [self.lines.put(line) for line in proc.stderr], daemon=True).start()

    def wait_for(self, text: str, timeout_s: float) -> str:
        deadline = time.monotonic() + timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            try:
                line = self.lines.get(timeout=remaining)
            except queue.Empty:
                break
            self.seen.append(line)
            if text in line:
                return line
        raise AssertionError(f"{text!r} not logged in {timeout_s:.0f} s; got:\n{''.join(self.seen)}")


def _robot_state(k: int) -> ldlcm.robot_state_t:
    m = ldlcm.robot_state_t()
    m.utime, m.seq = 10_000 * k, k
    m.imu_quat = (0.0, 0.0, 0.0, 1.0)
    m.q = [0.001 * k + 0.1 * i for i in range(robot.NUM_JOINTS)]
    m.foot_force = [[0.0, 0.0, 6.7]] * robot.NUM_LEGS
    return m


def _status(k: int) -> ldlcm.daemon_status_t:
    m = ldlcm.daemon_status_t()
    m.utime, m.seq, m.tick = 10_000 * k, k, k
    m.mode, m.mode_name, m.phase, m.swing_leg = m.BALANCING, "BALANCING", "four_leg", -1
    m.compute_ms, m.period_ms = 0.5, 10.0
    return m


def test_cli_records_live_lcm_and_flushes_on_sigterm(tmp_path, udpm_url):
    rrd = tmp_path / "live.rrd"
    cmd = [sys.executable, "-m", "lddaemon.telemetry.cli", "--url", udpm_url, "--save", str(rrd),
           "--report-s", "1", "--flush-s", "0.2", "--dashboard", "timing"]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    log = LogLines(proc)
    try:
        log.wait_for("recording LD_STATE", START_TIMEOUT_S)
        # Nobody publishes yet: it says so instead of waiting silently.
        assert "no LCM messages" in log.wait_for("no LCM messages", LOG_TIMEOUT_S)
        with transport.Transport(udpm_url) as tp:
            for k in range(N_STATES):
                tp.publish(transport.CH_STATE, _robot_state(k))
                tp.publish(transport.CH_STATUS, _status(k))
                time.sleep(0.01)
        assert "LD_STATE" in log.wait_for("hearing", LOG_TIMEOUT_S)
        proc.send_signal(signal.SIGTERM)
        log.wait_for("stopped after", LOG_TIMEOUT_S)
        assert proc.wait(timeout=LOG_TIMEOUT_S) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    rec = Recording(rrd)
    # Every state, including the ones still buffered when SIGTERM came (0.6 s of robot time,
    # flushed every 0.2 s while states arrive, the rest at exit).
    t, q = rec.scalars(dash.joint_path(robot.HL, robot.KNEE_RY, "q"))
    k = np.arange(N_STATES)
    assert np.allclose(t, 0.01 * k)
    assert np.allclose(q, 0.001 * k + 0.1 * robot.joint_index(robot.HL, robot.KNEE_RY))
    assert rec.states(dash.MODE) == [(0.0, "BALANCING")]
    assert len(rec.scalars(dash.daemon_path("compute_ms"))[0]) == N_STATES
    assert rec.reader.blueprints(), "the file carries the dashboards"
