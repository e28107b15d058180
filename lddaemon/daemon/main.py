"""lddaemon: the LittleDog 100 Hz control daemon.

    lddaemon [--config FILE] [--url URL] [--controller NAME] [--lockstep] [--set KEY=VALUE ...]
    lddaemon ctl {ctl_commands} ...
    lddaemon replay LOG [--save FILE.rrd] [--no-daemon] [--check] [--set KEY=VALUE ...]

Under systemd (Type=notify) it reports READY=1 after the first valid robot
state and pings the watchdog while healthy. SIGTERM/SIGINT: publish a safe
command and exit; SIGHUP: reload gains and planner parameters.
"""

from __future__ import annotations

import argparse
import logging
import sys

from lddaemon.core import config as configlib
from lddaemon.core import transport
from lddaemon.core.logsetup import setup_logging
from lddaemon.daemon import app, ctl
from lddaemon.daemon.config import cli_overrides, load_configs


def build_parser() -> argparse.ArgumentParser:
    # The ctl line names ctl's commands from its own parser, so that it cannot go stale.
    commands = "{" + ",".join(ctl.build_parser().command_names) + "}"
    p = argparse.ArgumentParser(prog="lddaemon", description=__doc__.format(ctl_commands=commands),
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", default="daemon", help="daemon config file in config/ or a path")
    p.add_argument("--url", default=None,
                   help=f"LCM URL (default: lddaemon.core.transport.DEFAULT_URL, {transport.DEFAULT_URL})")
    p.add_argument("--controller", default=None, help='controller, e.g. "LG-F/ID"')
    p.add_argument("--lockstep", action="store_true", help="pace ticks by the robot's states")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds of ticks")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a daemon config key, e.g. behaviour.auto_walk=true")
    p.add_argument("--log-level", default="INFO")
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "ctl":
        return ctl.main(argv[1:])
    if argv and argv[0] == "replay":
        # The one import of the entry point beyond the daemon: lddaemon/replay.py joins the
        # daemon and the telemetry (tests/test_architecture.py allows exactly this).
        from lddaemon import replay

        return replay.main(argv[1:])
    args = build_parser().parse_args(argv)
    setup_logging(args.log_level)
    try:
        overrides = cli_overrides(args.set, args.controller)
        cfgs = load_configs(args.config, overrides)
    except configlib.ConfigError as e:
        logging.getLogger("lddaemon").error("bad configuration: %s", e)
        return 2
    try:
        return app.run(cfgs, url=args.url, lockstep=args.lockstep, duration_s=args.duration,
                       daemon_file=args.config, overrides=overrides)
    except transport.TransportOpenError as e:
        # A known start-up failure (no multicast route, a bad URL): one line, no traceback.
        logging.getLogger("lddaemon").error("%s", e)
        return 1


if __name__ == "__main__":
    sys.exit(main())
