"""Campaigns: a grid of lockstep walks on every core or on a Dask cluster, logged as JSON lines.

A campaign is a list of :class:`Run`: controller, scenario, scenario and planner overrides,
seed, the walk's other arguments of :func:`lddaemon.harness.experiment.run_lockstep_walk`
(``distance_m``, ``speed_mps``, ``goal``, ``max_sim_s``, ...) and the tool's labels
(``tags``: a Table I height, a sweep's value). :func:`run_campaign` runs them:

* **isolated**: each run is a process of its own, forked from one that has imported the
  project (:func:`execute_isolated`), so a crash in a native library or a hang costs that
  run only; a run that exceeds ``run_timeout_s`` wall seconds is killed;
* **where**: on this machine, ``jobs`` runs at a time (default: every core,
  :class:`LocalExecutor`), or on a ``dask.distributed`` cluster (``scheduler=
  "tcp://HOST:PORT"``, :class:`DaskExecutor`; the optional extra ``.[cluster]``), where each
  worker thread forks its runs the same way. The result of a run does not depend on where it
  ran: over memq:// the lockstep pair is bit-reproducible for a seed; only the fields of
  :data:`LOAD_DEPENDENT_FIELDS` (measured compute times) differ between two runs;
* **logged**: every attempt is appended to the log (JSON lines) as it finishes, flushed;
* **retried once**: an attempt that raised, crashed, hung or was lost by the cluster is
  logged with its ``error`` and run again at once (``attempt`` 2); both lines stay in the log;
* **resumable**: with ``resume=True`` a run that has a line without ``error`` in the log is
  not run again; a run whose every attempt failed is tried again (its attempts count on);
* **watched**: a progress bar (rich: done/total, passes, failures, errors, retries, ETA) on a
  terminal, one plain line per finished run otherwise (:class:`PlainProgress`).

The log, one JSON object a line::

    {"session": {"started_utc", "commit", "git_status_short", "argv", "executor", "runs", ...}}
    {"key", "label", "run": {spec}, "attempt": 1, "summary": {...} | null, "error": null | "...",
     "wall_s", "host", "pid", "finished_utc"}
    {"session_end": {"wall_s", "finished", "errors", "retries", "not_started", "interrupted"}}

``summary`` is run_lockstep_walk's; errors read ``"RuntimeError: ..."`` (the run raised),
``"crashed: killed by signal 11 (SIGSEGV)"``, ``"exited with code 1 without a result"``,
``"timed out after 600 s (killed)"``, ``"no SIM_TRUTH received: no run took place"`` or the
cluster's (``"KilledWorker: ..."``). Verdicts are not stored: each tool judges the summaries
(``judge``) whenever it reads them, so a changed pass criterion applies to old logs.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import datetime
import hashlib
import inspect
import json
import logging
import math
import os
import queue
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

from lddaemon.core.robot import REPO_ROOT
from lddaemon.core.transport import udpm_url

MEMQ_URL = "memq://"
#: [s] wall time before a run is killed as hung (a 0.8 m Table I walk takes 3-15 s here).
DEFAULT_RUN_TIMEOUT_S = 600.0
#: Summary fields measured on the wall clock: they vary with the machine's load, so two runs
#: of one seed (or a local and a cluster run) agree on everything but these, and the
#: DEADLINE flag in ``final_faults`` (a tick's compute time over its budget).
LOAD_DEPENDENT_FIELDS = ("cycle_compute_p99_ms", "deadline_misses")
LOAD_DEPENDENT_FAULTS = ("DEADLINE",)
#: Attempts of one run within one invocation: the first and one retry.
MAX_ATTEMPTS = 2
#: run_lockstep_walk keywords that are Run fields of their own (and ``url``, the campaign's).
_RUN_FIELDS = frozenset({"controller", "scenario", "seed", "scenario_overrides", "planner_overrides"})

log = logging.getLogger(__name__)

Judge = Callable[[dict], tuple[bool, str]]


def _walk_keywords() -> frozenset[str]:
    from lddaemon.harness.experiment import run_lockstep_walk

    return frozenset(inspect.signature(run_lockstep_walk).parameters) - _RUN_FIELDS - {"url"}


def _json_ready(x: Any) -> Any:
    """``x`` as JSON gives it back (tuples become lists); raises TypeError if not JSON data."""
    return json.loads(json.dumps(x, allow_nan=False))


# ----------------------------------------------------------------------------- the runs

@dataclasses.dataclass(frozen=True)
class Run:
    """One lockstep walk of a campaign (see the module's docstring).

    ``walk``: the other keywords of run_lockstep_walk (not ``url``: the campaign gives it);
    ``tags``: the tool's labels for its table. Both, the overrides and the rest make the
    run's :attr:`key`; empty overrides are the same as None.
    """

    controller: str
    scenario: str = "flat"
    seed: int = 0
    scenario_overrides: Mapping[str, Any] | None = None
    planner_overrides: Mapping[str, Any] | None = None
    walk: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    tags: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        unknown = set(self.walk) - _walk_keywords()
        if unknown:
            raise ValueError(f"Run.walk: {sorted(unknown)} are not run_lockstep_walk keywords "
                             f"(valid: {sorted(_walk_keywords())})")
        self.spec()  # fails here, not in a worker, if something is not JSON data

    def spec(self) -> dict:
        """The run as JSON data: what a worker receives and what the log holds."""
        return _json_ready({"controller": self.controller, "scenario": self.scenario, "seed": int(self.seed),
                            "scenario_overrides": dict(self.scenario_overrides or {}) or None,
                            "planner_overrides": dict(self.planner_overrides or {}) or None,
                            "walk": dict(self.walk), "tags": dict(self.tags)})

    @classmethod
    def from_spec(cls, spec: Mapping) -> Run:
        return cls(**spec)

    @property
    def key(self) -> str:
        """16 hex digits of the SHA-1 of the canonical spec: the same run, the same key."""
        return spec_key(self.spec())

    @property
    def label(self) -> str:
        tags = " ".join(f"{k}={v}" for k, v in self.tags.items())
        return f"{self.controller} {self.scenario} seed {self.seed}" + (f" {tags}" if tags else "")

    def kwargs(self, url: str = MEMQ_URL) -> dict:
        """The keywords of run_lockstep_walk for this run over ``url``."""
        s = self.spec()
        return {"controller": s["controller"], "scenario": s["scenario"], "seed": s["seed"], "url": url,
                "scenario_overrides": s["scenario_overrides"], "planner_overrides": s["planner_overrides"],
                **s["walk"]}


def spec_key(spec: Mapping) -> str:
    text = json.dumps(spec, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


# ----------------------------------------------------------------------------- one run

def prepare() -> None:
    """Import what a run needs, once, so that every run forked afterwards starts at once (the
    imports take about 2 s here; a Table I run 3-15 s)."""
    import lddaemon.daemon.app  # noqa: F401
    import lddaemon.harness.experiment  # noqa: F401
    import lddaemon.harness.lockstep  # noqa: F401
    import sim_robot.main  # noqa: F401


def execute(spec: Mapping, url: str = MEMQ_URL) -> dict:
    """One run in this process: ``{"summary": run_lockstep_walk's summary, "error": None}``,
    or with ``error`` set when it raised or the monitor heard nothing from the simulator."""
    from lddaemon.harness.experiment import run_lockstep_walk

    try:
        s = run_lockstep_walk(**Run.from_spec(spec).kwargs(url))
    except Exception as e:  # noqa: BLE001 - a run's failure is a result of the campaign
        return {"summary": None, "error": f"{type(e).__name__}: {e}"}
    if s.get("final_trunk_x_m") is None:
        return {"summary": s, "error": "no SIM_TRUTH received: no run took place"}
    return {"summary": s, "error": None}


_children: set[int] = set()  # pids of the runs forked by this process and not yet reaped
_children_lock = threading.Lock()


def kill_children() -> None:
    """SIGKILL every run this process has forked and not yet reaped (an interrupted campaign)."""
    with _children_lock:
        for pid in _children:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def _child(work, spec, url, fd: int) -> None:
    """In the forked process: run, write one JSON document to ``fd``, leave without the
    interpreter's teardown (LCM and MuJoCo destructors, the parent's buffers)."""
    code = 1
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)  # Ctrl-C ends the run, no traceback
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        logging.disable(logging.WARNING)  # the daemon's per-fault warnings would flood the output
        try:
            result = work(spec, url)
        except Exception as e:  # noqa: BLE001 - reported as the run's error
            result = {"summary": None, "error": f"{type(e).__name__}: {e}"}
        data = memoryview(json.dumps(result).encode())
        while data:
            data = data[os.write(fd, data):]
        code = 0
    finally:
        os._exit(code)


def execute_isolated(spec: Mapping, url: str = MEMQ_URL, timeout_s: float = DEFAULT_RUN_TIMEOUT_S,
                     work: Callable[[Mapping, str], dict] | None = None) -> dict:
    """``work(spec, url)`` (default :func:`execute`) in a forked process, killed after
    ``timeout_s`` wall seconds. Returns its ``{"summary", "error"}`` plus ``wall_s``, ``host``
    and ``pid``; a crash or a hang is an ``error`` (see the module's docstring).

    ``os.fork`` directly, not multiprocessing: it works in a Dask worker too (whose
    processes are daemonic, and multiprocessing refuses children there)."""
    if work is None:
        work = execute
        prepare()  # once per process (then a no-op): a Dask worker imports here, not in its event loop
    t0 = time.monotonic()
    # Pipe, fork and closing the write end under one lock: a run forked by another thread in
    # between would inherit this write end and hold this run's EOF until it ended itself.
    with _children_lock:
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:
            os.close(r)
            _child(work, spec, url, w)
        _children.add(pid)
        os.close(w)
    chunks, timed_out = [], False
    try:
        while True:
            left = t0 + timeout_s - time.monotonic()
            if left <= 0:
                timed_out = True
                break
            ready, _, _ = select.select([r], [], [], min(left, 1.0))
            if ready:
                chunk = os.read(r, 1 << 16)
                if not chunk:
                    break
                chunks.append(chunk)
    finally:
        os.close(r)
        if timed_out:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        _, status = os.waitpid(pid, 0)
        with _children_lock:
            _children.discard(pid)
    out = {"summary": None, "error": None}
    if timed_out:
        out["error"] = f"timed out after {timeout_s:g} s (killed)"
    elif os.WIFSIGNALED(status):
        n = os.WTERMSIG(status)
        try:
            name = signal.Signals(n).name
        except ValueError:
            name = "?"
        out["error"] = f"crashed: killed by signal {n} ({name})"
    else:
        try:
            out = json.loads(b"".join(chunks))
        except ValueError:
            out["error"] = f"exited with code {os.waitstatus_to_exitcode(status)} without a result"
    return {**out, "wall_s": round(time.monotonic() - t0, 2), "host": socket.gethostname(), "pid": pid}


# ----------------------------------------------------------------------------- executors

class LocalExecutor:
    """This machine: ``jobs`` runs at a time (default: every core), each forked by a thread."""

    def __init__(self, jobs: int | None = None, preload: bool = True):
        self.jobs = max(1, jobs or os.cpu_count() or 1)
        if preload:
            prepare()  # before any fork
        self._pool = concurrent.futures.ThreadPoolExecutor(self.jobs, thread_name_prefix="campaign")
        self.name = f"local: {self.jobs} processes on {socket.gethostname()}"

    def capacity(self) -> int:
        """Runs to keep submitted: one per slot (a free thread forks the next at once)."""
        return self.jobs

    def submit(self, spec, url, timeout_s, work, key):
        return self._pool.submit(execute_isolated, spec, url, timeout_s, work)

    def cancel(self) -> None:
        kill_children()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor:
    """A ``dask.distributed`` cluster at ``address`` (``tcp://HOST:PORT``): every worker thread
    takes one run at a time and forks it (:func:`execute_isolated`). The workers need this
    project installed at the same commit (``pip install -e '.[cluster]'``)."""

    def __init__(self, address: str, connect_timeout_s: float = 30.0):
        try:
            from distributed import Client
        except ImportError as e:
            raise RuntimeError("--scheduler needs dask.distributed: pip install -e '.[cluster]'") from e
        self.client = Client(address, timeout=connect_timeout_s)
        self._capacity, self._checked = 0, -math.inf
        self.name = f"dask: {address}, {self.capacity() // 2} threads"

    def capacity(self) -> int:
        """Runs to keep submitted: twice the cluster's threads, so that no worker waits for the
        next run's round trip (asked at most once a second: workers come and go)."""
        if time.monotonic() - self._checked > 1.0:
            self._capacity = 2 * sum(self.client.nthreads().values())
            self._checked = time.monotonic()
        return self._capacity

    def submit(self, spec, url, timeout_s, work, key):
        return self.client.submit(execute_isolated, spec, url, timeout_s, work, key=key, pure=False)

    def cancel(self) -> None:
        pass  # close() cancels what is left; a run already forked on a worker ends on its own

    def close(self) -> None:
        self.client.close()


# ----------------------------------------------------------------------------- progress

def default_judge(record: dict) -> tuple[bool, str]:
    """A pass: a result without error and without a fall."""
    if record.get("error"):
        return False, record["error"]
    falls = (record.get("summary") or {}).get("falls", 0)
    return (falls == 0), ("no fall" if falls == 0 else f"{falls} falls")


@dataclasses.dataclass
class Counts:
    total: int
    done: int = 0
    passes: int = 0
    failures: int = 0  # judged not passed (errors included)
    errors: int = 0  # no result after the retry
    retries: int = 0

    def text(self) -> str:
        return (f"{self.done}/{self.total} done, {self.passes} passed, {self.failures} failed "
                f"({self.errors} errors), {self.retries} retried")


class PlainProgress:
    """One line per finished run (and per retry): for logs, pipes and CI."""

    def __init__(self, counts: Counts, stream: TextIO):
        self.counts, self.stream = counts, stream
        self.t0 = time.monotonic()
        self._done0 = counts.done

    def eta_s(self) -> float | None:
        n = self.counts.done - self._done0
        if n <= 0:
            return None
        return (time.monotonic() - self.t0) / n * (self.counts.total - self.counts.done)

    def _stamp(self) -> str:
        c, eta = self.counts, self.eta_s()
        return (f"[{c.done}/{c.total} pass {c.passes} fail {c.failures} err {c.errors} retried {c.retries}"
                f" | {(time.monotonic() - self.t0) / 60:.1f} min, ETA "
                f"{'?' if eta is None else f'{eta / 60:.1f} min'}] ")

    def message(self, text: str) -> None:
        print(text, file=self.stream, flush=True)

    def retry(self, record: dict) -> None:
        self.message(f"{self._stamp()}{record['label']}: attempt {record['attempt']} failed: "
                     f"{record['error']}; retried")

    def finished(self, record: dict, passed: bool, reason: str) -> None:
        verdict = "ERROR" if record.get("error") else ("pass" if passed else "FAIL")
        self.message(f"{self._stamp()}{record['label']}: {verdict} ({reason}), {record.get('wall_s')} s"
                     + (f", attempt {record['attempt']}" if record.get("attempt", 1) > 1 else ""))

    def refresh(self) -> None:
        pass

    def close(self) -> None:
        pass


class RichProgress(PlainProgress):
    """A live bar (done/total, passes, failures, errors, retries, elapsed, ETA) with each
    finished run printed above it."""

    def __init__(self, counts: Counts, stream: TextIO):
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        super().__init__(counts, stream)
        self.progress = Progress(
            TextColumn("[bold]runs"), BarColumn(), MofNCompleteColumn(),
            TextColumn("[green]{task.fields[passes]} pass[/] [red]{task.fields[failures]} fail[/] "
                       "[magenta]{task.fields[errors]} err[/] {task.fields[retries]} retried"),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
            console=Console(file=stream), speed_estimate_period=600.0, transient=False)
        self.task = self.progress.add_task("runs", total=counts.total, completed=counts.done,
                                           **self._fields())
        self.progress.start()

    def _fields(self) -> dict:
        c = self.counts
        return {"passes": c.passes, "failures": c.failures, "errors": c.errors, "retries": c.retries}

    def message(self, text: str) -> None:
        self.progress.console.print(text, markup=False, highlight=False)

    def _stamp(self) -> str:
        return ""

    def refresh(self) -> None:
        self.progress.update(self.task, completed=self.counts.done, **self._fields())

    def retry(self, record: dict) -> None:
        super().retry(record)
        self.refresh()

    def finished(self, record: dict, passed: bool, reason: str) -> None:
        super().finished(record, passed, reason)
        self.refresh()

    def close(self) -> None:
        self.refresh()
        self.progress.stop()


def make_progress(kind: str, counts: Counts, stream: TextIO | None = None):
    """``"auto"``: a rich bar on a terminal, plain lines otherwise; ``"rich"``, ``"plain"``,
    ``"none"`` (silent)."""
    stream = stream or sys.stderr
    if kind == "auto":
        kind = "rich" if stream.isatty() else "plain"
    if kind == "rich":
        return RichProgress(counts, stream)
    if kind == "plain":
        return PlainProgress(counts, stream)
    if kind == "none":
        return PlainProgress(counts, open(os.devnull, "w"))  # noqa: SIM115 - lives as long as the run
    raise ValueError(f"progress: {kind!r} is not auto, rich, plain or none")


# ----------------------------------------------------------------------------- the log

def read_log(path: Path) -> tuple[list[dict], list[dict]]:
    """``(sessions, attempts)`` of a campaign log, in file order. A last line cut short (the
    process was killed while writing it) is skipped with a warning; any other bad line raises."""
    sessions, attempts = [], []
    lines = Path(path).read_text().splitlines()
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
        except ValueError:
            if i == len(lines) - 1:
                log.warning("%s: the last line is cut short; ignored", path)
                continue
            raise ValueError(f"{path}:{i + 1}: not a JSON line") from None
        if "session" in obj or "session_end" in obj:
            sessions.append(obj)
        else:
            attempts.append(obj)
    return sessions, attempts


def final_records(attempts: Iterable[dict]) -> dict[str, dict]:
    """Per run key, the attempt that stands: the last one without error, else the last one."""
    out: dict[str, dict] = {}
    for a in attempts:
        prev = out.get(a["key"])
        if prev is None or a.get("error") is None or prev.get("error") is not None:
            out[a["key"]] = a
    return out


def flat_row(record: dict) -> dict:
    """A record as one flat dict, the way the tools' tables read runs: the tags, the run's
    fields, its walk keywords under ``walk`` (its ``distance_m`` is the planned course, the
    summary's the distance walked), the summary, then ``attempt``, ``wall_s``, ``host``,
    ``key`` and ``error`` (only when there is one)."""
    run = record["run"]
    row = {**run["tags"], "controller": run["controller"], "scenario": run["scenario"], "seed": run["seed"],
           "scenario_overrides": run["scenario_overrides"], "planner_overrides": run["planner_overrides"],
           "walk": run["walk"], **(record.get("summary") or {})}
    row.update(attempt=record.get("attempt"), wall_s=record.get("wall_s"), host=record.get("host"),
               key=record["key"])
    if record.get("error"):
        row["error"] = record["error"]
    return row


def comparable(summary: Mapping | None) -> dict | None:
    """A summary without :data:`LOAD_DEPENDENT_FIELDS` and :data:`LOAD_DEPENDENT_FAULTS`:
    equal for two runs of one seed over memq://, wherever and however loaded they ran."""
    if summary is None:
        return None
    out = {k: v for k, v in summary.items() if k not in LOAD_DEPENDENT_FIELDS}
    for key in ("final_faults", "faults_seen"):
        if isinstance(out.get(key), str):
            out[key] = ",".join(f for f in out[key].split(",") if f and f not in LOAD_DEPENDENT_FAULTS)
    return out


def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError) as e:
        return f"git failed: {e}"


def _utc() -> str:
    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


# ----------------------------------------------------------------------------- the campaign

@dataclasses.dataclass
class CampaignResult:
    records: list[dict]  # the standing record of each run that has one, in the order of the runs
    counts: Counts
    executor: str
    wall_s: float
    not_started: int = 0
    interrupted: bool = False

    def rows(self) -> list[dict]:
        return [flat_row(r) for r in self.records]

    def text(self) -> str:
        """The tools' last line: the counts, what was not started, the wall time, the executor."""
        return (f"{self.counts.text()}; {self.not_started} not started; wall {self.wall_s / 60:.1f} min "
                f"({self.executor})" + ("; INTERRUPTED" if self.interrupted else ""))

    @property
    def exit_code(self) -> int:
        """A tool's exit code: 130 (as for SIGINT) when interrupted, else 0."""
        return 130 if self.interrupted else 0


def run_campaign(runs: Sequence[Run], log_path: Path | None = None, *, jobs: int | None = None,
                 scheduler: str | None = None, resume: bool = False,
                 run_timeout_s: float = DEFAULT_RUN_TIMEOUT_S, judge: Judge | None = None,
                 transport: str = "memq", port_base: int = 7800, stop_after_s: float | None = None,
                 meta: Mapping | None = None, progress: str = "auto", stream: TextIO | None = None,
                 work: Callable[[Mapping, str], dict] | None = None) -> CampaignResult:
    """Run ``runs`` (see the module's docstring) and return every run's standing record.

    ``log_path``: the JSON-lines log (None: none, and no resume); rewritten unless ``resume``.
    ``jobs``: local runs at a time (default every core); ``scheduler``: a Dask scheduler's
    address instead. ``judge(record) -> (passed, reason)`` counts passes for the progress
    display only (default: no error, no fall). ``transport``: ``"memq"`` (one thread per run,
    bit-reproducible) or ``"udpm"`` (the two entry points in two threads over the network,
    local only and inside tools/netns; run i gets port ``port_base + i``). ``stop_after_s``:
    start no run after this many wall seconds. ``meta``: the tool's own entries for the
    session line. ``work``: what a run executes (default :func:`execute`; tests put fakes
    here). Ctrl-C stops the campaign: the runs in flight are killed and not logged, and the
    result says ``interrupted``.
    """
    runs = list(runs)
    keys = [r.key for r in runs]
    if len(set(keys)) != len(keys):
        dup = sorted({runs[i].label for i, k in enumerate(keys) if keys.count(k) > 1})
        raise ValueError(f"a campaign's runs must differ; repeated: {dup}")
    if transport not in ("memq", "udpm"):
        raise ValueError(f"transport {transport!r}: memq or udpm")
    if transport == "udpm" and scheduler:
        raise ValueError("udpm runs are local only (inside tools/netns); use memq on a cluster")
    judge = judge or default_judge
    standing: dict[str, dict] = {}
    attempts_so_far: dict[str, int] = {}
    if resume and log_path is not None and Path(log_path).exists():
        _, old = read_log(log_path)
        wanted = set(keys)
        old = [a for a in old if a["key"] in wanted]
        for a in old:
            attempts_so_far[a["key"]] = max(attempts_so_far.get(a["key"], 0), a.get("attempt", 1))
        standing = {k: a for k, a in final_records(old).items() if a.get("error") is None}
    to_do = [r for r in runs if r.key not in standing]
    counts = Counts(total=len(runs), done=len(standing))
    for rec in standing.values():
        passed, _ = judge(rec)
        counts.passes += passed
        counts.failures += not passed

    t0 = time.monotonic()
    executor = DaskExecutor(scheduler) if scheduler else LocalExecutor(jobs, preload=work is None)
    out = None
    if log_path is not None:
        Path(log_path).parent.mkdir(parents=True, exist_ok=True)
        out = open(log_path, "a" if resume else "w")  # noqa: SIM115 - closed in the finally below

    def write(obj: dict) -> None:
        if out is not None:
            out.write(json.dumps(obj) + "\n")
            out.flush()
            os.fsync(out.fileno())

    write({"session": {"started_utc": _utc(), "commit": _git("rev-parse", "HEAD"),
                       "git_status_short": _git("status", "--short"), "argv": sys.argv,
                       "host": socket.gethostname(), "executor": executor.name, "transport": transport,
                       "run_timeout_s": run_timeout_s, "runs": len(runs), "done_before": len(standing),
                       "to_do": len(to_do), **dict(meta or {})}})
    display = make_progress(progress, counts, stream)
    display.message(f"{len(to_do)} runs to do ({len(standing)} of {len(runs)} already done), {executor.name}")

    pending = list(to_do)  # popped from the front: in the order given
    session_first: dict[str, int] = {}  # the attempt number each run starts this invocation with
    in_flight: dict = {}
    done_q: queue.Queue = queue.Queue()
    ports = iter(range(port_base, port_base + 10 * len(runs) + 10))
    not_started, interrupted, stopping, waiting_said = 0, False, False, False

    def submit(run: Run) -> None:
        attempt = attempts_so_far.get(run.key, 0) + 1
        attempts_so_far[run.key] = attempt
        session_first.setdefault(run.key, attempt)
        url = MEMQ_URL if transport == "memq" else udpm_url(next(ports))
        fut = executor.submit(run.spec(), url, run_timeout_s, work, key=f"run-{run.key}-{attempt}")
        in_flight[fut] = (run, attempt)
        fut.add_done_callback(done_q.put)

    try:
        while pending or in_flight:
            if stop_after_s is not None and time.monotonic() - t0 > stop_after_s and not stopping:
                stopping = True
                display.message(f"stop after {stop_after_s:g} s: {len(pending)} runs not started")
            if stopping:
                not_started += len(pending)
                pending.clear()
            while pending and len(in_flight) < executor.capacity():
                submit(pending.pop(0))
            if pending and not in_flight and not waiting_said:
                waiting_said = True
                display.message("no workers yet: waiting for the cluster's first worker")
            try:
                fut = done_q.get(timeout=0.5)
            except queue.Empty:
                display.refresh()
                continue
            if fut not in in_flight:
                continue
            run, attempt = in_flight.pop(fut)
            try:
                result = fut.result()
            except Exception as e:  # noqa: BLE001 - the cluster lost it (KilledWorker, ...)
                result = {"summary": None, "error": f"{type(e).__name__}: {e}"}
            record = {"key": run.key, "label": run.label, "run": run.spec(), "attempt": attempt,
                      "summary": result.get("summary"), "error": result.get("error"),
                      "wall_s": result.get("wall_s"), "host": result.get("host"), "pid": result.get("pid"),
                      "finished_utc": _utc()}
            write(record)
            if record["error"] and attempt - session_first[run.key] + 1 < MAX_ATTEMPTS and not stopping:
                counts.retries += 1
                display.retry(record)
                pending.insert(0, run)
                continue
            standing[run.key] = record
            passed, reason = judge(record)
            counts.done += 1
            counts.passes += passed
            counts.failures += not passed
            counts.errors += bool(record["error"])
            display.finished(record, passed, reason)
    except KeyboardInterrupt:
        interrupted = True
        not_started += len(pending) + len(in_flight)
        executor.cancel()
        display.message(f"interrupted: {len(in_flight)} runs in flight killed, not logged")
    finally:
        display.close()
        executor.close()
        wall = round(time.monotonic() - t0, 1)
        write({"session_end": {"finished_utc": _utc(), "wall_s": wall, "done": counts.done,
                               "errors": counts.errors, "retries": counts.retries, "not_started": not_started,
                               "interrupted": interrupted}})
        if out is not None:
            out.close()
    records = [standing[k] for k in keys if k in standing]
    return CampaignResult(records, counts, executor.name, wall, not_started, interrupted)


# ----------------------------------------------------------------------------- tools' options

def add_arguments(p, jobs_default: int | None = None) -> None:
    """The command-line options every campaign tool shares (argparse parser ``p``)."""
    p.add_argument("--jobs", type=int, default=jobs_default,
                   help="local runs at a time (default: every core)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", default=None,
                   help="run on this dask.distributed scheduler's workers instead "
                        "(pip install -e '.[cluster]')")
    p.add_argument("--resume", action="store_true", help="keep the runs already in the log, do the rest")
    p.add_argument("--run-timeout", type=float, default=DEFAULT_RUN_TIMEOUT_S,
                   help="wall seconds before a run is killed as hung (then retried once)")
    p.add_argument("--progress", choices=("auto", "rich", "plain", "none"), default="auto",
                   help="auto: a bar on a terminal, one line per run otherwise")


def options(args) -> dict:
    """run_campaign keywords from the options of :func:`add_arguments`."""
    return {"jobs": args.jobs, "scheduler": args.scheduler, "resume": args.resume,
            "run_timeout_s": args.run_timeout, "progress": args.progress}


__all__ = ["Run", "run_campaign", "CampaignResult", "execute", "execute_isolated", "read_log",
           "final_records", "flat_row", "comparable", "LOAD_DEPENDENT_FIELDS", "add_arguments", "options",
           "LocalExecutor", "DaskExecutor", "prepare"]
