"""The trunk's pitch and roll over the ground under the support (lddaemon/planning/attitude.py)."""

from __future__ import annotations

import math

import numpy as np

from lddaemon.core import robot
from lddaemon.planning.attitude import ground_attitude, trunk_attitude

from .conftest import standing, terrain

RESOLUTION = 0.02  # [m] the scenarios' height-map cells
LEVEL_RAD = math.radians(0.01)  # [rad] "level": the fit of a flat plane, to rounding


def test_a_pit_under_the_stance_is_not_ground(cfg):
    """A 3 cm gap 20 cm deep across the stance (the `gap` scenario, narrower): no foot can
    stand in it, the trunk stays level. Fitted with the pit, the trunk pitched by 9 deg and
    the next front foot's shank met the far edge (every seed blocked in front of it)."""
    p_WF, _ = standing(cfg, 0.30)
    hm = terrain(lambda xs: np.where((xs > 0.345) & (xs < 0.375), -0.2, 0.0), RESOLUTION)
    with_pit = ground_attitude(p_WF[:, :2].mean(axis=0), 0.0, hm, cfg.stance_length, cfg.stance_width)
    assert abs(with_pit[0]) > math.radians(5.0)  # what the plain fit of the map gives
    pitch, roll = trunk_attitude(p_WF, 0.0, cfg, hm)
    assert abs(pitch) <= LEVEL_RAD and abs(roll) <= LEVEL_RAD


def test_a_step_down_within_reach_still_tilts_the_trunk(cfg):
    """Ground 5 cm below the hind feet (the front feet stepped down it, within the legs'
    reach) is support: the trunk pitches nose down with it (positive pitch)."""
    p_WF, _ = standing(cfg, 0.30)
    hm = terrain(lambda xs: np.where(xs > 0.30, -0.05, 0.0), RESOLUTION)
    p_WF[:, 2] = hm.height_at(p_WF[:, :2]) + robot.FOOT_RADIUS
    pitch, roll = trunk_attitude(p_WF, 0.0, cfg, hm)
    assert pitch > math.radians(5.0) and abs(roll) <= LEVEL_RAD


def test_a_rectangle_mostly_pit_leaves_the_trunk_level(cfg):
    """Over a rectangle of which only its hind row of samples is ground, too little is left
    to fit a plane both ways: level, not a plane through one row."""
    hm = terrain(lambda xs: np.where(xs > 0.22, -0.2, 0.0), RESOLUTION)
    assert ground_attitude((0.30, 0.0), 0.0, hm, cfg.stance_length, cfg.stance_width, -0.1) == (0.0, 0.0)
