"""sim-robot: a simulated LittleDog that speaks the robot's own LCM messages.

Subscribes LD_COMMAND (robot_command_t); publishes LD_STATE (robot_state_t,
one per 10 ms host period), LD_MOCAP (mocap_t, VICON rate), LD_HEIGHTMAP
(heightmap_t, perceived terrain only) and SIM_TRUTH (sim_truth_t, for tests and
telemetry; never read by the controller).

Clocks: ``realtime`` paces the 400 Hz servo to the monotonic wall clock;
``lockstep`` advances exactly one host period after each command (reproducible
for a seed, as fast as the host answers). See docs/sim_robot.md.
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
import time
from typing import Literal

import numpy as np
import yaml
from ldlcm import robot_command_t

from lddaemon import config as configlib
from lddaemon.robot import RobotConfig
from lddaemon.transport import (
    CH_COMMAND,
    CH_HEIGHTMAP,
    CH_MOCAP,
    CH_SIM_TRUTH,
    CH_STATE,
    Transport,
)

from .link import LinkQueue
from .protocol import command_from_msg, heightmap_msg, mocap_msg, state_msg, truth_msg
from .scenarios import Scenario, load_scenario, scenario_names
from .sim import SimRobot
from .sim_config import LinkDirection, SimConfig

log = logging.getLogger("sim_robot")

Clock = Literal["realtime", "lockstep"]
# Real time: after a stall longer than this the runner logs it (once per stall)
# and keeps simulating the missed ticks back to back (it catches up, it does
# not drift and does not skip simulated time).
STALL_LOG_S = 0.1


class SimRunner:
    """Process shell around :class:`SimRobot`: transport, link, clocks, schedules."""

    def __init__(
        self,
        cfg: SimConfig,
        robot_cfg: RobotConfig,
        scenario: Scenario,
        clock: Clock,
        url: str,
        seed: int,
    ):
        self.cfg, self.clock = cfg, clock
        self.sim = SimRobot(cfg, robot_cfg, scenario, seed)
        rngs = [np.random.default_rng(s) for s in np.random.SeedSequence([seed, 1]).spawn(2)]
        if clock == "lockstep":
            # The host answers in zero simulated time, so a state's way up and
            # the command's way down add up on the command's path (docs).
            up, down = cfg.link.to_host, cfg.link.to_robot
            down = LinkDirection(
                latency=up.latency + down.latency, jitter=up.jitter + down.jitter, loss=down.loss
            )
            self.down = LinkQueue(down, rngs[0])
            self.up = LinkQueue(LinkDirection(0.0, 0.0, cfg.link.to_host.loss), rngs[1])
        else:
            self.down = LinkQueue(cfg.link.to_robot, rngs[0])
            self.up = LinkQueue(cfg.link.to_host, rngs[1])
        self.transport = Transport(url)
        self.cmd_inbox = self.transport.subscribe(
            CH_COMMAND, robot_command_t, on_message=self._on_command
        )
        self.ticks_per_period = cfg.ticks_per_host_period
        self.truth_every = max(1, round(cfg.servo_rate_hz / cfg.truth_rate_hz))
        self.heightmap_every = max(1, round(cfg.heightmap_period * cfg.servo_rate_hz))
        self.publish_heightmap = scenario.perceived_anything
        self._heightmap = self.sim.heightmap() if self.publish_heightmap else None
        self.state_seq = self.mocap_seq = self.truth_seq = self.heightmap_seq = 0
        self.skipped_cycles = 0
        self._commands_this_period = 0
        self._any_command = False
        self._new_command = False
        self.overruns = 0
        self._error_logged = False

    # --- inputs -------------------------------------------------------------------
    def _on_command(self, msg: robot_command_t) -> None:
        self.down.send(command_from_msg(msg), self.sim.t)
        self._new_command = True

    # --- per tick -----------------------------------------------------------------
    def tick(self) -> None:
        """Deliver due commands, one servo tick, VICON, truth, heightmap; states (real time)."""
        sim = self.sim
        for cmd in self.down.due(sim.t):
            sim.receive(cmd)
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
                mocap_msg(frame, self.mocap_seq, sim.utime, round(frame.capture_time * 1e6)),
            )
            self.mocap_seq += 1
        if sim.tick % self.truth_every == 0:
            self.transport.publish(CH_SIM_TRUTH, truth_msg(sim, self.truth_seq))
            self.truth_seq += 1
        if self.publish_heightmap and sim.tick % self.heightmap_every == 0:
            self.send_heightmap()
        if self.clock == "realtime":
            if sim.tick % self.ticks_per_period == 0:
                self.up.send(self.make_state(), sim.t)
            for msg in self.up.due(sim.t):
                self.transport.publish(CH_STATE, msg)

    def send_heightmap(self) -> None:
        x0, y0, res, h = self._heightmap
        self.transport.publish(
            CH_HEIGHTMAP, heightmap_msg(x0, y0, res, h, self.heightmap_seq, self.sim.utime)
        )
        self.heightmap_seq += 1

    def make_state(self):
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
        )
        self.state_seq += 1
        return msg

    # --- clocks -------------------------------------------------------------------
    def run_lockstep(self, duration_s: float | None, stop: threading.Event) -> None:
        if self.publish_heightmap:
            self.send_heightmap()
        resend_s = self.cfg.lockstep_resend
        while not stop.is_set() and (duration_s is None or self.sim.t < duration_s - 1e-9):
            state = self.make_state()
            if self.up.send(state, self.sim.t):  # not lost on the way up: wait for the answer
                self.up.due(self.sim.t)
                data = state.encode()
                self._new_command = False
                self.transport.publish_raw(CH_STATE, data)
                last_send = time.monotonic()
                while not self._new_command and not stop.is_set():
                    self.transport.drain(0.05)
                    if time.monotonic() - last_send > resend_s:
                        self.transport.publish_raw(CH_STATE, data)
                        last_send = time.monotonic()
                if stop.is_set():
                    break
            for _ in range(self.ticks_per_period):
                self.tick()

    def run_realtime(self, duration_s: float | None, stop: threading.Event) -> None:
        if self.publish_heightmap:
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

    def close(self) -> None:
        self.transport.close()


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
    ``url`` to ``config.lcm_url``. Returns 0.
    """
    cfg = config or configlib.load(SimConfig, "sim")
    robot_cfg = robot_config or configlib.load(RobotConfig, "robot")
    scen = (
        scenario if isinstance(scenario, Scenario) else load_scenario(scenario, scenario_overrides)
    )
    stop = stop_event or threading.Event()
    runner = SimRunner(cfg, robot_cfg, scen, clock, url or cfg.lcm_url, seed)
    log.info(
        "sim_robot: scenario %s, clock %s, timestep %.3f ms, url %s",
        scen.name,
        clock,
        cfg.timestep * 1e3,
        url or cfg.lcm_url,
    )
    try:
        if clock == "lockstep":
            runner.run_lockstep(duration_s, stop)
        else:
            runner.run_realtime(duration_s, stop)
    finally:
        runner.close()
    return 0


def _parse_set(items: list[str]) -> dict:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--set needs KEY=VALUE, got {item!r}")
        out[key] = yaml.safe_load(value)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="sim-robot", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--scenario", default="flat", help=f"one of {scenario_names()} or a YAML path"
    )
    parser.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime")
    parser.add_argument("--config", default="sim", help="SimConfig file (config/<name>.yaml)")
    parser.add_argument("--url", default=None, help="LCM URL (default: lcm_url of the config)")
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
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    cfg = configlib.load(SimConfig, args.config, _parse_set(args.set))
    scen_over = _parse_set(args.scenario_set)
    if args.obstacle_height is not None:
        scen_over["features.obstacle.height"] = args.obstacle_height
    stop = threading.Event()

    def _on_signal(_sig, _frame):  # handlers only set a flag; the loop acts
        stop.set()

    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    return run(
        config=cfg,
        scenario=args.scenario,
        clock=args.clock,
        url=args.url,
        duration_s=args.duration,
        seed=args.seed,
        stop_event=stop,
        scenario_overrides=scen_over,
    )
