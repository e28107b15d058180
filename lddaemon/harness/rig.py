"""Real processes on LCM for the integration tests and the fault campaign.

Evaluation tooling like :mod:`lddaemon.harness.experiment`: it reads ``SIM_TRUTH``
and is never imported by the daemon. Used by ``tests/daemon`` (through
``tests/daemon/harness.py``) and ``tools/fault_campaign.py``; run inside the
project's network namespace (``tools/netns``) for udpm URLs.

* :class:`Proc` - ``python -m lddaemon`` / ``python -m sim_robot`` as a real
  subprocess, its log in a file.
* :class:`Listener` - records LD_STATUS, LD_COMMAND, LD_STATE (host side) and
  SIM_TRUTH (robot side) in a background thread, each message stamped with the
  listener's monotonic receive time [ns].
* :class:`LinkRelay` - a man in the middle between the daemon's LCM URL (host
  side) and the simulator's (robot side): forwards LD_STATE, LD_MOCAP,
  LD_HEIGHTMAP up and LD_COMMAND down, and on request cuts a channel for a
  burst, loses or delays packets at random, or rewrites the next message.
  That is how link faults are injected at a known instant without touching
  either process.
* :class:`Rig` - simulator + daemon (+ relay) started together, the robot
  balancing; injection transports, operator commands, marks and waits.
* Malformed-packet builders (:func:`malformed_packets`) for every input channel.

Times compared in tests carry generous margins: the machine is a noisy 2-core
VM, so tests assert orderings and counts; the campaign reports what it measured.
"""

from __future__ import annotations

import heapq
import math
import random
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlsplit, urlunsplit

import ldlcm
from ldlcm import daemon_status_t as S

from lddaemon.core import protocol, transport
from lddaemon.core.robot import REPO_ROOT
from lddaemon.daemon.ctl import CtlClient
from lddaemon.daemon.supervisor import LINK_FAULTS, SAFE_FAULTS, Fault

REPO = REPO_ROOT
NS = 1_000_000_000
STOP_TIMEOUT_S = 15.0  # a clean exit after SIGTERM takes ~0.1 s; generous for a loaded VM
STARTUP_S = 60.0  # [s] both processes up and the robot balancing (~3-4 s unloaded)
STANDUP_S = 1.0  # [s] stand-up move of the rig's daemon (default 2 s): saves time
# The relay's robot-side URL: the host URL's port + this. Host ports are 20000-30000 (tests,
# the campaign) and both stay below the kernel's ephemeral range (32768-60999), from which
# any socket may be handed a port and then block LCM's bind ("Address already in use").
ROBOT_PORT_OFFSET = -10000

HEALTHY_MODES = (S.BALANCING, S.WALKING, S.STOPPING)
# Daemon faults that put it in SAFE (the supervisor's own set), the robot's own freeze and a
# degraded link (the daemon starts no walk on it: a test after a link fault waits it out).
UNHEALTHY_FAULTS = int(SAFE_FAULTS | Fault.ROBOT_FROZEN | LINK_FAULTS)
HEALTHY_HOLD_S = 0.3  # [s] healthy this long counts as healthy (not a lucky tick)


def wait_until(pred: Callable[[], object], timeout_s: float, what: str, poll_s: float = 0.01):
    """Poll ``pred`` until it returns something truthy (returned) or fail after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = pred()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")
        time.sleep(poll_s)


def shifted_url(url: str, offset: int) -> str:
    """``url`` with its port moved by ``offset`` (a udpm URL of its own for the robot side)."""
    parts = urlsplit(url)
    host, _, port = parts.netloc.rpartition(":")
    return urlunsplit(parts._replace(netloc=f"{host}:{int(port) + offset}"))


# --- processes -------------------------------------------------------------------------------------

class Proc:
    """A Python subprocess (``python ARGS...``) started in ``cwd`` (the repo), output to ``log_path``."""

    def __init__(self, args: list[str], log_path: Path, env: dict[str, str] | None = None,
                 cwd: Path | None = None):
        self.args = args
        self.log_path = log_path
        self._log = open(log_path, "wb")  # noqa: SIM115 - closed in stop()/kill()
        self.started_ns = time.monotonic_ns()
        self.popen = subprocess.Popen([sys.executable, *args], cwd=cwd or REPO, stdout=self._log,
                                      stderr=subprocess.STDOUT, env=env)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def send(self, sig: int) -> None:
        self.popen.send_signal(sig)

    def log_text(self, start: int = 0) -> str:
        """The log from byte ``start`` on (see :meth:`log_size`)."""
        with open(self.log_path, "rb") as f:
            f.seek(start)
            return f.read().decode(errors="replace")

    def log_size(self) -> int:
        return self.log_path.stat().st_size

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> int:
        """SIGTERM and wait; returns the exit code (fails if it does not exit in time)."""
        if self.alive():
            self.popen.send_signal(signal.SIGCONT)  # in case it was left stopped
            self.popen.send_signal(signal.SIGTERM)
        try:
            rc = self.popen.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(f"pid {self.pid} did not exit {timeout_s} s after SIGTERM; "
                                 f"log:\n{self.log_text()[-3000:]}") from None
        self._log.close()
        return rc

    def kill(self) -> None:
        if self.alive():
            self.popen.send_signal(signal.SIGCONT)
            self.popen.kill()
            self.popen.wait(5)
        self._log.close()


def daemon_proc(url: str, log_path: Path, *sets: str, env: dict[str, str] | None = None,
                config: str | Path | None = None, cwd: Path | None = None) -> Proc:
    """``python -m lddaemon --url URL [--config FILE] --set ...`` (real time, 100 Hz)."""
    args = ["-m", "lddaemon", "--url", url]
    if config is not None:
        args += ["--config", str(config)]
    for s in sets:
        args += ["--set", s]
    return Proc(args, log_path, env=env, cwd=cwd)


def sim_proc(url: str, log_path: Path, scenario: str = "flat", sets: tuple[str, ...] = (),
             clock: str = "realtime", robot_config: Path | None = None) -> Proc:
    """``python -m sim_robot`` (real time by default; sim_robot.main.run behind its CLI);
    ``robot_config``: a RobotConfig file for the simulator only (e.g. weaker motors)."""
    args = ["-m", "sim_robot", "--url", url, "--clock", clock, "--scenario", scenario]
    if robot_config is not None:
        args += ["--robot-config", str(robot_config)]
    for s in sets:
        args += ["--set", s]
    return Proc(args, log_path)


# --- listening -------------------------------------------------------------------------------------

class Listener:
    """Records the traffic as (recv_ns, msg): ``statuses``, ``commands``, ``states`` on ``url``
    (the daemon's side) and ``truths`` (SIM_TRUTH) on ``robot_url`` (default: the same URL).

    Lists are appended by the drain thread only (list.append is atomic);
    read them through copies (``list(...)``) or by index.
    """

    def __init__(self, url: str, robot_url: str | None = None):
        self.tp = transport.Transport(url)
        self.robot_tp = self.tp if robot_url in (None, url) else transport.Transport(robot_url)
        self.statuses: list[tuple[int, ldlcm.daemon_status_t]] = []
        self.commands: list[tuple[int, ldlcm.robot_command_t]] = []
        self.states: list[tuple[int, ldlcm.robot_state_t]] = []
        self.truths: list[tuple[int, ldlcm.sim_truth_t]] = []

        def record(into: list) -> Callable[[object], None]:
            return lambda m: into.append((time.monotonic_ns(), m))

        self.tp.subscribe(transport.CH_STATUS, ldlcm.daemon_status_t,
                          protocol.validate_daemon_status, on_message=record(self.statuses))
        self.tp.subscribe(transport.CH_COMMAND, ldlcm.robot_command_t, on_message=record(self.commands))
        self.tp.subscribe(transport.CH_STATE, ldlcm.robot_state_t, on_message=record(self.states))
        self.robot_tp.subscribe(transport.CH_SIM_TRUTH, ldlcm.sim_truth_t,
                                on_message=record(self.truths))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="listener", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        tps = [self.tp] if self.robot_tp is self.tp else [self.tp, self.robot_tp]
        fds = [t.fileno() for t in tps]
        while not self._stop.is_set():
            ready, _, _ = select.select(fds, [], [], 0.02)
            for t in tps:
                if t.fileno() in ready:
                    t.drain(0.0)

    def last_status(self) -> ldlcm.daemon_status_t | None:
        return self.statuses[-1][1] if self.statuses else None

    def last_truth(self) -> ldlcm.sim_truth_t | None:
        return self.truths[-1][1] if self.truths else None

    def wait_status(self, pred: Callable[[ldlcm.daemon_status_t], bool], timeout_s: float,
                    what: str, after: int = 0) -> tuple[int, ldlcm.daemon_status_t]:
        """First (index, status) at index >= ``after`` satisfying ``pred``."""
        i = wait_until(lambda: _find(self.statuses, pred, after), timeout_s, what) - 1
        return i, self.statuses[i][1]

    def wait_truth(self, pred: Callable[[ldlcm.sim_truth_t], bool], timeout_s: float,
                   what: str, after: int = 0) -> tuple[int, ldlcm.sim_truth_t]:
        """First (index, truth) at index >= ``after`` satisfying ``pred``."""
        i = wait_until(lambda: _find(self.truths, pred, after), timeout_s, what) - 1
        return i, self.truths[i][1]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.tp.close()
        if self.robot_tp is not self.tp:
            self.robot_tp.close()


def _find(items: list, pred: Callable, after: int) -> int | None:
    for i in range(after, len(items)):
        if pred(items[i][1]):
            return i + 1  # truthy even for index 0
    return None


# --- the link ---------------------------------------------------------------------------------------

UP_CHANNELS = (transport.CH_STATE, transport.CH_MOCAP, transport.CH_HEIGHTMAP)  # robot -> host
DOWN_CHANNELS = (transport.CH_COMMAND,)  # host -> robot


@dataclass
class ChannelFault:
    """What the relay does to one channel. Times on the monotonic clock [ns]."""

    cut_until_ns: int = 0  # drop every message before this (a burst)
    loss: float = 0.0  # probability a message is dropped
    delay_ns: int = 0  # extra latency
    jitter_ns: int = 0  # + U(0, jitter): reorders packets when larger than their spacing
    rewrite: Callable[[bytes], bytes] | None = None  # applied to the next message only
    rewritten_ns: int = 0  # when the rewrite was applied (0: not yet)
    dropped: int = 0
    last_before_cut_ns: int = 0  # when the last packet before the cut went out
    first_drop_ns: int = 0
    last_drop_ns: int = 0


class LinkRelay:
    """Forwards the robot protocol between ``host_url`` (daemon) and ``robot_url`` (simulator).

    Up: LD_STATE, LD_MOCAP, LD_HEIGHTMAP; down: LD_COMMAND. Each channel has a
    :class:`ChannelFault` (``faults[channel]``), all inactive at start. One
    thread; a forwarded packet costs ~20-50 us, so the relay adds well under a
    millisecond to each direction (measured by the campaign's baseline).
    """

    def __init__(self, host_url: str, robot_url: str, seed: int = 0):
        self.host = transport.Transport(host_url)
        self.robot = transport.Transport(robot_url)
        self.rng = random.Random(seed)
        self.faults = {ch: ChannelFault() for ch in (*UP_CHANNELS, *DOWN_CHANNELS)}
        self.forwarded = dict.fromkeys(self.faults, 0)
        self.last_forward_ns = dict.fromkeys(self.faults, 0)  # when the last packet went out
        self._lock = threading.Lock()
        self._heap: list[tuple[int, int, transport.Transport, str, bytes]] = []
        self._n = 0
        for ch in UP_CHANNELS:
            self.robot.lc.subscribe(ch, self._handler(self.host)).set_queue_capacity(
                transport.QUEUE_CAPACITY)
        for ch in DOWN_CHANNELS:
            self.host.lc.subscribe(ch, self._handler(self.robot)).set_queue_capacity(
                transport.QUEUE_CAPACITY)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="relay", daemon=True)
        self._thread.start()

    def _handler(self, out: transport.Transport) -> Callable[[str, bytes], None]:
        def forward(channel: str, data: bytes) -> None:
            now = time.monotonic_ns()
            with self._lock:
                f = self.faults[channel]
                if now < f.cut_until_ns or (f.loss and self.rng.random() < f.loss):
                    f.dropped += 1
                    f.first_drop_ns = f.first_drop_ns or now
                    f.last_drop_ns = now
                    return
                if f.rewrite is not None:
                    data, f.rewrite, f.rewritten_ns = f.rewrite(data), None, now
                delay = f.delay_ns + (int(self.rng.uniform(0, f.jitter_ns)) if f.jitter_ns else 0)
                if delay > 0:
                    self._n += 1
                    heapq.heappush(self._heap, (now + delay, self._n, out, channel, data))
                    return
            self.forwarded[channel] += 1
            out.publish_raw(channel, data)
            self.last_forward_ns[channel] = time.monotonic_ns()
        return forward

    def _run(self) -> None:
        fds = {self.host.fileno(): self.host, self.robot.fileno(): self.robot}
        while not self._stop.is_set():
            with self._lock:
                due = self._heap[0][0] if self._heap else None
            timeout = 0.02 if due is None else max(0.0, min(0.02, (due - time.monotonic_ns()) / NS))
            ready, _, _ = select.select(list(fds), [], [], timeout)
            for fd in ready:
                while fds[fd].lc.handle_timeout(0) > 0:
                    pass
            now = time.monotonic_ns()
            while True:
                with self._lock:
                    if not self._heap or self._heap[0][0] > now:
                        break
                    _, _, out, channel, data = heapq.heappop(self._heap)
                self.forwarded[channel] += 1
                out.publish_raw(channel, data)
                self.last_forward_ns[channel] = time.monotonic_ns()

    def cut(self, channel: str, duration_s: float) -> int:
        """Drop every ``channel`` message for ``duration_s`` from now; returns now [ns]."""
        now = time.monotonic_ns()
        with self._lock:
            f = self.faults[channel]
            f.cut_until_ns, f.dropped, f.first_drop_ns = now + int(duration_s * NS), 0, 0
            f.last_before_cut_ns = self.last_forward_ns[channel]
        return now

    def set_loss(self, channel: str, loss: float) -> int:
        with self._lock:
            self.faults[channel].loss = loss
        return time.monotonic_ns()

    def set_delay(self, channel: str, delay_s: float, jitter_s: float = 0.0) -> int:
        with self._lock:
            f = self.faults[channel]
            f.delay_ns, f.jitter_ns = int(delay_s * NS), int(jitter_s * NS)
        return time.monotonic_ns()

    def rewrite_next(self, channel: str, fn: Callable[[bytes], bytes]) -> None:
        """Apply ``fn`` to the next ``channel`` packet (``faults[channel].rewritten_ns`` says when)."""
        with self._lock:
            f = self.faults[channel]
            f.rewrite, f.rewritten_ns = fn, 0

    def clear(self, channel: str | None = None) -> int:
        with self._lock:
            for ch in [channel] if channel else list(self.faults):
                f = self.faults[ch]
                f.cut_until_ns, f.loss, f.delay_ns, f.jitter_ns, f.rewrite = 0, 0.0, 0, 0, None
        return time.monotonic_ns()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.host.close()
        self.robot.close()


# --- malformed packets ---------------------------------------------------------------------------

INPUT_TYPES = {
    transport.CH_STATE: ldlcm.robot_state_t,
    transport.CH_MOCAP: ldlcm.mocap_t,
    transport.CH_HEIGHTMAP: ldlcm.heightmap_t,
    transport.CH_COMMAND: ldlcm.robot_command_t,
    transport.CH_OPERATOR: ldlcm.operator_command_t,
}


def valid_message(channel: str, seq: int = 10**9):
    """A plausible message for ``channel`` (the base of the corrupted ones)."""
    if channel == transport.CH_STATE:
        m = protocol.new_state()
        m.battery_voltage, m.cpu_temperature = 8.0, 45.0
    elif channel == transport.CH_MOCAP:
        m = protocol.new_mocap()
        m.trunk_pos, m.trunk_age = [0.0, 0.0, 0.12], 0
    elif channel == transport.CH_HEIGHTMAP:
        m = ldlcm.heightmap_t()
        m.nx = m.ny = 2
        m.resolution = 0.01
        m.height = [[0.0, 0.0], [0.0, 0.0]]
    elif channel == transport.CH_COMMAND:
        m = protocol.new_command()
    elif channel == transport.CH_SIM_PUSH:
        m = ldlcm.sim_push_t()
        m.impulse_W, m.duration = [0.5, 0.0, 0.0], 0.1
    else:
        m = ldlcm.operator_command_t()
        m.command = ldlcm.operator_command_t.GET_PARAM
        m.name = "speed"
    m.seq = seq
    return m


def _out_of_range(channel: str, m) -> str:
    """Set one value far outside what the protocol allows; returns what was done."""
    if channel == transport.CH_STATE:
        q = list(m.q)
        q[4] = 10.0  # FR hip_ry, far beyond its [-3.5, 2.4] rad limits
        m.q = q
        return "q[4] = 10 rad"
    if channel == transport.CH_MOCAP:
        m.trunk_quat = [0.0, 0.0, 0.0, 2.0]
        return "trunk_quat not unit (|q| = 2)"
    if channel == transport.CH_HEIGHTMAP:
        m.resolution = -0.01
        return "resolution -0.01 m"
    if channel == transport.CH_COMMAND:
        m.k = [-5.0] * 12
        return "k = -5 N m/rad (the robot refuses a negative gain)"
    m.command = 99
    return "unknown operator command 99"


def _set_non_finite(channel: str, m, value: float) -> str:
    if channel == transport.CH_STATE:
        m.imu_gyro = [0.0, value, 0.0]
        return "imu_gyro[1]"
    if channel == transport.CH_MOCAP:
        m.trunk_pos = [value, 0.0, 0.12]
        return "trunk_pos[0]"
    if channel == transport.CH_HEIGHTMAP:
        m.height = [[0.0, value], [0.0, 0.0]]
        return "height[0][1]"
    if channel == transport.CH_COMMAND:
        q = list(m.q_d)
        q[0] = value
        m.q_d = q
        return "q_d[0]"
    m.value = value
    return "value"


# (kind, transport reason the receiver must count it under)
MALFORMED_KINDS = (
    ("empty", transport.TRUNCATED),
    ("garbage", transport.FINGERPRINT),
    ("truncated", transport.TRUNCATED),
    ("trailing", transport.DECODE_ERROR),
    ("fingerprint", transport.FINGERPRINT),
    ("nan", transport.NON_FINITE),
    ("inf", transport.NON_FINITE),
    ("out_of_range", transport.OUT_OF_RANGE),
)


def malformed_packet(channel: str, kind: str, seq: int = 10**9, rng: random.Random | None = None
                     ) -> tuple[bytes, str]:
    """One malformed packet of ``kind`` (see :data:`MALFORMED_KINDS`) for ``channel``.

    Returns ``(data, description)``. ``garbage`` is random bytes (so a wrong
    fingerprint as far as the receiver can tell), ``truncated`` a valid
    message cut in half, ``trailing`` a valid one with bytes appended,
    ``fingerprint`` a valid message of another type, ``nan``/``inf`` a valid
    message with one float field non-finite, ``out_of_range`` one value
    outside the protocol's bounds (:func:`_out_of_range`).
    """
    rng = rng or random.Random(seq)
    m = valid_message(channel, seq)
    if kind == "empty":
        return b"", "0 bytes"
    if kind == "garbage":
        n = len(m.encode())
        return bytes(rng.getrandbits(8) for _ in range(n)), f"{n} random bytes"
    if kind == "truncated":
        data = m.encode()
        return data[: len(data) // 2], f"valid message cut to {len(data) // 2} of {len(data)} bytes"
    if kind == "trailing":
        return m.encode() + b"\x00" * 7, "valid message + 7 trailing bytes"
    if kind == "fingerprint":
        other = valid_message(transport.CH_OPERATOR if channel != transport.CH_OPERATOR
                              else transport.CH_COMMAND, seq)
        return other.encode(), f"a {type(other).__name__} (wrong fingerprint)"
    if kind in ("nan", "inf"):
        name = _set_non_finite(channel, m, math.nan if kind == "nan" else math.inf)
        return m.encode(), f"{kind} in {name}"
    if kind == "out_of_range":
        what = _out_of_range(channel, m)
        return m.encode(), what
    raise ValueError(f"unknown malformed kind {kind!r}")


# --- status helpers --------------------------------------------------------------------------------

def status_line(st) -> str:
    if st is None:
        return "none"
    return (f"tick {st.tick} {st.mode_name} faults={st.fault_names or '-'} "
            f"state_age {st.state_age_ms:.1f} ms rejected {st.rejected_messages}")


def fault_lines(log: str, edge: str, name: str) -> list[str]:
    """Log lines ``fault <edge>: A,B,...`` whose fault list holds ``name``."""
    out = []
    for line in log.splitlines():
        _, sep, names = line.partition(f"fault {edge}: ")
        if sep and name in names.split(","):
            out.append(line)
    return out


def is_hold_command(c: ldlcm.robot_command_t, q_hold, hold_kp: float, hold_kd: float) -> bool:
    """The damped posture hold of SAFE / of the exit command (daemon/command.py, fill_hold)."""
    C = ldlcm.robot_command_t
    return (list(c.servo_type) == [C.PD] * 12 and list(c.q_d) == list(q_hold)
            and list(c.k) == [hold_kp] * 12 and list(c.b) == [hold_kd] * 12
            and not any(c.qd_d) and not any(c.ff_d) and not any(c.tau_d)
            and not any(x for leg in c.force_gain for row in leg for x in row)
            and not any(x for f in c.f_d for x in f))


def daemon_tick_rate(points: list[tuple[int, int]]) -> float:
    """Ticks per second of the daemon's clock between the first and last of ``points``
    (``(utime [us], tick)`` of received statuses, in time order); nan if fewer than two."""
    if len(points) < 2 or points[-1][0] <= points[0][0]:
        return math.nan
    return (points[-1][1] - points[0][1]) * 1e6 / (points[-1][0] - points[0][0])


def tick_rate_hz(statuses: list[tuple[int, ldlcm.daemon_status_t]]) -> float:
    """The daemon's control ticks per second of its own clock over ``statuses`` (nan if
    fewer than two): each status carries its tick number and time, so a loop that stalls
    shows as a low rate however many of its statuses the listener heard, and a listener
    that falls behind or loses statuses under a flood of the group it shares (its arrival
    rate read 0 Hz and gaps of seconds while the daemon ticked at 100 Hz: docs/faults.md,
    "Fuzzing") does not."""
    return daemon_tick_rate(sorted((s.utime, s.tick) for _, s in statuses))


# --- the rig ------------------------------------------------------------------------------------------

@dataclass
class Mark:
    """Where the recordings stood at an instant (``t_ns``, monotonic)."""

    t_ns: int
    statuses: int
    truths: int
    commands: int
    states: int
    daemon_log: int
    sim_log: int


@dataclass
class RigOptions:
    """How a :class:`Rig` starts its processes.

    ``relay``: the daemon and the simulator on URLs of their own joined by a
    :class:`LinkRelay`; ``sim_sets`` / ``daemon_sets``: ``--set`` overrides;
    ``daemon_config``: a daemon config file (e.g. a copy to break on disk);
    ``sim_robot_config``: a RobotConfig file for the simulator only (e.g. weaker
    motors than the daemon's model assumes).
    """

    scenario: str = "flat"
    relay: bool = False
    sim_sets: tuple[str, ...] = ()
    daemon_sets: tuple[str, ...] = ()
    daemon_config: Path | None = None
    sim_robot_config: Path | None = None
    standup_s: float = STANDUP_S


@dataclass
class Rig:
    """Simulator + daemon as real processes on ``url``, the robot balancing after :meth:`start`.

    With ``options.relay`` the simulator runs on :func:`shifted_url` and a
    :class:`LinkRelay` joins the two. ``inject`` publishes on the daemon's
    URL, ``inject_robot`` on the simulator's (the same without a relay).
    """

    url: str
    workdir: Path
    options: RigOptions = field(default_factory=RigOptions)
    listener: Listener = None
    sim: Proc = None
    daemon: Proc = None
    relay: LinkRelay | None = None
    inject: transport.Transport = None
    inject_robot: transport.Transport = None
    ctl_tp: transport.Transport = None
    ctl: CtlClient = None  # on ctl_tp
    runs: int = 0  # processes started so far (names their log files)
    walked: bool = False  # this daemon has walked (set by :meth:`walk`, reset by :meth:`start_daemon`)

    @property
    def robot_url(self) -> str:
        return shifted_url(self.url, ROBOT_PORT_OFFSET) if self.options.relay else self.url

    def start(self, timeout_s: float = STARTUP_S) -> Rig:
        """Start listener, relay, simulator and daemon; return once the robot balances."""
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.listener = Listener(self.url, self.robot_url)
        # Injection from the caller's thread on transports of their own (the
        # listener's are drained by its thread).
        self.inject = transport.Transport(self.url)
        self.inject_robot = (self.inject if self.robot_url == self.url
                             else transport.Transport(self.robot_url))
        if self.options.relay:
            self.relay = LinkRelay(self.url, self.robot_url)
        self.ctl_tp = transport.Transport(self.url)
        self.ctl = CtlClient(self.ctl_tp)  # the operator's own client, as `lddaemon ctl` uses it
        self.start_sim()
        self.start_daemon()
        try:
            self.wait_status(lambda st: st.mode == S.BALANCING, timeout_s, "BALANCING")
        except AssertionError:
            self.close()
            raise
        return self

    def start_sim(self, sets: tuple[str, ...] | None = None) -> Proc:
        self.runs += 1
        o = self.options
        self.sim = sim_proc(self.robot_url, self.workdir / f"sim{self.runs}.log", o.scenario,
                            o.sim_sets if sets is None else sets, robot_config=o.sim_robot_config)
        return self.sim

    def start_daemon(self, *extra_sets: str) -> Proc:
        self.runs += 1
        self.walked = False
        o = self.options
        self.daemon = daemon_proc(self.url, self.workdir / f"daemon{self.runs}.log",
                                  f"behaviour.standup_s={o.standup_s}", *o.daemon_sets, *extra_sets,
                                  config=o.daemon_config)
        return self.daemon

    def close(self) -> None:
        for p in (self.daemon, self.sim):
            if p is not None:
                p.kill()
        if self.relay is not None:
            self.relay.close()
        if self.listener is not None:
            self.listener.close()
        for tp in {id(t): t for t in (self.ctl_tp, self.inject, self.inject_robot)
                   if t is not None}.values():
            tp.close()

    # -- observation --------------------------------------------------------------------------

    def logs(self) -> str:
        return (f"--- daemon log:\n{self.daemon.log_text()[-4000:]}\n"
                f"--- sim log:\n{self.sim.log_text()[-2000:]}")

    def mark(self) -> Mark:
        ls = self.listener
        return Mark(time.monotonic_ns(), len(ls.statuses), len(ls.truths), len(ls.commands),
                    len(ls.states), self.daemon.log_size(), self.sim.log_size())

    def statuses_since(self, m: Mark) -> list[tuple[int, ldlcm.daemon_status_t]]:
        return self.listener.statuses[m.statuses:]

    def truths_since(self, m: Mark) -> list[tuple[int, ldlcm.sim_truth_t]]:
        return self.listener.truths[m.truths:]

    def wait_status(self, pred, timeout_s, what, after=0):
        try:
            return self.listener.wait_status(pred, timeout_s, what, after)
        except AssertionError as e:
            raise AssertionError(f"{e}; last status: {status_line(self.listener.last_status())}\n"
                                 f"{self.logs()}") from None

    def wait_truth(self, pred, timeout_s, what, after=0):
        try:
            return self.listener.wait_truth(pred, timeout_s, what, after)
        except AssertionError as e:
            raise AssertionError(f"{e}\n{self.logs()}") from None

    def command(self, seq: int) -> ldlcm.robot_command_t:
        for _, c in reversed(self.listener.commands):
            if c.seq == seq:
                return c
        raise AssertionError(f"command {seq} never seen on LD_COMMAND")

    def healthy(self, modes=HEALTHY_MODES) -> bool:
        """Both processes alive, the daemon in one of ``modes`` without a SAFE fault or
        ROBOT_FROZEN, the robot (SIM_TRUTH) neither frozen nor fallen: now."""
        st, tr = self.listener.last_status(), self.listener.last_truth()
        return (self.sim.alive() and self.daemon.alive() and st is not None and tr is not None
                and st.mode in modes and not st.faults & UNHEALTHY_FAULTS
                and not tr.fallen and not tr.frozen)

    def wait_healthy(self, timeout_s: float, modes=HEALTHY_MODES, hold_s: float = HEALTHY_HOLD_S
                     ) -> int | None:
        """Receive time [ns] of the status from which the rig stayed :meth:`healthy` for
        ``hold_s``; None if that did not happen within ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        since = None
        while time.monotonic() < deadline:
            if self.healthy(modes):
                if since is None:
                    since = self.listener.statuses[-1][0]
                if time.monotonic_ns() - since >= hold_s * NS:
                    return since
            else:
                since = None
            time.sleep(0.02)
        return None

    # -- operator ---------------------------------------------------------------------------

    def operator(self, command: int, name: str = "", value: float = 0.0) -> int:
        """Send an operator_command_t as ``lddaemon ctl`` does; returns its seq."""
        return self.ctl.send(command, name, value)

    def request(self, command: int, name: str = "", value: float = 0.0, timeout_s: float = 5.0):
        """An operator request with a reply (SET_PARAM, GET_PARAM, SET_CONTROLLER); None on timeout."""
        return self.ctl.request(command, name, value, timeout_s)

    def walk(self, timeout_s: float = 10.0, retry_s: float = 0.5) -> None:
        """``lddaemon ctl start`` until the daemon walks (a request arriving while it is in
        SAFE, e.g. during a stall of the loaded machine, is dropped with that tick)."""
        m = self.mark()
        deadline = time.monotonic() + timeout_s
        while True:
            self.operator(ldlcm.operator_command_t.START)
            try:
                self.listener.wait_status(lambda st: st.mode == S.WALKING, retry_s, "WALKING",
                                          after=m.statuses)
                self.walked = True
                return
            except AssertionError:
                if time.monotonic() > deadline:
                    raise AssertionError(f"not WALKING {timeout_s:.0f} s after START; last status: "
                                         f"{status_line(self.listener.last_status())}\n{self.logs()}")\
                        from None
