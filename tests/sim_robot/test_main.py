"""The process over LCM (run inside tools/netns): lockstep determinism,
real-time pacing, watchdog and re-enable on the wire."""

import threading
import time

import numpy as np
import pytest
from ldlcm import robot_state_t

from sim_robot.main import run
from sim_robot.posture_client import PostureClient
from sim_robot.sim import nominal_posture

HOLD_K, HOLD_B = 20.0, 0.1
PACING_S = 10.0
PACING_TOL = 0.01  # issue 4: sim time / wall time within 1 %
JOIN_S = 30.0


def start(url, **kw):
    stop = threading.Event()
    th = threading.Thread(target=run, kwargs=dict(url=url, stop_event=stop, **kw), daemon=True)
    th.start()
    return th, stop


def client(url, sim_cfg, record=False):
    i = sim_cfg.initial
    return PostureClient(
        url, nominal_posture(i.hip_rx, i.hip_ry, i.knee_ry), HOLD_K, HOLD_B, record
    )


def lockstep_log(url, sim_cfg, seed):
    c = client(url, sim_cfg, record=True)
    th, stop = start(url, scenario="course", clock="lockstep", duration_s=1.0, seed=seed)
    deadline = time.monotonic() + JOIN_S
    while th.is_alive() and time.monotonic() < deadline:
        c.step(0.05)
    stop.set()
    th.join(5)
    c.close()
    return c.states


def test_lockstep_bit_identical(udpm_url, sim_cfg):
    a = lockstep_log(udpm_url, sim_cfg, seed=3)
    b = lockstep_log(udpm_url, sim_cfg, seed=3)
    assert len(a) == round(1.0 / sim_cfg.host_period) and a == b
    c = lockstep_log(udpm_url, sim_cfg, seed=4)
    assert c != a  # the seed matters (sensor noise)


def test_realtime_pacing(udpm_url, sim_cfg):
    c = client(udpm_url, sim_cfg)
    th, stop = start(udpm_url, scenario="flat", clock="realtime", duration_s=PACING_S + 1.0)
    try:
        first = None
        while True:
            st = c.step(1.0)
            assert st is not None, "no state from the real-time sim"
            now = time.monotonic()
            if first is None:
                first = (st.utime, now)
            if st.utime - first[0] >= PACING_S * 1e6:
                break
        ratio = (st.utime - first[0]) / 1e6 / (now - first[1])
        print(f"pacing ratio {ratio:.5f}")
        assert abs(ratio - 1.0) < PACING_TOL, ratio
    finally:
        stop.set()
        th.join(5)
        c.close()


def test_watchdog_over_lcm(udpm_url, sim_cfg):
    """Real time: commands stop -> FROZEN; a reenable command recovers."""
    c = client(udpm_url, sim_cfg)
    th, stop = start(udpm_url, scenario="flat", clock="realtime", duration_s=5.0)
    try:
        for _ in range(50):
            c.step(1.0)
        assert not c.last.status & robot_state_t.FROZEN
        c.answer = False
        last_cmd_utime = None
        frozen_utime = None
        for _ in range(40):
            st = c.step(1.0)
            last_cmd_utime = last_cmd_utime or st.utime
            if st.status & robot_state_t.FROZEN:
                frozen_utime = st.utime
                break
        assert frozen_utime is not None
        # states come every 10 ms: FROZEN is reported by the first state after the
        # 50 ms timeout (the exact +- one tick timing is checked in test_sim.py)
        assert frozen_utime - last_cmd_utime <= (sim_cfg.watchdog_timeout + 0.03) * 1e6
        c.answer = True
        for _ in range(5):  # without reenable it stays frozen
            st = c.step(1.0)
        assert st.status & robot_state_t.FROZEN
        c.reenable = True
        for _ in range(5):
            st = c.step(1.0)
        assert not st.status & robot_state_t.FROZEN and st.status & robot_state_t.WATCHDOG
        assert np.all(np.array(st.q_d) == c.cmd.q_d)
    finally:
        stop.set()
        th.join(5)
        c.close()


@pytest.mark.parametrize("argv", [["--help"]])
def test_main_help(argv, capsys):
    from sim_robot.main import main

    with pytest.raises(SystemExit):
        main(argv)
    assert "lockstep" in capsys.readouterr().out


def test_lockstep_waits_for_the_answer_to_its_own_state(sim_cfg):
    """A resent older command (the host timed out) or one computed from no state (a host
    started before the robot) does not end the lockstep wait: only a command echoing the
    state just sent does (else runs would depend on load)."""
    from lddaemon.core import config, transport
    from lddaemon.core.robot import RobotConfig
    from sim_robot.main import SimRunner
    from sim_robot.protocol import command_to_msg
    from sim_robot.scenarios import load_scenario
    from sim_robot.servo import pd_hold

    tp = transport.Transport("memq://")
    runner = SimRunner(sim_cfg, config.load(RobotConfig, "robot"), load_scenario("flat"), "lockstep",
                       tp, seed=0)
    i = sim_cfg.initial
    hold = pd_hold(nominal_posture(i.hip_rx, i.hip_ry, i.knee_ry), HOLD_K, HOLD_B)
    runner.publish_state()  # state 0
    tp.publish(transport.CH_COMMAND, command_to_msg(hold, seq=1, utime=0, state_seq=-1))  # no state
    tp.drain(0.0)
    assert not runner.answered
    tp.publish(transport.CH_COMMAND, command_to_msg(hold, seq=2, utime=0, state_seq=0))
    tp.drain(0.0)
    assert runner.answered
    runner.advance_period()
    runner.publish_state()  # state 1
    assert not runner.answered
    tp.publish(transport.CH_COMMAND, command_to_msg(hold, seq=2, utime=0, state_seq=0))  # resent
    tp.drain(0.0)
    assert not runner.answered
    tp.publish(transport.CH_COMMAND, command_to_msg(hold, seq=3, utime=0, state_seq=1))
    tp.drain(0.0)
    assert runner.answered
    tp.close()
