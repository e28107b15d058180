"""Optional real-time process setup: SCHED_FIFO, CPU affinity, memory locking.

One function, :func:`setup_realtime`, called once at start-up from the main
thread. It never raises: each step that fails returns a message saying what
failed and how to permit it, and the daemon runs on (best-effort timing,
visible in ``deadline_misses`` and the start-up log). A frozen
:class:`RealtimeConfig` comes from the daemon's YAML (``realtime:`` section,
loaded by :mod:`lddaemon.core.config`).

Linux applies ``sched_setscheduler(0, ...)`` and ``sched_setaffinity(0, ...)``
to the *calling thread*; threads created afterwards inherit them. So call it
early from the main (loop) thread, after starting any helper threads that
should stay at normal priority (e.g. telemetry), or those threads compete at
real-time priority too.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import logging
import os
import resource
from dataclasses import dataclass

log = logging.getLogger(__name__)

MCL_CURRENT = 1  # <sys/mman.h>: lock pages currently mapped
MCL_FUTURE = 2  # lock pages mapped from now on (heap growth, new arrays)


@dataclass(frozen=True)
class RealtimeConfig:
    """Real-time setup of the daemon process (all off by default).

    ``enabled``: master switch; when False nothing is changed.
    ``sched_fifo_priority``: 1..99 to run the loop thread SCHED_FIFO at that
    priority (keep it below the kernel's threaded IRQs / ksoftirqd, ~50); 0
    leaves the scheduler alone.
    ``cpu_affinity``: CPU numbers to pin the loop thread to (empty: any).
    ``lock_memory``: ``mlockall(MCL_CURRENT | MCL_FUTURE)`` so page faults
    never stall a tick.
    """

    enabled: bool = False
    sched_fifo_priority: int = 0
    cpu_affinity: tuple[int, ...] = ()
    lock_memory: bool = False

    def __post_init__(self) -> None:
        if not 0 <= self.sched_fifo_priority <= 99:
            raise ValueError(
                f"sched_fifo_priority: {self.sched_fifo_priority} is not in 0..99 "
                "(0 = do not change)")
        if any(c < 0 for c in self.cpu_affinity):
            raise ValueError(f"cpu_affinity: {list(self.cpu_affinity)} has a negative CPU number")
        if len(set(self.cpu_affinity)) != len(self.cpu_affinity):
            raise ValueError(f"cpu_affinity: {list(self.cpu_affinity)} repeats a CPU")


def _rlimit_text(limit: int) -> str:
    return "unlimited" if limit == resource.RLIM_INFINITY else str(limit)


def _set_fifo(priority: int) -> str | None:
    if not hasattr(os, "sched_setscheduler"):
        return "SCHED_FIFO not available on this platform"
    try:
        lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
        if not lo <= priority <= hi:
            return f"SCHED_FIFO priority {priority} out of range {lo}..{hi}"
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
        return (f"SCHED_FIFO priority {priority} not permitted (RLIMIT_RTPRIO is "
                f"{_rlimit_text(soft)}): run as root, or grant CAP_SYS_NICE / "
                f"LimitRTPRIO={priority} in the systemd unit (or an rtprio entry in "
                "/etc/security/limits.conf); in a container or a cgroup without a real-time "
                "budget (cpu.rt_runtime_us) even root is refused")
    except OSError as e:
        return f"SCHED_FIFO priority {priority} failed: {e}"
    log.info("real-time: SCHED_FIFO priority %d", priority)
    return None


def _set_affinity(cpus: tuple[int, ...]) -> str | None:
    if not hasattr(os, "sched_setaffinity"):
        return "CPU affinity not available on this platform"
    try:
        allowed = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, cpus)
    except PermissionError:
        return (f"CPU affinity {list(cpus)} not permitted: needs CAP_SYS_NICE, or use "
                "CPUAffinity= in the systemd unit")
    except OSError as e:
        return (f"CPU affinity {list(cpus)} failed ({e}): this process may only use CPUs {allowed} "
                f"(os.cpu_count() = {os.cpu_count()}); fix cpu_affinity in the config")
    log.info("real-time: pinned to CPUs %s", list(cpus))
    return None


def _lock_memory() -> str | None:
    name = ctypes.util.find_library("c") or "libc.so.6"
    try:
        libc = ctypes.CDLL(name, use_errno=True)
        mlockall = libc.mlockall
    except (OSError, AttributeError) as e:
        return f"memory locking unavailable: cannot load mlockall from {name}: {e}"
    mlockall.argtypes = [ctypes.c_int]
    mlockall.restype = ctypes.c_int
    if mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
        log.info("real-time: memory locked (mlockall MCL_CURRENT|MCL_FUTURE)")
        return None
    err = ctypes.get_errno()
    soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    hint = (f"RLIMIT_MEMLOCK is {_rlimit_text(soft)} bytes: run as root, or grant CAP_IPC_LOCK / "
            "LimitMEMLOCK=infinity in the systemd unit (or a memlock entry in "
            "/etc/security/limits.conf)")
    if err in (errno.EPERM, errno.ENOMEM):
        return f"memory locking not permitted ({errno.errorcode.get(err, err)}): {hint}"
    return f"memory locking failed: {os.strerror(err)}"


def setup_realtime(cfg: RealtimeConfig) -> list[str]:
    """Apply ``cfg`` to the calling thread/process; returns one message per step that failed.

    An empty list means everything asked for is in force (or ``cfg.enabled``
    is False). The caller logs the messages (once, at start-up) and may show
    them in STATUS=; successes are logged here at INFO. Never raises.
    """
    if not cfg.enabled:
        return []
    problems: list[str] = []
    steps = []
    if cfg.cpu_affinity:
        steps.append(lambda: _set_affinity(cfg.cpu_affinity))
    if cfg.sched_fifo_priority:
        steps.append(lambda: _set_fifo(cfg.sched_fifo_priority))
    if cfg.lock_memory:
        steps.append(_lock_memory)
    for step in steps:
        try:
            msg = step()
        except Exception as e:  # noqa: BLE001 - start-up must go on without real-time
            msg = f"real-time setup step failed unexpectedly: {e!r}"
        if msg is not None:
            problems.append(msg)
    return problems


def describe_realtime() -> str:
    """Scheduling state of the calling thread, for the start-up log, e.g.
    ``policy SCHED_FIFO priority 40, CPUs [2], memory locked: no``."""
    parts = []
    try:
        policy = os.sched_getscheduler(0)
        names = {os.SCHED_OTHER: "SCHED_OTHER", os.SCHED_FIFO: "SCHED_FIFO",
                 os.SCHED_RR: "SCHED_RR"}
        prio = os.sched_getparam(0).sched_priority
        parts.append(f"policy {names.get(policy, policy)} priority {prio}")
        parts.append(f"CPUs {sorted(os.sched_getaffinity(0))}")
    except (AttributeError, OSError) as e:
        parts.append(f"scheduler unknown ({e})")
    try:
        with open("/proc/self/status") as f:
            locked = next((line.split()[1] for line in f if line.startswith("VmLck:")), "?")
        parts.append(f"locked memory {locked} kB")
    except OSError:
        pass
    return ", ".join(parts)
