"""Fault handling end to end against sim_robot (issue 7); run inside tools/netns.

The simulator (``python -m sim_robot``, real-time clock) and the daemon
(``python -m lddaemon``, 100 Hz) are real processes on a udpm port of their
own; the test listens to LD_STATUS / LD_COMMAND / LD_STATE and injects
messages. Each test starts from the robot balancing.

* stale state: the simulator is stopped (SIGSTOP) -> SAFE with STALE_STATE
  within 3 ticks of the last state (counted in ticks: ``robot_command_t.seq``
  of the tick that consumed the last state vs ``daemon_status_t.tick`` of the
  first SAFE status); the fault is logged exactly once when it starts and once
  when it clears (SIGCONT) and the daemon carries on.
* NaN in a state field: dropped and counted (``rejected_messages``), BAD_INPUT
  in the status, never used for a command, the daemon keeps running; with
  only NaN states arriving it goes SAFE (the state goes stale).
* SIGTERM: the last command on the wire is the safe command (damped hold of
  the last measured posture).
"""

from __future__ import annotations

import math
import signal
import time

import ldlcm
import numpy as np
import pytest
from ldlcm import daemon_status_t as S

from lddaemon.core import transport
from lddaemon.daemon.config import load_configs
from lddaemon.daemon.supervisor import SAFE_FAULTS

from . import harness
from .harness import Rig, status_line

SIM_STALL_S = 0.2  # [s] simulator stopped; < safety.resume_within_s, so the daemon resumes
STALE_TICKS = 3  # issue 7: stale state -> SAFE within 3 ticks (state_timeout_ms 30, 10 ms ticks)
NAN_SEQ0 = 10**9  # seq of the injected NaN states: far from the simulator's own
NAN_COUNT = 5
NAN_GAP_S = 0.03  # [s] between injected NaN states (each in a tick of its own)
SETTLE_S = 0.3  # [s] for the last messages and log lines to arrive

SAFETY = load_configs().daemon.safety


@pytest.fixture
def rig(tmp_path, udpm_url):
    """Simulator + daemon (lddaemon.harness.rig.Rig), robot balancing."""
    r = Rig(udpm_url, tmp_path).start()
    try:
        time.sleep(0.2)  # a few ticks of balancing
        yield r
    finally:
        r.close()


def is_hold_command(c: ldlcm.robot_command_t, q_hold) -> bool:
    """The damped posture hold of SAFE / of the exit command (daemon/command.py, fill_hold)."""
    return harness.is_hold_command(c, q_hold, SAFETY.hold_kp, SAFETY.hold_kd)


def assert_fault_edges_logged_once(rig: Rig) -> dict[str, int]:
    return harness.assert_fault_edges_logged_once(rig.listener.statuses, rig.daemon.log_text(),
                                                  rig.logs())


def test_stale_state_safe_within_3_ticks_logged_once(rig):
    ls = rig.listener
    n0 = len(ls.statuses)
    rig.sim.send(signal.SIGSTOP)
    try:
        i_safe, safe = rig.wait_status(lambda st: st.mode == S.SAFE, 5.0, "SAFE", after=n0)
        time.sleep(SIM_STALL_S)
    finally:
        rig.sim.send(signal.SIGCONT)
    assert safe.faults & S.STALE_STATE, status_line(safe)
    assert all(st.mode == S.BALANCING for _, st in ls.statuses[n0:i_safe])
    # SAFE on the first tick at which the state is older than the timeout ...
    before = ls.statuses[i_safe - 1][1]
    assert before.state_age_ms <= SAFETY.state_timeout_ms < safe.state_age_ms, \
        (status_line(before), status_line(safe))
    # ... which is within 3 ticks of the last state's arrival. The command of
    # tick k has seq k (one per tick) and names the state it was computed from.
    last_seq = rig.command(safe.tick).state_seq
    consumed = min(c.seq for _, c in ls.commands if c.state_seq == last_seq)
    st_consumed = next(st for _, st in ls.statuses if st.tick == consumed)
    # A state handled after its tick's deadline (the process was preempted
    # while draining; that tick then ran late) arrived in the next tick slot:
    # count the ticks from there, on the 10 ms grid the timeout is measured on.
    arrived_late = st_consumed.state_age_ms < st_consumed.lateness_ms
    ticks = safe.tick - consumed - arrived_late
    print(f"SAFE {ticks} ticks after the last state's arrival (ticks {consumed} -> {safe.tick}"
          f"{', arrived after its deadline' if arrived_late else ''}; state age "
          f"{before.state_age_ms:.1f} -> {safe.state_age_ms:.1f} ms)")
    assert 1 <= ticks <= STALE_TICKS, (ticks, status_line(st_consumed), status_line(safe))
    # SAFE holds the last measured posture.
    q_last = next(s.q for _, s in reversed(ls.states) if s.seq == last_seq)
    assert is_hold_command(rig.command(safe.tick), q_last)

    # The simulator continues: the fault clears and the daemon carries on.
    i_ok, ok = rig.wait_status(lambda st: not st.faults & S.STALE_STATE, 10.0,
                               "STALE_STATE to clear", after=i_safe)
    _, resumed = rig.wait_status(lambda st: st.mode != S.SAFE, 10.0, "leaving SAFE", after=i_ok)
    print(f"cleared at tick {ok.tick} ({ok.tick - safe.tick} ticks in SAFE), "
          f"then {resumed.mode_name}")
    assert resumed.mode in (S.BALANCING, S.STANDING_UP), status_line(resumed)
    assert all(st.faults & S.STALE_STATE for _, st in ls.statuses[i_safe:i_ok])
    time.sleep(SETTLE_S)
    assert rig.daemon.stop() == 0
    time.sleep(SETTLE_S)
    starts = assert_fault_edges_logged_once(rig)
    # At start-up (no robot yet) and ours; more only if the loaded machine let the sim lag.
    assert starts["STALE_STATE"] >= 2
    print(f"fault starts, each logged once: {({k: v for k, v in starts.items() if v})}")


def test_nan_state_counted_rejected_then_safe(rig):
    ls = rig.listener
    injector = transport.Transport(rig.listener.tp.url)
    try:
        bad = ldlcm.robot_state_t.decode(ls.states[-1][1].encode())
        bad.q = list(bad.q)
        bad.q[3] = math.nan  # FR hip_rx
        rejected0 = ls.last_status().rejected_messages
        n0 = len(ls.statuses)
        for i in range(NAN_COUNT):
            bad.seq = NAN_SEQ0 + i
            injector.publish(transport.CH_STATE, bad)
            time.sleep(NAN_GAP_S)
        rig.wait_status(lambda st: st.rejected_messages >= rejected0 + NAN_COUNT, 5.0,
                        "the NaN states to be counted", after=n0)
        time.sleep(SETTLE_S)
        after = [st for _, st in ls.statuses[n0:]]
        print(f"BAD_INPUT in {sum(1 for st in after if st.faults & S.BAD_INPUT)} of "
              f"{len(after)} ticks; rejected {rejected0} -> {after[-1].rejected_messages}")
        assert after[-1].rejected_messages == rejected0 + NAN_COUNT
        assert any(st.faults & S.BAD_INPUT for st in after)
        # A dropped message is no reason for SAFE (only a stale state is, should the
        # loaded machine let the simulator lag).
        prev = ls.statuses[n0 - 1][1]
        for st in after:
            assert st.mode != S.SAFE or prev.mode == S.SAFE or st.faults & SAFE_FAULTS, \
                status_line(st)
            prev = st

        # Only NaN states arrive (the simulator is stopped): the state goes stale -> SAFE.
        n1 = len(ls.statuses)
        rig.sim.send(signal.SIGSTOP)
        rejected1 = after[-1].rejected_messages
        sent = 0
        deadline = time.monotonic() + 5.0
        safe = None
        while time.monotonic() < deadline:
            bad.seq = NAN_SEQ0 + NAN_COUNT + sent
            injector.publish(transport.CH_STATE, bad)
            sent += 1
            time.sleep(0.01)
            safe = next((st for _, st in ls.statuses[n1:] if st.mode == S.SAFE), None)
            if safe is not None and sent >= 30:
                break
        time.sleep(SETTLE_S)
        last = ls.last_status()
        assert safe is not None, f"no SAFE with only NaN states; {status_line(last)}\n{rig.logs()}"
        print(f"only NaN: SAFE ({safe.fault_names}) at tick {safe.tick}; {sent} sent, "
              f"rejected {rejected1} -> {last.rejected_messages}")
        assert safe.faults & S.STALE_STATE
        assert last.mode == S.SAFE and last.rejected_messages == rejected1 + sent
        assert last.tick > safe.tick and rig.daemon.alive()  # still ticking
    finally:
        rig.sim.send(signal.SIGCONT)
        injector.close()
    # Never used: no command was computed from a NaN state, every command is finite.
    cmds = [c for _, c in ls.commands]
    assert max(c.state_seq for c in cmds) < NAN_SEQ0
    assert all(np.isfinite(c.q_d).all() and np.isfinite(c.ff_d).all() for c in cmds)
    log = rig.daemon.log_text()
    assert log.count("dropping message on LD_STATE: non_finite (q)") == 1, rig.logs()
    # BAD_INPUT starts and clears with each dropped message: each edge logged once.
    assert rig.daemon.stop() == 0
    time.sleep(SETTLE_S)
    assert assert_fault_edges_logged_once(rig)["BAD_INPUT"] >= 1


def test_sigterm_last_command_is_safe(rig):
    ls = rig.listener
    balancing = ls.commands[-1][1]
    rc = rig.daemon.stop()
    assert rc == 0, rig.logs()
    time.sleep(SETTLE_S)
    last = ls.commands[-1][1]
    assert last.seq == max(c.seq for _, c in ls.commands)  # also the last sent
    q_last = next((s.q for _, s in reversed(ls.states) if s.seq == last.state_seq), None)
    assert q_last is not None, f"state {last.state_seq} of the last command not seen"
    assert is_hold_command(last, q_last), (list(last.servo_type), list(last.k), list(last.b),
                                           list(last.ff_d), list(last.q_d), list(q_last))
    # ... and it differs from what balancing sends (force control, feedforward).
    assert not is_hold_command(balancing, balancing.q_d)
    harness.wait_until(lambda: "safe command published" in rig.daemon.log_text(), 5.0,
                       "the exit log line")
    print(f"last command seq {last.seq} (state {last.state_seq}): PD hold k={last.k[0]} "
          f"b={last.b[0]}; the sim kept running: {rig.sim.alive()}")
