"""lddaemon-telemetry: record a LittleDog run from LCM to rerun, live, with the dashboards.

    lddaemon-telemetry [--url URL] [--save FILE.rrd] [--spawn | --connect [URL] | --stdout]
                       [--dashboard overview|legs|timing] [--duration S] [--flush-s S]
                       [--viewer-port PORT] [--viewer-arg ARG ...]

Subscribes to LD_STATE, LD_COMMAND, LD_MOCAP, LD_HEIGHTMAP, LD_STATUS, SIM_TRUTH and
SIM_TERRAIN and streams them (lddaemon.telemetry.recorder.TelemetryRecorder) with the
dashboards (lddaemon.telemetry.dashboards) to a viewer and/or an .rrd file: --spawn
starts a rerun viewer (its server bound to 127.0.0.1, port --viewer-port, options
--viewer-arg, e.g. --viewer-arg=--renderer=vulkan for Mesa's software Vulkan) that
stays open when the recording ends; --connect streams to a running one, e.g. the web
viewer `rerun --serve-web --bind 127.0.0.1` (gRPC on 9876, the page on
http://127.0.0.1:9090); --stdout writes the stream for `| rerun -`. No viewer to
stream to (it cannot start, nothing listens at the URL) is an error, exit 1. It is
a separate process with its own subscription: it never slows the daemon (it
runs niced; when it falls behind, only its own LCM queue fills).

Stops on SIGINT/SIGTERM or after --duration seconds, flushes every buffered
row and closes the file, exit 0. Every --report-s seconds it checks which
channels it hears and logs a line when that changes; with no message at all
it logs a warning naming the URL (and logs again when traffic resumes).

udpm LCM runs inside the project's network namespace, with the processes it
listens to (see docs/telemetry.md):

    tools/netns sh -c '.venv/bin/sim-robot & sim=$!; .venv/bin/lddaemon & daemon=$!
      .venv/bin/lddaemon-telemetry --save out/live.rrd --duration 30; kill $daemon $sim'

``python -m lddaemon.telemetry.cli`` is the same program.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
import time
from collections import Counter
from pathlib import Path

from lddaemon.core import transport
from lddaemon.core.logsetup import setup_logging
from lddaemon.telemetry import dashboards
from lddaemon.telemetry.recorder import TelemetryRecorder
from lddaemon.telemetry.viewer import VIEWER_PORT, ViewerError

log = logging.getLogger(__name__)

POLL_S = 0.05  # [s] longest wait for LCM before checking the stop flag and the clock
NICE_INCREMENT = 10  # below the daemon and the simulator on a shared machine
DEFAULT_VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lddaemon-telemetry", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--url", default=transport.DEFAULT_URL, help="LCM URL (default: %(default)s)")
    p.add_argument("--save", type=Path, metavar="FILE.rrd", help="write the recording to this file")
    viewer = p.add_mutually_exclusive_group()
    viewer.add_argument("--spawn", action="store_true", help="start a rerun viewer and stream to it")
    viewer.add_argument("--connect", nargs="?", const=DEFAULT_VIEWER_URL, metavar="URL",
                        help=f"stream to a running viewer (default {DEFAULT_VIEWER_URL})")
    viewer.add_argument("--stdout", action="store_true", help="write the stream to stdout, for `| rerun -`")
    p.add_argument("--viewer-port", type=int, default=VIEWER_PORT, metavar="PORT",
                   help="--spawn: the viewer's gRPC port (default %(default)s)")
    p.add_argument("--viewer-arg", action="append", default=[], metavar="ARG",
                   help="--spawn: an option for the viewer, e.g. --viewer-arg=--renderer=vulkan (repeat)")
    p.add_argument("--dashboard", choices=dashboards.DASHBOARDS, default="overview",
                   help="dashboard tab shown first")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    p.add_argument("--flush-s", type=float, default=0.5, metavar="S",
                   help="send to the sinks every S seconds of robot time (viewer latency)")
    p.add_argument("--report-s", type=float, default=5.0, metavar="S",
                   help="check every S seconds which channels are heard; log changes")
    p.add_argument("--log-level", default="INFO")
    return p


class ChannelReport:
    """Logs which channels were heard in each ``window_s`` [s] of wall time, when that changes.

    The first window always gets a line, so a run that hears nothing says so
    after ``window_s`` instead of waiting silently.
    """

    def __init__(self, url: str, window_s: float, now_s: float, received: Counter[str]):
        self.url = url
        self.window_s = window_s
        self._window_start_s = now_s
        self._counts_at_start = received
        self._heard: list[str] | None = None  # None: no window finished yet

    def update(self, now_s: float, received: Counter[str]) -> None:
        elapsed = now_s - self._window_start_s
        if elapsed < self.window_s:
            return
        rates = {ch: (n - self._counts_at_start[ch]) / elapsed for ch, n in received.items()}
        heard = [ch for ch, rate in rates.items() if rate > 0]
        if heard != self._heard:
            if not heard:
                log.warning("no LCM messages in %.0f s on %s: are the robot (sim-robot or a bridge) and "
                            "lddaemon running, on this URL and in the same network namespace "
                            "(tools/netns)? Still listening", elapsed, self.url)
            else:
                log.info("hearing %s; silent: %s", ", ".join(f"{ch} {rates[ch]:.0f} Hz" for ch in heard),
                         ", ".join(ch for ch in rates if ch not in heard) or "none")
            self._heard = heard
        self._window_start_s = now_s
        self._counts_at_start = received


def run(url: str, *, rrd_path: Path | None = None, spawn: bool = False, connect_url: str | None = None,
        stdout: bool = False, dashboard: str = "overview", duration_s: float | None = None,
        flush_s: float = 0.5, report_s: float = 5.0, stop: threading.Event | None = None,
        viewer_port: int = VIEWER_PORT, viewer_args: tuple[str, ...] = ()) -> int:
    """Record until ``stop`` is set or ``duration_s`` [s] of wall time pass; returns the exit code."""
    stop = stop or threading.Event()
    try:
        tp = transport.Transport(url)
    except OSError as e:
        log.error("%s", e)
        return 1
    try:
        recorder = TelemetryRecorder(tp, rrd_path, spawn, connect_url=connect_url, stdout=stdout,
                                     dashboard=dashboard, flush_s=flush_s, viewer_port=viewer_port,
                                     viewer_args=tuple(viewer_args))
    except ViewerError as e:
        log.error("%s", e)
        tp.close()
        return 1
    sinks = [str(s) for s in (rrd_path, f"a viewer on port {viewer_port}" if spawn else None, connect_url,
                              "stdout" if stdout else None) if s]
    log.info("recording %s from %s to %s (dashboard %s); SIGINT/SIGTERM stops and flushes",
             ", ".join(recorder.inboxes), url, ", ".join(sinks), dashboard)
    start_s = time.monotonic()
    report = ChannelReport(url, report_s, start_s, recorder.received)
    try:
        while not stop.is_set():
            now_s = time.monotonic()
            if duration_s is not None and now_s - start_s >= duration_s:
                break
            recorder.poll(POLL_S)
            report.update(now_s, recorder.received)
    finally:
        recorder.close()
        tp.close()
    counts = ", ".join(f"{ch} {n}" for ch, n in recorder.received.items())
    log.info("stopped after %.1f s; messages: %s; flushed to %s", time.monotonic() - start_s, counts,
             ", ".join(sinks))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not (args.save or args.spawn or args.connect or args.stdout):
        parser.error("nothing to record to: give --save, --spawn, --connect or --stdout")
    if args.stdout and sys.stdout.isatty():
        parser.error("--stdout writes a binary stream: pipe it into a viewer (`| rerun -`)")
    setup_logging(args.log_level)
    stop = threading.Event()
    # Handlers only set the flag; the loop notices within POLL_S and flushes on its way out.
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    os.nice(NICE_INCREMENT)
    return run(args.url, rrd_path=args.save, spawn=args.spawn, connect_url=args.connect, stdout=args.stdout,
               dashboard=args.dashboard, duration_s=args.duration, flush_s=args.flush_s,
               report_s=args.report_s, stop=stop, viewer_port=args.viewer_port,
               viewer_args=tuple(args.viewer_arg))


if __name__ == "__main__":
    sys.exit(main())
