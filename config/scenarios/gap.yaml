name: gap
description: >
  A 10 cm gap between two perceived platforms (top at z = 0): the near one, on which
  the robot starts, ends at x = 0.35, the far one begins at 0.45; the pit floor is
  20 cm below, deeper than a leg reaches (a foot in it is a fall). Gap width
  parameter: features.gap.width (the goal follows the far edge).
floor: {z: -0.2, slope_deg: 0.0, perceived: true}
features:
  gap: {type: gap, x: 0.35, width: 0.10, top: 0.0, y: 0.0, across: 1.2,
        x_from: -1.0, x_to: 3.0, perceived: true}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
goal: null   # computed: 0.3 m beyond the far edge of the gap (sim_robot/scenarios.py)
heightmap: {x_min: -0.5, x_max: 2.5, y_min: -0.5, y_max: 0.5, resolution: 0.02}
