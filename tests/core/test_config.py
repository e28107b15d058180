"""Every file in config/ loads into its dataclass; bad files fail with file and key."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

from lddaemon.core import config
from lddaemon.core.robot import CONFIG_DIR, RobotConfig

# Which dataclass each config file holds ("module:Class"). A new file in config/
# must be added here, so no config goes unchecked.
SCHEMAS = {
    "robot.yaml": "lddaemon.core.robot:RobotConfig",
    "controller.yaml": "lddaemon.control.controllers:ControllerConfig",
    "planner.yaml": "lddaemon.planning.params:PlannerConfig",
    "daemon.yaml": "lddaemon.daemon.config:DaemonConfig",
    "sim.yaml": "sim_robot.sim_config:SimConfig",
}
SCENARIO_SCHEMA = "sim_robot.scenarios:Scenario"


def _schema(spec: str):
    module, name = spec.split(":")
    return getattr(importlib.import_module(module), name)


def all_config_files() -> list[Path]:
    return sorted(p for p in CONFIG_DIR.rglob("*.yaml"))


@pytest.mark.parametrize("path", all_config_files(), ids=lambda p: str(p.relative_to(CONFIG_DIR)))
def test_every_config_file_loads(path: Path):
    rel = str(path.relative_to(CONFIG_DIR))
    spec = SCENARIO_SCHEMA if rel.startswith("scenarios/") else SCHEMAS.get(rel)
    assert spec is not None, f"config/{rel} has no schema in tests/core/test_config.py"
    config.load(_schema(spec), path)


def test_unknown_key_names_file_and_key(tmp_path: Path):
    text = (CONFIG_DIR / "robot.yaml").read_text() + "\nknee_rz:\n  torque_limit: 1.0\n"
    bad = tmp_path / "robot.yaml"
    bad.write_text(text)
    with pytest.raises(config.ConfigError, match=r"robot\.yaml: key 'knee_rz': unknown key"):
        config.load(RobotConfig, bad)


def test_missing_key_names_file_and_key(tmp_path: Path):
    text = (CONFIG_DIR / "robot.yaml").read_text().replace(
        "  damping: 0.01         # [N m s/rad] viscous, estimate\n", "")
    bad = tmp_path / "robot.yaml"
    bad.write_text(text)
    with pytest.raises(config.ConfigError, match=r"key 'hip_rx.damping': missing key"):
        config.load(RobotConfig, bad)


def test_wrong_type_and_validation_name_the_key():
    with pytest.raises(config.ConfigError, match=r"key 'knee_ry.torque_limit': expected a number"):
        config.load(RobotConfig, "robot", {"knee_ry.torque_limit": "strong"})
    with pytest.raises(config.ConfigError, match=r"key 'hip_ry': torque_limit must be > 0"):
        config.load(RobotConfig, "robot", {"hip_ry.torque_limit": 0.0})


def test_override_of_unknown_key_is_an_error():
    with pytest.raises(config.ConfigError, match="no such key"):
        config.load(RobotConfig, "robot", {"hip_ry.stiffness": 1.0})


def test_a_bare_name_is_config_dir_whatever_the_working_directory(tmp_path, monkeypatch):
    """docs/faults.md, bug 10: a robot.yaml in the working directory used to replace
    config/robot.yaml silently; only an explicit path selects another file."""
    from lddaemon.core import config
    from lddaemon.core.robot import RobotConfig

    text = (config.CONFIG_DIR / "robot.yaml").read_text()
    assert "torque_limit: 2.5" in text
    (tmp_path / "robot.yaml").write_text(text.replace("torque_limit: 2.5", "torque_limit: 0.15"))
    monkeypatch.chdir(tmp_path)
    assert config.config_path("robot") == config.CONFIG_DIR / "robot.yaml"
    default = config.load(RobotConfig, "robot")
    local = config.load(RobotConfig, "./robot.yaml")
    assert default != local and config.load(RobotConfig, str(tmp_path / "robot.yaml")) == local


def test_a_tagged_union_reports_the_member_its_type_names():
    # Scenario features are a union of dataclasses with a `type: Literal[...]` tag: an error
    # names that member's fields only, and an unknown tag lists the known ones.
    from sim_robot.scenarios import Scenario

    with pytest.raises(config.ConfigError, match=r"key 'features.gap': gap width and across must be > 0"):
        config.load(Scenario, CONFIG_DIR / "scenarios" / "gap.yaml", {"features.gap.width": 0.0})
    with pytest.raises(config.ConfigError, match=r"key 'features.gap.type': 'wall' is not one of \['blocks'"):
        config.load(Scenario, CONFIG_DIR / "scenarios" / "gap.yaml", {"features.gap.type": "wall"})
