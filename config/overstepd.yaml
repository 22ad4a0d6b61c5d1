# overstepd — default configuration.
# Relative paths below are looked up next to this file, then in $OVERSTEP_DATA_DIR, then in
# <prefix>/share/overstep of the running overstepd (/usr/share/overstep when installed).
# Every key, its type, range and default: `overstepd --print-defaults`.
# Validate a file: `overstep check-config FILE`. Keys marked reloadable apply on SIGHUP
# (systemctl reload overstepd); the others need a restart.

log:
  level: info          # trace, debug, info, warn, error, critical, off (reloadable)
  format: auto         # journal prefixes under systemd, text otherwise

http:
  address: 127.0.0.1   # local only; use 0.0.0.0 to expose /metrics to a Prometheus elsewhere
  port: 8080
  limits:
    header_bytes: 16384
    body_bytes: 65536
    idle_timeout: 5.0    # s to the first byte of a request
    header_timeout: 2.0  # s from the first byte to the complete request
    max_connections: 64  # at the limit, idle and slow connections yield their slot
    max_connections_per_address: 32

realtime:
  mlockall: true
  control_priority: 80   # SCHED_FIFO, when permitted (LimitRTPRIO in the unit)
  control_cpu: -1

systemd:
  notify: true
  watchdog: true

perception:
  enabled: true
  source: head_camera    # the simulated camera on the robot's head (walking.scene seen from
                         # robot.yaml's camera frame at the simulated posture); a recording instead:
                         # recordings/cluttered_course (TUM folder, poses from groundtruth.txt);
                         # openni2: the first camera, openni2:URI, FILE.oni
  rate: 30.0             # Hz: camera frames (or the replay rate of a recording)
  camera_scale: 1.0      # head camera image size relative to robot.yaml's
  loop: true             # a recording starts again when it ends

walking:
  enabled: true
  scene: scenes/cluttered_course.yaml   # the course the robot walks (and the head camera sees)
  world: auto            # perception: plan on what the camera saw (auto: when perception.enabled;
                         # the udp robot needs it); scene: on the scene's ground truth. The scene
                         # always judges. On perception there is no fallback: a failed or stalled
                         # perception stage leaves the robot standing (/readyz says why).
  perception_timeout: 2.0  # s without a new snapshot: perception counts as stalled
  goal: []               # [x, y, yaw] of the outbound legs; []: the scene's goal
  course: out_and_back   # turn round at each end; back_and_forth: walk back backwards
  robot: lola
  control_file: ""       # "": the robot's control.yaml (gains, cost weights, evaluation)
  evaluate: true         # infeasible steps are never run (replanned around, or the robot stops)
  method: ""             # predictive optimisation of every step: loc, par, nul, com (""): the
                         # control file's optimization.method
  realtime: true         # SCHED_FIFO control thread when permitted
  pause: 1.0             # s standing between legs
  retry_delay: 2.0       # s after a leg failed to plan or stopped safely
  hardware:
    backend: sim         # sim: the simulated servo; udp: the robot over control/UDP_PROTOCOL.md;
                         # mujoco: the robot in a physics simulation of walking.scene
    robot_address: 127.0.0.1   # udp: where the robot listens
    robot_port: 50100
    local_address: 0.0.0.0     # udp: where its state packets arrive
    local_port: 50101
    watchdog_timeout: 0.02     # s: older state holds the last posture
    estop_timeout: 0.1         # s: older state latches the e-stop (reset: POST /api/reset, then the robot)
    activation_timeout: 1.0    # s: udp activation waits this long for the robot's first state

dashboard:
  enabled: true          # the page at /, the Foxglove WebSocket stream on this port, commands
  rate: 30.0             # Hz of the robot, costs and balance channels
  token: ""              # command token; "": the token file (created at first start, mode 0600)
  allowed_origins: []    # pages of other sites that may connect, e.g. ["https://app.foxglove.dev"]
  mcap: ""               # record every channel to this MCAP file; "": no recording
  recordings: ""         # folder of MCAP files the page can replay; "": the folder of mcap
  cloud_points: 3000     # points of the decimated depth cloud (/perception/depth), at most
  cloud_rate: 5.0        # Hz of the depth cloud and the camera frustum
