"""The simulated robot and the daemon in lockstep in ONE thread on ONE transport.

For memq:// (delivery only within one LCM instance) when two processes cannot
talk, and for runs that must be bit-reproducible for a seed whatever the load
(Table I, the walking tests). The harness owns the pairing: ``sim_robot``
knows nothing of its controller and offers only its step-level API
(:class:`sim_robot.main.SimRunner`: ``start_lockstep``, ``publish_state``,
``advance_period``, ``flush``), the daemon only its one loop iteration
(``Daemon.step``).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator

from lddaemon.core.robot import RobotConfig
from lddaemon.core.transport import Transport
from lddaemon.daemon import app, rate
from lddaemon.daemon.config import Configs
from sim_robot.main import SimRunner, load_inputs
from sim_robot.scenarios import Scenario
from sim_robot.sim import SimRobot
from sim_robot.sim_config import SimConfig

log = logging.getLogger(__name__)


class LockstepPair:
    """The simulated robot and the daemon in lockstep in ONE thread on ONE transport.

    ``tp`` is shared by the simulator (``runner``), the daemon (``daemon``:
    ``lddaemon.daemon.app.Daemon(cfgs, tp, lockstep=True)``, ``cfgs`` a
    ``lddaemon.daemon.config.Configs``) and whatever else the caller subscribed on it (recorder,
    monitor). :meth:`period`: the sim publishes its state (and the period's
    truth); ``tp.drain(0)`` delivers it; the daemon runs one iteration of its
    loop (``Daemon.step``); ``tp.drain(0)`` delivers its command (and status);
    the sim advances one host period. A state lost on the simulated up link
    still gets its tick, on the state before, as the real-time loop gives it
    one at its deadline (``lddaemon.daemon.rate.RateKeeper``: a tick at every
    deadline, state or not), and its command goes down the link. Until session
    13 it got none and the robot held the previous command: at 60 % state loss
    the robot's watchdog froze it, on three legs too, which the real-time loop
    does not do (docs/faults.md, "Loss and latency"); the two-process lockstep,
    whose daemon ticks on states, still does. The state's age counts a period
    per such tick (``HealthMonitor``): STALE_STATE after
    ``safety.state_timeout_ms``, as in real time. The sim's ``config`` /
    ``robot_config`` default to config/sim.yaml / config/robot.yaml.
    """

    def __init__(
        self,
        tp: Transport,
        cfgs: Configs,
        scenario: str | Scenario = "course",
        seed: int = 0,
        config: SimConfig | None = None,
        robot_config: RobotConfig | None = None,
        scenario_overrides: dict | None = None,
    ):
        cfg, robot_cfg, scen = load_inputs(config, robot_config, scenario, scenario_overrides)
        self.tp = tp
        self.runner = SimRunner(cfg, robot_cfg, scen, "lockstep", tp, seed)
        self.daemon = app.Daemon(cfgs, tp, lockstep=True)
        period_ns = round(cfgs.daemon.period_s * rate.NS_PER_S)
        # Never waits: the state is already in the inbox when it is asked.
        self.pacer = rate.LockstepPacer(self.daemon.state_in, period_ns, timeout_s=0.0)
        log.info(
            "sim_robot + lddaemon in one process over %s (lockstep): scenario %s, controller %s",
            tp.url,
            scen.name,
            self.daemon.operator.spec.name,
        )
        self.runner.start_lockstep()

    def period(self, on_tick: Callable[[SimRobot], None] | None = None) -> float:
        """One host period; returns the sim time [s] after it. ``on_tick(sim)``: after each
        servo tick of the period (``SimRunner.advance_period``)."""
        tp, daemon = self.tp, self.daemon
        self.runner.publish_state()
        tp.drain(0.0)
        daemon.step(self.pacer, no_wait)
        tp.drain(0.0)
        self.runner.advance_period(on_tick)
        return self.runner.sim.t

    def finish(self) -> None:
        """At the end: the truth still deferred, delivered."""
        self.runner.flush()
        self.tp.drain(0.0)


def lockstep_pair(
    tp: Transport,
    cfgs: Configs,
    scenario: str | Scenario = "course",
    duration_s: float | None = None,
    seed: int = 0,
    config: SimConfig | None = None,
    robot_config: RobotConfig | None = None,
    scenario_overrides: dict | None = None,
    on_period: Callable[[LockstepPair], None] | None = None,
    on_tick: Callable[[SimRobot], None] | None = None,
) -> Iterator[float]:
    """:class:`LockstepPair` period by period: yields the sim time [s] after each, so the
    caller can poll its own subscribers (their messages are already drained); stops
    after ``duration_s`` of simulated time (None: when the caller stops iterating).
    ``on_period(pair)`` after each period: a look at the simulator itself (truth the
    wire does not carry, e.g. :class:`~lddaemon.harness.failures.ContactLog`); ``on_tick(sim)``
    after each servo tick (:class:`~lddaemon.harness.impacts.ImpactLog`)."""
    pair = LockstepPair(tp, cfgs, scenario, seed, config, robot_config, scenario_overrides)
    t = pair.runner.sim.t
    while duration_s is None or t < duration_s - 1e-9:
        t = pair.period(on_tick)
        if on_period is not None:
            on_period(pair)
        yield t
    pair.finish()


def no_wait(_timeout_s: float) -> None:
    """The daemon's wait between ticks, in lockstep in one thread: nothing to wait for."""
    return None
