"""Journal-friendly logging to stderr.

Under systemd, stderr is a stream into journald (``$JOURNAL_STREAM`` holds its
``device:inode``). The journal stamps every line itself and reads an optional
``<N>`` syslog priority prefix, so there each record is written as
``<4>lddaemon.core.transport: message`` (no timestamp; ``journalctl -p warning``
then filters correctly). On a terminal it is
``2026-12-12T10:01:02.123+01:00 WARNING lddaemon.core.transport: message``.

Either way a record is exactly one line: newlines in the message or a
traceback are replaced by `` | `` so journald (which splits on newlines and
would give the continuation lines default priority) keeps a record together
and ``grep`` finds the whole traceback with its first line.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Mapping
from datetime import datetime
from typing import TextIO

# logging level -> syslog priority (RFC 5424): 2 crit, 3 err, 4 warning, 6 info, 7 debug.
SYSLOG_PRIORITY = {
    logging.CRITICAL: 2,
    logging.ERROR: 3,
    logging.WARNING: 4,
    logging.INFO: 6,
    logging.DEBUG: 7,
}

_HANDLER_MARK = "_lddaemon_handler"


def syslog_priority(levelno: int) -> int:
    """Syslog priority of a logging level (levels in between round to the more severe)."""
    for level, prio in sorted(SYSLOG_PRIORITY.items(), reverse=True):
        if levelno >= level:
            return prio
    return 7


def is_journal_stream(stream: TextIO, env: Mapping[str, str] | None = None) -> bool:
    """True if ``stream`` is the journald stream named by ``$JOURNAL_STREAM``.

    Comparing device and inode (as systemd.exec(5) recommends) avoids
    misdetection when a child inherits the variable but its stderr was
    redirected. A stream without a file descriptor counts as journal when the
    variable is set.
    """
    env = os.environ if env is None else env
    value = env.get("JOURNAL_STREAM")
    if not value:
        return False
    try:
        dev, ino = (int(x) for x in value.split(":"))
    except ValueError:
        return False
    try:
        st = os.fstat(stream.fileno())
    except (AttributeError, OSError, ValueError):
        return True
    return (st.st_dev, st.st_ino) == (dev, ino)


class OneLineFormatter(logging.Formatter):
    """``[<N>][ISO-time LEVEL ]logger: message`` on one line."""

    def __init__(self, journal: bool) -> None:
        super().__init__()
        self.journal = journal

    def format(self, record: logging.LogRecord) -> str:
        text = record.getMessage()
        if record.exc_info:
            if not record.exc_text:
                record.exc_text = self.formatException(record.exc_info)
        if record.exc_text:
            text = f"{text}\n{record.exc_text}"
        if record.stack_info:
            text = f"{text}\n{self.formatStack(record.stack_info)}"
        if "\n" in text:
            text = " | ".join(line for line in text.splitlines() if line.strip())
        if self.journal:
            return f"<{syslog_priority(record.levelno)}>{record.name}: {text}"
        stamp = datetime.fromtimestamp(record.created).astimezone()
        stamp = stamp.isoformat(timespec="milliseconds")
        return f"{stamp} {record.levelname} {record.name}: {text}"


def setup_logging(level: int | str = logging.INFO, stream: TextIO | None = None,
                  journal: bool | None = None,
                  env: Mapping[str, str] | None = None) -> logging.Handler:
    """Install the one stderr handler on the root logger (idempotent); returns it.

    ``journal`` None detects journald via ``$JOURNAL_STREAM``; True/False
    forces the format. Handlers installed by an earlier call are replaced;
    other handlers (e.g. pytest's) are left alone.
    """
    stream = sys.stderr if stream is None else stream
    if journal is None:
        journal = is_journal_stream(stream, env)
    handler = logging.StreamHandler(stream)
    handler.setFormatter(OneLineFormatter(journal))
    setattr(handler, _HANDLER_MARK, True)
    root = logging.getLogger()
    for old in list(root.handlers):
        if getattr(old, _HANDLER_MARK, False):
            root.removeHandler(old)
    root.addHandler(handler)
    root.setLevel(level)
    return handler
