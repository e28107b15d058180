name: course
description: >
  Demo course: flat perceived ground with scattered UNPERCEIVED blocks of
  2-4 cm along the path (seeded), invisible in the heightmap.
floor: {z: 0.0, slope_deg: 0.0, perceived: true}
features:
  obstacles: {type: scatter, seed: 7, count: 12, x_range: [0.3, 2.0], y_range: [-0.15, 0.15],
              height_range: [0.02, 0.04], size_range: [0.05, 0.10], perceived: false}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
# 0.3 m beyond the far end of the last block (x = 2.071), 0.3 m to the left and turned by
# 45 deg: the demo's walk needs a turn (issue 13); LG-F/ID lockstep seeds 0-9 reach it.
goal: {x: 2.38, y: 0.3, yaw_deg: 45.0}
heightmap: {x_min: -0.5, x_max: 2.7, y_min: -0.5, y_max: 0.5, resolution: 0.02}
