"""Publish: the daemon's status message, LD_STATUS, once per tick.

A :class:`StatusReport` fills the one ``daemon_status_t`` from the tick's
collaborators (mode and faults, timing, the robot link's health, the walk and
its measures, the goal, the operator's parameters) and publishes it. It only
reads them.
"""

from __future__ import annotations

import math

import ldlcm
import numpy as np

from lddaemon.core import transport
from lddaemon.daemon import rate
from lddaemon.daemon.behaviour import Behaviour
from lddaemon.daemon.health import HealthMonitor
from lddaemon.daemon.operator import OperatorDesk
from lddaemon.daemon.supervisor import Fault, Supervisor, fault_names
from lddaemon.daemon.walk_command import trunk_yaw
from lddaemon.daemon.walking import Walker
from lddaemon.estimation.estimator import TrunkEstimator

_IDENTITY_XYZW = (0.0, 0.0, 0.0, 1.0)


class StatusReport:
    """The daemon_status_t of each tick (see the module docstring)."""

    def __init__(self, tp: transport.Transport, supervisor: Supervisor, health: HealthMonitor,
                 estimator: TrunkEstimator, behaviour: Behaviour, walker: Walker, operator: OperatorDesk):
        self.tp, self.supervisor, self.health, self.estimator = tp, supervisor, health, estimator
        self.behaviour, self.walker, self.operator = behaviour, walker, operator
        self.msg = ldlcm.daemon_status_t()
        self._faults: Fault | None = None  # faults whose names the message holds
        self._zeros = np.zeros(3)

    def publish(self, now_ns: int, tick: int, pacer: rate.Pacer, timing: rate.TickTiming) -> None:
        """Fill and publish the status of tick number ``tick`` at host time ``now_ns``
        (monotonic), with the ``pacer``'s statistics and this tick's ``timing``."""
        st = self.msg
        sv, h, b, w = self.supervisor, self.health, self.behaviour, self.walker
        st.utime = now_ns // 1000
        st.seq = tick
        st.tick = tick
        st.session = h.session
        st.state_seq = -1 if h.last_state is None else h.last_state.seq
        st.operator_seq = self.operator.taken_seq
        st.mode = int(sv.mode)
        st.mode_name = sv.mode.name
        st.faults = int(sv.faults.active)
        if sv.faults.active != self._faults:  # names only when they change (cost)
            self._faults = sv.faults.active
            st.fault_names = fault_names(sv.faults.active)
        st.period_ms = 0.0 if math.isnan(timing.period_ms) else timing.period_ms
        st.lateness_ms = timing.lateness_ms
        st.compute_ms = pacer.last_compute_ms
        st.compute_p99_ms = pacer.compute.p99() if len(pacer.compute) else 0.0
        st.deadline_misses = pacer.deadline_misses
        st.skipped_ticks = pacer.skipped_ticks
        st.rejected_messages = self.tp.rejected_total
        st.watchdog_freezes = h.watchdog_freezes
        st.state_age_ms = (-1.0 if h.last_state is None
                           else max(0.0, (now_ns - h.state_recv_ns) / 1e6))
        st.state_loss, st.command_loss, st.link_rtt_ms = h.link.state_loss, h.link.command_loss, h.link.rtt_ms
        if b.plan_ref is not None:
            ph = w.plan.phase_at(w.t)
            st.phase, st.swing_leg = ph.name, ph.swing_leg
            st.step_progress = min(1.0, max(0.0, (w.t - ph.t0) / max(ph.t1 - ph.t0, 1e-9)))
        else:  # "planning" while a walk's first plan is being made
            st.phase = "planning" if w.starting else sv.mode.name.lower()
            st.swing_leg, st.step_progress = -1, 0.0
        st.speed = self.operator.speed
        st.controller = self.operator.spec.name
        st.distance = b.distance
        st.touchdown_target = b.swing_target if b.swing_leg >= 0 else self._zeros
        st.trunk_target = self._zeros if b.plan_ref is None else w.to_world(b.plan_ref.p_WB)
        st.steps = b.steps
        st.foothold_error = b.foothold_error
        st.goal_state = w.goal_state
        est = self.estimator.estimate if self.estimator.has_pose else None
        if est is None:
            st.estimate_utime, st.p_WB, st.quat_WB = -1, self._zeros, _IDENTITY_XYZW
        else:
            st.estimate_utime, st.p_WB, st.quat_WB = round(est.t * 1e6), est.p_WB, est.quat_WB
        if w.command is not None and est is not None:
            goal, st.goal_distance, st.goal_yaw_error = w.goal_errors(est.p_WB, trunk_yaw(est.quat_WB))
            st.goal = goal
        else:
            st.goal, st.goal_distance, st.goal_yaw_error = self._zeros, 0.0, 0.0
        st.walk_reason = w.reason
        st.replan_ms = w.replan_ms
        st.friction_ratio = h.friction_ratio
        self.tp.publish(transport.CH_STATUS, st)
