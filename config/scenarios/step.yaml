name: step
description: A perceived 5 cm step up onto a 0.6 m platform and down again.
floor: {z: 0.0, slope_deg: 0.0, perceived: true}
features:
  platform: {type: box, x: 0.75, y: 0.0, length: 0.6, width: 1.0, height: 0.05,
             base: 0.0, yaw_deg: 0.0, perceived: true}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
goal: null   # computed: 0.3 m beyond the far end of the last feature (sim_robot/scenarios.py)
heightmap: {x_min: -0.5, x_max: 2.5, y_min: -0.5, y_max: 0.5, resolution: 0.02}
