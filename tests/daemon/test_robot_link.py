"""The daemon against what the robot link does: a frozen robot, reordered states
(docs/faults.md, bugs 7 and 8).

Frozen: the walk plan waits while the robot reports FROZEN.

Simulator and daemon in lockstep in this thread over memq:// (the loop of
sim_robot.main.lockstep_pair, with the objects at hand): once walking, the
simulated servo is put into its watchdog FROZEN state before each state is
published, as if commands had stopped arriving. The daemon must not advance its
plan clock while the states say FROZEN (else the references jump ahead by the
frozen time at re-enable), and it does advance again afterwards.
"""

from __future__ import annotations

from lddaemon import transport
from lddaemon.daemon import app, rate
from lddaemon.daemon.supervisor import Mode
from sim_robot.main import SimRunner, _load, _no_wait
from sim_robot.servo import Servo

WALK_S = 4.5  # [s] simulated: stand-up 2 s + balancing 0.5 s, then walking
FROZEN_PERIODS = 30  # 0.3 s of frozen states


def test_plan_clock_waits_while_the_robot_is_frozen():
    tp = transport.Transport("memq://")
    cfgs = app.load_configs("daemon", {"behaviour.auto_walk": True, "behaviour.balance_s": 0.5})
    cfg, robot_cfg, scenario = _load(None, None, "flat", None)
    runner = SimRunner(cfg, robot_cfg, scenario, "lockstep", tp, seed=0)
    daemon = app.Daemon(cfgs, tp, lockstep=True)
    pacer = rate.LockstepPacer(daemon.state_in, round(cfgs.daemon.period_s * rate.NS_PER_S), timeout_s=0.0)
    runner.start_lockstep()

    def period(freeze: bool) -> None:
        if freeze:
            runner.sim.servo.mode = Servo.FROZEN
        runner.publish_state()
        tp.drain(0.0)
        if daemon.state_in.fresh:
            daemon.step(pacer, _no_wait)
            tp.drain(0.0)
        runner.advance_period()

    try:
        while runner.sim.t < WALK_S - 1e-9:
            period(False)
        assert daemon.supervisor.mode == Mode.WALKING and daemon.plan_t > 0.5
        t_frozen = daemon.plan_t
        for _ in range(FROZEN_PERIODS):
            period(True)
        assert daemon.plan_t == t_frozen  # exactly: not one period further
        for _ in range(10):
            period(False)
        assert daemon.plan_t > t_frozen + 0.05  # walking on after re-enable
    finally:
        daemon.close()
        tp.close()


def test_a_state_overtaken_on_the_link_is_dropped_a_restarted_robot_is_not():
    """Newest by robot time wins, not newest received (docs/faults.md, bug 8): with link
    jitter a state can arrive after a newer one; the estimator would see time go back."""
    from lddaemon import protocol
    from lddaemon.daemon.app import REORDER_WINDOW_S

    tp = transport.Transport("memq://")
    daemon = app.Daemon(app.load_configs("daemon"), tp)
    try:
        def deliver(seq: int, utime_us: int) -> None:
            tp.publish(transport.CH_STATE, protocol.new_state(seq=seq, utime=utime_us))
            tp.drain(0.0)
            daemon.tick(1_000_000 + seq)

        deliver(10, 100_000)
        deliver(9, 90_000)  # 10 ms older: reordered by the link
        assert daemon.last_state.seq == 10 and daemon.reordered_states == 1
        deliver(11, 110_000)
        assert daemon.last_state.seq == 11
        deliver(0, 110_000 - round(2 * REORDER_WINDOW_S * 1e6))  # the robot restarted: its clock too
        assert daemon.last_state.seq == 0 and daemon.reordered_states == 1
    finally:
        daemon.close()
        tp.close()


def test_the_robots_own_fault_flags_become_daemon_faults():
    """UNDERVOLTAGE, KILLSWITCH and COMMAND_REFUSED in robot_state_t.status show in
    daemon_status_t (docs/faults.md, bug 5); the kill switch (motor power cut) is SAFE."""
    from ldlcm import daemon_status_t, robot_state_t

    from lddaemon import protocol
    from lddaemon.daemon.supervisor import SAFE_FAULTS, Fault

    assert Fault.ROBOT_KILLSWITCH in SAFE_FAULTS and Fault.ROBOT_UNDERVOLTAGE not in SAFE_FAULTS
    tp = transport.Transport("memq://")
    status = tp.subscribe(transport.CH_STATUS, daemon_status_t)
    daemon = app.Daemon(app.load_configs("daemon"), tp)
    pacer = rate.LockstepPacer(daemon.state_in, 10_000_000, timeout_s=0.0)
    try:
        flags = (robot_state_t.UNDERVOLTAGE, robot_state_t.KILLSWITCH, robot_state_t.COMMAND_REFUSED)
        faults = (Fault.ROBOT_UNDERVOLTAGE, Fault.ROBOT_KILLSWITCH, Fault.ROBOT_REFUSED)
        for k, (flag, fault) in enumerate(zip(flags, faults, strict=True)):
            st = protocol.new_state(seq=k, utime=10_000 * (k + 1))
            st.status |= flag
            tp.publish(transport.CH_STATE, st)
            tp.drain(0.0)
            daemon.step(pacer, _no_wait)
            tp.drain(0.0)
            got = status.take()
            assert got.faults & fault and fault.name in got.fault_names
            assert got.faults & ~fault & (Fault.ROBOT_UNDERVOLTAGE | Fault.ROBOT_KILLSWITCH
                                          | Fault.ROBOT_REFUSED) == 0
    finally:
        daemon.close()
        tp.close()


def test_an_operator_request_in_safe_is_not_kept_and_is_logged(caplog):
    """docs/faults.md, bug 9: START while SAFE is not acted on, not kept for later (a walk
    must not start by itself when the fault clears), and the log says so."""
    from lddaemon.daemon.supervisor import Fault

    tp = transport.Transport("memq://")
    daemon = app.Daemon(app.load_configs("daemon"), tp)
    try:
        daemon.supervisor.force(Mode.SAFE)
        daemon.supervisor.faults.update(Fault.STALE_STATE)
        daemon.requests.start = True
        with caplog.at_level("WARNING", logger="lddaemon"):
            daemon.tick(1_000_000)
        assert "operator start ignored: SAFE" in caplog.text
        assert not daemon.requests.start
    finally:
        daemon.close()
        tp.close()


def test_a_command_this_daemon_did_not_send_is_a_fault():
    """docs/faults.md, bug 6: the robot applying a seq beyond the daemon's own (another
    host, or an old daemon instance) shows as FOREIGN_COMMAND."""
    from ldlcm import daemon_status_t

    from lddaemon import protocol
    from lddaemon.daemon.supervisor import Fault

    tp = transport.Transport("memq://")
    status = tp.subscribe(transport.CH_STATUS, daemon_status_t)
    daemon = app.Daemon(app.load_configs("daemon"), tp)
    pacer = rate.LockstepPacer(daemon.state_in, 10_000_000, timeout_s=0.0)
    try:
        for k, applied in enumerate((-1, 1, 10**9)):  # none yet, ours, a foreign one
            st = protocol.new_state(seq=k, utime=10_000 * (k + 1))
            st.command_seq = applied
            tp.publish(transport.CH_STATE, st)
            tp.drain(0.0)
            daemon.step(pacer, _no_wait)
            tp.drain(0.0)
            assert bool(status.take().faults & Fault.FOREIGN_COMMAND) == (applied == 10**9)
    finally:
        daemon.close()
        tp.close()
