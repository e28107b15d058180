"""lddaemon.control stays pure (no I/O imports) and its benchmark runs."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

from lddaemon import robot

CONTROL_DIR = robot.REPO_ROOT / "lddaemon" / "control"
#: Modules the pure core must not import (STYLE.md, "Pure core, thin shell").
FORBIDDEN = {"lcm", "ldlcm", "yaml", "time", "rerun", "socket", "os", "pathlib", "lddaemon.config",
             "mujoco"}


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_control_modules_import_no_io():
    files = sorted(CONTROL_DIR.glob("*.py"))
    assert files
    for path in files:
        bad = {n for n in _imports(path) if n in FORBIDDEN or n.split(".")[0] in FORBIDDEN}
        assert not bad, f"{path.name} imports {sorted(bad)}"


def test_bench_runs_and_reports_the_expected_keys():
    path = robot.REPO_ROOT / "tools" / "bench_inverse_dynamics.py"
    spec = importlib.util.spec_from_file_location("bench_inverse_dynamics", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = bench.run(batches=3, reps=10)["inverse_dynamics"]
    for key in ("us_3_feet", "us_4_feet", "compute_all_terms_us", "ratio"):
        assert out[key] > 0.0
