"""Loss and latency while walking (issue 17 item 4), in lockstep over memq://.

The robot walks on flat ground; after 1 s of walking the simulated radio turns lossy or slow
(:func:`lddaemon.harness.experiment.link_change_walk`) and the run goes on for RUN_S of
simulated time. At 20 % loss either way, or 20 ms one-way latency with 5 ms jitter, the walk
goes on; at 60 % loss the daemon flags the link, stops walking and sits the robot down, and
the robot does not fall. Deterministic per seed; the sweep over seeds and controllers is
tools/link_sweep.py (docs/faults.md, "Loss and latency").
"""

from __future__ import annotations

import json

import pytest

from lddaemon.harness.experiment import link_change_walk

RUN_S = 5.0  # [s] of simulated time after the onset: the 60 % runs are sitting within ~2 s
# [m] walked in RUN_S at 20 % loss: the plan's 0.08 m/s gives 0.4 m; half of it is "goes on"
# (measured 0.40-0.53 m over 6 s, tools/link_sweep.py --onset 1).
MIN_DISTANCE_M = 0.2
# [s] from the onset to the flag and to the end of walking at 60 %: the running loss reaches
# link.degraded_loss in ~0.8 s on average, then the step in flight is finished; generous
# bounds, as the flag's time depends on the draw (docs/faults.md, "Loss and latency").
MAX_FLAG_S = 2.0
MAX_STOP_S = 3.5

WALK_ON = {
    "command loss 20 %": {"link.to_robot.loss": 0.2},
    "state loss 20 %": {"link.to_host.loss": 0.2},
    "latency 20 ms + 5 ms jitter": {"link.to_robot.latency": 0.02, "link.to_robot.jitter": 0.005,
                                    "link.to_host.latency": 0.02, "link.to_host.jitter": 0.005},
}
STOP = {
    "command loss 60 %": {"link.to_robot.loss": 0.6},
    "state loss 60 %": {"link.to_host.loss": 0.6},
}


def run(controller: str, link: dict) -> dict:
    s = link_change_walk(controller, link, seed=0, onset_s=1.0, run_s=RUN_S)
    print(json.dumps(s))
    return s


@pytest.mark.parametrize("link", WALK_ON.values(), ids=WALK_ON.keys())
def test_the_walk_goes_on_over_a_poor_link(link):
    s = run("LG-F/ID", link)
    assert s["falls"] == 0
    assert s["walking_at_end"] and s["modes_after_onset"] == ["WALKING"]
    assert s["distance_after_onset_m"] >= MIN_DISTANCE_M
    assert s["link_fault_after_s"] is None


@pytest.mark.parametrize("controller", ["LG-F/ID", "HG-PD"])
@pytest.mark.parametrize("link", STOP.values(), ids=STOP.keys())
def test_a_lost_link_stops_the_walk_and_sits_without_a_fall(link, controller):
    s = run(controller, link)
    assert s["falls"] == 0, f"fell: {s['final_mode']} {s['final_faults']}"
    assert s["link_fault_after_s"] is not None and s["link_fault_after_s"] <= MAX_FLAG_S
    assert s["stopped_walking_after_s"] is not None and s["stopped_walking_after_s"] <= MAX_STOP_S
    assert not s["walking_at_end"]
    assert s["final_mode"] == "SITTING" and "LINK_LOST" in s["final_faults"]
