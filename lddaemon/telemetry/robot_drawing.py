"""The robot as the dashboards draw it: ``description/littledog.urdf`` with visual geometry.

The description has no visual geometry (the simulator adds its collision shapes from
:mod:`lddaemon.core.robot`), so rerun's URDF loader would draw nothing but frames.
:func:`visual_urdf` returns the same URDF text with a ``<visual>`` on each link, taken from
the same constants the simulator's collision shapes use, and from the URDF's own joint
origins (nothing about the kinematics is restated here):

* trunk: the collision box ``robot.TRUNK_HALF_SIZE``, centred on B;
* hip: a sphere at the hip_rx joint;
* upper leg: a cylinder from hip_ry to the knee (the knee joint's origin);
* lower leg: the shank, ``robot.SHANK_RADIUS`` x ``robot.SHANK_LENGTH``, centred
  ``robot.SHANK_CENTRE_Z`` below the knee at the foot's x offset (the foot joint's origin);
* foot: the contact sphere, ``robot.FOOT_RADIUS``, on the foot-centre link.

The shank is drawn as a cylinder (URDF has no capsule) over the capsule's whole length.
Pure text in, text out: no I/O.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from lddaemon.core import robot

HIP_DRAW_RADIUS = 0.012  # [m], drawing only (the hip has no collision shape)
UPPER_LEG_DRAW_RADIUS = 0.008  # [m], drawing only (nor has the upper leg)
TRUNK_LINK = "trunk"  # the URDF's root link (tests/telemetry checks it is the root)


def _xyz(element: ET.Element) -> tuple[float, float, float]:
    origin = element.find("origin")
    values = [0.0, 0.0, 0.0] if origin is None else [float(v) for v in origin.get("xyz", "0 0 0").split()]
    return values[0], values[1], values[2]


def _fmt(*values: float) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _add_visual(link: ET.Element, shape: str, size: dict[str, str], xyz, material: str) -> None:
    visual = ET.SubElement(link, "visual")
    ET.SubElement(visual, "origin", xyz=_fmt(*xyz), rpy="0 0 0")
    ET.SubElement(ET.SubElement(visual, "geometry"), shape, **size)
    ET.SubElement(visual, "material", name=material)


def visual_urdf(urdf_text: str, name: str, rgba: tuple[float, float, float, float]) -> str:
    """``urdf_text`` with a visual on every link, all of colour ``rgba`` (0..1), the robot
    renamed ``name`` (rerun's loader puts it at ``<prefix>/<name>``)."""
    root = ET.fromstring(urdf_text)
    root.set("name", name)
    material = f"{name}_colour"
    mat = ET.SubElement(root, "material", name=material)
    ET.SubElement(mat, "color", rgba=_fmt(*rgba))
    links = {link.get("name"): link for link in root.findall("link")}
    joints = {joint.get("name"): joint for joint in root.findall("joint")}

    def child_of(joint_name: str) -> ET.Element:
        return links[joints[joint_name].find("child").get("link")]

    _add_visual(links[TRUNK_LINK], "box", {"size": _fmt(*(2 * h for h in robot.TRUNK_HALF_SIZE))},
                (0.0, 0.0, 0.0), material)
    for leg in range(robot.NUM_LEGS):
        hip_rx, hip_ry, knee = (robot.joint_name(leg, j) for j in
                                (robot.HIP_RX, robot.HIP_RY, robot.KNEE_RY))
        foot_joint = next(j for j in joints.values() if j.find("child").get("link") == robot.foot_name(leg))
        _add_visual(child_of(hip_rx), "sphere", {"radius": _fmt(HIP_DRAW_RADIUS)}, (0.0, 0.0, 0.0), material)
        kx, ky, kz = _xyz(joints[knee])  # the knee in the upper-leg frame (at hip_ry)
        length = (kx * kx + ky * ky + kz * kz) ** 0.5
        _add_visual(child_of(hip_ry), "cylinder",
                    {"radius": _fmt(UPPER_LEG_DRAW_RADIUS), "length": _fmt(length)},
                    (kx / 2, ky / 2, kz / 2), material)
        fx, fy, _ = _xyz(foot_joint)  # the foot centre in the lower-leg frame (at the knee)
        _add_visual(child_of(knee), "cylinder",
                    {"radius": _fmt(robot.SHANK_RADIUS), "length": _fmt(robot.SHANK_LENGTH)},
                    (fx, fy, -robot.SHANK_CENTRE_Z), material)
        _add_visual(links[robot.foot_name(leg)], "sphere", {"radius": _fmt(robot.FOOT_RADIUS)},
                    (0.0, 0.0, 0.0), material)
    return ET.tostring(root, encoding="unicode")
