"""Pushes on the trunk (config/sim.yaml ``pushes``, sim_robot/pushes.py)."""

import mujoco
import numpy as np
import pytest

from lddaemon.core import config
from lddaemon.core.config import ConfigError
from sim_robot.pushes import PushSchedule
from sim_robot.scenarios import load_scenario
from sim_robot.sim import SimRobot
from sim_robot.sim_config import PushConfig, SimConfig

# [N s] the whole robot's momentum change against the configured impulse, in free flight
# without gravity: exact in the continuous equations (every other force is internal), left
# to MuJoCo's implicitfast step with joint damping and its constraint solver (frictionloss)
# over 100 ticks; measured 2e-7 (x) to 1.1e-5 (z) N s on a 1.1 N s impulse.
MOMENTUM_TOL = 1e-4


def push(trigger="time", at=0.05, impulse=(1.0, -0.5, 0.25), duration=0.1) -> dict:
    return {"trigger": trigger, "at": at, "impulse_W": list(impulse), "duration": duration}


def robot_momentum_W(sim: SimRobot) -> np.ndarray:
    """(3,) linear momentum [N s] in W of the whole robot (the trunk's subtree)."""
    m, d = sim.model, sim.data
    mujoco.mj_forward(m, d)
    mujoco.mj_subtreeVel(m, d)
    return m.body_subtreemass[sim.trunk_id] * d.subtree_linvel[sim.trunk_id].copy()


def test_push_delivers_its_impulse_in_free_flight(robot_cfg):
    impulse = np.array([1.0, -0.5, 0.25])
    cfg = config.load(SimConfig, "sim", {"pushes": [push(impulse=impulse)]})
    sim = SimRobot(cfg, robot_cfg, load_scenario("flat"))
    m, d = sim.model, sim.data
    m.opt.gravity[:] = 0.0  # then the push is the only external force
    d.qpos[2] += 1.0  # far from the floor for the 0.25 s below
    mujoco.mj_forward(m, d)
    p0 = robot_momentum_W(sim)
    sim.step(100)  # 0.25 s: the push from 0.05 s to 0.15 s and after it
    np.testing.assert_allclose(robot_momentum_W(sim) - p0, impulse, atol=MOMENTUM_TOL)
    assert sim.pushes.started_s == [0.05]
    assert not d.xfrc_applied.any()  # over: nothing left applied


def test_push_force_held_over_whole_ticks_only(sim_cfg, robot_cfg):
    cfg = config.load(SimConfig, "sim", {"pushes": [push(at=0.01, impulse=(0.0, 2.0, 0.0), duration=0.05)]})
    sim = SimRobot(cfg, robot_cfg, load_scenario("flat"))
    f = sim.data.xfrc_applied[sim.trunk_id]
    applied = []
    for _ in range(40):
        sim.step_tick()
        applied.append(f[1])
    # ticks 4 .. 23 (0.01 s to 0.06 s, 20 ticks of 2.5 ms) at 2 N s / 0.05 s = 40 N, else 0
    np.testing.assert_array_equal(applied, [40.0 if 4 <= k < 24 else 0.0 for k in range(40)])
    assert not f[[0, 2, 3, 4, 5]].any()  # no other component, no torque
    # without pushes the trunk is never pushed and the schedule does not exist
    plain = SimRobot(sim_cfg, robot_cfg, load_scenario("flat"))
    plain.step(10)
    assert plain.pushes is None and not plain.data.xfrc_applied.any()


def test_distance_trigger_waits_for_the_trunk():
    p = PushConfig(trigger="distance", at=0.1, impulse_W=(0.5, 0.0, 0.0), duration=0.005)
    sched = PushSchedule((p,), 0.0025, (1.0, 2.0))
    assert not sched.force_W(0, [1.05, 2.08, 0.1]).any()  # 0.094 m from (1, 2): not yet
    assert sched.started_s == [None]
    np.testing.assert_array_equal(sched.force_W(7, [1.06, 2.09, 0.1]), [100.0, 0.0, 0.0])
    np.testing.assert_array_equal(sched.force_W(8, [1.0, 2.0, 0.1]), [100.0, 0.0, 0.0])  # started: held
    assert not sched.force_W(9, [1.06, 2.09, 0.1]).any()  # two ticks, then never again
    assert sched.started_s == [0.0175]


@pytest.mark.parametrize("item, key, text", [
    (push(duration=0.101), "pushes[0].duration", "whole number of servo periods"),
    (push(duration=0.0), "pushes[0]", "duration = 0.0: must be > 0"),
    (push(at=-1.0), "pushes[0]", "at = -1.0: must be >= 0"),
    (push(impulse=(float("nan"), 0.0, 0.0)), "pushes[0]", "impulse_W"),
    (push(trigger="when"), "pushes[0].trigger", "'when' is not one of"),
    ({k: v for k, v in push().items() if k != "at"}, "pushes[0].at", "missing key"),
    (dict(push(), force=1.0), "pushes[0].force", "unknown key"),
])
def test_bad_push_names_file_and_key(item, key, text):
    with pytest.raises(ConfigError) as e:
        config.load(SimConfig, "sim", {"pushes": [item]})
    msg = str(e.value)
    assert "sim.yaml" in msg and (f"key '{key}'" in msg or f"{key} =" in msg) and text in msg, msg


def test_pushes_set_from_the_command_line():
    over = config.parse_overrides(
        ["pushes=[{trigger: distance, at: 0.1, impulse_W: [0, 1.5, 0], duration: 0.1}]"])
    cfg = config.load(SimConfig, "sim", over)
    assert cfg.pushes == (PushConfig("distance", 0.1, (0.0, 1.5, 0.0), 0.1),)
    assert cfg.pushes[0].force_W == pytest.approx((0.0, 15.0, 0.0))
    assert config.load(SimConfig, "sim").pushes == ()  # the shipped file: none


# --- an operator's push: SIM_PUSH (tools/push.py) --------------------------------------------

def runner_on(url: str, sim_cfg, robot_cfg):
    from lddaemon.core import transport
    from sim_robot.main import SimRunner

    tp = transport.Transport(url)
    return tp, SimRunner(sim_cfg, robot_cfg, load_scenario("flat"), "lockstep", tp, seed=0)


def test_sim_push_pushes_from_the_next_tick_and_bad_ones_are_refused(sim_cfg, robot_cfg):
    from lddaemon.core import transport
    from sim_robot.protocol import MAX_PUSH_IMPULSE_N_S, push_msg

    tp, runner = runner_on("memq://", sim_cfg, robot_cfg)
    sim = runner.sim
    runner.advance_period()  # t = 10 ms
    for impulse, duration in (((0.0, 1.0, 0.0), 0.0), ((0.0, 1.0, 0.0), 0.101), ((0.0, 1.0, 0.0), 2.0),
                              ((MAX_PUSH_IMPULSE_N_S + 1.0, 0.0, 0.0), 0.1)):
        tp.publish(transport.CH_SIM_PUSH, push_msg(impulse, duration, seq=1, utime=0))
    tp.publish(transport.CH_SIM_PUSH, push_msg((0.0, 1.5, 0.0), 0.05, seq=2, utime=0))
    tp.drain(0.0)
    assert tp.rejected_by_channel[(transport.CH_SIM_PUSH, transport.OUT_OF_RANGE)] == 4
    assert sim.pushes is not None and sim.pushes.started_s == [None]
    f = sim.data.xfrc_applied[sim.trunk_id]
    applied = []
    for _ in range(30):
        sim.step_tick()
        applied.append(f[1])
    np.testing.assert_array_equal(applied, [30.0] * 20 + [0.0] * 10)  # 1.5 N s / 0.05 s, 20 ticks
    assert sim.pushes.started_s == [0.01]
    sim.reset()
    assert sim.pushes is None  # a reset forgets the operator's pushes (none configured)
    tp.close()



def test_a_flood_on_sim_push_is_cut_to_the_budget(sim_cfg, robot_cfg):
    from lddaemon.core import transport
    from sim_robot.main import PUSH_MAX_RATE_HZ
    from sim_robot.protocol import push_msg

    tp, runner = runner_on("memq://", sim_cfg, robot_cfg)
    good = push_msg((0.0, 0.5, 0.0), 0.1, seq=1, utime=0).encode()
    rng = np.random.default_rng(0)
    for i in range(2000):  # bit flips and random bytes, and the message itself
        data = bytearray(good)
        if i % 3 == 0:
            data[rng.integers(len(data))] ^= 1 << int(rng.integers(8))
        elif i % 3 == 1:
            data = bytearray(rng.bytes(int(rng.integers(1, 2 * len(good)))))
        tp.publish_raw(transport.CH_SIM_PUSH, bytes(data))
    tp.drain(0.0)
    taken = len(runner.sim.pushes.pushes)
    assert 1 <= taken <= PUSH_MAX_RATE_HZ + 1  # one second's budget (and a token refilled meanwhile)
    assert tp.rejected[transport.FLOOD] > 1000
    runner.advance_period()  # and the simulator steps on
    tp.close()


def test_sim_robot_set_with_a_bad_push_stops_naming_the_key(caplog):
    from sim_robot.main import main

    bad = "pushes=[{trigger: when, at: 1.0, impulse_W: [0, 1, 0], duration: 0.1}]"
    assert main(["--set", bad, "--duration", "0.01"]) == 2  # before any transport is opened
    assert "key 'pushes[0].trigger': 'when' is not one of" in caplog.text
