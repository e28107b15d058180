"""Every scenario loads strictly and compiles; perception filters the heightmap."""

import numpy as np
import pytest

from lddaemon.core import config
from sim_robot.scenarios import load_scenario, scenario_names
from sim_robot.sim import SimRobot
from sim_robot.sim_config import SimConfig

EXPECTED = {"flat", "box_3cm", "step", "slope", "rocks", "logs", "gap", "course"}
HEIGHT_TOL = 1e-6  # [m] ray-cast against exact geometry


def test_scenarios_present():
    assert EXPECTED <= set(scenario_names())


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_scenario_compiles(name, sim_cfg, robot_cfg):
    SimRobot(sim_cfg, robot_cfg, load_scenario(name)).step(4)


def test_unperceived_box_invisible(sim_cfg, robot_cfg):
    sim = SimRobot(sim_cfg, robot_cfg, load_scenario("box_3cm", {"features.obstacle.height": 0.05}))
    assert abs(sim.terrain_height(0.35, 0.0) - 0.05) < HEIGHT_TOL  # physically there
    assert abs(sim.terrain_height(0.35, 0.0, perceived_only=True)) < HEIGHT_TOL
    _, _, _, h = sim.heightmap()
    assert np.all(np.abs(h) < HEIGHT_TOL)


def test_perceived_step_in_heightmap(sim_cfg, robot_cfg):
    sim = SimRobot(sim_cfg, robot_cfg, load_scenario("step"))
    x0, y0, res, h = sim.heightmap()
    i, j = round((0.75 - x0) / res), round((0.0 - y0) / res)
    assert abs(h[i, j] - 0.05) < HEIGHT_TOL and abs(h[0, 0]) < HEIGHT_TOL


def test_strict_loading(tmp_path):
    text = (config.CONFIG_DIR / "sim.yaml").read_text() + "\nnope: 1\n"
    (tmp_path / "sim.yaml").write_text(text)
    with pytest.raises(config.ConfigError, match="unknown key"):
        config.load(SimConfig, tmp_path / "sim.yaml")
    with pytest.raises(config.ConfigError):
        load_scenario("box_3cm", {"features.obstacle.colour": 1})
