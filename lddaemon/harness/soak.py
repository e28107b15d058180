"""`make soak`: the robot walks back and forth in real time for a long time, measured.

Starts ``sim-robot`` (real time, flat ground) and ``lddaemon`` as two processes over
udpm, as the demo does (:func:`lddaemon.harness.demo.robot_processes`; run inside the
private network namespace, ``tools/netns``). Once the robot balances it sends goals on
LD_OPERATOR, alternately ``--distance`` ahead facing forward and back at the start
facing backward: (D, 0, 0 deg), (0, 0, 180 deg), (D, 0, 0 deg), ... Each goal is sent
when the walk to the previous one ended (the daemon reported it reached or abandoned
it) and the robot balanced for a second; a goal not ended within its time bound
(:func:`lddaemon.harness.experiment.walk_time_bound` for the leg's distance and turn)
is counted as timed out and the next one is sent at once. After ``--duration`` seconds
(default 1800) of wall time, or ``AFTER_FALL_S`` after a fall, it stops both processes.

Every ``--sample`` seconds it records the daemon's last ``daemon_status_t`` (mode,
faults, deadline misses, skipped ticks, compute p99, watchdog freezes, rejected
messages), the largest ``compute_ms`` of every status since the previous sample, the
resident set size (``VmRSS`` of ``/proc/<pid>/status``) of the simulator, the daemon and
the daemon's planner process, the simulator's truth trunk pose and the falls (truth
``fallen`` or the daemon's FALL latch, :class:`~lddaemon.harness.experiment.WalkMonitor`),
and the machine's load average. Every status also counts the rising edges of each fault
bit and the mode changes.

Writes ``OUT/soak.json`` (``summary``, ``samples``, ``legs``, ``mode_changes``) and the
two logs (OUT: ``--out DIR``, default a new ``out/soak/<UTC date-time>/`` with
``out/soak/latest`` pointing at it), and prints the summary. RSS growth per hour is the
least-squares slope of the samples taken after ``--warmup`` seconds (default 60: the
first replannings, the height map and the allocator's arenas settle in the first
minute); the growth from the first of them to the last is reported too.

Exit code 0 when the soak passed: no fall, both processes alive at the end (and both
exited cleanly on SIGTERM), at least one goal reached (a soak that never walked
measured nothing), and each process's RSS growth at most ``--max-rss-growth``
MiB per hour (default ``RSS_GROWTH_BOUND_MIB_PER_H``); 1 otherwise, with the reasons.
Deadline misses, compute times, watchdog freezes and fault edges are reported, not
judged: on a shared machine they measure the load as much as the daemon.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import ldlcm
import numpy as np
from ldlcm import daemon_status_t as S

from lddaemon.core import transport
from lddaemon.core.robot import REPO_ROOT
from lddaemon.daemon.supervisor import Fault
from lddaemon.harness.demo import out_dir, robot_processes
from lddaemon.harness.experiment import WALKING_MODES, WalkMonitor, WalkSender, walk_time_bound

DURATION_S = 1800.0  # [s] issue 17 item 8: 30 minutes
WARMUP_S = 60.0  # [s] of the run before the RSS is taken as its start
SAMPLE_S = 5.0  # [s] between two samples
PRINT_S = 60.0  # [s] between two progress lines
DISTANCE_M = 1.0  # [m] between the two goals
# [MiB/h] per process. A leak of one small object per control tick (~100 B at 100 Hz)
# grows a process by ~34 MiB/h; 20 MiB/h catches that and keeps a day's operation
# within ~0.5 GiB, while the RSS noise of a healthy Python process (pymalloc arenas
# taken and returned, a few MiB) stays below it over a run of ten minutes or more.
RSS_GROWTH_BOUND_MIB_PER_H = 20.0
BALANCE_S = 1.0  # [s] balancing before the next goal is sent
AFTER_FALL_S = 3.0  # [s] the run goes on after a fall (the logs show what followed)
SOAK_ROOT = REPO_ROOT / "out" / "soak"
OUTPUTS = ("soak.json", "sim.log", "daemon.log")
PROCESSES = ("sim", "daemon", "planner")  # the planner: the daemon's replanning child process


def parse_args(argv):
    p = argparse.ArgumentParser(prog="lddaemon-soak", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--duration", type=float, default=DURATION_S, help="wall time of the soak [s]")
    p.add_argument("--distance", type=float, default=DISTANCE_M, help="between the two goals [m]")
    p.add_argument("--controller", default="LG-F/ID", help='one of the twelve, e.g. "HG-PD"')
    p.add_argument("--speed", type=float, default=0.08, help="desired speed [m/s]")
    p.add_argument("--seed", type=int, default=0, help="the simulator's random seed")
    p.add_argument("--warmup", type=float, default=WARMUP_S,
                   help="wall time [s] before the RSS is taken as the start")
    p.add_argument("--sample", type=float, default=SAMPLE_S, help="between two samples [s]")
    p.add_argument("--max-rss-growth", type=float, default=RSS_GROWTH_BOUND_MIB_PER_H,
                   metavar="MIB_PER_H", help="bound on each process's RSS growth [MiB/h]")
    p.add_argument("--url", default=None, help=f"LCM URL (default: {transport.DEFAULT_URL})")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="where to write (default: a new out/soak/<UTC date-time>/)")
    args = p.parse_args(argv)
    args.scenario = "flat"  # robot_processes and daemon_overrides read these as the demo's
    for name in ("duration", "distance", "speed", "sample", "max_rss_growth"):
        if not getattr(args, name) > 0:
            p.error(f"--{name.replace('_', '-')} must be > 0, got {getattr(args, name)}")
    if args.warmup < 0:
        p.error(f"--warmup must be >= 0, got {args.warmup}")
    return args


def wrap_deg(a: float) -> float:
    """``a`` [deg] wrapped into [-180, 180)."""
    return (a + 180.0) % 360.0 - 180.0


# --- processes' memory ---------------------------------------------------------------------------

def rss_mib(pid: int) -> float | None:
    """Resident set size [MiB] of ``pid`` (``VmRSS`` of /proc/PID/status); None if it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0  # the kernel writes kB (KiB)
    except OSError:
        return None
    return None


def child_pids(pid: int) -> list[int]:
    """The children of ``pid`` (/proc/PID/task/*/children); [] if it is gone."""
    pids: list[int] = []
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/children") as f:
                pids += [int(c) for c in f.read().split()]
    except OSError:
        return []
    return pids


def process_pids(procs) -> dict[str, int | None]:
    """pid per name of PROCESSES (the planner: the daemon's child, None before it starts)."""
    children = child_pids(procs.daemon.pid)
    return {"sim": procs.sim.pid, "daemon": procs.daemon.pid, "planner": children[0] if children else None}


def rss_growth(samples: list[dict], name: str, warmup_s: float) -> dict:
    """RSS of process ``name`` after the warm-up: at its first and last sample [MiB], the
    growth between them [MiB] and the least-squares slope [MiB/h]; over the samples of the
    last pid seen (a restarted planner starts a series of its own). ``None`` values
    where fewer than two samples exist."""
    last_pid = next((s["pid"][name] for s in reversed(samples) if s["pid"][name] is not None), None)
    pts = [(s["t_s"], s["rss_mib"][name]) for s in samples
           if s["t_s"] >= warmup_s and s["pid"][name] == last_pid and s["rss_mib"][name] is not None]
    out = {"pids": len({s["pid"][name] for s in samples if s["pid"][name] is not None}),
           "start_mib": None, "end_mib": None, "growth_mib": None, "growth_mib_per_h": None,
           "samples": len(pts)}
    if len(pts) < 2 or pts[-1][0] <= pts[0][0]:
        return out
    t, rss = np.array(pts).T
    slope_mib_per_s = np.polyfit(t, rss, 1)[0]
    out.update(start_mib=round(float(rss[0]), 2), end_mib=round(float(rss[-1]), 2),
               growth_mib=round(float(rss[-1] - rss[0]), 2),
               growth_mib_per_h=round(float(slope_mib_per_s * 3600.0), 2))
    return out


# --- what the daemon reports ---------------------------------------------------------------------

@dataclass
class StatusLog:
    """Every LD_STATUS (its own subscription beside the monitor's): the worst compute time,
    the worst since the last :meth:`take_window_max`, fault rising edges by name, the mode
    changes ``[wall s, mode, faults]`` and the wall time of the first status."""

    tp: transport.Transport
    t0: float  # [s] monotonic wall time the soak started
    compute_max_ms: float = 0.0
    window_max_ms: float = 0.0
    fault_edges: dict[str, int] = field(default_factory=dict)
    mode_changes: list = field(default_factory=list)
    first_status_s: float | None = None
    last_status_s: float | None = None
    _faults: int = 0
    _mode: int | None = None

    def __post_init__(self):
        self.tp.subscribe(transport.CH_STATUS, ldlcm.daemon_status_t, on_message=self._on_status)

    def _on_status(self, s: ldlcm.daemon_status_t) -> None:
        now = time.monotonic() - self.t0
        if self.first_status_s is None:
            self.first_status_s = now
        self.last_status_s = now
        self.compute_max_ms = max(self.compute_max_ms, s.compute_ms)
        self.window_max_ms = max(self.window_max_ms, s.compute_ms)
        rising = s.faults & ~self._faults
        self._faults = s.faults
        for f in Fault:
            if rising & f.value:
                self.fault_edges[f.name] = self.fault_edges.get(f.name, 0) + 1
        if s.mode != self._mode:
            self._mode = s.mode
            self.mode_changes.append([round(now, 2), s.mode_name, s.fault_names])

    def take_window_max(self) -> float:
        m, self.window_max_ms = self.window_max_ms, 0.0
        return m


# --- the goals -----------------------------------------------------------------------------------

@dataclass
class Leg:
    """One goal: sent at ``t_sent`` [s, simulated], ended at ``t_end`` as ``result``
    ("reached", "abandoned", "timed out" or "running" at the end of the soak); the truth
    trunk's xy [m] in W when it was sent and when it ended."""

    goal: tuple[float, float, float]  # x [m], y [m], yaw [deg] in W
    seq: int
    bound_s: float = 0.0
    t_sent: float | None = None
    t_end: float | None = None
    result: str = "running"
    walk_reason: str = ""
    walked: bool = False  # the daemon was seen walking to this goal
    start_xy: tuple[float, float] | None = None
    end_xy: tuple[float, float] | None = None

    def distance_m(self) -> float:
        if self.start_xy is None or self.end_xy is None:
            return 0.0
        return math.hypot(self.end_xy[0] - self.start_xy[0], self.end_xy[1] - self.start_xy[1])


class GoalCycle:
    """Goals alternately ``distance`` ahead and back at the start, each sent when the
    walk to the previous one ended, or at once when that one ran past its time bound."""

    def __init__(self, tp: transport.Transport, monitor: WalkMonitor, distance_m: float,
                 speed_mps: float, log=print):
        self.tp, self.monitor, self.speed_mps, self.log = tp, monitor, speed_mps, log
        self.goals = ((distance_m, 0.0, 0.0), (0.0, 0.0, 180.0))
        self.legs: list[Leg] = []
        self.sender: WalkSender | None = None
        self._next(force=False)

    def _next(self, force: bool) -> None:
        """The next goal's sender; ``force``: send it now, whatever the mode."""
        leg = Leg(goal=self.goals[len(self.legs) % 2], seq=len(self.legs) + 1)
        self.legs.append(leg)
        self.sender = WalkSender(self.tp, self.monitor, leg.goal, None, BALANCE_S)
        if force:
            self.sender.send()

    def _xy(self) -> tuple[float, float]:
        q = self.monitor.truth.qpos
        return (round(float(q[0]), 4), round(float(q[1]), 4))

    def poll(self) -> None:
        m, leg = self.monitor, self.legs[-1]
        if m.truth is None or m.status is None:
            return
        if leg.t_sent is None:
            self.sender.poll()
            if not self.sender.sent:
                return
            leg.t_sent, leg.start_xy = m.t, self._xy()
            dx, dy = leg.goal[0] - leg.start_xy[0], leg.goal[1] - leg.start_xy[1]
            turn_deg = wrap_deg(leg.goal[2] - math.degrees(m.truth_yaw()))
            leg.bound_s = round(walk_time_bound(0.0, self.speed_mps, (math.hypot(dx, dy), 0.0, turn_deg),
                                                None), 1)
            self.log(f"goal {leg.seq} sent: ({leg.goal[0]:g}, {leg.goal[1]:g}) m, {leg.goal[2]:g} deg "
                     f"(bound {leg.bound_s:.0f} s)")
            return
        s = m.status
        # The status names the goal it works on: an end reported for the previous goal
        # (the daemon has not taken this one yet) is not this one's.
        mine = (abs(s.goal[0] - leg.goal[0]) < 1e-6 and abs(s.goal[1] - leg.goal[1]) < 1e-6
                and abs(wrap_deg(math.degrees(s.goal[2]) - leg.goal[2])) < 1e-6)
        leg.walked |= mine and s.mode in WALKING_MODES
        # Ended once it walked to it: the tick that takes a goal may still show the last end.
        ended = (leg.walked and mine and s.mode == S.BALANCING
                 and s.goal_state in (S.GOAL_REACHED, S.GOAL_ABANDONED))
        timed_out = m.t - leg.t_sent > leg.bound_s
        if not (ended or timed_out):
            return
        leg.t_end, leg.end_xy, leg.walk_reason = m.t, self._xy(), s.walk_reason
        if ended:
            leg.result = "reached" if s.goal_state == S.GOAL_REACHED else "abandoned"
        else:
            leg.result = "timed out"
        self.log(f"goal {leg.seq} {leg.result} after {leg.t_end - leg.t_sent:.1f} s at "
                 f"({leg.end_xy[0]:.3f}, {leg.end_xy[1]:.3f}) m"
                 + (f" ({leg.walk_reason})" if leg.walk_reason else ""))
        self._next(force=timed_out)
        if timed_out:
            self.poll()  # the next leg's start is now

    def finish(self) -> None:
        """The leg in progress at the end: where the trunk got to."""
        leg = self.legs[-1]
        if leg.t_sent is not None and leg.t_end is None and self.monitor.truth is not None:
            leg.end_xy = self._xy()

    def counts(self) -> dict:
        sent = [leg for leg in self.legs if leg.t_sent is not None]
        return {"goals_sent": len(sent),
                "goals_reached": sum(leg.result == "reached" for leg in sent),
                "goals_abandoned": sum(leg.result == "abandoned" for leg in sent),
                "goals_timed_out": sum(leg.result == "timed out" for leg in sent),
                "distance_m": round(sum(leg.distance_m() for leg in sent), 3)}


# --- the run -------------------------------------------------------------------------------------

def sample(t_s: float, procs, monitor: WalkMonitor, status_log: StatusLog, goals: GoalCycle) -> dict:
    """One row of the time series: wall time ``t_s`` [s] since the start."""
    s, q = monitor.status, monitor.truth
    pids = process_pids(procs)
    return {
        "t_s": round(t_s, 2),
        "sim_t_s": round(monitor.t, 2),
        "mode": s.mode_name if s else None,
        "faults": s.fault_names if s else None,
        "deadline_misses": int(s.deadline_misses) if s else None,
        "skipped_ticks": int(s.skipped_ticks) if s else None,
        "compute_p99_ms": round(float(s.compute_p99_ms), 3) if s else None,
        "compute_max_ms": round(status_log.take_window_max(), 3) if s else None,
        "watchdog_freezes": int(s.watchdog_freezes) if s else None,
        "rejected_messages": int(s.rejected_messages) if s else None,
        "pid": pids,
        "rss_mib": {name: None if pid is None else rss_mib(pid) for name, pid in pids.items()},
        "trunk_xy_yaw": ([round(float(q.qpos[0]), 4), round(float(q.qpos[1]), 4),
                          round(math.degrees(monitor.truth_yaw()), 2)] if q else None),
        "falls": monitor.falls,
        "load_1min": round(os.getloadavg()[0], 2),
        **{k: v for k, v in goals.counts().items() if k in ("goals_sent", "goals_reached")},
    }


def soak(args, log=print) -> dict:
    """Run the soak (both processes, ``args.duration`` s) and return soak.json's content."""
    tp = transport.Transport(args.url or transport.DEFAULT_URL)
    t0 = time.monotonic()
    monitor = WalkMonitor(tp)
    status_log = StatusLog(tp, t0)
    goals = GoalCycle(tp, monitor, args.distance, args.speed,
                      log=lambda text: log(f"soak: t = {time.monotonic() - t0:6.1f} s  {text}"))
    samples: list[dict] = []
    alive_at_end, fall_s = True, None
    try:
        with robot_processes(args, args.url) as procs:
            next_sample = next_print = 0.0
            while (now := time.monotonic() - t0) < args.duration:
                tp.drain(0.05)
                goals.poll()
                if now >= next_sample:
                    next_sample += args.sample
                    samples.append(sample(now, procs, monitor, status_log, goals))
                    if now >= next_print:
                        next_print += PRINT_S
                        log(progress_line(samples[-1]))
                if not procs.running():
                    log(f"soak: t = {now:6.1f} s  a process exited; see {args.out}/*.log")
                    break
                if monitor.falls and fall_s is None:
                    fall_s = now
                    log(f"soak: t = {now:6.1f} s  the robot fell")
                if fall_s is not None and now > fall_s + AFTER_FALL_S:
                    break
            tp.drain(0.0)
            samples.append(sample(time.monotonic() - t0, procs, monitor, status_log, goals))
            alive_at_end = procs.running()
    finally:
        tp.close()
    goals.finish()
    return report(args, samples, monitor, status_log, goals, alive_at_end, procs.clean_exit,
                  time.monotonic() - t0)


def report(args, samples, monitor, status_log, goals, alive_at_end, clean_exit, wall_s) -> dict:
    """soak.json: the summary with its verdict, derived from the measurements, and the series."""
    s = monitor.status
    rss = {name: rss_growth(samples, name, args.warmup) for name in PROCESSES}
    status_s = ((status_log.last_status_s or 0.0) - (status_log.first_status_s or 0.0))
    misses = int(s.deadline_misses) if s else 0
    loads = [r["load_1min"] for r in samples]
    summary = {
        "controller": args.controller, "scenario": args.scenario, "seed": args.seed,
        "duration_s": args.duration, "wall_time_s": round(wall_s, 1),
        **goals.counts(),
        "falls": monitor.falls,
        "deadline_misses": misses,
        # Over the time the daemon published (from its first status to its last).
        "deadline_misses_per_h": round(misses / status_s * 3600.0, 1) if status_s > 0 else None,
        "skipped_ticks": int(s.skipped_ticks) if s else 0,
        "ticks": int(s.tick) if s else 0,
        "compute_max_ms": round(status_log.compute_max_ms, 3),
        "compute_p99_ms_max": max((r["compute_p99_ms"] for r in samples if r["compute_p99_ms"] is not None),
                                  default=None),
        "compute_p99_ms_end": round(float(s.compute_p99_ms), 3) if s else None,
        "watchdog_freezes": int(s.watchdog_freezes) if s else 0,
        "rejected_messages": int(s.rejected_messages) if s else 0,
        "fault_edges": dict(sorted(status_log.fault_edges.items())),
        "safe_entries": sum(m[1] == "SAFE" for m in status_log.mode_changes),
        "final_mode": s.mode_name if s else "none",
        "rss": rss,
        "rss_warmup_s": args.warmup,
        "max_rss_growth_mib_per_h": args.max_rss_growth,
        "load_1min": ({"min": min(loads), "mean": round(sum(loads) / len(loads), 2), "max": max(loads)}
                      if loads else None),
        "processes_alive": alive_at_end,
        "processes_clean_exit": clean_exit,
    }
    failures = []
    if monitor.falls:
        failures.append(f"{monitor.falls} fall(s)")
    if not alive_at_end:
        failures.append("a process died")
    elif not clean_exit:
        failures.append("a process did not exit cleanly on SIGTERM")
    if summary["goals_reached"] == 0:
        failures.append("no goal reached")
    for name in PROCESSES:
        g = rss[name]["growth_mib_per_h"]
        if g is None and name != "planner":  # the planner may not have run long enough
            failures.append(f"{name} RSS growth not measured (fewer than 2 samples after the warm-up)")
        elif g is not None and g > args.max_rss_growth:
            failures.append(f"{name} RSS grew {g:.1f} MiB/h > {args.max_rss_growth:g}")
    summary.update(ok=not failures, failures=failures)
    return {"summary": summary, "samples": samples, "legs": [vars(leg) for leg in goals.legs],
            "mode_changes": status_log.mode_changes}


def progress_line(r: dict) -> str:
    rss = ", ".join(f"{k} {v:.1f}" for k, v in r["rss_mib"].items() if v is not None)
    return (f"soak: t = {r['t_s']:6.1f} s  {r['mode']}, goals {r['goals_sent']} sent / "
            f"{r['goals_reached']} reached, falls {r['falls']}, deadline misses {r['deadline_misses']}, "
            f"compute max {r['compute_max_ms']} ms, RSS [MiB] {rss}, load {r['load_1min']:.1f}")


def summary_text(summary: dict) -> str:
    """The summary for people, one item a line."""
    lines = [f"goals: {summary['goals_sent']} sent, {summary['goals_reached']} reached, "
             f"{summary['goals_abandoned']} abandoned, {summary['goals_timed_out']} timed out; "
             f"{summary['distance_m']:.2f} m walked (truth, start to end of each goal)",
             f"falls: {summary['falls']}",
             f"deadline misses: {summary['deadline_misses']} ({summary['deadline_misses_per_h']} per hour) "
             f"of {summary['ticks']} ticks; skipped ticks {summary['skipped_ticks']}",
             f"compute: worst {summary['compute_max_ms']} ms, p99 {summary['compute_p99_ms_end']} ms "
             f"at the end (highest p99 sampled {summary['compute_p99_ms_max']} ms)"]
    for name, g in summary["rss"].items():
        if g["start_mib"] is None:
            lines.append(f"RSS {name}: not measured ({g['samples']} samples after the warm-up)")
        else:
            lines.append(f"RSS {name}: {g['start_mib']} MiB after {summary['rss_warmup_s']:g} s, "
                         f"{g['end_mib']} MiB at the end ({g['growth_mib']:+} MiB), "
                         f"{g['growth_mib_per_h']:+} MiB/h (bound {summary['max_rss_growth_mib_per_h']:g})"
                         + (f", {g['pids']} pids" if g["pids"] > 1 else ""))
    lines += [f"watchdog freezes: {summary['watchdog_freezes']}",
              f"fault edges: {summary['fault_edges'] or 'none'}; "
              f"SAFE entered {summary['safe_entries']} times",
              f"load average (1 min): {summary['load_1min']}",
              f"processes: alive at the end {summary['processes_alive']}, "
              f"clean exit {summary['processes_clean_exit']}"]
    return "\n".join("soak: " + ln for ln in lines)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    args.out = out_dir(args.out, SOAK_ROOT, OUTPUTS)
    print(f"soak: {args.controller} on flat ground, goals ({args.distance:g}, 0, 0 deg) and (0, 0, 180 deg) "
          f"in turn, {args.duration:g} s in real time, two processes; writing to {args.out}", flush=True)
    result = soak(args, log=lambda text: print(text, flush=True))
    (args.out / "soak.json").write_text(json.dumps(result, indent=1) + "\n")
    summary = result["summary"]
    print(summary_text(summary))
    verdict = "passed" if summary["ok"] else "FAILED: " + "; ".join(summary["failures"])
    print(f"soak: {verdict}; wrote {args.out / 'soak.json'}")
    return 0 if summary["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
