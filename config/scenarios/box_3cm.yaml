name: box_3cm
description: >
  The paper's robustness test (V.A, Fig. 4): a board across the walking path,
  NOT perceived (the heightmap shows flat ground). Height parameter:
  --obstacle-height H (= features.obstacle.height).
floor: {z: 0.0, slope_deg: 0.0, perceived: true}
features:
  obstacle: {type: box, x: 0.35, y: 0.0, length: 0.10, width: 1.0, height: 0.03,
             base: 0.0, yaw_deg: 0.0, perceived: false}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
goal: null   # computed: 0.3 m beyond the far end of the last feature (sim_robot/scenarios.py)
heightmap: {x_min: -0.5, x_max: 2.5, y_min: -0.5, y_max: 0.5, resolution: 0.02}
