"""tools/fault_campaign.py: verdicts come from measurements, and docs/faults.md shows the committed run.

* docs/faults.md's two generated tables equal what the tool renders from the committed
  docs/fault_campaign.json (regenerate: ``tools/fault_campaign.py --update-doc JSON``);
* every committed row's stored "detected" and verdict equal what the judges derive from its
  measurements now;
* no case function sets a verdict or "detected" itself (only ``judge`` does);
* the judges follow the measurements: the same row with other measurements gets another
  verdict (UNDERVOLTAGE shown or not, the walk ended or not, a fall).
"""

from __future__ import annotations

import ast
import copy
import json

import pytest

from lddaemon.core import robot

from .tool_module import load_tool

fc = load_tool("fault_campaign")


@pytest.fixture(scope="module")
def committed():
    return fc.load_results(fc.DOC_JSON)


def test_the_doc_tables_are_rendered_from_the_committed_json(committed):
    tables = fc.doc_tables(fc.DOC.read_text())
    assert tables["rows"] == fc.markdown(committed), \
        "docs/faults.md is stale: tools/fault_campaign.py --update-doc docs/fault_campaign.json"
    assert tables["malformed"] == fc.markdown_malformed(committed)


def test_stored_verdicts_are_the_judged_ones():
    stored = json.loads(fc.DOC_JSON.read_text())["results"]
    assert stored, "no rows"
    for row in stored:
        r = fc.judge(fc.Result(**copy.deepcopy(row)))
        assert (r.detected, r.verdict) == (row["detected"], row["verdict"]), row["id"]
        assert r.kind in fc.JUDGES


def test_no_case_sets_a_verdict_or_detected_itself():
    tree = ast.parse((robot.REPO_ROOT / "tools" / "fault_campaign.py").read_text())
    offenders = []
    for fn in ast.walk(tree):
        if not isinstance(fn, ast.FunctionDef) or fn.name == "judge":
            continue
        for node in ast.walk(fn):
            targets = node.targets if isinstance(node, ast.Assign) else (
                [node.target] if isinstance(node, ast.AnnAssign | ast.AugAssign) else [])
            for t in targets:
                for el in (t.elts if isinstance(t, ast.Tuple) else [t]):
                    if isinstance(el, ast.Attribute) and el.attr in ("verdict", "detected"):
                        offenders.append(f"{fn.name}:{node.lineno}")
        for node in ast.walk(fn):
            if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "Result":
                if any(k.arg in ("verdict", "detected") for k in node.keywords):
                    offenders.append(f"{fn.name}:{node.lineno} Result(verdict=...)")
    assert offenders == []


def _undervoltage(**measured) -> fc.Result:
    base = {"undervoltage_reported": True, "daemon_showed_undervoltage": True, "walk_ended": True,
            "went_limp": True}
    return fc.Result("8a", "undervoltage", "walking", "udpm", "-", fell=False, daemon_survived=True,
                     kind="undervoltage", measured={**base, **measured})


@pytest.mark.parametrize("measured, fell, verdict", [
    ({}, False, "ok"),
    ({"walk_ended": False}, False, "GAP"),
    ({"went_limp": False}, False, "GAP"),
    ({"daemon_showed_undervoltage": False, "walk_ended": False}, False, "GAP"),
    ({}, True, "BUG"),
    ({"undervoltage_reported": False}, False, "ERROR"),
])
def test_the_undervoltage_verdict_follows_the_measurements(measured, fell, verdict):
    r = _undervoltage(**measured)
    r.fell = fell
    assert fc.judge(r).verdict == verdict


@pytest.mark.parametrize("measured, verdict", [
    ({"noticed_by": {"first daemon": "FOREIGN_COMMAND"}, "robot_obeyed_second": False}, "ok"),
    ({"noticed_by": {"first daemon": "FOREIGN_COMMAND"}, "robot_obeyed_second": True}, "BUG"),
    ({"noticed_by": {}, "robot_obeyed_second": False}, "GAP"),
    ({"noticed_by": {"second daemon": "FOREIGN_COMMAND"}}, "ok"),  # a row from before the measure
])
def test_the_second_daemon_verdict_needs_the_robot_to_refuse_it(measured, verdict):
    r = fc.Result("6b", "second daemon", "standing", "udpm", "-", fell=False, daemon_survived=True,
                  recovered=True, kind="second_daemon", measured=measured)
    assert fc.judge(r).verdict == verdict


def _link(loss: float, **measured) -> fc.Result:
    heavy = loss >= fc.MUST_NOTICE_LOSS
    base = {"loss": loss, "link_flagged": heavy, "still_walking": not heavy, "walking_again": True,
            "fall_latched": False}
    return fc.Result("2f", "command link", "walking", "udpm+relay", "-", fell=False, daemon_survived=True,
                     recovered=True, kind="link_random", measured={**base, **measured})


@pytest.mark.parametrize("loss, measured, fell, verdict", [
    (fc.MUST_NOTICE_LOSS, {}, False, "ok"),
    (fc.MUST_NOTICE_LOSS, {}, True, "BUG"),
    (fc.MUST_NOTICE_LOSS, {"link_flagged": False}, False, "GAP"),
    (fc.MUST_NOTICE_LOSS, {"still_walking": True}, False, "BUG"),
    (fc.MUST_NOTICE_LOSS, {"walking_again": False}, False, "BUG"),
    (fc.WALK_ON_LOSS, {}, False, "ok"),
    (fc.WALK_ON_LOSS, {"still_walking": False, "link_flagged": True}, False, "ok"),  # stopped safely first
    (fc.WALK_ON_LOSS, {"still_walking": False}, False, "BUG"),
    (fc.WALK_ON_LOSS, {}, True, "BUG"),
    (fc.WALK_ON_LOSS, {"fall_latched": True}, False, "BUG"),  # the daemon's FALL, truth or not
    (fc.MUST_NOTICE_LOSS, {"fall_latched": True}, False, "BUG"),
])
def test_the_link_verdict_follows_the_measurements(loss, measured, fell, verdict):
    r = _link(loss, **measured)
    r.fell = fell
    assert fc.judge(r).verdict == verdict


def test_the_table_follows_the_measurements_not_the_stored_verdict(committed):
    row = copy.deepcopy(next(r for r in committed if r.kind == "command_refused"))
    row.measured["flags_seen"] = []
    row.measured["daemon_statuses_with_refused"] = 0
    row.verdict = "ok"  # a stale stored verdict is ignored by the renderer
    line = fc.markdown([row]).splitlines()[-1]
    assert line.startswith(f"| {row.id} |") and "| no: " in line and line.endswith("**GAP** |")


def test_merge_replaces_rows_by_id(committed):
    new = copy.deepcopy(committed[0])
    new.notes = "re-run"
    merged = fc.merge_results(committed, [new])
    assert [r.id for r in merged] == [r.id for r in committed] and merged[0].notes == "re-run"


def test_merge_puts_a_new_row_after_the_rows_before_it(committed):
    new = copy.deepcopy(next(r for r in committed if r.id == "3b"))
    new.id = "3z"
    ids = [r.id for r in fc.merge_results(committed, [new])]
    assert ids[ids.index("3z") - 1].startswith("3") and ids[ids.index("3z") + 1] == "4a"
    assert fc._id_key("10a") > fc._id_key("9k") > fc._id_key("9j")
