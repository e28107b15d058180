"""The rerun viewer the telemetry streams to: spawned (``--spawn``) or already running
(``--connect URL``).

``rr.spawn`` is not used: called without the recording it was ignored ("Rerun is disabled -
spawn() call ignored"), and the viewer it starts binds its gRPC server to every interface
(rerun's ``--bind`` default, 0.0.0.0). :func:`spawn_viewer` starts ``rerun`` itself, bound to
loopback, in a session of its own (it stays open when the recording ends, as rr.spawn's
detached viewer does), waits until its port accepts connections, and fails with one line
when it cannot start. :func:`check_viewer` makes ``--connect`` to nothing an error at
start-up instead of a stream into the void.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import urlsplit

VIEWER_PORT = 9876  # rerun's default port of a viewer's gRPC server
VIEWER_BIND = "127.0.0.1"  # the spawned viewer's server: loopback only
# [s] a spawned viewer gets to open its port (start-up of the native viewer on a loaded
# machine: 1-3 s here).
VIEWER_START_S = 30.0
CONNECT_CHECK_S = 2.0  # [s] for a running viewer to accept a TCP connection


class ViewerError(RuntimeError):
    """No viewer to stream to; the text is one line saying what to do."""


def rerun_executable() -> str | None:
    """The rerun viewer binary of the rerun-sdk package (``rerun_cli/rerun``; RERUN_CLI_PATH
    overrides it), else the ``rerun`` next to this Python or on PATH.

    The binary itself, not ``.venv/bin/rerun``: that is a Python wrapper that runs the binary
    as its child, so stopping the wrapper would leave the viewer running.
    """
    if os.environ.get("RERUN_CLI_PATH"):
        return os.environ["RERUN_CLI_PATH"]
    try:
        import rerun_cli
    except ImportError:
        rerun_cli = None
    if rerun_cli is not None:
        binary = Path(rerun_cli.__file__).parent / "rerun"
        if binary.exists():
            return str(binary)
    beside = Path(sys.executable).parent / "rerun"
    return str(beside) if beside.exists() else shutil.which("rerun")


def viewer_url(port: int, host: str = VIEWER_BIND) -> str:
    return f"rerun+http://{host}:{port}/proxy"


def _accepts(host: str, port: int, timeout_s: float) -> bool:
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def wait_for_port(port: int, proc: subprocess.Popen | None, timeout_s: float,
                  host: str = VIEWER_BIND) -> str | None:
    """Wait until ``host:port`` accepts a TCP connection (a server ``proc`` opens it): None, or
    why not, one line ("exited (code N)" or "did not open port P within S s")."""
    deadline = time.monotonic() + timeout_s
    while not _accepts(host, port, 0.2):
        if proc is not None and proc.poll() is not None:
            return f"exited (code {proc.returncode})"
        if time.monotonic() > deadline:
            return f"did not open port {port} within {timeout_s:.0f} s"
        time.sleep(0.1)
    return None


def spawn_viewer(port: int = VIEWER_PORT, extra_args: tuple[str, ...] = (),
                 timeout_s: float = VIEWER_START_S) -> subprocess.Popen | None:
    """Start ``rerun --port PORT --bind 127.0.0.1 EXTRA_ARGS`` and wait for its port.

    ``extra_args``: more viewer options, e.g. ``("--renderer", "vulkan")`` for Mesa's
    software Vulkan on a machine whose OpenGL cannot draw the views. Returns the process,
    or None when a viewer already listens on ``port`` (the stream goes to that one, as
    with rr.spawn). :class:`ViewerError` if no viewer can be started.
    """
    if _accepts(VIEWER_BIND, port, 0.2):
        return None
    exe = rerun_executable()
    if exe is None:
        raise ViewerError("no `rerun` executable (it comes with the rerun-sdk package: pip install -e .)")
    cmd = [exe, "--port", str(port), "--bind", VIEWER_BIND, "--expect-data-soon", *extra_args]
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, start_new_session=True)
    why = wait_for_port(port, proc, timeout_s)
    if why is not None and proc.poll() is not None:
        # Whole commands, not bare options: the demo (--viewer) shows this too, and has
        # neither --connect nor --viewer-arg.
        raise ViewerError(
            f"the rerun viewer exited at start (code {proc.returncode}; its messages are above). "
            "Without a display use the web viewer, `rerun --serve-web --bind 127.0.0.1`, fed by "
            "`lddaemon-telemetry --connect` in the same network namespace; with software OpenGL "
            "only, `lddaemon-telemetry --spawn --viewer-arg=--renderer=vulkan`, or for a recording "
            "`rerun --renderer vulkan FILE.rrd` (README, \"Software rendering\")")
    if why is not None:
        proc.terminate()
        raise ViewerError(f"the rerun viewer {why}")
    return proc


def check_viewer(url: str, timeout_s: float = CONNECT_CHECK_S) -> None:
    """:class:`ViewerError` unless something accepts connections at ``url``'s host and port."""
    parts = urlsplit(url)
    if parts.scheme not in ("rerun", "rerun+http", "rerun+https") or parts.hostname is None:
        raise ViewerError(f"not a rerun gRPC URL: {url!r} (e.g. {viewer_url(VIEWER_PORT)})")
    port = parts.port or VIEWER_PORT
    if not _accepts(parts.hostname, port, timeout_s):
        raise ViewerError(
            f"no rerun viewer at {url}: start one first (`rerun`, or the web viewer `rerun --serve-web "
            f"--bind 127.0.0.1`) in the same network namespace, or use --spawn")
