"""Control, per mode: the whole-body reference of each mode that stands or walks.

A :class:`Behaviour` turns the mode the supervisor chose into the reference
the whole-body controller tracks this tick, and tells the supervisor how far
the mode's motion has got:

* STANDING_UP, SITTING: the joint-space moves of :mod:`lddaemon.daemon.standup`,
  with the stand-up controller;
* BALANCING, WALKING, STOPPING: the walk (:class:`~lddaemon.daemon.walking.Walker`:
  the plan in force, replanning in the planner process, arrival): entering
  WALKING starts the walk the operator sent (or the course straight ahead),
  each tick advances the plan and samples its reference; without a plan, or
  while a walk's first plan is being made, the posture last commanded is held
  on four feet. It also measures the walk:
  the trunk's path length, the steps and the foothold error at each planned
  touch-down (Table I).

The other modes (WAITING, LIMP, SAFE) command no reference: the daemon's tick
sends LIMP or the damped hold for them; but SAFE entered from a walk for a stale
state, a stale VICON pose or an e-stop first sets the swing foot down on the plan
(:meth:`Behaviour.landing`).
"""

from __future__ import annotations

import math

import numpy as np

from lddaemon.control.controllers import ControllerSpec
from lddaemon.control.whole_body import WholeBodyReference
from lddaemon.core import robot
from lddaemon.daemon.command import CommandWriter
from lddaemon.daemon.operator import OperatorDesk
from lddaemon.daemon.standup import PostureMove
from lddaemon.daemon.supervisor import WALK_MODES, Mode, Supervisor
from lddaemon.daemon.walk_command import WalkCommand, trunk_yaw
from lddaemon.daemon.walking import Walker
from lddaemon.estimation.estimator import TrunkEstimate
from lddaemon.model.rigid_body import RigidBodyModel
from lddaemon.planning.references import Reference, generalized_reference
from lddaemon.planning.terrain import HeightMap


class Behaviour:
    """Mode -> whole-body reference (see the module docstring).

    ``model``: updated at the measured state before :meth:`reference`;
    ``operator``: the walking controller, speed, walk distance and the walk sent
    before the robot balanced; ``command``: the set points last commanded (held,
    or where sitting down starts); ``supervisor``: the first tick of a mode, and
    the fall-back to BALANCING when a walk has nothing to walk.

    Read by the status: ``plan_ref`` (the plan's reference of this tick, None
    without a plan in force), ``distance`` [m] (the trunk's path while walking),
    ``steps`` and ``foothold_error`` [m] (at the last planned touch-down, -1
    before any), ``swing_leg`` and ``swing_target`` (3,) [m, W] (where the
    swing foot is to step).
    """

    def __init__(self, model: RigidBodyModel, walker: Walker, posture: PostureMove, operator: OperatorDesk,
                 command: CommandWriter, supervisor: Supervisor):
        self.model, self.walker, self.posture = model, walker, posture
        self.operator, self.command, self.supervisor = operator, command, supervisor
        self.plan_ref: Reference | None = None
        self.distance = 0.0
        self._last_xy: np.ndarray | None = None
        self.steps = 0
        self.foothold_error = -1.0
        self.swing_leg = -1
        self.swing_target = np.zeros(3)
        self._ref = WholeBodyReference.zeros()
        self._ref_qv = (np.zeros(robot.NQ), np.zeros(robot.NV))  # generalized_reference's q, v

    def progress(self, mode: Mode, est: TrunkEstimate | None, robot_seen: bool,
                 heightmap: HeightMap | None) -> dict[str, bool]:
        """How far the motion of ``mode`` (the mode of the last tick) has got, as the
        supervisor's keywords: ``standup_done``, ``sit_done``, ``walk_done`` (the plan ran
        out; a walk that ended outside its goal's tolerances walks again first, when the
        robot is seen) and ``stop_point_reached`` (STOPPING on four legs)."""
        w = self.walker
        walk_done = w.plan is not None and mode in WALK_MODES and w.done
        if walk_done and mode == Mode.WALKING and est is not None and robot_seen and w.arrive(
                self.model.p_WF.copy(), est.p_WB, trunk_yaw(est.quat_WB), self.operator.speed, heightmap):
            walk_done = False  # one more walk to correct the arrival
        return {"standup_done": mode == Mode.STANDING_UP and self.posture.done,
                "sit_done": mode == Mode.SITTING and self.posture.done,
                "walk_done": walk_done,
                "stop_point_reached": mode == Mode.STOPPING and (w.plan is None or w.four_leg())}

    def reference(self, mode: Mode, was: Mode, est: TrunkEstimate, frozen: bool,
                  heightmap: HeightMap | None) -> tuple[WholeBodyReference, ControllerSpec]:
        """The reference for ``mode`` (STANDING_UP, SITTING, BALANCING, WALKING or
        STOPPING; ``was``: the mode of the last tick) and the controller to track it
        with. ``frozen``: the robot's watchdog holds it, the plan waits."""
        ref = self._ref
        if mode in (Mode.STANDING_UP, Mode.SITTING):
            if self.supervisor.entered:
                if mode == Mode.STANDING_UP:
                    self.posture.stand_up(est.q)
                    self.walker.drop_plan()  # balance on the stand-up's posture, walk from it
                else:
                    self.posture.sit_down(self.command.q_d)
            self.posture.reference(ref)
            self.plan_ref = None
            return ref, self.posture.spec
        self._walk_reference(mode, was, est, frozen, heightmap, ref)
        return ref, self.operator.spec

    def _walk_reference(self, mode: Mode, was: Mode, est: TrunkEstimate, frozen: bool,
                        heightmap: HeightMap | None, ref: WholeBodyReference) -> None:
        """BALANCING, WALKING, STOPPING: the walk's reference (or the posture held)."""
        sv, w = self.supervisor, self.walker
        yaw = trunk_yaw(est.quat_WB)
        if mode == Mode.WALKING and sv.entered:
            cmd, self.operator.pending_walk = self.operator.pending_walk, None
            resuming = cmd is None and sv.resuming_walk
            if resuming:  # the walk a degraded link stopped goes on (its goal, its distance);
                cmd = w.command  # a velocity walk does not: its targets run on the walk's clock
                if cmd is None or cmd.goal is None:
                    sv.force(Mode.BALANCING)
                    self._hold_reference(ref)
                    self.plan_ref = None
                    return
            elif cmd is None:  # START or the automatic walk: the course straight ahead
                dist = self.operator.walk_distance
                cmd = WalkCommand(goal=(float(est.p_WB[0] + dist * math.cos(yaw)),
                                        float(est.p_WB[1] + dist * math.sin(yaw)), yaw))
            w.set_command(cmd)
            if not resuming:
                self.distance = 0.0
            self._last_xy = est.p_WB[:2].copy()
            self.swing_leg = -1
            w.start(self.model.p_WF.copy(), est.p_WB.copy(), yaw, self.operator.speed, heightmap)
        elif mode == Mode.BALANCING and was in WALK_MODES:
            w.finish(est.p_WB, yaw)
        if w.starting and mode != Mode.WALKING:
            w.close()  # a STOP or a degraded link before the walk's first plan: no walk
        if w.starting:
            started = w.collect_start(est.p_WB, yaw)
            if started is None:  # being made: hold the posture
                self._hold_reference(ref)
                self.plan_ref = None
                return
            if not started:
                sv.force(Mode.BALANCING)  # nothing to walk: balance (reason in the status, logged)
                mode = Mode.BALANCING
        if w.plan is None:
            self._hold_reference(ref)
            self.plan_ref = None
            return
        # A frozen robot holds its joints (its watchdog): the plan waits with it, so that
        # the references do not jump ahead when the robot is re-enabled.
        if not frozen and (mode == Mode.WALKING or (mode == Mode.STOPPING and not w.four_leg())):
            w.advance(self.model.p_WF.copy(), self.operator.speed, heightmap, replan=mode == Mode.WALKING)
        self._track_touchdown(w.plan.phase_at(w.t).swing_leg)
        if mode in WALK_MODES:  # unperceived terrain: a swing foot stops on it, a stance foot follows down
            w.plan.touch_down_early(w.t, est.contact, self.model.p_WF)
            w.plan.settle(w.t, est.contact, self.model.p_WF)  # a stance foot that slid off an edge
            xy = est.p_WB[:2]
            self.distance += float(np.hypot(*(xy - self._last_xy)))
            self._last_xy = xy.copy()
        r = w.reference(est.p_WB, yaw) if mode in WALK_MODES else w.reference()
        self._fill(r, ref)
        if r.swing_leg >= 0:
            self.swing_target[:] = w.to_world(r.p_WF_touchdown)  # where the robot is to step, in W

    def landing(self, entered: bool, frozen: bool) -> WholeBodyReference | None:
        """SAFE entered from a walk (``Supervisor.landing``, docs/faults.md F28): the swing
        in progress goes on along the plan to its touch-down (:meth:`Walker.land`), then the
        plan's posture is held at rest on four feet. No measured state is tracked (it may be
        stale): the model is to be updated at the plan's (:attr:`ref_state`). ``entered``: SAFE's
        first tick; ``frozen``: the robot's watchdog holds it, the plan waits. None
        without a plan in force (a walk's first plan being made)."""
        w = self.walker
        if w.plan is None or w.starting:
            return None
        if entered:
            w.land()
        landed = w.coast(advance=not frozen)
        ref = self._ref
        self._fill(w.reference(), ref)
        if landed:
            ref.qd_d[:] = 0.0
            ref.vdot_d[:] = 0.0
            ref.on_four_feet()
            self._ref_qv[1][:] = 0.0
        return ref

    @property
    def ref_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The generalized ``(q (19,), v (18,))`` of the reference last filled (Pinocchio's
        order, the reference's world frame)."""
        return self._ref_qv

    def _fill(self, r: Reference, ref: WholeBodyReference) -> None:
        """The whole-body reference of the plan's reference ``r``."""
        generalized_reference(r, self.model.ordering, out=(*self._ref_qv, ref.vdot_d))
        ref.q_d[:] = r.q_d
        ref.qd_d[:] = r.qd_d
        ref.stance[:] = r.stance
        ref.load[:] = r.load
        self.plan_ref = r

    def _hold_reference(self, ref: WholeBodyReference) -> None:
        """Hold the joint angles last commanded, at rest on four feet (while planning)."""
        ref.q_d[:] = self.command.msg.q_d
        ref.qd_d[:] = 0.0
        ref.vdot_d[:] = 0.0
        ref.on_four_feet()

    def _track_touchdown(self, swing_leg: int) -> None:
        """At a planned touch-down: count it and measure the foothold error (Table I).

        ``swing_leg``: the plan's swing leg this tick (-1 for none). The error is
        the estimated foot position (VICON + kinematics) against the planned one.
        """
        prev = self.swing_leg
        if prev >= 0 and swing_leg != prev:
            self.steps += 1
            self.foothold_error = float(np.linalg.norm(self.model.p_WF[prev] - self.swing_target))
        self.swing_leg = swing_leg
