"""Telemetry: LCM traffic -> rerun recording (a separate subscriber, never in the 100 Hz tick).

The recorder listens to the robot protocol (``LD_STATE``, ``LD_COMMAND``,
``LD_MOCAP``), the daemon's ``LD_STATUS`` and the simulator's ``SIM_TRUTH``,
buffers rows in preallocated numpy columns and sends them to rerun in batches
with ``send_columns`` (one call per entity per flush, instead of thousands of
``log`` calls). Entity paths mirror the frame tree::

    world/trunk              trunk pose (Transform3D) and box, from VICON
    world/truth/trunk        simulator truth (when SIM_TRUTH is present)
    world/truth/feet         foot centres (Points3D)
    joints/<LEG>/<JOINT>/{q,q_d,tau,ff}   per-joint scalars [rad, N m]
    feet/<LEG>/force_z       measured foot force, sensor frame z [N]
    daemon/{compute_ms,lateness_ms,period_ms,mode,faults,distance}

Timeline ``time`` is the robot clock of each message [s].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import ldlcm
import numpy as np
import rerun as rr

from lddaemon import robot, transport

TRUNK_HALF_SIZES = (0.15, 0.09, 0.04)  # [m], drawing only (littledog.md: 0.30 x 0.18 body)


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


class TelemetryRecorder:
    """Subscribes to the LCM channels and writes a rerun recording.

    ``rrd_path``: save to this .rrd file; ``spawn``: also stream to a viewer
    (``rerun`` must be on PATH). Call :meth:`poll` often (it drains LCM) and
    :meth:`close` at the end; rows are flushed every ``flush_s`` seconds of
    robot time.
    """

    def __init__(self, tp: transport.Transport, rrd_path: Path | None, spawn: bool = False,
                 flush_s: float = 1.0, application_id: str = "lddaemon"):
        self.rec = rr.RecordingStream(application_id)
        if rrd_path is not None:
            rrd_path.parent.mkdir(parents=True, exist_ok=True)
            self.rec.save(str(rrd_path))
        if spawn:
            self.rec.spawn(connect=True)
        self.tp = tp
        self.flush_s = flush_s
        self._last_flush_t = 0.0
        nj, nl = robot.NUM_JOINTS, robot.NUM_LEGS
        self.state = _Columns({"q": nj, "tau": nj, "q_d": nj, "ff": nj, "force": 3 * nl})
        self.truth = _Columns({"qpos": robot.NQ, "p_WF": 3 * nl})
        self.status = _Columns({"v": 8})
        self.mocap = _Columns({"p": 3, "quat": 4})
        tp.subscribe(transport.CH_STATE, ldlcm.robot_state_t, on_message=self._on_state)
        tp.subscribe(transport.CH_SIM_TRUTH, ldlcm.sim_truth_t, on_message=self._on_truth)
        tp.subscribe(transport.CH_STATUS, ldlcm.daemon_status_t, on_message=self._on_status)
        tp.subscribe(transport.CH_MOCAP, ldlcm.mocap_t, on_message=self._on_mocap)
        self._log_static()
        self.last_status: ldlcm.daemon_status_t | None = None
        self.last_truth: ldlcm.sim_truth_t | None = None
        self.first_truth: ldlcm.sim_truth_t | None = None
        self._t = 0.0

    def _log_static(self) -> None:
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.rec.log("world/trunk/body", rr.Boxes3D(half_sizes=[TRUNK_HALF_SIZES]), static=True)
        self.rec.log("world/truth/trunk/body", rr.Boxes3D(half_sizes=[TRUNK_HALF_SIZES],
                                                          colors=[(120, 120, 120)]), static=True)

    def _on_state(self, m: ldlcm.robot_state_t) -> None:
        self._t = m.utime * 1e-6
        self.state.append(self._t, q=m.q, tau=m.tau, q_d=m.q_d, ff=m.ff_d,
                          force=np.ravel(m.foot_force))

    def _on_truth(self, m: ldlcm.sim_truth_t) -> None:
        if self.first_truth is None:
            self.first_truth = m
        self.last_truth = m
        self.truth.append(m.utime * 1e-6, qpos=m.qpos, p_WF=np.ravel(m.p_WF))

    def _on_status(self, m: ldlcm.daemon_status_t) -> None:
        self.last_status = m
        self.status.append(self._t, v=(m.compute_ms, m.lateness_ms, m.period_ms, m.mode,
                                       m.faults, m.distance, m.state_age_ms, m.swing_leg))

    def _on_mocap(self, m: ldlcm.mocap_t) -> None:
        if m.trunk_age == 0:
            self.mocap.append(m.capture_utime * 1e-6, p=m.trunk_pos, quat=m.trunk_quat)

    def poll(self, timeout_s: float = 0.0) -> None:
        self.tp.drain(timeout_s)
        if self._t - self._last_flush_t >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        self._last_flush_t = self._t
        t, s = self.state.take()
        if len(t):
            times = [rr.TimeColumn("time", duration=t)]
            for leg in range(robot.NUM_LEGS):
                for j in range(robot.JOINTS_PER_LEG):
                    i = robot.joint_index(leg, j)
                    base = f"joints/{robot.LEGS[leg]}/{robot.JOINTS[j]}"
                    for name, key in (("q", "q"), ("q_d", "q_d"), ("tau", "tau"), ("ff", "ff")):
                        self.rec.send_columns(f"{base}/{name}", indexes=times,
                                              columns=rr.Scalars.columns(scalars=s[key][:, i]))
                self.rec.send_columns(f"feet/{robot.LEGS[leg]}/force_z", indexes=times,
                                      columns=rr.Scalars.columns(scalars=s["force"][:, 3 * leg + 2]))
        t, s = self.status.take()
        if len(t):
            times = [rr.TimeColumn("time", duration=t)]
            for col, name in enumerate(("compute_ms", "lateness_ms", "period_ms", "mode", "faults",
                                        "distance", "state_age_ms", "swing_leg")):
                self.rec.send_columns(f"daemon/{name}", indexes=times,
                                      columns=rr.Scalars.columns(scalars=s["v"][:, col]))
        t, s = self.truth.take()
        if len(t):
            times = [rr.TimeColumn("time", duration=t)]
            quat_xyzw = s["qpos"][:, [4, 5, 6, 3]]
            self.rec.send_columns("world/truth/trunk", indexes=times, columns=rr.Transform3D.columns(
                translation=s["qpos"][:, 0:3], quaternion=quat_xyzw))
            feet = s["p_WF"].reshape(-1, robot.NUM_LEGS, 3)
            self.rec.send_columns("world/truth/feet", indexes=times, columns=rr.Points3D.columns(
                positions=feet.reshape(-1, 3)).partition([robot.NUM_LEGS] * len(t)))
        t, s = self.mocap.take()
        if len(t):
            times = [rr.TimeColumn("time", duration=t)]
            self.rec.send_columns("world/trunk", indexes=times, columns=rr.Transform3D.columns(
                translation=s["p"], quaternion=s["quat"]))

    def close(self) -> None:
        self.flush()
        self.rec.flush()
        self.rec.disconnect()
