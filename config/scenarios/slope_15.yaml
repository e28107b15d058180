name: slope_15
description: >
  Flat ground, then a perceived 15 degree ramp up (x = 0.35 .. 0.75, 0.40 m run, so
  the whole stance stands on the incline), a 0.40 m plateau at 10.7 cm
  (0.40 tan 15 deg), and a 15 degree ramp down back to the floor (x = 1.15 .. 1.55).
floor: {z: 0.0, slope_deg: 0.0, perceived: true}
features:
  up: {type: ramp, x: 0.35, y: 0.0, length: 0.40, width: 1.2, z: 0.0, slope_deg: 15.0,
       perceived: true}
  plateau: {type: box, x: 0.95, y: 0.0, length: 0.40, width: 1.2, height: 0.1071797,
            base: 0.0, yaw_deg: 0.0, perceived: true}
  down: {type: ramp, x: 1.15, y: 0.0, length: 0.40, width: 1.2, z: 0.1071797, slope_deg: -15.0,
         perceived: true}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
goal: null   # computed: 0.3 m beyond the foot of the down ramp (sim_robot/scenarios.py)
heightmap: {x_min: -0.5, x_max: 2.5, y_min: -0.5, y_max: 0.5, resolution: 0.02}
