"""lddaemon ctl against a tiny in-test daemon stand-in (memq:// and udpm://)."""

from __future__ import annotations

import argparse
import io
import math
import threading
import time

import ldlcm
import pytest

from lddaemon.core import transport as tp
from lddaemon.daemon import ctl
from lddaemon.daemon.parameters import PARAMETERS

Cmd = ldlcm.operator_command_t
TIMEOUT_S = 0.3  # no-daemon cases wait this long; replies over memq come in well under 1 ms


def status_msg(tick: int = 42) -> ldlcm.daemon_status_t:
    s = ldlcm.daemon_status_t()
    s.utime, s.seq, s.tick = 1_000_000 + tick, tick, tick
    s.mode, s.mode_name, s.controller = s.WALKING, "WALKING", "LG-F/ID"
    s.faults, s.fault_names = s.STALE_MOCAP | s.DEADLINE, "STALE_MOCAP,DEADLINE"
    s.period_ms, s.lateness_ms, s.compute_ms, s.compute_p99_ms = 10.01, 0.12, 1.5, 2.25
    s.deadline_misses, s.skipped_ticks, s.rejected_messages = 3, 4, 5
    s.state_age_ms, s.phase, s.swing_leg, s.step_progress = 2.5, "swing_HL", 2, 0.4
    s.speed, s.distance = 0.1, 1.234
    return s


class Responder:
    """Answers every command like the daemon (with a status after each): set/get/controller
    at once, start/stop/stand/reset/estop with ``tick_answers[command]`` (ok, message).

    Parameter "gains.kp" exists (settable), anything else is refused; SET_SPEED is checked
    against the real bounds (lddaemon.daemon.parameters).
    """

    def __init__(self, transport: tp.Transport, wrong_seq_first: bool = False) -> None:
        self.transport = transport
        self.commands: list[Cmd] = []
        self.params = {"gains.kp": 12.0}
        self.wrong_seq_first = wrong_seq_first
        self.tick = 0
        self.replies = 0
        self.tick_answers = {c: (True, "done") for c in ctl.TICK_COMMANDS}
        transport.subscribe(tp.CH_OPERATOR, Cmd, on_message=self.on_command)

    def on_command(self, cmd: Cmd) -> None:
        self.commands.append(cmd)
        if cmd.command in ctl.REPLY_COMMANDS:
            if self.wrong_seq_first:  # another client's reply must be ignored
                other = self.reply(cmd.seq - 1, False, "x", "not yours")
                self.transport.publish(tp.CH_PARAM_REPLY, other)
            self.transport.publish(tp.CH_PARAM_REPLY, self.answer(cmd))
        self.publish_status()

    def answer(self, cmd: Cmd) -> ldlcm.param_reply_t:
        if cmd.command in ctl.TICK_COMMANDS:
            ok, message = self.tick_answers[cmd.command]
            return self.reply(cmd.seq, ok, ctl.COMMAND_NAMES[cmd.command], message)
        if cmd.command == Cmd.SET_SPEED:
            try:
                PARAMETERS["speed"].check(cmd.value)
            except ValueError as e:
                return self.reply(cmd.seq, False, "speed", str(e), 0.08)
            return self.reply(cmd.seq, True, "speed", "m/s", cmd.value)
        if cmd.command in (Cmd.GOTO, Cmd.VELOCITY):
            return self.reply(cmd.seq, True, "", "walking there")
        if cmd.command == Cmd.SET_CONTROLLER:
            ok = cmd.name == "LG-F/ID"
            return self.reply(cmd.seq, ok, cmd.name, "switched" if ok else "unknown controller")
        if cmd.name not in self.params:
            return self.reply(cmd.seq, False, cmd.name, "no such parameter")
        if cmd.command == Cmd.SET_PARAM:
            self.params[cmd.name] = cmd.value
        return self.reply(cmd.seq, True, cmd.name, "", self.params[cmd.name])

    def reply(self, seq, ok, name, message, value=0.0) -> ldlcm.param_reply_t:
        self.replies += 1
        r = ldlcm.param_reply_t()
        r.utime, r.seq, r.request_seq = 0, self.replies, seq
        r.ok, r.name, r.value, r.message = int(ok), name, value, message
        return r

    def publish_status(self) -> None:
        self.tick += 1
        self.transport.publish(tp.CH_STATUS, status_msg(self.tick))


def run_ctl(argv: list[str], transport: tp.Transport) -> tuple[int, str, str]:
    args = ctl.build_parser().parse_args(["--timeout", str(TIMEOUT_S), *argv])
    out, err = io.StringIO(), io.StringIO()
    code = ctl.run(args, transport, out=out, err=err)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture
def memq():
    t = tp.Transport("memq://")
    yield t
    t.close()


def test_set_and_get_parameter(memq):
    daemon = Responder(memq)
    assert run_ctl(["set", "gains.kp", "15.5"], memq) == (0, "ok: gains.kp = 15.5\n", "")
    code, out, _ = run_ctl(["get", "gains.kp"], memq)
    assert (code, out) == (0, "ok: gains.kp = 15.5\n")
    set_cmd, get_cmd = daemon.commands
    assert (set_cmd.command, set_cmd.name, set_cmd.value) == (Cmd.SET_PARAM, "gains.kp", 15.5)
    assert get_cmd.command == Cmd.GET_PARAM and get_cmd.seq > set_cmd.seq > 0


def test_refusal_exits_1(memq):
    Responder(memq)
    code, out, err = run_ctl(["get", "gains.nope"], memq)
    assert (code, out) == (1, "") and err == "refused: gains.nope (no such parameter)\n"
    code, _, err = run_ctl(["controller", "XX"], memq)
    assert code == 1 and "unknown controller" in err
    assert run_ctl(["controller", "LG-F/ID"], memq)[:2] == (0, "ok: LG-F/ID (switched)\n")


def test_goto_and_velocity_carry_their_pose_twist_and_duration(memq):
    daemon = Responder(memq)
    assert run_ctl(["goto", "1", "-0.5", "90"], memq)[:2] == (0, "ok: walking there\n")
    assert run_ctl(["velocity", "0.06", "0", "0.1", "--for", "20"], memq)[0] == 0
    assert run_ctl(["velocity", "0.05", "0.01", "0"], memq)[0] == 0
    goto, vel, until_stop = daemon.commands
    assert goto.command == Cmd.GOTO and list(goto.pose) == pytest.approx([1.0, -0.5, math.pi / 2])
    assert vel.command == Cmd.VELOCITY and list(vel.twist) == pytest.approx([0.06, 0.0, 0.1])
    assert vel.duration == 20.0 and until_stop.duration == 0.0
    assert run_ctl(["velocity", "0.05", "0", "0", "--for", "-1"], memq)[0] == ctl.EXIT_REFUSED


def test_reply_must_echo_our_seq(memq):
    Responder(memq, wrong_seq_first=True)
    assert run_ctl(["set", "gains.kp", "1"], memq)[:2] == (0, "ok: gains.kp = 1\n")


def test_no_daemon_exits_2(memq):
    seen = []
    memq.subscribe(tp.CH_OPERATOR, Cmd, on_message=seen.append)
    t0 = time.monotonic()
    code, out, err = run_ctl(["get", "gains.kp"], memq)
    assert code == 2 and out == "" and "no answer from lddaemon" in err
    assert TIMEOUT_S <= time.monotonic() - t0 < TIMEOUT_S + 0.5
    code, _, err = run_ctl(["estop"], memq)
    assert code == 2 and "sent estop" in err  # sent anyway: an e-stop never waits
    assert run_ctl(["status"], memq)[0] == 2
    memq.drain()
    assert [c.command for c in seen] == [Cmd.GET_PARAM, Cmd.ESTOP]


@pytest.mark.parametrize("argv,command", [
    (["start"], Cmd.START), (["stop"], Cmd.STOP), (["estop"], Cmd.ESTOP),
    (["stand"], Cmd.STAND), (["reset"], Cmd.RESET),
])
def test_tick_commands_print_the_daemons_answer(memq, argv, command):
    daemon = Responder(memq)
    daemon.tick_answers[command] = (True, "walking (BALANCING -> WALKING)")
    assert run_ctl(argv, memq) == (0, f"ok: {argv[0]}: walking (BALANCING -> WALKING)\n", "")
    daemon.tick_answers[command] = (False, "SAFE (ESTOP): not acted on")
    assert run_ctl(argv, memq) == (1, "", f"refused: {argv[0]}: SAFE (ESTOP): not acted on\n")
    cmd = daemon.commands[0]
    assert (cmd.command, cmd.value, cmd.name) == (command, 0.0, "")
    assert cmd.utime > 0


def test_speed_out_of_bounds_is_refused_with_the_reason(memq):
    daemon = Responder(memq)
    assert run_ctl(["speed", "0.12"], memq) == (0, "ok: speed = 0.12 (m/s)\n", "")
    assert run_ctl(["speed", "0.5"], memq) == (
        1, "", "refused: speed (speed must be in (0, 0.3] m/s, got 0.5)\n")
    assert [c.command for c in daemon.commands] == [Cmd.SET_SPEED] * 2


@pytest.mark.parametrize("verb", ["set", "get"])
def test_set_and_get_without_a_name_list_the_parameters(memq, verb):
    daemon = Responder(memq)
    daemon.params.update(speed=0.08, walk_distance=1.0, k_F=0.1)
    code, out, err = run_ctl([verb], memq)
    assert (code, err) == (0, "")
    lines = out.splitlines()
    assert lines[0].split() == ["NAME", "VALUE", "UNIT", "BOUNDS"]
    assert lines[1].split()[:5] == ["speed", "0.08", "m/s", "(0,", "0.3]"]
    assert lines[2].split()[:5] == ["walk_distance", "1", "m", "[0,", "50]"]
    assert lines[3].split()[:5] == ["k_F", "0.1", "1", "[0,", "5]"]
    assert lines[-1] == "set one with `lddaemon ctl set NAME VALUE`"


def test_parameter_list_without_a_daemon_still_shows_units_and_bounds(memq):
    code, out, err = run_ctl(["get"], memq)
    assert code == ctl.EXIT_TIMEOUT and "no values: no answer from lddaemon" in err
    assert out.splitlines()[1].split()[:5] == ["speed", "-", "m/s", "(0,", "0.3]"]


def test_format_status_shows_the_fields():
    text = ctl.format_status(status_msg())
    for piece in ("tick 42", "WALKING (3)", "LG-F/ID", "0x0084 STALE_MOCAP,DEADLINE",
                  "period 10.01 ms", "p99 2.25", "misses 3", "skipped 4", "rejected 5",
                  "phase swing_HL leg 2 0.40", "speed 0.100 m/s", "distance 1.234 m"):
        assert piece in text, piece


def test_parser_rejects_bad_input():
    p = ctl.build_parser()
    for bad in ([], ["fly"], ["speed", "fast"], ["set", "x"], ["get", "a", "b"]):
        with pytest.raises(SystemExit):
            p.parse_args(bad)
    assert p.parse_args(["set", "a.b", "-1.5"]).value == -1.5


# --- over UDP multicast, the way `lddaemon ctl` reaches a real daemon ---------


@pytest.fixture
def udpm_daemon():
    """A stand-in daemon in a thread on its own udpm LCM instance, publishing status at 100 Hz."""
    try:
        t = tp.Transport(tp.DEFAULT_URL)
    except OSError as e:
        pytest.skip(f"udpm unavailable (run under tools/netns): {e}")
    daemon = Responder(t)
    stop = threading.Event()

    def loop() -> None:
        next_status = time.monotonic()
        while not stop.is_set():
            t.drain(0.005)
            if time.monotonic() >= next_status:
                daemon.publish_status()
                next_status += 0.01

    th = threading.Thread(target=loop, daemon=True)
    th.start()
    yield daemon
    stop.set()
    th.join(2)
    t.close()


def test_main_over_udpm(udpm_daemon, capsys):
    url = ["--url", tp.DEFAULT_URL]
    assert ctl.main([*url, "set", "gains.kp", "7"]) == 0
    assert ctl.main([*url, "get", "gains.kp"]) == 0
    assert ctl.main([*url, "get", "nope"]) == 1
    assert ctl.main([*url, "status"]) == 0
    out = capsys.readouterr().out
    assert "ok: gains.kp = 7" in out and "mode        WALKING (3)" in out


def test_watch_prints_at_2hz(udpm_daemon, capsys):
    t0 = time.monotonic()
    assert ctl.main(["--url", tp.DEFAULT_URL, "watch", "--count", "2"]) == 0
    elapsed = time.monotonic() - t0
    out = capsys.readouterr().out
    assert out.count("mode        WALKING") == 2
    assert 0.9 < elapsed < 2.0


def test_watch_without_daemon_keeps_going(memq):
    args = argparse.Namespace(timeout=TIMEOUT_S, cmd="watch", count=1)
    out = io.StringIO()
    assert ctl.run(args, memq, out=out) == 0
    assert "no status on LD_STATUS" in out.getvalue()
