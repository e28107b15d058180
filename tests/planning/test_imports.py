"""lddaemon.planning is a pure core: no lcm, yaml, time, matplotlib, rerun imports."""

from __future__ import annotations

import ast
from pathlib import Path

import lddaemon.planning

FORBIDDEN = {"lcm", "yaml", "time", "matplotlib", "rerun", "ldlcm"}


def test_planning_imports_are_pure():
    for path in Path(lddaemon.planning.__file__).parent.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert name.split(".")[0] not in FORBIDDEN, f"{path.name} imports {name}"


def test_planner_yaml_loads():
    from lddaemon.core import config
    from lddaemon.planning import PlannerConfig
    cfg = config.load(PlannerConfig, "planner")
    assert cfg.margin(0.08) > 0.0
