"""Notifier against a real AF_UNIX datagram socket standing in for systemd."""

from __future__ import annotations

import logging
import os
import socket

import pytest

from lddaemon.daemon.sdnotify import Notifier


@pytest.fixture
def manager(tmp_path):
    """A bound SOCK_DGRAM socket (what systemd listens on) and its path."""
    path = str(tmp_path / "notify")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(path)
    sock.settimeout(1.0)
    yield sock, path
    sock.close()


def received(sock: socket.socket) -> list[str]:
    """Every datagram waiting on ``sock``."""
    out = []
    sock.setblocking(False)
    try:
        while True:
            out.append(sock.recv(4096).decode())
    except BlockingIOError:
        pass
    finally:
        sock.settimeout(1.0)
    return out


class FakeClock:
    def __init__(self) -> None:
        self.ns = 10**12

    def __call__(self) -> int:
        return self.ns


def test_messages_reach_the_socket(manager):
    sock, path = manager
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "1000000"})
    assert n.enabled and n.watchdog_enabled
    assert n.ready()
    assert sock.recv(4096) == b"READY=1"
    assert n.status("walking, LG-F/ID")
    assert sock.recv(4096) == b"STATUS=walking, LG-F/ID"
    assert n.watchdog()
    assert sock.recv(4096) == b"WATCHDOG=1"
    assert n.stopping("shutting down")
    assert sock.recv(4096) == b"STOPPING=1\nSTATUS=shutting down"
    assert n.reloading()
    assert sock.recv(4096).startswith(b"RELOADING=1\nMONOTONIC_USEC=")
    assert n.sent == 5 and n.failed == 0
    n.close()


def test_reads_os_environ_by_default(manager, monkeypatch):
    sock, path = manager
    monkeypatch.setenv("NOTIFY_SOCKET", path)
    assert Notifier().ready("up")
    assert sock.recv(4096) == b"READY=1\nSTATUS=up"


def test_abstract_socket():
    name = f"lddaemon-test-{os.getpid()}"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(b"\0" + name.encode())
    sock.settimeout(1.0)
    try:
        assert Notifier({"NOTIFY_SOCKET": "@" + name}).ready()
        assert sock.recv(4096) == b"READY=1"
    finally:
        sock.close()


def test_status_sent_only_when_it_changes(manager):
    sock, path = manager
    n = Notifier({"NOTIFY_SOCKET": path})
    assert n.status("a") and not n.status("a") and n.status("b")
    assert n.status("b", force=True)
    assert n.status("two\nlines")
    assert received(sock) == ["STATUS=a", "STATUS=b", "STATUS=b", "STATUS=two lines"]


def test_watchdog_is_rate_limited_to_half_the_timeout(manager):
    sock, path = manager
    clock = FakeClock()
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "1000000"}, clock_ns=clock)
    assert n.ping_interval_ns == 500_000_000
    pings = []
    for tick in range(300):  # 3 s of a 100 Hz loop
        if n.watchdog():
            pings.append(tick)
        clock.ns += 10_000_000
    assert pings == [0, 50, 100, 150, 200, 250]
    assert received(sock) == ["WATCHDOG=1"] * 6


def test_watchdog_off_without_usec_or_for_another_pid(manager):
    sock, path = manager
    assert not Notifier({"NOTIFY_SOCKET": path}).watchdog()
    other = str(os.getpid() + 1)
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "1000000", "WATCHDOG_PID": other})
    assert not n.watchdog_enabled and not n.watchdog()
    mine = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "1000000",
                     "WATCHDOG_PID": str(os.getpid())})
    assert mine.watchdog()
    assert received(sock) == ["WATCHDOG=1"]


def test_silent_when_unset(caplog):
    caplog.set_level(logging.DEBUG)
    n = Notifier({"WATCHDOG_USEC": "1000000"})
    assert not n.enabled and not n.watchdog_enabled
    for call in (n.ready, n.watchdog, n.stopping, n.reloading, lambda: n.status("x")):
        assert call() is False
    assert n.sent == 0 and n.failed == 0 and n._sock is None
    assert caplog.records == []


def test_never_raises_when_the_socket_is_gone(manager, caplog):
    sock, path = manager
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "1000"})
    assert n.ready()
    sock.close()
    os.unlink(path)
    with caplog.at_level(logging.WARNING):
        assert n.watchdog() is False
        assert n.status("x") is False
        assert n.stopping() is False
    assert n.failed == 3
    assert len([r for r in caplog.records if "sd_notify" in r.message]) == 1  # logged once
    # Not a unix address, or a path to nothing at all: still quiet.
    assert Notifier({"NOTIFY_SOCKET": "vsock:2:1234"}).ready() is False
    assert Notifier({"NOTIFY_SOCKET": "/nonexistent/dir/notify"}).ready() is False


def test_recovers_when_the_manager_comes_back(manager):
    sock, path = manager
    sock.close()
    os.unlink(path)
    n = Notifier({"NOTIFY_SOCKET": path})
    assert not n.ready()
    again = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    again.bind(path)
    again.settimeout(1.0)
    try:
        assert n.ready()
        assert again.recv(4096) == b"READY=1"
    finally:
        again.close()
