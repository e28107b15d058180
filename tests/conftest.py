"""Fixtures shared by the whole suite.

Multi-process and multi-thread LCM tests send udpm multicast and must run
inside the project's private network namespace (tools/netns; `make test` does
that): they fail, never skip, elsewhere.
"""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess

import pytest

from lddaemon.core import transport

# Distinct ports per test (and per concurrent pytest process), so tests never hear each other.
_ports = itertools.count(20000 + os.getpid() % 1000 * 10)


@pytest.fixture
def netns() -> None:
    """Fail with a clear message unless inside the project's network namespace."""
    if os.environ.get("LDD_NETNS") != "1":
        pytest.fail("this test sends udpm multicast: run it inside the private network "
                    "namespace, e.g. `tools/netns .venv/bin/python -m pytest ...` or `make test`")


@pytest.fixture
def udpm_url(netns) -> str:
    """A udpm URL on a port of its own."""
    return transport.udpm_url(next(_ports))


@pytest.fixture(scope="session")
def no_route_namespace() -> list[str]:
    """The command prefix of a fresh network namespace, lo down and no route for 224.0.0.0/4:
    a host that tools/netns or the README's `ip route` was not used on."""
    if shutil.which("unshare") is None \
            or subprocess.run(["unshare", "-rn", "true"], capture_output=True).returncode != 0:
        pytest.skip("needs `unshare -rn` (user namespaces)")
    return ["unshare", "-rn"]
