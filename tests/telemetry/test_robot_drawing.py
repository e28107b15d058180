"""The drawn robot: description/littledog.urdf with visual geometry, read back by rerun's loader.

Where the drawn robot is posed is tested on a recorded walk (tests/telemetry/test_recorder.py);
here, what is drawn: one visual per link, sized from the constants the simulator's collision
shapes use and placed from the URDF's own joint origins.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
import rerun as rr

from lddaemon.core import robot
from lddaemon.telemetry.robot_drawing import TRUNK_LINK, visual_urdf

RGBA = (0.1, 0.2, 0.3, 0.5)


@pytest.fixture(scope="module")
def drawn() -> ET.Element:
    return ET.fromstring(visual_urdf(robot.URDF_PATH.read_text(), "robot_x", RGBA))


def _visual(root: ET.Element, link: str) -> tuple[ET.Element, np.ndarray]:
    (visual,) = root.find(f"link[@name='{link}']").findall("visual")
    (shape,) = list(visual.find("geometry"))
    return shape, np.array([float(v) for v in visual.find("origin").get("xyz").split()])


def test_every_link_is_drawn_in_the_one_colour(drawn):
    links = drawn.findall("link")
    assert len(links) == 1 + 4 * robot.NUM_LEGS  # trunk; hip, upper leg, lower leg, foot per leg
    assert all(len(link.findall("visual")) == 1 for link in links)
    (material,) = drawn.findall("material")
    assert material.find("color").get("rgba") == " ".join(f"{c:g}" for c in RGBA)
    assert drawn.get("name") == "robot_x"


def test_the_shapes_are_the_simulators_and_sit_on_the_urdf_joints(drawn):
    shape, at = _visual(drawn, TRUNK_LINK)
    assert np.allclose([float(v) for v in shape.get("size").split()], 2 * np.array(robot.TRUNK_HALF_SIZE))
    for leg in range(robot.NUM_LEGS):
        name = robot.LEGS[leg].lower()
        upper, at = _visual(drawn, f"{name}_upper_leg")
        # hip_ry to the knee (robot.P_HIPRY_KNEE, the same numbers the URDF holds)
        assert float(upper.get("length")) == pytest.approx(robot.UPPER_LEG_LENGTH)
        assert np.allclose(at, robot.P_HIPRY_KNEE[leg] / 2)
        shank, at = _visual(drawn, f"{name}_lower_leg")
        assert (float(shank.get("radius")), float(shank.get("length"))) == (robot.SHANK_RADIUS,
                                                                              robot.SHANK_LENGTH)
        assert np.allclose(at, [robot.P_KNEE_FOOT[leg, 0], 0.0, -robot.SHANK_CENTRE_Z])
        foot, at = _visual(drawn, robot.foot_name(leg))
        assert float(foot.get("radius")) == robot.FOOT_RADIUS and np.allclose(at, 0.0)


def test_rerun_loads_it_with_the_trunk_at_the_root_and_every_api_joint(tmp_path):
    path = tmp_path / "drawn.urdf"
    path.write_text(visual_urdf(robot.URDF_PATH.read_text(), "robot_x", RGBA))
    tree = rr.urdf.UrdfTree.from_file_path(path, "world", frame_prefix="x/")
    assert tree.root_link().name == TRUNK_LINK
    assert all(tree.get_joint_by_name(name) is not None for name in robot.API_JOINT_NAMES)
    trunk = f"/world/robot_x/visual_geometries/{TRUNK_LINK}/visual_0"
    assert tree.get_visual_geometry_paths(TRUNK_LINK) == [trunk]
