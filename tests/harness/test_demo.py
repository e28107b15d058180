"""The demo's operator-facing behaviour (issue 18): where it writes (``--out``, a new
time-stamped directory by default with ``out/demo/latest``), what it says while it runs
(a line per mode change, the distance while walking) and what ``--memq`` says.

One short lockstep run over memq:// on flat ground (to 0.3 m ahead) serves the checks
of the run itself; the output-directory rules are checked without a run.
"""

from __future__ import annotations

import json
import re
import subprocess

import pytest

from lddaemon.core.robot import REPO_ROOT
from lddaemon.harness import demo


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


def test_an_explicit_out_that_holds_a_run_says_what_it_overwrites(tmp_path, capsys):
    assert demo.out_dir(tmp_path / "new") == tmp_path / "new"
    assert capsys.readouterr().out == ""
    (tmp_path / "new" / "summary.json").write_text("{}")
    (tmp_path / "new" / "demo.rrd").write_text("")
    demo.out_dir(tmp_path / "new")
    assert capsys.readouterr().out == f"demo: overwriting demo.rrd, summary.json in {tmp_path / 'new'}\n"


@pytest.mark.slow
def test_memq_run_reports_progress_and_writes_to_out(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(demo, "PROGRESS_S", 1.0)  # a short walk still gets distance lines
    out = tmp_path / "run"
    rc = demo.main(["--memq", "--scenario", "flat", "--goal", "0.3", "0", "0", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "unavailable" not in text  # --memq was chosen, not a fallback
    assert "demo: --memq: simulator and daemon in this one process over memq://" in text
    lines = [ln for ln in text.splitlines() if ln.startswith("demo: t =")]
    said = [ln.split("s  ", 1)[1] for ln in lines]
    assert said[:4] == ["waiting for the robot", "standing up", "balancing", "walking"], said
    walked = [re.search(r"walking: ([\d.]+) m walked, ([\d.]+) m to go", s) for s in said]
    walked = [(float(m[1]), float(m[2])) for m in walked if m]
    assert len(walked) >= 2 and walked[-1][0] > walked[0][0] > 0.0  # distance grows
    assert walked[-1][1] < walked[0][1] < 0.31  # and the distance to go shrinks
    assert said[-1] == "balancing"  # the walk ended
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] and (out / "demo.rrd").stat().st_size > 0


def test_make_demo_out_passes_the_directory():
    """`make demo OUT=DIR` (README) reaches the demo as --out DIR (dry run: nothing runs)."""
    r = subprocess.run(["make", "-n", "-C", str(REPO_ROOT), "demo", "OUT=out/mine", "SCENARIO=flat"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "lddaemon.harness.demo --scenario flat --out out/mine" in r.stdout
