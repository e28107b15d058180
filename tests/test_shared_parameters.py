"""Parameters both processes need: one source each, or a copy in each process and a test here.

* The host period: each process holds its own (the daemon ticks at it, the
  robot publishes one state per period), so config/daemon.yaml ``period_s`` and
  config/sim.yaml ``host_period`` must agree.
* The LCM URL: one source, ``lddaemon.core.transport.DEFAULT_URL``; no config
  file or program carries another copy (``--url`` overrides per process).
* The posture: the simulator's reset posture (sim.yaml ``initial``) and the
  daemon's stance (planner.yaml) are different values of different owners (where
  the world sets the robot down; where the controller stands it up to). What they
  must share is stated below.
"""

from __future__ import annotations

import numpy as np
import pytest

from lddaemon.core import config, robot, transport
from lddaemon.daemon.config import load_configs
from lddaemon.model.leg_ik import leg_fk
from lddaemon.planning.posture import standing_joint_angles
from sim_robot.sim import nominal_posture
from sim_robot.sim_config import SimConfig


@pytest.fixture(scope="module")
def sim_cfg() -> SimConfig:
    return config.load(SimConfig, "sim")


def test_the_host_period_is_the_same_in_both_processes(sim_cfg):
    assert load_configs().daemon.period_s == sim_cfg.host_period


def test_the_lcm_url_has_one_source():
    address = transport.DEFAULT_URL.split("//")[1].split(":")[0]  # 239.255.76.67
    files = [p for pattern in ("lddaemon/**/*.py", "sim_robot/**/*.py", "tools/**/*", "tests/**/*.py",
                               "config/**/*.yaml", "systemd/*", "Makefile")
             for p in robot.REPO_ROOT.glob(pattern) if p.is_file() and p.suffix not in (".pyc", ".jar")]
    allowed = {robot.REPO_ROOT / f for f in ("lddaemon/core/transport.py", "tests/test_shared_parameters.py")}
    copies = [str(p.relative_to(robot.REPO_ROOT)) for p in files
              if p not in allowed and address in p.read_text(errors="ignore")]
    assert not copies, f"the LCM address is written out again in {copies}: use transport.DEFAULT_URL/udpm_url"
    assert transport.udpm_url(7667) == transport.DEFAULT_URL


def test_the_reset_posture_and_the_stance_share_the_robots_conventions(sim_cfg):
    i = sim_cfg.initial
    reset = nominal_posture(i.hip_rx, i.hip_ry, i.knee_ry)
    stance = standing_joint_angles(load_configs().planner)
    for q in (reset, stance):
        assert np.all(q >= robot.Q_MIN) and np.all(q <= robot.Q_MAX)
        knees = q[robot.KNEE_RY::robot.JOINTS_PER_LEG]
        # The knees bend the way robot.KNEE_BEND_SIGN says (towards each other) in both.
        assert np.all(np.sign(knees) == robot.KNEE_BEND_SIGN)
        feet = np.array([leg_fk(leg, q[robot.leg_slice(leg)]) for leg in range(robot.NUM_LEGS)])
        # Each foot below its own hip, in its own quadrant of B, all four at one height.
        assert np.all(np.sign(feet[:, 0]) == robot.FORE) and np.all(np.sign(feet[:, 1]) == robot.SIDE)
        assert np.ptp(feet[:, 2]) < 1e-12 and feet[0, 2] < -robot.FOOT_RADIUS
    # Beyond that they may differ (today the reset posture stands 0.16 m tall on a narrower
    # footprint than the 0.12 m stance): the daemon stands the robot up from wherever the
    # simulator set it down (tests/harness/test_lockstep.py).
