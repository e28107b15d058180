"""The daemon's state machine and fault bookkeeping (logic only, no I/O).

Modes (numbers from ``daemon_status_t``)::

    WAITING ──fresh state + pose──► STANDING_UP ──done──► BALANCING ──start──► WALKING
       ▲                                 ▲                    ▲  │                │ course done / stop
       │ reset                           │ state fresh again  │  └─stop/sit─┐     ▼
      LIMP ◄──── sit done ──── SITTING ◄─┼────────────────────┴─────────────┴── STOPPING
       ▲                                 │
       └──── limp_after ──── SAFE ◄──────┴── stale state, fall (latched), e-stop (latched), control error

Faults are a bit set (``daemon_status_t`` constants). :meth:`Faults.update`
returns the faults that started and cleared this tick so the shell logs each
exactly once at each edge.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import ldlcm

_S = ldlcm.daemon_status_t  # the numbers are the wire contract's (lcmtypes/daemon_status_t.lcm)


class Mode(enum.IntEnum):
    WAITING = _S.WAITING
    STANDING_UP = _S.STANDING_UP
    BALANCING = _S.BALANCING
    WALKING = _S.WALKING
    STOPPING = _S.STOPPING
    SITTING = _S.SITTING
    LIMP = _S.LIMP
    SAFE = _S.SAFE


class Fault(enum.IntFlag):
    STALE_STATE = _S.STALE_STATE
    BAD_INPUT = _S.BAD_INPUT
    STALE_MOCAP = _S.STALE_MOCAP
    FALL = _S.FALL
    ROBOT_FROZEN = _S.ROBOT_FROZEN
    ESTOP = _S.ESTOP
    CONTROL_ERROR = _S.CONTROL_ERROR
    DEADLINE = _S.DEADLINE
    ROBOT_UNDERVOLTAGE = _S.ROBOT_UNDERVOLTAGE
    ROBOT_KILLSWITCH = _S.ROBOT_KILLSWITCH
    ROBOT_REFUSED = _S.ROBOT_REFUSED
    FOREIGN_COMMAND = _S.FOREIGN_COMMAND
    FRICTION = _S.FRICTION
    ROBOT_SATURATED = _S.ROBOT_SATURATED
    ROBOT_AT_LIMIT = _S.ROBOT_AT_LIMIT
    LINK_DEGRADED = _S.LINK_DEGRADED
    LINK_LOST = _S.LINK_LOST


LATCHED = Fault.FALL | Fault.ESTOP  # cleared only by an operator RESET
_LATCHED_BITS = int(LATCHED)
# The robot's battery is low: finish the step, sit down, go limp; no stand-up meanwhile.
LOW_POWER = Fault.ROBOT_UNDERVOLTAGE
# [s] of UNDERVOLTAGE without a break before it counts as a low battery: under the peak
# torques of a stand-up the pack's voltage sags below its minimum for a state or two
# (10 ms measured in simulation, config/sim.yaml battery.r_internal); a dying one stays low.
LOW_POWER_AFTER_S = 0.5
# The link is degraded (lddaemon/daemon/link.py): a walk stops at its next stop point and
# none starts; lost: the robot also sits down and is held seated, not stood up. When both
# clear, a robot they sat down stands up again and a walk they stopped goes on.
LINK_FAULTS = Fault.LINK_DEGRADED | Fault.LINK_LOST
SAFE_FAULTS = (Fault.STALE_STATE | Fault.FALL | Fault.ESTOP | Fault.CONTROL_ERROR | Fault.STALE_MOCAP
               | Fault.ROBOT_KILLSWITCH)
# SAFE entered from a walk for these alone first sets the swing foot down on the plan
# (Supervisor.landing, docs/faults.md F28): a hold mid-swing tipped the trunk over the
# missing leg. Not after a fall, a failed controller or the robot's own kill switch.
LANDING_FAULTS = Fault.STALE_STATE | Fault.STALE_MOCAP | Fault.ESTOP
WALK_MODES = (Mode.WALKING, Mode.STOPPING)  # a walk's plan advances


# (fault, its bit as an int), in declaration order: bit tests on ints, several per tick,
# cost a fraction of IntFlag's operators (each builds a Fault).
FAULT_BITS = tuple((f, int(f)) for f in Fault)


def fault_names(faults: int) -> str:
    bits = int(faults)
    return ",".join(f.name for f, b in FAULT_BITS if bits & b)


@dataclass
class Faults:
    """Active faults and the edges of the last update."""

    active: Fault = Fault(0)
    started: Fault = Fault(0)
    cleared: Fault = Fault(0)

    def update(self, observed: Fault) -> None:
        """Set the faults observed this tick; latched faults stay until :meth:`reset`."""
        active = int(self.active)
        new = int(observed) | (active & _LATCHED_BITS)  # on ints: see FAULT_BITS
        self.started = Fault(new & ~active)
        self.cleared = Fault(active & ~new)
        self.active = Fault(new)

    def reset(self) -> None:
        """Operator RESET: drop latched faults (they re-latch if still observed)."""
        self.active = Fault(self.active & ~LATCHED)


@dataclass
class Requests:
    """Operator requests pending for the next tick (set by the shell)."""

    start: bool = False
    stop: bool = False
    stand: bool = False
    reset: bool = False
    estop: bool = False

    def clear(self) -> None:
        self.start = self.stop = self.stand = self.reset = self.estop = False


@dataclass
class Supervisor:
    """Chooses the mode each tick from health, operator requests and progress.

    ``auto_stand``: stand up as soon as the robot is seen; ``auto_walk``: walk
    the course after ``balance_s`` of balancing without an operator START;
    ``sit_after_walk``: sit (then go limp) when the course is done, else keep
    balancing; ``limp_after_s``: time in SAFE before the joints go limp
    (a fall or e-stop ends limp; a stale state keeps SAFE's hold: the daemon's tick);
    ``resume_s``: a stale state that recovers within this time (a process or
    link stall) returns to the interrupted mode, whose plan SAFE paused (a walk's
    after setting its swing foot down: the daemon's tick, F28); a
    longer outage stands the robot up again from wherever it is. While the
    robot reports UNDERVOLTAGE (LOW_POWER, for LOW_POWER_AFTER_S without a
    break) a walk stops at the end of its step, the robot sits down and goes
    limp, and it is not stood up again. A degraded link (LINK_FAULTS) likewise
    stops a walk at its next stop point and starts none; a lost one sits the robot
    down; when the link is good again the robot stands up (if the link sat it down)
    and the walk the link stopped goes on (``resuming_walk`` on that first
    WALKING tick: the walk in force, not a new one). An operator STOP forgets it, and
    one during a stall makes the resumed walk stop at its next four-leg stance.
    """

    auto_stand: bool
    auto_walk: bool
    sit_after_walk: bool
    balance_s: float
    limp_after_s: float
    resume_s: float = 0.5
    mode: Mode = Mode.WAITING
    resume_mode: Mode | None = None  # mode interrupted by a stale state
    safe_from: Mode | None = None  # mode SAFE interrupted, whatever the fault
    landing_armed: bool = False  # this SAFE sets the swing foot down first (landing)
    low_power_s: float = 0.0  # how long LOW_POWER has been active without a break
    link_stopped_walk: bool = False  # a walk the link stopped, to go on when it is good again
    link_sat: bool = False  # the link sat the robot down: held seated, up when it is good again
    resuming_walk: bool = False  # this WALKING tick goes on with the walk the link stopped
    mode_time: float = 0.0
    faults: Faults = field(default_factory=Faults)
    entered: bool = True  # True on the first tick of a mode

    def _go(self, mode: Mode) -> None:
        if mode != self.mode:
            if mode == Mode.SAFE:
                self.safe_from, self.landing_armed = self.mode, False  # step() arms it
            self.mode = mode
            self.mode_time = 0.0
            self.entered = True

    def _resume_walk(self) -> None:
        """The walk the link stopped goes on (the link is good again)."""
        self.link_stopped_walk = False
        self._go(Mode.WALKING)
        self.resuming_walk = True

    @staticmethod
    def _stopped(resume: Mode | None, req: Requests) -> Mode | None:
        """The mode a stall resumes, after an operator STOP during it: a walk finishes its step
        and balances. The STOP is kept (a resumed walk must not outlive it), unlike a START
        or STAND in SAFE, which would start a motion by themselves when a fault clears."""
        return Mode.STOPPING if req.stop and resume == Mode.WALKING else resume

    def landing(self) -> bool:
        """SAFE sets the swing foot in progress down on the plan first: entered from a walk
        for LANDING_FAULTS alone (by the rules: not forced), no other SAFE fault since, within
        ``resume_s`` of its start (then the hold)."""
        return self.mode == Mode.SAFE and self.landing_armed and self.mode_time <= self.resume_s

    def force(self, mode: Mode) -> None:
        """Switch mode outside the rules (the shell found the current mode infeasible)."""
        self._go(mode)

    def step(self, dt: float, observed: Fault, req: Requests, *, robot_seen: bool,
             standup_done: bool, walk_done: bool, stop_point_reached: bool, sit_done: bool) -> Mode:
        """Advance one tick of ``dt`` seconds and return the mode to run."""
        if req.estop:
            observed |= Fault.ESTOP
        if req.reset:
            self.faults.reset()
        self.faults.update(observed)
        self.entered = False
        self.resuming_walk = False
        self.mode_time += dt
        active = self.faults.active
        self.low_power_s = self.low_power_s + dt if active & LOW_POWER else 0.0
        low_power = self.low_power_s >= LOW_POWER_AFTER_S
        link_bad = bool(active & LINK_FAULTS)
        link_lost = bool(active & Fault.LINK_LOST)
        if req.stop:
            self.link_stopped_walk = False

        if active & SAFE_FAULTS:
            only_stale = not (active & SAFE_FAULTS & ~Fault.STALE_STATE)
            if self.mode != Mode.SAFE and self.mode != Mode.LIMP and self.mode != Mode.WAITING:
                self.resume_mode = self.mode if only_stale else None
                self._go(Mode.SAFE)
                self.landing_armed = self.safe_from in WALK_MODES
            elif not only_stale:
                self.resume_mode = None
            if active & SAFE_FAULTS & ~LANDING_FAULTS:  # decided at entry, revoked for good
                self.landing_armed = False
            if not only_stale:  # a fall, an e-stop, ...: nothing the link held goes on
                self.link_sat = self.link_stopped_walk = False
            self.resume_mode = self._stopped(self.resume_mode, req)
            if self.mode == Mode.WAITING and active & (Fault.ESTOP | Fault.FALL):
                self._go(Mode.LIMP)
            elif self.mode == Mode.SAFE and self.mode_time >= self.limp_after_s and active & LATCHED:
                self._go(Mode.LIMP)
        elif self.mode == Mode.SAFE:
            if self.resume_mode is not None and self.mode_time <= self.resume_s:
                # A short stall: carry on where we were (the robot held its posture).
                resume, self.resume_mode = self._stopped(self.resume_mode, req), None
                self._go(resume)
                self.entered = False  # not a fresh start of that mode: keep its plan
            else:
                # Healthy after a long outage or a reset fault: stand up from wherever it is.
                self.resume_mode = None
                self._go(Mode.STANDING_UP)
        elif self.mode == Mode.WAITING:
            if robot_seen and not low_power and not link_lost and (self.auto_stand or req.stand or req.start):
                self._go(Mode.STANDING_UP)
        elif self.mode == Mode.LIMP:
            if req.reset and robot_seen:
                self._go(Mode.WAITING)
            elif robot_seen and not low_power and not link_lost and (req.stand or req.start):
                self._go(Mode.STANDING_UP)
        elif self.mode == Mode.STANDING_UP:
            if low_power or link_lost:
                self.link_sat = self.link_sat or (link_lost and not low_power)
                self._go(Mode.SITTING)
            elif standup_done:
                self._go(Mode.BALANCING)
        elif self.mode == Mode.BALANCING:
            if req.stop or low_power or link_lost:
                self.link_sat = link_lost and not (req.stop or low_power)
                self._go(Mode.SITTING)
            elif link_bad:
                pass  # no walk starts on a degraded link
            elif self.link_stopped_walk:
                self._resume_walk()
            elif req.start or (self.auto_walk and self.mode_time >= self.balance_s):
                self._go(Mode.WALKING)
                self.auto_walk = False  # the automatic course runs once
        elif self.mode == Mode.WALKING:
            if walk_done:
                self._go(Mode.SITTING if self.sit_after_walk or low_power else Mode.BALANCING)
            elif req.stop or low_power:
                self._go(Mode.STOPPING)  # finishes the step, then BALANCING sits down
            elif link_bad:
                self.link_stopped_walk = True
                self._go(Mode.STOPPING)  # finishes the step, then stands (or sits: LINK_LOST)
        elif self.mode == Mode.STOPPING:
            if stop_point_reached or walk_done:
                self.link_stopped_walk = self.link_stopped_walk and not walk_done
                self._go(Mode.BALANCING)
                if self.link_stopped_walk and not link_bad:  # the link came back during the step
                    self._resume_walk()
        elif self.mode == Mode.SITTING:
            self.link_sat = self.link_sat and not low_power
            if self.link_sat:
                # Seated, the sit posture held (a limp robot rests on its knees); stands up
                # when the link is good again.
                if not link_bad and robot_seen:
                    self.link_sat = False
                    self._go(Mode.STANDING_UP)
            elif sit_done:
                self._go(Mode.LIMP)
        return self.mode
