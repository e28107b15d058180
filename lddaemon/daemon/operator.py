"""Operator commands (LD_OPERATOR) for the daemon: parameters, controller, where to walk.

An :class:`OperatorDesk` takes each ``operator_command_t`` as it is delivered
(between ticks, on the loop thread): START / STOP / ESTOP / STAND / RESET
become :class:`~lddaemon.daemon.supervisor.Requests` for the next tick; the
run-time parameters (``speed``, ``walk_distance``, ``k_F``) are set and read
here, each with its one bound; SET_CONTROLLER switches the controller in use;
GOTO / VELOCITY go to the walk in progress (from its next step) or wait in
``pending_walk`` until the robot balances. Every SET/GET/controller/walk
command is answered on LD_PARAM_REPLY, echoing its sequence number.
"""

from __future__ import annotations

import logging
import math
import time

import ldlcm

from lddaemon.control.controllers import ControllerSpec
from lddaemon.control.whole_body import WholeBodyController
from lddaemon.core import transport
from lddaemon.daemon.supervisor import Mode, Requests, Supervisor, fault_names
from lddaemon.daemon.walking import WalkCommand, Walker, trunk_yaw
from lddaemon.estimation.estimator import TrunkEstimator

log = logging.getLogger("lddaemon")

# Desired walking speed [m/s]: the one bound of the config and the run-time parameter.
SPEED_RANGE = (0.0, 0.3)
# Straight-ahead walk length [m]: the one bound of the config and the run-time parameter.
WALK_DISTANCE_RANGE = (0.0, 50.0)


class OperatorDesk:
    """The operator's side of the daemon (see the module docstring).

    ``speed`` [m/s] and ``walk_distance`` [m] start from ``behaviour``
    (config/daemon.yaml), ``spec`` is the walking controller; the daemon reads
    them each tick. ``pending_walk``: a GOTO / VELOCITY to start once the robot
    balances (None if none).
    """

    def __init__(self, tp: transport.Transport, requests: Requests, wbc: WholeBodyController, walker: Walker,
                 supervisor: Supervisor, estimator: TrunkEstimator, spec: ControllerSpec, behaviour):
        self.tp, self.requests, self.wbc, self.walker = tp, requests, wbc, walker
        self.supervisor, self.estimator = supervisor, estimator
        self.spec = spec
        self.speed = behaviour.speed_mps
        self.walk_distance = behaviour.walk_distance_m
        self.pending_walk: WalkCommand | None = None
        self.reply_seq = 0

    def _reply(self, request: ldlcm.operator_command_t, ok: bool, value: float, message: str) -> None:
        reply = ldlcm.param_reply_t()
        self.reply_seq += 1
        reply.utime = time.monotonic_ns() // 1000
        reply.seq = self.reply_seq
        reply.request_seq = request.seq
        reply.ok = 1 if ok else 0
        reply.name = request.name
        reply.value = value
        reply.message = message
        self.tp.publish(transport.CH_PARAM_REPLY, reply)

    def parameters(self) -> dict[str, tuple]:
        """Runtime parameters by name: (getter, setter, unit)."""

        def set_speed(v: float) -> None:
            if not SPEED_RANGE[0] < v <= SPEED_RANGE[1]:
                raise ValueError(f"speed must be in ({SPEED_RANGE[0]}, {SPEED_RANGE[1]}] m/s")
            self.speed = v

        def set_distance(v: float) -> None:
            if not WALK_DISTANCE_RANGE[0] <= v <= WALK_DISTANCE_RANGE[1]:
                raise ValueError(f"walk_distance must be in [{WALK_DISTANCE_RANGE[0]:g}, "
                                 f"{WALK_DISTANCE_RANGE[1]:g}] m")
            self.walk_distance = v

        def set_k_F(v: float) -> None:
            self.wbc.set_k_F(v)

        return {
            "speed": (lambda: self.speed, set_speed, "m/s"),
            "walk_distance": (lambda: self.walk_distance, set_distance, "m"),
            "k_F": (lambda: self.wbc.k_F, set_k_F, "1"),
        }

    def on_command(self, m: ldlcm.operator_command_t) -> None:
        C = ldlcm.operator_command_t
        if m.command == C.START:
            self.requests.start = True
        elif m.command == C.STOP:
            self.requests.stop = True
        elif m.command == C.ESTOP:
            self.requests.estop = True
        elif m.command == C.STAND:
            self.requests.stand = True
        elif m.command == C.RESET:
            self.requests.reset = True
        elif m.command in (C.GOTO, C.VELOCITY):
            self._on_walk_command(m)
            return
        elif m.command == C.SET_SPEED:
            self._set_param(m, "speed", m.value)
            return
        elif m.command == C.SET_CONTROLLER:
            try:
                self.spec = ControllerSpec.parse(m.name)
            except ValueError as e:
                self._reply(m, False, 0.0, str(e))
                return
            log.info("controller switched to %s", self.spec.name)
            self._reply(m, True, 0.0, f"controller {self.spec.name}")
            return
        elif m.command in (C.SET_PARAM, C.GET_PARAM):
            if m.command == C.SET_PARAM:
                self._set_param(m, m.name, m.value)
            else:
                params = self.parameters()
                if m.name not in params:
                    self._reply(m, False, 0.0, f"unknown parameter; known: {sorted(params)}")
                else:
                    self._reply(m, True, params[m.name][0](), params[m.name][2])
            return
        self._reply(m, True, 0.0, f"command {m.command} accepted")

    def _on_walk_command(self, m: ldlcm.operator_command_t) -> None:
        """GOTO / VELOCITY: walking, the next lift-off plans toward it; balancing (or
        before standing up), it starts a walk."""
        est = self.estimator.estimate if self.estimator.has_pose else None
        if est is None:
            self._reply(m, False, 0.0, "no trunk pose yet")
            return
        if m.command == ldlcm.operator_command_t.GOTO:
            cmd = WalkCommand(goal=tuple(float(a) for a in m.pose))
            text = f"goto ({m.pose[0]:.3f}, {m.pose[1]:.3f}) m, {math.degrees(m.pose[2]):.1f} deg"
        else:
            origin = (float(est.p_WB[0]), float(est.p_WB[1]), trunk_yaw(est.quat_WB))
            cmd = WalkCommand(twist=tuple(float(a) for a in m.twist), origin=origin,
                              duration=m.duration if m.duration > 0 else math.inf)
            text = (f"velocity ({m.twist[0]:.3f}, {m.twist[1]:.3f}) m/s, {m.twist[2]:.3f} rad/s"
                    + (f" for {m.duration:g} s" if m.duration > 0 else " until stop"))
        if self.supervisor.mode in (Mode.WALKING, Mode.STOPPING):
            self.walker.set_command(cmd)
            text += ": from the next step"
        elif self.supervisor.mode == Mode.SAFE:
            self._reply(m, False, 0.0, f"refused: SAFE ({fault_names(self.supervisor.faults.active)})")
            return
        else:
            self.pending_walk = cmd
            self.requests.start = True
        log.info("operator: %s", text)
        self._reply(m, True, 0.0, text)

    def _set_param(self, m: ldlcm.operator_command_t, name: str, value: float) -> None:
        params = self.parameters()
        if name not in params:
            self._reply(m, False, 0.0, f"unknown parameter {name!r}; known: {sorted(params)}")
            return
        try:
            params[name][1](value)
        except ValueError as e:
            self._reply(m, False, params[name][0](), str(e))
            return
        log.info("parameter %s = %g", name, value)
        self._reply(m, True, params[name][0](), params[name][2])

