"""The fall detector (lddaemon/estimation/falls.py) on synthetic inputs: each criterion
fires when it should, after its debounce, and not on crawl-like data with sensor noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lddaemon.core.robot import FOOT_RADIUS, GRAVITY, SHANK_RADIUS, TOTAL_MASS, TRUNK_HALF_SIZE
from lddaemon.estimation.falls import TRUNK_CORNERS_B as TRUNK_CORNERS
from lddaemon.estimation.falls import FallConfig, FallDetector, feet_ground, tilt_deg
from lddaemon.planning.terrain import HeightMap

CFG = FallConfig(tilt_deg=35.0, trunk_min_height_m=0.06, body_clearance_m=0.02,
                 contact_debounce_s=0.2, unsupported_fraction=0.6, unsupported_debounce_s=0.5)
DT = 0.01  # [s] the daemon's tick
STAND_Z = 0.13  # [m] trunk origin above the ground standing (planner trunk_height + foot radius)
# Knees and feet in B of the usual stance (front knees bent rearward, hind forward).
P_BK = np.array([[0.101, 0.06, -0.06], [0.101, -0.06, -0.06], [-0.101, 0.06, -0.06], [-0.101, -0.06, -0.06]])
P_BF = np.array([[0.09, 0.06, -STAND_Z + FOOT_RADIUS], [0.09, -0.06, -STAND_Z + FOOT_RADIUS],
                 [-0.09, 0.06, -STAND_Z + FOOT_RADIUS], [-0.09, -0.06, -STAND_Z + FOOT_RADIUS]])
FEET_XY_W = np.array([[0.09, 0.06, 0.0], [0.09, -0.06, 0.0], [-0.09, 0.06, 0.0], [-0.09, -0.06, 0.0]])
WEIGHT = TOTAL_MASS * GRAVITY
# The simulator's sensor noise (config/sim.yaml): foot force 0.1 N noise + 0.1 N bias,
# IMU acceleration 0.05 m/s^2 noise + 0.05 bias, VICON 0.2 mm.
FORCE_NOISE, ACC_NOISE, POS_NOISE = 0.1, 0.05, 0.0002


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def standing(z: float = STAND_Z, R=None, stance=(True,) * 4, share=None):
    """Inputs of a robot standing level at trunk height ``z`` on flat ground at 0: the feet
    in ``stance`` carry m g (``share``: each one's fraction of it), the IMU reads g up."""
    R = np.eye(3) if R is None else R
    stance = np.array(stance, bool)
    force = np.zeros((4, 3))
    share = stance / stance.sum() if share is None else np.asarray(share, float)
    force[:, 2] = share * WEIGHT
    p_BF = P_BF.copy()
    p_BF[:, 2] += STAND_Z - z  # feet stay on the ground
    return dict(p_WB=np.array([0.0, 0.0, z]), R_WB=R, p_BK=P_BK.copy(), p_BF=p_BF, contact=stance,
                foot_force_W=force, acc_B=R.T @ np.array([0.0, 0.0, GRAVITY]))


def run(det: FallDetector, inputs, seconds: float, t0: float = 0.0, armed: bool = True, heightmap=None,
        R_ref=None):
    """Feed the same inputs every tick for ``seconds``; the first verdict and its time."""
    for k in range(round(seconds / DT)):
        t = t0 + k * DT
        v = det.update(t, armed, heightmap=heightmap, R_ref=R_ref, **inputs)
        if v is not None:
            return v, t - t0
    return None, None


@pytest.fixture
def det() -> FallDetector:
    return FallDetector(CFG, TOTAL_MASS)


def test_tilt_fires_at_once_and_in_every_mode(det):
    v, after = run(det, standing(R=rot_x(math.radians(36.0))), 0.05, armed=False)
    assert v.criterion == "tilt" and after == 0.0 and v.value == pytest.approx(36.0)
    assert run(det, standing(R=rot_y(math.radians(34.0))), 1.0)[0] is None
    assert tilt_deg(rot_y(math.radians(-20.0))) == pytest.approx(20.0)


def test_tilt_is_measured_against_the_planned_trunk(det):
    """The plan tilts the trunk with the terrain (25 deg nose-up on a barrier): 40 deg of
    pitch is a fall against a level plan, 15 deg of error against that one is not."""
    pitched = standing(R=rot_y(math.radians(-40.0)))
    assert run(det, pitched, 0.05, R_ref=rot_y(math.radians(-25.0)))[0] is None
    v, _ = run(det, pitched, 0.05, R_ref=np.eye(3))
    assert v.criterion == "tilt" and v.value == pytest.approx(40.0)


def test_trunk_low_fires_after_its_debounce_and_only_armed(det):
    lying = standing(z=0.045)  # above the box's half height: the trunk does not touch
    assert run(det, lying, 2.0, armed=False) == (None, None)
    v, after = run(det, lying, 1.0)
    assert v.criterion == "trunk_low" and v.value == pytest.approx(0.045)
    assert after == pytest.approx(CFG.contact_debounce_s)
    assert "trunk_low" in v.describe() and "0.045" in v.describe()


def test_a_condition_broken_for_one_tick_restarts_the_debounce(det):
    low, up = standing(z=0.045), standing()
    for k in range(15):
        assert det.update(k * DT, True, **low) is None
    assert det.update(15 * DT, True, **up) is None
    v, after = run(det, low, 1.0, t0=16 * DT)
    assert v.criterion == "trunk_low" and after == pytest.approx(CFG.contact_debounce_s)


def test_a_knee_on_the_ground_is_body_contact(det):
    inp = standing()
    # Knee FL folded down onto the ground (its joint one shank radius above it), the
    # trunk still high: as when one leg gives way under a corner.
    inp["p_BK"][0] = (0.06, 0.06, -STAND_Z + SHANK_RADIUS + 0.005)
    v, after = run(det, inp, 1.0)
    assert v.criterion == "body_contact" and v.where == "knee FL"
    assert v.value == pytest.approx(0.005) and after == pytest.approx(CFG.contact_debounce_s)


def test_a_trunk_corner_on_the_ground_is_body_contact(det):
    # Rolled 20 deg (below the tilt limit) about x, lowered until the low side's bottom
    # corners are 3 mm above the ground (z = half_y sin + half_z cos + 3 mm); the knees
    # folded up to hip height, the feet off the ground: only the map gives the ground.
    a = math.radians(20.0)
    z = TRUNK_HALF_SIZE[1] * math.sin(a) + TRUNK_HALF_SIZE[2] * math.cos(a) + 0.003
    inp = standing(R=rot_x(a), stance=(False,) * 4, share=(0.25,) * 4)
    inp["p_WB"][2] = z
    inp["p_BK"][:, 2] = 0.0
    v, _ = run(det, inp, 1.0, heightmap=HeightMap.flat(0.0))
    assert v.criterion == "trunk_low"  # checked first; the corner too:
    assert det.signals.clearance == pytest.approx(0.003, abs=1e-9) and det.signals.clearance_where == "trunk"
    det.reset()
    inp["p_WB"][2] += 0.07  # the trunk high enough, a corner still on a 7 cm block
    block = HeightMap.flat(0.0)
    block.heights[:, :] = np.where(np.arange(block.heights.shape[1]) * block.resolution + block.origin[0]
                                   > 0.0, 0.07, 0.0)[None, :]
    v, _ = run(det, inp, 1.0, heightmap=block)
    assert v.criterion == "body_contact" and v.where == "trunk" and v.value == pytest.approx(0.003, abs=1e-9)


def test_weight_off_the_feet_fires_but_free_fall_does_not(det):
    on_knees = standing(share=(0.1, 0.1, 0.1, 0.0))  # 30% of m g on the feet, IMU at rest
    v, after = run(det, on_knees, 2.0)
    assert v.criterion == "weight_off_feet" and v.value == pytest.approx(0.7)
    assert after == pytest.approx(CFG.unsupported_debounce_s)
    det.reset()
    falling = standing(share=(0.0,) * 4)
    falling["acc_B"] = np.zeros(3)  # free fall: the IMU reads no specific force
    assert run(det, falling, 2.0) == (None, None)
    assert det.signals.unsupported == pytest.approx(0.0)


def test_ground_is_the_lower_of_map_and_feet_plane():
    # A perceived 8 cm block under the trunk, the feet on the floor around it: the trunk
    # is 13 cm above the floor and 5 cm above the block; the feet plane keeps it standing.
    block = HeightMap((-0.5, -0.5), 0.02, np.zeros((51, 51)))
    block.heights[20:31, 20:31] = 0.08
    det = FallDetector(CFG, TOTAL_MASS)
    assert run(det, standing(), 1.0, heightmap=block) == (None, None)
    assert det.signals.trunk_height == pytest.approx(STAND_Z)
    # Without feet in contact only the map is left: then the block counts.
    inp = standing(stance=(False,) * 4, share=(0.25,) * 4)
    run(det, inp, 0.02, heightmap=block)
    assert det.signals.trunk_height == pytest.approx(STAND_Z - 0.08)


@pytest.mark.parametrize("slope_deg", [0.0, 10.0, 15.0])
def test_feet_plane_on_a_slope(slope_deg):
    s = math.tan(math.radians(slope_deg))
    p_WF = np.array([[0.1, 0.06, 0.0], [0.1, -0.06, 0.0], [-0.1, 0.06, 0.0], [-0.1, -0.06, 0.0]])
    p_WF[:, 2] = s * p_WF[:, 0] + FOOT_RADIUS
    ground = feet_ground(p_WF, np.array([True, True, True, False]))
    np.testing.assert_allclose(ground(np.array([[0.05, 0.02], [-0.2, 0.0]])), [0.05 * s, -0.2 * s],
                               atol=1e-12)
    assert feet_ground(p_WF, np.zeros(4, bool)) is None
    np.testing.assert_allclose(feet_ground(p_WF, np.array([True, False, False, False]))(np.zeros((1, 2))),
                               [0.1 * s])


def test_crawl_like_data_with_noise_never_fires():
    """Three feet always carry the weight: one leg swings at a time (0.5 s each), the
    trunk bobs 1 cm and rocks 6 deg (the flat walks measured: 0.124 m least height,
    5 deg tilt), the vertical acceleration follows the bob (up to 0.4 g), the feet carry
    m (g + a_z); the simulator's sensor noise on top. On a flat map and without one."""
    rng = np.random.default_rng(0)
    for heightmap in (None, HeightMap.flat(0.0)):
        det = FallDetector(CFG, TOTAL_MASS)
        for k in range(round(8.0 / DT)):
            t = k * DT
            w = 2 * math.pi / 0.5
            z = STAND_Z - 0.005 + 0.005 * math.cos(w * t)
            a_z = -0.005 * w * w * math.cos(w * t)
            R = rot_x(math.radians(6.0) * math.sin(1.3 * t)) @ rot_y(math.radians(4.0) * math.sin(0.7 * t))
            swing = int(t / 0.5) % 4
            stance = np.ones(4, bool)
            stance[swing] = False
            inp = standing(z=z, R=R, stance=stance)
            inp["foot_force_W"][:, 2] *= (GRAVITY + a_z) / GRAVITY
            inp["foot_force_W"] += rng.normal(0.0, FORCE_NOISE, (4, 3)) + FORCE_NOISE
            inp["acc_B"] = (R.T @ np.array([0.0, 0.0, GRAVITY + a_z])
                            + rng.normal(0.0, ACC_NOISE, 3) + ACC_NOISE)
            inp["p_WB"] = inp["p_WB"] + rng.normal(0.0, POS_NOISE, 3)
            p_WF = FEET_XY_W + [0.0, 0.0, FOOT_RADIUS]  # on the ground, whatever the trunk does
            inp["p_BF"] = (p_WF - inp["p_WB"]) @ R  # R^T (p_WF - p_WB), row-wise
            assert det.update(t, True, heightmap=heightmap, **inp) is None, (t, det.signals)
        ex = det.extremes
        assert ex["trunk_height"] > CFG.trunk_min_height_m and ex["clearance"] > CFG.body_clearance_m
        assert ex["unsupported"] < CFG.unsupported_fraction


@pytest.mark.parametrize("field, value", [("tilt_deg", 0.0), ("tilt_deg", 95.0), ("trunk_min_height_m", 0.0),
                                          ("body_clearance_m", -0.01), ("unsupported_fraction", 1.5),
                                          ("contact_debounce_s", -1.0), ("unsupported_debounce_s", -0.1)])
def test_config_rejects_bad_values(field, value):
    kw = {f: getattr(CFG, f) for f in CFG.__dataclass_fields__}
    kw[field] = value
    with pytest.raises(ValueError, match=field):
        FallConfig(**kw)


# The signals against a direct evaluation of their definitions (points to W one by one,
# the least-squares plane of the contact feet by lstsq): rounding only.
SIGNAL_TOL = 1e-12


def test_signals_match_a_direct_evaluation():
    rng = np.random.default_rng(7)
    hm = HeightMap(np.array([-1.0, -1.0]), 0.02, 0.01 * rng.normal(size=(101, 101)))
    for _ in range(100):
        inputs = standing(R=rot_x(rng.normal(0.0, 0.1)) @ rot_y(rng.normal(0.0, 0.1)),
                          stance=rng.random(4) < 0.85)
        inputs["p_BF"] += rng.normal(0.0, 0.005, (4, 3))
        inputs["p_WB"] += rng.normal(0.0, 0.05, 3)
        det = FallDetector(CFG, TOTAL_MASS)
        det.update(0.0, True, heightmap=hm, **inputs)
        p, R = inputs["p_WB"], inputs["R_WB"]
        corners = [p + R @ c for c in TRUNK_CORNERS]
        knees = [p + R @ k for k in inputs["p_BK"]]
        feet = np.array([p + R @ f for f in inputs["p_BF"]])[inputs["contact"]]
        if len(feet) >= 3:
            A = np.column_stack([np.ones(len(feet)), feet[:, :2]])
            coef = np.linalg.lstsq(A, feet[:, 2] - FOOT_RADIUS, rcond=None)[0]
            plane = lambda xy, coef=coef: coef[0] + coef[1] * xy[0] + coef[2] * xy[1]  # noqa: E731
        elif len(feet):
            z_mean = float(np.mean(feet[:, 2])) - FOOT_RADIUS
            plane = lambda xy, z=z_mean: z  # noqa: E731
        else:
            continue

        def ground(xy):
            return min(plane(xy), hm.height_at(np.asarray(xy[:2])))  # noqa: B023

        clearances = ([c[2] - ground(c) for c in corners]
                      + [k[2] - SHANK_RADIUS - ground(k) for k in knees])
        sig = det.signals
        assert sig.trunk_height == pytest.approx(p[2] - ground(p), abs=SIGNAL_TOL)
        assert sig.clearance == pytest.approx(min(clearances), abs=SIGNAL_TOL)
        f_z = float(R[2] @ inputs["acc_B"])
        assert sig.unsupported == pytest.approx(
            (TOTAL_MASS * f_z - inputs["foot_force_W"][:, 2].sum()) / WEIGHT, abs=SIGNAL_TOL)
