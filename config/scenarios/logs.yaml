name: logs
description: Three perceived logs (radius 3 cm, half buried) across the path.
floor: {z: 0.0, slope_deg: 0.0, perceived: true}
features:
  log1: {type: cylinder, x: 0.40, y: 0.0, z: 0.0, radius: 0.03, length: 1.0, yaw_deg: 0.0, perceived: true}
  log2: {type: cylinder, x: 0.65, y: 0.0, z: 0.0, radius: 0.03, length: 1.0, yaw_deg: 0.0, perceived: true}
  log3: {type: cylinder, x: 0.90, y: 0.0, z: 0.0, radius: 0.03, length: 1.0, yaw_deg: 0.0, perceived: true}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
goal: null   # computed: 0.3 m beyond the far end of the last feature (sim_robot/scenarios.py)
heightmap: {x_min: -0.5, x_max: 2.5, y_min: -0.5, y_max: 0.5, resolution: 0.02}
