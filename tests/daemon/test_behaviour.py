"""The behaviour of the walk modes against a frozen robot (docs/faults.md, bug 7): the
walk plan waits while the robot reports FROZEN.

Simulator and daemon in lockstep in this thread over memq:// (the loop of
lddaemon.harness.lockstep.lockstep_pair, with the objects at hand): once walking, the
simulated servo is put into its watchdog FROZEN state before each state is
published, as if commands had stopped arriving. The daemon must not advance its
plan clock while the states say FROZEN (else the references jump ahead by the
frozen time at re-enable), and it does advance again afterwards.
"""

from __future__ import annotations

from lddaemon.core import transport
from lddaemon.daemon.config import load_configs
from lddaemon.daemon.supervisor import Mode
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
        for _ in range(10):
            period(False)
        assert daemon.walker.walk_t > t_frozen + 0.05  # walking on after re-enable
    finally:
        daemon.close()
        tp.close()
