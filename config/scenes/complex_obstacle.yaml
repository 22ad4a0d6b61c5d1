# Paper §5.1.2: stepping over a complex-shaped obstacle (about 0.2 m deep, 0.5 m wide, 0.105 m
# high), given as a triangle mesh. The walk crosses it at x = 1.5 m.
name: complex_obstacle
description: Irregular obstacle (OBJ mesh) to step over.
floor: {x: [-1.0, 6.0], y: [-2.0, 2.0]}
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 3.0, y: 0.0, yaw: 0.0}
camera: {height: 1.6, pitch: 0.65, speed: 0.25, rate: 30, path: [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]}
objects:
  - {type: mesh, name: obstacle, file: meshes/complex_obstacle.obj, position: [1.5, 0.0], yaw: 0.1, color: [0.80, 0.45, 0.20]}
