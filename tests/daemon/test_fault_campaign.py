"""The fault campaign's faults that test_faults.py does not cover, as tests (run inside tools/netns).

One shared rig for the module (lddaemon.harness.rig.Rig, the one tools/fault_campaign.py
uses): the simulator and the daemon as real processes, joined by a LinkRelay
so that a link can be cut at a known instant; started once (~4 s), checked
healthy before each test and restarted only if a test left it broken. The
daemon runs on a copy of config/daemon.yaml that the SIGHUP test breaks.

* malformed input on every daemon input channel (garbage, truncated, trailing
  bytes, wrong fingerprint, NaN, inf, out of range): each packet counted in
  ``rejected_messages``, BAD_INPUT, logged, the loop keeps publishing, no SAFE
  because of it;
* malformed and refused commands reaching the robot: dropped by the robot's
  transport (its log), a negative gain refused (COMMAND_REFUSED), the robot
  keeps obeying the daemon;
* a command-link burst longer than the watchdog: the robot freezes, the daemon
  shows ROBOT_FROZEN and re-enables it;
* foreign commands with a higher seq, and a daemon SIGKILL + restart: the robot
  freezes and the daemon (the restarted one) takes it back (sim_robot/servo.py:
  a re-enable while FROZEN is accepted whatever its seq);
* VICON outage: STALE_MOCAP -> SAFE, then stands up again;
* bad config at start-up (both programs: exit code 2, one line naming file and
  key) and on SIGHUP (refused, the old config stays in force).

Three tests pin daemon bugs the campaign found, fixed in lddaemon/daemon/app.py,
now in app.py and health.py (docs/faults.md, bugs 1-3). The last of them (START after STOP) runs last: before
the fix it took the rig's daemon down.

Timing: the machine is a shared 2-core VM whose load makes the state go stale
or the robot freeze now and then by itself; the tests therefore assert
orderings, counts and generous bounds, each named below with its reason.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time

import ldlcm
import numpy as np
import pytest
from ldlcm import daemon_status_t as S
from ldlcm import operator_command_t as Op
from ldlcm import robot_state_t as RS

from lddaemon.core import config as configlib
from lddaemon.core import protocol, transport
from lddaemon.core.robot import CONFIG_DIR, Q_MAX, Q_MIN
from lddaemon.daemon.config import load_configs
from lddaemon.daemon.supervisor import SAFE_FAULTS
from sim_robot.sim_config import SimConfig

from .harness import (
    MALFORMED_KINDS,
    REPO,
    Rig,
    RigOptions,
    malformed_packet,
    status_line,
    tick_rate_hz,
    wait_until,
)

HEALTHY_TIMEOUT_S = 15.0  # [s] for the shared rig to be healthy before a test (else restarted)
PACKET_GAP_S = 0.03  # [s] between injected packets: each in a tick of its own
SETTLE_S = 0.3  # [s] for the last messages and log lines to arrive
# The loop keeps publishing after a fault: a loop stuck on a bad packet publishes nothing.
# Compared with the rate just before the injection, because the shared VM's load alone
# can halve it (44-82 statuses/s measured at a load average of 14 with nothing injected).
RATE_FRACTION = 0.5
RATE_WINDOW_S = 1.0  # [s] before the injection
MAX_STATUS_GAP_S = 1.0  # [s] the loaded VM stalls the daemon for up to ~0.2-0.3 s
FREEZE_TIMEOUT_S = 2.0  # [s] watchdog 50 ms + a servo tick, with the loaded VM's lag
RECOVER_TIMEOUT_S = 10.0  # [s] re-enable / stand-up after a fault cleared
RESTART_TIMEOUT_S = 45.0  # [s] a restarted daemon: imports (~2 s unloaded) + stand-up
COMMAND_BURST_S = 0.15  # [s] > the 50 ms watchdog with margin
VICON_OUTAGE_S = 0.4  # [s] > safety.mocap_timeout_ms (100 ms) with margin
FLAP_OUTAGE_S = 0.6  # [s] long enough that a stall of the loaded VM cannot hide the flapping
# [ms] after the cut: timeout 100 - frame period 10 - VICON latency 5 - 5 margin
MOCAP_EARLIEST_SAFE_MS = 80.0
# a refused command does not advance the robot's seq: any lead within MAX_SEQ_JUMP will do
REFUSED_SEQ_AHEAD = protocol.MAX_SEQ_JUMP // 2
REFUSED_COUNT = 10
FOREIGN_COUNT = 20  # half of another session, half with a seq far ahead
REFUSAL_TIMEOUT_S = 5.0  # [s] counted in the next state (10 ms); generous for the loaded VM
CONFIG_EXIT_TIMEOUT_S = 60.0  # [s] a bad config must stop the program (imports on a loaded VM)
WALK_S = 1.0  # [s] of walking before STOP


@pytest.fixture(scope="module")
def _shared(tmp_path_factory):
    holder: dict[str, Rig] = {}
    yield holder
    if "rig" in holder:
        holder["rig"].close()


@pytest.fixture
def rig(_shared, udpm_url, tmp_path_factory) -> Rig:
    """The module's rig, healthy and balancing; (re)started on the first test's udpm URL."""
    r = _shared.get("rig")
    if r is not None and r.wait_healthy(HEALTHY_TIMEOUT_S, modes=(S.BALANCING,)) is None:
        r.close()
        r = None
    if r is None:
        workdir = tmp_path_factory.mktemp("fault_rig")
        config = workdir / "daemon.yaml"
        shutil.copy(CONFIG_DIR / "daemon.yaml", config)
        r = Rig(udpm_url, workdir, RigOptions(relay=True, daemon_config=config)).start()
        _shared["rig"] = r
        assert r.wait_healthy(HEALTHY_TIMEOUT_S, modes=(S.BALANCING,)) is not None, r.logs()
    return r


def assert_loop_alive(rig: Rig, m, what: str) -> float:
    """The daemon kept ticking after the mark: rate >= RATE_FRACTION of the rate before it,
    no gap over MAX_STATUS_GAP_S. Returns the rate after [statuses/s]."""
    ls = rig.listener
    before = [x for x in ls.statuses[:m.statuses] if x[0] >= m.t_ns - RATE_WINDOW_S * 1e9]
    after = ls.statuses[m.statuses:]
    rate_before, rate_after = tick_rate_hz(before), tick_rate_hz(after)
    assert len(after) >= 2, f"{what}: no statuses after the injection"
    gap = max((b[0] - a[0]) / 1e9 for a, b in zip(after, after[1:], strict=False))
    print(f"{what}: {rate_before:.0f} -> {rate_after:.0f} statuses/s, longest gap {gap * 1e3:.0f} ms")
    assert rig.daemon.alive(), what
    assert rate_after >= RATE_FRACTION * rate_before, (what, rate_before, rate_after)
    assert gap <= MAX_STATUS_GAP_S, (what, gap)
    return rate_after


def assert_no_safe_from(statuses, what: str) -> None:
    """Every SAFE status is explained by a SAFE fault (a stall of the loaded VM), never by ``what``."""
    for _, st in statuses:
        assert st.mode != S.SAFE or st.faults & SAFE_FAULTS, f"SAFE without a SAFE fault after {what}: " \
                                                             f"{status_line(st)}"
        assert not st.faults & S.FALL, f"FALL after {what}: {status_line(st)}"


# --- malformed input -----------------------------------------------------------------------------

@pytest.mark.parametrize("channel", [transport.CH_STATE, transport.CH_MOCAP, transport.CH_HEIGHTMAP,
                                     transport.CH_OPERATOR])
def test_malformed_input_is_counted_and_dropped(rig, channel):
    ls = rig.listener
    m = rig.mark()
    n0 = m.statuses
    rejected0 = ls.last_status().rejected_messages
    log0 = rig.daemon.log_size()
    for kind, _ in MALFORMED_KINDS:
        data, _what = malformed_packet(channel, kind)
        rig.inject.publish_raw(channel, data)
        time.sleep(PACKET_GAP_S)
    rig.wait_status(lambda st: st.rejected_messages >= rejected0 + len(MALFORMED_KINDS), 5.0,
                    f"{len(MALFORMED_KINDS)} rejected messages", after=n0)
    time.sleep(SETTLE_S)
    after = ls.statuses[n0:]
    print(f"{channel}: rejected {rejected0} -> {after[-1][1].rejected_messages}, BAD_INPUT in "
          f"{sum(1 for _, st in after if st.faults & S.BAD_INPUT)} ticks")
    # Each packet counted once, nothing else dropped.
    assert after[-1][1].rejected_messages == rejected0 + len(MALFORMED_KINDS)
    assert any(st.faults & S.BAD_INPUT for _, st in after)
    assert_loop_alive(rig, m, f"malformed {channel}")
    assert_no_safe_from(after, f"malformed {channel}")
    # Each reason logged (once per channel and reason: this test is the first to send them).
    log = rig.daemon.log_text(log0)
    for reason in {r for _, r in MALFORMED_KINDS}:
        assert log.count(f"dropping message on {channel}: {reason}") == 1, (reason, log[-3000:])


def test_malformed_and_refused_commands_at_the_robot(rig):
    ls = rig.listener
    sim_log0 = rig.sim.log_size()
    m = rig.mark()
    for kind in ("garbage", "truncated", "trailing", "nan"):
        data, _ = malformed_packet(transport.CH_COMMAND, kind)
        rig.inject_robot.publish_raw(transport.CH_COMMAND, data)
        time.sleep(PACKET_GAP_S)
    # A decodable command the robot must refuse: negative gains, seq just ahead of the
    # daemon's (so it is not dropped as a late packet first).
    # COMMAND_REFUSED lasts until the next accepted command (<= 10 ms later), so a state
    # shows it only if sampled in between: send several, a few ms apart.
    refused = ldlcm.robot_command_t.decode(ls.commands[-1][1].encode())
    refused.k = [-5.0] * 12
    seq0 = refused.seq + REFUSED_SEQ_AHEAD
    for i in range(REFUSED_COUNT):
        # a sender's own seq and time stamp: a copy with the daemon's utime is dropped as
        # inconsistent (transport.SEQUENCE_FIELDS) before the robot could refuse it
        refused.seq, refused.utime = seq0 + i, time.monotonic_ns() // 1000
        rig.inject_robot.publish(transport.CH_COMMAND, refused)
        time.sleep(0.007)
    wait_until(lambda: any(s.status & RS.COMMAND_REFUSED for _, s in ls.states[m.states:]), 2.0,
               "COMMAND_REFUSED in a robot state")
    seq_refused = ls.states[-1][1].command_seq
    time.sleep(SETTLE_S)
    log = rig.sim.log_text(sim_log0)
    for reason in (transport.FINGERPRINT, transport.TRUNCATED, transport.DECODE_ERROR,
                   transport.NON_FINITE):
        assert f"dropping message on LD_COMMAND: {reason}" in log, (reason, log)
    # The refused command never came into force; the robot keeps obeying the daemon.
    states = [s for _, s in ls.states[m.states:]]
    assert all(not seq0 <= s.command_seq < seq0 + REFUSED_COUNT for s in states)
    assert states[-1].command_seq > seq_refused and not states[-1].status & RS.COMMAND_REFUSED
    assert not any(tr.fallen for _, tr in ls.truths[m.truths:])
    assert_no_safe_from(ls.statuses[m.statuses:], "malformed commands")
    # (The loaded VM may freeze the robot by itself now and then: it must be back.)
    assert rig.wait_healthy(RECOVER_TIMEOUT_S, modes=(S.BALANCING,)) is not None, rig.logs()


# --- the link and the watchdog -------------------------------------------------------------------

def test_command_burst_freezes_the_robot_and_the_daemon_reenables_it(rig):
    ls = rig.listener
    freezes0 = ls.last_status().watchdog_freezes
    m = rig.mark()
    rig.relay.cut(transport.CH_COMMAND, COMMAND_BURST_S)
    i_frozen, _ = rig.wait_truth(lambda tr: tr.frozen, FREEZE_TIMEOUT_S, "the robot to freeze",
                                 after=m.truths)
    i_seen, seen = rig.wait_status(lambda st: st.faults & S.ROBOT_FROZEN, FREEZE_TIMEOUT_S,
                                   "ROBOT_FROZEN in the status", after=m.statuses)
    i_back, _ = rig.wait_truth(lambda tr: not tr.frozen, RECOVER_TIMEOUT_S, "the robot re-enabled",
                               after=i_frozen)
    assert rig.wait_healthy(RECOVER_TIMEOUT_S, modes=(S.BALANCING,)) is not None, rig.logs()
    frozen_ms = (ls.truths[i_frozen][0] - m.t_ns) / 1e6
    print(f"cut {COMMAND_BURST_S * 1e3:.0f} ms: robot FROZEN {frozen_ms:.0f} ms after the cut, "
          f"back {(ls.truths[i_back][0] - m.t_ns) / 1e6:.0f} ms after it; daemon mode {seen.mode_name}")
    assert ls.last_status().watchdog_freezes >= freezes0 + 1
    # The daemon re-enabled it: a command with reenable = 1 went out after it saw the freeze.
    assert any(c.reenable for t, c in ls.commands[m.commands:] if t >= ls.statuses[i_seen][0])
    # ROBOT_FROZEN is not a reason for SAFE; the robot stayed up.
    assert_no_safe_from(ls.statuses[m.statuses:], "a command burst")
    assert not any(tr.fallen for _, tr in ls.truths[m.truths:])


def test_foreign_and_far_ahead_commands_are_refused_by_the_robot(rig):
    """docs/lcm.md, "Who may move the robot": commands of another session (another host)
    and copies of the daemon's own with a seq far ahead (a stray or forged packet) are
    refused by the running robot and counted in its state; it never applies them, keeps
    the daemon's, does not freeze; the daemon reports FOREIGN_COMMAND."""
    ls = rig.listener
    m = rig.mark()
    foreign = ldlcm.robot_command_t.decode(ls.commands[-1][1].encode())
    foreign.servo_type = [ldlcm.robot_command_t.LIMP] * 12  # would drop the robot
    own_session = foreign.session
    # The counters before the first injection: the last state received before it (the first
    # one after the mark may already count it: (10, 9) counted once in CI, stop 23).
    first = ls.states[-1][1]
    for i in range(FOREIGN_COUNT):
        foreign.utime = time.monotonic_ns() // 1000  # another host's clock
        # The other session's seqs of its own, far from the daemon's: one equal to a seq the
        # daemon sent within the last 128 commands, with other content, never reaches the
        # servo (the transport drops it as inconsistent), and this test fails to count it
        # (it did while the daemon had sent fewer than about 160).
        foreign.session, foreign.seq = (own_session + 1, 10**8 + i) if i % 2 else (own_session, 10**9 + i)
        rig.inject_robot.publish(transport.CH_COMMAND, foreign)
        time.sleep(0.01)
    states = wait_until(lambda: [s for _, s in ls.states[m.states:]
                                 if s.foreign_commands > first.foreign_commands
                                 and s.seq_jumps > first.seq_jumps], REFUSAL_TIMEOUT_S,
                        "the robot to count both kinds of refused command")

    def refused() -> tuple[int, int]:
        last = ls.states[-1][1]
        return last.foreign_commands - first.foreign_commands, last.seq_jumps - first.seq_jumps

    try:
        wait_until(lambda: min(refused()) >= FOREIGN_COUNT // 2, REFUSAL_TIMEOUT_S,
                   "every refused command counted")
    except AssertionError as e:
        raise AssertionError(f"{e}: (foreign, seq jumps) counted {refused()}; {rig.logs()}") from None
    assert states and all(s.session == own_session for _, s in ls.states[m.states:])
    assert all(s.command_seq < 10**9 for _, s in ls.states[m.states:])  # never applied
    rig.wait_status(lambda st: st.faults & S.FOREIGN_COMMAND, 2.0, "FOREIGN_COMMAND", after=m.statuses)
    # A freeze the injection caused starts at least a watchdog timeout after it began: one
    # sooner is the loaded machine's (the daemon starved before the mark; in make test a
    # freeze began 2 ms after it, the daemon's commands then in order).
    # Nor is one right after the robot itself stopped for longer than a watchdog timeout (its
    # states stopped coming): a stalled simulator catches up on resuming faster than commands
    # follow, and its watchdog freezes it (docs/faults.md, rows 1a-1b; CI at f3f6d2c: the
    # daemon saw STALE_STATE for 147 ms, then the freeze, the refused commands never applied).
    watchdog_ns = configlib.load(SimConfig, "sim").watchdog_timeout * 1e9
    state_times = [t for t, _ in ls.states]

    def robot_stalled_before(t_ns: int) -> bool:
        recent = [t for t in state_times if t_ns - 10 * watchdog_ns <= t <= t_ns]
        return len(recent) < 2 or any(b - a > watchdog_ns for a, b in zip(recent, recent[1:], strict=False))

    truths = ls.truths[max(0, m.truths - 1):]
    frozen = [t for (_, a), (t, b) in zip(truths, truths[1:], strict=False)
              if b.frozen and not a.frozen and t - m.t_ns >= watchdog_ns and not robot_stalled_before(t)]
    sent = [(round((t - m.t_ns) / 1e6), c.seq) for t, c in ls.commands[m.commands:]][:40]
    assert not frozen, (f"the robot froze {len(frozen)} times from {(frozen[0] - m.t_ns) / 1e6:.0f} "
                        "ms after the injection began (a refused command applied, or the daemon "
                        f"starved?); commands (ms, seq): {sent}")
    assert not any(tr.fallen for _, tr in ls.truths[m.truths:])


def test_vicon_outage_goes_safe_then_stands_up_again(rig):
    ls = rig.listener
    m = rig.mark()
    rig.relay.cut(transport.CH_MOCAP, VICON_OUTAGE_S)
    i_safe, safe = rig.wait_status(lambda st: st.mode == S.SAFE and st.faults & S.STALE_MOCAP,
                                   VICON_OUTAGE_S + 1.0, "SAFE with STALE_MOCAP", after=m.statuses)
    print(f"VICON cut: SAFE {(ls.statuses[i_safe][0] - m.t_ns) / 1e6:.0f} ms after the cut "
          f"(timeout 100 ms)")
    # Not before the pose is 100 ms old (safety.mocap_timeout_ms), on the host clock from
    # the cut: the last pose arrived up to a frame before it and was 5 ms old on arrival.
    assert (ls.statuses[i_safe][0] - m.t_ns) / 1e6 >= MOCAP_EARLIEST_SAFE_MS
    time.sleep(VICON_OUTAGE_S)
    rig.wait_status(lambda st: st.mode == S.STANDING_UP, RECOVER_TIMEOUT_S, "standing up again",
                    after=i_safe)
    assert rig.wait_healthy(RECOVER_TIMEOUT_S, modes=(S.BALANCING,)) is not None, rig.logs()
    assert not any(tr.fallen for _, tr in ls.truths[m.truths:])
    assert safe.faults & S.STALE_MOCAP and rig.daemon.alive()


def test_vicon_outage_holds_safe_without_flapping(rig):
    ls = rig.listener
    m = rig.mark()
    rig.relay.cut(transport.CH_MOCAP, FLAP_OUTAGE_S)
    time.sleep(FLAP_OUTAGE_S)
    end = len(ls.statuses)
    rig.wait_healthy(RECOVER_TIMEOUT_S, modes=(S.BALANCING,))
    modes = [st.mode_name for _, st in ls.statuses[m.statuses:end]]
    changes = sum(1 for a, b in zip(modes, modes[1:], strict=False) if a != b)
    print(f"{changes} mode changes during a {FLAP_OUTAGE_S * 1e3:.0f} ms VICON outage")
    # Into SAFE once; a stall of the loaded VM may add a pair (the bug gives ~20-40).
    assert changes <= 4, changes


def test_vicon_reporting_the_trunk_unseen_goes_stale(rig):
    ls = rig.listener
    m = rig.mark()
    n = {"age": 0}

    def unseen(data: bytes) -> bytes:
        msg = ldlcm.mocap_t.decode(data)
        n["age"] += 1
        msg.trunk_age = n["age"]
        return msg.encode()

    end = time.monotonic() + 0.5
    while time.monotonic() < end:  # every frame for 0.5 s: trunk age 1, 2, 3, ...
        if rig.relay.faults[transport.CH_MOCAP].rewrite is None:
            rig.relay.rewrite_next(transport.CH_MOCAP, unseen)
        time.sleep(0.001)
    time.sleep(SETTLE_S)
    rig.wait_healthy(RECOVER_TIMEOUT_S, modes=(S.BALANCING,))
    assert n["age"] >= 30  # the trunk was reported unseen for >= 300 ms (timeout 100 ms)
    assert any(st.faults & S.STALE_MOCAP for _, st in ls.statuses[m.statuses:])


# --- bad config -----------------------------------------------------------------------------------

def test_sighup_with_a_bad_config_keeps_the_old_one(rig):
    config = rig.options.daemon_config
    good = config.read_text()
    reply = rig.request(Op.SET_PARAM, "k_F", 0.2)
    assert reply is not None and reply.ok and reply.value == 0.2
    log0 = rig.daemon.log_size()
    m = rig.mark()
    try:
        config.write_text(good.replace("period_s: 0.01", "period_s: fast"))
        rig.daemon.send(signal.SIGHUP)
        wait_until(lambda: "reload refused" in rig.daemon.log_text(log0), 5.0, "the refusal")
        refused = next(ln for ln in rig.daemon.log_text(log0).splitlines() if "reload refused" in ln)
        assert str(config) in refused and "period_s" in refused, refused  # file and key
        kept = rig.request(Op.GET_PARAM, "k_F")
        assert kept is not None and kept.value == 0.2  # the old config is still in force
        time.sleep(SETTLE_S)
        assert_no_safe_from(rig.statuses_since(m), "a refused reload")
        assert_loop_alive(rig, m, "a refused reload")
    finally:
        config.write_text(good)
    # The good file: a reload does take its values (so the check above can fail).
    log1 = rig.daemon.log_size()
    rig.daemon.send(signal.SIGHUP)
    wait_until(lambda: "reloaded controller and planner parameters" in rig.daemon.log_text(log1), 5.0,
               "the reload")
    assert rig.request(Op.GET_PARAM, "k_F").value == load_configs().controller.k_F


# (program, arguments, the error line must hold these); each started with a memq:// URL.
# Every ConfigError takes the same exit path in each program (test_config.py covers the
# loader's messages), so one case per program and the scenario file of sim_robot suffice.
BAD_CONFIGS = [
    ("lddaemon", ["--set", "safety.nosuch=1"], ("config/daemon.yaml", "safety.nosuch")),
    ("sim_robot", ["--set", "watchdog_timeout=fast"], ("config/sim.yaml", "watchdog_timeout")),
    ("sim_robot", ["--scenario", "nosuch"], ("nosuch.yaml", "no such scenario")),
]


def test_bad_config_at_startup_exits_2_naming_file_and_key():
    procs = [(prog, needles, subprocess.Popen([sys.executable, "-m", prog, "--url", "memq://", *args],
                                              cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                              text=True))
             for prog, args, needles in BAD_CONFIGS]
    for prog, needles, p in procs:
        out, _ = p.communicate(timeout=CONFIG_EXIT_TIMEOUT_S)
        lines = [ln for ln in out.splitlines() if ln.strip()]
        assert p.returncode == 2, (prog, p.returncode, out)
        assert "Traceback" not in out, out
        errors = [ln for ln in lines if "bad configuration" in ln]
        assert len(errors) == 1 and all(n in errors[0] for n in needles), (prog, needles, out)


# --- the daemon killed ----------------------------------------------------------------------------

def test_daemon_sigkill_freezes_the_robot_and_a_restarted_daemon_takes_it_back(rig):
    ls = rig.listener
    m = rig.mark()
    rig.daemon.popen.kill()
    i_frozen, _ = rig.wait_truth(lambda tr: tr.frozen, FREEZE_TIMEOUT_S, "the robot to freeze",
                                 after=m.truths)
    last_cmd = ls.commands[-1][0]  # the daemon is dead: its last command on the wire
    print(f"SIGKILL: robot FROZEN {(ls.truths[i_frozen][0] - m.t_ns) / 1e6:.0f} ms after the kill, "
          f"{(ls.truths[i_frozen][0] - last_cmd) / 1e6:.0f} ms after the last command seen on the wire")
    # The frozen robot holds its posture (PD to the angles at the freeze, frozen.k = 3 N m/rad).
    time.sleep(0.5)
    assert not any(tr.fallen for _, tr in ls.truths[m.truths:])
    rig.daemon.kill()
    m2 = rig.mark()
    rig.start_daemon()
    rig.wait_truth(lambda tr: not tr.frozen, RESTART_TIMEOUT_S, "the restarted daemon to re-enable",
                   after=m2.truths)
    assert rig.wait_healthy(RESTART_TIMEOUT_S, modes=(S.BALANCING,)) is not None, rig.logs()
    st = ls.states[-1][1]
    assert not st.status & RS.FROZEN and st.status & RS.WATCHDOG  # WATCHDOG stays latched
    assert not any(tr.fallen for _, tr in ls.truths[m2.truths:])


# --- operator sequences (last: it kills the rig's daemon) -----------------------------------------

def test_walk_stop_walk_again_keeps_the_daemon_alive(rig):
    ls = rig.listener
    rig.walk()
    time.sleep(WALK_S)
    if ls.last_status().mode != S.WALKING:
        # A stall of the loaded machine degraded the link, which stops a walk by design (and a
        # STOP then would sit the balancing robot down): walk again (CI, session 11).
        rig.walk()
    rig.operator(Op.STOP)
    rig.wait_status(lambda st: st.mode == S.BALANCING, RECOVER_TIMEOUT_S, "BALANCING after STOP",
                    after=len(ls.statuses))
    # A stall of the loaded machine just before the STOP degrades the link, and the daemon
    # refuses new walks until it is healthy again, by design ("operator start refused", CI,
    # session 16): the second START is sent to a healthy, balancing daemon.
    assert rig.wait_healthy(RECOVER_TIMEOUT_S, modes=(S.BALANCING,)) is not None, rig.logs()
    m = rig.mark()
    rig.operator(Op.START)
    rig.wait_status(lambda st: st.mode == S.WALKING, RECOVER_TIMEOUT_S, "WALKING after STOP and START",
                    after=m.statuses)
    assert rig.daemon.alive(), rig.daemon.log_text()[-1500:]


# --- the robot's rule, unit level -----------------------------------------------------------------

def test_servo_reenable_while_frozen_accepts_a_restarted_hosts_seq():
    from sim_robot.servo import PD, Servo, ServoCommand

    servo = Servo(np.full(12, 2.5), Q_MIN, Q_MAX, watchdog_timeout=0.05, frozen_k=3.0, frozen_b=0.05,
                  motion_limit_margin=0.01)

    def cmd(seq, reenable=False):
        return ServoCommand(servo_type=np.full(12, PD, np.int8), k=np.full(12, 5.0), seq=seq,
                            reenable=reenable)

    assert servo.receive(cmd(5000), 0.0)
    servo.update(0.1, np.zeros(12), np.zeros(12), np.zeros((4, 3)))  # 100 ms without a command
    assert servo.frozen
    assert not servo.receive(cmd(1), 0.1) and servo.frozen  # no reenable: ignored
    assert servo.receive(cmd(2, reenable=True), 0.1) and not servo.frozen  # a new host session
    assert servo.applied_seq == 2
    assert not servo.receive(cmd(2), 0.1) and servo.late_packets >= 1  # running: late as before
    assert servo.receive(cmd(3), 0.1)
