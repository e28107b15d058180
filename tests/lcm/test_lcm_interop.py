"""Interop with LCM programs this project did not write.

lcm-logger and lcm.EventLog, a C subscriber built with ``lcm-gen -c`` against
the wheel's headers and liblcm, and the Java types jar for lcm-spy. All
multi-process: they run inside tools/netns (``make test``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import lcm
import ldlcm
import numpy as np
import pytest

from lddaemon.core import protocol
from lddaemon.core.transport import CH_COMMAND, CH_STATE, Transport

from .lcm_helpers import TOOLS, WHEEL, as_plain, gen_lcmtypes

HERE = Path(__file__).resolve().parent
START_TIMEOUT_S = 10.0  # a helper process must be ready (subscribed) within this
N_EXCHANGE = 20  # state/command pairs in the logged exchange
EXCHANGE_PERIOD_S = 0.005  # [s] between round trips

# A second process for the logged exchange: answers each state with a command.
ECHO = """
import sys
from ldlcm import robot_state_t
from lddaemon.core import protocol
from lddaemon.core.transport import Transport, CH_STATE, CH_COMMAND
tr = Transport(sys.argv[1])
inbox = tr.subscribe(CH_STATE, robot_state_t, validator=protocol.validate_robot_state)
print("ready", flush=True)
answered = 0
while answered < int(sys.argv[2]):
    if not tr.wait_for(inbox, 5.0):
        sys.exit(2)
    st = inbox.take()
    cmd = protocol.new_command(seq=st.seq, utime=st.utime + 1)
    cmd.state_seq, cmd.state_utime = st.seq, st.utime
    protocol.fill_command(cmd, servo_type=protocol.robot_command_t.PD, q_d=st.q, k=[1.5] * 12)
    tr.publish(CH_COMMAND, cmd)
    answered += 1
"""


def _wait_line(proc: subprocess.Popen, want: str) -> None:
    line = proc.stdout.readline().strip()
    if line != want:  # the helper failed: its stderr says why (read only then: it blocks)
        err = proc.stderr.read() if proc.stderr else ""
        raise AssertionError(f"helper said {line!r}, stderr: {err}")


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_lcm_logger_records_a_two_process_exchange(udpm_url, tmp_path):
    log_path = tmp_path / "exchange.lcmlog"
    logger = subprocess.Popen([str(WHEEL / "bin" / "lcm-logger"), f"--lcm-url={udpm_url}",
                               "--flush-interval=10", "-f", str(log_path)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    echo = subprocess.Popen([sys.executable, "-c", ECHO, udpm_url, str(N_EXCHANGE)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_line(echo, "ready")
        time.sleep(0.3)  # lcm-logger prints nothing when ready; give it time to subscribe
        tr = Transport(udpm_url)
        inbox = tr.subscribe(CH_COMMAND, ldlcm.robot_command_t)
        rng = np.random.default_rng(1)
        sent = []
        for seq in range(1, N_EXCHANGE + 1):
            st = protocol.new_state(seq=seq, utime=1000 * seq)
            protocol.fill_state(st, q=rng.uniform(-0.5, 0.5, 12), qd=rng.normal(0, 1, 12))
            tr.publish(CH_STATE, st)
            assert tr.wait_for(inbox, 2.0), f"no command for state {seq}"
            cmd = inbox.take()
            assert cmd.state_seq == seq
            sent.append((st, cmd))
            # Paced like the robot (a few ms apart): lcm-logger's subscription queue is
            # bounded, and an unpaced burst can overflow it while the logger is descheduled.
            time.sleep(EXCHANGE_PERIOD_S)
        assert echo.wait(timeout=5) == 0
        time.sleep(0.3)  # let the logger flush
    finally:
        _stop(echo)
        _stop(logger)

    states, commands = {}, {}
    for event in lcm.EventLog(str(log_path), "r"):
        if event.channel == CH_STATE:
            m = ldlcm.robot_state_t.decode(event.data)
            states[m.seq] = m
        elif event.channel == CH_COMMAND:
            m = ldlcm.robot_command_t.decode(event.data)
            commands[m.state_seq] = m
    assert sorted(states) == sorted(commands) == list(range(1, N_EXCHANGE + 1))
    for st, cmd in sent:
        logged_st, logged_cmd = states[st.seq], commands[st.seq]
        for name in st.__slots__:
            assert as_plain(getattr(logged_st, name)) == as_plain(getattr(st, name)), name
        assert logged_cmd.encode() == cmd.encode()
        assert list(logged_cmd.q_d) == list(st.q)  # the echo computed it from this state


@pytest.fixture(scope="module")
def c_subscriber(tmp_path_factory) -> Path:
    """Build tests/lcm/c_command_subscriber.c against lcm-gen -c output and the wheel."""
    if shutil.which("gcc") is None:
        pytest.fail("gcc is needed to build the C interop subscriber")
    build = tmp_path_factory.mktemp("lcm-c")
    gen_lcmtypes.generate(["-c", "--c-cpath", str(build), "--c-hpath", str(build)])
    exe = build / "c_command_subscriber"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", "-O1",
                    # every generated type's C file, so all of them must compile
                    str(HERE / "c_command_subscriber.c"), *map(str, sorted(build.glob("*.c"))),
                    f"-I{build}", f"-I{WHEEL / 'include'}", f"-L{WHEEL / 'lib'}", "-llcm",
                    f"-Wl,-rpath,{WHEEL / 'lib'}", "-o", str(exe)],
                   check=True, capture_output=True, text=True)
    return exe


def _parse_c_output(text: str) -> dict[str, list[str]]:
    fields = {}
    for line in text.splitlines():
        name, *values = line.split()
        fields[name] = values
    return fields


def test_c_subscriber_receives_a_command_published_from_python(c_subscriber, udpm_url):
    rng = np.random.default_rng(7)
    cmd = protocol.new_command(seq=123456789012, utime=987654321)
    cmd.state_seq, cmd.state_utime, cmd.reenable = 42, 1_700_000_000_000_001, 1
    cmd.session = protocol.new_id()
    protocol.fill_command(cmd, servo_type=rng.integers(0, 3, 12), q_d=rng.uniform(-1, 1, 12),
                          qd_d=rng.normal(0, 1, 12), ff_d=rng.normal(0, 0.3, 12),
                          k=rng.uniform(0, 20, 12), b=rng.uniform(0, 1, 12),
                          tau_d=rng.normal(0, 1, 12), tau_min=-rng.uniform(1, 3, 12),
                          tau_max=rng.uniform(1, 3, 12), force_gain=rng.normal(0, 0.01, (4, 3, 3)),
                          f_d=rng.normal(0, 5, (4, 3)))
    proc = subprocess.Popen([str(c_subscriber), udpm_url, CH_COMMAND, "5000"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_line(proc, "ready")
        tr = Transport(udpm_url)
        deadline = time.monotonic() + START_TIMEOUT_S
        while proc.poll() is None and time.monotonic() < deadline:
            tr.publish(CH_COMMAND, cmd)  # repeated: the first may precede the join
            time.sleep(0.02)
        out, err = proc.communicate(timeout=5)
    finally:
        _stop(proc)
    assert proc.returncode == 0, err
    got = _parse_c_output(out)
    assert got["channel"] == [CH_COMMAND]
    for name in ("utime", "seq", "session", "state_seq", "state_utime", "reenable"):
        assert int(got[name][0]) == getattr(cmd, name), name
    for name in ("servo_type", "leg_mode"):
        assert [int(v) for v in got[name]] == list(getattr(cmd, name)), name
    for name in ("q_d", "qd_d", "ff_d", "k", "b", "tau_d", "tau_min", "tau_max", "force_gain",
                 "f_d"):
        sent = np.asarray(getattr(cmd, name), dtype=float).ravel()  # C order = [leg][joint][xyz]
        assert [float(v) for v in got[name]] == sent.tolist(), name  # %.17g: exact


def test_spy_jar_holds_every_type(tmp_path):
    if shutil.which("javac") is None or shutil.which("jar") is None:
        pytest.skip("no JDK here: tools/build_spy_jar.sh needs javac and jar")
    res = subprocess.run([str(TOOLS / "build_spy_jar.sh"), str(tmp_path)],
                         capture_output=True, text=True, env={**os.environ})
    assert res.returncode == 0, res.stderr
    jar = Path(res.stdout.strip().splitlines()[-1])
    names = set(zipfile.ZipFile(jar).namelist())
    for source in gen_lcmtypes.lcm_sources():
        assert f"ldlcm/{source.stem}.class" in names, source.stem
