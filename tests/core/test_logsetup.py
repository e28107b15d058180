"""One line per record; journald priority prefixes vs ISO timestamps."""

from __future__ import annotations

import io
import logging
import os
import re

import pytest

from lddaemon.core.logsetup import is_journal_stream, setup_logging, syslog_priority


@pytest.fixture
def restore_root():
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    yield
    root.handlers[:] = handlers
    root.setLevel(level)


def emit(journal: bool) -> list[str]:
    buf = io.StringIO()
    setup_logging(logging.DEBUG, stream=buf, journal=journal)
    log = logging.getLogger("lddaemon.test")
    log.debug("dbg")
    log.info("hello %s", "world")
    log.warning("two\nlines")
    try:
        raise RuntimeError("boom")
    except RuntimeError:
        log.exception("step failed")
    log.critical("crit")
    return buf.getvalue().splitlines()


def test_journal_format(restore_root):
    lines = emit(journal=True)
    assert lines[:3] == ["<7>lddaemon.test: dbg", "<6>lddaemon.test: hello world",
                         "<4>lddaemon.test: two | lines"]
    assert lines[3].startswith("<3>lddaemon.test: step failed | Traceback (most recent call last):")
    assert lines[3].endswith("RuntimeError: boom")
    assert lines[4] == "<2>lddaemon.test: crit"
    assert len(lines) == 5  # one line per record, traceback included


def test_terminal_format_has_iso_time(restore_root):
    lines = emit(journal=False)
    assert len(lines) == 5
    iso = r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}[+-]\d\d:\d\d"
    assert re.fullmatch(iso + r" INFO lddaemon\.test: hello world", lines[1])
    assert re.fullmatch(iso + r" ERROR lddaemon\.test: step failed \| Traceback .*boom", lines[3])


def test_setup_is_idempotent(restore_root):
    setup_logging(stream=io.StringIO(), journal=False)
    setup_logging(stream=io.StringIO(), journal=True)
    ours = [h for h in logging.getLogger().handlers if getattr(h, "_lddaemon_handler", False)]
    assert len(ours) == 1


def test_journal_detection_compares_device_and_inode(tmp_path):
    with open(tmp_path / "err", "w") as f, open(tmp_path / "other", "w") as g:
        st = os.fstat(f.fileno())
        env = {"JOURNAL_STREAM": f"{st.st_dev}:{st.st_ino}"}
        assert is_journal_stream(f, env)
        assert not is_journal_stream(g, env)  # inherited variable, redirected stderr
        assert not is_journal_stream(f, {})
        assert not is_journal_stream(f, {"JOURNAL_STREAM": "garbage"})
    assert is_journal_stream(io.StringIO(), {"JOURNAL_STREAM": "1:2"})


def test_syslog_priority_between_levels():
    assert syslog_priority(logging.WARNING + 5) == 4 and syslog_priority(5) == 7
