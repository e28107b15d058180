"""lddaemon.harness.campaign: keys, the log, resume, crashes and hangs retried once, the progress
lines, and the same tiny campaign of real lockstep runs on the local executor and on a Dask
LocalCluster on loopback giving the same results.

The fake runs (``_fake``) are forked like real ones, so crashes, exits and hangs are real
processes dying and being killed; they take well under a second each.
"""

from __future__ import annotations

import faulthandler
import io
import json
import os
import signal
import time

import pytest

from lddaemon.harness import campaign

# [s] a fake hang sleeps this long; the campaign's timeout in these tests is far shorter.
HANG_S = 60.0
SLOW_S = 3.0
FAKE_TIMEOUT_S = 3.0  # generous: a forked child can wait a second for a core here


def _fake(spec, url):
    """A stand-in for one run, chosen by ``tags["mode"]``."""
    mode = spec["tags"].get("mode", "ok")
    if mode == "segv":
        faulthandler.disable()  # pytest's would print the child's stack: noise here
        os.kill(os.getpid(), signal.SIGSEGV)
    if mode == "hang":
        time.sleep(HANG_S)
    if mode == "slow":
        time.sleep(SLOW_S)
    if mode == "raise":
        raise RuntimeError("boom")
    if mode == "exit":
        os._exit(3)
    if mode == "flaky":  # fails on its first attempt only: the marker file says it ran once
        marker = spec["tags"]["marker"]
        if not os.path.exists(marker):
            open(marker, "w").close()
            os._exit(4)
    return {"summary": {"falls": spec["seed"] % 2, "final_trunk_x_m": 1.0, "url": url}, "error": None}


def fake_runs(modes, **tags):
    return [campaign.Run("HG-PD", "flat", seed=i, tags={"mode": m, **tags}) for i, m in enumerate(modes)]


def test_a_runs_key_is_its_content():
    a = campaign.Run("HG-PD", "box_3cm", 3, {"features.obstacle.height": 0.04}, walk={"distance_m": 0.8},
                     tags={"height_cm": 4.0})
    same = campaign.Run("HG-PD", "box_3cm", 3, {"features.obstacle.height": 0.04}, {},
                        walk={"distance_m": 0.8}, tags={"height_cm": 4.0})
    assert a.key == same.key and len(a.key) == 16
    assert campaign.Run.from_spec(a.spec()).key == a.key  # what the log holds gives the run back
    for other in (campaign.Run("HG-PD", "box_3cm", 4, {"features.obstacle.height": 0.04},
                               walk={"distance_m": 0.8}, tags={"height_cm": 4.0}),
                  campaign.Run("HG-PD", "box_3cm", 3, {"features.obstacle.height": 0.05},
                               walk={"distance_m": 0.8}, tags={"height_cm": 4.0}),
                  campaign.Run("HG-PD", "box_3cm", 3, {"features.obstacle.height": 0.04},
                               walk={"distance_m": 0.9}, tags={"height_cm": 4.0})):
        assert other.key != a.key
    kw = campaign.Run("LG-F/ID", "gap", 1, walk={"goal": (0.75, 0.0, 0.0)}).kwargs()
    assert kw["url"] == "memq://" and kw["goal"] == [0.75, 0.0, 0.0] and kw["scenario_overrides"] is None


def test_a_run_with_a_keyword_the_walk_does_not_take_fails_at_once():
    with pytest.raises(ValueError, match="distance"):
        campaign.Run("HG-PD", walk={"distance": 0.8})
    with pytest.raises(TypeError):
        campaign.Run("HG-PD", tags={"h": object()})  # not JSON data: it could not reach a worker
    with pytest.raises(ValueError, match="must differ"):
        campaign.run_campaign([campaign.Run("HG-PD"), campaign.Run("HG-PD")], progress="none")


def test_every_attempt_is_logged_failures_are_retried_once_and_resume_skips_finished_runs(tmp_path):
    path = tmp_path / "c.jsonl"
    modes = ["ok", "ok", "segv", "hang", "raise", "exit", "flaky"]
    runs = fake_runs(modes, marker=str(tmp_path / "flaky"))
    t0 = time.monotonic()
    res = campaign.run_campaign(runs, path, jobs=2, run_timeout_s=FAKE_TIMEOUT_S, work=_fake, progress="none")
    assert time.monotonic() - t0 < HANG_S / 2  # the hang was killed, twice, not waited for
    sessions, attempts = campaign.read_log(path)
    assert [list(s) for s in sessions] == [["session"], ["session_end"]]
    assert sessions[0]["session"]["runs"] == 7 and sessions[0]["session"]["commit"]
    by_seed, by_mode = {}, {}
    for a in attempts:
        by_seed.setdefault(a["run"]["seed"], []).append(a)
        by_mode.setdefault(a["run"]["tags"]["mode"], []).append(a)
    # Good runs once; each failure twice (the retry), with the reason; flaky passes on its retry.
    assert [len(by_seed[i]) for i in range(len(modes))] == [1, 1, 2, 2, 2, 2, 2]
    assert [a["error"] for a in by_mode["segv"]] == ["crashed: killed by signal 11 (SIGSEGV)"] * 2
    assert all(a["error"] == f"timed out after {FAKE_TIMEOUT_S:g} s (killed)" for a in by_mode["hang"])
    assert all(a["error"] == "RuntimeError: boom" for a in by_mode["raise"])
    assert all(a["error"] == "exited with code 3 without a result" for a in by_mode["exit"])
    assert [a["attempt"] for a in by_mode["flaky"]] == [1, 2]
    assert by_mode["flaky"][0]["error"] and by_mode["flaky"][1]["error"] is None
    assert all(a["summary"]["url"] == "memq://" for a in by_mode["ok"])
    # The result: one standing record per run, in the runs' order; the counts say what happened.
    assert [r["key"] for r in res.records] == [r.key for r in runs]
    c = res.counts
    # Seeds 0 and 6 (flaky, on its retry) pass; 1 "fell"; the other four are errors.
    assert (c.done, c.passes, c.errors, c.retries) == (7, 2, 4, 5)
    assert sessions[1]["session_end"]["errors"] == 4 and not res.interrupted

    # Resume (without the hang, to save its time): the three runs with a result are not run
    # again; the three errors are, twice each, their attempts counting on.
    again = [r for r in runs if r.tags["mode"] != "hang"]
    res2 = campaign.run_campaign(again, path, jobs=2, run_timeout_s=FAKE_TIMEOUT_S, work=_fake,
                                 resume=True, progress="none")
    _, attempts2 = campaign.read_log(path)
    new = attempts2[len(attempts):]
    assert sorted({a["run"]["tags"]["mode"] for a in new}) == ["exit", "raise", "segv"]
    assert len(new) == 6 and {a["attempt"] for a in new} == {3, 4}
    assert res2.counts.done == 6 and res2.counts.passes == 2
    # A third time with nothing failing: nothing to do.
    ok = [r for r in runs if r.tags["mode"] in ("ok", "flaky")]
    res3 = campaign.run_campaign(ok, path, work=_fake, resume=True, progress="none")
    assert len(campaign.read_log(path)[1]) == len(attempts2) and res3.counts.done == 3
    # Without resume the log starts anew.
    campaign.run_campaign(ok[:1], path, work=_fake, progress="none")
    assert len(campaign.read_log(path)[1]) == 1


def test_a_short_run_is_not_held_up_by_a_long_one_beside_it():
    # Each run's pipe must reach only its own child: a write end inherited by the other
    # run's fork would hold the short run's end-of-file until the long one exits.
    res = campaign.run_campaign(fake_runs(["slow", "ok", "ok", "ok"]), jobs=2, work=_fake, progress="none",
                                run_timeout_s=2 * SLOW_S)
    walls = {r["run"]["seed"]: r["wall_s"] for r in res.records}
    assert walls[0] >= SLOW_S and max(walls[1], walls[2], walls[3]) < SLOW_S / 2, walls


def test_stop_after_starts_no_new_run_and_says_so(tmp_path):
    path = tmp_path / "c.jsonl"
    res = campaign.run_campaign(fake_runs(["slow", "ok", "ok"]), path, jobs=1, work=_fake, progress="none",
                                stop_after_s=SLOW_S / 4)
    assert [r["run"]["seed"] for r in res.records] == [0] and res.not_started == 2
    sessions, _ = campaign.read_log(path)
    assert sessions[-1]["session_end"]["not_started"] == 2


def test_a_log_cut_short_in_its_last_line_still_reads(tmp_path):
    path = tmp_path / "c.jsonl"
    campaign.run_campaign(fake_runs(["ok", "ok"]), path, work=_fake, progress="none")
    text = path.read_text()
    path.write_text(text + '{"key": "abc", "run": {"contr')
    _, attempts = campaign.read_log(path)
    assert len(attempts) == 2
    path.write_text('{"key": \n' + text)
    with pytest.raises(ValueError, match=":1:"):
        campaign.read_log(path)


def test_plain_progress_lines_say_done_total_passes_failures_retries_and_eta():
    out = io.StringIO()  # not a terminal: "auto" prints lines, no bar
    campaign.run_campaign(fake_runs(["ok", "ok", "raise"]), jobs=1, work=_fake, progress="auto", stream=out)
    lines = out.getvalue().splitlines()
    assert lines[0] == "3 runs to do (0 of 3 already done), local: 1 processes on " + os.uname().nodename
    assert lines[1].startswith("[1/3 pass 1 fail 0 err 0 retried 0 | ") and "ETA" in lines[1]
    assert lines[1].endswith("HG-PD flat seed 0 mode=ok: pass (no fall), " + lines[1].rsplit(", ", 1)[1])
    assert "seed 1 mode=ok: FAIL (1 falls)" in lines[2]
    assert "attempt 1 failed: RuntimeError: boom; retried" in lines[3] and "retried 1 |" in lines[3]
    assert lines[4].startswith("[3/3 pass 1 fail 2 err 1 retried 1 | ")
    assert "ERROR (RuntimeError: boom)" in lines[4] and lines[4].endswith("attempt 2")


def test_the_rich_bar_renders_counts():
    out = io.StringIO()
    campaign.run_campaign(fake_runs(["ok", "ok"]), jobs=1, work=_fake, progress="rich", stream=out)
    text = out.getvalue()
    assert "2/2" in text and "1 pass" in text and "1 fail" in text and "0 retried" in text


def test_comparable_drops_only_what_the_load_changes():
    s = {"falls": 0, "cycle_compute_p99_ms": 3.1, "deadline_misses": 7, "final_faults": "DEADLINE,FRICTION"}
    assert campaign.comparable(s) == {"falls": 0, "final_faults": "FRICTION"}


def test_flat_rows_carry_the_tags_the_walk_and_the_summary():
    rec = {"key": "k", "run": campaign.Run("HG-PD", "box_3cm", 2, walk={"distance_m": 0.8},
                                           tags={"height_cm": 3.0}).spec(),
           "attempt": 1, "summary": {"falls": 0}, "error": None, "wall_s": 1.0, "host": "h"}
    row = campaign.flat_row(rec)
    assert row["height_cm"] == 3.0 and row["walk"] == {"distance_m": 0.8}
    assert row["falls"] == 0 and row["seed"] == 2
    assert "error" not in row
    assert campaign.flat_row(dict(rec, summary=None, error="boom"))["error"] == "boom"


# ----------------------------------------------------------------------------- real runs

# Tiny real runs: the start of the stand-up only (1.5 s of simulated time, a few wall seconds each).
TINY_SIM_S = 1.5


def tiny_runs():
    return [campaign.Run(c, "flat", seed=s, walk={"distance_m": 0.2, "max_sim_s": TINY_SIM_S})
            for c, s in (("HG-PD", 0), ("LG-F/ID", 1))]


@pytest.mark.slow
def test_a_dask_cluster_gives_the_local_executors_results(tmp_path):
    distributed = pytest.importorskip("distributed", reason="the cluster extra: pip install -e '.[cluster]'")
    runs = tiny_runs()
    local = campaign.run_campaign(runs, tmp_path / "local.jsonl", jobs=2, progress="none")
    assert local.counts.errors == 0, [r["error"] for r in local.records]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, silence_logs=40) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        remote = campaign.run_campaign(runs, tmp_path / "dask.jsonl", scheduler=cluster.scheduler_address,
                                       progress="none")
    assert remote.executor.startswith("dask: tcp://127.0.0.1:") and remote.counts.errors == 0
    assert {r["pid"] for r in remote.records}.isdisjoint({r["pid"] for r in local.records})
    for a, b in zip(local.records, remote.records, strict=True):
        assert a["key"] == b["key"]
        assert a["summary"]["sim_time_s"] == pytest.approx(TINY_SIM_S)
        assert campaign.comparable(a["summary"]) == campaign.comparable(b["summary"]), a["label"]
    # Different seeds and controllers did give different runs (the comparison is not vacuous).
    s = [json.dumps(campaign.comparable(r["summary"]), sort_keys=True) for r in local.records]
    assert len(set(s)) == len(s)
