"""sim-robot: a simulated LittleDog that speaks the robot's own LCM messages.

Subscribes LD_COMMAND (robot_command_t) and, for an operator's pushes on the trunk,
SIM_PUSH (sim_push_t, simulator only, tools/push.py); publishes LD_STATE (robot_state_t,
one per 10 ms host period), LD_MOCAP (mocap_t, VICON rate), LD_HEIGHTMAP
(heightmap_t, perceived terrain only), SIM_TERRAIN (heightmap_t, all terrain, for
telemetry) and SIM_TRUTH (sim_truth_t, for tests and
telemetry; never read by the controller).

Clocks: ``realtime`` paces the 400 Hz servo to the monotonic wall clock;
``lockstep`` advances exactly one host period after each command (reproducible
for a seed, as fast as the host answers). See docs/sim_robot.md.
"""

from __future__ import annotations

import argparse
import gc
import logging
import random
import signal
import threading
import time
from collections.abc import Callable
from typing import Literal

import numpy as np
from ldlcm import mocap_t, robot_command_t, robot_state_t, sim_push_t, sim_truth_t

from lddaemon.core import config as configlib
from lddaemon.core.logsetup import setup_logging
from lddaemon.core.protocol import new_id
from lddaemon.core.robot import RobotConfig
from lddaemon.core.transport import (
    CH_COMMAND,
    CH_HEIGHTMAP,
    CH_MOCAP,
    CH_SIM_PUSH,
    CH_SIM_TERRAIN,
    CH_SIM_TRUTH,
    CH_STATE,
    DEFAULT_URL,
    Transport,
    TransportOpenError,
)

from .link import LinkQueue
from .protocol import (
    command_from_msg,
    heightmap_msg,
    mocap_msg,
    push_refusal,
    state_msg,
    truth_msg,
)
from .scenarios import Scenario, load_scenario, scenario_names
from .sim import SimRobot
from .sim_config import LinkConfig, LinkDirection, SimConfig

log = logging.getLogger("sim_robot")

Clock = Literal["realtime", "lockstep"]
# Real time: after a stall longer than this the runner logs it (once per stall)
# and keeps simulating the missed ticks back to back (it catches up, it does
# not drift and does not skip simulated time).
STALL_LOG_S = 0.1
# SIM_PUSH messages taken per second at most (more are dropped as FLOOD): a person pushes a
# few times a minute; a flood must not grow the push list without bound.
PUSH_MAX_RATE_HZ = 10.0


class SimRunner:
    """Process shell around :class:`SimRobot`: transport, link, clocks, schedules.

    ``transport`` is used, not owned: the caller closes it (it may be shared
    over memq:// with a host in the same thread, which then drives the lockstep
    period by period: :meth:`start_lockstep`, then per period
    :meth:`publish_state`, the host's answer, :meth:`advance_period`; at the end
    :meth:`flush`). Messages are reused and encoded as soon as they are filled.
    """

    def __init__(
        self,
        cfg: SimConfig,
        robot_cfg: RobotConfig,
        scenario: Scenario,
        clock: Clock,
        transport: Transport,
        seed: int,
    ):
        self.cfg, self.clock = cfg, clock
        self.sim = SimRobot(cfg, robot_cfg, scenario, seed)
        # This robot's boot id (robot_state_t.boot_id): random per start in real time; in
        # lockstep from the seed, so that a run is reproducible to the byte.
        self.boot_id = random.Random(seed).getrandbits(62) | 1 if clock == "lockstep" else new_id()
        rngs = [np.random.default_rng(s) for s in np.random.SeedSequence([seed, 1]).spawn(2)]
        down, up = self._link_directions(cfg.link)
        self.down, self.up = LinkQueue(down, rngs[0]), LinkQueue(up, rngs[1])
        self.transport = transport
        self.cmd_inbox = self.transport.subscribe(
            CH_COMMAND, robot_command_t, on_message=self._on_command
        )
        # An operator's push (tools/push.py): simulator only, never on the robot's channels.
        self.transport.subscribe(
            CH_SIM_PUSH,
            sim_push_t,
            validator=lambda m: push_refusal(m, cfg.servo_rate_hz),
            on_message=self._on_push,
            max_rate_hz=PUSH_MAX_RATE_HZ,
        )
        self.ticks_per_period = cfg.ticks_per_host_period
        self.truth_every = max(1, round(cfg.servo_rate_hz / cfg.truth_rate_hz))
        self.heightmap_every = max(1, round(cfg.heightmap_period * cfg.servo_rate_hz))
        self.publish_heightmap = scenario.perceived_anything
        self._heightmap_msg = None
        if self.publish_heightmap:  # static terrain: one message, only its header changes
            x0, y0, res, h = self.sim.heightmap()
            self._heightmap_msg = heightmap_msg(x0, y0, res, h, 0, 0)
        self._terrain_msg = heightmap_msg(*self.sim.heightmap(perceived_only=False), 0, 0)
        self.state_seq = self.mocap_seq = self.truth_seq = self.heightmap_seq = 0
        self.skipped_cycles = 0
        self.commands_received = 0  # delivered by the down link (robot_state_t.commands_received)
        self._commands_this_period = 0
        self._any_command = False
        self._new_command = False
        self._truth_due = False  # lockstep: truth of the period's last tick, sent after the state
        self.overruns = 0
        self._error_logged = False
        self._state = robot_state_t()  # reused messages
        self._mocap = mocap_t()
        self._truth = sim_truth_t()

    def _link_directions(self, link: LinkConfig) -> tuple[LinkDirection, LinkDirection]:
        """The down (command) and up (state) links' settings for ``link`` on this clock."""
        if self.clock != "lockstep":
            return link.to_robot, link.to_host
        # The host answers in zero simulated time, so a state's way up and
        # the command's way down add up on the command's path (docs).
        up, down = link.to_host, link.to_robot
        down = LinkDirection(
            latency=up.latency + down.latency, jitter=up.jitter + down.jitter, loss=down.loss
        )
        return down, LinkDirection(0.0, 0.0, up.loss)

    def set_link(self, link: LinkConfig) -> None:
        """From now on the radio behaves as ``link`` (packets already in flight keep their
        delivery times): a link that degrades during a run."""
        self.down.cfg, self.up.cfg = self._link_directions(link)

    # --- inputs -------------------------------------------------------------------
    def _on_command(self, msg: robot_command_t) -> None:
        self.down.send(command_from_msg(msg), self.sim.t)
        # Lockstep: only the answer to the state just sent ends the wait. A host that
        # timed out resends its previous command (state_seq of the state before); taking
        # that as the answer would advance this period on the old command, and the run
        # would depend on the machine's load. Nor does a command computed from no state
        # (state_seq -1, a host's before the robot's first state): taken as the answer to
        # state 0 it advanced the run to state 1 unseen by the host, which ticked on
        # state 1 alone (about 1 two-process run in 3, tests/test_replay.py).
        if msg.state_seq == self.state_seq - 1:
            self._new_command = True

    def _on_push(self, msg: sim_push_t) -> None:
        self.sim.push_now(msg.impulse_W, msg.duration)
        log.info("SIM_PUSH %d: %s N s in W over %g s from t = %.3f s", msg.seq, list(msg.impulse_W),
                 msg.duration, self.sim.t)

    @property
    def answered(self) -> bool:
        """Lockstep: the host has answered the state last published."""
        return self._new_command

    # --- per tick -----------------------------------------------------------------
    def tick(self, defer_truth: bool = False) -> None:
        """Deliver due commands, one servo tick, VICON, truth, heightmap; states (real time).

        ``defer_truth``: keep this tick's SIM_TRUTH for :meth:`publish_state`
        (lockstep: the host's answer does not wait for the truth message).
        """
        sim = self.sim
        for cmd in self.down.due(sim.t):
            sim.receive(cmd)
            self.commands_received += 1
            self._commands_this_period += 1
            self._any_command = True
        try:
            sim.step_tick()
        except Exception:  # noqa: BLE001 - the robot never exits on a bad step
            if not self._error_logged:
                log.exception("simulation step failed (logged once)")
                self._error_logged = True
        sim.capture_vicon()
        for frame in sim.vicon.arrived(sim.t):
            self.transport.publish(
                CH_MOCAP,
                mocap_msg(
                    frame, self.mocap_seq, sim.utime, round(frame.capture_time * 1e6), self._mocap
                ),
            )
            self.mocap_seq += 1
        k = sim.tick
        if k % self.truth_every == 0:
            if defer_truth:
                self._truth_due = True
            else:
                self.publish_truth()
        if k % self.heightmap_every == 0:
            self.send_heightmap()
        if self.clock == "realtime":
            if k % self.ticks_per_period == 0:
                self.up.send(self.make_state().encode(), sim.t)
            for data in self.up.due(sim.t):
                self.transport.publish_raw(CH_STATE, data)

    def publish_truth(self) -> None:
        self._truth_due = False
        self.transport.publish(CH_SIM_TRUTH, truth_msg(self.sim, self.truth_seq, self._truth))
        self.truth_seq += 1

    def send_heightmap(self) -> None:
        """The perceived terrain on LD_HEIGHTMAP (if any is perceived) and all of it on
        SIM_TERRAIN, the same grid, sequence number and time."""
        for channel, m in ((CH_HEIGHTMAP, self._heightmap_msg), (CH_SIM_TERRAIN, self._terrain_msg)):
            if m is not None:
                m.seq, m.utime = self.heightmap_seq, self.sim.utime
                self.transport.publish(channel, m)
        self.heightmap_seq += 1

    def make_state(self) -> robot_state_t:
        """The state now, in the runner's reused message: encode it before the next call."""
        if self._any_command and self._commands_this_period == 0:
            self.skipped_cycles += 1
        self._commands_this_period = 0
        msg = state_msg(
            self.sim,
            self.state_seq,
            0,
            self.skipped_cycles,
            len(self.down),
            self.cfg.cpu_temperature,
            self._state,
            self.boot_id,
            self.commands_received,
        )
        self.state_seq += 1
        return msg

    # --- lockstep, one host period at a time ------------------------------------------
    def start_lockstep(self) -> None:
        """Before the first period: the terrain."""
        self.send_heightmap()

    def publish_state(self) -> bytes | None:
        """Lockstep: the state at t onto the (zero-latency) up link and LD_STATE, then the
        deferred truth. Returns the encoded state, None if the link lost it (then
        the host never answers: :meth:`advance_period` holds the previous command)."""
        data = self.make_state().encode()
        sent = self.up.send(data, self.sim.t)
        if sent:
            self.up.due(self.sim.t)
            self._new_command = False
            self.transport.publish_raw(CH_STATE, data)
        if self._truth_due:
            self.publish_truth()
        return data if sent else None

    def flush(self) -> None:
        """Lockstep, at the end: publish the truth still deferred by :meth:`advance_period`."""
        if self._truth_due:
            self.publish_truth()

    def advance_period(self, on_tick: Callable[[SimRobot], None] | None = None) -> None:
        """Lockstep: one host period of servo ticks (commands delivered by the link);
        ``on_tick(sim)`` after each: a look at the physics at the servo rate (an
        experiment's measurement; it must not change the simulation)."""
        n = self.ticks_per_period
        for i in range(n):
            self.tick(defer_truth=i == n - 1)
            if on_tick is not None:
                on_tick(self.sim)

    # --- clocks -------------------------------------------------------------------
    def run_lockstep(self, duration_s: float | None, stop: threading.Event) -> None:
        self.start_lockstep()
        resend_s = self.cfg.lockstep_resend
        while not stop.is_set() and (duration_s is None or self.sim.t < duration_s - 1e-9):
            data = self.publish_state()
            if data is not None:  # not lost on the way up: wait for the answer
                last_send = time.monotonic()
                while not self.answered and not stop.is_set():
                    self.transport.drain(0.05)
                    if time.monotonic() - last_send > resend_s:
                        self.transport.publish_raw(CH_STATE, data)
                        last_send = time.monotonic()
                if stop.is_set():
                    break
            self.advance_period()
        self.flush()

    def run_realtime(self, duration_s: float | None, stop: threading.Event) -> None:
        self.send_heightmap()
        period_ns = round(1e9 / self.cfg.servo_rate_hz)
        start_ns = time.monotonic_ns()
        stalled = False
        while not stop.is_set() and (duration_s is None or self.sim.t < duration_s - 1e-9):
            deadline = (
                start_ns + (self.sim.tick + 1) * period_ns
            )  # absolute deadline of the next tick
            now = time.monotonic_ns()
            if now < deadline:
                stalled = False
                while now < deadline:
                    self.transport.drain((deadline - now) / 1e9)
                    now = time.monotonic_ns()
            else:
                self.transport.drain(0.0)
                if now - deadline > period_ns:
                    self.overruns += 1
                    if not stalled and now - deadline > STALL_LOG_S * 1e9:
                        log.warning(
                            "behind real time by %.0f ms: catching up", (now - deadline) / 1e6
                        )
                        stalled = True
            self.tick()


def load_inputs(
    config: SimConfig | None = None,
    robot_config: RobotConfig | None = None,
    scenario: str | Scenario = "flat",
    scenario_overrides: dict | None = None,
) -> tuple[SimConfig, RobotConfig, Scenario]:
    """The runner's inputs: ``config`` (default config/sim.yaml), ``robot_config``
    (default config/robot.yaml) and the scenario (a name or file, with dotted
    ``scenario_overrides``, or a :class:`Scenario` as given)."""
    cfg = config or configlib.load(SimConfig, "sim")
    robot_cfg = robot_config or configlib.load(RobotConfig, "robot")
    scen = (
        scenario if isinstance(scenario, Scenario) else load_scenario(scenario, scenario_overrides)
    )
    return cfg, robot_cfg, scen


def run(
    config: SimConfig | None = None,
    scenario: str | Scenario = "flat",
    clock: Clock = "realtime",
    url: str | None = None,
    duration_s: float | None = None,
    seed: int = 0,
    stop_event: threading.Event | None = None,
    robot_config: RobotConfig | None = None,
    scenario_overrides: dict | None = None,
) -> int:
    """Run the simulated robot until ``duration_s`` of simulated time or ``stop_event``.

    ``config`` defaults to config/sim.yaml, ``robot_config`` to config/robot.yaml,
    ``url`` to ``lddaemon.core.transport.DEFAULT_URL``. Returns 0.
    """
    cfg, robot_cfg, scen = load_inputs(config, robot_config, scenario, scenario_overrides)
    stop = stop_event or threading.Event()
    transport = Transport(url or DEFAULT_URL)
    try:
        runner = SimRunner(cfg, robot_cfg, scen, clock, transport, seed)
        log.info(
            "sim_robot: scenario %s, clock %s, timestep %.3f ms, url %s",
            scen.name,
            clock,
            cfg.timestep * 1e3,
            transport.url,
        )
        if clock == "lockstep":
            runner.run_lockstep(duration_s, stop)
        else:
            runner.run_realtime(duration_s, stop)
    finally:
        log.info("inputs dropped: %s", transport.rejected_summary())
        transport.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="sim-robot", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--scenario", default="flat", help=f"one of {scenario_names()} or a YAML path"
    )
    parser.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime")
    parser.add_argument("--config", default="sim", help="SimConfig file (config/<name>.yaml or a path)")
    parser.add_argument("--robot-config", default="robot",
                        help="RobotConfig file (config/<name>.yaml or a path), e.g. weaker motors")
    parser.add_argument("--url", default=None, help=f"LCM URL (default: {DEFAULT_URL})")
    parser.add_argument(
        "--duration", type=float, default=None, help="simulated seconds, default forever"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--obstacle-height",
        type=float,
        default=None,
        help="height [m] of the scenario's 'obstacle' feature (box_3cm)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config/sim.yaml key, e.g. link.to_robot.loss=0.1",
    )
    parser.add_argument(
        "--scenario-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key, e.g. features.obstacle.height=0.05",
    )
    args = parser.parse_args(argv)
    setup_logging(logging.INFO)
    try:
        cfg = configlib.load(SimConfig, args.config, configlib.parse_overrides(args.set))
        robot_cfg = configlib.load(RobotConfig, args.robot_config)
        scen_over = configlib.parse_overrides(args.scenario_set)
        if args.obstacle_height is not None:
            scen_over["features.obstacle.height"] = args.obstacle_height
        scenario = load_scenario(args.scenario, scen_over)
    except configlib.ConfigError as e:
        # One line naming the file and the key, exit code 2, as lddaemon does (no traceback).
        log.error("bad configuration: %s", e)
        return 2
    stop = threading.Event()

    def _on_signal(_sig, _frame):  # handlers only set a flag; the loop acts
        stop.set()

    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    # A process of its own: move the start-up objects (mujoco, numpy, lcm, configs)
    # out of the collector's reach, so the loop's collections stay small.
    gc.collect()
    gc.freeze()
    try:
        return run(
            config=cfg,
            robot_config=robot_cfg,
            scenario=scenario,
            clock=args.clock,
            url=args.url,
            duration_s=args.duration,
            seed=args.seed,
            stop_event=stop,
        )
    except TransportOpenError as e:
        # A known start-up failure (no multicast route, a bad URL): one line, no traceback.
        log.error("%s", e)
        return 1
