"""The live viewer (issue 18, item 2): `lddaemon-telemetry --connect` and `--spawn` stream the
live LCM traffic into a rerun viewer, tested with headless sinks, and the README's web-viewer
pipe (`--stdout | rerun --serve-web --bind 127.0.0.1 -`).

Headless sinks, all the real rerun binary of the rerun-sdk package:

* ``rerun --save FILE --port P --bind 127.0.0.1``: a gRPC receiver that writes what it is
  sent to FILE (read back with rerun's reader); the --connect target, and (through
  ``--viewer-arg=--save=FILE``) what --spawn starts, so that the spawn path (the process,
  its loopback bind, the wait for its port, the stream) is checked end to end;
* the real viewer in ``--headless`` mode with Mesa's software Vulkan (``--renderer vulkan``,
  the README's software-rendering option) when the machine has it (mesa-vulkan-drivers):
  it must start, take the stream and stay open;
* the web viewer ``rerun --serve-web --bind 127.0.0.1``: its page is served on loopback and
  its gRPC server holds the stream (fetched with a second ``rerun URL --save`` client).

Runs inside tools/netns (udpm LCM; the viewers' ports are in the test's namespace).
"""

from __future__ import annotations

import itertools
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from lddaemon.core import robot, transport
from lddaemon.telemetry import cli, viewer
from lddaemon.telemetry import dashboards as dash

from .test_recorder import N_STATES, LogLines, Recording, _robot_state, _status

RERUN = viewer.rerun_executable()
CLI = [sys.executable, "-m", "lddaemon.telemetry.cli"]
START_S = 60.0  # [s] for a process to start on the loaded shared machine
ARRIVE_S = 10.0  # [s] for the stream to reach a receiver's file
_ports = itertools.count(19900 + 10 * (os.getpid() % 50))

# A receiver's file is read while it is still open: it has no footer yet (stream() reads it).
pytestmark = pytest.mark.filterwarnings("ignore:RRD file has no footer")
assert RERUN is not None, "no rerun binary: the rerun-sdk package is a dependency (pip install -e .)"


def free_port() -> int:
    return next(_ports)


def wait_port(port: int, proc: subprocess.Popen | None = None, timeout_s: float = START_S) -> None:
    why = viewer.wait_for_port(port, proc, timeout_s)
    assert why is None, f"port {port}: {why}"


def listen_address(port: int) -> str:
    """The local address a TCP socket LISTENs on at ``port`` in this namespace ("127.0.0.1")."""
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        host, p = local.split(":")
        if int(p, 16) == port and state == "0A":  # TCP_LISTEN
            return socket.inet_ntoa(bytes.fromhex(host)[::-1])
    raise AssertionError(f"nothing listens on {port}")


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait(10)


def record_live(argv: list[str], url: str, **popen) -> tuple[int, str]:
    """Run lddaemon-telemetry with ``argv`` while N_STATES states and statuses are published on
    ``url``, then SIGTERM it; (exit code, its log)."""
    proc = subprocess.Popen([*CLI, "--url", url, "--flush-s", "0.2", "--report-s", "1", *argv],
                            stderr=subprocess.PIPE, text=True, **popen)
    log = LogLines(proc)
    try:
        log.wait_for("recording LD_STATE", START_S)
        with transport.Transport(url) as tp:
            for k in range(N_STATES):
                tp.publish(transport.CH_STATE, _robot_state(k))
                tp.publish(transport.CH_STATUS, _status(k))
                time.sleep(0.01)
        log.wait_for("hearing", ARRIVE_S)
        proc.send_signal(signal.SIGTERM)
        log.wait_for("stopped after", ARRIVE_S)
        code = proc.wait(ARRIVE_S)
    finally:
        stop(proc)
    return code, "".join(log.seen)


def wait_recording(path: Path, timeout_s: float = ARRIVE_S) -> Recording:
    """The recording a receiver wrote, once it holds every state's knee angle."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            rec = Recording(path)
            t, q = rec.scalars(dash.joint_path(robot.HL, robot.KNEE_RY, "q"))
            if len(t) == N_STATES:
                return rec
        except (OSError, KeyError, ValueError, RuntimeError):
            pass
        if time.monotonic() > deadline:
            raise AssertionError(f"{path} never held the {N_STATES} states")
        time.sleep(0.2)


def check_recording(rec: Recording) -> None:
    t, q = rec.scalars(dash.joint_path(robot.HL, robot.KNEE_RY, "q"))
    k = np.arange(N_STATES)
    assert np.allclose(t, 0.01 * k)
    assert np.allclose(q, 0.001 * k + 0.1 * robot.joint_index(robot.HL, robot.KNEE_RY))
    assert rec.states(dash.MODE) == [(0.0, "BALANCING")]


@pytest.fixture
def receiver(tmp_path):
    """A headless gRPC receiver (`rerun --save`) on loopback: (URL, the file it writes)."""
    port, rrd = free_port(), tmp_path / "received.rrd"
    proc = subprocess.Popen([RERUN, "--save", str(rrd), "--port", str(port), "--bind", "127.0.0.1"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_port(port, proc)
        yield viewer.viewer_url(port), rrd
    finally:
        stop(proc)


def test_connect_streams_into_a_running_viewer(receiver, udpm_url):
    url, rrd = receiver
    code, log = record_live(["--connect", url, "--dashboard", "legs"], udpm_url)
    assert code == 0, log
    assert "not flushed" not in log
    check_recording(wait_recording(rrd))


def test_connect_to_no_viewer_is_a_one_line_error(udpm_url):
    url = viewer.viewer_url(free_port())
    r = subprocess.run([*CLI, "--url", udpm_url, "--connect", url], capture_output=True, text=True,
                       timeout=START_S)
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and f"no rerun viewer at {url}" in lines[0] and "--spawn" in lines[0]


def _spawned_pid(log: str) -> int:
    line = next(ln for ln in log.splitlines() if "spawned a rerun viewer (pid" in ln)
    return int(line.split("(pid ")[1].split(")")[0])


def test_spawn_starts_a_loopback_viewer_that_takes_the_stream_and_stays(tmp_path, udpm_url):
    port, rrd = free_port(), tmp_path / "spawned.rrd"
    code, log = record_live(["--spawn", "--viewer-port", str(port), f"--viewer-arg=--save={rrd}"],
                            udpm_url)
    pid = _spawned_pid(log)
    try:
        assert code == 0, log
        assert f"on rerun+http://127.0.0.1:{port}/proxy" in log and "not flushed" not in log
        # The viewer's own binary (no Python wrapper between), still running after the
        # recording ended (a viewer stays open), its server on loopback only.
        assert os.path.basename(os.readlink(f"/proc/{pid}/exe")) == "rerun"
        assert listen_address(port) == "127.0.0.1"
        check_recording(wait_recording(rrd))
    finally:
        os.kill(pid, signal.SIGKILL)


def test_spawn_when_the_viewer_cannot_start_is_a_one_line_error(udpm_url):
    r = subprocess.run([*CLI, "--url", udpm_url, "--spawn", "--viewer-port", str(free_port()),
                        "--viewer-arg=--no-such-option"], capture_output=True, text=True, timeout=START_S)
    assert r.returncode == 1
    ours = [ln for ln in r.stderr.splitlines() if "lddaemon.telemetry" in ln or "ERROR" in ln]
    assert len(ours) == 1 and "the rerun viewer exited at start" in ours[0], r.stderr
    assert "Traceback" not in r.stderr


LAVAPIPE = Path("/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")
# A system package, not a Python one: a fresh machine (README "Set-up") may lack it.
needs_lavapipe = pytest.mark.skipif(not LAVAPIPE.exists(),
                                    reason="no Mesa software Vulkan (apt install mesa-vulkan-drivers)")


def alive(pid: int) -> bool:
    state = Path(f"/proc/{pid}/status").read_text().split("State:")[1].split()[0]
    return state not in ("Z", "X")


@needs_lavapipe
def test_spawn_the_real_viewer_headless_on_software_vulkan(udpm_url, tmp_path):
    port = free_port()
    env = dict(os.environ, XDG_RUNTIME_DIR=str(tmp_path))
    code, log = record_live(["--spawn", "--viewer-port", str(port), "--viewer-arg=--headless",
                             "--viewer-arg=--renderer=vulkan"], udpm_url, env=env)
    pid = _spawned_pid(log)
    try:
        assert code == 0, log
        assert "not flushed" not in log  # the viewer took the whole stream
        time.sleep(1.0)
        assert alive(pid), "the viewer died (a renderer panic?)"
        assert listen_address(port) == "127.0.0.1"
    finally:
        os.kill(pid, signal.SIGKILL)


@pytest.fixture
def recorded(tmp_path, udpm_url) -> Path:
    """A recording of the N_STATES states, as `out/demo/latest/demo.rrd` would be."""
    rrd = tmp_path / "recorded.rrd"
    code, log = record_live(["--save", str(rrd)], udpm_url)
    assert code == 0, log
    return rrd


@needs_lavapipe
def test_readme_software_rendering_opens_a_recording(recorded, tmp_path):
    """README: `rerun --renderer vulkan out/demo/latest/demo.rrd` (here --headless: no display)."""
    env = dict(os.environ, XDG_RUNTIME_DIR=str(tmp_path))
    proc = subprocess.Popen([RERUN, "--headless", "--renderer", "vulkan", "--port", str(free_port()),
                             "--bind", "127.0.0.1", str(recorded)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(5.0)  # loading a small file and drawing a first frame; a renderer panic exits
        assert proc.poll() is None, proc.communicate()[1]
    finally:
        stop(proc)


def check_web_viewer(source: str, tmp_path: Path, feed=None) -> None:
    """`rerun --serve-web --bind 127.0.0.1 SOURCE` serves its page on loopback and its gRPC
    server holds the recording (a second client saves it). ``feed(stdin)`` writes the stream
    when SOURCE is ``-``."""
    grpc_port, web_port = free_port(), free_port()
    web = subprocess.Popen([RERUN, "--serve-web", "--bind", "127.0.0.1", "--port", str(grpc_port),
                            "--web-viewer-port", str(web_port), source], stdin=subprocess.PIPE,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    copy = None
    try:
        if feed is not None:
            feed(web.stdin)
        web.stdin.close()
        wait_port(web_port, web)
        page = urllib.request.urlopen(f"http://127.0.0.1:{web_port}", timeout=10).read().decode()
        assert "<html" in page.lower() and "rerun" in page.lower()
        assert listen_address(web_port) == "127.0.0.1" and listen_address(grpc_port) == "127.0.0.1"
        rrd = tmp_path / "from_web_viewer.rrd"
        copy = subprocess.Popen([RERUN, viewer.viewer_url(grpc_port), "--save", str(rrd), "--port",
                                 str(free_port()), "--bind", "127.0.0.1"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        check_recording(wait_recording(rrd))
    finally:
        for p in (copy, web):
            if p is not None:
                stop(p)


def test_readme_web_viewer_pipe(tmp_path, udpm_url):
    """README: `lddaemon-telemetry --stdout | rerun --serve-web --bind 127.0.0.1 -`."""
    def feed(stdin):
        code, log = record_live(["--stdout"], udpm_url, stdout=stdin)
        assert code == 0, log

    check_web_viewer("-", tmp_path, feed)


def test_readme_web_viewer_of_a_recording(recorded, tmp_path):
    """README: `rerun --serve-web --bind 127.0.0.1 out/demo/latest/demo.rrd`."""
    check_web_viewer(str(recorded), tmp_path)


def test_a_viewer_that_cannot_start_names_whole_commands_that_exist(monkeypatch):
    """The advice is shown by lddaemon-telemetry and by the demo (which has no --connect or
    --viewer-arg): every option it names is in a command of the program that takes it."""
    monkeypatch.setenv("RERUN_CLI_PATH", "/bin/false")
    with pytest.raises(viewer.ViewerError) as e:
        viewer.spawn_viewer(free_port())
    text = str(e.value)
    commands = re.findall(r"`([^`]*)`", text)
    assert not re.findall(r"--[a-z-]+", re.sub(r"`[^`]*`", "", text)), text  # no bare option
    rerun_help = subprocess.run([RERUN, "--help"], capture_output=True, text=True, timeout=60).stdout
    programs = set()
    for command in commands:
        program, *argv = command.split()
        programs.add(program)
        if program == "lddaemon-telemetry":
            cli.build_parser().parse_args(argv)  # SystemExit if it has no such option
        else:
            assert program == "rerun", command
            for option in (arg.split("=")[0] for arg in argv if arg.startswith("--")):
                assert re.search(rf"^\s*{option}\b", rerun_help, re.MULTILINE), option  # its help entry
    assert programs == {"rerun", "lddaemon-telemetry"}


def test_demo_viewer_that_cannot_start_is_a_one_line_error(tmp_path, netns, capsys, monkeypatch):
    """`make demo`'s --viewer (issue 18: it never opened one and still exited 0)."""
    monkeypatch.setenv("RERUN_CLI_PATH", "/bin/false")
    from lddaemon.harness import demo

    # (inside the test's namespace nothing listens on the default port 9876)
    rc = demo.main(["--memq", "--viewer", "--scenario", "flat", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1
    assert len(err) == 1 and err[0].startswith("demo: --viewer: the rerun viewer exited at start"), err
