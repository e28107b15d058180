"""The architecture the folders promise: a pure numpy core, thin process shells.

* ``lddaemon.model``, ``.control``, ``.planning``, ``.estimation`` import no
  I/O (LCM, YAML, rerun, MuJoCo, clocks, sockets, config loading), checked on
  the source (every module, transitively through the package's own imports) and
  on what importing them loads.
* The controller never reads simulator truth: the daemon does not subscribe
  to SIM_TRUTH and no module of lddaemon/daemon names it.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from lddaemon.core import robot

PURE = ("model", "control", "planning", "estimation")
FORBIDDEN = {"lcm", "ldlcm", "yaml", "time", "rerun", "socket", "os", "pathlib", "mujoco",
             "lddaemon.core.config", "lddaemon.core.transport", "lddaemon.core.protocol", "sim_robot"}
PKG = robot.REPO_ROOT / "lddaemon"


def imports_of(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def forbidden(names: set[str]) -> set[str]:
    return {n for n in names if n in FORBIDDEN or n.split(".")[0] in FORBIDDEN
            or any(n.startswith(f + ".") for f in FORBIDDEN)}


@pytest.mark.parametrize("package", PURE)
def test_pure_packages_import_no_io_in_source(package):
    files = sorted((PKG / package).glob("*.py"))
    assert files
    for path in files:
        bad = forbidden(imports_of(path))
        assert not bad, f"lddaemon/{package}/{path.name} imports {sorted(bad)}"


def test_importing_the_pure_core_loads_no_io_module():
    mods = ", ".join(f"lddaemon.{p}" for p in PURE)
    code = (f"import sys, importlib; [importlib.import_module(m) for m in '{mods}'.split(', ')]; "
            "import lddaemon.model.rigid_body, lddaemon.control.whole_body, "
            "lddaemon.planning.references, lddaemon.estimation.estimator; "
            "print(sorted(m for m in ('lcm', 'yaml', 'rerun', 'mujoco', 'lddaemon.core.config', "
            "'lddaemon.core.transport') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_the_daemon_never_reads_simulator_truth():
    from lddaemon.core import transport
    from lddaemon.daemon import app

    tp = transport.Transport("memq://")
    app.Daemon(app.load_configs(), tp)
    assert transport.CH_STATE in tp.channels
    assert transport.CH_SIM_TRUTH not in tp.channels
    for path in (PKG / "daemon").glob("*.py"):
        assert "SIM_TRUTH" not in path.read_text(), f"{path.name} mentions SIM_TRUTH"
