# A 0.12 m platform to step onto (and off again).
name: platform
description: One 0.12 m platform, 0.8 m deep and 1.2 m wide.
floor: {x: [-1.0, 6.0], y: [-2.0, 2.0]}
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 3.5, y: 0.0, yaw: 0.0}
camera: {height: 1.6, pitch: 0.65, speed: 0.25, rate: 30, path: [[0.0, 0.0, 0.0], [0.8, 0.0, 0.0]]}
objects:
  - {type: platform, name: platform, centre: [1.8, 0.0], size: [0.80, 1.20, 0.12], color: [0.35, 0.55, 0.80]}
