"""End-to-end: LittleDog walks in sim_robot under lddaemon, over LCM, in lockstep.

Both real entry points run (``sim_robot.main.run`` and
``lddaemon.daemon.app.run``) in threads talking udpm inside the private network
namespace; lockstep makes each run deterministic for its seed and faster than
real time. Metrics come from the simulator's truth channel
(:class:`lddaemon.harness.experiment.WalkMonitor`). The numbers are printed so that
`pytest -s` shows what the README reports.
"""

from __future__ import annotations

import json

import pytest

from lddaemon.harness.experiment import run_lockstep_walk

# The bars (README "Measured", docs/results.md). The planned course is a little longer
# than the bar because the trunk ends the plan centred on its final stance.
FLAT_BAR_M = 2.0
FLAT_COURSE_M = 2.15
MIN_SPEED_MPS = 0.04
ROCKS_BAR_M = 1.5


def walk(url: str, controller: str, scenario: str, distance: float, **kw) -> dict:
    summary = run_lockstep_walk(controller, scenario, distance, url=url, **kw)
    print(json.dumps(summary))
    return summary


@pytest.mark.slow
def test_lg_f_id_walks_2m_on_flat_ground(udpm_url):
    s = walk(udpm_url, "LG-F/ID", "flat", FLAT_COURSE_M)
    # falls counts the simulator's falls and the daemon's FALL latches; a false FALL (the
    # fall criteria of config/daemon.yaml ``fall`` firing on a good walk) named as such:
    assert "FALL" not in s["final_faults"]
    assert s["falls"] == 0
    assert s["distance_m"] >= FLAT_BAR_M
    assert s["mean_speed_mps"] >= MIN_SPEED_MPS


# The fastest crawl measured to pass seeds 0-9 (docs/results.md, "Speed"): 0.14 m/s on 14 cm steps.
FAST_SPEED_MPS, FAST_STEP_M, FAST_BAR_MPS = 0.14, 0.14, 0.11


@pytest.mark.slow
def test_lg_f_id_walks_2m_fast_on_longer_steps():
    """Issue 13's speed: 2 m at >= 0.11 m/s mean, start, stop and settling included (seed 0,
    0.141 m/s; seeds 0-9 range 0.118-0.142, README)."""
    s = run_lockstep_walk("LG-F/ID", "flat", FLAT_COURSE_M, speed_mps=FAST_SPEED_MPS, url="memq://",
                          planner_overrides={"step_length": FAST_STEP_M})
    print(json.dumps(s))
    assert s["falls"] == 0
    assert s["distance_m"] >= FLAT_BAR_M
    assert s["mean_speed_mps"] >= FAST_BAR_MPS


@pytest.mark.slow
def test_hg_pd_walks_2m_on_flat_ground(udpm_url):
    s = walk(udpm_url, "HG-PD", "flat", FLAT_COURSE_M)
    assert s["falls"] == 0
    assert s["distance_m"] >= FLAT_BAR_M


@pytest.mark.slow
def test_lg_f_id_crosses_an_unperceived_3cm_box(udpm_url):
    # The board's near edge is at x = 0.30 m; walking on to 1.0 m means all four legs crossed it.
    s = walk(udpm_url, "LG-F/ID", "box_3cm", 1.1)
    assert s["falls"] == 0
    assert s["distance_m"] >= 1.0


#: Seeds of the straight rocks walk and how many must cross. One seed's outcome is a knife
#: edge: lockstep over memq repeats a run bit for bit on one machine, but another CPU (its
#: SIMD code paths in numpy and MuJoCo round differently) can take another path: seed 0
#: fell at 0.49 m (a hind shank on the rocks' near edge) in session 6 and crossed on the
#: machine of session 7. The claim is the majority, which both machines showed.
ROCKS_SEEDS = (0, 1, 2)
ROCKS_MIN_CROSSED = 2


@pytest.mark.slow
def test_lg_f_id_crosses_perceived_rocks_in_most_seeds():
    # Over memq, bit-reproducible whatever the load (over udpm a loaded machine makes a run
    # take another path, the daemon's wall-clock fallbacks, which twice was one that fell).
    runs = [walk("memq://", "LG-F/ID", "rocks", ROCKS_BAR_M + 0.15, seed=seed) for seed in ROCKS_SEEDS]
    crossed = [s["falls"] == 0 and s["distance_m"] >= ROCKS_BAR_M for s in runs]
    assert sum(crossed) >= ROCKS_MIN_CROSSED, [(s["distance_m"], s["falls"]) for s in runs]


# Issue bars for walks to a goal: the truth trunk within 3 cm and 5 deg of it.
GOAL_POSITION_TOL_M = 0.03
GOAL_YAW_TOL_DEG = 5.0


@pytest.mark.slow
@pytest.mark.parametrize("controller, goal", [("LG-F/ID", (0.0, 0.0, 180.0)), ("HG-PD", (1.0, 1.0, 90.0))])
def test_walks_to_a_goal_that_needs_a_turn(controller, goal):
    s = run_lockstep_walk(controller, "flat", url="memq://", goal=goal)
    print(json.dumps(s))
    assert s["falls"] == 0 and s["reached"], s["walk_reason"]
    assert s["final_position_error_m"] <= GOAL_POSITION_TOL_M
    assert s["final_yaw_error_deg"] <= GOAL_YAW_TOL_DEG


@pytest.mark.slow
def test_velocity_walk_ends_where_the_twist_leads():
    s = run_lockstep_walk("LG-F/ID", "flat", url="memq://", velocity=(0.06, 0.0, 0.1, 20.0))
    print(json.dumps(s))
    assert s["falls"] == 0 and s["reached"]
    assert s["final_position_error_m"] <= GOAL_POSITION_TOL_M
    assert s["final_yaw_error_deg"] <= GOAL_YAW_TOL_DEG
    assert 19.0 <= s["walk_time_s"] <= 25.0  # the twist's 20 s, and the closing step


@pytest.mark.slow
def test_a_slow_velocity_walk_is_not_closed_as_reached():
    """2 cm/s: the target moves 1 cm a pair, within the plan's 'reached' tolerance of the
    pose stepped to; the plan closed as if there, and the walk ended 0.07 m along, 94 mm
    short of where the twist leads."""
    s = run_lockstep_walk("LG-F/ID", "flat", url="memq://", velocity=(0.02, 0.0, 0.0, 8.0))
    print(json.dumps(s))
    assert s["falls"] == 0 and s["reached"]
    assert s["final_position_error_m"] <= GOAL_POSITION_TOL_M
    assert 7.5 <= s["walk_time_s"] <= 12.0  # the twist's 8 s, and the closing step


@pytest.mark.slow
def test_an_unplannable_foothold_stops_the_walk_before_it():
    """A perceived gap of 40 cm (the gap scenario widened) has no foothold within a leg's
    reach beyond it: the robot stops in front of it, balancing, and says why; no stand-up
    loop."""
    s = run_lockstep_walk("LG-F/ID", "gap", url="memq://", goal=(1.5, 0.0, 0.0),
                          scenario_overrides={"features.gap.width": 0.4})
    print(json.dumps(s))
    assert s["falls"] == 0 and s["walk_ended"] and s["final_mode"] == "BALANCING"
    assert not s["reached"] and s["walk_reason"].startswith("blocked: ")
    assert s["final_trunk_x_m"] < 0.35  # on the near platform


@pytest.mark.slow
def test_a_foot_landed_early_keeps_its_height_in_the_plan_made_while_it_swung(monkeypatch):
    """The course's unperceived blocks with the real-time replanning lead (80 ms ahead of a
    lift-off, often while the previous swing is still in the air): a foot that then lands
    early on a block stands in the new plan where it landed (``WalkPlan.join_heights``).
    Before, the new plan took it back to the floor's height (3.7 cm down here) and the trunk
    tipped over it: seeds 2, 10, 14 of 0-19 fell, lockstep, as the real-time demo did."""
    from lddaemon.daemon import walking
    from sim_robot.scenarios import load_scenario

    monkeypatch.setattr(walking, "REPLAN_LEAD_S", walking.REPLAN_LEAD_REALTIME_S)
    s = run_lockstep_walk("LG-F/ID", "course", url="memq://", seed=2,
                          goal=tuple(load_scenario("course").goal_pose))
    print(json.dumps(s))
    assert s["falls"] == 0 and s["reached"]
