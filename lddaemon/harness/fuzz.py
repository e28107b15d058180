"""Fuzzing the inputs of the running processes (tools/fuzz.py, tests/test_fuzz.py).

:func:`mutate` breaks a real message one way (:data:`KINDS`); the property-based decoder
tests (tests/core/test_fuzz_decoders.py) draw from the same kinds. :class:`LiveFuzzer`
publishes such packets on one channel of a running :class:`~lddaemon.harness.rig.Rig`
(the daemon's inputs LD_STATE, LD_MOCAP, LD_HEIGHTMAP, LD_OPERATOR, the robot's
LD_COMMAND) at a fixed rate, built from the real traffic it hears on the same URL, and
measures what the system did meanwhile (:func:`measure`): the loop's rate, the modes and
faults, freezes and falls, what the receivers counted, and whether every command the
daemon sent stayed within the robot's limits.
"""

from __future__ import annotations

import bisect
import math
import os
import random
import re
import struct
import time
from collections import Counter, deque
from dataclasses import asdict, dataclass, field
from pathlib import Path

import ldlcm
import numpy as np
from ldlcm import daemon_status_t as S

from lddaemon.core import protocol, transport
from lddaemon.core.robot import Q_MAX, Q_MIN
from lddaemon.harness.rig import NS, Mark, Rig, RigOptions, daemon_tick_rate, valid_message

# How a packet is broken. "replay" is an exact copy of an older real message; "flip" one
# bit of the newest one; "float" / "int" an 8- / 4-byte big-endian value written anywhere
# past the fingerprint (NaN, inf, extremes; absurd counts and enum codes).
KINDS = ("random", "fingerprint_random", "truncate", "flip", "overwrite", "trailing", "replay",
         "wrong_type", "float", "int")
FLOATS = (math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324)
INTS = (-1, 0, 2**31 - 1, -(2**31), 99, 2**16, 7)

CHANNEL_TYPES = {
    transport.CH_STATE: ldlcm.robot_state_t,
    transport.CH_MOCAP: ldlcm.mocap_t,
    transport.CH_HEIGHTMAP: ldlcm.heightmap_t,
    transport.CH_OPERATOR: ldlcm.operator_command_t,
    transport.CH_COMMAND: ldlcm.robot_command_t,
}
BASELINE = "baseline"  # a "channel" on which nothing is sent: the control run of the same length
# A real message of another type, for "wrong_type"
OTHER_CHANNEL = {transport.CH_STATE: transport.CH_COMMAND, transport.CH_MOCAP: transport.CH_STATE,
                 transport.CH_HEIGHTMAP: transport.CH_MOCAP, transport.CH_OPERATOR: transport.CH_COMMAND,
                 transport.CH_COMMAND: transport.CH_STATE}
# [s] how far back a replay reaches: beyond the daemon's 0.5 s reorder window
REPLAY_HISTORY_S = 3.0
WALK_DISTANCE_M = 20.0  # [m] the walk of the walking phase: longer than any fuzz (0.08 m/s)
RECORD_RATE_HZ = 300.0  # [1/s] messages per channel the fuzzer decodes to find real ones
RATE_BEFORE_S = 2.0  # [s] the loop's rate before a fuzz, for comparison (the machine's load)


def flip(data: bytes, bit: int) -> bytes:
    b = bytearray(data)
    b[bit // 8] ^= 1 << (bit % 8)
    return bytes(b)


def mutate(kind: str, real: bytes, old: bytes, other: bytes, rng: random.Random) -> bytes:
    """``real`` (the newest real message of the channel) broken as ``kind`` (:data:`KINDS`);
    ``old``: an older real message of the channel, ``other``: a real message of another type."""
    n = len(real)
    if kind == "random":
        return rng.randbytes(rng.randrange(2 * n + 1))
    if kind == "fingerprint_random":
        return real[:8] + rng.randbytes(rng.randrange(2 * n + 1))
    if kind == "truncate":
        return real[:rng.randrange(n)]
    if kind == "flip":
        return flip(real, rng.randrange(8 * n))
    if kind == "overwrite":
        i = rng.randrange(n)
        chunk = rng.randbytes(rng.randint(1, 8))
        return real[:i] + chunk + real[i + len(chunk):]
    if kind == "trailing":
        return real + rng.randbytes(rng.randint(1, 16))
    if kind == "replay":
        return old
    if kind == "wrong_type":
        return other
    if kind == "float":
        i = rng.randrange(8, n - 7)
        return real[:i] + struct.pack(">d", rng.choice(FLOATS)) + real[i + 8:]
    if kind == "int":
        i = rng.randrange(8, n - 3)
        return real[:i] + struct.pack(">i", rng.choice(INTS)) + real[i + 4:]
    raise ValueError(f"unknown fuzz kind {kind!r}")


class LiveFuzzer:
    """Publishes broken packets on a rig's URL, built from the real traffic heard there.

    Its own transport hears the real messages of every fuzzed channel (its own packets,
    remembered by content, are not taken as real ones). Operator commands have no
    regular traffic: the real ones are the GET_PARAM requests of ``lddaemon ctl`` this
    fuzzer sends itself.
    """

    def __init__(self, rig: Rig, seed: int = 0):
        self.rig = rig
        self.rng = random.Random(seed)
        self.tp = transport.Transport(rig.url)
        self.sent: set[int] = set()  # hashes of every packet published (also replays)
        self.forged: set[int] = set()  # hashes of those that are no real message
        self.history: dict[str, deque[tuple[int, bytes]]] = {ch: deque() for ch in CHANNEL_TYPES}
        for ch, t in CHANNEL_TYPES.items():
            # a budget: this process hears its own flood too, and decoding all of it would
            # take the CPU the processes under test need (2 shared cores); a sample of the
            # real traffic is enough to copy from
            self.tp.subscribe(ch, t, on_message=self._recorder(ch), max_rate_hz=RECORD_RATE_HZ)

    def _recorder(self, channel: str):
        def record(msg) -> None:
            data = msg.encode()
            if hash(data) in self.sent:
                return
            h = self.history[channel]
            now = time.monotonic_ns()
            h.append((now, data))
            while h and now - h[0][0] > REPLAY_HISTORY_S * NS:
                h.popleft()
        return record

    def _real(self, channel: str) -> tuple[bytes, bytes]:
        """(newest, a random older one) real message of ``channel``; a plausible one if none."""
        h = self.history[channel]
        if not h:
            if channel == transport.CH_OPERATOR:
                self.rig.request(ldlcm.operator_command_t.GET_PARAM, "speed", timeout_s=1.0)
                self.tp.drain(0.05)
            if not h:
                data = valid_message(channel, 1).encode()
                return data, data
        return h[-1][1], h[self.rng.randrange(len(h))][1]

    def close(self) -> None:
        self.tp.close()

    def run(self, channel: str, packets: int, rate_hz: float) -> Counter:
        """Publish ``packets`` broken packets on ``channel`` at ``rate_hz``; returns the
        count of each kind sent. Real traffic is taken in between (newest first).
        ``channel`` BASELINE: nothing is sent for as long (the control run)."""
        kinds: Counter[str] = Counter()
        if channel == BASELINE:
            time.sleep(packets / rate_hz)
            return kinds
        other_ch = OTHER_CHANNEL[channel]
        period_ns = int(NS / rate_hz)
        t_next = time.monotonic_ns()
        for i in range(packets):
            self.tp.drain(0.0)
            if channel == transport.CH_OPERATOR and i % 500 == 0:
                self.rig.ctl.send(ldlcm.operator_command_t.GET_PARAM, "speed")  # real ones to copy
            real, old = self._real(channel)
            other, _ = self._real(other_ch)
            kind = self.rng.choice(KINDS)
            data = mutate(kind, real, old, other, self.rng)
            self.sent.add(hash(data))
            if kind not in ("replay", "wrong_type"):
                self.forged.add(hash(data))
            kinds[kind] += 1
            self.tp.publish_raw(channel, data)
            t_next += period_ns
            wait = t_next - time.monotonic_ns()
            if wait > 0:
                time.sleep(wait / NS)
        return kinds


@dataclass
class FuzzMeasure:
    """What the system did while one channel was fuzzed (:func:`measure`)."""

    channel: str
    phase: str
    packets: int
    duration_s: float
    kinds: dict
    # The daemon's loop from its own clock and counter in each status (utime, tick): ticks run
    # per second of the daemon's time. What the listener receives can come late or not at all
    # (its socket shares the flooded multicast group, its thread this process's GIL with the
    # fuzzer): a status's counters stay true whenever it arrives.
    tick_rate_hz: float  # over the whole fuzz
    tick_rate_before_hz: float  # in the RATE_BEFORE_S before the fuzz
    tick_rate_min_hz: float  # the slowest 1 s window
    max_tick_period_ms: float  # the longest start-to-start period of a tick, as its status reports it
    max_status_gap_ms: float  # the longest gap between statuses as the listener received them
    statuses_lost: int  # statuses the listener never received (gaps in their tick numbers)
    deadline_misses: int
    daemon_rejected: int  # rejected_messages growth in LD_STATUS (the daemon's transport)
    late_commands: int  # robot_state_t.late_packets growth (commands the robot dropped as old)
    refused_states: int  # robot states with COMMAND_REFUSED
    modes: list
    faults_seen: list
    safe_ticks: int
    robot_freezes: int
    fell: bool
    daemon_alive: bool
    sim_alive: bool
    commands_checked: int
    commands_out_of_limits: int
    out_of_limits_example: str = ""
    notes: list = field(default_factory=list)


def command_limit_error(c: ldlcm.robot_command_t, tau_limit: np.ndarray) -> str | None:
    """Why a command the daemon sent is outside what it may send, or None: the wire's
    rules (validate_robot_command, command_refusal), every float finite, q_d within the
    joint limits, user torque limits within the motors' ``tau_limit`` (12,) [N m] and the
    feedforward within them."""
    err = (protocol.validate_robot_command(c) or protocol.command_refusal(c)
           or transport.non_finite_field(c))
    if err:
        return str(err)
    q_d, ff = np.asarray(c.q_d), np.asarray(c.ff_d)
    if (q_d < Q_MIN).any() or (q_d > Q_MAX).any():
        return f"q_d beyond the joint limits: {np.round(q_d, 3).tolist()}"
    if (np.asarray(c.tau_max) > tau_limit + 1e-9).any() or (np.asarray(c.tau_min) < -tau_limit - 1e-9).any():
        return "user torque limits beyond the motor limits"
    if (ff > np.asarray(c.tau_max) + 1e-9).any() or (ff < np.asarray(c.tau_min) - 1e-9).any():
        return "feedforward beyond the torque limits"
    return None


def daemon_rate_windows(points: list[tuple[int, int]], t0_us: int, t1_us: int) -> list[float]:
    """The daemon's ticks per second in each whole second from ``t0_us`` to ``t1_us`` of its
    clock, each over the received statuses that bracket the second (the last at or before its
    start, the first at or after its end), so that a stall falls into the windows it overlaps
    however few statuses arrived; the whole span's rate if it is shorter than two seconds."""
    n = int((t1_us - t0_us) // 1_000_000)
    if n < 2:
        r = daemon_tick_rate([p for p in points if t0_us <= p[0] <= t1_us])
        return [] if math.isnan(r) else [r]
    times = [p[0] for p in points]
    out = []
    for k in range(n):
        lo, hi = t0_us + k * 1_000_000, t0_us + (k + 1) * 1_000_000
        a = max(bisect.bisect_right(times, lo) - 1, 0)
        b = min(bisect.bisect_left(times, hi), len(points) - 1)
        r = daemon_tick_rate([points[a], points[b]]) if b > a else math.nan
        out.append(0.0 if math.isnan(r) else r)  # no status at all around that second: none counted
    return out


def measure(rig: Rig, m: Mark, channel: str, phase: str, kinds: Counter, t_end_ns: int,
            forged: set[int], tau_limit: np.ndarray) -> FuzzMeasure:
    """The :class:`FuzzMeasure` of the fuzz that began at ``m`` and ended at ``t_end_ns``.
    ``forged``: hashes of the fuzzer's forged packets (excluded from the states and
    commands measured: the listener hears them too; replays are real messages)."""
    ls = rig.listener
    sts = [(t, s) for t, s in ls.statuses[m.statuses:] if t <= t_end_ns]
    states = [s for t, s in ls.states[m.states:] if t <= t_end_ns and hash(s.encode()) not in forged]
    truths = [tr for t, tr in ls.truths[m.truths:] if t <= t_end_ns]
    times = [t for t, _ in sts]
    dur = (t_end_ns - m.t_ns) / NS
    points = sorted((s.utime, s.tick) for _, s in sts)
    windows = daemon_rate_windows(points, m.t_ns // 1000, t_end_ns // 1000)
    t_before = m.t_ns - RATE_BEFORE_S * NS
    before = sorted((s.utime, s.tick) for t, s in ls.statuses[:m.statuses] if t >= t_before)
    gaps = [(b - a) / 1e6 for a, b in zip([m.t_ns, *times], [*times, t_end_ns], strict=True)]
    lost = sum(max(b[1] - a[1] - 1, 0) for a, b in zip(points, points[1:], strict=False))
    cmds = [c for t, c in ls.commands[m.commands:] if t <= t_end_ns and hash(c.encode()) not in forged]
    bad = [(c.seq, e) for c in cmds if (e := command_limit_error(c, tau_limit))]
    faults: set[str] = set()
    modes: list[str] = []
    for _, s in sts:
        faults.update(n for n in s.fault_names.split(",") if n)
        if not modes or modes[-1] != s.mode_name:
            modes.append(s.mode_name)
    freezes = sum(1 for a, b in zip(truths, truths[1:], strict=False) if b.frozen and not a.frozen)
    late = (states[-1].late_packets - states[0].late_packets) if len(states) > 1 else 0
    return FuzzMeasure(
        channel=channel, phase=phase, packets=sum(kinds.values()), duration_s=round(dur, 2),
        kinds=dict(kinds), tick_rate_hz=_rounded(daemon_tick_rate(points)),
        tick_rate_before_hz=_rounded(daemon_tick_rate(before)),
        tick_rate_min_hz=round(min(windows), 1) if windows else 0.0,
        max_tick_period_ms=round(max((s.period_ms for _, s in sts), default=math.inf), 1),
        max_status_gap_ms=round(max(gaps), 1) if gaps else math.inf,
        statuses_lost=lost,
        deadline_misses=(sts[-1][1].deadline_misses - sts[0][1].deadline_misses) if sts else 0,
        daemon_rejected=(sts[-1][1].rejected_messages - sts[0][1].rejected_messages) if sts else 0,
        late_commands=late,
        refused_states=sum(1 for s in states if s.status & ldlcm.robot_state_t.COMMAND_REFUSED),
        modes=modes, faults_seen=sorted(faults),
        safe_ticks=sum(1 for _, s in sts if s.mode == S.SAFE),
        robot_freezes=freezes, fell=any(tr.fallen for tr in truths),
        daemon_alive=rig.daemon.alive(), sim_alive=rig.sim.alive(),
        commands_checked=len(cmds), commands_out_of_limits=len(bad),
        out_of_limits_example=f"seq {bad[0][0]}: {bad[0][1]}" if bad else "")


def _rounded(rate: float) -> float:
    return 0.0 if math.isnan(rate) else round(rate, 1)


_DROPPED = re.compile(r"inputs dropped: (.*)$", re.M)


def dropped_at_exit(log_text: str) -> tuple[dict[str, dict[str, int]], str]:
    """The exit line ``inputs dropped: ...`` of lddaemon or sim-robot: the transport's drops
    as {channel: {reason: count}}, and what follows " | " (the daemon's stream rules)."""
    found = _DROPPED.findall(log_text)
    if not found:
        return {}, ""
    text, _, streams = found[-1].partition(" | ")
    out: dict[str, dict[str, int]] = {}
    if text != "none":
        for part in text.split("; "):
            ch, *pairs = part.split(" ")
            out[ch] = {k: int(v) for k, v in (p.split("=") for p in pairs)}
    return out, streams


CPU_BASELINE_S = 1.0  # [s] the daemon's CPU use measured this long before each fuzz


def process_cpu_s(pid: int) -> float:
    """User + system CPU time [s] of process ``pid`` so far (/proc/PID/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def fuzz_rig(url: str, workdir: Path, channels: list[str], phases: list[str], packets: int,
             rate_hz: float, seed: int, tau_limit: np.ndarray,
             rates_hz: dict[str, float] | None = None) -> list[dict]:
    """A fresh :class:`Rig` on ``url``; in each phase ("standing", "walking") each channel
    fuzzed in turn with ``packets`` at ``rate_hz`` (``rates_hz``: another rate for some
    channels). Returns one row per (phase, channel):
    the :class:`FuzzMeasure` as a dict, plus each process's exit code and its drops by
    channel and reason (its exit line, all phases together)."""
    rig = Rig(url, workdir, RigOptions(daemon_sets=(f"behaviour.walk_distance_m={WALK_DISTANCE_M}",))).start()
    fz = LiveFuzzer(rig, seed)
    rows = []
    try:
        for phase in phases:
            for channel in channels:
                if phase == "walking" and rig.listener.last_status().mode != S.WALKING:
                    try:
                        rig.walk()
                    except AssertionError as e:  # a measurement: the fuzz before broke the rig
                        rows.append({"channel": channel, "phase": phase, "error": str(e)[:300]})
                        continue
                rig.wait_healthy(10.0)
                cpu0, t0 = process_cpu_s(rig.daemon.pid), time.monotonic()
                time.sleep(CPU_BASELINE_S)
                cpu1, t1 = process_cpu_s(rig.daemon.pid), time.monotonic()
                m = rig.mark()
                kinds = fz.run(channel, packets, (rates_hz or {}).get(channel, rate_hz))
                cpu2, t2 = process_cpu_s(rig.daemon.pid), time.monotonic()
                row = asdict(measure(rig, m, channel, phase, kinds, time.monotonic_ns(), fz.forged,
                                     tau_limit))
                # the daemon's CPU use (share of one core) before and during the fuzz
                row.update(daemon_cpu_before=round((cpu1 - cpu0) / (t1 - t0), 3),
                           daemon_cpu_during=round((cpu2 - cpu1) / (t2 - t1), 3))
                rows.append(row)
        daemon_rc, sim_rc = rig.daemon.stop(), rig.sim.stop()
        daemon_drops, streams = dropped_at_exit(rig.daemon.log_text())
        robot_drops, _ = dropped_at_exit(rig.sim.log_text())
        for row in rows:  # per process, all phases together (its exit line)
            row.update(daemon_exit_code=daemon_rc, robot_exit_code=sim_rc,
                       daemon_dropped_by_reason=daemon_drops, daemon_stream_drops=streams,
                       robot_dropped_by_reason=robot_drops)
    finally:
        fz.close()
        rig.close()
    return rows
