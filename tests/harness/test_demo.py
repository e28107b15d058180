"""The demo's operator-facing behaviour (issue 18): where it writes (``--out``, a new
time-stamped directory by default with ``out/demo/latest``; a reused one holds only the
new run's outputs), what it says while it runs (a line per mode change, the distance
while walking), what ``--memq`` says and where its daemon's and simulator's logs go, and
that a run that cannot open LCM says so in one line and writes nothing.

One short lockstep run over memq:// on flat ground (to 0.3 m ahead) serves the checks
of the run itself; the output-directory, progress-line and log rules are checked
without a run.
"""

from __future__ import annotations

import json
import logging
import re
import subprocess
import sys
from types import SimpleNamespace

import ldlcm
import pytest

from lddaemon.core.robot import REPO_ROOT
from lddaemon.harness import demo

NO_ROUTE = "no multicast route in this network namespace"


@pytest.fixture
def demo_root(tmp_path, monkeypatch):
    root = tmp_path / "out" / "demo"
    monkeypatch.setattr(demo, "DEMO_ROOT", root)
    return root


def test_default_out_is_a_new_directory_per_run_and_latest_points_at_it(demo_root, capsys):
    first = demo.out_dir(None)
    second = demo.out_dir(None)
    assert first != second and first.parent == second.parent == demo_root
    assert re.fullmatch(r"\d{8}-\d{6}(-\d+)?", first.name)
    assert (demo_root / "latest").resolve() == second.resolve()
    assert capsys.readouterr().out == ""  # nothing was overwritten: nothing to say


def test_an_explicit_out_that_holds_a_run_is_emptied_of_it_saying_so(tmp_path, capsys):
    out = tmp_path / "new"
    assert demo.out_dir(out) == out
    assert capsys.readouterr().out == ""
    for name in ("summary.json", "demo.rrd", "daemon.log", "notes.txt"):  # the last: not ours
        (out / name).write_text("{}")
    demo.out_dir(out)
    assert capsys.readouterr().out == \
        f"demo: replacing the previous run's demo.rrd, summary.json, daemon.log in {out}\n"
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_no_multicast_route_is_one_line_and_writes_nothing(tmp_path, no_route_namespace):
    """The situation of issue 18: loopback up, no route for 224.0.0.0/4 (not tools/netns)."""
    out = tmp_path / "run"
    r = subprocess.run([*no_route_namespace, "sh", "-c", 'ip link set lo up && exec "$@"', "sh",
                        sys.executable, "-m", "lddaemon.harness.demo", "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert (r.returncode, r.stdout) == (1, ""), r.stdout + r.stderr
    (line,) = r.stderr.splitlines()
    assert line.startswith("demo: cannot open LCM at ") and NO_ROUTE in line and "tools/netns" in line
    assert not out.exists()


def test_progress_line_names_its_figures_as_the_summary_does():
    """The truth trunk's x travelled, the summary's distance_m (not the daemon's path length,
    daemon_status_t.distance, longer by the sway), and the daemon's estimated distance to go."""
    status = ldlcm.daemon_status_t()
    status.mode, status.mode_name = ldlcm.daemon_status_t.WALKING, "WALKING"
    status.distance, status.goal_distance = 3.16, 0.02
    monitor = SimpleNamespace(status=status, t=0.0, distance=2.36)
    lines = []
    progress = demo.Progress(monitor, SimpleNamespace(write=lines.append, flush=lambda: None))
    progress.poll()  # the mode change
    monitor.t = demo.PROGRESS_S
    progress.poll()
    said = "".join(lines).splitlines()[-1]
    assert said.endswith("walking: 2.36 m travelled in x (distance_m), 0.02 m from the goal "
                         "(daemon's estimate)"), said


def test_memq_logs_of_the_daemon_and_the_simulator_go_to_their_files(tmp_path, capsys, monkeypatch):
    """--memq runs both in this process: their records go to daemon.log and sim.log, one line
    each as their processes write them; the demo's own still print on stderr (logging's last
    resort: here no handler on the root logger, as in `python -m lddaemon.harness.demo`)."""
    root = logging.getLogger()
    monkeypatch.setattr(root, "handlers", [])
    with demo.process_logs(tmp_path):
        logging.getLogger("lddaemon").warning("fault started: DEADLINE")
        logging.getLogger("lddaemon.daemon.realtime").info("scheduler: SCHED_OTHER")
        logging.getLogger("sim_robot").info("scenario flat")
        logging.getLogger("lddaemon.telemetry.recorder").warning("the demo's own")
        logging.getLogger("lddaemon.telemetry.recorder").info("not shown, as before")
    assert capsys.readouterr().err == "the demo's own\n"
    daemon_log = (tmp_path / "daemon.log").read_text().splitlines()
    assert [ln.split(" ", 1)[1] for ln in daemon_log] == [
        "WARNING lddaemon: fault started: DEADLINE", "INFO lddaemon.daemon.realtime: scheduler: SCHED_OTHER"]
    assert (tmp_path / "sim.log").read_text().split(" ", 1)[1] == "INFO sim_robot: scenario flat\n"
    assert root.handlers == [] and logging.getLogger("lddaemon").level == logging.NOTSET


@pytest.mark.slow
def test_memq_run_reports_progress_and_writes_to_out(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(demo, "PROGRESS_S", 1.0)  # a short walk still gets distance lines
    out = tmp_path / "run"
    out.mkdir()
    for name in demo.OUTPUTS:  # a previous run's
        (out / name).write_text("previous run\n")
    rc = demo.main(["--memq", "--scenario", "flat", "--goal", "0.3", "0", "0", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "unavailable" not in text  # --memq was chosen, not a fallback
    assert "demo: --memq: simulator and daemon in this one process over memq://" in text
    lines = [ln for ln in text.splitlines() if ln.startswith("demo: t =")]
    said = [ln.split("s  ", 1)[1] for ln in lines]
    assert said[:4] == ["waiting for the robot", "standing up", "balancing", "walking"], said
    walked = [re.search(r"walking: ([\d.]+) m travelled in x \(distance_m\), ([\d.]+) m from the goal",
                        s) for s in said]
    walked = [(float(m[1]), float(m[2])) for m in walked if m]
    assert len(walked) >= 2 and walked[-1][0] > walked[0][0] > 0.0  # distance grows
    assert walked[-1][1] < walked[0][1] < 0.31  # and the distance to go shrinks
    assert said[-1] == "balancing"  # the walk ended
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] and (out / "demo.rrd").stat().st_size > 0
    assert walked[-1][0] <= summary["distance_m"] + 1e-9  # the same figure, so far
    assert sorted(p.name for p in out.iterdir()) == sorted(demo.OUTPUTS)
    # This run's logs (the simulator logs nothing in lockstep), as the processes write them.
    assert "previous run" not in (out / "sim.log").read_text()
    daemon_log = (out / "daemon.log").read_text()
    assert "previous run" not in daemon_log and " INFO lddaemon: mode WAITING -> STANDING_UP" in daemon_log
    assert "STANDING_UP" not in text  # not among the progress lines


def test_make_demo_out_passes_the_directory():
    """`make demo OUT=DIR` (README) reaches the demo as --out DIR (dry run: nothing runs)."""
    r = subprocess.run(["make", "-n", "-C", str(REPO_ROOT), "demo", "OUT=out/mine", "SCENARIO=flat"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "lddaemon.harness.demo --scenario flat --out out/mine" in r.stdout
