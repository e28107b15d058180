"""LCM transport: the only code in the project that touches LCM.

Typed subscriptions keep the newest valid message per channel. Each control
tick calls :meth:`Transport.drain`, which handles everything pending: LCM's
own per-subscription receive queue drops *new* messages when it is full, so
it must be emptied every tick. Nothing a peer sends can raise into the
caller: a message that is shorter than its type needs, carries another
type's fingerprint, does not decode, holds a non-finite number, that a
subscriber's validator refuses, or that contradicts a recent message (the
same ``seq`` or time stamp with other content: a corrupted or forged copy, see
:data:`SEQUENCE_FIELDS`), is counted by reason in :attr:`Transport.rejected`
and dropped.

URLs: ``udpm://239.255.76.67:7667?ttl=0`` between processes (inside the
project's network namespace, see tools/netns and docs/lcm.md), ``memq://``
inside one process (tests).

Freshness caveat: after a stall longer than ``QUEUE_CAPACITY`` messages of a
channel, LCM has kept the *oldest* ones; the first drain then ends on a
message older than the newest sent. The next drain is fresh again. Judge a
sample's age by its own ``seq``/``utime`` as well as by ``Inbox.recv_ns``.
"""

from __future__ import annotations

import logging
import math
import operator
import os
import select
import struct
import sys
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from io import BytesIO
from itertools import chain
from typing import Any, Generic, NamedTuple, TypeVar
from urllib.parse import urlsplit, urlunsplit

import lcm

log = logging.getLogger(__name__)

M = TypeVar("M")

# The one LCM URL of the system (there is no other copy, in config/ or elsewhere): the daemon,
# sim-robot, `lddaemon ctl`, lddaemon-telemetry and the harness default to it; each program's
# --url overrides it (ttl=0: multicast never leaves the host; see docs/lcm.md).
DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=0"


def udpm_url(port: int) -> str:
    """:data:`DEFAULT_URL` on another UDP ``port``: tests, benchmarks and campaigns give each
    run a port of its own so that concurrent runs never hear each other."""
    parts = urlsplit(DEFAULT_URL)
    return urlunsplit(parts._replace(netloc=f"{parts.hostname}:{port}"))

# Channels of the robot protocol (lcmtypes/*.lcm).
CH_COMMAND = "LD_COMMAND"  # robot_command_t, host -> robot
CH_STATE = "LD_STATE"  # robot_state_t, robot -> host
CH_MOCAP = "LD_MOCAP"  # mocap_t, motion capture -> host
CH_HEIGHTMAP = "LD_HEIGHTMAP"  # heightmap_t, perceived terrain -> host
CH_OPERATOR = "LD_OPERATOR"  # operator_command_t, operator -> daemon
CH_STATUS = "LD_STATUS"  # daemon_status_t, daemon -> anyone
CH_PARAM_REPLY = "LD_PARAM_REPLY"  # param_reply_t, daemon -> operator
CH_SIM_TRUTH = "SIM_TRUTH"  # sim_truth_t, simulator -> tests/telemetry only
# heightmap_t, simulator -> telemetry only: the terrain as it is, perceived or not (LD_HEIGHTMAP's
# grid and rate); the dashboards draw what the daemon was not shown.
CH_SIM_TERRAIN = "SIM_TERRAIN"
# sim_push_t, operator (tools/push.py) -> simulator only: push the simulated trunk now.
CH_SIM_PUSH = "SIM_PUSH"

# Reasons a message is dropped (keys of Transport.rejected).
TRUNCATED = "truncated"  # packet shorter than the type needs
FINGERPRINT = "fingerprint"  # another type's (or a stale definition's) fingerprint
DECODE_ERROR = "decode_error"  # garbage: negative count, trailing bytes, bad string
NON_FINITE = "non_finite"  # NaN or inf in a float field
OUT_OF_RANGE = "out_of_range"  # the subscription's validator refused a value
HANDLER_ERROR = "handler_error"  # a validator or on_message callback raised (a bug on our side)
INCONSISTENT = "inconsistent"  # the seq / time stamp of a recent message, other content
STREAM = "stream"  # the subscriber's stream rule refused it (a replay, another source: protocol.StreamGuard)
FLOOD = "flood"  # beyond the subscription's rate budget: dropped before decoding
REASONS = (TRUNCATED, FINGERPRINT, DECODE_ERROR, NON_FINITE, OUT_OF_RANGE, HANDLER_ERROR, INCONSISTENT,
           STREAM, FLOOD)

# Fields that name one message of a sender (type name -> fields): a legitimate sender never
# sends two *different* messages with the same value of any of them, so a message that
# repeats a recent value with other content is a corrupted (bit-flipped) or forged copy and
# is dropped as INCONSISTENT. An exact copy passes (the receiver judges repeats: lockstep
# resends, reordered states). A single bit flip changes at most one of two fields, so every
# flipped copy of a recent message is caught; a copy of an older one, or a message never
# seen, is the receiver's to judge (docs/lcm.md). Values <= 0 are not keys (unset fields).
SEQUENCE_FIELDS: dict[str, tuple[str, ...]] = {
    "robot_state_t": ("seq", "utime"),
    "robot_command_t": ("seq", "utime"),
    "mocap_t": ("seq", "frame_number"),
    "heightmap_t": ("seq", "utime"),
    "operator_command_t": ("seq", "utime"),
}
# Recent values remembered per field [messages]: 1.28 s at 100 Hz, beyond the daemon's
# 0.5 s reorder window (older copies are judged there as replays or a restarted robot).
RECENT_KEYS = 128

# Per-subscription LCM queue [messages]. Large so that a stall of a few
# seconds at 100 Hz loses nothing (see the freshness caveat above).
QUEUE_CAPACITY = 1000
# Upper bound of events one drain handles, so a flooding peer cannot keep the
# control loop inside drain forever.
MAX_EVENTS_PER_DRAIN = 10_000

Validator = Callable[[Any], str | None]


# Empty reads one decode may make: a variable array of N empty rows (heightmap_t with
# ny = 0) is N reads of 0 bytes, which no packet bounds; nx = 2**31 - 1 would loop for
# minutes and fill the memory. Far above any real message's count (a 4-row board list).
MAX_EMPTY_READS = 1024


class _Truncated(Exception):
    pass


class _Absurd(Exception):
    pass


class _StrictReader(BytesIO):
    """BytesIO whose ``read(n)`` fails on a short or negative read, or on too many empty ones.

    The generated decoders read strings with ``buf.read(len)`` and never check
    the length they got; this makes truncation inside a string detectable. They
    also loop over a count from the packet, reading 0 bytes per row when the
    inner size is 0: :data:`MAX_EMPTY_READS` bounds that loop.
    """

    empty_reads = 0

    def read(self, n: int | None = -1) -> bytes:  # type: ignore[override]
        if n is None or n < 0:
            raise ValueError("negative length")
        if n == 0:
            self.empty_reads += 1
            if self.empty_reads > MAX_EMPTY_READS:
                raise _Absurd
            return b""
        data = super().read(n)
        if len(data) != n:
            raise _Truncated
        return data


def _sum(value: Any, depth: int) -> float:
    """Sum of the floats in ``value`` (a float or ``depth`` levels of sequences).

    The sum of finite floats is finite unless it overflows, and one NaN or
    inf makes it NaN or inf: a finite sum proves every element finite at
    C speed. A non-finite sum is then resolved element by element.
    """
    if depth == 0:
        return value
    if depth == 1:
        return sum(value)
    if depth == 2:
        return sum(map(sum, value))
    if depth == 3:
        return sum(map(sum, chain.from_iterable(value)))
    return sum(_sum(v, depth - 1) for v in value)


def _finite(value: Any, depth: int) -> bool:
    """True if every float in ``value`` (a float or ``depth`` levels of sequences) is finite."""
    if math.isfinite(_sum(value, depth)):
        return True
    if depth == 0:
        return False
    return all(_finite(v, depth - 1) for v in value)


@dataclass(frozen=True)
class _TypeInfo:
    """What the transport needs to know about a generated LCM type."""

    fingerprint: bytes
    float_fields: tuple[tuple[str, int], ...]  # (field name, array depth)
    count_fields: tuple[str, ...]  # fields giving variable array lengths
    has_strings: bool
    float_values: Callable[[Any], tuple]  # msg -> tuple of its float fields' values
    float_depths: tuple[int, ...]

    @classmethod
    def of(cls, msg_type: type) -> _TypeInfo:
        floats, counts = [], []
        for name, typename, dims in zip(msg_type.__slots__, msg_type.__typenames__,
                                        msg_type.__dimensions__, strict=True):
            if typename in ("double", "float"):
                floats.append((name, 0 if dims is None else len(dims)))
            for d in dims or ():
                if isinstance(d, str) and d not in counts:
                    counts.append(d)
        names = [n for n, _ in floats]
        getter = operator.attrgetter(*names) if names else (lambda _msg: ())
        values = getter if len(names) != 1 else (lambda msg: (getter(msg),))
        return cls(msg_type._get_packed_fingerprint(), tuple(floats), tuple(counts),
                   "string" in msg_type.__typenames__, values, tuple(d for _, d in floats))


_TYPE_INFO: dict[type, _TypeInfo] = {}


def _type_info(msg_type: type) -> _TypeInfo:
    info = _TYPE_INFO.get(msg_type)
    if info is None:
        info = _TYPE_INFO[msg_type] = _TypeInfo.of(msg_type)
    return info


def non_finite_field(msg: Any) -> str | None:
    """Name of the first float field of ``msg`` holding NaN or inf, else None."""
    for name, depth in _type_info(type(msg)).float_fields:
        if not _finite(getattr(msg, name), depth):
            return name
    return None


def decode(msg_type: type[M], data: bytes) -> tuple[M | None, str | None, str]:
    """Decode ``data`` as ``msg_type`` without raising.

    Returns ``(msg, None, "")`` or ``(None, reason, detail)`` with ``reason``
    one of TRUNCATED, FINGERPRINT, DECODE_ERROR, NON_FINITE and ``detail`` a
    short human-readable explanation.
    """
    info = _type_info(msg_type)
    if len(data) < 8:
        return None, TRUNCATED, f"{len(data)} bytes, no fingerprint"
    if data[:8] != info.fingerprint:
        return None, FINGERPRINT, f"fingerprint {data[:8].hex()} != {info.fingerprint.hex()}"
    buf = _StrictReader(data) if info.has_strings or info.count_fields else BytesIO(data)
    buf.seek(8)
    try:
        msg = msg_type._decode_one(buf)
    except _Truncated:
        return None, TRUNCATED, f"{len(data)} bytes"
    except _Absurd:
        return None, DECODE_ERROR, f"more than {MAX_EMPTY_READS} empty array rows (a forged count)"
    except struct.error as e:
        # "unpack requires a buffer of N bytes": ran off the end; anything else
        # (e.g. a negative count in a format) is garbage.
        if "requires a buffer" in str(e):
            return None, TRUNCATED, f"{len(data)} bytes"
        return None, DECODE_ERROR, str(e)
    except (ValueError, TypeError, OverflowError, MemoryError) as e:
        return None, DECODE_ERROR, f"{type(e).__name__}: {e}"
    if buf.tell() != len(data):
        return None, DECODE_ERROR, f"{len(data) - buf.tell()} trailing bytes"
    for name in info.count_fields:
        if getattr(msg, name) < 0:
            return None, DECODE_ERROR, f"{name} = {getattr(msg, name)} < 0"
    if info.has_strings and msg.encode() != data:
        # A string without its NUL terminator or not valid UTF-8 (the generated
        # decoder silently drops the last byte / substitutes U+FFFD).
        return None, DECODE_ERROR, "malformed string"
    # One sum over all float fields (see _sum); only a non-finite total is
    # resolved field by field.
    if not math.isfinite(sum(map(_sum, info.float_values(msg), info.float_depths))):
        name = non_finite_field(msg)
        if name is not None:
            return None, NON_FINITE, name
    return msg, None, ""


@dataclass
class Inbox(Generic[M]):
    """Newest valid message of one channel.

    ``msg`` is the newest accepted message (None before the first),
    ``recv_ns`` the time it was received on the transport's clock [ns],
    ``count`` the number accepted, ``fresh`` True when a message arrived
    since the last :meth:`take`.
    """

    channel: str
    msg_type: type
    validator: Validator | None = None
    msg: M | None = None
    recv_ns: int = 0
    count: int = 0
    fresh: bool = False

    def take(self) -> M | None:
        """The newest message if one arrived since the last take, else None."""
        if not self.fresh:
            return None
        self.fresh = False
        return self.msg

    def age_ns(self, now_ns: int) -> int | None:
        """``now_ns - recv_ns`` [ns], None before the first message."""
        return None if self.msg is None else now_ns - self.recv_ns


class _Recent:
    """The content digests of the last RECENT_KEYS messages by the value of each sequence field."""

    __slots__ = ("fields", "seen", "order")

    def __init__(self, fields: tuple[str, ...]):
        self.fields = fields
        self.seen: list[dict[int, int]] = [{} for _ in fields]
        self.order: list[deque[int]] = [deque() for _ in fields]

    def conflict(self, msg: Any, digest: int) -> str | None:
        """The field whose value a recent message had with other content, else None (and
        the message is remembered)."""
        values = [getattr(msg, f) for f in self.fields]
        for f, v, seen in zip(self.fields, values, self.seen, strict=True):
            if v > 0 and seen.get(v, digest) != digest:
                return f"{f} = {v}"
        for v, seen, order in zip(values, self.seen, self.order, strict=True):
            if v > 0 and v not in seen:
                seen[v] = digest
                order.append(v)
                if len(order) > RECENT_KEYS:
                    del seen[order.popleft()]
        return None


@dataclass
class _Subscription:
    inbox: Inbox
    on_message: Callable[[Any], None] | None
    lcm_sub: Any = field(default=None, repr=False)
    recent: _Recent | None = None
    guard: Validator | None = None
    max_rate_hz: float | None = None  # token bucket: rate and capacity (1 s of it)
    tokens: float = 0.0
    tokens_ns: int = 0


class TransportOpenError(OSError):
    """LCM could not be opened at a URL (at start-up: no multicast route, a bad URL).

    Its text is one line that says what to do; the programs print it instead of a
    traceback (``lddaemon``, ``sim-robot``, ``lddaemon ctl``, ``lddaemon-telemetry``, the demo).
    """


# fd 2 is the process's: one capture at a time. Two threads opening LCM at once (the
# harness's simulator and daemon threads) interleaved their dup2s: the second one's saved
# fd 2 was the first one's pipe, which it put back as fd 2 for good, and the first one's
# read of its pipe never ended (a hang in about 1 run in 3 of such a pair, session 13).
# Nor does the capture read to the pipe's end: a child process started meanwhile by another
# thread (the planner process) holds its write end as its stderr for as long as it lives.
_STDERR_CAPTURE = threading.Lock()


def _stderr_while(fn: Callable[[], Any]) -> tuple[Any, BaseException | None, str]:
    """Run ``fn`` with file descriptor 2 captured: (result, exception, captured text).

    liblcm writes its multi-line advice ("LCM requires a valid multicast route ...")
    straight to fd 2 when it cannot open udpm; we fold it into one line of our own.
    """
    with _STDERR_CAPTURE:
        return _capture_fd2(fn)


def _capture_fd2(fn: Callable[[], Any]) -> tuple[Any, BaseException | None, str]:
    # A pipe, not a temporary file: the systemd units' ProtectSystem=strict leaves /tmp read-only
    # (tests/test_systemd_units.py). Its write end does not block: advice beyond the pipe's
    # buffer (64 KiB; liblcm's is < 1 KiB) would be cut, never hang the start-up.
    sys.stderr.flush()
    saved = os.dup(2)
    read_end, write_end = os.pipe()
    os.set_blocking(write_end, False)
    os.dup2(write_end, 2)
    os.close(write_end)
    result, error = None, None
    try:
        result = fn()
    except Exception as e:  # noqa: BLE001 - lcm raises a bare RuntimeError
        error = e
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    # What fn wrote is in the pipe now; read it without waiting for an end.
    os.set_blocking(read_end, False)
    chunks = []
    try:
        while chunk := os.read(read_end, 65536):
            chunks.append(chunk)
    except BlockingIOError:
        pass
    finally:
        os.close(read_end)
    return result, error, b"".join(chunks).decode(errors="replace")


def open_lcm(url: str):
    """``lcm.LCM(url)``, or :class:`TransportOpenError` with one line saying why and what to do.

    Whatever liblcm printed on a success is passed on to stderr unchanged.
    """
    lc, error, printed = _stderr_while(lambda: lcm.LCM(url))
    if error is None:
        if printed:
            sys.stderr.write(printed)
        return lc
    no_route = "multicast route" in printed or "No route" in printed
    lcm_said = " ".join(line.strip() for line in printed.splitlines() if line.strip())[:200]
    if url.startswith("udpm://") and no_route:
        raise TransportOpenError(
            f"cannot open LCM at {url!r}: no multicast route in this network namespace. Run "
            "inside tools/netns (a private namespace with 224.0.0.0/4 on lo), or route multicast "
            "on lo: `sudo ip link set lo multicast on && sudo ip route add 224.0.0.0/4 dev lo` "
            "(docs/lcm.md)") from error
    raise TransportOpenError(
        f"cannot open LCM at {url!r}: {error}" + (f" (liblcm: {lcm_said})" if lcm_said else "")
        + ". For udpm:// the host needs a multicast route (docs/lcm.md), or run inside tools/netns"
    ) from error


class LogEvent(NamedTuple):
    """One message of an LCM log: ``utime`` [us] the logger's receive time (its wall clock),
    ``channel``, ``data`` the encoded message."""

    utime: int
    channel: str
    data: bytes


def read_log(path: str | os.PathLike) -> Iterator[LogEvent]:
    """The events of an LCM log file (lcm-logger's format, tools/lcm_logger) in file order.
    A missing or unreadable file: OSError, its text one line."""
    try:
        events = lcm.EventLog(str(path), "r")
    except (OSError, ValueError) as e:
        raise OSError(f"cannot read the LCM log {path}: {e}") from None
    try:
        for event in events:
            yield LogEvent(event.timestamp, event.channel, event.data)
    finally:
        events.close()


def write_log(path: str | os.PathLike, events: Iterable[LogEvent]) -> None:
    """Write ``events`` as an LCM log file (what lcm-logger writes), replacing ``path``."""
    log_file = lcm.EventLog(str(path), "w", overwrite=True)
    try:
        for event in events:
            log_file.write_event(event.utime, event.channel, event.data)
    finally:
        log_file.close()


class Transport:
    """An LCM instance with typed, validated, newest-wins subscriptions.

    ``url`` is an LCM provider URL (config), ``clock_ns`` the clock stamped
    on received messages (monotonic ns; a simulated clock in lockstep tests).
    """

    def __init__(self, url: str = DEFAULT_URL, clock_ns: Callable[[], int] = time.monotonic_ns):
        self.lc = open_lcm(url)
        self.url = url
        self.clock_ns = clock_ns
        self.rejected: Counter[str] = Counter()
        self.rejected_by_channel: Counter[tuple[str, str]] = Counter()
        self.last_reject: dict[str, str] = {}  # channel -> "reason: detail" of its last drop
        self.send_errors = 0
        self.receive_errors = 0  # drains that LCM's receive ended with an error
        self._subs: list[_Subscription] = []

    # -- receiving ---------------------------------------------------------

    def subscribe(self, channel: str, msg_type: type[M], validator: Validator | None = None,
                  on_message: Callable[[M], None] | None = None, guard: Validator | None = None,
                  max_rate_hz: float | None = None) -> Inbox[M]:
        """Subscribe ``channel`` as ``msg_type``; returns its :class:`Inbox`.

        ``validator(msg)`` returns None to accept or a short reason to refuse
        (counted as OUT_OF_RANGE; see lddaemon.core.protocol). ``on_message`` is
        called for every accepted message, in arrival order (for channels
        where every message matters, e.g. operator commands). ``guard(msg)``, last,
        is the subscriber's stateful stream rule (None to take the message, else a
        reason, counted as STREAM): it runs as each message arrives, so that a
        refused one never replaces the newest taken in the inbox. ``max_rate_hz``: a
        budget for a slow channel of large messages (the height map): beyond it (a
        bucket of one second's worth) a message is dropped before it is decoded, as
        FLOOD, so that a flood costs at most that many decodes per second.
        """
        _type_info(msg_type)  # fail at start-up, not on the first message, if not an LCM type
        inbox: Inbox[M] = Inbox(channel, msg_type, validator)
        keys = SEQUENCE_FIELDS.get(msg_type.__name__)
        sub = _Subscription(inbox, on_message, recent=_Recent(keys) if keys else None, guard=guard,
                            max_rate_hz=max_rate_hz, tokens=max_rate_hz or 0.0, tokens_ns=self.clock_ns())

        def handler(_channel: str, data: bytes) -> None:
            self._handle(sub, data)

        sub.lcm_sub = self.lc.subscribe(channel, handler)
        sub.lcm_sub.set_queue_capacity(QUEUE_CAPACITY)
        self._subs.append(sub)
        return inbox

    def _handle(self, sub: _Subscription, data: bytes) -> None:
        # Runs inside lc.handle(): must never raise.
        inbox = sub.inbox
        if sub.max_rate_hz is not None and not self._within_budget(sub):
            self._reject(inbox.channel, FLOOD, f"more than {sub.max_rate_hz:g} messages/s")
            return
        msg, reason, detail = decode(inbox.msg_type, data)
        if msg is None:
            self._reject(inbox.channel, reason or DECODE_ERROR, detail)
            return
        if inbox.validator is not None:
            try:
                refused = inbox.validator(msg)
            except Exception as e:  # noqa: BLE001 - a broken validator drops, never raises
                self._reject(inbox.channel, HANDLER_ERROR, f"validator raised {e!r}")
                return
            if refused is not None:
                self._reject(inbox.channel, OUT_OF_RANGE, str(refused))
                return
        if sub.recent is not None:
            clash = sub.recent.conflict(msg, hash(data))
            if clash is not None:
                self._reject(inbox.channel, INCONSISTENT, f"{clash} already seen with other content")
                return
        if sub.guard is not None:
            try:
                refused = sub.guard(msg)
            except Exception as e:  # noqa: BLE001 - a guard must never break the drain
                self._reject(inbox.channel, HANDLER_ERROR, f"guard raised {e!r}")
                return
            if refused is not None:
                self._reject(inbox.channel, STREAM, str(refused))
                return
        inbox.msg = msg
        inbox.recv_ns = self.clock_ns()
        inbox.count += 1
        inbox.fresh = True
        if sub.on_message is not None:
            try:
                sub.on_message(msg)
            except Exception as e:  # noqa: BLE001 - a callback must never break the drain
                self._reject(inbox.channel, HANDLER_ERROR, f"on_message raised {e!r}")

    def _within_budget(self, sub: _Subscription) -> bool:
        """Take a token of ``sub``'s bucket (refilled at max_rate_hz, holding 1 s of it)."""
        now = self.clock_ns()
        rate = sub.max_rate_hz
        sub.tokens = min(rate, sub.tokens + (now - sub.tokens_ns) * 1e-9 * rate)
        sub.tokens_ns = now
        if sub.tokens < 1.0:
            return False
        sub.tokens -= 1.0
        return True

    def _reject(self, channel: str, reason: str, detail: str) -> None:
        key = (channel, reason)
        if self.rejected_by_channel[key] == 0:
            # Logged when a (channel, reason) first occurs, not per message.
            log.warning("dropping message on %s: %s (%s); further ones are only counted",
                        channel, reason, detail)
        self.rejected[reason] += 1
        self.rejected_by_channel[key] += 1
        self.last_reject[channel] = f"{reason}: {detail}"

    @property
    def channels(self) -> list[str]:
        """Channels subscribed so far, in subscription order."""
        return [sub.inbox.channel for sub in self._subs]

    def rejected_summary(self) -> str:
        """The drops so far as one line, ``CHANNEL reason=count ...`` per channel; "none"."""
        by_channel: dict[str, list[str]] = {}
        for (channel, reason), n in sorted(self.rejected_by_channel.items()):
            by_channel.setdefault(channel, []).append(f"{reason}={n}")
        return "; ".join(f"{ch} {' '.join(parts)}" for ch, parts in by_channel.items()) or "none"

    @property
    def rejected_total(self) -> int:
        """Messages dropped so far, all reasons."""
        return sum(self.rejected.values())

    def drain(self, timeout_s: float = 0.0, max_events: int = MAX_EVENTS_PER_DRAIN,
              until_ns: int | None = None) -> int:
        """Handle every pending message; wait up to ``timeout_s`` [s] for the first.

        Returns the number of LCM events handled (accepted or dropped). Stops
        after ``max_events`` so a flood cannot hold the caller, and, with
        ``until_ns`` [ns, monotonic], once that time has passed (after at least
        one event): the rest stay queued for the next call.
        """
        handled = 0
        if timeout_s > 0.0:
            ready, _, _ = select.select([self.lc.fileno()], [], [], timeout_s)
            if not ready:
                return 0
        try:
            while (handled < max_events
                   and (until_ns is None or handled == 0 or time.monotonic_ns() < until_ns)
                   and self.lc.handle_timeout(0) > 0):
                handled += 1
        except OSError as e:
            # LCM returns -1 when a signal interrupts its receive (SIGTERM at shutdown: the
            # real-time demo's daemon exited with this traceback once in ten runs) or its
            # socket fails. Never out of the control loop: a dead socket shows as stale inputs.
            if self.receive_errors == 0:
                log.warning("LCM receive failed: %s; further failures are only counted", e)
            self.receive_errors += 1
        return handled

    def drain_within(self, timeout_s: float) -> int:
        """:meth:`drain` that handles messages only until ``timeout_s`` [s] after the call.

        The control loop waits with this (``RateKeeper.wait``): a backlog of broken packets
        is cheap per packet but not free, and drained in full from a wait with 2 ms left it
        started the next tick 15-20 ms late (the live fuzz on LD_HEIGHTMAP and LD_OPERATOR,
        session 17: "slow tick" lines, the loop's own work between ticks).
        """
        return self.drain(timeout_s, until_ns=time.monotonic_ns() + round(timeout_s * 1e9))

    def wait_for(self, inbox: Inbox, timeout_s: float) -> bool:
        """Drain until ``inbox`` has a fresh message or ``timeout_s`` [s] of wall time pass."""
        deadline = time.monotonic() + timeout_s
        while not inbox.fresh:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self.drain(remaining)
        return True

    def fileno(self) -> int:
        """File descriptor that is readable when a message is pending (for select)."""
        return self.lc.fileno()

    # -- sending -----------------------------------------------------------

    def publish(self, channel: str, msg: Any) -> bool:
        """Encode and send ``msg``; False (counted in send_errors) if the send failed.

        An encode error (a field of the wrong type or length) is a bug in the
        caller and raises.
        """
        return self.publish_raw(channel, msg.encode())

    def publish_raw(self, channel: str, data: bytes) -> bool:
        """Send ``data`` as is (tests use it for malformed packets)."""
        try:
            self.lc.publish(channel, data)
        except OSError as e:
            if self.send_errors == 0:
                log.error("LCM publish on %s failed: %s; further failures are only counted",
                          channel, e)
            self.send_errors += 1
            return False
        return True

    def close(self) -> None:
        """Unsubscribe everything (the LCM instance is released with the object)."""
        for sub in self._subs:
            self.lc.unsubscribe(sub.lcm_sub)
        self._subs.clear()

    def __enter__(self) -> Transport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
