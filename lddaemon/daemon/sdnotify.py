"""systemd ``sd_notify`` protocol without libsystemd.

The service manager passes ``$NOTIFY_SOCKET`` (a filesystem path, or an
abstract socket written ``@name``) and, with ``WatchdogSec=``,
``$WATCHDOG_USEC`` [us] (plus ``$WATCHDOG_PID``, the pid expected to ping).
Each notification is one datagram of ``KEY=VALUE`` lines on an AF_UNIX
SOCK_DGRAM socket.

Contract (as gunicorn's ``systemd.py``): when ``$NOTIFY_SOCKET`` is unset every
method is a silent no-op, and no method ever raises; a send failure is logged
once (when it starts, again only after a success) and the call returns False.
The socket is non-blocking so a stuck manager can never stall the 100 Hz loop.

Watchdog: :meth:`Notifier.watchdog` may be called every tick; it sends
``WATCHDOG=1`` at most once per :attr:`Notifier.ping_interval_ns` (half of
``$WATCHDOG_USEC``, the interval sd_watchdog_enabled(3) recommends), so the
loop sends ~2 datagrams/s with ``WatchdogSec=1``, not 100. The loop calls it
only on ticks it considers healthy (ran on time, no latched internal error):
a loop that stops ticking, or keeps ticking while sick, stops pinging and
systemd restarts the service (``Restart=on-failure``).
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Callable, Mapping

log = logging.getLogger(__name__)


def _parse_address(value: str | None) -> str | bytes | None:
    """Socket address of ``$NOTIFY_SOCKET``: a path, or bytes for an abstract socket."""
    if not value:
        return None
    if value.startswith("@"):
        return b"\0" + value[1:].encode()  # Linux abstract namespace
    if value.startswith("/"):
        return value
    # e.g. "vsock:..." (systemd >= 254 for VMs): not supported here.
    log.debug("NOTIFY_SOCKET=%r is not a unix socket address; notifications disabled", value)
    return None


def watchdog_usec(env: Mapping[str, str], pid: int) -> int | None:
    """``$WATCHDOG_USEC`` [us] if the manager expects pings from ``pid``, else None."""
    raw = env.get("WATCHDOG_USEC")
    if not raw:
        return None
    wpid = env.get("WATCHDOG_PID")
    if wpid:
        try:
            if int(wpid) != pid:
                return None  # meant for another process (e.g. our parent)
        except ValueError:
            return None
    try:
        usec = int(raw)
    except ValueError:
        return None
    return usec if usec > 0 else None


class Notifier:
    """Sends sd_notify datagrams to ``$NOTIFY_SOCKET``; silent when unset.

    ``env`` defaults to ``os.environ`` (read once, at construction);
    ``clock_ns`` is the monotonic clock used to rate-limit watchdog pings.
    """

    def __init__(self, env: Mapping[str, str] | None = None,
                 clock_ns: Callable[[], int] = time.monotonic_ns) -> None:
        env = os.environ if env is None else env
        self.socket_name = env.get("NOTIFY_SOCKET") or ""
        self.address = _parse_address(self.socket_name)
        self.clock_ns = clock_ns
        self.watchdog_usec = watchdog_usec(env, os.getpid()) if self.address else None
        # Ping at half the timeout (sd_watchdog_enabled(3)). The loop checks at
        # 100 Hz, so the actual gap is at most interval + one period.
        self.ping_interval_ns = (self.watchdog_usec * 1000 // 2) if self.watchdog_usec else None
        self.sent = 0  # datagrams sent successfully
        self.failed = 0  # datagrams that could not be sent
        self._sock: socket.socket | None = None
        self._last_ping_ns: int | None = None
        self._last_status: str | None = None
        self._failing = False

    @property
    def enabled(self) -> bool:
        """True when running under a service manager that listens."""
        return self.address is not None

    @property
    def watchdog_enabled(self) -> bool:
        return self.ping_interval_ns is not None

    def notify(self, message: str) -> bool:
        """Send one raw notification (``KEY=VALUE`` lines); True if sent."""
        if self.address is None:
            return False
        try:
            if self._sock is None:
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
                self._sock.setblocking(False)
            self._sock.sendto(message.encode("utf-8", "replace"), self.address)
        except Exception as e:  # noqa: BLE001 - never raise into the loop
            self.failed += 1
            if not self._failing:
                self._failing = True
                log.warning("sd_notify to %s failed: %s (logged once until it recovers)",
                            self.socket_name, e)
            self._close_socket()
            return False
        if self._failing:
            self._failing = False
            log.info("sd_notify works again")
        self.sent += 1
        return True

    def ready(self, status: str | None = None) -> bool:
        """``READY=1``: start-up finished (the daemon: after the first valid robot state)."""
        msg = "READY=1"
        if status is not None:
            msg += "\nSTATUS=" + _one_line(status)
            self._last_status = status
        return self.notify(msg)

    def reloading(self) -> bool:
        """``RELOADING=1`` (with ``MONOTONIC_USEC``, which systemd >= 253 wants); send
        :meth:`ready` when the reload is done."""
        return self.notify(f"RELOADING=1\nMONOTONIC_USEC={time.monotonic_ns() // 1000}")

    def stopping(self, status: str | None = None) -> bool:
        """``STOPPING=1``: shutdown has begun."""
        msg = "STOPPING=1"
        if status is not None:
            msg += "\nSTATUS=" + _one_line(status)
        return self.notify(msg)

    def status(self, text: str, force: bool = False) -> bool:
        """``STATUS=text`` (shown by ``systemctl status``); sent only when it changes."""
        if text == self._last_status and not force:
            return False
        self._last_status = text
        return self.notify("STATUS=" + _one_line(text))

    def watchdog(self, now_ns: int | None = None) -> bool:
        """``WATCHDOG=1`` if the watchdog is enabled and a ping is due; call every healthy tick.

        Returns True when a datagram was sent.
        """
        if self.ping_interval_ns is None:
            return False
        now = self.clock_ns() if now_ns is None else now_ns
        if self._last_ping_ns is not None and now - self._last_ping_ns < self.ping_interval_ns:
            return False
        if self.notify("WATCHDOG=1"):
            self._last_ping_ns = now
            return True
        return False

    def watchdog_trigger(self, reason: str) -> bool:
        """``WATCHDOG=trigger``: ask systemd to act as if the watchdog expired now."""
        return self.notify("WATCHDOG=trigger\nSTATUS=" + _one_line(reason))

    def _close_socket(self) -> None:
        if self._sock is not None:
            try:
                self._sock.close()
            except OSError:
                pass
            self._sock = None

    def close(self) -> None:
        self._close_socket()


def _one_line(text: str) -> str:
    return " ".join(text.splitlines())
