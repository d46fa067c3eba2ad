# HIL: six simulated Crazyflies on three mock dongles, two each, in real time. Link ids
# are numbered per dongle, so every dongle has a link 0 and a link 1: a fault on one
# dongle's second drone must be pinned on that drone, not on another dongle's link 1.
# The tests add `--set control.socket=<temp dir>/control.sock`.
#
# A hexagon of side 1.2 m around the VC's start [0, 0, 0.6]; drones start in a row.

radios:
  - { id: 0, driver: mock }
  - { id: 1, driver: mock }
  - { id: 2, driver: mock }

drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, -2.5, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0, -1.5, 0] }
  - { name: cf3, uri: radio://1/85/2M/E7E7E7E703, initial_position: [0, -0.5, 0] }
  - { name: cf4, uri: radio://1/85/2M/E7E7E7E704, initial_position: [0, 0.5, 0] }
  - { name: cf5, uri: radio://2/90/2M/E7E7E7E705, initial_position: [0, 1.5, 0] }
  - { name: cf6, uri: radio://2/90/2M/E7E7E7E706, initial_position: [0, 2.5, 0] }

formation:
  shape: polygon
  side: 1.2
  d_max: 1.5
  d_min: 0.5

trajectory:
  start: [0, 0, 0.6]
  yaw: path_facing
  max_speed: 0.5
  max_accel: 1.0
  segments:
    - line: { length: 6 }

mission:
  landing: in_place                   # a flat hexagon: straight down from its slots
  takeoff_height: 0.6
  min_drones: 2

simulation:
  realtime: true
  seed: 3
