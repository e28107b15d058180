"""lddaemon.model is pure: importing it pulls in no I/O, transport or simulator modules."""

from __future__ import annotations

import subprocess
import sys

FORBIDDEN = ("lcm", "yaml", "rerun", "mujoco", "lddaemon.config")


def test_model_imports_no_io():
    code = ("import sys, lddaemon.model.leg_ik, lddaemon.model.rigid_body; "
            f"print(sorted(m for m in {FORBIDDEN!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
