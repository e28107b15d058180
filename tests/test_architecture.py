"""The architecture the folders promise, checked on every module's imports.

* ``lddaemon.core`` is the robot/wire kernel both processes use: it imports
  nothing else of the project (no math, daemon, telemetry, harness, simulator).
* ``sim_robot`` imports from ``lddaemon`` only the kernel (plus the generated
  ``ldlcm``), as a hardware bridge would: the simulated robot knows nothing of
  its controller.
* Nothing in ``lddaemon`` imports ``sim_robot`` except the harness that runs
  both processes (``lddaemon/harness``, and ``lddaemon/experiment.py``, its
  re-export); no product module imports the harness.
* ``lddaemon.telemetry`` reads only the kernel: it records the wire, not the
  daemon's insides; the daemon uses only the kernel and the math.
* The daemon's collaborators (``lddaemon/daemon/*.py`` but ``app.py`` and its
  entry point ``main.py``) do not import ``app``: none holds the whole daemon;
  no module of the daemon grows past DAEMON_MODULE_MAX_LINES.
* ``lddaemon.model``, ``.control``, ``.planning``, ``.estimation`` import no
  I/O (LCM, YAML, rerun, MuJoCo, clocks, sockets, config loading), checked on
  the source (every module, transitively through the package's own imports) and
  on what importing them loads.
* The controller never reads simulator truth: the daemon does not subscribe
  to SIM_TRUTH, SIM_TERRAIN or SIM_PUSH and no module of lddaemon/daemon names them.

Imports are read from the source with ``ast`` (a lazy import inside a function
counts too); ``from a.b import c`` counts as importing both ``a.b`` and ``a.b.c``.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from lddaemon.core import robot

ROOT = robot.REPO_ROOT
PKG = ROOT / "lddaemon"
PURE = ("model", "control", "planning", "estimation")
FORBIDDEN = {"lcm", "ldlcm", "yaml", "time", "rerun", "socket", "os", "pathlib", "mujoco",
             "lddaemon.core.config", "lddaemon.core.transport", "lddaemon.core.protocol",
             "lddaemon.core.logsetup", "lddaemon.daemon", "lddaemon.telemetry", "lddaemon.harness",
             "lddaemon.experiment", "sim_robot"}
# Lines a module of lddaemon/daemon may have (the largest today: walking.py, 455).
DAEMON_MODULE_MAX_LINES = 500
# What the harness may be imported under: itself and its re-export.
HARNESS = ("lddaemon.harness", "lddaemon.experiment")


def imports_in(source: str) -> set[str]:
    """Absolute module names ``source`` imports (relative imports stay within their package)."""
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def imports_of(path: Path) -> set[str]:
    return imports_in(path.read_text())


def within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def sources(folder: Path) -> list[Path]:
    files = sorted(folder.rglob("*.py"))
    assert files, folder
    return files


def rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


def forbidden(names: set[str]) -> set[str]:
    return {n for n in names if any(within(n, f) for f in FORBIDDEN)}


def project_imports(path: Path) -> set[str]:
    """The project modules (``lddaemon``, ``sim_robot``) that ``path`` imports."""
    return {n for n in imports_of(path) if within(n, "lddaemon") or within(n, "sim_robot")}


def test_the_kernel_imports_nothing_else_of_the_project():
    for path in sources(PKG / "core"):
        bad = {n for n in project_imports(path) if not within(n, "lddaemon.core")}
        assert not bad, f"{rel(path)} imports {sorted(bad)}: the kernel depends on nothing above it"


def test_the_simulated_robot_imports_only_the_kernel():
    for path in sources(ROOT / "sim_robot"):
        bad = {n for n in project_imports(path)
               if within(n, "lddaemon") and n != "lddaemon" and not within(n, "lddaemon.core")}
        assert not bad, f"{rel(path)} imports {sorted(bad)}: sim_robot may use only lddaemon.core"


def test_only_the_harness_imports_the_simulated_robot():
    for path in sources(PKG):
        if PKG / "harness" in path.parents or path == PKG / "experiment.py":
            continue
        bad = {n for n in imports_of(path) if within(n, "sim_robot")}
        assert not bad, f"{rel(path)} imports {sorted(bad)}: only lddaemon/harness joins the two sides"


def test_no_product_module_imports_the_harness():
    for folder in [PKG / p for p in ("core", "daemon", "telemetry", *PURE)] + [ROOT / "sim_robot"]:
        for path in sources(folder):
            bad = {n for n in imports_of(path) if any(within(n, h) for h in HARNESS)}
            assert not bad, f"{rel(path)} imports {sorted(bad)}: the harness is test support"


def test_telemetry_reads_only_the_kernel():
    for path in sources(PKG / "telemetry"):
        bad = {n for n in project_imports(path)
               if not (within(n, "lddaemon.core") or within(n, "lddaemon.telemetry"))}
        assert not bad, f"{rel(path)} imports {sorted(bad)}"


def test_the_daemon_uses_only_the_kernel_and_the_math():
    allowed = ("lddaemon.core", "lddaemon.daemon", *(f"lddaemon.{p}" for p in PURE))
    for path in sources(PKG / "daemon"):
        # The entry point dispatches `lddaemon replay` (and only that) to lddaemon/replay.py.
        extra = ("lddaemon.replay",) if path.name == "main.py" else ()
        bad = {n for n in project_imports(path) if not any(within(n, a) for a in (*allowed, *extra))
               and n != "lddaemon"}
        assert not bad, f"{rel(path)} imports {sorted(bad)}"


def test_replay_joins_the_daemon_and_the_telemetry_only():
    allowed = ("lddaemon.core", "lddaemon.daemon", "lddaemon.telemetry")
    bad = {n for n in project_imports(PKG / "replay.py") if not any(within(n, a) for a in allowed)}
    assert not bad, f"lddaemon/replay.py imports {sorted(bad)}: not the harness, not the simulator"


def test_no_collaborator_of_the_daemon_imports_its_loop():
    # The tick calls its collaborators (health, behaviour, command, status, ...); they get
    # what they need passed in, never the Daemon: only the entry point imports app.
    for path in sources(PKG / "daemon"):
        if path.name in ("app.py", "main.py"):
            continue
        bad = {n for n in project_imports(path) if within(n, "lddaemon.daemon.app")}
        assert not bad, f"{rel(path)} imports {sorted(bad)}: collaborators do not know the daemon"


def test_no_module_of_the_daemon_grows_into_the_whole_daemon():
    # One job per module (README, "Layout"); app.py was 806 lines of one class.
    for path in sources(PKG / "daemon"):
        lines = len(path.read_text().splitlines())
        assert lines <= DAEMON_MODULE_MAX_LINES, f"{rel(path)}: {lines} lines; split it by job"


def test_the_rules_see_a_violation():
    # The checks above read imports this way; a rule that sees nothing proves nothing.
    source = "def f():\n    from lddaemon.core import config\n    import sim_robot.main\n" \
             "from lddaemon.daemon import app\nfrom . import sibling\n"
    assert forbidden(imports_in(source)) == {"lddaemon.core.config", "sim_robot.main", "lddaemon.daemon",
                                "lddaemon.daemon.app"}


@pytest.mark.parametrize("package", PURE)
def test_pure_packages_import_no_io_in_source(package):
    for path in sources(PKG / package):
        bad = forbidden(imports_of(path))
        assert not bad, f"{rel(path)} imports {sorted(bad)}"


def test_importing_the_pure_core_loads_no_io_module():
    mods = ", ".join(f"lddaemon.{p}" for p in PURE)
    code = (f"import sys, importlib; [importlib.import_module(m) for m in '{mods}'.split(', ')]; "
            "import lddaemon.model.rigid_body, lddaemon.control.whole_body, "
            "lddaemon.planning.references, lddaemon.estimation.estimator; "
            "print(sorted(m for m in ('lcm', 'yaml', 'rerun', 'mujoco', 'lddaemon.core.config', "
            "'lddaemon.core.transport', 'sim_robot') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_importing_the_simulated_robot_loads_only_the_kernel():
    code = ("import sys, sim_robot.main, sim_robot.posture_client; "
            "print(sorted(m for m in sys.modules if m.startswith('lddaemon.') "
            "and not m.startswith('lddaemon.core')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_the_daemon_never_reads_simulator_truth():
    from lddaemon.core import transport
    from lddaemon.daemon import app
    from lddaemon.daemon.config import load_configs

    tp = transport.Transport("memq://")
    app.Daemon(load_configs(), tp)
    assert transport.CH_STATE in tp.channels
    for channel in (transport.CH_SIM_TRUTH, transport.CH_SIM_TERRAIN, transport.CH_SIM_PUSH):
        assert channel not in tp.channels
        for path in (PKG / "daemon").glob("*.py"):
            assert channel not in path.read_text(), f"{path.name} mentions {channel}"
