"""The dashboards as layout: tab choice, per-leg tabs, and the documented entity table.

Whether the recorder writes every path a view refers to is tested on a real
recording in tests/telemetry/test_recorder.py.
"""

from __future__ import annotations

import re

import pytest
import rerun.blueprint as rrb

from lddaemon.core.robot import LEGS, REPO_ROOT
from lddaemon.telemetry import dashboards as dash

DOC = REPO_ROOT / "docs" / "telemetry.md"
PLACEHOLDERS = {"<LEG>": "|".join(LEGS), "<JOINT>": "HIP_RX|HIP_RY|KNEE_RY", "<AXIS>": "x|y|z",
                "<CHANNEL>": "[A-Z_]+"}


def views(item) -> list[rrb.View]:
    """Every view below a container (depth first)."""
    if isinstance(item, rrb.View):
        return [item]
    return [v for child in item.contents for v in views(child)]


def view_paths(view: rrb.View) -> list[str]:
    """Entity paths a view includes: its query lines with $origin resolved (a trailing /** kept)."""
    origin = str(view.origin).strip("/")
    lines = [view.contents] if isinstance(view.contents, str) else list(view.contents)
    return [line.lstrip("+ ").replace("$origin", origin).strip("/") for line in lines
            if not line.startswith("-")]


@pytest.mark.parametrize("name", dash.DASHBOARDS)
def test_the_chosen_dashboard_is_the_active_tab(name):
    tabs = dash.blueprint(name).root_container
    assert [tab.name for tab in tabs.contents] == ["Overview", "Legs", "Timing"]
    assert tabs.active_tab == dash.DASHBOARDS.index(name)


def test_an_unknown_dashboard_is_refused_by_name():
    with pytest.raises(ValueError, match="'gait'.*overview, legs, timing"):
        dash.blueprint("gait")


def test_each_leg_tab_shows_only_its_own_leg_and_all_of_it():
    legs = dash.legs()
    assert [tab.name for tab in legs.contents] == list(LEGS)
    for leg, tab in enumerate(legs.contents):
        paths = {p for v in views(tab) for p in view_paths(v)}
        expected = {dash.joint_path(leg, j, s) for j in range(3) for s in (*dash.JOINT_SIGNALS,
                                                                           *dash.JOINT_FLAG_MARKS)}
        expected |= {dash.foot_path(leg, s, a) for a in range(3) for s in dash.FOOT_SIGNALS}
        assert paths == expected, LEGS[leg]


def _documented_patterns() -> list[re.Pattern]:
    """The first column of the entity table in docs/telemetry.md, as regular expressions."""
    patterns = []
    section = DOC.read_text().partition("## Entity paths")[2]
    for row in re.findall(r"^\| `([^`]+)` \|", section, flags=re.MULTILINE):
        pattern = re.escape(row)
        for placeholder, alternatives in PLACEHOLDERS.items():
            pattern = pattern.replace(re.escape(placeholder), f"({alternatives})")
        pattern = re.sub(r"\\\{(.+?)\\\}", lambda m: "(" + m.group(1).replace(",", "|") + ")", pattern)
        patterns.append(re.compile(pattern))
    assert len(patterns) > 20, "entity table not found in docs/telemetry.md"
    return patterns


def test_the_docs_table_names_every_path_the_dashboards_show():
    patterns = _documented_patterns()
    shown = {p for v in views(dash.blueprint().root_container) for p in view_paths(v)}
    for path in shown:
        if path.endswith("/**"):  # a subtree: some documented row lies below it
            root = re.escape(path.removesuffix("/**")) + "/"
            found = any(p.pattern.startswith(root) for p in patterns)
        else:
            found = any(p.fullmatch(path) for p in patterns)
        assert found, f"{path} is on a dashboard but not in the entity table of docs/telemetry.md"
