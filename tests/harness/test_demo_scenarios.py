"""`make demo SCENARIO=<name>` for every shipped scenario: the demo's own entry point
(:func:`lddaemon.harness.demo.main`) in lockstep over memq://, controller LG-F/ID (the
demo's default), seed 0, to the scenario's own goal. Passes when the demo exits 0: no
fall (simulator truth and the daemon's FALL latch) and the daemon reported the goal
reached, within its arrival tolerances (config/daemon.yaml: 3 cm, 5 deg); the summary it writes is
checked for the same facts, and the truth trunk against the goal with a bound of our own.

Parametrized over ``scenario_names()``: a new file in config/scenarios/ gets a test by
itself. Scenarios the robot does not cross yet are in KNOWN_FAILING, expected to fail
strictly: one that starts passing fails the suite until it is moved out of the set.
"""

import json

import pytest

from lddaemon.harness import demo
from sim_robot.scenarios import load_scenario, scenario_names

# Scenarios LG-F/ID does not yet cross to their goal, with what happened (seed 0; the
# terrain table in the README has all seeds). Move a scenario out when it passes: the
# xfail is strict.
KNOWN_FAILING: dict[str, str] = {
    "barrier": "blocked after 0.30 m: no foothold for FL on or over the 8 cm barrier within reach",
    "gap": "blocked after 0.27 m: no foothold for FR beyond the 10 cm gap within reach",
    "gap_15cm": "blocked after 0.23 m: no foothold for FL beyond the 15 cm gap within reach",
}

# [m] truth trunk (x, y) against the goal at the end. The daemon judges arrival from its
# estimate within its own tolerance (3 cm); this bound only catches an estimate that
# is far off the truth while the daemon says "reached": the VICON-based estimate is good
# to about a centimetre, the flat-ground goal walks end 0-19 mm off (docs/results.md,
# "Walking where it is sent").
TRUTH_GOAL_BOUND_M = 0.05


def _cases():
    for name in scenario_names():
        marks = [pytest.mark.slow]
        if name in KNOWN_FAILING:
            marks.append(pytest.mark.xfail(strict=True, reason=KNOWN_FAILING[name]))
        yield pytest.param(name, marks=marks, id=name)


@pytest.mark.parametrize("scenario", list(_cases()))
def test_demo_reaches_the_scenario_goal(scenario, tmp_path):
    rc = demo.main(["--memq", "--scenario", scenario, "--controller", "LG-F/ID", "--seed", "0",
                    "--out", str(tmp_path)])
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["goal"][:2] == pytest.approx(load_scenario(scenario).goal_pose[:2], abs=1e-4)
    assert s["falls"] == 0, f"fell: final mode {s['final_mode']}, faults {s['final_faults']!r}"
    assert s["reached"], (f"goal not reached: walk ended {s['walk_ended']}, reason {s['walk_reason']!r}, "
                          f"trunk at x = {s['final_trunk_x_m']} after {s['sim_time_s']} s")
    assert s["final_position_error_m"] <= TRUTH_GOAL_BOUND_M
    assert rc == 0 and s["success"]
