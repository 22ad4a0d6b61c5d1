# Paper §5.2.2: a cluttered, unknown environment. Boxes, cylinders, a ball and a low bar scattered
# over 6 m x 3 m; a corridor about 0.7 m wide along y = 0 stays walkable, crossed by the low bar
# (7 cm) and a low box (6 cm) that the robot steps over.
name: cluttered_course
description: Boxes, cylinders, a low bar and a ball in a 6 m x 3 m area with a walkable corridor.
floor: {x: [-1.0, 8.0], y: [-2.5, 2.5]}
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 6.3, y: 0.0, yaw: 0.0}
camera: {height: 1.6, pitch: 0.65, speed: 0.3, rate: 30, path: [[0.0, 0.0, 0.0], [2.0, 0.05, 0.0], [4.0, -0.05, 0.0]]}
objects:
  - {type: box, name: crate_a, centre: [1.2, 0.75], size: [0.40, 0.40, 0.30], yaw: 0.3}
  - {type: box, name: crate_b, centre: [2.0, -0.80], size: [0.50, 0.30, 0.20], yaw: -0.4}
  - {type: cylinder, name: bin_a, centre: [2.6, 0.65], radius: 0.10, length: 0.50}
  - {type: cylinder, name: post, centre: [1.7, -1.2], radius: 0.05, length: 0.80}
  - {type: cylinder, name: low_bar, centre: [3.2, 0.0], axis: [0.0, 1.0, 0.0], radius: 0.035, length: 1.0, color: [0.85, 0.75, 0.20]}
  - {type: box, name: low_box, centre: [3.9, -0.45], size: [0.30, 0.30, 0.06], yaw: 0.2}
  - {type: cylinder, name: bin_b, centre: [4.5, 0.85], radius: 0.15, length: 0.40}
  - {type: sphere, name: ball, centre: [5.0, -0.9], radius: 0.12}
  - {type: box, name: crate_c, centre: [5.6, 0.80], size: [0.60, 0.40, 0.45], yaw: 0.1}
  - {type: box, name: board, centre: [6.2, -1.1], size: [0.80, 0.30, 0.03], yaw: -0.2}
