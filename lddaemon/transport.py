"""LCM transport: the only code in the project that touches LCM.

Typed subscriptions keep the newest valid message per channel. Each control
tick calls :meth:`Transport.drain`, which handles everything pending (LCM's
own receive queue drops *new* messages when it is full, so it must be
emptied every tick). Nothing a peer sends can raise into the caller: a
message that does not decode (wrong fingerprint, truncated packet), that
holds a non-finite number, or that a subscriber's validator refuses, is
counted by reason and dropped.

URLs: ``udpm://239.255.76.67:7667?ttl=0`` between processes (inside the
project's network namespace, see tools/netns), ``memq://`` inside one process.
"""

from __future__ import annotations

import logging
import select
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import lcm
import numpy as np

log = logging.getLogger(__name__)

M = TypeVar("M")

DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=0"

# Channels of the robot protocol (lcmtypes/*.lcm).
CH_COMMAND = "LD_COMMAND"  # robot_command_t, host -> robot
CH_STATE = "LD_STATE"  # robot_state_t, robot -> host
CH_MOCAP = "LD_MOCAP"  # mocap_t, motion capture -> host
CH_HEIGHTMAP = "LD_HEIGHTMAP"  # heightmap_t, perceived terrain -> host
CH_OPERATOR = "LD_OPERATOR"  # operator_command_t, operator -> daemon
CH_STATUS = "LD_STATUS"  # daemon_status_t, daemon -> anyone
CH_PARAM_REPLY = "LD_PARAM_REPLY"  # param_reply_t, daemon -> operator
CH_SIM_TRUTH = "SIM_TRUTH"  # sim_truth_t, simulator -> tests/telemetry only

# Reasons a message is dropped (keys of Transport.rejected).
DECODE_ERROR = "decode_error"  # wrong fingerprint / garbage
TRUNCATED = "truncated"  # packet shorter than the type needs
NON_FINITE = "non_finite"  # NaN or inf in a float field
OUT_OF_RANGE = "out_of_range"  # validator refused a value
HANDLER_ERROR = "handler_error"  # a subscriber callback raised

Validator = Callable[[Any], str | None]


def non_finite_field(msg: Any) -> str | None:
    """Name of the first float field of ``msg`` holding NaN or inf, else None."""
    for name in msg.__slots__:
        value = getattr(msg, name)
        if isinstance(value, float):
            if not np.isfinite(value):
                return name
        elif isinstance(value, list | tuple) and value:
            arr = np.asarray(value)
            if arr.dtype.kind == "f" and not np.isfinite(arr).all():
                return name
    return None


@dataclass
class Inbox(Generic[M]):
    """Newest valid message of one channel.

    ``msg`` is the newest accepted message (None before the first),
    ``recv_ns`` the monotonic time it was received [ns], ``count`` the number
    accepted, ``fresh`` True when a message arrived since the last
    :meth:`take`.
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
        return None if self.msg is None else now_ns - self.recv_ns


class Transport:
    """An LCM instance with typed, validated, newest-wins subscriptions."""

    def __init__(self, url: str = DEFAULT_URL, clock_ns: Callable[[], int] = time.monotonic_ns):
        try:
            self.lc = lcm.LCM(url)
        except Exception as e:  # noqa: BLE001 - lcm raises a bare RuntimeError/IOError
            raise OSError(
                f"cannot open LCM at {url!r}: {e}. For udpm:// the host needs a multicast route, "
                "e.g. `sudo ip route add 224.0.0.0/4 dev lo` (see README), or run inside tools/netns"
            ) from e
        self.url = url
        self.clock_ns = clock_ns
        self.rejected: Counter[str] = Counter()
        self.rejected_by_channel: Counter[tuple[str, str]] = Counter()
        self._inboxes: list[Inbox] = []
        self._subs = []

    def subscribe(self, channel: str, msg_type: type[M], validator: Validator | None = None,
                  on_message: Callable[[M], None] | None = None) -> Inbox[M]:
        """Subscribe ``channel`` as ``msg_type``; returns its :class:`Inbox`.

        ``validator(msg)`` returns None to accept or a short reason to refuse
        (counted as out_of_range). ``on_message`` is called for every accepted
        message, in arrival order (for channels where every message matters,
        e.g. operator commands).
        """
        inbox: Inbox[M] = Inbox(channel, msg_type, validator)

        def handler(_channel: str, data: bytes) -> None:
            msg = self._decode(channel, msg_type, data, validator)
            if msg is None:
                return
            inbox.msg = msg
            inbox.recv_ns = self.clock_ns()
            inbox.count += 1
            inbox.fresh = True
            if on_message is not None:
                try:
                    on_message(msg)
                except Exception:  # noqa: BLE001 - a callback must never break the drain
                    log.exception("handler for %s raised", channel)
                    self._reject(channel, HANDLER_ERROR)

        sub = self.lc.subscribe(channel, handler)
        sub.set_queue_capacity(1000)
        self._subs.append(sub)
        self._inboxes.append(inbox)
        return inbox

    def _decode(self, channel: str, msg_type: type, data: bytes, validator: Validator | None):
        try:
            msg = msg_type.decode(data)
        except ValueError:
            self._reject(channel, DECODE_ERROR)
            return None
        except Exception:  # noqa: BLE001 - struct.error etc. on short packets
            self._reject(channel, TRUNCATED)
            return None
        if non_finite_field(msg) is not None:
            self._reject(channel, NON_FINITE)
            return None
        if validator is not None:
            try:
                reason = validator(msg)
            except Exception:  # noqa: BLE001 - a broken validator rejects, never raises
                reason = "validator raised"
            if reason is not None:
                self._reject(channel, OUT_OF_RANGE)
                return None
        return msg

    def _reject(self, channel: str, reason: str) -> None:
        if self.rejected[reason] == 0:
            log.warning("dropping malformed message on %s: %s (logged once per reason)", channel, reason)
        self.rejected[reason] += 1
        self.rejected_by_channel[(channel, reason)] += 1

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def publish(self, channel: str, msg: Any) -> None:
        self.lc.publish(channel, msg.encode())

    def publish_raw(self, channel: str, data: bytes) -> None:
        self.lc.publish(channel, data)

    def fileno(self) -> int:
        return self.lc.fileno()

    def drain(self, timeout_s: float = 0.0) -> int:
        """Handle every pending message; wait up to ``timeout_s`` for the first.

        Returns the number of LCM events handled.
        """
        handled = 0
        fd = self.lc.fileno()
        wait = max(0.0, timeout_s)
        while True:
            ready, _, _ = select.select([fd], [], [], wait)
            if not ready:
                return handled
            self.lc.handle()
            handled += 1
            wait = 0.0

    def wait_for(self, inbox: Inbox, timeout_s: float) -> bool:
        """Drain until ``inbox`` has a fresh message or ``timeout_s`` passes."""
        deadline = time.monotonic() + timeout_s
        while not inbox.fresh:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self.drain(remaining)
        return True

    def close(self) -> None:
        for sub in self._subs:
            self.lc.unsubscribe(sub)
        self._subs.clear()
