"""The behaviour of the walk modes, simulator and daemon in lockstep in this thread over
memq:// (the loop of lddaemon.harness.lockstep.lockstep_pair, with the objects at hand).

Against a frozen robot (docs/faults.md, bug 7): once walking, the simulated servo is put
into its watchdog FROZEN state before each state is published, as if commands had stopped
arriving. The daemon must not advance its plan clock while the states say FROZEN (else
the references jump ahead by the frozen time at re-enable), and it does advance again
afterwards.

After an e-stop mid-step: the robot stands up anew and must balance on four feet and walk
from where it stands, not from the reference held where the walk was cut off. A GOTO while
a walk's arrival settles starts the new walk once settled.
"""

from __future__ import annotations

import ldlcm
import pytest

from lddaemon.core import protocol, transport
from lddaemon.daemon.config import load_configs
from lddaemon.daemon.supervisor import Mode
from lddaemon.daemon.walking import ARRIVAL_SETTLE_S
from lddaemon.harness.experiment import WalkMonitor
from lddaemon.harness.lockstep import LockstepPair
from sim_robot.servo import Servo

WALK_S = 4.5  # [s] simulated: stand-up 2 s + balancing 0.5 s, then walking
FROZEN_PERIODS = 30  # 0.3 s of frozen states


def test_plan_clock_waits_while_the_robot_is_frozen():
    tp = transport.Transport("memq://")
    cfgs = load_configs("daemon", {"behaviour.auto_walk": True, "behaviour.balance_s": 0.5})
    pair = LockstepPair(tp, cfgs, "flat", seed=0)
    runner, daemon = pair.runner, pair.daemon

    def period(freeze: bool) -> None:
        if freeze:
            runner.sim.servo.mode = Servo.FROZEN
        pair.period()

    try:
        while runner.sim.t < WALK_S - 1e-9:
            period(False)
        assert daemon.supervisor.mode == Mode.WALKING and daemon.walker.walk_t > 0.5
        t_frozen = daemon.walker.walk_t
        for _ in range(FROZEN_PERIODS):
            period(True)
        assert daemon.walker.walk_t == t_frozen  # exactly: not one period further
        period(False)  # walking on after re-enable (it may stop soon: the stop holds the next
        # four-leg point, and one comes every step)
        assert daemon.walker.walk_t == pytest.approx(t_frozen + daemon.walker.period, abs=1e-9)
    finally:
        daemon.close()
        tp.close()


Op = ldlcm.operator_command_t
RESET_AFTER_S = 0.5  # [s] e-stop to reset (SAFE, not yet LIMP)
VELOCITY_AFTER_S = 0.6  # [s] GOTO to VELOCITY, as the operator of the live session
WALK_ON_S = 2.5  # [s] walked after the VELOCITY: past the new walk's first two replannings


class _Session:
    """A stood-up robot (flat, seed 0, no automatic walk) and an operator sending commands,
    lockstep over memq; any fall fails the test where it happens."""

    def __init__(self, controller: str = "LG-F/ID"):
        self.tp = transport.Transport("memq://")
        cfgs = load_configs("daemon", {"behaviour.auto_walk": False, "controller": controller})
        self.monitor = WalkMonitor(self.tp)
        self.pair = LockstepPair(self.tp, cfgs, "flat", seed=0)
        self.daemon, self.walker = self.pair.daemon, self.pair.daemon.walker
        self._seq = 0

    def send(self, command: int, pose=(0.0, 0.0, 0.0), twist=(0.0, 0.0, 0.0), name: str = "") -> None:
        c = Op()
        self._seq = c.seq = protocol.next_operator_seq(self._seq)
        c.command, c.pose, c.twist, c.name = command, list(pose), list(twist), name
        self.tp.publish(transport.CH_OPERATOR, c)

    @property
    def t(self) -> float:
        return self.pair.runner.sim.t

    def run_until(self, done, max_s: float) -> None:
        t_end = self.t + max_s
        while not done():
            assert self.t < t_end, f"not within {max_s} s (sim time {self.t:.2f} s)"
            assert not self.monitor.falls, f"fell at {self.monitor.fall_t:.2f} s"
            self.pair.period()

    def run_for(self, s: float) -> None:
        t_end = self.t + s - 1e-9
        self.run_until(lambda: self.t >= t_end, s + 1.0)

    def balance(self) -> None:
        self.run_until(lambda: self.daemon.supervisor.mode == Mode.BALANCING, 5.0)
        self.run_for(0.5)

    def close(self) -> None:
        self.daemon.close()
        self.tp.close()


def test_a_walk_after_an_estop_mid_step_and_a_stand_up_does_not_fall():
    """The live session's sequence (ESTOP, RESET, HG-PD, GOTO, VELOCITY 0.6 s later) fell
    about 1 s into the new walk: the walker kept the plan the e-stop cut off, its reference
    held mid-swing; the robot balanced on it with that foot up and the new walk started
    from it (its stance and COG), far from the stance the stand-up left, and fell at its
    first replanning (seed 0: 1.0 s into the new walk, with or without the VELOCITY)."""
    s = _Session()
    w = s.walker
    try:
        s.balance()
        s.send(Op.GOTO, pose=(1.0, 0.0, 0.0))
        s.run_for(1.0)
        s.run_until(lambda: w.plan.phase_at(w.t).swing_leg >= 0, 2.0)
        s.send(Op.ESTOP)  # a foot in the air
        s.run_for(RESET_AFTER_S)
        assert s.monitor.status.goal_state == ldlcm.daemon_status_t.GOAL_ACTIVE
        s.send(Op.RESET)
        s.balance()
        assert s.monitor.status.swing_leg == -1  # balancing on four feet
        assert s.monitor.status.goal_state == ldlcm.daemon_status_t.GOAL_ABANDONED
        s.send(Op.SET_CONTROLLER, name="HG-PD")
        s.send(Op.GOTO, pose=(1.5, 0.0, 0.0))
        s.run_for(VELOCITY_AFTER_S)
        s.send(Op.VELOCITY, twist=(0.06, 0.0, 0.1))
        s.run_for(WALK_ON_S)
        st = s.monitor.status
        assert st.mode == ldlcm.daemon_status_t.WALKING and st.controller == "HG-PD"
        assert st.goal_state == ldlcm.daemon_status_t.GOAL_VELOCITY
        assert st.distance > 0.05  # [m] it walked on
    finally:
        s.close()


def test_a_goto_while_the_arrival_settles_walks_after_the_settling():
    """A GOTO arriving while the plan's end is held for the arrival (ARRIVAL_SETTLE_S):
    the settling was timed on the walk clock the command restarts, from the old walk's
    end, so the new walk waited for as long as the old one had walked (2.5 s, seed 0)."""
    s = _Session()
    w = s.walker
    try:
        s.balance()
        s.send(Op.GOTO, pose=(0.3, 0.0, 0.0))
        s.run_until(lambda: s.daemon.supervisor.mode == Mode.WALKING and w.done, 15.0)
        s.run_for(0.1)
        held, t_goto = w.plan, s.t
        s.send(Op.GOTO, pose=(0.6, 0.0, 0.0))
        s.run_until(lambda: w.plan is not held, 5.0)
        assert s.t - t_goto <= ARRIVAL_SETTLE_S + 0.1
        s.run_until(lambda: s.daemon.supervisor.mode == Mode.BALANCING, 15.0)
        assert s.monitor.status.goal_state == ldlcm.daemon_status_t.GOAL_REACHED
    finally:
        s.close()


def test_a_goto_while_stopping_walks_once_the_stop_is_done():
    """A GOTO during STOPPING (an operator STOP finishing its step) was given to the walk
    being stopped, which ended there: the goal was never walked (GOAL_ABANDONED). It is
    kept for when the robot balances, as one sent before it stood."""
    s = _Session()
    try:
        s.balance()
        s.send(Op.GOTO, pose=(1.0, 0.0, 0.0))
        s.run_until(lambda: s.daemon.supervisor.mode == Mode.WALKING, 1.0)
        s.run_for(1.5)
        s.send(Op.STOP)
        s.run_until(lambda: s.daemon.supervisor.mode == Mode.STOPPING, 1.0)
        s.send(Op.GOTO, pose=(0.4, 0.1, 0.0))
        s.run_until(lambda: s.daemon.supervisor.mode == Mode.BALANCING, 5.0)
        s.run_until(lambda: s.daemon.supervisor.mode == Mode.WALKING, 1.0)
        s.run_until(lambda: s.daemon.supervisor.mode == Mode.BALANCING, 30.0)
        st = s.monitor.status
        assert st.goal_state == ldlcm.daemon_status_t.GOAL_REACHED
        assert tuple(st.goal[:2]) == pytest.approx((0.4, 0.1))
    finally:
        s.close()
