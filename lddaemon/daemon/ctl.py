"""lddaemon ctl: send operator commands to a running lddaemon over LCM.

  lddaemon ctl start | stop | estop | stand | reset
  lddaemon ctl speed 0.1            desired forward speed [m/s]
  lddaemon ctl controller LG-F/ID   switch controller
  lddaemon ctl set NAME VALUE       set a parameter
  lddaemon ctl get NAME             read a parameter
  lddaemon ctl set | get            list the parameters: unit, bounds, value (if a daemon answers)
  lddaemon ctl goto X Y YAW_DEG     walk to a pose in W [m, m, deg]
  lddaemon ctl velocity VX VY WZ [--for S]
                                    walk at a velocity [m/s, m/s, rad/s]
  lddaemon ctl status               print the latest daemon status once
  lddaemon ctl watch                print the status at ~2 Hz until Ctrl-C

Commands go out as operator_command_t on LD_OPERATOR with a sequence number, and
every one waits for the daemon's param_reply_t on LD_PARAM_REPLY echoing it: at
once for set/get/speed/controller/goto/velocity, after the control tick that acted
on it for start/stop/stand/reset/estop (an e-stop is sent before anything is
waited for). It prints ``ok: ...`` or ``refused: <the daemon's reason>``: a request
the daemon did not act on is refused (start in SAFE, stand while walking, a speed
out of bounds); one that asks for what already is (start while walking, stand
while balancing) is ok. ``start`` walks from BALANCING; from WAITING or LIMP it
stands the robot up only (``goto`` stands up and walks). Exit code: 0 ok, 1 refused
by the daemon, 2 no answer within --timeout (no daemon running?).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from typing import TextIO

import ldlcm

from lddaemon.core import protocol
from lddaemon.core import transport as tp
from lddaemon.daemon.parameters import PARAMETERS

EXIT_OK = 0
EXIT_REFUSED = 1
EXIT_TIMEOUT = 2

Cmd = ldlcm.operator_command_t
COMMANDS = {
    "start": Cmd.START,
    "stop": Cmd.STOP,
    "estop": Cmd.ESTOP,
    "stand": Cmd.STAND,
    "reset": Cmd.RESET,
    "speed": Cmd.SET_SPEED,
    "controller": Cmd.SET_CONTROLLER,
    "set": Cmd.SET_PARAM,
    "get": Cmd.GET_PARAM,
    "goto": Cmd.GOTO,
    "velocity": Cmd.VELOCITY,
}
COMMAND_NAMES = {v: k for k, v in COMMANDS.items()}
REPLY_COMMANDS = set(COMMANDS.values())  # the daemon answers every command
# Answered after the tick that acted on them, with what it did (lddaemon.daemon.operator).
TICK_COMMANDS = {Cmd.START, Cmd.STOP, Cmd.ESTOP, Cmd.STAND, Cmd.RESET}
GOAL_NAMES = {getattr(ldlcm.daemon_status_t, n): n.removeprefix("GOAL_").lower()
              for n in ("GOAL_NONE", "GOAL_ACTIVE", "GOAL_REACHED", "GOAL_ABANDONED", "GOAL_VELOCITY")}
MODE_NAMES = {
    getattr(ldlcm.daemon_status_t, n): n
    for n in ("WAITING", "STANDING_UP", "BALANCING", "WALKING", "STOPPING", "SITTING", "LIMP",
              "SAFE")
}
WATCH_PERIOD_S = 0.5  # ~2 Hz


class CtlClient:
    """Operator side of the protocol over an open :class:`~lddaemon.core.transport.Transport`.

    Each command's seq is the wall-clock time in microseconds (or the last + 1:
    :func:`protocol.next_operator_seq`), so numbers increase across invocations, as the
    daemon's operator rule asks (a replayed command is dropped), and two clients
    practically never collide (replies to other clients are ignored).
    """

    def __init__(self, transport: tp.Transport) -> None:
        self.transport = transport
        self.seq = 0
        self._pending: set[int] = set()
        self.replies: dict[int, ldlcm.param_reply_t] = {}
        transport.subscribe(tp.CH_PARAM_REPLY, ldlcm.param_reply_t,
                            validator=protocol.validate_param_reply, on_message=self._on_reply)
        self.status = transport.subscribe(tp.CH_STATUS, ldlcm.daemon_status_t,
                                          validator=protocol.validate_daemon_status)

    def _on_reply(self, msg: ldlcm.param_reply_t) -> None:
        if msg.request_seq in self._pending:
            self._pending.discard(msg.request_seq)
            self.replies[msg.request_seq] = msg

    def send(self, command: int, name: str = "", value: float = 0.0, pose=(0.0, 0.0, 0.0),
             twist=(0.0, 0.0, 0.0), duration: float = 0.0) -> int:
        """Publish one operator_command_t; returns its seq. ``pose`` (x, y [m], yaw
        [rad]) for GOTO, ``twist`` (vx, vy [m/s], wz [rad/s]) and ``duration`` [s] for
        VELOCITY."""
        self.seq = protocol.next_operator_seq(self.seq)
        msg = Cmd()
        msg.utime = time.time_ns() // 1000
        msg.seq = self.seq
        msg.command = command
        msg.name = name
        msg.value = float(value)
        msg.pose = [float(a) for a in pose]
        msg.twist = [float(a) for a in twist]
        msg.duration = float(duration)
        if command in REPLY_COMMANDS:
            self._pending.add(msg.seq)  # before publishing: memq:// delivers on the next drain
        self.transport.publish(tp.CH_OPERATOR, msg)
        return msg.seq

    def wait_reply(self, seq: int, timeout_s: float) -> ldlcm.param_reply_t | None:
        deadline = time.monotonic() + timeout_s
        while seq not in self.replies:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self._pending.discard(seq)
                return None
            self.transport.drain(remaining)
        return self.replies.pop(seq)

    def request(self, command: int, name: str = "", value: float = 0.0,
                timeout_s: float = 1.0, **walk) -> ldlcm.param_reply_t | None:
        """Send and wait for the param_reply_t echoing the seq; None on timeout.
        ``walk``: ``pose``, ``twist``, ``duration`` of :meth:`send`."""
        return self.wait_reply(self.send(command, name, value, **walk), timeout_s)

    def wait_status(self, timeout_s: float) -> ldlcm.daemon_status_t | None:
        """The next daemon_status_t received within ``timeout_s``, else None."""
        if self.transport.wait_for(self.status, timeout_s):
            return self.status.take()
        return None


def format_reply(reply: ldlcm.param_reply_t, command: int) -> str:
    """``ok: gains.kp = 12 (message)``, ``refused: nope (no such parameter)``.

    The value is shown only for an accepted SET_PARAM / GET_PARAM (it is 0
    when there is none, e.g. for a controller switch or a refusal).
    """
    verdict = "ok" if reply.ok else "refused"
    if not reply.name:  # goto / velocity: the message says it all
        return f"{verdict}: {reply.message}"
    if command in TICK_COMMANDS:  # ``ok: start: walking (BALANCING -> WALKING)``
        return f"{verdict}: {reply.name}: {reply.message}"
    text = f"{verdict}: {reply.name}"
    if reply.ok and command in (Cmd.SET_PARAM, Cmd.GET_PARAM, Cmd.SET_SPEED):
        text += f" = {reply.value:g}"
    return f"{text} ({reply.message})" if reply.message else text


def format_status(s: ldlcm.daemon_status_t) -> str:
    """Multi-line, lcm-spy-like view of one daemon_status_t."""
    mode = s.mode_name or MODE_NAMES.get(s.mode, "?")
    faults = f"0x{s.faults:04x} {s.fault_names}" if s.faults else "none"
    leg = f" leg {s.swing_leg}" if s.swing_leg >= 0 else ""
    return "\n".join([
        f"{tp.CH_STATUS}  tick {s.tick}  seq {s.seq}  utime {s.utime}  session {s.session:x}",
        f"  mode        {mode} ({s.mode})",
        f"  controller  {s.controller or '-'}",
        f"  faults      {faults}",
        f"  timing      period {s.period_ms:.2f} ms  lateness {s.lateness_ms:.2f} ms  "
        f"compute {s.compute_ms:.2f} ms (p99 {s.compute_p99_ms:.2f})  "
        f"misses {s.deadline_misses}  skipped {s.skipped_ticks}",
        f"  inputs      state age {s.state_age_ms:.1f} ms  rejected {s.rejected_messages}  "
        f"robot freezes {s.watchdog_freezes}",
        f"  link        state loss {s.state_loss:.2f}  command loss {s.command_loss:.2f}  "
        f"round trip {s.link_rtt_ms:.0f} ms",
        f"  planner     phase {s.phase or '-'}{leg} {s.step_progress:.2f}  "
        f"speed {s.speed:.3f} m/s  distance {s.distance:.3f} m  replan {s.replan_ms:.2f} ms",
        f"  goal        {GOAL_NAMES.get(s.goal_state, '?')}  ({s.goal[0]:.3f}, {s.goal[1]:.3f}) m "
        f"{math.degrees(s.goal[2]):.1f} deg  to go {s.goal_distance:.3f} m "
        f"{math.degrees(s.goal_yaw_error):.1f} deg" + (f"  ({s.walk_reason})" if s.walk_reason else ""),
    ])


class _CtlParser(argparse.ArgumentParser):
    """``set NAME`` without a VALUE is an error (``set`` alone lists the parameters).
    ``command_names``: the commands, in the order of the help (``lddaemon --help`` lists them)."""

    command_names: tuple[str, ...] = ()

    def parse_args(self, args=None, namespace=None):  # type: ignore[override]
        parsed = super().parse_args(args, namespace)
        if getattr(parsed, "cmd", None) == "set" and parsed.name is not None and parsed.value is None:
            self.error(f"set {parsed.name}: a VALUE is needed (`lddaemon ctl set` lists the parameters)")
        return parsed


def build_parser() -> _CtlParser:
    p = _CtlParser(prog="lddaemon ctl", description=__doc__,
                   formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--url", default=tp.DEFAULT_URL, help="LCM URL (default: %(default)s)")
    p.add_argument("--timeout", type=float, default=1.0,
                   help="seconds to wait for the daemon's answer (default: %(default)s)")
    sub = p.add_subparsers(dest="cmd", required=True, metavar="COMMAND")
    for name, help_ in [("start", "stand up if needed, then walk"),
                        ("stop", "finish the step, stand, then sit"),
                        ("estop", "safe stop, latched: a swing in progress lands, then hold, then limp"),
                        ("stand", "stand up and balance, do not walk"),
                        ("reset", "clear a latched fault, return to waiting")]:
        sub.add_parser(name, help=help_)
    sub.add_parser("speed", help="desired forward speed").add_argument(
        "value", type=float, help="[m/s]")
    sub.add_parser("controller", help="switch controller").add_argument("name")
    known = ", ".join(PARAMETERS)
    sp = sub.add_parser("set", help="set a parameter (no NAME: list them)")
    sp.add_argument("name", nargs="?", help=f"one of {known}")
    sp.add_argument("value", type=float, nargs="?")
    sub.add_parser("get", help="read a parameter (no NAME: list them)").add_argument(
        "name", nargs="?", help=f"one of {known}")
    gp = sub.add_parser("goto", help="walk to a pose in W (stand up if needed)")
    gp.add_argument("x", type=float, help="[m]")
    gp.add_argument("y", type=float, help="[m]")
    gp.add_argument("yaw_deg", type=float, help="[deg], counter-clockwise")
    vp = sub.add_parser("velocity", help="walk at a velocity in the heading frame")
    vp.add_argument("vx", type=float, help="forward [m/s]")
    vp.add_argument("vy", type=float, help="sideways, + left [m/s]")
    vp.add_argument("wz", type=float, help="yaw rate [rad/s]")
    vp.add_argument("--for", dest="duration", type=float, default=0.0, metavar="S",
                    help="for S seconds (default: until stop)")
    sub.add_parser("status", help="print the latest status once")
    wp = sub.add_parser("watch", help="print the status at ~2 Hz until Ctrl-C")
    wp.add_argument("--count", type=int, default=0, help="stop after N prints (0: never)")
    p.command_names = tuple(sub.choices)
    return p


def run(args: argparse.Namespace, transport: tp.Transport, out: TextIO | None = None,
        err: TextIO | None = None) -> int:
    """Execute parsed ``args`` over ``transport``; returns the exit code."""
    out = sys.stdout if out is None else out
    err = sys.stderr if err is None else err
    client = CtlClient(transport)
    no_daemon = (f"no answer from lddaemon within {args.timeout:g} s on {transport.url} "
                 "(is it running, on the same LCM URL / network namespace?)")

    if args.cmd == "status":
        status = client.wait_status(args.timeout)
        if status is None:
            print(no_daemon, file=err)
            return EXIT_TIMEOUT
        print(format_status(status), file=out)
        return EXIT_OK

    if args.cmd == "watch":
        return _watch(client, args, out)

    if args.cmd in ("set", "get") and args.name is None:
        return _list_parameters(client, args.timeout, out, err)

    command = COMMANDS[args.cmd]
    name = getattr(args, "name", "")
    value = getattr(args, "value", 0.0)
    walk = {}
    if command == Cmd.GOTO:
        walk = {"pose": (args.x, args.y, math.radians(args.yaw_deg))}
    elif command == Cmd.VELOCITY:
        if args.duration < 0:
            print("lddaemon ctl: --for must be >= 0", file=err)
            return EXIT_REFUSED
        walk = {"twist": (args.vx, args.vy, args.wz), "duration": args.duration}
    # Sent before anything is waited for (an e-stop must never wait on anything).
    seq = client.send(command, name, value, **walk)
    reply = client.wait_reply(seq, args.timeout)
    if reply is None:
        print(f"sent {args.cmd} (seq {seq}), but {no_daemon}", file=err)
        return EXIT_TIMEOUT
    print(format_reply(reply, command), file=out if reply.ok else err)
    return EXIT_OK if reply.ok else EXIT_REFUSED


def _list_parameters(client: CtlClient, timeout_s: float, out: TextIO, err: TextIO) -> int:
    """``ctl set`` / ``ctl get`` without a name: every parameter with its unit and bounds
    (lddaemon.daemon.parameters), and its value when the daemon answers."""
    rows, answered = [], True
    for p in PARAMETERS.values():
        reply = client.request(Cmd.GET_PARAM, p.name, timeout_s=timeout_s) if answered else None
        answered = reply is not None
        value = f"{reply.value:g}" if reply is not None and reply.ok else "-"
        rows.append((p.name, value, p.unit, p.interval, p.what))
    rows.insert(0, ("NAME", "VALUE", "UNIT", "BOUNDS", ""))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    for r in rows:
        print(("  ".join(c.ljust(w) for c, w in zip(r[:4], widths, strict=True)) + "  " + r[4]).rstrip(),
              file=out)
    print("set one with `lddaemon ctl set NAME VALUE`", file=out)
    if not answered:
        print(f"(no values: no answer from lddaemon within {timeout_s:g} s on {client.transport.url})",
              file=err)
        return EXIT_TIMEOUT
    return EXIT_OK


def _watch(client: CtlClient, args: argparse.Namespace, out: TextIO) -> int:
    printed = 0
    last_seen = time.monotonic()
    try:
        while args.count <= 0 or printed < args.count:
            next_print = time.monotonic() + WATCH_PERIOD_S
            while (remaining := next_print - time.monotonic()) > 0:
                client.transport.drain(remaining)
            status = client.status.take()
            if status is not None:
                last_seen = time.monotonic()
                print(format_status(status) + "\n", file=out, flush=True)
            else:
                print(f"(no status on {tp.CH_STATUS} for {time.monotonic() - last_seen:.1f} s)",
                      file=out, flush=True)
            printed += 1
    except KeyboardInterrupt:
        pass
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """``lddaemon ctl`` entry point; ``argv`` are the arguments after ``ctl``."""
    args = build_parser().parse_args(argv)
    try:
        transport = tp.Transport(args.url)
    except OSError as e:
        print(f"lddaemon ctl: {e}", file=sys.stderr)
        return EXIT_TIMEOUT
    try:
        code = run(args, transport)
        sys.stdout.flush()  # here, so that a closed pipe is seen below and not at exit
        return code
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # `ctl status | head -3`: the reader has what it wanted. Point stdout at /dev/null
        # so that the interpreter's last flush does not fail again (Python docs, "signal").
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    finally:
        transport.close()


if __name__ == "__main__":
    sys.exit(main())
