"""Swing trajectories: clearance over the terrain's convex hull, rest at touch-down, C2."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lddaemon.core import robot
from lddaemon.planning.swing import SwingTrajectory, shank_offset, upper_hull
from lddaemon.planning.terrain import HeightMap

# Clearance is imposed on a 401-point grid of s; between grid points the foot
# may dip below by (grid spacing)^2 * curvature, well under 0.1 mm.
CLEARANCE_TOL = 1e-4
# Finite-difference checks of velocity and acceleration (central, h = 1e-6 s).
FD_H = 1e-6
FD_TOL_V = 1e-5  # [m/s]
FD_TOL_A = 1e-3  # [m/s^2]


def box_terrain(height=0.04, x0=0.05, x1=0.07):
    hm = HeightMap.flat(0.0, center=(0.0, 0.0), size=0.6, resolution=0.005)
    h = hm.heights.copy()
    xs = hm.origin[0] + np.arange(h.shape[1]) * hm.resolution
    h[:, (xs >= x0) & (xs <= x1)] = height
    return HeightMap(hm.origin, hm.resolution, h)


def check_clearance(sw: SwingTrajectory, hm: HeightMap | None, clearance: float):
    worst = np.inf
    for t in np.linspace(sw.t0, sw.t0 + sw.T, 2001):
        p, _, _ = sw(t)
        u = (np.dot(p[:2] - sw.p0[:2], sw.p1[:2] - sw.p0[:2])
             / np.dot(sw.p1[:2] - sw.p0[:2], sw.p1[:2] - sw.p0[:2]))
        if 1e-9 < u < 1 - 1e-9:
            worst = min(worst, p[2] - robot.FOOT_RADIUS - float(sw.hull(u)) - clearance)
    return worst


def test_clears_a_box_by_the_clearance(cfg):
    hm = box_terrain()
    p0 = np.array([0.0, 0.0, robot.FOOT_RADIUS])
    p1 = np.array([0.12, 0.0, robot.FOOT_RADIUS])
    sw = SwingTrajectory(p0, p1, 1.0, 0.2, cfg, hm)
    assert check_clearance(sw, hm, cfg.swing_clearance) >= -CLEARANCE_TOL
    # The hull is above the raw terrain everywhere along the path.
    xs = np.linspace(0.0, 0.12, 200)
    assert np.all(sw.hull(xs / 0.12) >= hm.height_at(np.stack([xs, 0 * xs], 1)) - 1e-12)


def test_flat_ground_clearance_and_rest_at_ends(cfg):
    p0 = np.array([0.0, 0.1, robot.FOOT_RADIUS])
    p1 = np.array([0.08, 0.11, robot.FOOT_RADIUS + 0.01])
    sw = SwingTrajectory(p0, p1, 0.0, 0.18, cfg)
    assert check_clearance(sw, None, cfg.swing_clearance) >= -CLEARANCE_TOL
    for t, p in ((0.0, p0), (0.18, p1)):
        pos, vel, acc = sw(t)
        np.testing.assert_allclose(pos, p, atol=1e-15)
        np.testing.assert_allclose(vel, 0.0, atol=1e-15)
        np.testing.assert_allclose(acc, 0.0, atol=1e-12)


def test_velocity_and_acceleration_are_the_derivatives(cfg):
    sw = SwingTrajectory([0, 0, 0.01], [0.08, 0, 0.01], 0.0, 0.2, cfg, box_terrain(0.02, 0.03, 0.05))
    for t in np.linspace(0.001, 0.199, 57):
        p_m, v_m, _ = sw(t - FD_H)
        p_p, v_p, _ = sw(t + FD_H)
        _, v, a = sw(t)
        np.testing.assert_allclose((p_p - p_m) / (2 * FD_H), v, atol=FD_TOL_V)
        np.testing.assert_allclose((v_p - v_m) / (2 * FD_H), a, atol=FD_TOL_A)


def test_upper_hull_against_brute_force():
    rng = np.random.default_rng(3)
    u = np.linspace(0, 1, 25)
    z = rng.uniform(0, 0.05, 25)
    hu, hz = upper_hull(u, z)
    # Every point lies on or below the hull; every hull vertex is a data point.
    assert np.all(np.interp(u, hu, hz) >= z - 1e-15)
    slopes = np.diff(hz) / np.diff(hu)
    assert np.all(np.diff(slopes) < 0)  # strictly concave


def test_move_delay_one_lifts_before_moving_and_step_height_sets_the_top(cfg):
    from dataclasses import replace

    c = replace(cfg, swing_move_delay=1.0, swing_step_height=0.05)
    p0, p1 = np.array([0.0, 0.0, robot.FOOT_RADIUS]), np.array([0.08, 0.0, robot.FOOT_RADIUS])
    sw = SwingTrajectory(p0, p1, 0.0, 0.3, c)
    lift_end = c.swing_lift_fraction_flat  # s at which the foot is fully up (flat ground)
    for s in np.linspace(0.0, lift_end, 20):
        p, _, _ = sw(s * sw.T)
        assert abs(p[0] - p0[0]) < 1e-12, "no forward motion while lifting"
    top = max(sw(t)[0][2] for t in np.linspace(0.0, sw.T, 301))
    assert top >= robot.FOOT_RADIUS + 0.05 - 1e-9


def test_early_touch_down_holds_the_foot_on_the_contact(cfg):
    p0, p1 = np.array([0.0, 0.0, robot.FOOT_RADIUS]), np.array([0.08, 0.0, robot.FOOT_RADIUS])
    sw = SwingTrajectory(p0, p1, 0.0, 0.3, cfg)
    assert not sw.lowering(0.1) and sw.lowering(0.2)
    z_contact = robot.FOOT_RADIUS + 0.03  # the foot met an unperceived 3 cm board
    sw.touch_down(z_contact)
    for t in np.linspace(0.2, sw.T, 50):
        p, v, a = sw(t)
        assert p[2] >= z_contact - 1e-12
    p, v, a = sw(sw.T)
    assert p[2] == z_contact and v[2] == 0.0 and np.allclose(p[:2], p1[:2])


def shank_clearance(sw: SwingTrajectory, hm: HeightMap, shank: np.ndarray) -> float:
    """Least height [m] of the shank's surface (its axis from the foot centre to ``shank``
    above it, 30 points from a quarter of the way, vertical thickness of a tilted capsule)
    above the ground while the foot moves across, beyond the clearance."""
    f = np.linspace(0.25, 1.0, 30)
    thick = robot.SHANK_RADIUS * np.hypot(1.0, shank[2] / np.hypot(*shank[:2]))
    worst = np.inf
    for t in np.linspace(sw.t0, sw.t0 + sw.T, 1001):
        p, v, _ = sw(t)
        if np.hypot(*v[:2]) < 1e-9:  # lifting or lowering at an end: not moving across
            continue
        pts = p[None, :] + f[:, None] * shank[None, :]
        ground = hm.height_at(pts[:, :2])
        worst = min(worst, float(np.min(pts[:, 2] - thick - ground)) - sw.clearance)
    return worst


def test_a_hind_shank_clears_the_step_its_foot_swings_onto(cfg):
    """A hind leg's swing onto a 5 cm step whose face is 3 cm ahead of lift-off: its shank
    rises 6.6 cm ahead of the foot and would meet the edge; the swing keeps it clear."""
    hm = box_terrain(0.05, 0.03, 1.0)
    p0 = np.array([0.0, 0.0, robot.FOOT_RADIUS])
    p1 = np.array([0.08, 0.0, 0.05 + robot.FOOT_RADIUS])
    shank = shank_offset(robot.HL, 0.0, cfg)
    # The steeper swing over relief clears this one anyway: compare at the flat delay.
    cfg = dataclasses.replace(cfg, swing_move_delay_relief=cfg.swing_move_delay)
    with_shank = shank_clearance(SwingTrajectory(p0, p1, 0.0, 0.2, cfg, hm, shank), hm, shank)
    foot_only = shank_clearance(SwingTrajectory(p0, p1, 0.0, 0.2, cfg, hm), hm, shank)
    print(f"shank clearance beyond the required: {1e3 * with_shank:.2f} mm "
          f"({1e3 * foot_only:.2f} mm planned for the foot alone)")
    assert foot_only < -0.005  # the case needs the shank: the foot alone would hit the edge
    # The profile samples the shank at 4 points and every half cell (2.5 mm) along the
    # path: between them the axis may dip by about a sample spacing times its slope.
    assert with_shank >= -0.003


def test_a_swing_over_perceived_relief_comes_down_more_steeply(cfg):
    """Over a 4 cm box in the height map (relief) the foot moves across later in the lift
    than over flat ground (swing_move_delay_relief against swing_move_delay); a foot that
    stands higher than the map shows (on an unperceived block) is not relief."""
    flat = SwingTrajectory([0, 0, 0.01], [0.08, 0, 0.01], 0.0, 0.2, cfg, box_terrain(0.0))
    box = SwingTrajectory([0, 0, 0.01], [0.08, 0, 0.01], 0.0, 0.2, cfg, box_terrain(0.04, 0.03, 0.05))
    assert flat.relief <= cfg.swing_relief < box.relief
    assert flat.a == pytest.approx(cfg.swing_lift_fraction_flat * cfg.swing_move_delay)
    assert box.a == pytest.approx(cfg.swing_lift_fraction * cfg.swing_move_delay_relief)
    off_block = SwingTrajectory([0, 0, 0.05], [0.08, 0, 0.01], 0.0, 0.2, cfg, box_terrain(0.0))
    assert off_block.relief == 0.0 and off_block.a == flat.a


def test_the_lift_is_gentler_where_the_map_shows_flat_ground(cfg):
    """Where the map shows no relief the foot lifts over ``swing_lift_fraction_flat`` of the
    swing (config: 0.45), over relief or a pit over ``swing_lift_fraction`` (0.3): its largest vertical
    acceleration scales as the lift height over the lift time squared, and the trunk carries
    that leg's reaction (eq. 7 then asked a stance foot to pull at most lift-offs)."""
    hm_flat, hm_box = box_terrain(0.0), box_terrain(0.04, 0.03, 0.05)
    flat = SwingTrajectory([0, 0, 0.01], [0.08, 0, 0.01], 0.0, 0.2, cfg, hm_flat)
    box = SwingTrajectory([0, 0, 0.01], [0.08, 0, 0.01], 0.0, 0.2, cfg, hm_box)
    assert cfg.swing_lift_fraction < cfg.swing_lift_fraction_flat
    assert flat.beta == cfg.swing_lift_fraction_flat and box.beta == cfg.swing_lift_fraction
    # Over a pit (a gap 20 cm deep, beyond trunk_height) the lift stays the steeper one, the
    # unperceived-terrain margin kept; a shallow dip (the space between two 5 cm blocks) is
    # not a pit.
    pit = SwingTrajectory([0, 0, 0.01], [0.12, 0, 0.01], 0.0, 0.2, cfg, box_terrain(-0.2, 0.03, 0.09))
    dip = SwingTrajectory([0, 0, 0.01], [0.12, 0, 0.01], 0.0, 0.2, cfg, box_terrain(-0.05, 0.03, 0.09))
    assert pit.beta == cfg.swing_lift_fraction and pit.step_height == cfg.swing_step_height
    assert dip.beta == cfg.swing_lift_fraction_flat

    def lift_done_at(sw):  # first s at which the foot is at its top height
        ts = np.linspace(0.0, sw.T / 2, 2001)
        return next(t for t in ts if sw(t)[0][2] >= sw.Z - 1e-12) / sw.T

    # 1e-3: the sampling of s (T / 4000)
    assert lift_done_at(flat) == pytest.approx(cfg.swing_lift_fraction_flat, abs=1e-3)
    assert lift_done_at(box) == pytest.approx(cfg.swing_lift_fraction, abs=1e-3)
    a_up = max(abs(flat(t)[2][2]) for t in np.linspace(0.0, flat.T, 801))
    lift = flat.Z - 0.01
    # smoothstep5's largest second derivative: 10 / sqrt(3) (at x = 1/2 -+ sqrt(3)/6); 1 %: sampling
    lift_s = cfg.swing_lift_fraction_flat * flat.T
    assert a_up == pytest.approx(10 / np.sqrt(3) * lift / lift_s**2, rel=0.01)


def peak_accelerations(sw: SwingTrajectory, n: int = 4001) -> tuple[float, float]:
    """The foot's largest vertical and horizontal acceleration [m/s^2], sampled."""
    a = np.array([sw(t)[2] for t in np.linspace(sw.t0, sw.t0 + sw.T, n)])
    return float(np.abs(a[:, 2]).max()), float(np.hypot(a[:, 0], a[:, 1]).max())


@pytest.mark.parametrize("p1, hm", [
    ([0.08, 0.0, 0.01], None),                     # flat: the 5 cm margin lifts it
    ([0.16, 0.0, 0.01], None),                     # a long step: the horizontal bound
    ([0.08, 0.0, 0.01], box_terrain(0.06, 0.03, 0.05)),  # over a 6 cm block: the lift
])
def test_min_duration_bounds_the_peak_accelerations(cfg, p1, hm):
    """At ``min_duration(a_max)`` the sampled trajectory's larger peak (vertical or
    horizontal) is ``a_max`` and neither exceeds it; a longer swing accelerates less (the path
    and its top do not depend on the duration). 0.5 %: the sampling of the peak."""
    a_max = 40.0
    T = SwingTrajectory([0, 0, 0.01], p1, 0.0, 1.0, cfg, hm).min_duration(a_max)
    sw = SwingTrajectory([0, 0, 0.01], p1, 0.0, T, cfg, hm)
    a_z, a_xy = peak_accelerations(sw)
    assert max(a_z, a_xy) == pytest.approx(a_max, rel=5e-3)
    assert max(a_z, a_xy) <= a_max * (1 + 1e-9)
    slow = SwingTrajectory([0, 0, 0.01], p1, 0.0, 1.5 * T, cfg, hm)
    assert slow.Z == sw.Z
    assert max(peak_accelerations(slow)) == pytest.approx(a_max / 1.5**2, rel=5e-3)
