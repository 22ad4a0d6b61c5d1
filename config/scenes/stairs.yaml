# Four steps of 0.12 m rise and 0.30 m run (foot 0.26 m), 1.0 m wide, up a solid flight.
name: stairs
description: Four-step stairs, 0.12 m rise, 0.30 m run.
floor: {x: [-1.0, 6.0], y: [-2.0, 2.0]}
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 2.6, y: 0.0, yaw: 0.0}
camera: {height: 1.6, pitch: 0.65, speed: 0.25, rate: 30, path: [[0.0, 0.0, 0.0], [0.7, 0.0, 0.0]]}
objects:
  - {type: stairs, name: stairs, origin: [1.5, 0.0], yaw: 0.0, count: 4, rise: 0.12, run: 0.30, width: 1.0, color: [0.70, 0.65, 0.55]}
