name: barrier
description: >
  A perceived barrier across the path, 8 cm high and 8 cm thick (x = 0.41 .. 0.49),
  like the LittleDog program's jersey barriers: the robot climbs over it, front legs
  up, trunk up and forward, hind legs up; its top is wide enough to step on.
  Height parameter: features.barrier.height.
floor: {z: 0.0, slope_deg: 0.0, perceived: true}
features:
  barrier: {type: box, x: 0.45, y: 0.0, length: 0.08, width: 1.2, height: 0.08,
            base: 0.0, yaw_deg: 0.0, perceived: true}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
goal: null   # computed: 0.3 m beyond the barrier's far face (sim_robot/scenarios.py)
heightmap: {x_min: -0.5, x_max: 2.5, y_min: -0.5, y_max: 0.5, resolution: 0.02}
