"""`make demo`: LittleDog walking in simulation under the daemon, over LCM.

Starts two processes that talk LCM (udpm, inside the private network
namespace `make demo` runs this in): ``sim-robot`` in real time on the chosen
scenario, and ``lddaemon`` with the chosen controller, which stands the robot
up. Once it balances, this process sends it a goal on LD_OPERATOR (as
``lddaemon ctl goto`` does): by default the scenario's own goal
(``sim_robot.scenarios.load_scenario(name).goal_pose``: 0.3 m past its last
feature, or as its YAML writes it), or ``--goal X Y YAW_DEG``. It records the
traffic to a rerun file and measures the walk from the simulator's truth
channel and the daemon's status:

    OUT/demo.rrd       rerun recording (open with `rerun out/demo/latest/demo.rrd`)
    OUT/summary.json   controller, goal, reached, final_position_error_m, falls, ...
    OUT/sim.log, OUT/daemon.log   the simulator's and the daemon's logs (with --memq
                       their log records, written the same way)

OUT is ``--out DIR``; by default a new ``out/demo/<UTC date-time>/`` per run, with
``out/demo/latest`` pointing at it (a run never overwrites another; from an explicit
``--out`` the previous run's outputs are removed first, and the demo says so). It
makes OUT only once its transport (and ``--viewer``'s viewer) started: a run that
cannot start says why in one line, exit code 1, and leaves OUT as it was. While it
runs it prints a line at each mode change (stand-up, balancing, walking, ...) and,
every ``PROGRESS_S`` seconds of simulated time, the trunk's x travelled (the
summary's ``distance_m``) and the daemon's estimate of the distance to the goal.

The run is bounded in simulated time by the goal's distance and turn
(``experiment.walk_time_bound``: the walk at half the speed), and goes on for
``experiment.AFTER_WALK_S`` after the walk ended so that a fall at the very end
counts. Exit code 0 when the walk succeeded: both processes behaved, no fall
(the simulator saw none and the daemon latched no FALL) and the daemon reported
the goal reached (its arrival tolerances, config/daemon.yaml
``goal_tolerance_m`` / ``goal_tolerance_deg``); 1 otherwise.
``reached`` is the daemon's own judgement from its estimate; the truth trunk's
distance from the goal is ``final_position_error_m`` / ``final_yaw_error_deg``
in the summary, reported but not part of the exit code. With --memq (no
network namespaces available) the simulator and the daemon run in this one
process over memq://, in lockstep (deterministic for a seed).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from lddaemon.core import transport
from lddaemon.core.logsetup import OneLineFormatter
from lddaemon.core.robot import REPO_ROOT
from lddaemon.harness.experiment import AFTER_WALK_S, WalkMonitor, WalkSender, walk_time_bound
from lddaemon.telemetry.recorder import TelemetryRecorder
from lddaemon.telemetry.viewer import VIEWER_PORT, ViewerError, spawn_viewer, viewer_url
from sim_robot.scenarios import load_scenario

# [s] of wall time the two processes get to start (imports, model compilation) before
# the simulated clock runs, on this shared 2-core machine with margin; only a safety
# net for a process that never publishes: the run is bounded in simulated time.
PROCESS_START_S = 20.0
# [s] a fallen robot is still recorded before the run stops (no point in waiting for
# the walk to end).
AFTER_FALL_S = 3.0
# [s] of simulated time between two progress lines while walking.
PROGRESS_S = 5.0
DEMO_ROOT = REPO_ROOT / "out" / "demo"
OUTPUTS = ("demo.rrd", "summary.json", "sim.log", "daemon.log")  # every run writes all four
# With --memq, each process's log file in OUT and its loggers: the logger of that name and
# those of its package (the daemon's modules log as "lddaemon" or by module name).
PROCESS_LOGS = {"daemon.log": ("lddaemon", "lddaemon.daemon"), "sim.log": ("sim_robot", "sim_robot")}


def parse_args(argv):
    p = argparse.ArgumentParser(prog="lddaemon-demo", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controller", default="LG-F/ID", help='one of the twelve, e.g. "HG-PD"')
    p.add_argument("--scenario", default="course", help="sim_robot scenario (config/scenarios)")
    p.add_argument("--goal", nargs=3, type=float, default=None, metavar=("X", "Y", "YAW_DEG"),
                   help="where to walk in W [m, m, deg] (default: the scenario's goal)")
    p.add_argument("--speed", type=float, default=0.08, help="desired speed [m/s] (the configured one)")
    p.add_argument("--seed", type=int, default=0, help="the simulator's random seed (sim-robot --seed)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="where to write (default: a new out/demo/<UTC date-time>/, "
                        "out/demo/latest points at it)")
    p.add_argument("--memq", action="store_true", help="one process over memq:// (lockstep)")
    p.add_argument("--viewer", action="store_true", help="also stream to a rerun viewer")
    return p.parse_args(argv)


def daemon_overrides(args) -> dict:
    return {"behaviour.auto_walk": False, "behaviour.speed_mps": args.speed, "controller": args.controller}


def goal_sender(args, tp: transport.Transport, monitor: WalkMonitor) -> WalkSender:
    """Sends the goal once the robot has balanced for a second."""
    return WalkSender(tp, monitor, tuple(args.goal), None, balance_s=1.0)


def sim_time_bound(args) -> float:
    """Simulated time [s] the run may take: stand-up, the walk to the goal, standing after."""
    return walk_time_bound(0.0, args.speed, tuple(args.goal), None)


class Progress:
    """Prints what the demo sees, so that a run is never silent: each mode change of the
    daemon (standing up, balancing, walking, ...) and, while walking, every ``PROGRESS_S``
    of simulated time, the truth trunk's x travelled (the summary's ``distance_m`` so far)
    and the daemon's estimated distance to the goal (``daemon_status_t.goal_distance``)."""

    def __init__(self, monitor: WalkMonitor, out=None):
        self.monitor, self.out = monitor, out or sys.stdout
        self.mode = ""
        self.next_walk_line = 0.0

    def poll(self) -> None:
        m = self.monitor
        s = m.status
        if s is None:
            return
        if s.mode_name != self.mode:
            self.mode = s.mode_name
            what = {"WAITING": "waiting for the robot", "STANDING_UP": "standing up",
                    "BALANCING": "balancing", "WALKING": "walking", "STOPPING": "stopping",
                    "SITTING": "sitting down", "LIMP": "limp", "SAFE": f"SAFE ({s.fault_names})"}
            self._line(what.get(self.mode, self.mode))
            self.next_walk_line = m.t + PROGRESS_S
        elif s.mode_name in ("WALKING", "STOPPING") and m.t >= self.next_walk_line:
            self.next_walk_line = m.t + PROGRESS_S
            self._line(f"walking: {m.distance:.2f} m travelled in x (distance_m), "
                       f"{s.goal_distance:.2f} m from the goal (daemon's estimate)")

    def _line(self, text: str) -> None:
        print(f"demo: t = {self.monitor.t:5.1f} s  {text}", file=self.out, flush=True)


def out_dir(requested: Path | None, root: Path | None = None, outputs=OUTPUTS) -> Path:
    """``--out`` as given, the previous run's ``outputs`` removed from it (saying which), so
    that it holds only the new run's; or a new time-stamped directory under ``root``
    (default out/demo) with ``root/latest`` pointing at it."""
    root = DEMO_ROOT if root is None else root
    if requested is not None:
        old = [name for name in outputs if (requested / name).exists()]
        if old:
            print(f"{root.name}: replacing the previous run's {', '.join(old)} in {requested}")
        for name in old:
            (requested / name).unlink()
        requested.mkdir(parents=True, exist_ok=True)
        return requested
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    out = root / stamp
    n = 1
    while out.exists():  # two runs in the same second
        n += 1
        out = root / f"{stamp}-{n}"
    out.mkdir(parents=True)
    latest = root / "latest"
    if latest.is_symlink() or not latest.exists():
        tmp = root / f".latest-{os.getpid()}"
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(out.name)
        tmp.replace(latest)  # atomic: a reader sees the old run or the new one
    return out


def run_over(monitor: WalkMonitor) -> bool:
    """The walk ended and the robot stood on for AFTER_WALK_S (a fall at the end counts),
    or it fell, once AFTER_FALL_S passed since the walk started (so the recording shows it)."""
    if monitor.walked and monitor.t >= monitor.walk_t1 + AFTER_WALK_S:
        return True
    return bool(monitor.falls) and monitor.t > (monitor.walk_t0 or 0.0) + AFTER_FALL_S


@dataclass
class RobotProcesses:
    """``sim-robot`` and ``lddaemon`` as two real processes (see :func:`robot_processes`)."""

    sim: subprocess.Popen
    daemon: subprocess.Popen
    clean_exit: bool = True  # after the context: both ended on SIGTERM with code 0

    def running(self) -> bool:
        return self.sim.poll() is None and self.daemon.poll() is None


@contextmanager
def robot_processes(args, url: str | None = None) -> Iterator[RobotProcesses]:
    """``sim-robot`` in real time (``args.scenario``, ``args.seed``) and ``lddaemon``
    (``args.controller``, :func:`daemon_overrides`) on ``url`` (default: the transport's
    own), their output in ``args.out``/sim.log and daemon.log. On leaving the context both
    get SIGTERM (SIGKILL after 10 s); ``clean_exit`` says whether both ended cleanly."""
    py = sys.executable
    url_args = [] if url is None else ["--url", url]
    sim_cmd = [py, "-m", "sim_robot", "--clock", "realtime", "--scenario", args.scenario,
               "--seed", str(args.seed), *url_args]
    sets = [f"--set={k}={v}" for k, v in daemon_overrides(args).items() if k != "controller"]
    daemon_cmd = [py, "-m", "lddaemon", "--controller", args.controller, *sets, *url_args]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    with open(args.out / "sim.log", "w") as sim_log, open(args.out / "daemon.log", "w") as daemon_log:
        procs = RobotProcesses(
            sim=subprocess.Popen(sim_cmd, stdout=sim_log, stderr=subprocess.STDOUT, env=env),
            daemon=subprocess.Popen(daemon_cmd, stdout=daemon_log, stderr=subprocess.STDOUT, env=env))
        try:
            yield procs
        finally:
            for proc in (procs.daemon, procs.sim):
                if proc.poll() is None:
                    proc.send_signal(signal.SIGTERM)
            for proc in (procs.daemon, procs.sim):
                try:
                    code = proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    code = -9
                if code not in (0, -signal.SIGTERM):
                    procs.clean_exit = False


def run_processes(args, tp: transport.Transport, monitor: WalkMonitor, recorder, progress) -> int:
    """Two real processes over udpm; returns 0 if both behaved."""
    sender = goal_sender(args, tp, monitor)
    with robot_processes(args) as procs:
        bound = sim_time_bound(args)
        # The simulated clock bounds the run; the wall clock only catches a process that
        # hangs before it publishes (real time: simulated and wall time advance alike).
        deadline = time.monotonic() + PROCESS_START_S + bound
        early_exit = False
        while time.monotonic() < deadline and monitor.t < bound and not run_over(monitor):
            recorder.poll(0.05)
            sender.poll()
            progress.poll()
            if not procs.running():
                print(f"demo: a process exited early; see {args.out}/*.log", file=sys.stderr)
                early_exit = True
                break
        recorder.poll(0.05)
    return 1 if early_exit or not procs.clean_exit else 0


def process_log(logger: str) -> str | None:
    """The file of :data:`PROCESS_LOGS` that the records of ``logger`` go to; None for the
    demo's own (harness, telemetry, the shared transport)."""
    for file, (name, package) in PROCESS_LOGS.items():
        if logger == name or logger.startswith(package + "."):
            return file
    return None


@contextmanager
def process_logs(out: Path) -> Iterator[None]:
    """The daemon's and the simulator's log records, logged in this process by --memq, go to
    ``out``/daemon.log and sim.log (:data:`PROCESS_LOGS`) from INFO on, one line each as
    their own processes write them (lddaemon.core.logsetup), not among the progress lines.
    Every other record is printed as before."""
    root = logging.getLogger()
    handlers: list[logging.Handler] = []
    if not root.handlers:
        # Without handlers logging's last resort printed WARNING and above on stderr; the
        # handlers added here would end that, so this one does it for the other records.
        rest = logging.StreamHandler(sys.stderr)
        rest.setLevel(logging.WARNING)
        rest.addFilter(lambda r: process_log(r.name) is None)
        handlers.append(rest)
    for file in PROCESS_LOGS:
        handler = logging.FileHandler(out / file, mode="w")
        handler.setFormatter(OneLineFormatter(journal=False))
        handler.addFilter(lambda r, file=file: process_log(r.name) == file)
        handlers.append(handler)
    loggers = [logging.getLogger(name) for name, _ in PROCESS_LOGS.values()]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.INFO)  # the level lddaemon and sim-robot log at by default
    for handler in handlers:
        root.addHandler(handler)
    try:
        yield
    finally:
        for handler in handlers:
            root.removeHandler(handler)
            handler.close()
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


def run_memq(args, tp: transport.Transport, monitor: WalkMonitor, recorder, progress) -> int:
    """Fallback without network namespaces: sim and daemon in this process, lockstep, their
    logs in ``args.out``/sim.log and daemon.log as with two processes."""
    from lddaemon.daemon.config import load_configs
    from lddaemon.harness.lockstep import lockstep_pair

    cfgs = load_configs("daemon", daemon_overrides(args))
    sender = goal_sender(args, tp, monitor)
    with process_logs(args.out):
        for _ in lockstep_pair(tp, cfgs, scenario=args.scenario, duration_s=sim_time_bound(args),
                               seed=args.seed):
            recorder.poll(0.0)
            sender.poll()
            progress.poll()
            if run_over(monitor):
                break
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.goal is None:
        args.goal = load_scenario(args.scenario).goal_pose
    if args.memq:
        # Chosen by --memq (make demo passes it when namespaces are unavailable, and says so).
        print("demo: --memq: simulator and daemon in this one process over memq:// (lockstep)")
        url = "memq://"
    else:
        url = transport.DEFAULT_URL
    # What can fail at start-up comes before the output directory is touched.
    try:
        tp = transport.Transport(url)
    except transport.TransportOpenError as e:  # its one line, as lddaemon and sim-robot print it
        print(f"demo: {e}", file=sys.stderr)
        return 1
    if args.viewer:
        try:
            spawn_viewer()  # or one already on VIEWER_PORT; the recorder streams to it
        except ViewerError as e:
            print(f"demo: --viewer: {e}", file=sys.stderr)
            tp.close()
            return 1
    args.out = out_dir(args.out)
    monitor = WalkMonitor(tp)
    recorder = TelemetryRecorder(tp, args.out / "demo.rrd", dashboard="overview",
                                 connect_url=viewer_url(VIEWER_PORT) if args.viewer else None)
    x, y, yaw = args.goal
    print(f"demo: {args.controller} on '{args.scenario}' to ({x:.3g}, {y:.3g}) m, {yaw:.3g} deg at "
          f"{args.speed:.2f} m/s ({'lockstep, memq' if args.memq else 'real time, two processes'})")
    print(f"demo: writing to {args.out}", flush=True)
    started = time.monotonic()
    progress = Progress(monitor)
    rc = (run_memq if args.memq else run_processes)(args, tp, monitor, recorder, progress)
    recorder.close()
    summary = monitor.summary(args.controller)
    # "reached" is absent when the goal was never sent (the robot never balanced).
    ok = rc == 0 and summary["falls"] == 0 and summary.get("reached", False)
    summary.update(scenario=args.scenario, seed=args.seed, transport=url, processes_ok=rc == 0,
                   success=bool(ok), wall_time_s=round(time.monotonic() - started, 1))
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    if ok:
        verdict = "goal reached"
    elif summary["falls"]:
        verdict = "FAILED: the robot fell"
    elif rc != 0:
        verdict = "FAILED: a process misbehaved"
    elif "reached" not in summary:
        verdict = "FAILED: the goal was never sent (the robot did not balance)"
    elif not summary["walk_ended"]:
        verdict = "FAILED: the walk did not end within the time bound"
    else:
        verdict = f"FAILED: goal not reached ({summary['walk_reason'] or 'no reason given'})"
    print(f"demo: {verdict}; wrote {args.out / 'demo.rrd'} and summary.json")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
