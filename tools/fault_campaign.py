"""Fault campaign: inject each fault into the running system and record the reaction.

    tools/netns .venv/bin/python tools/fault_campaign.py            # everything (~5-8 min)
    tools/netns .venv/bin/python tools/fault_campaign.py --only 1a 5 7
    tools/netns .venv/bin/python tools/fault_campaign.py --list

The system is the real one: ``python -m sim_robot`` (real time) and
``python -m lddaemon`` (100 Hz) as processes over udpm inside the network
namespace (lddaemon.harness.rig.Rig), the robot standing (BALANCING) or walking
(``lddaemon ctl start``). Link faults go through lddaemon.harness.rig.LinkRelay, a
relay between the daemon's URL and the simulator's that can cut, lose, delay
or rewrite one channel at a known instant. Faults whose outcome depends on
*which* tick sees a single corrupted message (VICON jumps) run in lockstep in
one process (lddaemon.harness.lockstep.lockstep_pair over memq://), which makes them
deterministic; start-up configuration faults need no robot at all.

For every fault it records (out/fault_campaign.json, and a Markdown table,
also printed): whether and how it was detected (fault flag / mode in
daemon_status_t, the log line), the time from the injection to the safe
reaction [ms], whether the robot fell (SIM_TRUTH ``fallen``), whether the
daemon process survived, and whether and how the system recovered when the
fault cleared (by itself, or by ``lddaemon ctl``). Each row also carries the
expected reaction (docs/faults.md, the fault model) and a verdict: ``ok``,
``BUG`` (a crash, a fall or a wrong reaction), ``GAP`` (not detected, or detected
without the expected reaction) or ``ERROR`` (the injection did not happen). The cases
only measure; ``judge`` (one function per kind of case, ``JUDGES``) derives "detected"
and the verdict from the measurements, also when the tables are rendered again from a
stored JSON:

    .venv/bin/python tools/fault_campaign.py --table-from out/fault_campaign.json
    .venv/bin/python tools/fault_campaign.py --update-doc out/fault_campaign.json   # docs/faults.md
    tools/netns .venv/bin/python tools/fault_campaign.py --only 8 \
        --merge docs/fault_campaign.json                     # re-run rows into a full campaign

Times are host monotonic time measured in this process: injection = the
instant this process signalled, cut the link or published the packet;
reaction = the receive time of the first LD_STATUS / SIM_TRUTH / LD_STATE
showing it. The machine has 2 shared cores: real-time numbers are noisy (the
campaign's baseline row measures how often the loaded machine alone makes the
state stale or the robot freeze).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import ldlcm
from ldlcm import daemon_status_t as S
from ldlcm import operator_command_t as Op
from ldlcm import robot_state_t as RS

from lddaemon.core import protocol, transport
from lddaemon.core.robot import CONFIG_DIR, REPO_ROOT
from lddaemon.daemon.supervisor import SAFE_FAULTS, fault_names
from lddaemon.harness.rig import (
    HEALTHY_MODES,
    MALFORMED_KINDS,
    NS,
    Mark,
    Rig,
    RigOptions,
    daemon_proc,
    malformed_packet,
    status_line,
    tick_rate_hz,
    wait_until,
)

OUT = REPO_ROOT / "out" / "fault_campaign.json"
PORT0 = 21000  # udpm ports below the ephemeral range (lddaemon.harness.rig.ROBOT_PORT_OFFSET)
WALK_SETTLE_S = 2.0  # [s] walking before the injection: mid-gait, past the first step
RECOVER_S = 10.0  # [s] allowed for recovery after the fault clears
CONFIG_TIMEOUT_S = 60.0
# [N m] the weak motors of 8c: standing needs ~0.2-0.4 N m at the knees and hips (2.7 kg on
# four legs), so 0.15 cannot hold the robot up.
WEAK_TORQUE_NM = 0.15
# More mode changes than this while VICON is out is flapping (SAFE <-> STANDING_UP, bug F4):
# one outage is SAFE, and back; 3 leaves room for one spontaneous SAFE of the loaded machine.
MAX_OUTAGE_MODE_CHANGES = 3
# [-] the flood (5f) may slow the loop to this fraction of its rate in the second before it
# (the loaded machine alone moves the rate by ~10%; a loop stuck in drain drops far below).
FLOOD_RATE_FRACTION = 0.8
# [s] after the robot first reports UNDERVOLTAGE, for the daemon to show it and end the walk
UNDERVOLTAGE_REACTION_S = 5.0
UNDERVOLTAGE_WAIT_S = 20.0  # [s] from the walk's start, for the battery of 8a to run low
UNDERVOLTAGE_SUSTAIN_S = 0.2  # [s] the robot's flag held this long is the battery low, not a sag
# [s] after the walk ended, for the daemon to sit the robot down and go limp (the sit-down
# takes behaviour.sit_s; the rest is margin for the loaded machine)
UNDERVOLTAGE_LIMP_S = 10.0


@dataclass
class Result:
    """One row of the campaign (see the module docstring)."""

    id: str
    fault: str
    phase: str  # standing | walking | start-up | -
    method: str  # udpm (real time, processes) | udpm+relay | lockstep (memq) | process
    expected: str
    detected: bool | None = None
    detection: str = ""  # fault flags / mode / robot flag that showed it
    log_line: str = ""
    reaction_ms: float | None = None  # injection -> safe reaction
    reaction: str = ""  # what counted as the safe reaction
    fell: bool | None = None
    daemon_survived: bool | None = None
    recovered: bool | None = None
    recovery: str = ""
    verdict: str = ""
    notes: str = ""
    measured: dict = field(default_factory=dict)
    # Which judge (JUDGES) derives ``detected`` and ``verdict`` from the measurements, and
    # the facts it went by: the case functions measure, they never set a verdict.
    kind: str = ""
    why: str = ""


# --- observation helpers ----------------------------------------------------------------------------

def ms_since(m: Mark, t_ns: int) -> float:
    return round((t_ns - m.t_ns) / 1e6, 1)


def _first(items: Callable[[], list], start: int, pred: Callable, timeout_s: float):
    """(receive time [ns], message) of the first of ``items()[start:]`` satisfying ``pred``,
    waiting up to ``timeout_s`` for it to arrive, or None."""
    deadline = time.monotonic() + timeout_s
    while True:
        got = items()
        for i in range(start, len(got)):
            if pred(got[i][1]):
                return got[i]
        start = len(got)
        if time.monotonic() > deadline:
            return None
        time.sleep(0.01)


def first_sustained_state(rig: Rig, pred: Callable, sustain_s: float, timeout_s: float):
    """(receive time [ns], message) of the first robot state, since the rig started, that
    begins a run of states all satisfying ``pred`` for at least ``sustain_s`` [s], waiting up
    to ``timeout_s`` for one; or None."""
    deadline = time.monotonic() + timeout_s
    run, i = None, 0  # the run in progress, and the next state to look at
    while True:
        states = rig.listener.states
        for t, st in states[i:]:
            if not pred(st):
                run = None
            elif run is None:
                run = (t, st)
            elif t - run[0] >= sustain_s * NS:
                return run
        i = len(states)
        if time.monotonic() > deadline:
            return None
        time.sleep(0.05)


def foreign_refused_since(rig: Rig, m: Mark) -> int:
    """Commands the robot refused as another session's since the mark (robot_state_t.foreign_commands)."""
    states = rig.listener.states[m.states:]
    return states[-1][1].foreign_commands - states[0][1].foreign_commands if len(states) > 1 else 0


def first_status(rig: Rig, m: Mark, pred: Callable, timeout_s: float, after: int | None = None):
    """The first status after the mark (or after index ``after``) satisfying ``pred``, or None."""
    return _first(lambda: rig.listener.statuses, m.statuses if after is None else after, pred, timeout_s)


def first_truth(rig: Rig, m: Mark, pred: Callable, timeout_s: float):
    return _first(lambda: rig.listener.truths, m.truths, pred, timeout_s)


def first_state(rig: Rig, m: Mark, pred: Callable, timeout_s: float):
    return _first(lambda: rig.listener.states, m.states, pred, timeout_s)


def flags_since(rig: Rig, m: Mark, end: int | None = None) -> list[str]:
    """Fault names that started after the mark (in order of first appearance)."""
    seen: list[str] = []
    prev = rig.listener.statuses[m.statuses - 1][1].faults if m.statuses else 0
    for _, st in rig.listener.statuses[m.statuses:end]:
        for name in fault_names(st.faults & ~prev).split(","):
            if name and name not in seen:
                seen.append(name)
        prev = st.faults
    return seen


def modes_since(rig: Rig, m: Mark, limit: int = 8) -> str:
    """Mode sequence after the mark, runs collapsed (``A > B > ... (n mode changes)``)."""
    seq: list[str] = []
    for _, st in rig.listener.statuses[m.statuses:]:
        if not seq or seq[-1] != st.mode_name:
            seq.append(st.mode_name)
    text = " > ".join(seq[:limit])
    if len(seq) > limit:
        text += f" > ... ({len(seq) - 1} mode changes)"
    return text


def mode_changes_since(rig: Rig, m: Mark) -> int:
    n, prev = 0, None
    for _, st in rig.listener.statuses[m.statuses:]:
        n += prev is not None and st.mode != prev
        prev = st.mode
    return n


def fell_since(rig: Rig, m: Mark) -> bool:
    return any(tr.fallen for _, tr in rig.listener.truths[m.truths:])


def frozen_truths_since(rig: Rig, m: Mark) -> int:
    n, prev = 0, False
    for _, tr in rig.listener.truths[m.truths:]:
        n += bool(tr.frozen and not prev)
        prev = bool(tr.frozen)
    return n


def log_line(text: str, *needles: str) -> str:
    """The first line of ``text`` holding every needle (without its timestamp, the checkout's
    path as ``<repo>``: the doc reads the same from any clone), else ''."""
    for line in text.splitlines():
        if all(n in line for n in needles):
            line = line.split(" ", 1)[1] if line[:4].isdigit() else line
            return line.replace(str(REPO_ROOT), "<repo>")
    return ""


def fault_line(text: str) -> str:
    """The first ``fault started`` line naming more than DEADLINE (the loaded machine's), else ''."""
    for line in text.splitlines():
        _, sep, names = line.partition("fault started: ")
        if sep and set(names.split(",")) - {"DEADLINE"}:
            return line.split(" ", 1)[1] if line[:4].isdigit() else line
    return ""


def daemon_log_since(rig: Rig, m: Mark) -> str:
    return rig.daemon.log_text(m.daemon_log)


def sim_log_since(rig: Rig, m: Mark) -> str:
    return rig.sim.log_text(m.sim_log)


def wait_healthy(rig: Rig, timeout_s: float, modes=HEALTHY_MODES) -> int | None:
    return rig.wait_healthy(timeout_s, modes)


def recover(rig: Rig, clear_ns: int, res: Result, timeout_s: float = RECOVER_S,
            walking: bool = False, allow_ctl: bool = True) -> None:
    """Fill ``res.recovered`` / ``res.recovery``: by itself, else after ``lddaemon ctl reset``
    (then stand), within ``timeout_s`` of ``clear_ns``."""
    when = wait_healthy(rig, timeout_s)
    if when is not None:
        st = rig.listener.last_status()
        res.recovered = True
        res.recovery = (f"automatic, {st.mode_name} after {(when - clear_ns) / 1e6:.0f} ms" if when > clear_ns
                        else f"automatic, {st.mode_name} (healthy again before the fault cleared)")
        if walking and st.mode != S.WALKING:
            res.recovery += " (the walk needs `lddaemon ctl start`)"
        return
    if not allow_ctl or not (rig.daemon.alive() and rig.sim.alive()):
        res.recovered = False
        res.recovery = f"no (after {timeout_s:.0f} s: {status_line(rig.listener.last_status())})"
        return
    t = time.monotonic_ns()
    rig.operator(Op.RESET)
    time.sleep(0.2)
    rig.operator(Op.STAND)
    when = wait_healthy(rig, timeout_s)
    if when is not None:
        res.recovered = True
        res.recovery = (f"by `lddaemon ctl reset` + `stand`: {rig.listener.last_status().mode_name} "
                        f"after {(when - t) / 1e6:.0f} ms")
    else:
        res.recovered = False
        tr = rig.listener.last_truth()
        res.recovery = (f"no, not even after `ctl reset` + `stand` "
                        f"({status_line(rig.listener.last_status())}; robot "
                        f"{'fallen' if tr and tr.fallen else 'up'}{', frozen' if tr and tr.frozen else ''})")


# --- the campaign's rigs ---------------------------------------------------------------------------

class Campaign:
    """Owns the rigs (reused while healthy) and the results."""

    def __init__(self, workdir: Path):
        self.workdir = workdir
        self.port = PORT0
        self.rig: Rig | None = None
        self.rig_key = None
        self.results: list[Result] = []
        self.n_rigs = 0
        self.healthy_before = True  # the last get_rig found the system healthy before the injection

    def _url(self) -> str:
        self.port += 1
        return transport.udpm_url(self.port)

    def close_rig(self) -> None:
        if self.rig is not None:
            self.rig.close()
        self.rig, self.rig_key = None, None

    def get_rig(self, options: RigOptions, phase: str = "standing", fresh: bool = False,
                retried: bool = False) -> Rig:
        """A rig with ``options``, healthy and in ``phase`` (standing: BALANCING; walking: 2 s
        into a walk). Reused from the previous fault when it has the same options and is
        healthy; else a new one."""
        key = repr(options)
        rig = self.rig
        # A walk on a daemon that has walked before: START after STOP crashes it (bug 1,
        # docs/faults.md; case 10a), so every walking case gets a daemon of its own.
        fresh = fresh or (phase == "walking" and rig is not None and rig.walked)
        if rig is not None and (fresh or key != self.rig_key or wait_healthy(rig, 8.0) is None):
            self.close_rig()
            rig = None
        if rig is not None and rig.listener.last_status().mode in (S.WALKING, S.STOPPING):
            rig.operator(Op.STOP)
            if first_status(rig, rig.mark(), lambda st: st.mode == S.BALANCING, 15.0) is None \
                    or wait_healthy(rig, 5.0, (S.BALANCING,)) is None:
                self.close_rig()
                rig = None
        if rig is None:
            self.n_rigs += 1
            rig = Rig(self._url(), self.workdir / f"rig{self.n_rigs}", options)
            rig.start()
            self.rig, self.rig_key = rig, key
            if wait_healthy(rig, 10.0) is None:
                raise RuntimeError(f"a fresh rig is not healthy: {status_line(rig.listener.last_status())}")
        if phase == "walking":
            rig.walk()
            time.sleep(WALK_SETTLE_S)
        # Inject only into a healthy system (the loaded machine stalls it now and then, and
        # a walk can end in a fall by itself): else once more on a fresh rig.
        self.healthy_before = wait_healthy(
            rig, 10.0, (S.WALKING,) if phase == "walking" else (S.BALANCING,)) is not None
        if not self.healthy_before and not retried:
            print(f"        (not healthy before the injection: {status_line(rig.listener.last_status())}; "
                  "again on a fresh rig)", flush=True)
            return self.get_rig(options, phase, fresh=True, retried=True)
        return rig


def common(res: Result, rig: Rig, m: Mark, c: Campaign | None = None) -> None:
    """Fell / survived / flags seen after the mark."""
    if c is not None and not c.healthy_before:
        res.measured["unhealthy_before_injection"] = True
    res.fell = fell_since(rig, m)
    res.daemon_survived = rig.daemon.alive()
    res.measured.setdefault("flags_seen", flags_since(rig, m))
    res.measured.setdefault("modes", modes_since(rig, m))


# --- faults -------------------------------------------------------------------------------------------

EXPECT_STALE = ("STALE_STATE -> SAFE (walking: the swing foot set down on the plan first; then the damped "
                "hold of the last posture) within 3 ticks of the last state; resume the interrupted mode "
                "if back within 0.5 s, else stand up again")


def f_baseline(c: Campaign) -> list[Result]:
    """No fault: how often the loaded machine alone makes the state stale or the robot freeze."""
    out = []
    for phase in ("standing", "walking"):
        res = Result("0" + ("a" if phase == "standing" else "b"), "baseline, no fault (10 s)", phase,
                     "udpm+relay", "no fault flag, no SAFE, no freeze, no fall")
        rig = c.get_rig(RigOptions(relay=True), phase)
        m = rig.mark()
        time.sleep(10.0)
        sts = rig.statuses_since(m)
        common(res, rig, m, c)
        safe_entries = sum(1 for (_, a), (_, b) in zip(sts, sts[1:], strict=False)
                           if b.mode == S.SAFE and a.mode != S.SAFE)
        res.measured.update(
            tick_rate_hz=round(tick_rate_hz(sts), 2), safe_entries=safe_entries,
            deadline_misses=sts[-1][1].deadline_misses - sts[0][1].deadline_misses,
            robot_freezes=frozen_truths_since(rig, m),
            max_state_age_ms=round(max(st.state_age_ms for _, st in sts), 1),
            relay_forwarded=dict(rig.relay.forwarded))
        res.kind = "baseline"
        res.detection = (f"{safe_entries} spontaneous SAFE entries, {res.measured['robot_freezes']} "
                         f"robot freezes, flags {','.join(res.measured['flags_seen']) or '-'}")
        res.daemon_survived = rig.daemon.alive()
        res.notes = "calibration: what the loaded 2-core machine does without any injected fault"
        out.append(res)
    return out


def _stale_reaction(rig: Rig, m: Mark, res: Result, timeout_s: float = 5.0) -> None:
    hit = first_status(rig, m, lambda st: st.mode == S.SAFE and st.faults & S.STALE_STATE, timeout_s)
    res.measured["safe_with_stale_state"] = hit is not None
    if hit is not None:
        res.reaction_ms = ms_since(m, hit[0])
        res.detection = f"STALE_STATE, mode SAFE (state age {hit[1].state_age_ms:.0f} ms)"
        res.reaction = "first SAFE status"
    else:
        res.detection = "no SAFE status with STALE_STATE"


def f_sim_pause(c: Campaign, case_id: str, phase: str, stall_s: float) -> Result:
    res = Result(case_id, f"state stream stops: simulator SIGSTOP {stall_s * 1e3:.0f} ms, then SIGCONT",
                 phase, "udpm", EXPECT_STALE)
    rig = c.get_rig(RigOptions(), phase)
    m = rig.mark()
    rig.sim.send(signal.SIGSTOP)
    try:
        _stale_reaction(rig, m, res, timeout_s=stall_s + 2.0)
        time.sleep(max(0.0, stall_s - (time.monotonic_ns() - m.t_ns) / NS))
    finally:
        rig.sim.send(signal.SIGCONT)
    clear = time.monotonic_ns()
    res.log_line = log_line(daemon_log_since(rig, m), "fault started", "STALE_STATE")
    if phase == "walking" and stall_s < 0.5:
        hit = first_status(rig, m, lambda st: st.mode == S.WALKING, 5.0,
                           after=len(rig.listener.statuses) - 1)
        res.measured["resumed_walking"] = hit is not None
    recover(rig, clear, res, walking=phase == "walking")
    common(res, rig, m, c)
    res.kind = "stale_state"
    # The stopped simulator is the robot's clock too: the robot itself does not move meanwhile.
    res.notes = ("the simulator is the robot's clock: while it is stopped the robot does "
                 "not move, so this tests the host side")
    return res


def f_sim_kill(c: Campaign) -> Result:
    res = Result("1d", "state stream stops: simulator SIGKILL; a new simulator started 1 s later",
                 "standing", "udpm", EXPECT_STALE + "; the new robot (sitting, LIMP) is stood up again")
    rig = c.get_rig(RigOptions(), "standing", fresh=True)
    m = rig.mark()
    rig.sim.popen.kill()
    _stale_reaction(rig, m, res)
    res.log_line = log_line(daemon_log_since(rig, m), "fault started", "STALE_STATE")
    time.sleep(1.0)
    st = rig.listener.last_status()
    res.measured["mode_1s_after_kill"] = st.mode_name
    rig.sim.kill()
    m2 = rig.mark()
    rig.start_sim()
    recover(rig, m2.t_ns, res, timeout_s=30.0)
    res.fell = fell_since(rig, m2)  # the new robot starts sitting: count only after it stood
    res.daemon_survived = rig.daemon.alive()
    res.measured["flags_seen"] = flags_since(rig, m)
    res.measured["modes"] = modes_since(rig, m)
    res.kind = "stale_state"
    c.close_rig()
    return res


def f_command_burst(c: Campaign, case_id: str, phase: str, burst_s: float) -> Result:
    below = burst_s < 0.05
    expected = ("nothing: shorter than the robot's 50 ms watchdog" if below else
                "robot FROZEN 50 ms (+1 servo tick) after the last command reached it; the daemon "
                "shows ROBOT_FROZEN and re-enables the robot when the link is back")
    res = Result(case_id, f"command link loss burst {burst_s * 1e3:.0f} ms (every LD_COMMAND dropped)",
                 phase, "udpm+relay", expected)
    rig = c.get_rig(RigOptions(relay=True), phase)
    m = rig.mark()
    rig.relay.cut(transport.CH_COMMAND, burst_s)
    time.sleep(burst_s)
    clear = time.monotonic_ns()
    frozen = first_truth(rig, m, lambda tr: tr.frozen, 0.5 if below else 2.0)
    daemon_saw = first_status(rig, m, lambda st: st.faults & S.ROBOT_FROZEN, 0.5 if below else 2.0)
    res.measured["robot_frozen"] = frozen is not None
    if frozen is not None:
        res.reaction_ms = ms_since(m, frozen[0])
        res.reaction = "robot FROZEN (SIM_TRUTH)"
    if daemon_saw is not None:
        res.measured["daemon_saw_frozen_ms"] = ms_since(m, daemon_saw[0])
        res.log_line = log_line(daemon_log_since(rig, m), "fault started", "ROBOT_FROZEN")
    last_fwd = rig.relay.faults[transport.CH_COMMAND].last_before_cut_ns
    if frozen is not None and last_fwd:
        res.measured["frozen_ms_after_last_delivered_command"] = round((frozen[0] - last_fwd) / 1e6, 1)
    res.measured["daemon_saw_frozen"] = daemon_saw is not None
    res.measured["below_watchdog"] = below
    if below:
        res.detection = ("robot froze: " + ("yes" if frozen else "no")
                         + ("; daemon showed ROBOT_FROZEN" if daemon_saw else ""))
    else:
        res.detection = ("ROBOT_FROZEN (robot_state_t FROZEN), mode unchanged" if daemon_saw
                         else "the daemon never showed ROBOT_FROZEN")
    recover(rig, clear, res, walking=phase == "walking")
    common(res, rig, m, c)
    res.measured["robot_freezes"] = frozen_truths_since(rig, m)
    res.kind = "command_burst"
    if below and frozen is not None:
        res.notes = "froze although the burst was shorter than the watchdog (load: see baseline)"
    if not below and phase == "walking":
        hit = first_status(rig, m, lambda st: st.mode == S.WALKING, 1.0,
                           after=len(rig.listener.statuses) - 1)
        res.measured["still_walking"] = hit is not None
    return res


# Issue 17 item 4: the walk goes on at WALK_ON_LOSS either way (or 20 ms + 5 ms jitter), or the
# daemon stops it safely first; at MUST_NOTICE_LOSS the daemon must notice the link (stand or
# sit) and the robot never fall.
WALK_ON_LOSS = 0.2
MUST_NOTICE_LOSS = 0.6
LINK_RUN_S = 8.0  # [s] of the lossy or slow link, from 2 s into a walk
LINK_FAULT_BITS = S.LINK_DEGRADED | S.LINK_LOST
# Modes in which a walk has ended (SAFE has not: a short stall resumes it).
WALK_ENDED_MODES = (S.BALANCING, S.SITTING, S.LIMP, S.STANDING_UP)


def f_link_random(c: Campaign, case_id: str, channels: tuple[str, ...], loss: float = 0.0,
                  delay_s: float = 0.0, jitter_s: float = 0.0, run_s: float = LINK_RUN_S) -> Result:
    """A lossy or slow link while walking: the relay loses each packet of ``channels`` with
    ``loss`` or delays it by ``delay_s`` + U(0, ``jitter_s``), for ``run_s``, then the link is
    good again."""
    names = {transport.CH_COMMAND: "command", transport.CH_STATE: "state"}
    what = " and ".join(names[ch] for ch in channels)
    setting = (f"loss {loss:g}" if loss else
               f"latency {delay_s * 1e3:g} ms + U(0, {jitter_s * 1e3:g} ms) jitter each way")
    heavy = loss >= MUST_NOTICE_LOSS
    expected = ("LINK_DEGRADED / LINK_LOST: the walk stops at its next stop point, the robot stands or "
                "sits, no fall; when the link is good again it stands up and walks on" if heavy else
                "the walk goes on (or the daemon slows or stops it safely first); no fall")
    res = Result(case_id, f"{what} link: {setting} (relay), {run_s:.0f} s", "walking", "udpm+relay", expected)
    rig = c.get_rig(RigOptions(relay=True), "walking", fresh=True)
    m = rig.mark()
    x0 = rig.listener.last_truth().qpos[0]
    for ch in channels:
        rig.relay.set_loss(ch, loss)
        rig.relay.set_delay(ch, delay_s, jitter_s)
    hit = first_status(rig, m, lambda st: st.faults & LINK_FAULT_BITS, run_s)
    if hit is not None:
        res.reaction_ms = ms_since(m, hit[0])
        res.reaction = "first LINK_DEGRADED / LINK_LOST status"
    time.sleep(max(0.0, run_s - (time.monotonic_ns() - m.t_ns) / NS))
    sts = rig.statuses_since(m)
    last = rig.listener.last_status()
    stopped = next((t for t, st in sts if st.mode in WALK_ENDED_MODES), None)
    clear = rig.relay.clear()
    common(res, rig, m, c)
    res.measured.update(
        channels=list(channels), loss=loss, delay_s=delay_s, jitter_s=jitter_s,
        link_flagged=hit is not None, still_walking=last.mode == S.WALKING, final_mode=last.mode_name,
        stopped_walking_ms=None if stopped is None else ms_since(m, stopped),
        distance_m=round(rig.listener.last_truth().qpos[0] - x0, 3),
        safe_entries=sum(1 for (_, a), (_, b) in zip(sts, sts[1:], strict=False)
                         if b.mode == S.SAFE and a.mode != S.SAFE),
        robot_freezes=frozen_truths_since(rig, m), tick_rate_hz=round(tick_rate_hz(sts), 2),
        max_state_loss=round(max(st.state_loss for _, st in sts), 3),
        max_command_loss=round(max(st.command_loss for _, st in sts), 3),
        max_link_rtt_ms=round(max(st.link_rtt_ms for _, st in sts), 1),
        late_packets=rig.listener.states[-1][1].late_packets if rig.listener.states else -1)
    mm = res.measured
    res.detection = ((f"LINK flagged after {res.reaction_ms:.0f} ms, " if hit else "link not flagged, ")
                     + (f"walk stopped after {mm['stopped_walking_ms']:.0f} ms, {mm['final_mode']}"
                        if stopped is not None else "still walking")
                     + f" at the end ({mm['distance_m']} m); losses up to {mm['max_state_loss']} state, "
                       f"{mm['max_command_loss']} command, round trip up to {mm['max_link_rtt_ms']} ms; "
                       f"{mm['robot_freezes']} robot freezes")
    res.log_line = log_line(daemon_log_since(rig, m), "fault started", "LINK_") or fault_line(
        daemon_log_since(rig, m))
    res.daemon_survived = rig.daemon.alive()
    recover(rig, clear, res, walking=True)
    again = first_status(rig, rig.mark(), lambda st: st.mode == S.WALKING, RECOVER_S)
    mm["walking_again"] = again is not None
    # Falls until the end of the recovery, not only while the link was poor: the robot
    # stands up again after it, and the daemon's FALL latch counts as well as truth.
    res.fell = fell_since(rig, m)
    mm["fall_latched"] = "FALL" in flags_since(rig, m)
    res.kind = "link_random"
    c.close_rig()
    return res


def f_state_burst(c: Campaign, case_id: str, phase: str, burst_s: float) -> Result:
    res = Result(case_id, f"state link loss burst {burst_s * 1e3:.0f} ms (every LD_STATE dropped)",
                 phase, "udpm+relay", EXPECT_STALE)
    rig = c.get_rig(RigOptions(relay=True), phase)
    m = rig.mark()
    rig.relay.cut(transport.CH_STATE, burst_s)
    _stale_reaction(rig, m, res, timeout_s=burst_s + 1.0)
    time.sleep(max(0.0, burst_s - (time.monotonic_ns() - m.t_ns) / NS))
    clear = time.monotonic_ns()
    res.log_line = log_line(daemon_log_since(rig, m), "fault started", "STALE_STATE")
    recover(rig, clear, res, walking=phase == "walking")
    common(res, rig, m, c)
    res.kind = "stale_state"
    return res


def f_mocap_cut(c: Campaign, case_id: str, phase: str, cut_s: float) -> Result:
    res = Result(case_id, f"VICON stops: LD_MOCAP cut for {cut_s * 1e3:.0f} ms", phase, "udpm+relay",
                 "STALE_MOCAP -> SAFE 100 ms (safety.mocap_timeout_ms) after the last pose; held "
                 "until VICON is back, then stand up again")
    rig = c.get_rig(RigOptions(relay=True), phase)
    m = rig.mark()
    rig.relay.cut(transport.CH_MOCAP, cut_s)
    hit = first_status(rig, m, lambda st: st.faults & S.STALE_MOCAP and st.mode == S.SAFE, cut_s + 1.0)
    time.sleep(max(0.0, cut_s - (time.monotonic_ns() - m.t_ns) / NS))
    clear = time.monotonic_ns()
    res.measured["safe_with_stale_mocap"] = hit is not None
    if hit is not None:
        res.reaction_ms = ms_since(m, hit[0])
        res.reaction = "first SAFE status with STALE_MOCAP"
    res.log_line = log_line(daemon_log_since(rig, m), "fault started", "STALE_MOCAP")
    recover(rig, clear, res, walking=phase == "walking")
    common(res, rig, m, c)
    # While VICON is out: how often did the daemon change mode and log STALE_MOCAP?
    i_clear = next((i for i, (t, _) in enumerate(rig.listener.statuses) if t >= clear),
                   len(rig.listener.statuses))
    during = rig.listener.statuses[m.statuses:i_clear]
    flips = sum(1 for (_, a), (_, b) in zip(during, during[1:], strict=False) if a.mode != b.mode)
    starts = daemon_log_since(rig, m).count("fault started: STALE_MOCAP")
    res.measured.update(mode_changes_during_outage=flips, stale_mocap_log_starts=starts)
    res.detection = "STALE_MOCAP, mode SAFE" if hit is not None else "no SAFE status with STALE_MOCAP"
    res.kind = "mocap_cut"
    if flips > MAX_OUTAGE_MODE_CHANGES:
        res.notes = (f"SAFE and STANDING_UP alternate every tick while VICON is out ({flips} mode changes, "
                     f"{starts} 'fault started: STALE_MOCAP' lines): STALE_MOCAP is only checked in "
                     "STANDING_UP/BALANCING/WALKING/STOPPING (health.py), so in SAFE it clears, the "
                     "supervisor stands up, the next tick finds it stale again")
    return res


def f_mocap_stale(c: Campaign, phase: str = "standing", stale_s: float = 1.0) -> Result:
    res = Result("4c", f"VICON goes stale: frames keep coming but the trunk's age > 0 for "
                       f"{stale_s:.0f} s (markers occluded)", phase, "udpm+relay",
                 "STALE_MOCAP -> SAFE once the trunk pose is older than 100 ms")
    rig = c.get_rig(RigOptions(relay=True), phase)
    m = rig.mark()
    age = {"n": 0, "pos": None, "quat": None}

    def stale(data: bytes) -> bytes:
        msg = ldlcm.mocap_t.decode(data)
        age["n"] += 1
        if age["pos"] is None:
            age["pos"], age["quat"] = msg.trunk_pos, msg.trunk_quat
        msg.trunk_age = age["n"]
        msg.trunk_pos, msg.trunk_quat = age["pos"], age["quat"]  # the last pose seen, as VICON does
        return msg.encode()

    end = time.monotonic() + stale_s
    while time.monotonic() < end:
        if rig.relay.faults[transport.CH_MOCAP].rewrite is None:
            rig.relay.rewrite_next(transport.CH_MOCAP, stale)
        time.sleep(0.001)
    clear = time.monotonic_ns()
    hit = first_status(rig, m, lambda st: st.faults & S.STALE_MOCAP, 0.1)
    res.measured["stale_mocap_flag"] = hit is not None
    res.measured["stale_frames_sent"] = age["n"]
    if hit is not None:
        res.reaction_ms = ms_since(m, hit[0])
        res.reaction = "first STALE_MOCAP status"
        res.detection = "STALE_MOCAP"
    else:
        res.detection = f"none: {age['n']} frames with trunk_age 1..{age['n']}, no fault flag"
    res.log_line = log_line(daemon_log_since(rig, m), "STALE_MOCAP")
    recover(rig, clear, res)
    common(res, rig, m, c)
    res.kind = "mocap_stale"
    if hit is None:
        res.notes = ("the mocap age the daemon checks runs from the *arrival* of the newest frame, also "
                     "when that frame says the trunk was not seen (trunk_age > 0; health.py sets "
                     "mocap_recv_ns for every new frame number); the estimator ignores those frames, "
                     "so the trunk position is extrapolated from a pose that grows old, undetected")
    return res


# --- VICON jumps, lockstep ----------------------------------------------------------------------------

class _Records(logging.Handler):
    """Collects the in-process daemon's log lines (lockstep runs)."""

    def __init__(self):
        super().__init__(logging.INFO)
        self.lines: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.lines.append(f"{record.levelname} {record.name}: {record.getMessage()}")


def lockstep_vicon_jump(case_id: str, phase: str, what: str, corrupt: Callable, frames: int = 1,
                        after_s: float = 3.5, reset_s: float = 6.0) -> Result:
    """One (or ``frames``) corrupted VICON frame(s) in lockstep; deterministic for the seed.

    Times are simulated: reaction = ticks from the injection (10 ms each). If the
    daemon is not healthy ``after_s`` later, an operator RESET is sent and it gets
    ``reset_s`` more to stand up again.
    """
    from lddaemon.daemon.config import load_configs
    from lddaemon.harness.lockstep import lockstep_pair

    res = Result(case_id, f"VICON jump: {what}", phase, "lockstep (memq, one process)",
                 "a pose that jumps impossibly far in one frame is rejected as BAD_INPUT (an outlier), "
                 "the estimate is not disturbed, no false FALL, no fall")
    tp = transport.Transport("memq://")
    statuses: list[ldlcm.daemon_status_t] = []
    truths: list[ldlcm.sim_truth_t] = []
    last_mocap: list = [None]
    tp.subscribe(transport.CH_STATUS, ldlcm.daemon_status_t, on_message=statuses.append)
    truth_at: list[int] = []  # per truth: how many statuses had arrived

    def on_truth(tr: ldlcm.sim_truth_t) -> None:
        truths.append(tr)
        truth_at.append(len(statuses))

    tp.subscribe(transport.CH_SIM_TRUTH, ldlcm.sim_truth_t, on_message=on_truth)
    tp.subscribe(transport.CH_MOCAP, ldlcm.mocap_t, on_message=lambda s: last_mocap.__setitem__(0, s))
    cfgs = load_configs("daemon", {"behaviour.standup_s": 1.0})
    records = _Records()
    logger = logging.getLogger("lddaemon")
    logger.addHandler(records)
    propagate, logger.propagate = logger.propagate, False
    t_inject = t_reset = None
    i_inject = j_inject = n_log = 0
    tick0 = 0
    injected = 0
    walk_sent = False
    balancing_t = None
    seq = 0

    def operator(command: int) -> None:
        nonlocal seq
        op = ldlcm.operator_command_t()
        seq = protocol.next_operator_seq(seq)
        op.seq, op.command = seq, command
        tp.publish(transport.CH_OPERATOR, op)

    try:
        for t in lockstep_pair(tp, cfgs, scenario="flat", duration_s=40.0):
            st = statuses[-1] if statuses else None
            if st is None:
                continue
            if balancing_t is None and st.mode == S.BALANCING:
                balancing_t = t
            if balancing_t is None:
                continue
            if phase == "walking" and not walk_sent and t >= balancing_t + 0.5:
                operator(Op.START)
                walk_sent = True
            ready = (t >= balancing_t + 1.0 if phase == "standing"
                     else walk_sent and st.mode == S.WALKING and t >= balancing_t + 0.5 + WALK_SETTLE_S)
            if t_inject is None and ready:
                t_inject, tick0 = t, st.tick
                i_inject, j_inject, n_log = len(statuses), len(truths), len(records.lines)
            if t_inject is not None and injected < frames and last_mocap[0] is not None:
                bad = ldlcm.mocap_t.decode(last_mocap[0].encode())
                bad.frame_number += 1  # stands in for the frame in flight this period
                corrupt(bad)
                tp.publish(transport.CH_MOCAP, bad)
                injected += 1
            if t_inject is None:
                continue
            if t_reset is None and t >= t_inject + after_s:
                if st.mode in HEALTHY_MODES and not st.faults & SAFE_FAULTS:
                    break
                t_reset = t
                res.measured["mode_before_reset"] = st.mode_name
                operator(Op.RESET)
            if t_reset is not None and t >= t_reset + 1.0 and st.mode in HEALTHY_MODES \
                    and not st.faults & SAFE_FAULTS:
                break
            if t_reset is not None and t >= t_reset + reset_s:
                break
    finally:
        tp.close()
        logger.removeHandler(records)
        logger.propagate = propagate
    if t_inject is None:
        raise RuntimeError(f"lockstep: never reached the injection point ({phase})")
    after = statuses[i_inject:]
    seen = []
    prev = statuses[i_inject - 1].faults
    for s in after:
        for name in fault_names(s.faults & ~prev).split(","):
            if name and name not in seen:
                seen.append(name)
        prev = s.faults
    res.measured["flags_seen"] = seen
    modes = []
    for s in after:
        if not modes or modes[-1] != s.mode_name:
            modes.append(s.mode_name)
    res.measured["modes"] = " > ".join(modes[:8])
    res.fell = any(tr.fallen for tr in truths[j_inject:])
    i_limp = next((i for i in range(i_inject, len(statuses)) if statuses[i].mode == S.LIMP), len(statuses))
    res.measured["fell_before_limp"] = any(tr.fallen for tr, n in zip(truths[j_inject:], truth_at[j_inject:],
                                                                      strict=True) if n <= i_limp)
    res.daemon_survived = True  # same process: an exception would have ended the run
    res.kind = "vicon_jump"
    period_ms = cfgs.daemon.period_s * 1e3
    fall_hit = next((s for s in after if s.faults & S.FALL), None)
    safe_hit = next((s for s in after if s.mode == S.SAFE), None)
    if fall_hit:
        res.reaction_ms = round((fall_hit.tick - tick0) * period_ms, 1)
        res.reaction = "FALL latched (ticks x 10 ms)"
    elif safe_hit:
        res.reaction_ms = round((safe_hit.tick - tick0) * period_ms, 1)
        res.reaction = "SAFE (ticks x 10 ms)"
    log = "\n".join(records.lines[n_log:])
    res.log_line = log_line(log, "fault started", "FALL") or fault_line(log)
    res.detection = ("BAD_INPUT" if "BAD_INPUT" in seen else
                     f"not as bad input; flags {','.join(seen) or '-'}; modes {res.measured['modes']}")
    end = after[-1]
    res.measured["mode_at_end"] = end.mode_name
    res.measured["trunk_z_at_end_m"] = round(truths[-1].qpos[2], 3)
    healthy_end = end.mode in HEALTHY_MODES and not end.faults & SAFE_FAULTS and not truths[-1].fallen
    res.recovered = bool(healthy_end)
    if t_reset is None:
        res.recovery = f"automatic: {end.mode_name} {after_s:.1f} s later"
    elif healthy_end:
        res.recovery = (f"by `lddaemon ctl reset` ({res.measured['mode_before_reset']} until then): "
                        f"{end.mode_name} {t - t_reset:.1f} s after it")
    else:
        res.recovery = f"no: {end.mode_name} even {reset_s:.0f} s after `ctl reset`"
    return res


def f_vicon_jumps(c: Campaign) -> list[Result]:
    def shift(m):
        p = list(m.trunk_pos)
        p[0] += 0.3
        m.trunk_pos = p

    def flip(m):
        m.trunk_quat = [0.0, 1.0, 0.0, 0.0]  # 180 deg about y: upside down

    def tilt(m):
        s = math.sin(math.radians(45.0))
        m.trunk_quat = [s, 0.0, 0.0, math.cos(math.radians(45.0))]  # 90 deg roll

    return [
        lockstep_vicon_jump("4d", "standing", "trunk position +0.3 m in x for one frame", shift),
        lockstep_vicon_jump("4e", "walking", "trunk position +0.3 m in x for one frame", shift),
        lockstep_vicon_jump("4f", "standing", "trunk orientation flipped (180 deg about y) for one frame",
                            flip),
        lockstep_vicon_jump("4g", "walking", "trunk orientation rolled 90 deg for 3 frames", tilt,
                            frames=3),
    ]


# --- malformed messages -----------------------------------------------------------------------------

DAEMON_INPUTS = (transport.CH_STATE, transport.CH_MOCAP, transport.CH_HEIGHTMAP, transport.CH_OPERATOR)


def f_malformed(c: Campaign) -> list[Result]:
    """Every malformed kind on every input channel, one packet each, on one rig (standing)."""
    out = []
    rig = c.get_rig(RigOptions(), "standing")
    rng = random.Random(0)
    for ch in (*DAEMON_INPUTS, transport.CH_COMMAND):
        rows = []
        for kind, reason in MALFORMED_KINDS:
            if wait_healthy(rig, 8.0) is None:
                rig = c.get_rig(RigOptions(), "standing", fresh=True)
            data, what = malformed_packet(ch, kind, rng=rng)
            m = rig.mark()
            row = {"kind": kind, "packet": what, "expected_reason": reason}
            st0 = rig.listener.last_status()
            if ch == transport.CH_COMMAND:
                # The robot's input: the daemon never sees it. The servo drops what its
                # transport rejects; a decodable command with a negative gain is refused.
                if kind == "out_of_range":
                    msg = ldlcm.robot_command_t.decode(malformed_packet(ch, "out_of_range")[0])
                    # of the daemon's session, ahead of its seq (within MAX_SEQ_JUMP): refused,
                    # not dropped as late or foreign first; several, as the flag clears with
                    # the next accepted command (see 8b)
                    msg.session = rig.listener.commands[-1][1].session
                    for i in range(10):  # 7 ms apart: each at another phase of the 10 ms cycle
                        msg.seq = rig.listener.commands[-1][1].seq + protocol.MAX_SEQ_JUMP // 2 + i
                        msg.utime = time.monotonic_ns() // 1000  # a sender's own time stamps
                        rig.inject_robot.publish(ch, msg)
                        time.sleep(0.007)
                else:
                    rig.inject_robot.publish_raw(ch, data)
                if kind == "out_of_range":
                    hit = first_state(rig, m, lambda s: s.status & RS.COMMAND_REFUSED, 1.0)
                    row.update(robot_flag="COMMAND_REFUSED" if hit else "-",
                               reaction_ms=ms_since(m, hit[0]) if hit else None)
                    row["counted"] = hit is not None
                else:
                    time.sleep(0.3)
                    line = log_line(sim_log_since(rig, m), f"dropping message on {ch}: {reason}")
                    earlier = log_line(rig.sim.log_text(), f"dropping message on {ch}: {reason}")
                    row["counted"] = bool(earlier)
                    row["log_line"] = line or (f"(logged once per reason, earlier: {earlier})"
                                               if earlier else "")
                time.sleep(0.1)
                tr = rig.listener.last_truth()
                row["robot_frozen"] = bool(tr.frozen)
            else:
                rig.inject.publish_raw(ch, data)
                hit = first_status(rig, m, lambda st, r0=st0.rejected_messages: st.rejected_messages > r0,
                                   2.0)
                row["counted"] = hit is not None
                if hit is not None:
                    row["reaction_ms"] = ms_since(m, hit[0])
                    row["bad_input_flag"] = bool(hit[1].faults & S.BAD_INPUT)
                time.sleep(0.5)
                sts = rig.statuses_since(m)
                row["tick_rate_hz"] = round(tick_rate_hz(sts), 1)
                row["mode_before"], row["mode_after"] = st0.mode_name, sts[-1][1].mode_name
                # A SAFE after the packet must have a SAFE fault of its own (the loaded machine's
                # stalls), never BAD_INPUT alone.
                row["safe_from_bad_input"] = any(st.mode == S.SAFE and not st.faults & SAFE_FAULTS
                                                 for _, st in sts)
                line = log_line(daemon_log_since(rig, m), f"dropping message on {ch}: {reason}")
                earlier = log_line(rig.daemon.log_text(), f"dropping message on {ch}: {reason}")
                row["log_line"] = line or (f"(logged once per reason, earlier: {earlier})" if earlier else "")
            row["fell"] = fell_since(rig, m)
            row["daemon_alive"] = rig.daemon.alive()
            rows.append(row)
        counted = sum(r["counted"] for r in rows)
        res = Result("5" + "abcde"[len(out)], f"malformed messages on {ch} ({len(rows)} kinds)",
                     "standing", "udpm",
                     ("robot: transport drops and counts it (sim log); negative gain -> COMMAND_REFUSED; "
                      "daemon unaffected" if ch == transport.CH_COMMAND else
                      "counted in rejected_messages by reason, BAD_INPUT for one tick, logged once per "
                      "reason, mode unchanged, 100 Hz"))
        res.measured["kinds"] = rows
        res.kind = "malformed"
        res.detection = (f"{counted}/{len(rows)} counted"
                         + ("" if ch == transport.CH_COMMAND else
                            f", BAD_INPUT {sum(bool(r.get('bad_input_flag')) for r in rows)}/{len(rows)}"))
        rts = [r["reaction_ms"] for r in rows if r.get("reaction_ms") is not None]
        if rts:
            res.reaction_ms = round(max(rts), 1)
            res.reaction = ("COMMAND_REFUSED in the next state (max)" if ch == transport.CH_COMMAND
                            else "rejected_messages counted in LD_STATUS (max over kinds)")
        res.log_line = next((r["log_line"] for r in rows if r.get("log_line")), "")
        res.fell = any(r["fell"] for r in rows)
        res.daemon_survived = all(r["daemon_alive"] for r in rows)
        res.recovered = True
        res.recovery = "nothing to recover: dropped packets"
        rates = [r["tick_rate_hz"] for r in rows if "tick_rate_hz" in r]
        if rates:
            res.measured["tick_rate_hz_min"] = min(rates)
        if ch == transport.CH_COMMAND:
            res.notes = "the daemon cannot see these (it does not subscribe LD_COMMAND)"
        out.append(res)
    # A flood: the control loop must keep its rate.
    res = Result("5f", "flood: 3000 garbage packets on LD_STATE within ~0.3 s", "standing", "udpm",
                 "all counted, the loop keeps its rate (drain is bounded), mode unchanged")
    if wait_healthy(rig, 8.0) is None:
        rig = c.get_rig(RigOptions(), "standing", fresh=True)
    m = rig.mark()
    rate_before = tick_rate_hz([x for x in rig.listener.statuses if x[0] >= m.t_ns - NS])
    r0 = rig.listener.last_status().rejected_messages
    for i in range(3000):
        rig.inject.publish_raw(transport.CH_STATE, bytes(rng.getrandbits(8) for _ in range(64)))
        if i % 100 == 99:
            time.sleep(0.01)
    t_done = time.monotonic_ns()
    time.sleep(1.0)
    sts = rig.statuses_since(m)
    counted = sts[-1][1].rejected_messages - r0
    res.measured.update(sent=3000, counted=counted, tick_rate_hz=round(tick_rate_hz(sts), 1),
                        tick_rate_hz_before=round(rate_before, 1),
                        flood_s=round((t_done - m.t_ns) / NS, 2),
                        lost_by_the_socket=3000 - counted)
    res.kind = "flood"
    res.detection = f"{counted} of 3000 counted (BAD_INPUT)"
    common(res, rig, m, c)
    res.recovered = True
    res.recovery = "nothing to recover"
    if counted < 3000:
        res.notes = "packets the kernel or LCM queue dropped before the daemon read them are not counted"
    out.append(res)
    return out


# --- foreign publishers --------------------------------------------------------------------------------

def f_foreign_limp(c: Campaign) -> Result:
    res = Result("6a", "foreign host (another session) publishes LIMP commands on LD_COMMAND, seq ahead, "
                       "100 Hz for 0.5 s", "standing", "udpm",
                 "the robot refuses them (another session: robot_state_t.foreign_commands) and stays "
                 "under the daemon's control; the daemon reports FOREIGN_COMMAND")
    rig = c.get_rig(RigOptions(), "standing", fresh=True)  # a clean log: every drop reason logged
    m = rig.mark()
    cmd = ldlcm.robot_command_t.decode(rig.listener.commands[-1][1].encode())
    cmd.servo_type = [ldlcm.robot_command_t.LIMP] * 12
    cmd.k = [0.0] * 12
    cmd.b = [0.0] * 12
    cmd.ff_d = [0.0] * 12
    cmd.force_gain = [[[0.0] * 3 for _ in range(3)] for _ in range(4)]
    cmd.session = protocol.new_id()  # another host's session
    seq0 = 10**9
    for i in range(50):
        cmd.seq = seq0 + i
        cmd.utime = time.monotonic_ns() // 1000
        rig.inject_robot.publish(transport.CH_COMMAND, cmd)
        time.sleep(0.01)
    clear = time.monotonic_ns()
    foreign = first_state(rig, m, lambda s: s.command_seq >= seq0, 1.0)
    res.measured["robot_applied_foreign"] = foreign is not None
    frozen = first_truth(rig, m, lambda tr: tr.frozen, 2.0)
    res.measured["robot_frozen_after"] = frozen is not None
    if frozen is not None:
        res.measured["frozen_ms"] = ms_since(m, frozen[0])
    flags = flags_since(rig, m)
    dropped = [ln.split(": ", 1)[1] for ln in daemon_log_since(rig, m).splitlines()
               if "dropping message" in ln]
    if dropped:
        res.measured["daemon_dropped"] = dropped
    if len(rig.listener.states) - m.states > 1:
        res.measured["robot_refused_foreign"] = foreign_refused_since(rig, m)
    res.kind = "foreign_command"  # detected: FOREIGN_COMMAND (refusals counted, or a session not ours)
    res.detection = (f"flags seen: {','.join(flags) or '-'}"
                     + (" (the robot froze meanwhile)" if frozen else ""))
    res.log_line = fault_line(daemon_log_since(rig, m))
    recover(rig, clear, res)
    common(res, rig, m, c)
    res.notes = (("the robot applied the foreign commands" if foreign is not None else
                  "the robot did not apply the foreign commands")
                 + ("; it froze afterwards" if frozen else ""))
    return res


def f_second_daemon(c: Campaign, workdir: Path) -> Result:
    res = Result("6b", "a second lddaemon on the same URL (another host) for 3 s, then SIGTERM",
                 "standing", "udpm",
                 "one of the two notices the other; the robot stays under the first daemon")
    rig = c.get_rig(RigOptions(), "standing")
    m = rig.mark()
    late0 = rig.listener.states[-1][1].late_packets
    first_session = rig.listener.states[-1][1].session  # the host session the robot obeys
    second = daemon_proc(rig.url, workdir / f"second_daemon{c.n_rigs}.log",
                         f"behaviour.standup_s={rig.options.standup_s}")
    try:
        wait_until(lambda: "lddaemon running" in second.log_text(), 30.0, "the second daemon")
        time.sleep(3.0)
    finally:
        rc = second.stop()
    time.sleep(0.5)
    # Did either daemon notice the other? Its own log names the fault it raised (the two
    # LD_STATUS streams interleave and cannot be told apart).
    first_line = log_line(daemon_log_since(rig, m), "fault started", "FOREIGN_COMMAND")
    second_line = log_line(second.log_text(), "fault started", "FOREIGN_COMMAND")
    late1 = rig.listener.states[-1][1].late_packets
    seqs = [cmd.seq for _, cmd in rig.listener.commands[m.commands:]]
    backwards = sum(1 for a, b in zip(seqs, seqs[1:], strict=False) if b < a)
    res.measured.update(late_packets=late1 - late0, second_exit_code=rc, command_seq_went_back=backwards,
                        second_log_tail=[ln[:160] for ln in second.log_text().splitlines()[-3:]])
    noticed = {}
    if first_line:
        noticed["first daemon"] = first_line
    if second_line:
        noticed["second daemon"] = second_line
    res.measured["noticed_by"] = noticed
    # Refused: the robot stayed with the first daemon's session (robot_state_t.session) and
    # counted the other's commands as foreign.
    res.measured["robot_obeyed_second"] = any(st.session != first_session
                                              for _, st in rig.listener.states[m.states:])
    res.measured["robot_refused_foreign"] = foreign_refused_since(rig, m)
    res.kind = "second_daemon"
    res.detection = ("; ".join(f"{who}: {line.rsplit(': ', 1)[-1]}" for who, line in noticed.items())
                     or "by neither daemon") + (f"; the robot dropped {late1 - late0} commands as late"
                                                if late1 > late0 else "")
    res.log_line = first_line or second_line
    common(res, rig, m, c)
    # Both daemons publish LD_STATUS; daemon_status_t.session tells them apart.
    res.measured["status_sessions"] = len({st.session for _, st in rig.statuses_since(m)})
    res.measured["modes"] = (f"two daemons' statuses interleave on LD_STATUS: "
                             f"{mode_changes_since(rig, m)} mode changes across both")
    recover(rig, time.monotonic_ns(), res)
    res.notes = (f"the two LD_STATUS streams interleave, told apart by their session "
                 f"({res.measured['status_sessions']} sessions seen)"
                 + ("; the robot dropped commands as late meanwhile" if late1 > late0 else ""))
    return res


# --- daemon killed / stalled ---------------------------------------------------------------------------

def f_daemon_kill(c: Campaign, case_id: str, phase: str) -> Result:
    res = Result(case_id, "daemon killed (SIGKILL), restarted 1 s later", phase, "udpm+relay",
                 "robot FROZEN 50 ms (+1 servo tick) after the last command; the restarted daemon "
                 "re-enables it and stands it up again")
    rig = c.get_rig(RigOptions(relay=True), phase)
    m = rig.mark()
    rig.daemon.popen.kill()
    frozen = first_truth(rig, m, lambda tr: tr.frozen, 2.0)
    if frozen is not None:
        res.reaction_ms = ms_since(m, frozen[0])
        res.reaction = "robot FROZEN (SIM_TRUTH)"
        # The relay's last forwarded command is the last one the robot got.
        res.measured["frozen_ms_after_last_delivered_command"] = round(
            (frozen[0] - rig.relay.last_forward_ns[transport.CH_COMMAND]) / 1e6, 1)
    res.measured["robot_froze"] = frozen is not None
    res.detection = "robot watchdog: FROZEN | WATCHDOG" if frozen else "robot never froze"
    time.sleep(1.0)
    res.fell = fell_since(rig, m)
    res.measured["fell_while_frozen"] = res.fell
    rig.daemon.kill()
    m2 = rig.mark()
    rig.start_daemon()
    st = first_status(rig, m2, lambda s: True, 30.0)
    res.measured["restart_first_status_ms"] = ms_since(m2, st[0]) if st else None
    reen = first_truth(rig, m2, lambda tr: not tr.frozen, 30.0)
    res.measured["reenabled_ms_after_restart"] = ms_since(m2, reen[0]) if reen else None
    res.log_line = log_line(rig.daemon.log_text(), "fault started", "ROBOT_FROZEN")
    recover(rig, m2.t_ns, res, timeout_s=30.0)
    res.fell = res.fell or fell_since(rig, m2)
    res.daemon_survived = None  # killed on purpose
    res.measured["flags_seen_after_restart"] = flags_since(rig, m2)
    res.kind = "daemon_killed"
    if reen is None:
        res.notes = ("the robot stayed FROZEN: the restarted daemon's seq starts at 1 and the robot "
                     "dropped every command as late")
    c.close_rig()
    return res


def f_daemon_stall(c: Campaign) -> Result:
    res = Result("7c", "daemon stalls: SIGSTOP 200 ms, SIGCONT", "walking", "udpm+relay",
                 "robot FROZEN after 50 ms; the daemon, when it runs again, re-enables it")
    rig = c.get_rig(RigOptions(relay=True), "walking")
    m = rig.mark()
    rig.daemon.send(signal.SIGSTOP)
    time.sleep(0.2)
    rig.daemon.send(signal.SIGCONT)
    clear = time.monotonic_ns()
    frozen = first_truth(rig, m, lambda tr: tr.frozen, 2.0)
    res.measured["robot_froze"] = frozen is not None
    if frozen:
        res.reaction_ms = ms_since(m, frozen[0])
        res.reaction = "robot FROZEN (SIM_TRUTH)"
    saw = first_status(rig, m, lambda st: st.faults & S.ROBOT_FROZEN, 2.0)
    res.measured["daemon_saw_frozen"] = saw is not None
    res.detection = ("robot watchdog; daemon then shows ROBOT_FROZEN" if saw else
                     "robot watchdog; daemon never showed ROBOT_FROZEN")
    res.log_line = log_line(daemon_log_since(rig, m), "fault started", "ROBOT_FROZEN")
    recover(rig, clear, res, walking=True)
    common(res, rig, m, c)
    res.kind = "daemon_stalled"
    return res


# --- robot-side flags ---------------------------------------------------------------------------------

def f_undervoltage(c: Campaign) -> Result:
    # v_full 7.2 V drains to v_min (6.6 V) in ~10 s, less the pack's internal drop: after the
    # rig has stood up and started walking (a low battery refuses the stand-up), within
    # UNDERVOLTAGE_WAIT_S of the walk's start.
    res = Result("8a", "robot reports UNDERVOLTAGE (sim --set battery.v_full=7.2 "
                       "--set battery.drain_rate=0.05)", "walking", "udpm",
                 "the daemon shows the robot's fault, finishes the step, sits down and goes limp")
    rig = c.get_rig(RigOptions(sim_sets=("battery.v_full=7.2", "battery.drain_rate=0.05")), "walking",
                    fresh=True)
    m = rig.mark()
    # The battery running low, not a blip: the stand-up's current sag can flag UNDERVOLTAGE
    # for a few ms (session 17: 4 ms while standing up; the case then took that blip for the
    # crossing and judged the walk's going on a missing reaction).
    hit = first_sustained_state(rig, lambda s: s.status & RS.UNDERVOLTAGE, UNDERVOLTAGE_SUSTAIN_S,
                                UNDERVOLTAGE_WAIT_S)
    res.measured["undervoltage_reported"] = hit is not None
    if hit is not None:
        # From the first state with the flag: the daemon's fault, and whether the walk ended.
        i0 = next((i for i, (t, _) in enumerate(rig.listener.statuses) if t >= hit[0]),
                  len(rig.listener.statuses))
        shown = first_status(rig, m, lambda st: st.faults & S.ROBOT_UNDERVOLTAGE, UNDERVOLTAGE_REACTION_S,
                             after=i0)
        ended = first_status(rig, m, lambda st: st.mode in (S.STOPPING, S.SITTING, S.LIMP),
                             UNDERVOLTAGE_REACTION_S, after=i0)
        res.measured["daemon_showed_undervoltage"] = shown is not None
        res.measured["walk_ended"] = ended is not None
        if shown is not None:
            res.reaction_ms = round((shown[0] - hit[0]) / 1e6, 1)
            res.reaction = "ROBOT_UNDERVOLTAGE in LD_STATUS, from the first robot state of the held flag"
        if ended is not None:
            res.measured["walk_ended_ms"] = round((ended[0] - hit[0]) / 1e6, 1)
            res.measured["mode_after"] = ended[1].mode_name
            i1 = next(i for i, (t, _) in enumerate(rig.listener.statuses) if t >= ended[0])
            limp = first_status(rig, m, lambda st: st.mode == S.LIMP, UNDERVOLTAGE_LIMP_S, after=i1)
            res.measured["went_limp"] = limp is not None
            res.measured["modes_after"] = modes_since(rig, m)
            if limp is not None:
                res.measured["limp_ms"] = round((limp[0] - hit[0]) / 1e6, 1)
    st = rig.listener.last_status()
    res.measured.update(battery_voltage=round(rig.listener.states[-1][1].battery_voltage, 3),
                        daemon_mode=st.mode_name, daemon_faults=st.fault_names)
    if hit is None:
        res.detection = "the robot never reported UNDERVOLTAGE (the injection failed)"
    else:
        res.detection = ("ROBOT_UNDERVOLTAGE" if res.measured["daemon_showed_undervoltage"]
                         else "no ROBOT_UNDERVOLTAGE in the daemon's status") + (
            f"; mode {res.measured['mode_after']}" if res.measured["walk_ended"]
            else f"; the walk went on (mode {st.mode_name})")
    # the whole log: the battery may have crossed the threshold before the mark
    res.log_line = log_line(rig.daemon.log_text(), "fault started", "ROBOT_UNDERVOLTAGE")
    common(res, rig, m, c)
    res.recovered = None
    res.recovery = "n/a (the battery does not recover)"
    res.kind = "undervoltage"
    c.close_rig()
    return res


def f_command_refused(c: Campaign) -> Result:
    res = Result("8b", "robot reports COMMAND_REFUSED (a command with k < 0, seq just ahead of the "
                       "daemon's)", "standing", "udpm",
                 "the daemon shows that the robot refused a command")
    rig = c.get_rig(RigOptions(), "standing")
    m = rig.mark()
    msg = ldlcm.robot_command_t.decode(rig.listener.commands[-1][1].encode())
    msg.k = [-1.0] * 12
    # a refused command does not advance the robot's seq: any lead within MAX_SEQ_JUMP will do
    seq0 = msg.seq + protocol.MAX_SEQ_JUMP // 2
    # The flag lasts until the next accepted command (<= 10 ms): a state shows it only if it
    # is sampled in between. One refusal alone is often never reported; send ten.
    shown = 0
    for i in range(10):
        # a sender's own seq and time stamp (a copy of the daemon's utime with other content is
        # dropped as inconsistent before the robot sees it: transport.SEQUENCE_FIELDS)
        msg.seq, msg.utime = seq0 + i, time.monotonic_ns() // 1000
        n = len(rig.listener.states)
        rig.inject_robot.publish(transport.CH_COMMAND, msg)
        time.sleep(0.037)  # not a multiple of the 10 ms cycle: each refusal at another phase
        shown += any(s.status & RS.COMMAND_REFUSED for _, s in rig.listener.states[n:])
    res.measured["refusals_sent"], res.measured["refusals_seen_in_a_state"] = 10, shown
    hit = first_state(rig, m, lambda s: s.status & RS.COMMAND_REFUSED, 1.0)
    time.sleep(0.3)
    res.measured["robot_refused"] = hit is not None
    if hit:
        res.reaction_ms = ms_since(m, hit[0])
        res.reaction = "COMMAND_REFUSED in robot_state_t"
    flags = flags_since(rig, m)
    res.measured["daemon_statuses_with_refused"] = sum(
        1 for _, st in rig.statuses_since(m) if st.faults & S.ROBOT_REFUSED)
    res.detection = (f"robot sets COMMAND_REFUSED; daemon flags: {','.join(flags) or '-'}" if hit
                     else "the robot did not refuse it (the injection failed)")
    res.log_line = log_line(daemon_log_since(rig, m), "fault started", "ROBOT_REFUSED")
    common(res, rig, m, c)
    res.recovered = True
    res.recovery = "automatic: the daemon's next command is accepted"
    res.kind = "command_refused"
    res.notes = (f"{shown} of 10 refusals showed in a robot state at all (the flag clears with the "
                 "next accepted command)")
    return res


def f_weak_motors(c: Campaign, workdir: Path) -> Result:
    res = Result("8c", f"joint torque saturation: the simulated motors give {WEAK_TORQUE_NM} N m instead "
                       "of 2.5 "
                       "(TORQUE_SATURATED flags)", "standing", "udpm",
                 "the daemon shows saturated joints; it does not balance a robot that is not standing")
    weak = workdir / "weak_motors.yaml"
    weak.write_text((CONFIG_DIR / "robot.yaml").read_text().replace("torque_limit: 2.5",
                                                                    f"torque_limit: {WEAK_TORQUE_NM}"))
    c.close_rig()
    c.n_rigs += 1
    rig = Rig(c._url(), workdir / f"rig{c.n_rigs}", RigOptions(sim_robot_config=weak))
    try:
        rig.start()
        m = rig.mark()
        time.sleep(2.0)
        sts = rig.listener.states[m.states:]
        sat = sum(1 for _, s in sts if any(f & RS.TORQUE_SATURATED for f in s.joint_flags))
        lim = sum(1 for _, s in sts if any(f & RS.AT_MOTION_LIMIT for f in s.joint_flags))
        st = rig.listener.last_status()
        tr = rig.listener.last_truth()
        statuses = rig.statuses_since(m)
        # What the daemon said meanwhile: a fault beyond the loaded machine's DEADLINE, or a
        # mode other than the healthy ones, is the daemon not claiming a healthy robot.
        ignore = S.DEADLINE
        res.measured.update(
            states=len(sts), states_with_torque_saturated=sat, states_with_motion_limit=lim,
            trunk_z_m=round(tr.qpos[2], 3), daemon_mode=st.mode_name, daemon_faults=st.fault_names,
            daemon_statuses=len(statuses),
            daemon_statuses_flagging=sum(1 for _, x in statuses if x.faults & ~ignore
                                         or x.mode not in HEALTHY_MODES),
            daemon_statuses_naming_saturation=sum(1 for _, x in statuses if "SATURAT" in x.fault_names))
        res.detection = (f"robot flags TORQUE_SATURATED in {sat}/{len(sts)} states; the daemon: mode "
                         f"{st.mode_name}, faults {st.fault_names or '-'} (flagging in "
                         f"{res.measured['daemon_statuses_flagging']}/{len(statuses)} statuses)")
        res.fell = bool(tr.fallen)
        res.daemon_survived = rig.daemon.alive()
        res.measured["flags_seen"] = flags_since(rig, m)
        res.log_line = fault_line(rig.daemon.log_text(m.daemon_log))
        res.recovered = None
        res.recovery = "n/a"
        res.kind = "weak_motors"
        res.notes = f"the trunk is at {tr.qpos[2]:.3f} m (standing: ~0.12 m)"
    finally:
        rig.close()
    return res


# --- configuration ------------------------------------------------------------------------------------

def f_config_startup(c: Campaign, workdir: Path) -> list[Result]:
    bad = workdir / "bad_daemon.yaml"
    bad.write_text((CONFIG_DIR / "daemon.yaml").read_text().replace("  tilt_deg: 35.0",
                                                                     "  tilt_deg: 35.0\n  tilt: 3"))
    url = "memq://"
    cases = [
        ("9a", "daemon: unknown key in the file", ["-m", "lddaemon", "--url", url, "--config", str(bad)],
         ("bad_daemon.yaml", "fall.tilt")),
        ("9b", "daemon: unknown key on the command line (--set safety.nosuch=1)",
         ["-m", "lddaemon", "--url", url, "--set", "safety.nosuch=1"], ("daemon.yaml", "safety.nosuch")),
        ("9c", "daemon: wrong type (--set period_s=fast)",
         ["-m", "lddaemon", "--url", url, "--set", "period_s=fast"], ("daemon.yaml", "period_s")),
        ("9d", "daemon: invalid value (--set safety.state_timeout_ms=-1)",
         ["-m", "lddaemon", "--url", url, "--set", "safety.state_timeout_ms=-1"],
         ("daemon.yaml", "state_timeout_ms")),
        ("9e", "daemon: missing file (--config /nonexistent/daemon.yaml)",
         ["-m", "lddaemon", "--url", url, "--config", "/nonexistent/daemon.yaml"],
         ("/nonexistent/daemon.yaml", "not found")),
        ("9f", "sim_robot: unknown key (--set link.nosuch=1)",
         ["-m", "sim_robot", "--url", url, "--set", "link.nosuch=1"], ("sim.yaml", "link.nosuch")),
        ("9g", "sim_robot: wrong type (--set watchdog_timeout=fast)",
         ["-m", "sim_robot", "--url", url, "--set", "watchdog_timeout=fast"],
         ("sim.yaml", "watchdog_timeout")),
        ("9h", "sim_robot: invalid value (--set link.to_robot.loss=2)",
         ["-m", "sim_robot", "--url", url, "--set", "link.to_robot.loss=2"], ("sim.yaml", "loss")),
        ("9i", "sim_robot: missing file (--config nosuch)",
         ["-m", "sim_robot", "--url", url, "--config", "nosuch"], ("nosuch.yaml", "not found")),
        ("9k", "sim_robot: unknown scenario (--scenario nosuch)",
         ["-m", "sim_robot", "--url", url, "--scenario", "nosuch"], ("nosuch.yaml", "no such scenario")),
    ]
    out = []
    # Start them all at once (each ~1-2 s of imports), then collect.
    procs = []
    for cid, what, args, needles in cases:
        t0 = time.monotonic()
        p = subprocess.Popen([sys.executable, *args], cwd=REPO_ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
        procs.append((cid, what, args, needles, p, t0))
    for cid, what, _args, needles, p, t0 in procs:
        try:
            text, _ = p.communicate(timeout=CONFIG_TIMEOUT_S)
            rc = p.returncode
        except subprocess.TimeoutExpired:
            p.kill()
            text, rc = p.communicate()[0], None
        lines = [ln for ln in text.splitlines() if ln.strip()]
        error = log_line(text, *needles)
        res = Result(cid, f"bad config at start-up: {what}", "start-up", "process (no robot)",
                     "exit code 2 at once, one error line naming the file and the key")
        res.log_line = error[:300]
        res.detection = f"exit code {rc}"
        res.measured.update(exit_code=rc, traceback="Traceback" in text, output_lines=len(lines),
                            exit_s=round(time.monotonic() - t0, 2), error_names_file_and_key=bool(error))
        res.daemon_survived = None
        res.recovered = None
        res.recovery = "n/a (fix the file)"
        res.kind = "config_startup"
        if not (rc == 2 and error and "Traceback" not in text):
            res.notes = (f"exit code {rc}{', a Python traceback' if 'Traceback' in text else ''}; "
                         f"last line: {lines[-1][:200] if lines else ''}")
        out.append(res)
    return out


def f_config_reload(c: Campaign, workdir: Path) -> Result:
    res = Result("9j", "bad config on SIGHUP reload (wrong type in the daemon's file)", "standing", "udpm",
                 "reload refused with an error naming file and key; the old config stays in force; the "
                 "daemon keeps running in its mode")
    cfg = workdir / "reload_daemon.yaml"
    shutil.copy(CONFIG_DIR / "daemon.yaml", cfg)
    c.close_rig()
    c.n_rigs += 1
    rig = Rig(c._url(), workdir / f"rig{c.n_rigs}", RigOptions(daemon_config=cfg))
    try:
        rig.start()
        wait_healthy(rig, 8.0)
        set_reply = rig.request(Op.SET_PARAM, "k_F", 0.2)
        m = rig.mark()
        cfg.write_text(cfg.read_text().replace("period_s: 0.01", "period_s: fast"))
        rig.daemon.send(signal.SIGHUP)
        try:
            line = wait_until_text(rig, m, "reload refused", 5.0)
        except TimeoutError:
            line = ""
        res.reaction_ms = ms_since(m, time.monotonic_ns()) if line else None
        res.reaction = "'reload refused' logged (upper bound: polled)"
        get = rig.request(Op.GET_PARAM, "k_F")
        time.sleep(0.5)
        sts = rig.statuses_since(m)
        res.measured["refusal_names_file_and_key"] = (bool(line) and "reload_daemon.yaml" in line
                                                      and "period_s" in line)
        res.log_line = line
        res.measured.update(k_F_before=set_reply.value if set_reply else None,
                            k_F_after=get.value if get else None,
                            tick_rate_hz=round(tick_rate_hz(sts), 1),
                            mode_after=sts[-1][1].mode_name)
        # The good file again: a reload then does take the file's values (k_F 0.1).
        cfg.write_text(cfg.read_text().replace("period_s: fast", "period_s: 0.01"))
        m2 = rig.mark()
        rig.daemon.send(signal.SIGHUP)
        try:
            wait_until_text(rig, m2, "reloaded controller and planner parameters", 5.0)
            again = rig.request(Op.GET_PARAM, "k_F")
            res.measured["k_F_after_good_reload"] = again.value if again else None
        except TimeoutError:
            res.measured["k_F_after_good_reload"] = None
        res.detection = "reload refused (log)" if line else "no refusal logged"
        common(res, rig, m, c)
        res.measured["old_config_kept"] = res.measured["k_F_after"] == 0.2
        res.recovered = True
        res.recovery = "nothing to recover: kept running on the old config"
        res.kind = "config_reload"
        res.notes = ("old config kept: k_F set to 0.2 by ctl stayed 0.2 through the refused reload "
                     f"(a good reload then set it to the file's "
                     f"{res.measured['k_F_after_good_reload']})")
    finally:
        rig.close()
    return res


def wait_until_text(rig: Rig, m: Mark, needle: str, timeout_s: float) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = log_line(daemon_log_since(rig, m), needle)
        if line:
            return line
        time.sleep(0.02)
    raise TimeoutError(needle)


# --- operator sequences ---------------------------------------------------------------------------

def f_walk_again(c: Campaign) -> Result:
    res = Result("10a", "operator: `ctl start`, `ctl stop`, `ctl start` (walk again after a stop)", "walking",
                 "udpm", "walks again (a new plan from the current stance); nothing else")
    rig = c.get_rig(RigOptions(), "walking", fresh=True)
    rig.operator(Op.STOP)
    rig.wait_status(lambda st: st.mode == S.BALANCING, 15.0, "BALANCING after STOP",
                    after=len(rig.listener.statuses))
    wait_healthy(rig, 5.0, (S.BALANCING,))
    m = rig.mark()
    rig.operator(Op.START)
    walking = first_status(rig, m, lambda st: st.mode == S.WALKING, 5.0)
    time.sleep(1.5)
    alive = rig.daemon.alive()
    res.daemon_survived = alive
    res.measured["walking_again"] = walking is not None
    res.measured["daemon_exit_code"] = rig.daemon.returncode
    text = daemon_log_since(rig, m)
    err = next((ln for ln in text.splitlines() if "Error" in ln and not ln.startswith(" ")), "")
    res.log_line = err.strip()
    frozen = first_truth(rig, m, lambda tr: tr.frozen, 1.0)
    res.kind = "walk_again"
    if not alive:
        res.detection = f"the daemon process died (exit code {rig.daemon.returncode})"
        if frozen:
            res.reaction_ms = ms_since(m, frozen[0])
            res.reaction = "robot FROZEN (its watchdog: the daemon is gone)"
        res.recovered = False
        res.recovery = "no: restart the daemon"
    else:
        res.detection = "walking again" if walking else "not walking again"
        res.recovered = True
        res.recovery = "-"
    res.fell = fell_since(rig, m)
    res.measured["flags_seen"] = flags_since(rig, m)
    c.close_rig()
    return res


# --- the catalogue ------------------------------------------------------------------------------------

def catalogue(c: Campaign, workdir: Path) -> list[tuple[str, str, Callable[[], list[Result] | Result]]]:
    """(group id, title, run) in the order they run."""
    CMD, STATE = transport.CH_COMMAND, transport.CH_STATE  # noqa: N806 - the relay's channels
    return [
        ("0", "baseline", lambda: f_baseline(c)),
        ("1a", "sim paused 200 ms, standing", lambda: f_sim_pause(c, "1a", "standing", 0.2)),
        ("1b", "sim paused 200 ms, walking", lambda: f_sim_pause(c, "1b", "walking", 0.2)),
        ("1c", "sim paused 1 s, standing", lambda: f_sim_pause(c, "1c", "standing", 1.0)),
        ("1d", "sim killed, restarted", lambda: f_sim_kill(c)),
        ("2a", "command burst 30 ms", lambda: f_command_burst(c, "2a", "standing", 0.03)),
        ("2b", "command burst 100 ms, standing", lambda: f_command_burst(c, "2b", "standing", 0.1)),
        ("2c", "command burst 100 ms, walking", lambda: f_command_burst(c, "2c", "walking", 0.1)),
        ("2d", "command burst 1 s, walking", lambda: f_command_burst(c, "2d", "walking", 1.0)),
        ("2e", "command link loss 0.2", lambda: f_link_random(c, "2e", (CMD,), loss=WALK_ON_LOSS)),
        ("2f", "command link loss 0.6", lambda: f_link_random(c, "2f", (CMD,), loss=MUST_NOTICE_LOSS)),
        ("3a", "state burst 60 ms", lambda: f_state_burst(c, "3a", "walking", 0.06)),
        ("3b", "state link loss 0.2", lambda: f_link_random(c, "3b", (STATE,), loss=WALK_ON_LOSS)),
        ("3c", "state link loss 0.6", lambda: f_link_random(c, "3c", (STATE,), loss=MUST_NOTICE_LOSS)),
        ("3d", "link latency 20 ms + 5 ms jitter", lambda: f_link_random(c, "3d", (STATE, CMD), delay_s=0.02,
                                                                          jitter_s=0.005)),
        ("4a", "VICON cut 300 ms, standing", lambda: f_mocap_cut(c, "4a", "standing", 0.3)),
        ("4b", "VICON cut 300 ms, walking", lambda: f_mocap_cut(c, "4b", "walking", 0.3)),
        ("4c", "VICON stale", lambda: f_mocap_stale(c)),
        ("4d", "VICON jumps (lockstep)", lambda: f_vicon_jumps(c)),
        ("5", "malformed messages", lambda: f_malformed(c)),
        ("6a", "foreign LIMP commands", lambda: f_foreign_limp(c)),
        ("6b", "second daemon", lambda: f_second_daemon(c, workdir)),
        ("7a", "daemon killed, standing", lambda: f_daemon_kill(c, "7a", "standing")),
        ("7b", "daemon killed, walking", lambda: f_daemon_kill(c, "7b", "walking")),
        ("7c", "daemon stalled", lambda: f_daemon_stall(c)),
        ("8a", "undervoltage", lambda: f_undervoltage(c)),
        ("8b", "command refused", lambda: f_command_refused(c)),
        ("8c", "torque saturation", lambda: f_weak_motors(c, workdir)),
        ("9", "bad config at start-up", lambda: f_config_startup(c, workdir)),
        ("9j", "bad config on reload", lambda: f_config_reload(c, workdir)),
        ("10a", "walk again after a stop", lambda: f_walk_again(c)),
    ]


# --- verdicts: derived from the measurements, never set by a case ----------------------------------
#
# Each case measures (Result fields fell / daemon_survived / recovered and ``measured``) and
# names its judge in ``kind``; ``judge`` derives ``detected`` and the verdict from those alone,
# both when the campaign runs and when a table is rendered from a stored JSON
# (tests/tools/test_fault_campaign_tool.py re-judges the committed rows). Verdicts:
# ok: the expected reaction; BUG: a crash, a fall or a wrong reaction; GAP: not detected, or
# detected without the expected reaction, although it could be; ERROR: the injection itself
# did not happen (or the campaign failed), nothing to judge.

Judgement = tuple[bool | None, str, str]  # detected, verdict, why


def _why(**facts) -> str:
    return ", ".join(f"{k}={v}" for k, v in facts.items())


def _healthy_after(r: Result) -> list[str]:
    """What is wrong after the fault: the facts that make a BUG in every judge below."""
    bad = []
    if r.fell:
        bad.append("fell")
    if r.daemon_survived is False:
        bad.append("daemon died")
    if r.recovered is False:
        bad.append("not recovered")
    return bad


def _judge_simple(r: Result, detected: bool | None, also_bad: list[str] = (), gap_if_undetected=False
                  ) -> Judgement:
    bad = _healthy_after(r) + list(also_bad)
    if detected is False and not bad and gap_if_undetected:
        return False, "GAP", "not detected"
    if detected is False:
        bad.insert(0, "not detected")
    return detected, ("BUG" if bad else "ok"), ", ".join(bad) or "as expected"


def _j_baseline(r: Result) -> Judgement:
    return None, ("BUG" if r.fell or r.daemon_survived is False else "ok"), _why(fell=r.fell)


def _j_stale_state(r: Result) -> Judgement:
    m = r.measured
    extra = ["a short stall did not resume the walk"] if m.get("resumed_walking") is False else []
    return _judge_simple(r, bool(m["safe_with_stale_state"]), extra)


def _j_command_burst(r: Result) -> Judgement:
    m = r.measured
    if m["below_watchdog"]:
        bad = (["robot froze"] if m["robot_frozen"] else []) + (["fell"] if r.fell else [])
        return None, ("BUG" if bad else "ok"), ", ".join(bad) or "no freeze"
    extra = [] if m["robot_frozen"] else ["robot never froze"]
    return _judge_simple(r, bool(m["daemon_saw_frozen"]), extra)


def _j_link_random(r: Result) -> Judgement:
    """At MUST_NOTICE_LOSS the daemon must flag the link and stop walking; below it the walk
    goes on, or stops safely once the daemon flagged the link; never a fall."""
    m = r.measured
    flagged = m["link_flagged"]
    if m["fall_latched"]:
        return flagged, "BUG", ", ".join(["FALL latched"] + _healthy_after(r))
    if m["loss"] >= MUST_NOTICE_LOSS:
        extra = (["walked on over the lost link"] if flagged and m["still_walking"] else []) + (
            ["the walk did not go on when the link was good again"] if not m["walking_again"] else [])
        return _judge_simple(r, flagged, extra, gap_if_undetected=True)
    extra = [] if m["still_walking"] or flagged else ["the walk stopped, the link not flagged"]
    return _judge_simple(r, flagged or None, extra)


def _j_mocap_cut(r: Result) -> Judgement:
    flips = r.measured["mode_changes_during_outage"]
    extra = [f"{flips} mode changes during the outage"] if flips > MAX_OUTAGE_MODE_CHANGES else []
    return _judge_simple(r, bool(r.measured["safe_with_stale_mocap"]), extra)


def _j_mocap_stale(r: Result) -> Judgement:
    return _judge_simple(r, bool(r.measured["stale_mocap_flag"]), gap_if_undetected=True)


def _j_vicon_jump(r: Result) -> Judgement:
    m = r.measured
    seen = m["flags_seen"]
    detected = "BAD_INPUT" in seen
    if "FALL" in seen and not m["fell_before_limp"]:
        return detected, "BUG", "a false FALL latched (the robot was up)"
    return _judge_simple(r, detected, gap_if_undetected=True)


def _j_malformed(r: Result) -> Judgement:
    rows = r.measured["kinds"]
    bad = [x["kind"] for x in rows if not x["counted"] or x.get("safe_from_bad_input")]
    detected = all(x["counted"] for x in rows)
    extra = [f"not handled as expected: {bad}"] if bad else []
    return _judge_simple(r, detected, extra)


def _j_flood(r: Result) -> Judgement:
    m = r.measured
    slow = m["tick_rate_hz"] < FLOOD_RATE_FRACTION * m["tick_rate_hz_before"]
    extra = [f"loop {m['tick_rate_hz']} Hz < {FLOOD_RATE_FRACTION} x {m['tick_rate_hz_before']} Hz"
             ] if slow else []
    return _judge_simple(r, m["counted"] > 0, extra)


def _j_foreign_command(r: Result) -> Judgement:
    # The robot must refuse another session's commands (docs/lcm.md, "Who may move the
    # robot"); one that obeys them is a GAP of the protocol, a fall then its effect.
    detected = "FOREIGN_COMMAND" in r.measured["flags_seen"]
    obeyed = bool(r.measured["robot_applied_foreign"])
    bad = [x for x in _healthy_after(r) if x != "fell" or not obeyed]
    fell = "; the robot fell (it obeyed the foreign LIMP)" if r.fell and obeyed else ""
    if bad:
        return detected, "BUG", ", ".join(bad) + fell
    if obeyed:
        return detected, "GAP", "the robot obeyed another host" + fell
    return detected, ("ok" if detected else "GAP"), ("refused and detected" if detected
                                                     else "refused, not detected")


def _j_second_daemon(r: Result) -> Judgement:
    # Refused too: a robot that took the second daemon's session was moved by another host
    # (rows measured before session 17 lack the measurement and are judged on detection).
    obeyed = ["the robot obeyed the second daemon"] if r.measured.get("robot_obeyed_second") else []
    return _judge_simple(r, bool(r.measured["noticed_by"]), obeyed, gap_if_undetected=True)


def _j_daemon_killed(r: Result) -> Judgement:
    m = r.measured
    extra = [] if m["reenabled_ms_after_restart"] is not None else ["never re-enabled"]
    return _judge_simple(r, bool(m["robot_froze"]), extra)


def _j_daemon_stalled(r: Result) -> Judgement:
    return _judge_simple(r, bool(r.measured["robot_froze"]))


def _j_undervoltage(r: Result) -> Judgement:
    m = r.measured
    if not m["undervoltage_reported"]:
        return None, "ERROR", "the robot never reported UNDERVOLTAGE"
    detected = bool(m["daemon_showed_undervoltage"])
    bad = _healthy_after(r)
    if bad:
        return detected, "BUG", ", ".join(bad)
    if not detected:
        return False, "GAP", "not detected"
    if not m["walk_ended"]:
        return True, "GAP", "shown, but the walk went on (no reaction)"
    if not m.get("went_limp"):
        return True, "GAP", "the walk ended, but the robot did not sit and go limp"
    return True, "ok", "shown; the walk ended, the robot sat down and went limp"


def _j_command_refused(r: Result) -> Judgement:
    m = r.measured
    if not m["robot_refused"]:
        return None, "ERROR", "the robot never refused"
    return _judge_simple(r, "ROBOT_REFUSED" in m["flags_seen"] or m["daemon_statuses_with_refused"] > 0,
                         gap_if_undetected=True)


def _j_weak_motors(r: Result) -> Judgement:
    m = r.measured
    if not m["states_with_torque_saturated"]:
        return None, "ERROR", "the robot never flagged TORQUE_SATURATED"
    detected, verdict, why = _judge_simple(r, m["daemon_statuses_flagging"] > 0, gap_if_undetected=True)
    if verdict == "ok" and not m["daemon_statuses_naming_saturation"]:
        return detected, "GAP", "the daemon does not claim a healthy robot, but shows no saturation"
    return detected, verdict, why


def _j_config_startup(r: Result) -> Judgement:
    m = r.measured
    bad = ([f"exit code {m['exit_code']}"] if m["exit_code"] != 2 else []) + (
        ["a traceback"] if m["traceback"] else [])
    detected = bool(m["error_names_file_and_key"])
    if not detected:
        bad.append("no line naming the file and the key")
    return detected, ("BUG" if bad else "ok"), ", ".join(bad) or "as expected"


def _j_config_reload(r: Result) -> Judgement:
    m = r.measured
    extra = [] if m["old_config_kept"] else ["the old config was not kept"]
    return _judge_simple(r, bool(m["refusal_names_file_and_key"]), extra)


def _j_walk_again(r: Result) -> Judgement:
    if r.daemon_survived is False:
        return False, "BUG", "daemon died"
    return None, ("ok" if r.measured["walking_again"] and not r.fell else "BUG"), _why(
        walking_again=r.measured["walking_again"], fell=r.fell)


def _j_error(r: Result) -> Judgement:
    return None, "ERROR", r.notes[:120]


JUDGES: dict[str, Callable[[Result], Judgement]] = {
    "baseline": _j_baseline, "stale_state": _j_stale_state, "command_burst": _j_command_burst,
    "link_random": _j_link_random, "mocap_cut": _j_mocap_cut, "mocap_stale": _j_mocap_stale,
    "vicon_jump": _j_vicon_jump, "malformed": _j_malformed, "flood": _j_flood,
    "foreign_command": _j_foreign_command, "second_daemon": _j_second_daemon,
    "daemon_killed": _j_daemon_killed, "daemon_stalled": _j_daemon_stalled,
    "undervoltage": _j_undervoltage, "command_refused": _j_command_refused,
    "weak_motors": _j_weak_motors, "config_startup": _j_config_startup,
    "config_reload": _j_config_reload, "walk_again": _j_walk_again, "error": _j_error,
}


def judge(r: Result) -> Result:
    """Set ``r.detected``, ``r.verdict`` and ``r.why`` from its measurements (see JUDGES)."""
    r.detected, r.verdict, r.why = JUDGES[r.kind](r)
    return r


def load_results(path: Path, skip: frozenset[str] = frozenset()) -> list[Result]:
    """The rows of a campaign JSON, re-judged from their measurements; without the ids in
    ``skip`` (rows being re-run, whose case may measure other things now)."""
    rows = json.loads(Path(path).read_text())["results"]
    return [judge(Result(**row)) for row in rows if row["id"] not in skip]


# --- output -------------------------------------------------------------------------------------------

def _yn(v) -> str:
    return "-" if v is None else ("yes" if v else "no")


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def markdown(results: list[Result]) -> str:
    """The campaign's table; "detected" and the verdict judged here from each row's measurements."""
    head = ("| # | fault | phase | method | detected: how | log line | reaction [ms] | fell | daemon "
            "alive | recovered: how | verdict |")
    lines = [head, "|" + "---|" * 11]
    for r in results:
        detected, verdict, _ = JUDGES[r.kind](r)
        det = f"{_yn(detected)}: {r.detection}" if r.detection else _yn(detected)
        react = "-" if r.reaction_ms is None else f"{r.reaction_ms:.0f} ({r.reaction})"
        rec = f"{_yn(r.recovered)}: {r.recovery}" if r.recovery else _yn(r.recovered)
        log = f"`{_cell(r.log_line[:120])}`" if r.log_line else "-"
        lines.append(f"| {r.id} | {_cell(r.fault)} | {r.phase} | {r.method} | {_cell(det)} | {log} | "
                     f"{_cell(react)} | {_yn(r.fell)} | {_yn(r.daemon_survived)} | {_cell(rec)} | "
                     f"**{verdict}** |")
    return "\n".join(lines)


def markdown_malformed(results: list[Result]) -> str:
    lines = ["| channel | kind | packet | counted as | reaction [ms] | BAD_INPUT | mode before -> after | "
             "tick rate [Hz] |", "|" + "---|" * 8]
    for r in results:
        for row in r.measured.get("kinds", ()):
            ch = r.fault.split(" on ")[1].split(" ")[0]
            react = "-" if row.get("reaction_ms") is None else f"{row['reaction_ms']:.0f}"
            counted = (row.get("robot_flag") or row["expected_reason"]) if row["counted"] else "NOT COUNTED"
            lines.append(f"| {ch} | {row['kind']} | {_cell(row['packet'])} | {counted} | {react} | "
                         f"{_yn(row.get('bad_input_flag')) if 'bad_input_flag' in row else '-'} | "
                         f"{row.get('mode_before', '-')} -> {row.get('mode_after', '-')} | "
                         f"{row.get('tick_rate_hz', '-')} |")
    return "\n".join(lines)


# docs/faults.md holds the two tables as rendered from DOC_JSON, between these markers.
DOC = REPO_ROOT / "docs" / "faults.md"
DOC_JSON = REPO_ROOT / "docs" / "fault_campaign.json"
DOC_TABLES = {"rows": markdown, "malformed": markdown_malformed}


def _markers(name: str) -> tuple[str, str]:
    return (f"<!-- begin {name} table: generated by tools/fault_campaign.py --update-doc from "
            f"docs/fault_campaign.json; do not edit -->", f"<!-- end {name} table -->")


def doc_tables(doc: str) -> dict[str, str]:
    """The generated tables in the text of docs/faults.md, by name (DOC_TABLES)."""
    out = {}
    for name in DOC_TABLES:
        begin, end = _markers(name)
        i, j = doc.index(begin) + len(begin), doc.index(end)
        out[name] = doc[i:j].strip("\n")
    return out


def render_doc(doc: str, results: list[Result]) -> str:
    """``doc`` with each generated table replaced by the one rendered from ``results``."""
    for name, render in DOC_TABLES.items():
        begin, end = _markers(name)
        i, j = doc.index(begin) + len(begin), doc.index(end)
        doc = doc[:i] + "\n" + render(results) + "\n" + doc[j:]
    return doc


def _id_key(row_id: str) -> tuple[int, str]:
    """A row id's place in the campaign: its number, then its letters ("10a" after "9k")."""
    digits = row_id[:len(row_id) - len(row_id.lstrip("0123456789"))]
    return int(digits or 0), row_id[len(digits):]


def merge_results(old: list[Result], new: list[Result]) -> list[Result]:
    """``old`` with every row of the same id replaced by the one in ``new``; a new id goes after
    the last row whose id comes before it."""
    by_id = {r.id: r for r in new}
    merged = [by_id.pop(r.id, r) for r in old]
    for r in new:
        if r.id in by_id:
            at = max((i + 1 for i, o in enumerate(merged) if _id_key(o.id) < _id_key(r.id)), default=0)
            merged.insert(at, r)
    return merged


def write_json(path: Path, results: list[Result], **extra) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"results": [asdict(r) for r in results], **extra},
                               indent=1, default=str) + "\n")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", nargs="*", default=None, help="group ids (prefixes) to run, e.g. 1a 5 7")
    p.add_argument("--list", action="store_true", help="list the faults and exit")
    p.add_argument("--repeat", type=int, default=1, help="run each selected group this many times")
    p.add_argument("--out", type=Path, default=OUT)
    p.add_argument("--workdir", type=Path, default=None, help="logs of the processes (default: a temp dir)")
    p.add_argument("--merge", type=Path, default=None, metavar="JSON",
                   help="write the rows of this run into (a copy of) JSON, replacing rows of the same id: "
                        "re-run some rows of a full campaign")
    p.add_argument("--table-from", type=Path, default=None, metavar="JSON",
                   help="print the tables of a stored campaign (verdicts re-judged) and exit")
    p.add_argument("--update-doc", type=Path, default=None, metavar="JSON", nargs="?", const=OUT,
                   help=f"copy JSON (default {OUT.relative_to(REPO_ROOT)}) to docs/fault_campaign.json "
                        "and regenerate the tables of docs/faults.md from it, then exit")
    args = p.parse_args(argv)
    if args.table_from is not None:
        results = load_results(args.table_from)
        print(markdown(results) + "\n\n" + markdown_malformed(results))
        return 0
    if args.update_doc is not None:
        data = json.loads(args.update_doc.read_text())
        results = load_results(args.update_doc)
        write_json(DOC_JSON, results, **{k: v for k, v in data.items() if k != "results"})
        DOC.write_text(render_doc(DOC.read_text(), results))
        print(f"wrote {DOC_JSON} and the tables of {DOC}")
        return 0
    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="fault_campaign_"))
    workdir.mkdir(parents=True, exist_ok=True)
    c = Campaign(workdir)
    groups = catalogue(c, workdir)
    if args.list:
        for gid, title, _ in groups:
            print(f"{gid:4s} {title}")
        return 0
    if os.environ.get("LDD_NETNS") != "1":
        print("run inside the private network namespace: tools/netns ... (see README)", file=sys.stderr)
        return 2
    started = time.monotonic()
    selected = [g for g in groups if not args.only or any(g[0].startswith(o) for o in args.only)]
    try:
        for rep, (gid, title, run) in ((r, g) for g in selected for r in range(args.repeat)):
            t0 = time.monotonic()
            print(f"[{time.monotonic() - started:6.1f} s] {gid} {title} ...", flush=True)
            try:
                got = run()
            except Exception as e:  # noqa: BLE001 - one broken case must not end the campaign
                got = Result(gid, title, "-", "-", "-", kind="error",
                             notes=f"the campaign itself failed: {type(e).__name__}: {e}"[:500])
                c.close_rig()
            for r in got if isinstance(got, list) else [got]:
                judge(r)
                r.measured["case_s"] = round(time.monotonic() - t0, 1)
                if args.repeat > 1:
                    r.id += f"#{rep + 1}"
                c.results.append(r)
                print(f"        {r.id}: {r.verdict}  detected={_yn(r.detected)} "
                      f"reaction={r.reaction_ms} fell={_yn(r.fell)} recovered={_yn(r.recovered)}",
                      flush=True)
    finally:
        c.close_rig()
    results = c.results
    extra = {"workdir": str(workdir), "wall_time_s": round(time.monotonic() - started, 1)}
    if args.merge is not None:
        old = json.loads(args.merge.read_text())
        results = merge_results(load_results(args.merge, frozenset(r.id for r in c.results)), results)
        extra = {**{k: v for k, v in old.items() if k != "results"},
                 "merged": [*old.get("merged", []), {"rows": [r.id for r in c.results], **extra}]}
    table = markdown(results)
    mal = markdown_malformed(results)
    write_json(args.out, results, **extra)
    args.out.with_suffix(".md").write_text(table + "\n\n" + mal + "\n")
    print()
    print(table)
    if mal.count("\n") > 1:
        print()
        print(mal)
    print(f"\nwrote {args.out} and {args.out.with_suffix('.md')}; process logs in {workdir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
