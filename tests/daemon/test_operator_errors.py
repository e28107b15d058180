"""Known failures an operator meets say so in one line, without a traceback (issue 18):
no multicast route for ``lddaemon``, ``sim-robot`` and ``lddaemon ctl``, and ``ctl``'s
output cut short by a pipe (``lddaemon ctl status | head -3``)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from .test_ctl import udpm_daemon  # noqa: F401  (the stand-in daemon, a fixture)

BIN = Path(sys.executable).parent
NO_ROUTE = "no multicast route in this network namespace"


@pytest.mark.parametrize("argv", [
    ["lddaemon", "--duration", "1"],
    ["sim-robot", "--duration", "1"],
    ["lddaemon", "ctl", "status"],
], ids=["lddaemon", "sim-robot", "ctl"])
def test_no_multicast_route_is_one_line(argv, no_route_namespace):
    r = subprocess.run([*no_route_namespace, str(BIN / argv[0]), *argv[1:]], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode in (1, 2)
    lines = (r.stdout + r.stderr).strip().splitlines()
    assert len(lines) == 1, r.stdout + r.stderr
    assert NO_ROUTE in lines[0] and "tools/netns" in lines[0] and "Traceback" not in lines[0]


@pytest.mark.parametrize("pipeline", [
    "lddaemon ctl status | head -3",
    "lddaemon ctl watch --count 4 | head -1",  # the second print meets a closed pipe
])
@pytest.mark.usefixtures("udpm_daemon")
def test_ctl_in_a_pipe_that_closes_early(pipeline):
    t0 = time.monotonic()
    r = subprocess.run(["bash", "-o", "pipefail", "-c", f"{BIN}/{pipeline}"], capture_output=True,
                       text=True, timeout=30)
    assert r.stderr == "" and r.returncode == 0, r.stderr
    assert len(r.stdout.splitlines()) == int(pipeline[-1])
    assert r.stdout.startswith("LD_STATUS")
    assert time.monotonic() - t0 < 20
