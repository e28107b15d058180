"""`lddaemon replay LOG` (issue 18, item 5): an LCM log of a lockstep run back into the
dashboards, and through a new daemon whose commands must equal the logged ones.

The log is written the way lcm-logger writes one (lddaemon.core.transport.write_log), of
every message on the shared memq:// transport of a lockstep run (simulator + daemon +
operator), in the order they were published.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time

import ldlcm
import numpy as np
import pytest

from lddaemon.core import robot, transport
from lddaemon.daemon import main as daemon_main
from lddaemon.daemon.config import load_configs
from lddaemon.daemon.ctl import CtlClient
from lddaemon.harness.lockstep import lockstep_pair
from lddaemon.replay import COMPARED, compare, operator_ticks
from lddaemon.telemetry import dashboards as dash

from .telemetry.test_recorder import LogLines, Recording

SIM_S = 4.0  # [s] stand-up, balance, a second of walking
OVERRIDES = {"behaviour.auto_walk": True, "behaviour.balance_s": 0.5}
SET = [arg for key, value in OVERRIDES.items() for arg in ("--set", f"{key}={str(value).lower()}")]
OPERATOR_AT_S = 1.0  # [s] an operator command in the log: a speed change while standing up


@pytest.fixture(scope="module")
def lockstep_log(tmp_path_factory):
    """(the LCM log of a short lockstep walk, its events)."""
    path = tmp_path_factory.mktemp("replay") / "run.lcmlog"
    tp = transport.Transport("memq://")
    events: list[transport.LogEvent] = []
    tp.lc.subscribe(".*", lambda channel, data: events.append(transport.LogEvent(len(events), channel, data)))
    sent = False
    for t in lockstep_pair(tp, load_configs("daemon", OVERRIDES), scenario="flat", duration_s=SIM_S):
        if t >= OPERATOR_AT_S and not sent:
            cmd = ldlcm.operator_command_t()
            cmd.seq, cmd.command, cmd.value = 1, cmd.SET_SPEED, 0.05
            tp.publish(transport.CH_OPERATOR, cmd)
            tp.drain(0.0)
            sent = True
    tp.close()
    transport.write_log(path, events)
    return path, events


def _channel(events, channel):
    return [e for e in events if e.channel == channel]


def test_replaying_a_lockstep_log_gives_the_logged_commands(lockstep_log, tmp_path, capsys):
    log_path, events = lockstep_log
    assert _channel(events, transport.CH_OPERATOR), "the log holds an operator command"
    rrd = tmp_path / "replayed.rrd"
    rc = daemon_main.main(["replay", str(log_path), "--save", str(rrd), "--check", "--config", "daemon",
                           *SET])
    out = capsys.readouterr().out.splitlines()
    assert rc == 0, out
    n_commands = len({transport.decode(ldlcm.robot_command_t, e.data)[0].state_seq
                      for e in _channel(events, transport.CH_COMMAND)})
    assert n_commands > 0.9 * SIM_S / 0.01
    assert out[1] == (f"replay: {n_commands} commands compared ({n_commands} logged, {n_commands} replayed, "
                      "0 logged without a replayed answer): all equal")
    # The dashboards: every logged state is in the recording.
    states = [transport.decode(ldlcm.robot_state_t, e.data)[0] for e in _channel(events, transport.CH_STATE)]
    t, q = Recording(rrd).scalars(dash.joint_path(robot.FR, robot.HIP_RY, "q"))
    assert np.allclose(t, [s.utime * 1e-6 for s in states])
    assert np.allclose(q, [s.q[robot.joint_index(robot.FR, robot.HIP_RY)] for s in states])
    assert out[0].startswith(f"replay: {len(events)} messages from {log_path}; dashboards in {rrd} (")


def test_another_configuration_gives_other_commands_and_says_where(lockstep_log, tmp_path, capsys):
    log_path, _ = lockstep_log
    rc = daemon_main.main(["replay", str(log_path), "--save", str(tmp_path / "r.rrd"), "--check",
                           "--controller", "HG-PD", *SET])
    line = capsys.readouterr().out.splitlines()[1]
    assert rc == 3
    assert " differ; the first at state_seq " in line and "commands differing per field: " in line


def test_no_daemon_rebuilds_the_dashboards_only(lockstep_log, tmp_path, capsys):
    log_path, events = lockstep_log
    rrd = tmp_path / "only.rrd"
    assert daemon_main.main(["replay", str(log_path), "--save", str(rrd), "--no-daemon", "--check"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 1 and out[0].startswith(f"replay: {len(events)} messages")
    n_status = len(_channel(events, transport.CH_STATUS))
    assert len(Recording(rrd).scalars(dash.daemon_path("compute_ms"))[0]) == n_status


def test_compare_reports_the_first_difference_and_unanswered_commands():
    def command(seq, q0=0.0):
        c = ldlcm.robot_command_t()
        c.state_seq, c.utime = seq, 1000 * seq  # utime (host clock) is never compared
        c.q_d = [q0] + [0.0] * (robot.NUM_JOINTS - 1)
        return c

    logged = [command(1), command(2, q0=0.5), command(3, q0=0.5), command(4)]
    replayed = [command(1), command(1), command(2, q0=0.25), command(3, q0=0.5)]
    replayed[0].utime = 99
    for offset, c in enumerate(logged):  # the live daemon had sent 18 commands before these
        c.seq = 18 + offset
    for c, seq in zip(replayed, (0, 0, 1, 3), strict=True):  # the last one is one too far
        c.seq = seq
    r = compare(logged, replayed)
    assert (r.logged, r.replayed, r.compared, r.differing, r.unanswered) == (4, 3, 3, 2, 1)
    assert r.first == (2, {"q_d": 0.25}) and r.fields == {"q_d": 1, "seq": 1}
    assert "utime" not in COMPARED and "q_d" in COMPARED and "state_seq" in COMPARED


def test_an_unreadable_log_is_one_line_and_exit_1(tmp_path, capsys):
    assert daemon_main.main(["replay", str(tmp_path / "none.lcmlog")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot read the LCM log" in err[0]


TWO_PROCESS_SIM_S = 3.0  # [s] of simulated time: stand-up and balancing
START_S = 60.0  # [s] for a process to start on the loaded shared machine
# The run with an operator: auto-walk off; once the robot balances, K_F_SETS changes of k_F
# (each changes the commands' force gains from the tick that takes it) about every
# K_F_EVERY_S of wall time, then a GOTO; the simulated time for them all to arrive (the
# lockstep run goes about 3-5x real time).
K_F_SETS, K_F_EVERY_S = 40, 0.01
GOTO_SIM_S = 7.0
GOTO_SET = ["--set", "behaviour.auto_walk=false"]





def _operate_when_balancing(udpm_url: str, done: threading.Event) -> None:
    """As ``lddaemon ctl set k_F ...`` (K_F_SETS times) and ``ctl goto 0.3 0 0`` from another
    terminal once the status says BALANCING: each at a moment of its own against the
    lockstep run's ticks."""
    with transport.Transport(udpm_url) as t:
        client = CtlClient(t)
        while not done.is_set():
            t.drain(0.01)
            st = client.status.msg
            if st is not None and st.mode == ldlcm.daemon_status_t.BALANCING:
                break
        for i in range(K_F_SETS):
            client.send(ldlcm.operator_command_t.SET_PARAM, name="k_F", value=0.05 + 0.05 * (i % 2))
            t.drain(K_F_EVERY_S)
        client.send(ldlcm.operator_command_t.GOTO, pose=(0.3, 0.0, 0.0))


def _record_two_process_run(udpm_url: str, log_path, sim_s: float = TWO_PROCESS_SIM_S,
                            daemon_args: tuple[str, ...] = (), operate: bool = False) -> None:
    """``operate``: with :func:`_operate_when_balancing` as a third party."""
    started = []
    done = threading.Event()

    def start(*cmd):
        started.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
        return started[-1]

    try:
        logger = start(str(robot.REPO_ROOT / "tools" / "lcm_logger"), f"--lcm-url={udpm_url}", "-f",
                       str(log_path))
        daemon = start(sys.executable, "-m", "lddaemon.daemon.main", "--url", udpm_url, "--lockstep", *SET,
                       *daemon_args)
        LogLines(daemon).wait_for("lddaemon running", START_S)
        if operate:
            threading.Thread(target=_operate_when_balancing, args=(udpm_url, done), daemon=True).start()
        time.sleep(0.5)  # the logger subscribed long since
        sim = start(sys.executable, "-m", "sim_robot", "--url", udpm_url, "--clock", "lockstep",
                    "--scenario", "flat", "--duration", str(sim_s))
        assert sim.wait(START_S + 120) == 0
        for proc, sig in ((daemon, signal.SIGTERM), (logger, signal.SIGINT)):
            proc.send_signal(sig)
            proc.wait(30)
    finally:
        done.set()
        for proc in started:
            if proc.poll() is None:
                proc.kill()
                proc.wait()


@pytest.mark.slow
def test_a_two_process_lockstep_run_logged_by_lcm_logger_replays_equal(udpm_url, tmp_path, capsys):
    """The README's case: sim-robot and lddaemon as two processes in lockstep over udpm, the
    traffic recorded by tools/lcm_logger (the real lcm-logger), then replayed: one live run,
    exactly (until session 9 about 1 run in 3 differed: the simulator took the daemon's
    command from no state as the answer to state 0, docs/faults.md "Reported" 12)."""
    log_path = tmp_path / "two.lcmlog"
    _record_two_process_run(udpm_url, log_path)
    rc = daemon_main.main(["replay", str(log_path), "--save", str(tmp_path / "two.rrd"), "--check", *SET])
    line = capsys.readouterr().out.splitlines()[1]
    assert rc == 0, line
    compared = int(line.split("replay: ")[1].split(" commands compared")[0])
    assert compared > 0.9 * TWO_PROCESS_SIM_S / 0.01 and line.endswith(": all equal")


@pytest.mark.slow
def test_operator_commands_from_another_process_replay_at_the_ticks_that_took_them(udpm_url, tmp_path,
                                                                                   capsys):
    """Commands from a third process reach the daemon at any moment of a lockstep period; the
    logger may write one after the state whose tick took it (2 runs in 5 with a GOTO
    differed before the statuses said which tick took each, LD_STATUS operator_seq /
    state_seq)."""
    log_path = tmp_path / "goto.lcmlog"
    _record_two_process_run(udpm_url, log_path, GOTO_SIM_S, tuple(GOTO_SET), operate=True)
    events = list(transport.read_log(log_path))
    statuses = [transport.decode(ldlcm.daemon_status_t, e.data)[0]
                for e in _channel(events, transport.CH_STATUS)]
    assert any(s.mode == ldlcm.daemon_status_t.WALKING for s in statuses)  # the GOTO was taken, live
    rc = daemon_main.main(["replay", str(log_path), "--save", str(tmp_path / "goto.rrd"), "--check", *SET,
                           *GOTO_SET])
    line = capsys.readouterr().out.splitlines()[1]
    assert rc == 0 and line.endswith(": all equal"), line


def _event(channel: str, msg) -> transport.LogEvent:
    return transport.LogEvent(0, channel, msg.encode())


def test_operator_ticks_place_a_command_at_the_tick_whose_status_shows_it_taken():
    """The log's order says only that a command arrived after one state; the statuses say
    which tick took it: here the one answering the state logged before it (seq 7), and a
    second command, logged at the same place, the next tick (seq 8)."""
    def status(state_seq, operator_seq):
        m = ldlcm.daemon_status_t()
        m.state_seq, m.operator_seq, m.mode_name, m.fault_names, m.phase = state_seq, operator_seq, "", "", ""
        m.controller, m.walk_reason = "", ""
        return _event(transport.CH_STATUS, m)

    def command(seq):
        m = ldlcm.operator_command_t()
        m.seq, m.name = seq, ""
        return _event(transport.CH_OPERATOR, m)

    state = ldlcm.robot_state_t()
    state.seq = 7
    events = [status(6, -1), _event(transport.CH_STATE, state), command(100), command(101), status(7, 100),
              status(8, 101), command(102)]
    assert operator_ticks(events) == {2: 7, 3: 8}  # the last one never shown taken: log order
