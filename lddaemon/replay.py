"""lddaemon replay: an LCM log back into the dashboards, and through a daemon again.

    lddaemon replay LOG [--save FILE.rrd] [--no-daemon] [--check]
                        [--config FILE] [--controller NAME] [--set KEY=VALUE ...]

LOG is an LCM log (``lcm-logger``, ``tools/lcm_logger``) of a run. Two things happen:

1. **Dashboards.** Every logged message, in the log's order, goes through the recorder
   (``lddaemon.telemetry.recorder.TelemetryRecorder``) into ``FILE.rrd`` (default: LOG with
   the suffix ``.rrd``), the same dashboards as a live recording.
2. **The daemon, again.** A new daemon, configured as ``lddaemon`` would be with the same
   ``--config``, ``--controller`` and ``--set``, runs in lockstep over ``memq://`` on the
   log's robot states (LD_STATE), VICON poses (LD_MOCAP), height maps (LD_HEIGHTMAP) and
   operator commands (LD_OPERATOR), in the log's order, one tick per state (a state logged
   twice, the simulator's lockstep resend, is ticked once, as the daemon does). An operator
   command goes to the tick that took it live, as the logged LD_STATUS tell
   (:func:`operator_ticks`): a command sent by another process arrives at any moment, and
   the log's order alone cannot say whether the daemon drained it before or after the
   state it was logged after. Each
   command it sends is compared with the logged LD_COMMAND that answered the same state
   (``state_seq``), every field but ``utime`` (the host clock), exactly (``seq`` counted
   from the first compared command, see RELATIVE). For a log of a lockstep run with the
   same configuration they are equal; for any other log (real time, another configuration
   or version) the report says how many differ, where the first does and by how much.

Prints one report line per part; exit 0, 1 on an unreadable log, 3 with ``--check`` when a
command differs (or none could be compared). ``--no-daemon``: the dashboards only.

This module joins the daemon and the telemetry, as the harness joins the daemon and the
simulator; it imports neither the harness nor the simulator (tests/test_architecture.py).
"""

from __future__ import annotations

import argparse
import logging
import sys
from dataclasses import dataclass, field
from pathlib import Path

import ldlcm
import numpy as np

from lddaemon.core import config as configlib
from lddaemon.core import transport
from lddaemon.core.logsetup import setup_logging
from lddaemon.daemon import app, rate
from lddaemon.daemon.config import Configs, cli_overrides, load_configs
from lddaemon.telemetry.recorder import TelemetryRecorder

log = logging.getLogger("lddaemon.replay")

# What the daemon is fed, in the log's order: the robot's and VICON's messages, perception,
# the operator. Not its own outputs (LD_COMMAND, LD_STATUS, LD_PARAM_REPLY), nor truth.
DAEMON_INPUTS = (transport.CH_STATE, transport.CH_MOCAP, transport.CH_HEIGHTMAP, transport.CH_OPERATOR)
# robot_command_t fields not compared: the host clock of the send.
NOT_COMPARED = frozenset({"utime"})
COMPARED = tuple(f for f in ldlcm.robot_command_t.__slots__ if f not in NOT_COMPARED)
# Compared as counted from the first compared command: the daemon numbers every command it
# sends, also those of its ticks before the first state (a live daemon started before the
# robot), which a replay, one tick per state, does not run.
RELATIVE = frozenset({"seq"})
FLUSH_S = 1.0  # [s] of robot time between the recorder's flushes (no viewer waits on it)


def rebuild_dashboards(events: list[transport.LogEvent], rrd_path: Path) -> dict[str, int]:
    """Every event through the recorder into ``rrd_path``; the messages it accepted per channel."""
    with transport.Transport("memq://") as tp:
        recorder = TelemetryRecorder(tp, rrd_path, flush_s=FLUSH_S)
        for event in events:
            tp.publish_raw(event.channel, event.data)
            recorder.poll(0.0)
        recorder.close()
        return {channel: n for channel, n in recorder.received.items() if n}


def operator_ticks(events: list[transport.LogEvent]) -> dict[int, int]:
    """Index in ``events`` of each LD_OPERATOR command that a logged LD_STATUS shows taken
    -> the seq of the state its tick answered. The first status logged after the command
    whose ``operator_seq`` reached its seq is that of the tick that took it (the daemon
    takes a command between ticks; it is logged before the status it shows in). Commands
    taken before the first state, or logged without such a status, are not in the map."""
    ticks: dict[int, int] = {}
    waiting: list[tuple[int, int]] = []  # (event index, operator seq) not yet seen taken
    for index, event in enumerate(events):
        if event.channel == transport.CH_OPERATOR:
            m = transport.decode(ldlcm.operator_command_t, event.data)[0]
            if m is not None:
                waiting.append((index, m.seq))
        elif event.channel == transport.CH_STATUS and waiting:
            st = transport.decode(ldlcm.daemon_status_t, event.data)[0]
            if st is None:
                continue
            still = []
            for waiting_index, seq in waiting:
                if seq > st.operator_seq:
                    still.append((waiting_index, seq))
                elif st.state_seq >= 0:
                    ticks[waiting_index] = st.state_seq
            waiting = still
    return ticks


def replay_daemon(events: list[transport.LogEvent], cfgs: Configs) -> list[ldlcm.robot_command_t]:
    """The daemon's commands when fed the log's inputs (DAEMON_INPUTS) in lockstep, one tick per
    state, as ``lddaemon.harness.lockstep`` runs it beside the simulator; an operator command
    the logged statuses place (:func:`operator_ticks`) just before the tick that took it."""
    placed = operator_ticks(events)
    at_state: dict[int, list[transport.LogEvent]] = {}
    for index, state_seq in placed.items():
        at_state.setdefault(state_seq, []).append(events[index])
    replayed: list[ldlcm.robot_command_t] = []
    with transport.Transport("memq://") as tp:
        daemon = app.Daemon(cfgs, tp, lockstep=True)
        tp.subscribe(transport.CH_COMMAND, ldlcm.robot_command_t, on_message=replayed.append)
        period_ns = round(cfgs.daemon.period_s * rate.NS_PER_S)
        pacer = rate.LockstepPacer(daemon.state_in, period_ns, timeout_s=0.0)
        try:
            for index, event in enumerate(events):
                if event.channel not in DAEMON_INPUTS or index in placed:
                    continue
                tp.publish_raw(event.channel, event.data)
                tp.drain(0.0)
                if event.channel != transport.CH_STATE or not daemon.state_in.fresh:
                    continue
                if commands := at_state.pop(daemon.state_in.msg.seq, ()):
                    for command in commands:
                        tp.publish_raw(command.channel, command.data)
                    tp.drain(0.0)
                if daemon.health.take_repeated_state():
                    continue  # the simulator's resend (lockstep): the daemon answered it by a resend
                daemon.step(pacer, _no_wait)
                tp.drain(0.0)
        finally:
            daemon.close()
    return replayed


def _no_wait(_timeout_s: float) -> None:
    """The pacer's wait: the state is already in the inbox when it asks."""


@dataclass
class Comparison:
    """Logged against replayed commands, matched by ``state_seq`` (the first of each: a
    lockstep daemon may resend one)."""

    logged: int = 0
    replayed: int = 0
    compared: int = 0
    differing: int = 0
    unanswered: int = 0  # logged commands the replay sent nothing for
    first: tuple[int, dict[str, float]] | None = None  # state_seq, field -> max |difference|
    fields: dict[str, int] = field(default_factory=dict)  # field -> commands it differs in

    def line(self) -> str:
        head = (f"replay: {self.compared} commands compared ({self.logged} logged, {self.replayed} "
                f"replayed, {self.unanswered} logged without a replayed answer)")
        if self.compared == 0:
            return f"{head}: nothing to compare"
        if self.differing == 0:
            return f"{head}: all equal"
        seq, diffs = self.first
        where = ", ".join(f"{k} by {v:.3g}" for k, v in diffs.items())
        counts = ", ".join(f"{k} {n}" for k, n in sorted(self.fields.items(), key=lambda kv: -kv[1]))
        return (f"{head}: {self.differing} differ; the first at state_seq {seq}: {where}; "
                f"commands differing per field: {counts}")


def _by_state(commands) -> dict[int, ldlcm.robot_command_t]:
    first: dict[int, ldlcm.robot_command_t] = {}
    for c in commands:
        first.setdefault(c.state_seq, c)
    return first


def _difference(a, b) -> float:
    """max |a - b| over a field's values (numbers or nested sequences); 1.0 for unequal text."""
    if isinstance(a, str):
        return 0.0 if a == b else 1.0
    return float(np.max(np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float)), initial=0.0))


def compare(logged_commands, replayed_commands) -> Comparison:
    logged, replayed = _by_state(logged_commands), _by_state(replayed_commands)
    result = Comparison(logged=len(logged), replayed=len(replayed))
    offset: dict[str, float] = {}  # RELATIVE fields: logged minus replayed at the first compared
    for seq, want in sorted(logged.items()):
        got = replayed.get(seq)
        if got is None:
            result.unanswered += 1
            continue
        result.compared += 1
        if not offset:
            offset = {name: getattr(want, name) - getattr(got, name) for name in RELATIVE}
        diffs = {}
        for name in COMPARED:
            logged_value = getattr(want, name) - offset[name] if name in offset else getattr(want, name)
            if d := _difference(logged_value, getattr(got, name)):
                diffs[name] = d
        if diffs:
            result.differing += 1
            result.first = result.first or (seq, diffs)
            for name in diffs:
                result.fields[name] = result.fields.get(name, 0) + 1
    return result


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lddaemon replay", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", type=Path, metavar="LOG", help="an LCM log (lcm-logger)")
    p.add_argument("--save", type=Path, default=None, metavar="FILE.rrd",
                   help="the dashboards' recording (default: LOG with the suffix .rrd)")
    p.add_argument("--no-daemon", action="store_true", help="rebuild the dashboards only")
    p.add_argument("--check", action="store_true",
                   help="exit 3 unless every replayed command equals the logged one")
    p.add_argument("--config", default="daemon", help="daemon config file in config/ or a path")
    p.add_argument("--controller", default=None, help='controller, e.g. "LG-F/ID"')
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a daemon config key, as for lddaemon (the run's own overrides)")
    p.add_argument("--log-level", default="WARNING", help="the daemon's log level (default WARNING)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    setup_logging(args.log_level)
    try:
        cfgs = load_configs(args.config, cli_overrides(args.set, args.controller))
    except configlib.ConfigError as e:
        log.error("bad configuration: %s", e)
        return 2
    try:
        events = list(transport.read_log(args.log))
    except OSError as e:
        log.error("%s", e)
        return 1
    rrd = args.save or args.log.with_suffix(".rrd")
    received = rebuild_dashboards(events, rrd)
    heard = ", ".join(f"{channel} {n}" for channel, n in received.items()) or "no known channel"
    print(f"replay: {len(events)} messages from {args.log}; dashboards in {rrd} ({heard})")
    if args.no_daemon:
        return 0
    logged = [c for e in events if e.channel == transport.CH_COMMAND
              and (c := transport.decode(ldlcm.robot_command_t, e.data)[0]) is not None]
    result = compare(logged, replay_daemon(events, cfgs))
    print(result.line())
    return 3 if args.check and (result.differing or not result.compared) else 0


if __name__ == "__main__":
    sys.exit(main())
