"""The planner process: answers in order, errors come back as exceptions, a dead worker is replaced."""

import math
import operator
import os
import signal
import time

import pytest

from lddaemon.daemon import planner_process

TIMEOUT_S = 30.0  # a cold worker imports numpy and the planner (about a second here)


def test_answers_come_back_in_order_from_another_process():
    futures = [planner_process.submit(math.hypot, 3.0 * k, 4.0 * k) for k in range(5)]
    assert [f.result(TIMEOUT_S) for f in futures] == [5.0 * k for k in range(5)]
    assert planner_process.submit(os.getpid).result(TIMEOUT_S) != os.getpid()


def test_an_exception_in_the_worker_is_raised_in_the_caller_and_the_worker_stays():
    with pytest.raises(ZeroDivisionError):
        planner_process.submit(operator.truediv, 1.0, 0.0).result(TIMEOUT_S)
    assert planner_process.submit(operator.add, 1, 2).result(TIMEOUT_S) == 3


def test_a_killed_worker_fails_its_request_and_the_next_one_starts_another():
    pid = planner_process.submit(os.getpid).result(TIMEOUT_S)
    pending = planner_process.submit(time.sleep, 5.0)
    os.kill(pid, signal.SIGKILL)
    with pytest.raises(RuntimeError, match="exited"):
        pending.result(TIMEOUT_S)
    assert planner_process.submit(os.getpid).result(TIMEOUT_S) not in (pid, os.getpid())


def test_a_cancelled_request_does_not_stop_the_answers_to_the_next_ones():
    """A walker abandons a plan being made (Walker.close, a stand-up: Walker.drop_plan) by
    cancelling its future: the reader set the answer on it anyway, the InvalidStateError
    ended the reader thread, and the next request waited forever."""
    abandoned = planner_process.submit(time.sleep, 0.2)
    assert abandoned.cancel()
    assert planner_process.submit(operator.add, 1, 2).result(TIMEOUT_S) == 3


def test_a_walk_whose_planner_dies_finishes_the_plan_in_force_and_stands(monkeypatch):
    """After the third replanning every request fails as a dead worker's does: the daemon
    keeps its loop, finishes the plan in force (it ends at rest, three pairs on) and
    balances."""
    from lddaemon.harness.experiment import run_lockstep_walk

    real, calls = planner_process.submit, []

    def dying(fn, *args):
        calls.append(fn)
        if len(calls) <= 3:
            return real(fn, *args)
        return planner_process.PlannerProcess.failed(RuntimeError("the planner process exited"))

    monkeypatch.setattr(planner_process, "submit", dying)
    r = run_lockstep_walk("LG-F/ID", "flat", distance_m=1.0, url="memq://", seed=0)
    assert len(calls) > 3  # each lift-off of the plan in force asks again, and fails
    assert r["falls"] == 0 and r["walk_ended"] and r["final_mode"] == "BALANCING"
    assert 0.05 < r["distance_m"] < 0.6  # it walked, then stopped well short of 1 m


def test_a_worker_whose_daemon_is_gone_exits_quietly():
    """The answer to a request cannot be written (the daemon exited while it planned): the
    worker ends with status 0 and no traceback."""
    import pickle
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-m", "lddaemon.daemon.planner_process"], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    frame = pickle.dumps((time.sleep, (0.5,)))
    p.stdin.write(planner_process._HEADER.pack(len(frame)) + frame)
    p.stdin.flush()
    p.stdout.close()  # gone before the answer
    p.stdin.close()
    assert p.wait(TIMEOUT_S) == 0
    assert b"Traceback" not in p.stderr.read()


def test_requests_and_answers_larger_than_the_pipes_do_not_deadlock(monkeypatch):
    """With the pipes at their default 64 kB (the 1 MB asked for can be refused: a user's
    pipe pages are limited), requests and answers of 300 kB each, sent back to back. The
    sender held the lock of the pending answers while it wrote: the reader, with an answer
    read, waited for that lock, the worker waited for the reader to take its next answer,
    and the sender for the worker to read (the loop hung, a helper saw it once)."""
    import threading

    monkeypatch.setattr(planner_process, "_grow_pipe", lambda stream: None)
    worker = planner_process.PlannerProcess()
    blob = bytes(300_000)
    futures = []
    sender = threading.Thread(target=lambda: futures.extend(worker.submit(bytes, blob) for _ in range(8)),
                              daemon=True)
    sender.start()
    sender.join(TIMEOUT_S)
    if sender.is_alive():
        worker._proc.kill()  # not close(): it would wait for the hung writer
        pytest.fail("the sender hung writing a request")
    assert all(f.result(TIMEOUT_S) == blob for f in futures)
    worker.close()

