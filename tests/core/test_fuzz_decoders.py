"""Property-based fuzzing (hypothesis) of what the daemon and the robot decode and validate.

Every channel either process reads (LD_STATE, LD_MOCAP, LD_HEIGHTMAP, LD_OPERATOR into the
daemon; LD_COMMAND into the robot; SIM_PUSH, an operator's push, into the simulator): random
bytes, a right fingerprint before random bytes, truncations, bit flips, byte overwrites and
trailing bytes of real messages, NaN / inf in any float, absurd array sizes and unknown enum
codes. Properties:

* the transport never raises and accounts for every packet exactly once: accepted, or
  counted under one of ``transport.REASONS``;
* what it accepts is usable: every float finite, the validator's bounds hold, and the
  consumer's conversion (state_to_arrays, height_grid_from_message, the robot's
  command_from_msg and command_refusal) does not raise;
* a bit-flipped copy of a message already received is never accepted (every flip
  lands in the fingerprint, a count, a float the validators bound, or leaves a
  sequence field equal: ``transport.SEQUENCE_FIELDS``); not on SIM_PUSH, which has no
  stream rules (a push sent twice pushes twice: a simulator's test tool, not the robot's
  protocol) and whose accepted pushes are only bounded;
* decoding is cheap whatever the size fields claim (no allocation from a forged count).

The live form (both processes, the robot standing and walking, the same kinds of packet:
lddaemon.harness.fuzz): tests/test_fuzz.py and tools/fuzz.py.
"""

from __future__ import annotations

import math
import random
import struct
import time

import ldlcm
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from lddaemon.core import config as configlib
from lddaemon.core import protocol, transport
from lddaemon.core.robot import NUM_JOINTS, Q_MAX, Q_MIN
from lddaemon.harness import fuzz
from lddaemon.harness.rig import valid_message
from sim_robot.protocol import MAX_PUSH_IMPULSE_N_S, MAX_PUSH_S, command_from_msg, push_refusal
from sim_robot.sim_config import SimConfig

SERVO_RATE_HZ = configlib.load(SimConfig, "sim").servo_rate_hz  # the simulator's, for its push check
CHANNELS = {  # channel -> type, validator: exactly what each receiver subscribes with
    transport.CH_STATE: (ldlcm.robot_state_t, protocol.validate_robot_state),
    transport.CH_MOCAP: (ldlcm.mocap_t, protocol.validate_mocap),
    transport.CH_HEIGHTMAP: (ldlcm.heightmap_t, protocol.validate_heightmap),
    transport.CH_OPERATOR: (ldlcm.operator_command_t, protocol.validate_operator_command),
    transport.CH_COMMAND: (ldlcm.robot_command_t, protocol.validate_robot_command),
    transport.CH_SIM_PUSH: (ldlcm.sim_push_t, lambda m: push_refusal(m, SERVO_RATE_HZ)),
}
# The channels with stream rules (a repeat or an older copy is dropped): all but SIM_PUSH.
STREAMS = [ch for ch in CHANNELS if ch != transport.CH_SIM_PUSH]
# A real message of another type ("wrong_type"), for the channels the live fuzz does not cover
OTHER_CHANNEL = {**fuzz.OTHER_CHANNEL, transport.CH_SIM_PUSH: transport.CH_OPERATOR}
EXAMPLES = 300  # per property: ~1-3 s each here
# [s] one decode of any packet (the fastest of 3: the loaded machine's scheduling stalls are
# not the decoder's): a forged size must not make it allocate or loop (~0.1 ms normally)
DECODE_BUDGET_S = 0.02


def _decode_time(msg_type, data: bytes) -> float:
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        transport.decode(msg_type, data)
        best = min(best, time.perf_counter() - t0)
    return best


def _real(channel: str, seq: int = 7):
    """A message as its real sender fills it (seq and time stamp set)."""
    m = valid_message(channel, seq)
    if hasattr(m, "utime"):
        m.utime = 1_000_000 + 10_000 * seq
    if channel == transport.CH_MOCAP:
        m.frame_number = seq
    if channel == transport.CH_HEIGHTMAP:
        m.x0, m.y0 = -0.5, -0.5
    return m


@st.composite
def packets(draw, channel: str):
    """Bytes for ``channel``: a real message broken one way (lddaemon.harness.fuzz.KINDS, the
    live fuzz's own kinds), the randomness of the kind from a drawn seed."""
    real = _real(channel, draw(st.integers(1, 10**6))).encode()
    old = _real(channel, draw(st.integers(1, 10**6))).encode()
    other = _real(OTHER_CHANNEL[channel]).encode()
    kind = draw(st.sampled_from(fuzz.KINDS))
    return fuzz.mutate(kind, real, old, other, random.Random(draw(st.integers(0, 2**32 - 1))))


def _all_floats_finite(msg) -> bool:
    return transport.non_finite_field(msg) is None


def _use(channel: str, msg) -> None:
    """What the receiving process does with an accepted message, checked."""
    if channel == transport.CH_STATE:
        arr = protocol.state_to_arrays(msg)
        margin = protocol.Q_LIMIT_MARGIN
        assert (arr.q >= Q_MIN - margin).all() and (arr.q <= Q_MAX + margin).all()
    elif channel == transport.CH_HEIGHTMAP:
        assert msg.nx * msg.ny <= protocol.HEIGHTMAP_MAX_CELLS
        protocol.height_grid_from_message(msg)
    elif channel == transport.CH_OPERATOR:
        assert msg.command in protocol.OPERATOR_COMMANDS
    elif channel == transport.CH_SIM_PUSH:  # what the simulator applies: bounded
        assert 0.0 < msg.duration <= MAX_PUSH_S
        assert max(abs(j) for j in msg.impulse_W) <= MAX_PUSH_IMPULSE_N_S
    elif channel == transport.CH_COMMAND:
        cmd = command_from_msg(msg)  # the robot's own intake
        assert len(cmd.q_d) == NUM_JOINTS
        protocol.command_refusal(cmd)  # returns a reason or None, never raises


@pytest.fixture
def receiver():
    """One memq transport per test (liblcm's memq provider crashes with ~500 instances alive)."""
    tp = transport.Transport("memq://")
    yield tp
    tp.close()


@pytest.mark.parametrize("channel", list(CHANNELS))
def test_any_packet_is_accepted_safely_or_counted_once(channel, receiver):
    msg_type, validator = CHANNELS[channel]
    tp = receiver
    inbox = tp.subscribe(channel, msg_type, validator)

    @settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(data=packets(channel))
    def check(data):
        before = inbox.count + tp.rejected_total
        tp.publish_raw(channel, data)
        tp.drain()
        assert _decode_time(msg_type, data) < DECODE_BUDGET_S
        assert inbox.count + tp.rejected_total == before + 1
        if inbox.take() is not None:
            assert _all_floats_finite(inbox.msg)
            assert validator(inbox.msg) is None
            _use(channel, inbox.msg)

    check()
    assert set(tp.rejected) <= set(transport.REASONS)


@pytest.mark.parametrize("channel", STREAMS)
def test_a_bit_flipped_copy_of_a_received_message_is_never_accepted(channel, receiver):
    msg_type, validator = CHANNELS[channel]
    tp = receiver
    inbox = tp.subscribe(channel, msg_type, validator)
    original = _real(channel).encode()

    @settings(max_examples=EXAMPLES, deadline=None)
    @given(bit=st.integers(0, 8 * len(original) - 1))
    def check(bit):
        tp.publish_raw(channel, original)  # received (again: an exact repeat passes)
        tp.drain()
        n, rejected = inbox.count, tp.rejected_total
        assert inbox.take() is not None
        tp.publish_raw(channel, fuzz.flip(original, bit))
        tp.drain()
        assert inbox.count == n and tp.rejected_total == rejected + 1, (bit, dict(tp.rejected))

    check()


@given(nx=st.integers(-(2**31), 2**31 - 1), ny=st.integers(-(2**31), 2**31 - 1))
@settings(max_examples=EXAMPLES, deadline=None)
def test_forged_heightmap_sizes_are_cheap_to_drop(nx, ny):
    assume((nx, ny) != (2, 2))
    data = bytearray(_real(transport.CH_HEIGHTMAP).encode())
    # heightmap_t: fingerprint, utime, seq (int64), then nx, ny (int32)
    struct.pack_into(">ii", data, 8 + 16, nx, ny)
    msg, reason, _ = transport.decode(ldlcm.heightmap_t, bytes(data))
    assert _decode_time(ldlcm.heightmap_t, bytes(data)) < DECODE_BUDGET_S
    assert msg is None or protocol.validate_heightmap(msg) is not None
    assert msg is not None or reason in transport.REASONS


def test_heightmap_layout_assumed_above():
    m = _real(transport.CH_HEIGHTMAP)
    data = m.encode()
    assert struct.unpack_from(">ii", data, 8 + 16) == (m.nx, m.ny) == (2, 2)


@given(st.lists(st.integers(-3, 5), min_size=NUM_JOINTS, max_size=NUM_JOINTS),
       st.lists(st.integers(-3, 3), min_size=4, max_size=4))
@settings(max_examples=EXAMPLES, deadline=None)
def test_unknown_command_codes_are_dropped_or_refused(servo_types, leg_modes):
    m = _real(transport.CH_COMMAND)
    m.servo_type, m.leg_mode = servo_types, leg_modes
    msg, reason, _ = transport.decode(ldlcm.robot_command_t, m.encode())
    assert reason is None
    ok_codes = set(servo_types) <= set(protocol.SERVO_TYPES) and set(leg_modes) <= set(protocol.LEG_MODES)
    assert (protocol.validate_robot_command(msg) is None) == ok_codes
    if ok_codes and protocol.CARTESIAN in leg_modes:
        assert protocol.command_refusal(command_from_msg(msg)) is not None


def test_a_heightmap_of_two_billion_empty_rows_is_dropped_at_once():
    """Found by the property above: nx = 2**31 - 1, ny = 0 made the generated decoder loop
    appending empty rows for minutes (one packet stalled the daemon's loop and filled memory)."""
    data = bytearray(_real(transport.CH_HEIGHTMAP).encode())
    struct.pack_into(">ii", data, 8 + 16, 2**31 - 1, 0)
    msg, reason, detail = transport.decode(ldlcm.heightmap_t, bytes(data))
    assert msg is None and reason == transport.DECODE_ERROR, detail
    assert _decode_time(ldlcm.heightmap_t, bytes(data)) < DECODE_BUDGET_S
