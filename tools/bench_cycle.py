"""Benchmark of the daemon's control cycle while walking: compute time, wake-up lateness, RSS.

``run() -> {"cycle": {...}, "cycle_realtime": {...}}`` (issue 7):

* ``cycle`` - lockstep: ``python -m sim_robot --clock lockstep`` (scenario flat)
  in a subprocess, :func:`lddaemon.daemon.app.run` (lockstep) in a thread of this
  process with auto-walk over a course long enough for ``WARMUP_TICKS +
  WALK_TICKS`` walking ticks. Per WALKING tick: compute time (wake-up to
  ``tick_done``, the pacer's own measurement) and lateness (state receive to
  wake-up). ``rss_growth_mib``: resident size after the last measured tick
  minus after the warm-up.
* ``cycle_realtime`` - the same in real time (sim ``--clock realtime``, the
  daemon on its RateKeeper) for ``REALTIME_WALK_S`` of walking; lateness is
  wake-up minus deadline. Reported, not gated: this machine's scheduler alone
  stalls a Python loop by several ms at p99.

The simulator runs in its own process, as on the real robot, so neither its
MuJoCo steps (GIL) nor its memory enter the daemon's numbers. The daemon is
instrumented without changing it: :class:`lddaemon.daemon.app.Daemon` and the
pacer class are subclassed for the run only, to see the mode of each tick and
record the pacer's numbers in ``tick_done``.

``compute_p50_over_cat`` / ``compute_p99_over_cat`` (lockstep, issue 16): the
tick's compute p50 / p99 over Pinocchio's ``computeAllTerms`` on the daemon's
model at its current state, timed in the same run (``CAT_CALLS`` calls right
after every ``CAT_EVERY``-th measured tick, outside its compute time;
``compute_all_terms_us`` is their median), so that the load of the machine
cancels out. Targets 40 and 80.

``compute_cpu_*``: the same ticks in the daemon thread's CPU time (``time.thread_time``
from the pacer's wake-up to ``tick_done``), without the time the thread waits for a
core: on a loaded machine the wall-clock compute is mostly that wait (reported, not
gated; the targets are on the wall-clock compute, as issue 16 words them).

Targets, checked in ``targets``: compute p99 < 20 % of the period
(``COMPUTE_P99_TARGET_MS``, 0.5 ms on the dev machine), RSS growth <= 1 MiB
over 10,000 walking ticks, and the two ratios.

    tools/netns .venv/bin/python tools/bench_cycle.py [--no-realtime]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

WARMUP_TICKS = 200  # walking ticks before the RSS baseline and the statistics
WALK_TICKS = 10_000  # walking ticks measured (lockstep)
REALTIME_WALK_S = 10.0  # [s] walking measured in real time
# A course long enough for WARMUP_TICKS + WALK_TICKS at the default v_x of
# 0.08 m/s: 7 m gave 8,800 walking ticks, so 9 m last ~110 s (~11,000 ticks).
WALK_DISTANCE_M = 9.0
REALTIME_DISTANCE_M = 2.0
COMPUTE_P99_TARGET_MS = 0.5  # issue 7: 20 % of the 10 ms period, on this machine
RSS_GROWTH_TARGET_MIB = 1.0
CAT_EVERY = 250  # measured ticks between timings of computeAllTerms (lockstep only)
CAT_CALLS = 200  # calls per timing
P50_OVER_CAT_TARGET, P99_OVER_CAT_TARGET = 40.0, 80.0  # issue 16
TIMEOUT_S = 600.0  # wall-clock limit of one run


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


class _Recorder:
    """Compute and lateness [ms] of WALKING ticks, RSS after warm-up and at the end.

    ``ticks`` samples after ``warmup`` walking ticks, preallocated; sets ``stop``
    when full.
    """

    def __init__(self, warmup: int, ticks: int, stop: threading.Event, time_cat: bool = False):
        self.warmup, self.ticks, self.stop = warmup, ticks, stop
        self.time_cat = time_cat
        self.cat_us: list[float] = []  # per-call computeAllTerms [us], one per timing
        self.compute = np.zeros(ticks)
        self.compute_cpu = np.zeros(ticks)  # the daemon thread's CPU time over the same span [ms]
        self.cpu0_ns = 0  # thread time at the pacer's wake-up
        self.lateness = np.zeros(ticks)
        self.daemon = None
        self.walking = 0  # walking ticks seen
        self.rss0 = self.rss1 = 0
        self.t0 = self.t1 = 0.0

    def tick_done(self, pacer) -> None:
        from lddaemon.daemon.supervisor import Mode

        if self.daemon is None or self.stop.is_set():
            return
        if self.daemon.supervisor.mode != Mode.WALKING:
            if self.walking:  # the walk ended (or failed) before enough ticks: give up now
                self.stop.set()
            return
        k = self.walking - self.warmup
        self.walking += 1
        if k < 0:
            return
        if k == 0:
            self.rss0, self.t0 = _rss_bytes(), time.monotonic()
        self.compute[k] = pacer.last_compute_ms
        self.compute_cpu[k] = (time.thread_time_ns() - self.cpu0_ns) / 1e6
        self.lateness[k] = pacer.timing.lateness_ms
        if self.time_cat and k % CAT_EVERY == 0:
            self.cat_us.append(_cat_us(self.daemon.model))
        if k == self.ticks - 1:
            self.rss1, self.t1 = _rss_bytes(), time.monotonic()
            self.stop.set()

    @property
    def measured(self) -> int:
        return max(0, min(self.walking - self.warmup, self.ticks))


def _cat_us(model) -> float:
    """Per-call time [us] of computeAllTerms on ``model`` (a RigidBodyModel) at its state,
    on a data of its own (the daemon's is left alone)."""
    import pinocchio as pin

    data, q, v = model.model.createData(), model.q.copy(), model.v.copy()
    t0 = time.perf_counter_ns()
    for _ in range(CAT_CALLS):
        pin.computeAllTerms(model.model, data, q, v)
    return (time.perf_counter_ns() - t0) / CAT_CALLS / 1e3


@contextmanager
def _instrumented(recorder: _Recorder):
    """Subclass Daemon and both pacers in app's namespace for one run (restored after)."""
    from lddaemon.daemon import app, rate

    saved = app.Daemon, rate.LockstepPacer, rate.RateKeeper

    class Daemon(saved[0]):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            recorder.daemon = self

    def recording(base):
        class Recording(base):
            def wait(self, *args, **kwargs):
                timing = super().wait(*args, **kwargs)
                recorder.cpu0_ns = time.thread_time_ns()
                return timing

            def tick_done(self, now_ns=None):
                was_in_tick = self._in_tick
                ms = super().tick_done(now_ns)
                if was_in_tick:
                    recorder.tick_done(self)
                return ms
        return Recording

    app.Daemon = Daemon
    rate.LockstepPacer, rate.RateKeeper = recording(saved[1]), recording(saved[2])
    try:
        yield
    finally:
        app.Daemon, rate.LockstepPacer, rate.RateKeeper = saved


def _run(clock: str, distance: float, warmup: int, ticks: int, partial_ok: bool = False) -> dict:
    """One sim subprocess + daemon run; the statistics of ``ticks`` walking ticks.

    ``partial_ok``: when the walk ends early (real time on a loaded machine: a
    stalled simulator makes the daemon go SAFE), report the ticks measured
    (``ticks`` < requested, ``complete`` False) instead of raising.
    """
    from lddaemon.core import transport
    from lddaemon.daemon import app
    from lddaemon.daemon.config import load_configs

    url = transport.DEFAULT_URL  # bench runs inside tools/netns
    stop = threading.Event()
    recorder = _Recorder(warmup, ticks, stop, time_cat=clock == "lockstep")
    cfgs = load_configs("daemon", {"behaviour.auto_walk": True,
                                       "behaviour.walk_distance_m": distance})
    with tempfile.TemporaryFile() as sim_log, _instrumented(recorder):
        sim = subprocess.Popen([sys.executable, "-m", "sim_robot", "--clock", clock, "--scenario",
                                "flat", "--url", url], cwd=ROOT, stdout=sim_log, stderr=sim_log)
        t_start = time.monotonic()
        result: dict = {}
        daemon = threading.Thread(target=lambda: result.update(rc=app.run(
            cfgs, url=url, lockstep=clock == "lockstep", stop_event=stop)))
        try:
            daemon.start()
            while daemon.is_alive() and not stop.is_set() and sim.poll() is None:
                if time.monotonic() - t_start > TIMEOUT_S:
                    break
                time.sleep(0.2)
        finally:
            stop.set()
            daemon.join(10)
            sim.terminate()  # SIGTERM: the sim's handler sets its stop flag
            sim.wait(10)
        wall_s = time.monotonic() - t_start
        n = recorder.measured
        if n < ticks:
            sim_log.seek(0)
            tail = sim_log.read().decode(errors="replace")[-2000:]
            message = (f"{clock}: only {n} of {ticks} walking ticks measured (mode "
                       f"{recorder.daemon.supervisor.mode.name if recorder.daemon else '-'}, "
                       f"{wall_s:.0f} s); sim log tail:\n{tail}")
            if not partial_ok or n < 100:
                raise RuntimeError(message)
            print(f"[bench_cycle] {message}", file=sys.stderr)
            recorder.rss1, recorder.t1 = _rss_bytes(), time.monotonic()
    c, lat, cpu = recorder.compute[:n], recorder.lateness[:n], recorder.compute_cpu[:n]
    r3 = lambda x: round(float(x), 3)  # noqa: E731
    cat = {}
    if recorder.cat_us:
        cat_ms = 1e-3 * float(np.median(recorder.cat_us))
        cat = {"compute_all_terms_us": r3(1e3 * cat_ms),
               "compute_p50_over_cat": round(float(np.percentile(c, 50)) / cat_ms, 1),
               "compute_p99_over_cat": round(float(np.percentile(c, 99)) / cat_ms, 1),
               "compute_cpu_p50_over_cat": round(float(np.percentile(cpu, 50)) / cat_ms, 1),
               "compute_cpu_p99_over_cat": round(float(np.percentile(cpu, 99)) / cat_ms, 1)}
    return {**cat,
        "mode": clock,
        "ticks": n,
        "complete": n == ticks,
        "warmup_ticks": warmup,
        "compute_p50_ms": r3(np.percentile(c, 50)),
        "compute_p99_ms": r3(np.percentile(c, 99)),
        "compute_max_ms": r3(c.max()),
        "compute_mean_ms": r3(c.mean()),
        "compute_cpu_p50_ms": r3(np.percentile(cpu, 50)),
        "compute_cpu_p99_ms": r3(np.percentile(cpu, 99)),
        "lateness_p50_ms": r3(np.percentile(lat, 50)),
        "lateness_p99_ms": r3(np.percentile(lat, 99)),
        "lateness_max_ms": r3(lat.max()),
        "rss_growth_mib": r3((recorder.rss1 - recorder.rss0) / 2**20),
        "rss_mib": round(recorder.rss1 / 2**20, 1),
        "measured_wall_s": round(recorder.t1 - recorder.t0, 1),
        "wall_s": round(wall_s, 1),
    }


def run(realtime: bool = True) -> dict:
    cycle = _run("lockstep", WALK_DISTANCE_M, WARMUP_TICKS, WALK_TICKS)
    cycle["targets"] = {
        "compute_p99_ms": COMPUTE_P99_TARGET_MS,
        "compute_p99_ok": cycle["compute_p99_ms"] < COMPUTE_P99_TARGET_MS,
        "rss_growth_mib": RSS_GROWTH_TARGET_MIB,
        "rss_growth_ok": cycle["rss_growth_mib"] <= RSS_GROWTH_TARGET_MIB,
        "compute_p50_over_cat": P50_OVER_CAT_TARGET,
        "compute_p50_over_cat_ok": cycle["compute_p50_over_cat"] <= P50_OVER_CAT_TARGET,
        "compute_p99_over_cat": P99_OVER_CAT_TARGET,
        "compute_p99_over_cat_ok": cycle["compute_p99_over_cat"] <= P99_OVER_CAT_TARGET,
    }
    out = {"cycle": cycle}
    if realtime:
        out["cycle_realtime"] = _run("realtime", REALTIME_DISTANCE_M, WARMUP_TICKS,
                                     round(REALTIME_WALK_S * 100), partial_ok=True)
    return out


if __name__ == "__main__":
    result = run(realtime="--no-realtime" not in sys.argv[1:])
    out = ROOT / "out" / "bench.json"
    out.parent.mkdir(exist_ok=True)
    merged = json.loads(out.read_text()) if out.exists() else {}
    merged.update(result)
    out.write_text(json.dumps(merged, indent=2, sort_keys=True) + "\n")
    print(json.dumps(result, indent=2, sort_keys=True))
