name: flat
description: Flat perceived ground.
floor: {z: 0.0, slope_deg: 0.0, perceived: true}
features: {}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
goal: {x: 1.6, y: 0.0, yaw_deg: 0.0}   # no feature: 1.6 m straight ahead
heightmap: {x_min: -0.5, x_max: 2.5, y_min: -0.5, y_max: 0.5, resolution: 0.02}
