"""`make demo`: LittleDog walking in simulation under the daemon, over LCM.

Starts two processes that talk LCM (udpm, inside the private network
namespace `make demo` runs this in): ``sim-robot`` in real time on the chosen
scenario, and ``lddaemon`` with the chosen controller, which stands the robot
up. Once it balances, this process sends it a goal on LD_OPERATOR (as
``lddaemon ctl goto`` does; default (1.2, 0.25) m at 45 deg, which needs a
turn, across the course's unperceived blocks), records the traffic to a rerun
file and measures the walk from the simulator's truth channel:

    out/demo/demo.rrd       rerun recording (open with `rerun out/demo/demo.rrd`)
    out/demo/summary.json   controller, distance_m, mean_speed_mps, falls, cycles, ...
    out/demo/sim.log, out/demo/daemon.log   the two processes' logs

Exit code 0 when the walk succeeded (no fall, at least --min-distance metres;
whether the goal was reached, and how closely, is in the summary), 1
otherwise. With --memq (no network namespaces available) the simulator and the
daemon run in this one process over memq://, in lockstep.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from lddaemon.core import transport
from lddaemon.core.robot import REPO_ROOT
from lddaemon.harness.experiment import WalkMonitor, WalkSender
from lddaemon.telemetry.recorder import TelemetryRecorder

STARTUP_S = 3.5  # [s] stand up (2 s) + balance (1 s) before walking, with margin


def parse_args(argv):
    p = argparse.ArgumentParser(prog="lddaemon-demo", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controller", default="LG-F/ID", help='one of the twelve, e.g. "HG-PD"')
    p.add_argument("--scenario", default="course", help="sim_robot scenario (config/scenarios)")
    p.add_argument("--goal", nargs=3, type=float, default=(1.2, 0.25, 45.0), metavar=("X", "Y", "YAW_DEG"),
                   help="where to walk in W [m, m, deg] (default: %(default)s)")
    p.add_argument("--walk-time", type=float, default=30.0, help="most seconds of walking")
    p.add_argument("--speed", type=float, default=0.08, help="desired speed [m/s] (the configured one)")
    p.add_argument("--out", type=Path, default=REPO_ROOT / "out" / "demo")
    p.add_argument("--min-distance", type=float, default=0.6, help="success threshold [m]")
    p.add_argument("--memq", action="store_true", help="one process over memq:// (lockstep)")
    p.add_argument("--viewer", action="store_true", help="also stream to a rerun viewer")
    return p.parse_args(argv)


def daemon_overrides(args) -> dict:
    return {"behaviour.auto_walk": False, "behaviour.speed_mps": args.speed, "controller": args.controller}


def goal_sender(args, tp: transport.Transport, monitor: WalkMonitor) -> WalkSender:
    """Sends the goal once the robot has balanced for a second."""
    return WalkSender(tp, monitor, tuple(args.goal), None, balance_s=1.0)


def run_processes(args, tp: transport.Transport, monitor: WalkMonitor, recorder) -> int:
    """Two real processes over udpm; returns 0 if both behaved."""
    sender = goal_sender(args, tp, monitor)
    args.out.mkdir(parents=True, exist_ok=True)
    py = sys.executable
    sim_cmd = [py, "-m", "sim_robot", "--clock", "realtime", "--scenario", args.scenario]
    sets = [f"--set={k}={v}" for k, v in daemon_overrides(args).items() if k != "controller"]
    daemon_cmd = [py, "-m", "lddaemon", "--controller", args.controller, *sets]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    with open(args.out / "sim.log", "w") as sim_log, open(args.out / "daemon.log", "w") as daemon_log:
        sim = subprocess.Popen(sim_cmd, stdout=sim_log, stderr=subprocess.STDOUT, env=env)
        daemon = subprocess.Popen(daemon_cmd, stdout=daemon_log, stderr=subprocess.STDOUT, env=env)
        deadline = time.monotonic() + STARTUP_S + 1.6 * args.walk_time + 10.0
        rc = 0
        try:
            while time.monotonic() < deadline and not monitor.walked:
                recorder.poll(0.05)
                sender.poll()
                if sim.poll() is not None or daemon.poll() is not None:
                    print("demo: a process exited early; see out/demo/*.log", file=sys.stderr)
                    rc = 1
                    break
                if monitor.falls and monitor.t > (monitor.walk_t0 or 0) + 3.0:
                    break  # fallen: no point in waiting for the course to end
            time.sleep(0.2)
            recorder.poll(0.05)
        finally:
            for proc in (daemon, sim):
                if proc.poll() is None:
                    proc.send_signal(signal.SIGTERM)
            for proc in (daemon, sim):
                try:
                    code = proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    code = -9
                if code not in (0, -signal.SIGTERM):
                    rc = 1
        return rc


def run_memq(args, tp: transport.Transport, monitor: WalkMonitor, recorder) -> int:
    """Fallback without network namespaces: sim and daemon in this process, lockstep."""
    from lddaemon.daemon import app
    from lddaemon.harness.lockstep import lockstep_pair

    cfgs = app.load_configs("daemon", daemon_overrides(args))
    sender = goal_sender(args, tp, monitor)
    duration = STARTUP_S + 1.6 * args.walk_time + 5.0
    for _ in lockstep_pair(tp, cfgs, scenario=args.scenario, duration_s=duration):
        recorder.poll(0.0)
        sender.poll()
        if monitor.walked or (monitor.falls and monitor.t > (monitor.walk_t0 or 0) + 3.0):
            break
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.memq:
        print("demo: network namespaces unavailable: one process over memq:// (lockstep)")
        url = "memq://"
    else:
        url = transport.DEFAULT_URL
    tp = transport.Transport(url)
    monitor = WalkMonitor(tp)
    recorder = TelemetryRecorder(tp, args.out / "demo.rrd", spawn=args.viewer, dashboard="overview")
    x, y, yaw = args.goal
    print(f"demo: {args.controller} on '{args.scenario}' to ({x:g}, {y:g}) m, {yaw:g} deg at "
          f"{args.speed:.2f} m/s ({'lockstep, memq' if args.memq else 'real time, two processes'})")
    started = time.monotonic()
    rc = (run_memq if args.memq else run_processes)(args, tp, monitor, recorder)
    recorder.close()
    summary = monitor.summary(args.controller)
    summary.update(scenario=args.scenario, transport=url, wall_time_s=round(time.monotonic() - started, 1))
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    ok = rc == 0 and summary["falls"] == 0 and summary["distance_m"] >= args.min_distance
    print(f"demo: {'walked' if ok else 'FAILED'}; wrote {args.out / 'demo.rrd'} and summary.json")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
