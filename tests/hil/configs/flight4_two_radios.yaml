# HIL: four simulated Crazyflies on two mock dongles (cf1, cf2 on radio 0; cf3, cf4 on
# radio 1), in real time. Unplugging radio 0 loses two drones at once; min_drones 2 lets
# the other two fly on. The tests add `--set control.socket=<temp dir>/control.sock`.
#
# A square of radius 1.0 m around the VC's start [0, 0, 0.5]; each drone sits under its
# slot.

radios:
  - { id: 0, driver: mock }
  - { id: 1, driver: mock }

drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [1.0, 0.0, 0.0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0.0, 1.0, 0.0] }
  - { name: cf3, uri: radio://1/90/2M/E7E7E7E703, initial_position: [-1.0, 0.0, 0.0] }
  - { name: cf4, uri: radio://1/90/2M/E7E7E7E704, initial_position: [0.0, -1.0, 0.0] }

formation:
  shape: polygon
  d_max: 1.0
  d_min: 0.5

trajectory:
  start: [0, 0, 0.5]
  yaw: path_facing
  max_speed: 0.5
  max_accel: 1.0
  segments:
    - line: { length: 4 }

mission:
  landing: in_place                   # flat formation: straight down from the slots
  takeoff_height: 0.5
  min_drones: 2

simulation:
  realtime: true
  seed: 2
