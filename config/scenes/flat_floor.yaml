# Empty floor: the floor must come out as one step surface and no obstacle may appear
# (phantom-obstacle test over 100 frames).
name: flat_floor
description: Flat floor, nothing on it.
floor: {x: [-1.0, 7.0], y: [-2.5, 2.5]}
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 4.0, y: 0.0, yaw: 0.0}
camera: {height: 1.6, pitch: 0.65, speed: 0.3, rate: 30}
objects: []
