"""lddaemon.harness.experiment.run_lockstep_walk with the simulator's config overrides: a push on
the standing robot (config/sim.yaml ``pushes``) reaches the simulator, a small one is survived
and a huge one is counted as a fall, over memq and over udpm (the two threads)."""

from __future__ import annotations

import pytest

from lddaemon.harness.campaign import Run
from lddaemon.harness.experiment import run_lockstep_walk

# [s] simulated: the daemon balances from about 2.0 s (stand-up done) and the automatic walk
# starts at about 3.0 s; the push comes in between, the run ends half a second into the walk.
PUSH_AT_S = 2.3
RUN_S = 3.5
SMALL_N_S = 0.5  # [N s] lateral: HG-PD stands 2 N s (docs/pushes.md)
HUGE_N_S = 8.0  # [N s] 2.9 m/s on the 2.75 kg robot: it goes over


def pushed(impulse_y: float) -> dict:
    return {"pushes": [{"trigger": "time", "at": PUSH_AT_S, "impulse_W": [0.0, impulse_y, 0.0],
                        "duration": 0.1}]}


@pytest.mark.parametrize("impulse, falls", [(SMALL_N_S, 0), (HUGE_N_S, 1)])
def test_a_push_on_the_standing_robot_is_survived_or_seen_as_a_fall(impulse, falls):
    s = run_lockstep_walk("HG-PD", "flat", distance_m=0.2, url="memq://", max_sim_s=RUN_S,
                          sim_overrides=pushed(impulse))
    assert s["push_start_s"] == [PUSH_AT_S]
    assert s["falls"] == falls, s
    if falls:
        assert s["sim_time_s"] < RUN_S  # the run ended at the fall
    else:
        assert s["final_mode"] == "WALKING" and s["sim_time_s"] == pytest.approx(RUN_S)


def test_without_pushes_the_summary_has_no_push_entry():
    s = run_lockstep_walk("HG-PD", "flat", distance_m=0.2, url="memq://", max_sim_s=0.5)
    assert "push_start_s" not in s


def test_the_two_threads_get_the_pushes_too(udpm_url):
    s = run_lockstep_walk("HG-PD", "flat", distance_m=0.2, url=udpm_url, max_sim_s=RUN_S,
                          sim_overrides=pushed(HUGE_N_S))
    assert s["falls"] == 1, s


def test_a_campaign_run_carries_the_sim_overrides():
    run = Run("LG-ID", walk={"sim_overrides": pushed(1.0)})
    assert run.kwargs()["sim_overrides"] == pushed(1.0)
    assert run.key != Run("LG-ID", walk={"sim_overrides": pushed(2.0)}).key
