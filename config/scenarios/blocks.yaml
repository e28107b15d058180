name: blocks
description: >
  A terrain board of perceived square blocks (6 cm side, seeded heights 2-6 cm),
  20 x 9 blocks over x = 0.31 .. 1.51, y = -0.27 .. 0.27, like the LittleDog
  program's terrain boards: the feet (8 cm steps, 15 cm apart) land on blocks of
  different heights. The block edges sit between the heightmap's 2 cm grid points.
floor: {z: 0.0, slope_deg: 0.0, perceived: true}
features:
  board: {type: blocks, x: 0.31, y: 0.0, length: 1.20, width: 0.54, cell: 0.06, base: 0.0,
          height_range: [0.02, 0.06], seed: 3, perceived: true}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
goal: null   # computed: 0.3 m beyond the board's far end (sim_robot/scenarios.py)
heightmap: {x_min: -0.5, x_max: 2.5, y_min: -0.5, y_max: 0.5, resolution: 0.02}
