"""lddaemon.core.transport: typed newest-wins subscriptions; malformed input is counted, never raised."""

from __future__ import annotations

import os
import struct
import subprocess
import sys
import threading
import time

import ldlcm
import pytest

from lddaemon.core import protocol, transport
from lddaemon.core.transport import (
    CH_COMMAND,
    CH_OPERATOR,
    CH_STATE,
    DECODE_ERROR,
    FINGERPRINT,
    HANDLER_ERROR,
    NON_FINITE,
    OUT_OF_RANGE,
    TRUNCATED,
    Transport,
    _stderr_while,
)

MEMQ = "memq://"


@pytest.fixture
def tr():
    t = Transport(MEMQ)
    yield t
    t.close()


def _state(seq: int) -> ldlcm.robot_state_t:
    return protocol.new_state(seq=seq, utime=1000 * seq)


def test_newest_message_wins_and_all_pending_are_drained(tr):
    inbox = tr.subscribe(CH_STATE, ldlcm.robot_state_t)
    for seq in range(1, 51):
        tr.publish(CH_STATE, _state(seq))
    assert tr.drain() == 50
    assert inbox.count == 50 and inbox.take().seq == 50
    assert inbox.take() is None  # not fresh any more
    assert tr.drain() == 0


def test_inbox_stamps_the_transport_clock():
    now = [5_000]
    t = Transport(MEMQ, clock_ns=lambda: now[0])
    inbox = t.subscribe(CH_STATE, ldlcm.robot_state_t)
    assert inbox.age_ns(0) is None
    t.publish(CH_STATE, _state(1))
    t.drain()
    assert inbox.recv_ns == 5_000 and inbox.age_ns(7_000) == 2_000


def test_on_message_sees_every_message_in_order(tr):
    got = []
    tr.subscribe(CH_OPERATOR, ldlcm.operator_command_t,
                 validator=protocol.validate_operator_command, on_message=got.append)
    for seq, code in enumerate([ldlcm.operator_command_t.START, 99, ldlcm.operator_command_t.STOP]):
        m = ldlcm.operator_command_t()
        m.seq, m.command = seq, code
        tr.publish(CH_OPERATOR, m)
    tr.drain()
    assert [m.seq for m in got] == [0, 2]
    assert tr.rejected == {OUT_OF_RANGE: 1}


def _malformed_packets() -> dict[str, bytes]:
    good = _state(1).encode()
    nan_state = _state(2)
    nan_state.q[3] = float("nan")
    inf_cmd_as_state = _state(3)
    inf_cmd_as_state.foot_force[2][1] = float("inf")
    bad_range = _state(4)
    bad_range.imu_quat = [0.0, 0.0, 0.0, 2.0]
    return {
        "empty": (b"", TRUNCATED),
        "short_fingerprint": (good[:5], TRUNCATED),
        "truncated": (good[:-1], TRUNCATED),
        "half": (good[: len(good) // 2], TRUNCATED),
        "other_type": (protocol.new_command().encode(), FINGERPRINT),
        "garbage": (b"\xde\xad\xbe\xef" * 50, FINGERPRINT),
        "trailing_bytes": (good + b"\x00", DECODE_ERROR),
        "nan": (nan_state.encode(), NON_FINITE),
        "inf_2d": (inf_cmd_as_state.encode(), NON_FINITE),
        "bad_quaternion": (bad_range.encode(), OUT_OF_RANGE),
    }


@pytest.mark.parametrize("case", list(_malformed_packets()))
def test_each_malformed_packet_is_counted_by_reason_and_dropped(tr, case):
    data, reason = _malformed_packets()[case]
    inbox = tr.subscribe(CH_STATE, ldlcm.robot_state_t, validator=protocol.validate_robot_state)
    tr.publish_raw(CH_STATE, data)
    tr.publish(CH_STATE, _state(9))  # a good one after it still gets through
    assert tr.drain() == 2
    assert tr.rejected == {reason: 1}
    assert tr.rejected_by_channel == {(CH_STATE, reason): 1}
    assert tr.rejected_total == 1
    assert tr.last_reject[CH_STATE].startswith(reason)
    assert inbox.count == 1 and inbox.msg.seq == 9


def test_malformed_variable_length_messages(tr):
    tr.subscribe("MOCAP", ldlcm.mocap_t, validator=protocol.validate_mocap)
    tr.subscribe("MAP", ldlcm.heightmap_t, validator=protocol.validate_heightmap)
    tr.subscribe("REPLY", ldlcm.param_reply_t)
    m = protocol.new_mocap(num_markers=2)
    good = m.encode()
    # num_markers is the int32 right after the fixed-size part, which ends
    # 8 bytes (num_markers, num_boards) before the end of an empty mocap_t.
    off = len(protocol.new_mocap().encode()) - 8
    assert good[off:off + 4] == struct.pack(">i", 2)
    neg = good[:off] + struct.pack(">i", -1) + good[off + 4:]
    huge = good[:off] + struct.pack(">i", 2**31 - 1) + good[off + 4:]
    tr.publish_raw("MOCAP", neg)
    tr.publish_raw("MOCAP", huge)
    hm = ldlcm.heightmap_t()
    hm.nx, hm.ny, hm.resolution, hm.height = 1, 2, 0.0, [[0.0, 0.0]]
    tr.publish("MAP", hm)  # resolution 0
    r = ldlcm.param_reply_t()
    r.name, r.message = "gains.kp", "refused"
    data = r.encode()
    tr.publish_raw("REPLY", data[:-4])  # cut inside the last string
    tr.publish_raw("REPLY", data[:-1] + b"X")  # string without its NUL terminator
    tr.drain()
    assert tr.rejected_by_channel == {("MOCAP", DECODE_ERROR): 1, ("MOCAP", TRUNCATED): 1,
                                      ("MAP", OUT_OF_RANGE): 1, ("REPLY", TRUNCATED): 1,
                                      ("REPLY", DECODE_ERROR): 1}


def test_raising_validator_and_callback_are_counted_not_raised(tr):
    def bad_validator(msg):
        raise RuntimeError("bug")

    def bad_callback(msg):
        raise KeyError("bug")

    a = tr.subscribe("A", ldlcm.robot_state_t, validator=bad_validator)
    b = tr.subscribe("B", ldlcm.robot_state_t, on_message=bad_callback)
    tr.publish("A", _state(1))
    tr.publish("B", _state(2))
    tr.drain()
    assert tr.rejected == {HANDLER_ERROR: 2}
    assert a.msg is None  # a validator that raises drops the message
    assert b.msg.seq == 2  # the message itself was valid


def test_drain_is_bounded(tr):
    tr.subscribe(CH_STATE, ldlcm.robot_state_t)
    for seq in range(10):
        tr.publish(CH_STATE, _state(seq))
    assert tr.drain(max_events=4) == 4
    assert tr.drain() == 6


def test_drain_within_stops_at_its_time_and_leaves_the_rest_queued(tr):
    # 200 messages whose handling costs 0.2 ms of CPU each (a backlog of broken packets is
    # cheap, not free): a wait with 10 ms left handles at most about 50 of them, the next
    # drain the rest. Bounds, not timings: under load it handles fewer, never all.
    def costly(_msg) -> None:
        t0 = time.thread_time_ns()
        while time.thread_time_ns() - t0 < 200_000:
            pass

    tr.subscribe(CH_STATE, ldlcm.robot_state_t, on_message=costly)
    for seq in range(200):
        tr.publish(CH_STATE, _state(seq))
    first = tr.drain_within(0.01)
    assert 1 <= first < 200
    assert tr.drain() == 200 - first
    assert tr.drain_within(0.0) == 0  # nothing pending: no wait, nothing handled


def test_a_failed_receive_ends_the_drain_counted_and_logged_once(tr, caplog):
    """lcm_handle_timeout() returns -1 (OSError) when a signal interrupts it or its socket
    fails: the drain returns what it handled, it never raises into the control loop."""
    inbox = tr.subscribe(CH_STATE, ldlcm.robot_state_t)
    tr.publish(CH_STATE, _state(1))
    real, calls = tr.lc, []

    class Failing:
        def handle_timeout(self, ms):
            calls.append(ms)
            if len(calls) == 2:
                raise OSError("lcm_handle_timeout() returned -1")
            return real.handle_timeout(ms)

        def __getattr__(self, name):  # publish, fileno: the real instance's
            return getattr(real, name)

    tr.lc = Failing()
    try:
        assert tr.drain() == 1 and inbox.msg.seq == 1
        assert tr.receive_errors == 1
        calls.clear()
        tr.publish(CH_STATE, _state(2))
        assert tr.drain() == 1 and inbox.msg.seq == 2 and tr.receive_errors == 2
    finally:
        tr.lc = real
    assert sum("LCM receive failed" in r.message for r in caplog.records) == 1


def test_drain_waits_up_to_the_timeout(tr):
    inbox = tr.subscribe(CH_STATE, ldlcm.robot_state_t)
    t0 = time.monotonic()
    assert tr.drain(0.05) == 0
    assert time.monotonic() - t0 >= 0.04
    assert not tr.wait_for(inbox, 0.02)


def test_unopenable_url_fails_loudly_at_start_up():
    with pytest.raises(OSError, match="cannot open LCM at 'nosuch://'"):
        Transport("nosuch://")


def test_non_finite_field_names_the_field():
    cmd = protocol.new_command()
    assert transport.non_finite_field(cmd) is None
    cmd.force_gain[3][2][1] = float("-inf")
    assert transport.non_finite_field(cmd) == "force_gain"
    cmd = protocol.new_command()
    cmd.k = [1e308] * 12  # finite values whose sum overflows are still finite
    assert transport.non_finite_field(cmd) is None
    assert transport.decode(ldlcm.robot_command_t, cmd.encode())[1] is None


# A robot-side process for the udpm test: 100 states 1 ms apart (10x the robot's
# rate; an unpaced burst overflows the kernel's socket buffer, which also drops
# the newest packets, before LCM ever sees them).
BURST = """
import sys, time
from lddaemon.core import protocol
from lddaemon.core.transport import Transport, CH_STATE
tr = Transport(sys.argv[1])
time.sleep(0.3)
for seq in range(1, 101):
    tr.publish(CH_STATE, protocol.new_state(seq=seq))
    time.sleep(0.001)
"""


def test_udpm_two_processes_newest_wins():
    if os.environ.get("LDD_NETNS") != "1":
        pytest.fail("sends udpm multicast: run inside tools/netns (`make test` does)")
    url = transport.udpm_url(7711)
    tr = Transport(url)
    inbox = tr.subscribe(CH_STATE, ldlcm.robot_state_t, validator=protocol.validate_robot_state)
    proc = subprocess.run([sys.executable, "-c", BURST, url], timeout=20)
    assert proc.returncode == 0
    time.sleep(0.1)  # all 100 wait in LCM's queue; one drain must take them all
    tr.drain(1.0)
    assert inbox.msg is not None and inbox.msg.seq == 100
    assert tr.rejected_total == 0
    assert inbox.count == 100  # nothing dropped below QUEUE_CAPACITY


def test_command_channel_constant_matches_the_lcm_comment():
    # The .lcm header names the channel; the constant is its single definition in code.
    from lddaemon.core.robot import REPO_ROOT

    text = (REPO_ROOT / "lcmtypes" / "robot_command_t.lcm").read_text()
    assert f"channel {CH_COMMAND}" in text


def test_a_guard_refusal_is_counted_and_never_replaces_the_newest_message(tr):
    """A stream rule (protocol.StreamGuard) runs as each message arrives: a replay published
    after a real message is counted as STREAM and the inbox keeps the real one."""
    guard = protocol.StreamGuard(relock_after=10)
    inbox = tr.subscribe(CH_STATE, ldlcm.robot_state_t,
                         guard=lambda m: guard.admit(m.boot_id, m.seq, m.utime))
    for seq in (1, 2, 3):
        tr.publish(CH_STATE, protocol.new_state(seq=seq, utime=10_000 * seq))
    tr.publish(CH_STATE, protocol.new_state(seq=1, utime=10_000))  # a replay, last in the drain
    tr.drain()
    assert inbox.take().seq == 3
    assert tr.rejected == {transport.STREAM: 1} and guard.dropped[protocol.OLD] == 1


def test_a_rate_budget_drops_a_flood_before_decoding():
    """max_rate_hz: a bucket of one second's worth, refilled at the rate; beyond it FLOOD."""
    now = [0]
    tr = Transport("memq://", clock_ns=lambda: now[0])
    try:
        inbox = tr.subscribe(CH_STATE, ldlcm.robot_state_t, max_rate_hz=5.0)
        for seq in range(1, 9):
            tr.publish(CH_STATE, protocol.new_state(seq=seq, utime=seq))
        tr.drain()
        assert inbox.count == 5 and tr.rejected == {transport.FLOOD: 3}
        now[0] += 400_000_000  # 0.4 s: two tokens
        for seq in range(9, 13):
            tr.publish(CH_STATE, protocol.new_state(seq=seq, utime=seq))
        tr.drain()
        assert inbox.count == 7 and tr.rejected[transport.FLOOD] == 5
    finally:
        tr.close()


def test_captures_of_fd2_from_several_threads_do_not_hang_and_restore_it():
    """Threads opening LCM at once (the harness's simulator and daemon threads) each capture
    fd 2: each gets its own text, none waits forever, and fd 2 is stderr again after
    (interleaved, the old capture hung about 1 pair in 3 and left fd 2 on a pipe)."""
    before = os.fstat(2)
    texts, errors = {}, []

    def capture(k: int) -> None:
        for _ in range(5):
            def say():
                os.write(2, f"thread {k}\n".encode())
                time.sleep(0.002)  # long enough for the others to start theirs
                return k
            result, error, text = _stderr_while(say)
            if error is not None or result != k:
                errors.append((k, result, error))
            texts.setdefault(k, []).append(text)

    threads = [threading.Thread(target=capture, args=(k,), daemon=True) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10.0)  # [s] 30 captures of ~2 ms each: 10 s only if one hangs
    assert not any(t.is_alive() for t in threads), "a capture hung"
    assert not errors
    assert all(ts == [f"thread {k}\n"] * 5 for k, ts in texts.items()), texts
    after = os.fstat(2)
    assert (after.st_dev, after.st_ino) == (before.st_dev, before.st_ino)  # stderr again


def test_a_capture_of_fd2_does_not_wait_for_a_child_that_inherited_it():
    """A child process started during a capture (by another thread: the planner process)
    holds the pipe as its stderr for as long as it lives: the capture still returns at
    once with what was written (it read to the pipe's end and waited for the child)."""
    def start_child():
        os.write(2, b"advice\n")
        return subprocess.Popen([sys.executable, "-c", "import time; time.sleep(5)"])

    t0 = time.monotonic()
    child, error, text = _stderr_while(start_child)
    took = time.monotonic() - t0
    child.kill()
    child.wait()
    assert error is None and text == "advice\n"
    assert took < 2.0, took  # [s] the child lives 5 s; starting it takes well under 2
