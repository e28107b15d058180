"""The walk's command arithmetic (lddaemon/daemon/walk_command.py), against numerical integration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lddaemon.daemon.walk_command import (
    WalkCommand,
    drift_toward,
    integrate_twist,
    point_in_world,
    pose_in_reference,
    trunk_yaw,
)

# Midpoint-yaw Euler integration at 0.1 ms over 20 s: error O(dt^2 v w^2 T) ~ 1e-9 m.
EULER_DT = 1e-4
EULER_TOL = 1e-5


@pytest.mark.parametrize("twist", [(0.06, 0.0, 0.1), (0.05, -0.02, -0.3), (0.0, 0.03, 0.0), (0.0, 0.0, 0.5)])
def test_integrate_twist_matches_euler(twist):
    origin = (0.3, -0.2, 1.0)
    T = 20.0
    x, y, yaw = origin
    vx, vy, wz = twist
    for _ in range(int(T / EULER_DT)):
        c, s = math.cos(yaw + 0.5 * wz * EULER_DT), math.sin(yaw + 0.5 * wz * EULER_DT)
        x += (c * vx - s * vy) * EULER_DT
        y += (s * vx + c * vy) * EULER_DT
        yaw += wz * EULER_DT
    np.testing.assert_allclose(integrate_twist(origin, twist, T), (x, y, yaw), atol=EULER_TOL)


def test_a_velocity_walk_ends_where_its_duration_ends():
    cmd = WalkCommand(twist=(0.06, 0.0, 0.1), origin=(0.0, 0.0, 0.0), duration=20.0)
    np.testing.assert_allclose(cmd.target_at(25.0), cmd.final)
    np.testing.assert_allclose(cmd.target_at(-1.0), (0.0, 0.0, 0.0))
    assert WalkCommand(twist=(0.06, 0.0, 0.0)).final is None  # until stopped
    np.testing.assert_allclose(WalkCommand(goal=(1.0, 2.0, 3.0)).final, (1.0, 2.0, 3.0))


def test_trunk_yaw_of_quaternions():
    for yaw in (0.0, 1.0, -2.5, math.pi - 1e-6):
        q = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        assert trunk_yaw(q) == pytest.approx(yaw, abs=1e-9)



def test_a_drift_is_a_rigid_map_and_its_inverse():
    view = (np.array([0.3, -0.2]), np.array([0.1, 0.05]), 0.4)
    p = np.array([0.7, 0.2, 0.05])
    x, y, _ = pose_in_reference(view, point_in_world(view, p))
    assert np.allclose((x, y), p[:2], atol=1e-12)  # round-off only


def test_the_drift_moves_toward_its_fit_by_at_most_its_limits():
    view = (np.zeros(2), np.zeros(2), 0.0)
    c_m, c_r = np.array([0.05, 0.0]), np.zeros(2)
    to, frm, theta = drift_toward(view, c_m, c_r, 0.2, 0.01, math.radians(1.0))
    assert np.allclose(to, [0.01, 0.0]) and np.array_equal(frm, c_r)
    assert theta == pytest.approx(math.radians(1.0))
    to, _, theta = drift_toward(view, c_m, c_r, 0.2, math.inf, math.inf)  # in full
    assert np.allclose(to, c_m) and theta == pytest.approx(0.2)
    # the rotation is the wrapped difference: 350 deg more is 10 deg less
    _, _, theta = drift_toward((np.zeros(2), np.zeros(2), 0.0), c_r, c_r, math.radians(-350.0), 1.0, math.inf)
    assert theta == pytest.approx(math.radians(10.0))
