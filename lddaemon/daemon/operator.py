"""Operator commands (LD_OPERATOR) for the daemon: parameters, controller, where to walk.

An :class:`OperatorDesk` takes each ``operator_command_t`` as it is delivered
(between ticks, on the loop thread): START / STOP / ESTOP / STAND / RESET
become :class:`~lddaemon.daemon.supervisor.Requests` for the next tick; the
run-time parameters (``speed``, ``walk_distance``, ``k_F``) are set and read
here, each with its one bound (after the operator rule, :meth:`OperatorDesk.admit`:
numbers advance, so a replayed command is dropped); SET_CONTROLLER switches the controller in use;
GOTO / VELOCITY go to the walk in progress (from its next step) or wait in
``pending_walk`` until the robot balances. Every command is answered on
LD_PARAM_REPLY, echoing its sequence number: SET/GET/controller/walk commands at
once; START / STOP / STAND / RESET / ESTOP after the tick that acted on them
(:meth:`OperatorDesk.answer_requests`), with what the tick did: ``ok`` when the
mode changed as asked or already was what was asked for (START while walking,
STAND while balancing), refused with the reason when the request was not acted
on (START in SAFE, STAND while walking, STOP while standing up, ...), see
:func:`request_verdict`.
"""

from __future__ import annotations

import logging
import math
import time

import ldlcm

from lddaemon.control.controllers import ControllerSpec
from lddaemon.control.whole_body import WholeBodyController
from lddaemon.core import protocol, transport
from lddaemon.daemon.parameters import PARAMETERS
from lddaemon.daemon.supervisor import LATCHED, Fault, Mode, Requests, Supervisor, fault_names
from lddaemon.daemon.walk_command import WalkCommand, trunk_yaw
from lddaemon.daemon.walking import Walker
from lddaemon.estimation.estimator import TrunkEstimator

log = logging.getLogger("lddaemon")

Cmd = ldlcm.operator_command_t
# The requests the supervisor acts on at the next tick; answered after it.
TICK_REQUESTS = (Cmd.START, Cmd.STOP, Cmd.STAND, Cmd.RESET, Cmd.ESTOP)
REQUEST_NAMES = {Cmd.START: "start", Cmd.STOP: "stop", Cmd.STAND: "stand", Cmd.RESET: "reset",
                 Cmd.ESTOP: "estop"}
_STANDING = (Mode.STANDING_UP, Mode.BALANCING)
_WALKING = (Mode.WALKING, Mode.STOPPING)


def request_verdict(command: int, was: Mode, now: Mode, faults_was: Fault, faults_now: Fault,
                    walk_reason: str = "", resume: Mode | None = None) -> tuple[bool, str]:
    """(ok, text) for a START / STOP / STAND / RESET / ESTOP that arrived in mode ``was``
    with active faults ``faults_was``, after the tick that acted on it left ``now`` /
    ``faults_now`` and ``resume`` (``Supervisor.resume_mode``: what a stall resumes). The
    rules are the supervisor's (supervisor.py), read from their outcome: a request the tick
    did not act on is refused with the reason.
    """
    move = f"{was.name} -> {now.name}" if now != was else now.name
    if command == Cmd.ESTOP:
        return bool(faults_now & Fault.ESTOP), f"e-stop latched ({move}); `ctl reset` clears it"
    if command == Cmd.RESET:
        latched, still = Fault(faults_was & LATCHED), Fault(faults_now & LATCHED)
        if latched and still:
            return False, f"{fault_names(still)} observed again: latched again ({move})"
        return True, (f"cleared {fault_names(latched)}" if latched else "nothing was latched") + f" ({move})"
    if command == Cmd.STOP and was == Mode.SAFE and now == Mode.STOPPING:
        return True, f"stopping at the next four-leg stance ({move}: the walk resumed after a stall)"
    if command == Cmd.STOP and now == Mode.SAFE and resume == Mode.STOPPING:
        return True, "kept: SAFE (a stall); the walk stops at its next four-leg stance if it resumes"
    if now == Mode.SAFE or was == Mode.SAFE:
        return False, (f"SAFE ({fault_names(faults_now) or '-'}): not acted on, not kept; send it again "
                       "when the fault has cleared")
    not_seen = "no fresh robot state and trunk pose yet"
    if command == Cmd.START:
        if now == Mode.WALKING and was != Mode.WALKING:
            return True, f"walking ({move})"
        if was == Mode.WALKING:
            return True, "already walking"
        if was in (Mode.WAITING, Mode.LIMP):
            if now == Mode.STANDING_UP:
                return True, (f"standing up ({move}); not walking yet: `ctl start` again once "
                              "BALANCING (or `ctl goto X Y YAW` stands up and walks)")
            return False, f"{not_seen} ({now.name})"
        if was == Mode.BALANCING:
            return False, f"no walk started: {walk_reason or 'nothing to walk'}"
        return False, f"{was.name}: `ctl start` once BALANCING"  # STANDING_UP, STOPPING, SITTING
    if command == Cmd.STAND:
        if now == Mode.STANDING_UP and was != Mode.STANDING_UP:
            return True, f"standing up ({move})"
        if was in _STANDING:
            return True, f"already standing ({was.name})"
        if was in _WALKING:
            return False, f"{was.name}: `ctl stop` first; the robot balances when the walk has stopped"
        if was == Mode.SITTING:
            return False, "SITTING: `ctl stand` once it is down (LIMP)"
        return False, f"{not_seen} ({now.name})"
    if command == Cmd.STOP:
        if was == Mode.BALANCING and now == Mode.SITTING:
            return True, f"sitting down, then limp ({move})"
        if was == Mode.WALKING and now != Mode.WALKING:
            return True, f"stopping at the next four-leg stance ({move})"
        if was in (Mode.STOPPING, Mode.SITTING):
            return True, f"already {'stopping' if was == Mode.STOPPING else 'sitting down'}"
        if was == Mode.STANDING_UP:
            return False, "STANDING_UP: `ctl stop` once BALANCING"
        return False, f"nothing to stop ({was.name})"
    raise ValueError(f"not a tick request: {command}")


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
        self.guard = protocol.OperatorGuard()
        self.taken_seq = -1  # seq of the newest command the guard let through (LD_STATUS)
        # Tick requests waiting for their tick: (command, mode and faults when it arrived).
        self._awaiting: list[tuple[ldlcm.operator_command_t, Mode, Fault]] = []

    def _reply(self, request: ldlcm.operator_command_t, ok: bool, value: float, message: str,
               name: str | None = None) -> None:
        reply = ldlcm.param_reply_t()
        self.reply_seq += 1
        reply.utime = time.monotonic_ns() // 1000
        reply.seq = self.reply_seq
        reply.request_seq = request.seq
        reply.ok = 1 if ok else 0
        reply.name = request.name if name is None else name
        reply.value = value
        reply.message = message
        self.tp.publish(transport.CH_PARAM_REPLY, reply)

    def parameters(self) -> dict[str, tuple]:
        """Runtime parameters by name: (getter, setter, unit); the bounds are
        :data:`~lddaemon.daemon.parameters.PARAMETERS`'."""

        def set_speed(v: float) -> None:
            PARAMETERS["speed"].check(v)
            self.speed = v

        def set_distance(v: float) -> None:
            PARAMETERS["walk_distance"].check(v)
            self.walk_distance = v

        def set_k_F(v: float) -> None:
            PARAMETERS["k_F"].check(v)
            self.wbc.set_k_F(v)

        return {
            "speed": (lambda: self.speed, set_speed, PARAMETERS["speed"].unit),
            "walk_distance": (lambda: self.walk_distance, set_distance, PARAMETERS["walk_distance"].unit),
            "k_F": (lambda: self.wbc.k_F, set_k_F, PARAMETERS["k_F"].unit),
        }

    def answer_requests(self) -> None:
        """Answer the START / STOP / STAND / RESET / ESTOP of this tick, after the supervisor
        acted on them (called by the tick, before it clears the requests)."""
        for m, was, faults_was in self._awaiting:
            ok, text = request_verdict(m.command, was, self.supervisor.mode, faults_was,
                                       self.supervisor.faults.active, self.walker.reason,
                                       self.supervisor.resume_mode)
            name = REQUEST_NAMES[m.command]
            if not ok and self.supervisor.mode != Mode.SAFE:  # SAFE refusals: the tick logs them
                log.info("operator %s refused: %s", name, text)
            self._reply(m, ok, 0.0, text, name=name)
        self._awaiting.clear()

    def admit(self, m: ldlcm.operator_command_t) -> str | None:
        """The operator rule (:class:`protocol.OperatorGuard`), run by the transport before
        :meth:`on_command`: a dropped command is answered with the reason (a sender whose
        clock is behind learns why) and counted; the first drop of each reason is logged."""
        reason = self.guard.admit(m.seq, time.time_ns() // 1000)
        if reason is None:
            self.taken_seq = m.seq
            return None
        text = (f"refused: seq {m.seq} not after {self.guard.bar} (the last command taken): a replay, "
                "or a sender whose clock is behind" if reason == protocol.REPEATED else
                f"refused: seq {m.seq} more than {protocol.OPERATOR_AHEAD_S:g} s of microseconds ahead "
                "of the daemon's clock")
        if self.guard.dropped[reason] == 1:
            log.warning("operator command %s (counted from now on)", text)
        self._reply(m, False, 0.0, text, name=m.name)
        return f"{reason} (operator command {m.seq})"

    def on_command(self, m: ldlcm.operator_command_t) -> None:
        C = ldlcm.operator_command_t
        if m.command in TICK_REQUESTS:
            if m.command == C.START:
                self.requests.start = True
            elif m.command == C.STOP:
                self.requests.stop = True
            elif m.command == C.ESTOP:
                self.requests.estop = True
            elif m.command == C.STAND:
                self.requests.stand = True
            else:
                self.requests.reset = True
            self._awaiting.append((m, self.supervisor.mode, self.supervisor.faults.active))
            return
        if m.command in (C.GOTO, C.VELOCITY):
            self._on_walk_command(m)
            return
        elif m.command == C.SET_SPEED:
            self._set_param(m, "speed", m.value, reply_name="speed")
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
        self._reply(m, False, 0.0, f"unknown command {m.command}")

    def _on_walk_command(self, m: ldlcm.operator_command_t) -> None:
        """GOTO / VELOCITY: walking, the next lift-off plans toward it; balancing (or
        before standing up, or stopping), it starts a walk (once balancing)."""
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
        if self.supervisor.mode == Mode.WALKING:
            self.walker.set_command(cmd)
            text += ": from the next step"
        elif self.supervisor.mode == Mode.SAFE:
            self._reply(m, False, 0.0, f"refused: SAFE ({fault_names(self.supervisor.faults.active)})")
            return
        else:  # STOPPING finishes its step first (the walk it stops was judged on it)
            self.pending_walk = cmd
            self.requests.start = True
            if self.supervisor.mode == Mode.STOPPING:
                text += ": after the stop in progress"
        log.info("operator: %s", text)
        self._reply(m, True, 0.0, text)

    def _set_param(self, m: ldlcm.operator_command_t, name: str, value: float,
                   reply_name: str | None = None) -> None:
        """SET ``name`` to ``value``; the reply names ``reply_name`` (default: the request's)."""
        params = self.parameters()
        if name not in params:
            self._reply(m, False, 0.0, f"unknown parameter {name!r}; known: {sorted(params)}", reply_name)
            return
        try:
            params[name][1](value)
        except ValueError as e:
            self._reply(m, False, params[name][0](), str(e), reply_name)
            return
        log.info("parameter %s = %g", name, value)
        self._reply(m, True, params[name][0](), params[name][2], reply_name)

