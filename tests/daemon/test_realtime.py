"""setup_realtime never raises and explains what is not permitted."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
from types import SimpleNamespace

import pytest

from lddaemon.core import config
from lddaemon.daemon import realtime
from lddaemon.daemon.realtime import RealtimeConfig, describe_realtime, setup_realtime


def test_disabled_changes_nothing(monkeypatch):
    def boom(*_a, **_k):
        raise AssertionError("must not be called when disabled")

    monkeypatch.setattr(os, "sched_setscheduler", boom)
    monkeypatch.setattr(os, "sched_setaffinity", boom)
    cfg = RealtimeConfig(enabled=False, sched_fifo_priority=50, cpu_affinity=(0,), lock_memory=True)
    assert setup_realtime(cfg) == []


def test_sched_fifo_not_permitted_gives_a_clear_message(monkeypatch):
    def refuse(*_a):
        raise PermissionError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    msgs = setup_realtime(RealtimeConfig(enabled=True, sched_fifo_priority=40))
    assert len(msgs) == 1
    assert "SCHED_FIFO" in msgs[0] and "not permitted" in msgs[0]
    assert "CAP_SYS_NICE" in msgs[0] and "LimitRTPRIO=40" in msgs[0]


def test_bad_cpu_affinity_is_reported_not_raised():
    before = os.sched_getaffinity(0)
    msgs = setup_realtime(RealtimeConfig(enabled=True, cpu_affinity=(1023,)))
    assert len(msgs) == 1 and "CPU affinity [1023]" in msgs[0] and "may only use CPUs" in msgs[0]
    assert os.sched_getaffinity(0) == before


def test_mlockall_refused(monkeypatch):
    calls = []

    def mlockall(flags):  # stands in for libc's; a function accepts argtypes/restype
        calls.append(flags)
        return -1

    fake_libc = SimpleNamespace(mlockall=mlockall)
    monkeypatch.setattr(realtime.ctypes, "CDLL", lambda *_a, **_k: fake_libc)
    monkeypatch.setattr(realtime.ctypes, "get_errno", lambda: errno.ENOMEM)
    msgs = setup_realtime(RealtimeConfig(enabled=True, lock_memory=True))
    assert len(msgs) == 1
    assert "memory locking not permitted (ENOMEM)" in msgs[0] and "LimitMEMLOCK" in msgs[0]
    assert calls == [realtime.MCL_CURRENT | realtime.MCL_FUTURE]


def test_unexpected_error_in_a_step_is_contained(monkeypatch):
    monkeypatch.setattr(realtime, "_lock_memory", lambda: 1 / 0)
    msgs = setup_realtime(RealtimeConfig(enabled=True, lock_memory=True))
    assert len(msgs) == 1 and "ZeroDivisionError" in msgs[0]


CHILD = """
import json, sys
from lddaemon.daemon.realtime import RealtimeConfig, setup_realtime, describe_realtime
msgs = setup_realtime(RealtimeConfig(enabled=True, sched_fifo_priority=10, cpu_affinity=(0,),
                                     lock_memory=True))
print(json.dumps({"msgs": msgs, "state": describe_realtime()}))
"""


def test_real_setup_in_a_child_process():
    """The real calls, in a throw-away process (the test runner keeps its scheduling).

    Whether they succeed depends on the machine (root, capabilities, container);
    either way the function returns and explains.
    """
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert all(isinstance(m, str) and m for m in result["msgs"])
    print(f"\nreal-time setup here: problems={result['msgs']} state: {result['state']}")
    if not any("SCHED_FIFO" in m for m in result["msgs"]):
        assert "SCHED_FIFO priority 10" in result["state"]


def test_config_validation_and_strict_loading():
    with pytest.raises(ValueError, match="sched_fifo_priority"):
        RealtimeConfig(sched_fifo_priority=100)
    with pytest.raises(ValueError, match="negative"):
        RealtimeConfig(cpu_affinity=(-1,))
    with pytest.raises(ValueError, match="repeats"):
        RealtimeConfig(cpu_affinity=(1, 1))
    tree = {"enabled": True, "sched_fifo_priority": 40, "cpu_affinity": [1, 2], "lock_memory": True}
    cfg = config.from_tree(RealtimeConfig, tree, source="daemon.yaml", key="realtime")
    assert cfg == RealtimeConfig(True, 40, (1, 2), True)
    with pytest.raises(config.ConfigError, match="realtime.prio"):
        config.from_tree(RealtimeConfig, {"prio": 1}, source="daemon.yaml", key="realtime")


def test_describe_realtime():
    text = describe_realtime()
    assert "policy" in text and "CPUs" in text
