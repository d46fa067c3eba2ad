# HIL: three simulated Crazyflies on the mock radio, in real time, a short flight.
# The tests add `--set control.socket=<temp dir>/control.sock` (and a few more --set).
#
# Each drone sits on the ground under its slot of the triangle (radius 1.0 m around the
# VC's start [0, 0, 0.5], drone 0 in front), so assembling is short. Take-off to 0.5 m
# (~1.9 s), a 3 m line at 0.5 m/s (~6.8 s), landing (~2.5 s): about 15 s from start to
# landed.

radios:
  - { id: 0, driver: mock }

drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [1.0, 0.0, 0.0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [-0.5, 0.866, 0.0] }
  - { name: cf3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [-0.5, -0.866, 0.0] }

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
    - line: { length: 3 }

mission:
  landing: in_place                   # flat formation: straight down from the slots
  takeoff_height: 0.5
  min_drones: 2

simulation:
  realtime: true
  seed: 1
