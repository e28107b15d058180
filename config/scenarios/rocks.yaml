name: rocks
description: A perceived rock field (seeded heightfield, up to 4 cm) ahead of flat ground.
floor: {z: 0.0, slope_deg: 0.0, perceived: true}
features:
  rocks: {type: rocks, x: 0.9, y: 0.0, length: 1.0, width: 0.8, max_height: 0.04,
          cell: 0.02, smoothing: 3, seed: 1, perceived: true}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
goal: null   # computed: 0.3 m beyond the far end of the last feature (sim_robot/scenarios.py)
heightmap: {x_min: -0.5, x_max: 2.5, y_min: -0.5, y_max: 0.5, resolution: 0.02}
