"""tools/netns, tools/lcm_logger and tools/lcm_spy (issue 18, item 4): one network namespace
for a session of many terminals, and tools that stop when they are told to.

* ``tools/netns CMD``: a fresh namespace (lo up, 224.0.0.0/4 on lo, nothing else); what
  CMD leaves running in it is stopped when CMD ends; exit code, stdin, signals pass.
* ``--create NAME`` / ``--join NAME CMD`` / ``--remove NAME`` / ``--list``: a lasting
  namespace that processes started separately (other terminals) share over LCM, that the
  test's own namespace does not hear, and whose processes ``--remove`` stops. Both ways of
  making one: ``unshare -n`` as root and ``unshare -rn`` (a user namespace, as a user).
* the ``docs/lcm.md`` logging recipe leaves no logger running and writes the log;
  stopping ``tools/lcm_spy`` stops the JVM (the process is the JVM).

These start namespaces of their own, so the test's LDD_NETNS is taken out of their
environment; the lasting namespaces are recorded under the test's tmp_path.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import lcm
import pytest

from lddaemon.core import transport
from lddaemon.core.robot import REPO_ROOT

NETNS = str(REPO_ROOT / "tools" / "netns")
PY = sys.executable

pytestmark = pytest.mark.skipif(
    subprocess.run([NETNS, "--check"], env={k: v for k, v in os.environ.items() if k != "LDD_NETNS"},
                   capture_output=True).returncode != 0,
    reason="network namespaces unavailable here")

# A subscriber that prints how many messages it heard on channel NETNS_TEST within S seconds.
LISTEN = """
import sys, time, lcm
lc = lcm.LCM(sys.argv[1]); got = []
lc.subscribe("NETNS_TEST", lambda c, d: got.append(d))
print("listening", flush=True)
end = time.monotonic() + float(sys.argv[2])
while time.monotonic() < end:
    lc.handle_timeout(50)
print(len(got), flush=True)
"""
# A publisher: N messages on NETNS_TEST, 20 ms apart.
PUBLISH = """
import sys, time, lcm
lc = lcm.LCM(sys.argv[1])
for i in range(int(sys.argv[2])):
    lc.publish("NETNS_TEST", b"x%d" % i); time.sleep(0.02)
"""


@pytest.fixture
def env(tmp_path):
    e = {k: v for k, v in os.environ.items() if k not in ("LDD_NETNS", "LDD_NETNS_NAME")}
    e["XDG_RUNTIME_DIR"] = str(tmp_path / "run")
    (tmp_path / "run").mkdir()
    return e


def netns(env, *args, timeout=60, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([NETNS, *args], env=env, capture_output=True, text=True, timeout=timeout, **kw)


def pids_of(marker: str, start: bool = False) -> list[int]:
    """Pids whose command line contains ``marker`` (``start``: begins with it; the shells
    that run a command also name it in theirs)."""
    found = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                cmd = (p / "cmdline").read_bytes().replace(b"\0", b" ").decode()
                state = next(ln for ln in (p / "status").read_text().splitlines() if ln.startswith("State:"))
            except (OSError, StopIteration):
                continue
            if (cmd.startswith(marker) if start else marker in cmd) and " Z " not in state + " ":
                found.append(int(p.name))
    return found


def test_help_names_every_mode(env):
    r = netns(env, "--help")
    assert r.returncode == 0 and r.stderr == ""
    for piece in ("tools/netns CMD", "--create NAME", "--join NAME", "--remove NAME", "--list", "--check"):
        assert piece in r.stdout, piece
    assert netns(env).returncode == 2  # no command: usage on stderr


@pytest.mark.parametrize("args, message", [
    (["--bogus"], "unknown option --bogus (tools/netns --help)"),
    (["--create"], "--create needs a NAME"),
    (["--join", "a b"], "bad namespace name 'a b' (letters, digits, _ . -)"),
])
def test_an_error_is_its_message_and_the_exit_code_apart(env, args, message):
    r = netns(env, *args)
    assert (r.returncode, r.stderr) == (2, f"tools/netns: {message}\n")


# Left behind by the command (or a joined shell): a subshell that, told to stop, waits for its
# child, which ends 0.3 s after SIGTERM; the subshell reaps it, so its /proc entry is gone
# while the stop still looks at the processes it signalled.
ENDS_DURING_THE_STOP = ("(trap : TERM; sh -c 'trap \"sleep 0.3; exit 0\" TERM; "
                        "while :; do sleep 0.05; done' & wait; wait) >/dev/null 2>&1 &")


def test_a_process_that_ends_during_the_stop_is_no_error(env):
    r = netns(env, "sh", "-c", f"{ENDS_DURING_THE_STOP} sleep 0.3")
    assert (r.returncode, r.stderr) == (0, "")
    r = netns(env, "--create", "race")
    assert r.returncode == 0, r.stderr
    try:
        assert netns(env, "--join", "race", "sh", "-c", ENDS_DURING_THE_STOP).returncode == 0
        time.sleep(0.3)
        r = netns(env, "--remove", "race")
        assert (r.returncode, r.stderr) == (0, ""), r.stderr
    finally:
        netns(env, "--remove", "race")


def test_fresh_namespace_has_only_loopback_with_the_multicast_route(env):
    r = netns(env, "sh", "-c", "ip -o link; ip route show table all; echo LDD_NETNS=$LDD_NETNS")
    assert r.returncode == 0, r.stderr
    links = [ln for ln in r.stdout.splitlines() if ": <" in ln]
    assert len(links) == 1 and links[0].split(":")[1].strip() == "lo"  # no interface to leak to
    assert "224.0.0.0/4 dev lo" in r.stdout and "LDD_NETNS=1" in r.stdout


def test_fresh_namespace_passes_exit_code_and_stdin_and_stops_what_is_left(env):
    marker = "3141.59"
    t0 = time.monotonic()
    r = netns(env, "sh", "-c", f"sleep {marker} & read x; echo got $x; exit 3", input="hello\n")
    assert (r.returncode, r.stdout) == (3, "got hello\n")
    assert time.monotonic() - t0 < 10
    assert pids_of(f"sleep {marker}", start=True) == []  # the forgotten background job was stopped


def test_a_signal_to_tools_netns_reaches_the_command(env):
    p = subprocess.Popen([NETNS, "sleep", "2718.28"], env=env)
    deadline = time.monotonic() + 10
    while not pids_of("sleep 2718.28", start=True) and time.monotonic() < deadline:
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    assert p.wait(10) == 128 + signal.SIGTERM
    assert pids_of("sleep 2718.28", start=True) == []


@pytest.mark.parametrize("userns", ["0", "1"], ids=["unshare-n", "unshare-rn"])
def test_lasting_namespace_shared_by_separate_processes_and_removed_with_them(env, userns):
    env = dict(env, LDD_NETNS_USERNS=userns)
    name = f"t{userns}"
    r = netns(env, "--create", name)
    assert r.returncode == 0 and f"namespace '{name}' created" in r.stdout, r.stderr
    try:
        assert netns(env, "--create", name).returncode == 1  # exists
        listed = netns(env, "--list").stdout.split()
        assert listed[:2] == [name, "holder"]
        holder = int(listed[2])
        # Two "terminals": a listener and a publisher joined separately; a third listener
        # in the test's own namespace must hear nothing.
        url = transport.udpm_url(7771)
        inside = subprocess.Popen([NETNS, "--join", name, PY, "-c", LISTEN, url, "3"], env=env,
                                  stdout=subprocess.PIPE, text=True)
        outside = subprocess.Popen([PY, "-c", LISTEN, url, "3"], stdout=subprocess.PIPE, text=True) \
            if _udpm_here() else None
        assert inside.stdout.readline() == "listening\n"
        if outside is not None:
            assert outside.stdout.readline() == "listening\n"
        pub = netns(env, "--join", name, PY, "-c", PUBLISH, url, "20")
        assert pub.returncode == 0, pub.stderr
        assert int(inside.communicate(timeout=30)[0]) == 20
        if outside is not None:
            assert int(outside.communicate(timeout=30)[0]) == 0
        route = netns(env, "--join", name, "sh", "-c", "ip -o link | wc -l; ip route show table all; "
                      "echo $LDD_NETNS $LDD_NETNS_NAME")
        assert route.stdout.split("\n")[0].strip() == "1" and "224.0.0.0/4 dev lo" in route.stdout
        assert route.stdout.strip().endswith(f"1 {name}")
        # Tools started under it, in the background of a joined shell, are stopped with it.
        marker = f"1618.{userns}3"
        netns(env, "--join", name, "sh", "-c", f"sleep {marker} >/dev/null 2>&1 &")
        assert len(pids_of(f"sleep {marker}", start=True)) == 1
        r = netns(env, "--remove", name)
        assert r.returncode == 0 and f"namespace '{name}' removed" in r.stdout, r.stderr
        assert pids_of(f"sleep {marker}", start=True) == []
        assert pids_of(f"lddaemon-netns-holder:{name}") == [] and not _running(holder)
        assert netns(env, "--list").stdout == ""
        assert netns(env, "--join", name, "true").returncode == 1  # gone
    finally:
        netns(env, "--remove", name)


def _running(pid: int) -> bool:
    try:
        state = next(ln for ln in Path(f"/proc/{pid}/status").read_text().splitlines()
                     if ln.startswith("State:"))
    except (OSError, StopIteration):
        return False
    return "Z" not in state.split()[1]


def _udpm_here() -> bool:
    try:
        lcm.LCM(transport.udpm_url(7771))
    except Exception:  # noqa: BLE001 - no route in this namespace: nothing to hear anyway
        return False
    return True


def test_docs_logger_recipe_leaves_no_logger_and_writes_the_log(env, tmp_path):
    """docs/lcm.md: `tools/netns sh -c 'tools/lcm_logger -f LOG & logger=$!; ...; kill -INT
    $logger; wait $logger'` (here a publisher stands in for `make demo`), and the same with
    the kill forgotten: tools/netns stops the logger when the command ends."""
    logger = str(REPO_ROOT / "tools" / "lcm_logger")
    for n, tail in ((1, 'kill -INT $logger; wait $logger'), (2, ":")):
        log = tmp_path / f"run{n}.lcmlog"
        script = (f"{logger} -f {log} >/dev/null & logger=$!; sleep 1; "
                  f"{PY} -c '{PUBLISH}' {transport.DEFAULT_URL} 10; sleep 0.5; {tail}")
        r = netns(env, "sh", "-c", script)
        assert r.returncode == 0, r.stderr
        assert pids_of(str(log)) == []
        events = [e for e in lcm.EventLog(str(log), "r") if e.channel == "NETNS_TEST"]
        assert len(events) == 10


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("javac") is None or shutil.which("java") is None, reason="needs a JDK")
def test_stopping_lcm_spy_stops_the_jvm(env):
    """tools/lcm_spy's process becomes the JVM (no Python wrapper in between), so a signal
    to it stops the spy. Headless here, the spy would fail on its window a few seconds
    after start (while it scans its class path): the process is caught before."""
    url = f"--lcm-url={transport.udpm_url(7772)}"
    p = subprocess.Popen([NETNS, str(REPO_ROOT / "tools" / "lcm_spy"), url], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120  # the types jar may be built first
        spies: list[int] = []
        while time.monotonic() < deadline and not spies and p.poll() is None:
            spies = [pid for pid in pids_of("lcm.spy.Spy") if url in Path(f"/proc/{pid}/cmdline")
                     .read_bytes().replace(b"\0", b" ").decode()]
            time.sleep(0.02)
        assert spies, "the spy never ran"
        (jvm,) = spies
        exe = os.readlink(f"/proc/{jvm}/exe")
        assert "java" in exe
        # No wrapper: the JVM is the direct child of tools/netns' shell, not of a python.
        parent = int(Path(f"/proc/{jvm}/stat").read_text().rsplit(")", 1)[1].split()[1])
        assert "python" not in Path(f"/proc/{parent}/cmdline").read_bytes().decode()
        p.send_signal(signal.SIGTERM)
        p.wait(15)
        deadline = time.monotonic() + 10
        while _running(jvm) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _running(jvm)
    finally:
        if p.poll() is None:
            p.kill()
