# Paper §5.1.1 / §5.2.1: a 5 m straight walk with steps of 0.3–0.4 m. Low boards and steps lie on
# the way; all are long enough (>= 0.4 m) for a 0.26 m foot and steppable.
name: step_sequence
description: 5 m walk over low boards and steps (3–10 cm).
floor: {x: [-1.0, 7.0], y: [-2.0, 2.0]}
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 5.0, y: 0.0, yaw: 0.0}
camera: {height: 1.6, pitch: 0.65, speed: 0.3, rate: 30}
objects:
  - {type: box, name: board_1, centre: [1.0, 0.0], size: [0.40, 0.80, 0.03], steppable: true, color: [0.75, 0.55, 0.30]}
  - {type: box, name: step_1, centre: [1.9, 0.0], size: [0.45, 0.80, 0.08], steppable: true, color: [0.30, 0.50, 0.75]}
  - {type: box, name: board_2, centre: [2.9, 0.05], size: [0.60, 0.80, 0.05], yaw: 0.05, steppable: true, color: [0.70, 0.60, 0.35]}
  - {type: box, name: step_2, centre: [3.9, 0.0], size: [0.45, 0.90, 0.10], steppable: true, color: [0.35, 0.65, 0.45]}
