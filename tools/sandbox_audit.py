"""What the systemd units' sandbox forbids, against what the programs do: syscalls, sockets, files.

    tools/netns .venv/bin/python tools/sandbox_audit.py            # 20 s, both programs
    tools/netns .venv/bin/python tools/sandbox_audit.py --seconds 60 --json out/sandbox_audit.json

Runs ``sim-robot`` and ``lddaemon`` (walking: ``behaviour.auto_walk=true``; with
``--realtime`` also ``realtime.enabled=true``, so the real-time calls are tried) under ``strace -f``
inside the network namespace, and checks each program's calls against its unit in
``systemd/``:

* every system call against ``SystemCallFilter=`` (expanded by
  ``systemd-analyze syscall-filter``; a call outside it would fail with EPERM);
* the address family of every ``socket()`` against ``RestrictAddressFamilies=``;
* with ``MemoryDenyWriteExecute=yes``: no mapping both writable and executable and
  no ``mprotect`` adding PROT_EXEC;
* with ``ProtectSystem=strict``: no file opened for writing outside ``/tmp``
  (``PrivateTmp=``) and ``/dev``;
* with ``ProcSubset=pid``: no ``/proc`` file other than a process's own;
* with ``PrivateDevices=yes``: only the pseudo devices it leaves (null, zero, full,
  random, urandom, tty, shm, pts).

Only what the programs did in the run is seen (a path never taken is not checked).
Exit 0 when nothing is forbidden, 1 otherwise (the findings are printed).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from functools import cache
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
UNITS = REPO / "systemd"
PROGRAMS = {  # program -> (unit, command after the venv's python)
    "sim-robot": ("sim-robot.service", ["-m", "sim_robot"]),
    "lddaemon": ("lddaemon.service", ["-m", "lddaemon", "--set", "behaviour.auto_walk=true"]),
}
# --realtime: the daemon also applies its real-time options (SCHED_FIFO, mlockall): their
# calls are checked too, but as root that really makes it a SCHED_FIFO process for the run.
REALTIME_SETS = ["--set", "realtime.enabled=true"]
# What PrivateDevices= leaves in /dev (systemd.exec(5)).
PRIVATE_DEVICES = ("/dev/null", "/dev/zero", "/dev/full", "/dev/random", "/dev/urandom", "/dev/tty",
                   "/dev/shm", "/dev/pts", "/dev/ptmx", "/dev/stdin", "/dev/stdout", "/dev/stderr",
                   "/dev/fd", "/dev/log")
# /proc files a program may fail to open under ProcSubset=pid without harm: glibc's malloc
# reads overcommit_memory when it shrinks a thread's heap (check_may_shrink_heap) and takes
# a failed open as "not strict overcommit" (it then frees with MADV_DONTNEED); seen in some
# runs of lddaemon (a thread's arena), not in others: make test failed on it once.
PROC_HARMLESS = frozenset({"/proc/sys/vm/overcommit_memory"})
# The loop's hot calls (>95% of the trace at 100 Hz): not traced, so that strace slows the
# programs less; each is still checked against the filter as if it had been seen.
HOT_CALLS = ("pselect6", "select", "poll", "ppoll", "recvmsg", "recvfrom", "sendmsg", "sendto", "read",
             "write", "futex", "clock_nanosleep", "epoll_wait")
_CALL = re.compile(r"^(\d+)\s+(?:<\.\.\. )?(\w+)(?:\(| resumed>)")
_SOCKET = re.compile(r"\bsocket\((AF_\w+)")
_OPEN = re.compile(r'\bopenat\([^,]+, "([^"]*)", ([^)]*?)(?:, 0\d+)?\) = (-?\d+)')
_MMAP_WX = re.compile(r"\bmmap\([^)]*PROT_WRITE\|PROT_EXEC|\bmmap\([^)]*PROT_EXEC\|PROT_WRITE")
_MPROTECT_X = re.compile(r"\b(?:pkey_)?mprotect\([^)]*PROT_EXEC")
_PROC_OWN = re.compile(r"^/proc/(self|thread-self|\d+)(/|$)")


def unit_settings(path: Path) -> dict[str, list[str]]:
    """``Key=value`` lines of a unit file (every occurrence, in order; comments skipped)."""
    out: dict[str, list[str]] = {}
    for line in path.read_text().splitlines():
        line = line.strip()
        if line and not line.startswith(("#", ";", "[")) and "=" in line:
            key, value = line.split("=", 1)
            out.setdefault(key.strip(), []).append(value.strip())
    return out


@cache
def syscall_set(group: str) -> frozenset[str]:
    """The system calls of ``@group`` (nested groups expanded) per ``systemd-analyze``."""
    text = subprocess.run(["systemd-analyze", "syscall-filter", group], capture_output=True, text=True,
                          check=True).stdout
    names: set[str] = set()
    for line in text.splitlines()[1:]:
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        names |= syscall_set(line) if line.startswith("@") else {line}
    return frozenset(names)


def allowed_syscalls(filters: list[str]) -> tuple[frozenset[str], bool]:
    """(the set, is an allow list) from the unit's ``SystemCallFilter=`` lines, in order."""
    allow: set[str] | None = None
    deny: set[str] = set()
    for value in filters:
        negate = value.startswith("~")
        items: set[str] = set()
        for item in value.lstrip("~").split():
            items |= syscall_set(item) if item.startswith("@") else {item}
        if negate:
            if allow is None:
                deny |= items
            else:
                allow -= items
        else:
            allow = items if allow is None else allow | items
    if allow is None:
        return frozenset(deny), False
    return frozenset(allow), True


@dataclass
class Trace:
    """What one program did under strace."""

    syscalls: set[str] = field(default_factory=set)
    families: set[str] = field(default_factory=set)
    written: set[str] = field(default_factory=set)
    proc_files: set[str] = field(default_factory=set)
    devices: set[str] = field(default_factory=set)
    write_exec_maps: int = 0
    exec_mprotects: int = 0


def parse_trace(text: str) -> Trace:
    t = Trace(syscalls=set(HOT_CALLS))
    for line in text.splitlines():
        m = _CALL.match(line)
        if m is None:
            continue
        t.syscalls.add(m.group(2))
        if (s := _SOCKET.search(line)) is not None:
            t.families.add(s.group(1))
        if (o := _OPEN.search(line)) is not None:
            path, flags = o.group(1), o.group(2)
            if re.search(r"O_WRONLY|O_RDWR|O_CREAT", flags) and int(o.group(3)) >= 0:
                t.written.add(path)
            if path.startswith("/proc/") and not _PROC_OWN.match(path):
                t.proc_files.add(path)
            if path.startswith("/dev/"):
                t.devices.add(path)
        t.write_exec_maps += bool(_MMAP_WX.search(line))
        t.exec_mprotects += bool(_MPROTECT_X.search(line))
    return t


def findings(program: str, t: Trace) -> list[str]:
    """What the program's unit would forbid of what it did (empty: nothing)."""
    unit = unit_settings(UNITS / PROGRAMS[program][0])
    out = []
    filters = unit.get("SystemCallFilter", [])
    if filters:
        allowed, is_allow_list = allowed_syscalls(filters)
        refused = sorted(t.syscalls - allowed if is_allow_list else t.syscalls & allowed)
        if refused:
            out.append(f"system calls outside SystemCallFilter: {refused}")
    families = unit.get("RestrictAddressFamilies", [])
    if families:
        allowed_families = set(" ".join(families).split())
        if bad := sorted(t.families - allowed_families):
            out.append(f"socket families outside RestrictAddressFamilies: {bad}")
    if unit.get("MemoryDenyWriteExecute", ["no"])[-1] == "yes" and (t.write_exec_maps or t.exec_mprotects):
        out.append(f"MemoryDenyWriteExecute: {t.write_exec_maps} W+X mappings, "
                   f"{t.exec_mprotects} mprotect(PROT_EXEC)")
    if unit.get("ProtectSystem", ["no"])[-1] == "strict":
        # /tmp itself: O_TMPFILE, an unnamed file in the unit's PrivateTmp (tempfile.TemporaryFile)
        if bad := sorted(p for p in t.written
                         if p != "/tmp" and not p.startswith(("/tmp/", "/dev/", "/proc/self/"))):
            out.append(f"ProtectSystem=strict: opened for writing {bad}")
    if unit.get("ProcSubset", ["all"])[-1] == "pid" and (read := sorted(t.proc_files - PROC_HARMLESS)):
        out.append(f"ProcSubset=pid: read {read}")
    if unit.get("PrivateDevices", ["no"])[-1] == "yes":
        if bad := sorted(p for p in t.devices if not p.startswith(PRIVATE_DEVICES)):
            out.append(f"PrivateDevices: opened {bad}")
    return out


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def run(seconds: float, workdir: Path, realtime: bool = False) -> dict[str, Trace]:
    """Both programs under strace for ``seconds``; their traces."""
    python = str(REPO / ".venv" / "bin" / "python")
    if not Path(python).exists():
        python = sys.executable
    procs = {}
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    for name, (_, args) in PROGRAMS.items():
        if realtime and name == "lddaemon":
            args = [*args, *REALTIME_SETS]
        log = workdir / f"{name}.strace"
        procs[name] = (log, subprocess.Popen(
            ["strace", "-f", "-qq", "-s", "256", "-e", "trace=!" + ",".join(HOT_CALLS), "-o", str(log),
             python, *args], cwd=workdir, env=env,
            stdout=subprocess.DEVNULL, stderr=open(workdir / f"{name}.log", "w")))
    time.sleep(seconds)
    for _, p in procs.values():
        # SIGTERM to the program itself (its own clean stop), not to strace
        for child in _children(p.pid):
            os.kill(child, signal.SIGTERM)
    for _, p in procs.values():
        try:
            p.wait(15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    return {name: parse_trace(log.read_text(errors="replace")) for name, (log, _) in procs.items()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seconds", type=float, default=20.0, help="how long both programs run")
    p.add_argument("--json", type=Path, default=None, help="write the traces' summary here")
    p.add_argument("--workdir", type=Path, default=None, help="keep the strace logs here")
    p.add_argument("--realtime", action="store_true", help="the daemon with realtime.enabled=true")
    args = p.parse_args(argv)
    for tool in ("strace", "systemd-analyze"):
        if shutil.which(tool) is None:
            print(f"sandbox_audit: needs {tool}", file=sys.stderr)
            return 2
    if os.environ.get("LDD_NETNS") != "1":
        print("run inside the private network namespace: tools/netns ... (see README)", file=sys.stderr)
        return 2
    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="sandbox_audit_"))
    workdir.mkdir(parents=True, exist_ok=True)
    traces = run(args.seconds, workdir, args.realtime)
    bad = 0
    summary = {}
    for name, t in traces.items():
        found = findings(name, t)
        bad += len(found)
        summary[name] = {**{k: sorted(v) if isinstance(v, set) else v for k, v in asdict(t).items()},
                         "findings": found}
        print(f"{name}: {len(t.syscalls)} distinct system calls, socket families "
              f"{sorted(t.families)}, written {sorted(t.written) or '-'}")
        for f in found:
            print(f"  FORBIDDEN by {PROGRAMS[name][0]}: {f}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(summary, indent=1) + "\n")
    print(("nothing the programs did is forbidden by their units" if not bad else f"{bad} findings")
          + f" (strace logs in {workdir})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
