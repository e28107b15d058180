"""The walk behaviour of the daemon: where to go, the plan in force, replanning at every lift-off.

A :class:`Walker` holds the walk's command (a goal pose, or a velocity that
moves a target pose along), the :class:`~lddaemon.planning.references.WalkPlan`
in force and its clock. Each tick of WALKING or STOPPING it advances the
plan clock and returns the reference; at every lift-off it plans the next
``horizon_pairs`` pairs anew from the stance as measured (kinematics +
VICON): each foot that landed since stands in the plan where it is measured
(blended in, :meth:`Walker._rebase`), the rest of the difference is the drift
that moves the targets; the joint references stay continuous
(``lddaemon.planning.references``, "Joining plans"). Each plan ends at rest
in a square stance, so a plan that cannot be replaced (a replanning that
fails, a blocked foothold) still brings the robot to a stop on four legs.

A new goal, velocity or speed takes effect at the next lift-off. A walk is over when
its plan is: the goal is reached if the estimated trunk pose is within the tolerances.

Every plan is made in the planner process, the first one from rest too: the tick
never carries a plan's 15-40 ms (made in the tick, it froze the robot's watchdog). In
real time the loop never waits for one: a walk starts when its first plan is
in (the robot holds its posture meanwhile), a replanning starts earlier
(``REPLAN_LEAD_REALTIME_S``), and one late for its lift-off joins when it
comes, from the lift-off instant (the references jump by what the two plans
differ in those ticks, mostly in the swing leg), or is given up after
``REPLAN_LATE_S`` and the plan in force goes on. In lockstep every plan is
waited for where it is needed, so that a run is the same bit for bit.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque

import ldlcm
import numpy as np

from lddaemon.core import robot
from lddaemon.daemon import planner_process
from lddaemon.daemon.walk_command import Targets, WalkCommand, drift_toward, point_in_world, pose_in_reference
from lddaemon.planning.attitude import trunk_attitude
from lddaemon.planning.cog import CogStart
from lddaemon.planning.gait import pose_error, wrap_angle
from lddaemon.planning.params import PlannerConfig
from lddaemon.planning.references import (
    Reference,
    WalkPlan,
    com_from_trunk,
    plan_walk,
    stance_drift,
    swing_aim,
)
from lddaemon.planning.terrain import HeightMap

log = logging.getLogger("lddaemon")

_S = ldlcm.daemon_status_t

# A plan for a lift-off is started this long [s] before it, in the planner process, so
# that the tick does not carry its time (make bench: replan).
REPLAN_LEAD_S = 0.03
# In real time earlier (replan p99 about 45 ms quiet), so that a plan is rarely late; the
# stance it starts from is the same (feet on the ground); lockstep keeps 30 ms (its runs).
REPLAN_LEAD_REALTIME_S = 0.08
# In real time a replanning not in this long [s] after its lift-off is given up (the plan in
# force has pairs left), a first plan after START_LATE_S.
REPLAN_LATE_S = 0.05
START_LATE_S = 1.0
# A landing (Walker.land) stops this long [s] before its touch-down.
LAND_SHORT_S = 1e-6
# Swings of a new plan made with it, in the planner process (the first two: a plan is
# replaced at its second lift-off).
SWINGS_MADE_AHEAD = 2
# Walks again from its end to correct an arrival outside the tolerances at most this often.
ARRIVAL_RETRIES = 2
# [s] the plan's end held before the arrival is judged. Until session 12 the hold counted
# each of its ticks twice and this said 0.5: every walk measured so far held 0.25 s.
ARRIVAL_SETTLE_S = 0.25
HISTORY = 10_000  # replannings kept, ~40 min of walking (a list of all: ~11 MB a day)


class Walker:
    """Owns the walk: command, plan, plan clock, replanning (see the module docstring).

    ``cfg``: planner parameters; ``period`` [s]: control period; ``tolerance``:
    (position [m], yaw [rad]) of arrival; ``wait``: wait for every plan where it is
    needed (lockstep), else never (real time; the module docstring).
    """

    def __init__(self, cfg: PlannerConfig, period: float, tolerance: tuple[float, float],
                 wait: bool = True):
        self.cfg = cfg
        self.period = period
        self.tolerance = tolerance
        self.wait = wait
        # The planner closes on a target within half the arrival tolerance: the drift of
        # the trunk from its reference moves the target by millimetres at every step.
        self.step_tolerance = (0.5 * tolerance[0], 0.5 * tolerance[1])
        self.command: WalkCommand | None = None
        self.plan: WalkPlan | None = None
        self.t = 0.0  # plan time [s]
        self.walk_t = 0.0  # time walked since the command [s] (targets of a velocity walk)
        self.goal_state, self.reason, self.replan_ms = _S.GOAL_NONE, "", 0.0
        self.replan_times_ms: deque[float] = deque(maxlen=HISTORY)  # the last replannings' times
        self._replanned = -1  # step of the plan in force that was planned at its lift-off
        self._failed = False
        self._blocked_logged = False
        self._retries = 0
        self._halted = False  # a plan ended the walk where the robot stands (blocked)
        self.drift = np.zeros(3)  # measured minus reference stance (x, y [m], theta [rad]), last replan
        # The drift in force (to, from, theta): W = to + R(theta) (reference - from).
        self._view: tuple = (np.zeros(2), np.zeros(2), 0.0)
        # (step, touch-down time, mapped foothold xy, map) of the swing in progress; a map
        # frozen for the rest of a swing whose foothold a plan being made relies on
        self._swing_hold: tuple | None = None
        self._frozen_map: tuple | None = None
        self._rebased = np.zeros(robot.NUM_LEGS, dtype=bool)  # feet measured since their touch-down
        planner_process.start()
        self._job: tuple | None = None  # (lift-off time [s], future) of a plan being made
        self._start: tuple | None = None  # (future, time waited [s]) of a walk's first plan
        self._done_at: float | None = None  # walk time at which the plan in force ended
        self.late_joins: deque[float] = deque(maxlen=HISTORY)  # [s] after its lift-off (real time)
        self.given_up, self._land_at = 0, 0.0  # replannings given up (real time); a landing's end [s]

    @property
    def lead(self) -> float:  # [s] a replanning is started this long before its lift-off
        return REPLAN_LEAD_S if self.wait else REPLAN_LEAD_REALTIME_S

    # --- commands --------------------------------------------------------------------

    def set_command(self, command: WalkCommand) -> None:
        """A new goal or velocity: takes effect at the next lift-off (or the next walk)."""
        self.command = command
        self.walk_t = 0.0
        self._done_at = None  # on the walk clock just reset: a plan's end held settles anew
        self.goal_state = _S.GOAL_VELOCITY if command.final is None else _S.GOAL_ACTIVE
        self.reason = ""
        self._blocked_logged = False
        self._retries = 0
        self._halted = False

    def target_of(self, speed: float) -> Targets:
        """``target_of(j)`` for the planner: the command's target for pair j, seen in the
        reference's frame (through the inverse of the drift)."""
        if self.command is None:
            raise ValueError("no walk command")
        return Targets(self.command, self._view, self.walk_t, 0.5 * self.cfg.step_length / speed)

    def to_reference(self, pose) -> np.ndarray:
        """A pose (3,) of W in the reference's frame: the inverse of the drift in force."""
        return pose_in_reference(self._view, pose)

    def to_world(self, p) -> np.ndarray:
        """A point (3,) of the reference in W, through the drift in force (z unchanged)."""
        return point_in_world(self._view, p)

    # --- planning --------------------------------------------------------------------

    def start(self, p_WF: np.ndarray, p_WB: np.ndarray, yaw: float, speed: float,
              heightmap: HeightMap | None) -> None:
        """Start planning a walk from rest, in the planner process: the stance ``p_WF``
        (4, 3) [m, W], trunk at ``p_WB`` (3,) with yaw ``yaw`` [rad]. After an earlier
        walk, from its reference held since (its drift still in force), unless the robot
        stood up since (:meth:`drop_plan`). The walk is :attr:`starting` until
        :meth:`collect_start` takes the plan."""
        self.close()
        self.walk_t = 0.0
        self._rebased[:] = False
        if self.plan is not None:
            held = self.plan.cog_state(self.t)
            start = CogStart(held.p, np.zeros_like(held.p), np.zeros_like(held.p))
            p_WF = self.plan.feet_at(self.t)
        else:
            self._view = (np.zeros(2), np.zeros(2), 0.0)
            self.drift = np.zeros(3)
            c0 = com_from_trunk(np.asarray(p_WB[:2], dtype=float), np.asarray(p_WF)[:, :2].sum(axis=0))
            start = CogStart.at_rest(c0, float(p_WB[2]), yaw, *trunk_attitude(p_WF, yaw, self.cfg))
        args = self._plan_args(p_WF, start, robot.CRAWL_SWING_ORDER[0], speed, heightmap, None)
        self._start = (planner_process.submit(self._plan_job, args), 0.0)

    def _ready(self, future) -> bool:  # a plan is taken now: it is in, or (lockstep) waited for
        return self.wait or future.done()

    @property
    def starting(self) -> bool:
        """A walk's first plan is being made."""
        return self._start is not None

    def collect_start(self, p_WB: np.ndarray, yaw: float) -> bool | None:
        """Take the first plan of the walk :meth:`start` began, if it is in (with
        ``wait``: waits for it); None while it is not. False if no step can be planned,
        or the plan took longer than ``START_LATE_S`` (real time): the walk ends there,
        judged from the estimated trunk ``p_WB``, ``yaw`` (reason set, logged)."""
        future, waited = self._start
        if not self._ready(future):
            if waited < START_LATE_S:
                self._start = (future, waited + self.period)
                return None
            self.close()
            log.error("the walk's first plan took longer than %.1f s: not walking", START_LATE_S)
            self.reason = "planning timed out"
            plan = None
        else:
            self._start = None
            plan = self._accept(self._result(future))
        if plan is None or plan.steps.num_steps == 0:
            self._end_reason(p_WB, yaw)
            return False
        self._take(plan)
        return True

    def _plan_args(self, p_WF, start: CogStart, next_leg: int, speed: float, heightmap, other_yaw):
        """Everything a plan needs, fixed now: the command's targets and the drift in force."""
        hm = None if heightmap is None else heightmap.seen_through(self._view)
        return (np.array(p_WF), start, next_leg, self.target_of(speed), self.cfg, speed, hm,
                self.cfg.horizon_pairs, other_yaw, self.step_tolerance)

    @staticmethod
    def _plan_job(args) -> tuple[WalkPlan | Exception, float]:
        """``plan_walk(*args)`` and its CPU time [ms], in the planner process; the swings of
        its first two steps (all a replanned plan uses; ~0.6 ms each) made too, untimed."""
        t0 = time.thread_time()
        try:
            out: WalkPlan | Exception = plan_walk(*args)
        except ValueError as e:  # UnreachableError, a degenerate stance
            out = e
        ms = 1e3 * (time.thread_time() - t0)
        if not isinstance(out, Exception):
            try:
                for step in [ph.step for ph in out.cog.phases if ph.swing_leg >= 0][:SWINGS_MADE_AHEAD]:
                    out.swing(step)
            except ValueError:  # raised again where the tick samples it, as without this
                pass
        return out, ms

    def _accept(self, result: tuple[WalkPlan | Exception, float]) -> WalkPlan | None:
        plan, self.replan_ms = result
        self.replan_times_ms.append(self.replan_ms)
        if isinstance(plan, Exception):
            if not self._failed:
                log.warning("replanning failed (%s): finishing the plan in force", plan)
            self._failed = True
            self.reason = f"replanning failed: {plan}"
            return None
        self._failed = False
        sp = plan.step_plan
        if sp.blocked and not self._blocked_logged:  # once per walk: each replan meets it again
            log.info("a foothold is missing: shorter steps, or a stop before it (%s)", sp.blocked)
            self._blocked_logged = True
        if sp.stopped:
            # No way forward: this plan ends the walk where the robot stands; it is not
            # replanned (each replan would close in place again: marking time).
            self._halted = True
        if not self._halted or sp.blocked:
            self.reason = f"blocked: {sp.blocked}" if sp.blocked else ""
        return plan

    def _take(self, plan: WalkPlan) -> None:
        self.plan = plan
        self._done_at = None
        self._swing_hold = None
        self._frozen_map = None
        self.t = 0.0
        # Its first swing was planned now, even if the COG makes it wait a little.
        self._replanned = next((ph.step for ph in plan.cog.phases if ph.swing_leg >= 0), -1)

    def advance(self, p_WF: np.ndarray, speed: float, heightmap: HeightMap | None, replan: bool) -> None:
        """One period of plan time; at a lift-off (``replan``: WALKING) a new plan.

        The new plan continues the reference (its stance and COG state). The
        measured feet ``p_WF`` (4, 3) [m, W] (kinematics + VICON; all four are
        on the ground at a lift-off) against the reference's give its drift
        (:func:`~lddaemon.planning.references.stance_drift`); the drift in force
        follows it by at most ``drift_step_m`` and ``drift_turn_deg`` per
        replanning and moves the targets into the reference's frame and the
        height map's lookups out of it.
        """
        plan = self.plan
        t_next = min(self.t + self.period, plan.duration)
        self.walk_t += self.period
        if self._swing_hold is not None and self._swing_hold[1] <= t_next:
            # The mapped swing touches down within this period: its foot stands there.
            step, _, xy, _ = self._swing_hold
            plan.hold_foothold(step, xy)
            self._swing_hold = None
        if not replan or self.command is None or self._halted:
            self._job = None  # stopping, or blocked: the plan in force ends the walk
            self.t = t_next
            return
        if self._job is None:
            # The next lift-off within the lead: plan it now, in the planner process.
            ph = next((p for p in plan.cog.phases if p.swing_leg >= 0 and self.t < p.t0 <= t_next
                       + self.lead and p.step != self._replanned), None)
            if ph is not None:
                self._submit(ph, p_WF, speed, heightmap)
        if self._job is not None and self._job[0] <= t_next:
            # Its lift-off falls in this period: the new plan starts at that instant, where
            # every foot is on the ground and the old plan's state is its own (C2 join).
            t_lift, future = self._job
            if not self._ready(future):  # real time: the plan in force goes on
                if t_next - t_lift > REPLAN_LATE_S:
                    self.close()
                    self.given_up += 1
                    log.warning("replanning not done %.0f ms after lift-off: given up", 1e3 * REPLAN_LATE_S)
                self.t = t_next
                return
            self._job = None
            new = self._accept(self._result(future))
            if new is not None:
                if t_lift <= self.t:  # its lift-off was in an earlier period: it joins late
                    self.late_joins.append(t_next - t_lift)
                new.join(plan, t_lift)  # heights and feet moved while it was made
                self._take(new)
                self.t = min(t_next - t_lift, new.duration)
                return
        self.t = t_next

    def _submit(self, ph, p_WF: np.ndarray, speed: float, heightmap: HeightMap | None) -> None:
        """Start planning from the lift-off ``ph`` of the plan in force, ahead of it."""
        plan = self.plan
        self._replanned = ph.step
        now = plan.phase_at(self.t)
        stood = np.ones(robot.NUM_LEGS, dtype=bool)
        if now.swing_leg >= 0:
            stood[now.swing_leg] = False  # in the air: no measure of the drift
            if self._swing_hold is not None and self._swing_hold[0] == now.step:
                # It touches down before the lift-off: its foothold is fixed now, the map
                # frozen for the rest of its swing, so that both plans agree on it.
                step, _, xy, smap = self._swing_hold
                plan.hold_foothold(step, xy)
                self._frozen_map = (step, smap)
                self._swing_hold = None
        stood &= ~plan.taking_load(self.t)  # unsettled: measured at the next replanning, as in the air
        feet = plan.feet_at(self.t)
        self._update_drift(feet, p_WF, stood)
        self._rebase(plan, feet, p_WF, stood, ph.swing_leg)
        args = self._plan_args(plan.feet_at(ph.t0), plan.cog_state(ph.t0), ph.swing_leg, speed,
                               heightmap, plan.other_side_yaw(ph.step, ph.swing_leg))
        self._job = (ph.t0, planner_process.submit(self._plan_job, args))

    def _rebase(self, plan: WalkPlan, ref: np.ndarray, p_WF: np.ndarray, stood, lifting: int) -> None:
        """Stance legs follow the real feet (issue 13 item 3): a foot that ``stood``, unmeasured
        since its touch-down, stands in ``plan`` where measured (``p_WF`` [m, W] through the drift,
        if within ``stance_measured_max_m`` of ``ref``, its feet now; :meth:`WalkPlan.stand_at`).
        Once per stance (later the trunk estimate's wobble would move it); ``lifting`` after its swing."""
        for leg in range(robot.NUM_LEGS):
            if stood[leg] and not self._rebased[leg]:
                xy = self.to_reference(p_WF[leg])[:2]
                if leg != lifting and math.dist(xy, ref[leg, :2]) <= self.cfg.stance_measured_max_m:
                    plan.stand_at(leg, self.t, xy)
                self._rebased[leg] = True
        self._rebased[lifting] = False

    @staticmethod
    def _result(future) -> tuple[WalkPlan | Exception, float]:
        try:
            return future.result()
        except Exception as e:  # the planner process died, or a plan could not be sent to it
            log.error("the planner process failed (%s: %s)", type(e).__name__, e)
            return e, 0.0

    def _update_drift(self, ref_WF: np.ndarray, p_WF: np.ndarray, stood=None, full: bool = False) -> None:
        """Fit the drift of the measured feet ``p_WF`` from the reference's ``ref_WF`` (the
        feet ``stood`` on the ground) and move the drift in force toward it."""
        c_m, c_r, theta = stance_drift(ref_WF, p_WF, stood)
        # At most one increment: a foot that slid off an unperceived edge must not swing the
        # whole plan round. Near the goal the steps are small and holonomic: in full, or the
        # walk would end off the goal by what the limits held back.
        final, cfg = self.command.final, self.cfg
        full = full or (final is not None and float(np.hypot(*(c_m - final[:2]))) <= cfg.turn_toward_goal_m)
        self._view = drift_toward(self._view, c_m, c_r, theta, math.inf if full else cfg.drift_step_m,
                                  math.inf if full else math.radians(cfg.drift_turn_deg))
        self.drift = np.array([c_m[0] - c_r[0], c_m[1] - c_r[1], self._view[2]])

    def arrive(self, p_WF: np.ndarray, p_WB: np.ndarray, yaw: float, speed: float,
               heightmap: HeightMap | None) -> bool:
        """The plan is done: True if the walk goes on to correct its arrival.

        The plan's end is held for ``ARRIVAL_SETTLE_S`` (the robot settles; a walk
        started while it still sways tipped it over). A walk then outside the arrival
        tolerances (the last steps slipped after the last drift was taken) walks again from
        where it stands, the drift now taken in full, at most ``ARRIVAL_RETRIES`` times; not
        after a blocked or failed plan, whose reason stands."""
        final = None if self.command is None else self.command.final
        if final is None or self.reason or self._retries >= ARRIVAL_RETRIES:
            return False
        if self._done_at is None:
            self._done_at = self.walk_t
        if self.walk_t - self._done_at < ARRIVAL_SETTLE_S - 1e-9:
            return True  # hold the plan's end until the robot has settled (advance counts the time)
        self._done_at = None
        d, e = pose_error((p_WB[0], p_WB[1], yaw), final)
        if d <= self.tolerance[0] and e <= self.tolerance[1]:
            return False
        self._retries += 1
        log.info("arrived %.1f mm and %.1f deg off the goal: stepping again to correct it", 1e3 * d,
                 math.degrees(e))
        self._update_drift(self.plan.feet_at(self.t), p_WF, full=True)
        self.start(p_WF, p_WB, yaw, speed, heightmap)
        return True

    def close(self) -> None:
        """Abandon the plans being made (the planner process stays for other walkers)."""
        if self._job is not None:
            self._job[1].cancel()
            self._job = None
        if self._start is not None:
            self._start[0].cancel()
            self._start = None

    def drop_plan(self) -> None:
        """Forget the plan in force: the robot stands up anew (after an e-stop, a fall, a
        sit); its reference, held where the walk was cut off, no longer describes the robot
        (balanced on, it held a foot up). The command stays (a walk the link stopped goes on)
        from the stance as measured; a goal or velocity walk in progress is abandoned."""
        self.close()
        self.plan = None
        if self.goal_state in (_S.GOAL_ACTIVE, _S.GOAL_VELOCITY):
            self.goal_state, self.reason = _S.GOAL_ABANDONED, "interrupted: the robot stood up again"

    def land(self) -> None:
        """Set the swing foot down on the plan before SAFE's hold (docs/faults.md F28):
        :meth:`coast` runs the plan clock to the touch-down of the swing in progress (now,
        in a four-leg phase), the foot aimed as it was; a replanning late for its lift-off
        is given up (it would join after the landing, in the middle of its own swing)."""
        if self._job is not None and self._job[0] <= self.t:
            self.close()
            self.given_up += 1
        ph = self.plan.phase_at(self.t)
        # 1 us short of the touch-down (maybe the next lift-off): down, no lift-off passed.
        self._land_at = max(self.t, ph.t1 - LAND_SHORT_S) if ph.swing_leg >= 0 else self.t
        if self._swing_hold is not None and self._swing_hold[0] == ph.step:
            self._frozen_map = (ph.step, self._swing_hold[3])

    def coast(self, advance: bool = True) -> bool:
        """A period (``advance``) toward :meth:`land`'s touch-down; True once landed."""
        if advance and self.t < self._land_at:
            self.t = min(self.t + self.period, self._land_at)
            self.walk_t += self.period
        return self.t >= self._land_at

    def reference(self, p_WB=None, yaw: float | None = None) -> Reference:
        """The reference now; with the estimated trunk ``p_WB`` (3,) [m, W] and ``yaw`` [rad]
        the swing foot is aimed from where the trunk really is (:meth:`WalkPlan.sample`'s
        ``swing_map``); a map frozen for this swing is kept without them."""
        plan = self.plan
        ph = plan.phase_at(self.t)
        if ph.swing_leg < 0:
            return plan.sample(self.t)
        if self._frozen_map is not None and self._frozen_map[0] == ph.step:
            return plan.sample(self.t, self._frozen_map[1])
        if p_WB is None:
            return plan.sample(self.t)
        p1 = plan.steps.stances[ph.step + 1][ph.swing_leg, :2]
        A, b = swing_aim(plan.trunk_pose(self.t), self.to_reference((p_WB[0], p_WB[1], yaw)), p1,
                         self.cfg.swing_aim_max_m)
        self._swing_hold = (ph.step, ph.t1, A @ p1 + b, (A, b))
        return plan.sample(self.t, (A, b))

    @property
    def done(self) -> bool:
        return self._start is None and self.plan is not None and self.t >= self.plan.duration

    def four_leg(self) -> bool:
        return self.plan.phase_at(self.t).swing_leg < 0

    def finish(self, p_WB: np.ndarray, yaw: float) -> None:
        """The walk is over (plan done, or stopped): decide reached or abandoned."""
        self._end_reason(p_WB, yaw)
        if self.late_joins or self.given_up:
            log.info("real time: %d of the last replannings joined late (up to %.0f ms after their "
                     "lift-off), %d given up since start-up", len(self.late_joins),
                     1e3 * max(self.late_joins, default=0.0), self.given_up)

    def _end_reason(self, p_WB, yaw: float) -> None:
        final = None if self.command is None else self.command.final
        if final is None:
            self.goal_state = _S.GOAL_NONE if self.command is None else _S.GOAL_ABANDONED
            return
        d, e = pose_error((p_WB[0], p_WB[1], yaw), final)
        if d <= self.tolerance[0] and e <= self.tolerance[1]:
            self.goal_state = _S.GOAL_REACHED
            self.reason = ""
            log.info("goal (%.3f, %.3f, %.1f deg) reached: %.1f mm, %.1f deg off", final[0], final[1],
                     math.degrees(final[2]), 1e3 * d, math.degrees(e))
        else:
            self.goal_state = _S.GOAL_ABANDONED
            if not self.reason:
                self.reason = "stopped before the goal"
            log.warning("walk ended %.3f m and %.1f deg from its goal: %s", d, math.degrees(e), self.reason)

    def goal_errors(self, p_WB, yaw: float) -> tuple[np.ndarray, float, float]:
        """(goal pose (3,), distance [m], yaw error [rad]) of the estimated trunk now."""
        if self.command is None:
            return np.zeros(3), 0.0, 0.0
        g = self.command.final
        if g is None:
            g = self.command.target_at(self.walk_t)
        return g, float(math.hypot(g[0] - p_WB[0], g[1] - p_WB[1])), wrap_angle(g[2] - yaw)
