name: gap
description: >
  Two perceived platforms (top at z = 0) with a 10 cm gap between x = 0.35 and
  0.45; the pit floor is 20 cm below.
floor: {z: -0.2, slope_deg: 0.0, perceived: true}
features:
  near: {type: box, x: -0.4, y: 0.0, length: 1.5, width: 1.0, height: 0.2,
         base: -0.2, yaw_deg: 0.0, perceived: true}
  far: {type: box, x: 1.45, y: 0.0, length: 2.0, width: 1.0, height: 0.2,
        base: -0.2, yaw_deg: 0.0, perceived: true}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
heightmap: {x_min: -0.5, x_max: 2.5, y_min: -0.5, y_max: 0.5, resolution: 0.02}
