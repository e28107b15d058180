"""The planner process: replanning runs beside the control loop, not in its interpreter.

A replanning takes 15-40 ms of CPU (make bench: ``replan``), several control
periods. Made in a thread of the daemon it took the GIL from the loop in slices
while the loop waited to run its tick: the tick's p99 rose to 11-15 ms against
its 10 ms period. In a process of its own it runs on another core, or, on one
core, in the time the loop sleeps; the loop waits for it only when it asks for
a plan that is not done yet.

One worker per daemon process (shared by its walkers; started on first use, and
again after a fork or a crash): ``python -m lddaemon.daemon.planner_process``,
which reads pickled ``(fn, args)`` requests on its stdin and answers each, in
order, with a pickled ``(ok, value)`` on its stdout. It is a plain subprocess,
not a ``multiprocessing`` pool: those re-run the parent's ``__main__`` in the
child, which a user's unguarded script (``run_lockstep_walk`` at top level)
does not survive, and a ``fork`` would copy the daemon's threads. The worker
drops SCHED_FIFO if it inherited it (lddaemon.daemon.realtime): it must never
preempt the loop. A plan is a pure function of its arguments, so where it is
made does not change it (lockstep runs are the same bit for bit).
"""

from __future__ import annotations

import collections
import os
import pickle
import struct
import subprocess
import sys
import threading
from concurrent.futures import Future

_HEADER = struct.Struct("<Q")  # the byte length of the pickle that follows


def _read_frame(stream) -> bytes | None:
    """One length-prefixed frame, or None at end of stream."""
    head = stream.read(_HEADER.size)
    if len(head) < _HEADER.size:
        return None
    (n,) = _HEADER.unpack(head)
    data = stream.read(n)
    return data if len(data) == n else None


def _write_frame(stream, data: bytes) -> None:
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


# A request (the stance, the COG state, the config, the height map: ~70 kB with the demo
# course's map) fits in the pipe: the tick that sends it never waits for the worker to read.
PIPE_BYTES = 1 << 20
_F_SETPIPE_SZ = 1031  # fcntl command (Linux)


def _grow_pipe(stream) -> None:
    """Ask for a pipe buffer of PIPE_BYTES on ``stream`` (Linux; elsewhere, or refused, the
    default stays: the send then waits for the worker to read the rest)."""
    try:
        import fcntl

        fcntl.fcntl(stream.fileno(), _F_SETPIPE_SZ, PIPE_BYTES)
    except (ImportError, OSError):
        pass


class PlannerProcess:
    """A worker process and the futures of the requests sent to it, answered in order."""

    def __init__(self):
        self._proc = subprocess.Popen([sys.executable, "-m", __name__], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, close_fds=True)
        _grow_pipe(self._proc.stdin)
        self._pending: collections.deque[Future] = collections.deque()
        self._lock = threading.Lock()  # the pending futures and ``alive``; never held while writing
        # The order of the requests on the pipe, which must be that of ``_pending``. Held while
        # a request is written: a write waits for the worker to read (a request larger than the
        # pipe), the worker for the reader to take its answer, and the reader must not wait
        # for the writer then.
        self._send_lock = threading.Lock()
        self.alive = True
        threading.Thread(target=self._read, name="planner-reader", daemon=True).start()

    def submit(self, fn, *args) -> Future:
        """Send ``fn(*args)``; a worker found dead fails the future (never raises here)."""
        future: Future = Future()
        data = pickle.dumps((fn, args), protocol=pickle.HIGHEST_PROTOCOL)
        with self._send_lock:
            try:
                with self._lock:
                    if not self.alive:
                        raise OSError("no worker")
                    self._pending.append(future)
                _write_frame(self._proc.stdin, data)
            except OSError as e:  # it died since its last answer
                with self._lock:
                    if self._pending and self._pending[-1] is future:
                        self._pending.pop()
                    self.alive = False
                return self.failed(RuntimeError(f"the planner process has exited ({e})"))
        return future

    @staticmethod
    def failed(error: Exception) -> Future:
        """A future that failed with ``error``: what is returned for a dead worker."""
        future: Future = Future()
        future.set_exception(error)
        return future

    def _read(self) -> None:
        while (frame := _read_frame(self._proc.stdout)) is not None:
            ok, value = pickle.loads(frame)
            with self._lock:
                future = self._pending.popleft()
            # A future its caller cancelled (Walker.close) takes no answer: setting one raised
            # InvalidStateError and ended this thread, and every later request waited forever.
            if not future.set_running_or_notify_cancel():
                continue
            if ok:
                future.set_result(value)
            else:
                future.set_exception(value)
        with self._lock:  # end of stream: the worker exited; nothing more will be answered
            self.alive = False
            code = self._proc.wait()
            while self._pending:
                future = self._pending.popleft()
                if future.set_running_or_notify_cancel():
                    future.set_exception(RuntimeError(f"the planner process exited with status {code}"))

    def close(self) -> None:
        """End the worker (it finishes the request it is on, then sees its stdin close)."""
        with self._send_lock:
            if self._proc.stdin and not self._proc.stdin.closed:
                self._proc.stdin.close()


_worker: PlannerProcess | None = None
_worker_pid = 0  # the process that started _worker (a forked child starts its own)


def _current() -> PlannerProcess:
    global _worker, _worker_pid
    if _worker is None or not _worker.alive or _worker_pid != os.getpid():
        _worker, _worker_pid = PlannerProcess(), os.getpid()
    return _worker


def start() -> None:
    """Start the worker now, without waiting (it takes about a second to import the planner)."""
    _current()


def submit(fn, *args) -> Future:
    """``fn(*args)`` in the planner process; ``fn`` (by name) and ``args`` must pickle."""
    return _current().submit(fn, *args)


def _serve() -> None:
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # a stray print must not corrupt the answers
    if hasattr(os, "sched_setscheduler") and os.sched_getscheduler(0) != os.SCHED_OTHER:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    import lddaemon.planning.references  # noqa: F401  (now, while the robot stands up)

    while (frame := _read_frame(inp)) is not None:
        try:
            fn, args = pickle.loads(frame)
            answer = (True, fn(*args))
        except Exception as e:  # sent back to raise in the daemon, which stays up
            answer = (False, e)
        try:
            data = pickle.dumps(answer, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as e:  # an answer that does not pickle
            data = pickle.dumps((False, RuntimeError(f"unpicklable answer: {e!r}")))
        try:
            _write_frame(out, data)
        except BrokenPipeError:  # the daemon is gone (it exited, or a test's fork ended): so are we
            return


if __name__ == "__main__":
    _serve()
