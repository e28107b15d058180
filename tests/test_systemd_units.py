"""systemd/*.service: hardened, valid for systemd, and the sandbox tolerates what the programs do.

``systemd-analyze verify`` and ``security --offline`` run on copies of the units whose
/opt/lddaemon paths point at this checkout (verify checks that ExecStart exists). The
exposure score must stay at or below SECURITY_MAX (the units measured 1.5 and 1.1; 9.4 with
the hardening commented out) and docs/systemd.md must state the measured score. The slow
test runs both programs under strace (tools/sandbox_audit.py) and fails on any call, socket
family, write or mapping their unit would refuse. Skipped, with the reason, where
systemd-analyze or strace is not installed (``apt-get install systemd strace``).
"""

from __future__ import annotations

import importlib.util
import re
import shutil
import subprocess
import sys

import pytest

from lddaemon.core.robot import REPO_ROOT

UNITS = ("lddaemon.service", "sim-robot.service")
# [systemd exposure score, 0 safe .. 10 unsafe] "OK" is < 4.0 in systemd's scale; ours
# measured 1.5 / 1.1: 2.0 leaves room for a new systemd's finer checks, not for an option lost.
SECURITY_MAX = 2.0
AUDIT_S = 12.0  # [s] under strace: start-up (imports, models), stand-up and the first steps
REQUIRED = {  # option -> value, in both units
    "NoNewPrivileges": "yes", "ProtectSystem": "strict", "ProtectHome": "yes", "PrivateTmp": "yes",
    "DynamicUser": "yes", "PrivateDevices": "yes", "SystemCallArchitectures": "native",
    "ProtectKernelTunables": "yes", "ProtectKernelModules": "yes", "ProtectControlGroups": "yes",
    "RestrictNamespaces": "yes", "RestrictSUIDSGID": "yes", "LockPersonality": "yes",
}
PER_UNIT = {  # what differs, and why (the units' comments; measured by tools/sandbox_audit.py)
    "lddaemon.service": {"CapabilityBoundingSet": "CAP_SYS_NICE", "MemoryDenyWriteExecute": "yes",
                         "RestrictAddressFamilies": "AF_INET AF_UNIX", "ProcSubset": "pid"},
    "sim-robot.service": {"CapabilityBoundingSet": "", "RestrictAddressFamilies": "AF_INET",
                          "RestrictRealtime": "yes", "PrivateUsers": "yes"},
}

needs_analyze = pytest.mark.skipif(shutil.which("systemd-analyze") is None,
                                   reason="systemd-analyze not installed (apt-get install systemd)")


def _audit():
    name = "sandbox_audit"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, REPO_ROOT / "tools" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The units as if installed from this checkout (/opt/lddaemon -> the repository)."""
    d = tmp_path_factory.mktemp("units")
    for unit in UNITS:
        text = (REPO_ROOT / "systemd" / unit).read_text().replace("/opt/lddaemon", str(REPO_ROOT))
        (d / unit).write_text(text)
    return d


@pytest.mark.parametrize("unit", UNITS)
def test_units_enable_the_hardening_options(unit):
    settings = _audit().unit_settings(REPO_ROOT / "systemd" / unit)
    for key, value in {**REQUIRED, **PER_UNIT[unit]}.items():
        assert settings.get(key, [None])[-1] == value, f"{unit}: {key}={settings.get(key)}"
    assert "~@privileged" in " ".join(settings["SystemCallFilter"])


@needs_analyze
def test_units_verify(installed):
    r = subprocess.run(["systemd-analyze", "verify", *UNITS], cwd=installed, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0 and not r.stderr.strip(), r.stderr


def exposure(unit_path) -> float:
    r = subprocess.run(["systemd-analyze", "security", "--offline=yes", str(unit_path)],
                       capture_output=True, text=True, timeout=60)
    m = re.search(r"Overall exposure level for \S+: (\d+\.\d)", r.stdout)
    assert m, r.stdout[-500:] + r.stderr
    return float(m.group(1))


@needs_analyze
@pytest.mark.parametrize("unit", UNITS)
def test_security_exposure_is_low_and_documented(installed, unit):
    score = exposure(installed / unit)
    print(f"{unit}: exposure {score}")
    assert score <= SECURITY_MAX
    doc = (REPO_ROOT / "docs" / "systemd.md").read_text()
    assert f"`{unit}`: {score}" in doc, f"docs/systemd.md should state `{unit}`: {score}"


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("strace") is None or shutil.which("systemd-analyze") is None,
                    reason="needs strace and systemd-analyze (apt-get install strace systemd)")
def test_the_sandbox_refuses_nothing_the_programs_do(tmp_path):
    audit = _audit()
    traces = audit.run(AUDIT_S, tmp_path)
    for name, t in traces.items():
        # the run must have got somewhere: LCM sockets opened, files read
        assert "AF_INET" in t.families and len(t.syscalls) > 30, (name, sorted(t.syscalls))
        assert audit.findings(name, t) == [], name


def test_the_audit_sees_a_forbidden_call():
    """The audit itself can fail: a trace with a privileged call, a raw socket and a write."""
    audit = _audit()
    t = audit.parse_trace('12 socket(AF_PACKET, SOCK_RAW, 0) = 3\n'
                          '12 chroot("/x") = -1 EPERM\n'
                          '12 openat(AT_FDCWD, "/opt/lddaemon/out/x", O_WRONLY|O_CREAT, 0644) = 4\n'
                          '12 mmap(NULL, 4096, PROT_READ|PROT_WRITE|PROT_EXEC, MAP_PRIVATE, -1, 0) = 0x7f\n'
                          '12 openat(AT_FDCWD, "/proc/cpuinfo", O_RDONLY) = 5\n')
    if shutil.which("systemd-analyze") is None:
        pytest.skip("systemd-analyze not installed (expands the syscall groups)")
    found = " ".join(audit.findings("lddaemon", t))
    for what in ("chroot", "AF_PACKET", "/opt/lddaemon/out/x", "W+X", "/proc/cpuinfo"):
        assert what in found
