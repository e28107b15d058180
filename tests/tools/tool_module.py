"""Load a script of tools/ as a module, once (the tools are scripts, not a package)."""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType

from lddaemon.core import robot


def load_tool(name: str) -> ModuleType:
    """tools/<name>.py as the module ``name`` (registered in sys.modules: dataclasses need it)."""
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, robot.REPO_ROOT / "tools" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]
