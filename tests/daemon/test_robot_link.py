"""The daemon against what the robot link does: a frozen robot, reordered states
(docs/faults.md, bugs 7 and 8).

Frozen: the walk plan waits while the robot reports FROZEN.

Simulator and daemon in lockstep in this thread over memq:// (the loop of
lddaemon.harness.lockstep.lockstep_pair, with the objects at hand): once walking, the
simulated servo is put into its watchdog FROZEN state before each state is
published, as if commands had stopped arriving. The daemon must not advance its
plan clock while the states say FROZEN (else the references jump ahead by the
frozen time at re-enable), and it does advance again afterwards.
"""

from __future__ import annotations

import pytest
from ldlcm import daemon_status_t, robot_state_t

from lddaemon.core import protocol, transport
from lddaemon.daemon import app, rate
from lddaemon.daemon.supervisor import SAFE_FAULTS, Fault, Mode
from lddaemon.harness.lockstep import LockstepPair, no_wait
from sim_robot.servo import Servo

WALK_S = 4.5  # [s] simulated: stand-up 2 s + balancing 0.5 s, then walking
FROZEN_PERIODS = 30  # 0.3 s of frozen states


class DaemonAlone:
    """A daemon over memq:// fed robot states by hand, one tick per state."""

    def __init__(self):
        self.tp = transport.Transport("memq://")
        self.status = self.tp.subscribe(transport.CH_STATUS, daemon_status_t)
        self.daemon = app.Daemon(app.load_configs("daemon"), self.tp)
        self.pacer = rate.LockstepPacer(self.daemon.state_in, 10_000_000, timeout_s=0.0)

    def status_after(self, state) -> daemon_status_t:
        """Deliver ``state``, run the tick it starts, return the daemon's status."""
        self.tp.publish(transport.CH_STATE, state)
        self.tp.drain(0.0)
        self.daemon.step(self.pacer, no_wait)
        self.tp.drain(0.0)
        return self.status.take()

    def close(self) -> None:
        self.daemon.close()
        self.tp.close()


@pytest.fixture
def alone():
    d = DaemonAlone()
    yield d
    d.close()


def test_plan_clock_waits_while_the_robot_is_frozen():
    tp = transport.Transport("memq://")
    cfgs = app.load_configs("daemon", {"behaviour.auto_walk": True, "behaviour.balance_s": 0.5})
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
        for _ in range(10):
            period(False)
        assert daemon.walker.walk_t > t_frozen + 0.05  # walking on after re-enable
    finally:
        daemon.close()
        tp.close()


def test_a_state_overtaken_on_the_link_is_dropped_a_restarted_robot_is_not(alone):
    """Newest by robot time wins, not newest received (docs/faults.md, bug 8): with link
    jitter a state can arrive after a newer one; the estimator would see time go back."""
    from lddaemon.daemon.app import REORDER_WINDOW_S

    daemon = alone.daemon

    def deliver(seq: int, utime_us: int) -> None:
        alone.status_after(protocol.new_state(seq=seq, utime=utime_us))

    deliver(10, 100_000)
    deliver(9, 90_000)  # 10 ms older: reordered by the link
    assert daemon.last_state.seq == 10 and daemon.reordered_states == 1
    deliver(11, 110_000)
    assert daemon.last_state.seq == 11
    deliver(0, 110_000 - round(2 * REORDER_WINDOW_S * 1e6))  # the robot restarted: its clock too
    assert daemon.last_state.seq == 0 and daemon.reordered_states == 1


def test_the_robots_own_fault_flags_become_daemon_faults(alone):
    """UNDERVOLTAGE, KILLSWITCH and COMMAND_REFUSED in robot_state_t.status show in
    daemon_status_t (docs/faults.md, bug 5); the kill switch (motor power cut) is SAFE."""
    assert Fault.ROBOT_KILLSWITCH in SAFE_FAULTS and Fault.ROBOT_UNDERVOLTAGE not in SAFE_FAULTS
    flags = (robot_state_t.UNDERVOLTAGE, robot_state_t.KILLSWITCH, robot_state_t.COMMAND_REFUSED)
    faults = (Fault.ROBOT_UNDERVOLTAGE, Fault.ROBOT_KILLSWITCH, Fault.ROBOT_REFUSED)
    for k, (flag, fault) in enumerate(zip(flags, faults, strict=True)):
        st = protocol.new_state(seq=k, utime=10_000 * (k + 1))
        st.status |= flag
        got = alone.status_after(st)
        assert got.faults & fault and fault.name in got.fault_names
        assert got.faults & ~fault & (Fault.ROBOT_UNDERVOLTAGE | Fault.ROBOT_KILLSWITCH
                                      | Fault.ROBOT_REFUSED) == 0


def test_an_operator_request_in_safe_is_not_kept_and_is_logged(alone, caplog):
    """docs/faults.md, bug 9: START while SAFE is not acted on, not kept for later (a walk
    must not start by itself when the fault clears), and the log says so."""
    daemon = alone.daemon
    daemon.supervisor.force(Mode.SAFE)
    daemon.supervisor.faults.update(Fault.STALE_STATE)
    daemon.requests.start = True
    with caplog.at_level("WARNING", logger="lddaemon"):
        daemon.tick(1_000_000)
    assert "operator start ignored: SAFE" in caplog.text
    assert not daemon.requests.start


def test_a_command_this_daemon_did_not_send_is_a_fault(alone):
    """docs/faults.md, bug 6: the robot applying a seq beyond the daemon's own (another
    host, or an old daemon instance) shows as FOREIGN_COMMAND."""
    for k, applied in enumerate((-1, 1, 10**9)):  # none yet, ours, a foreign one
        st = protocol.new_state(seq=k, utime=10_000 * (k + 1))
        st.command_seq = applied
        assert bool(alone.status_after(st).faults & Fault.FOREIGN_COMMAND) == (applied == 10**9)
