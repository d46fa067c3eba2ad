# HIL: motion capture. Five drones on two dongles fly a pentagon along a 4 m line with
# their positions from the mock mocap (100 Hz, 1 mm, 5 ms, over the plain UDP input on
# loopback); 3 s into the line the mocap loses cf4 (radio 1, not the first of its dongle)
# for 1 s: it is landed where it is, the others reshape and finish. The tests add
# `--set control.socket=...`; the port 0 lets the system pick one, which the mock mocap
# then sends to.

radios:
  - { id: 0, driver: mock }
  - { id: 1, driver: mock }

drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [1.2, 0.0, 0.0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0.37, 1.14, 0.0] }
  - { name: cf3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [-0.97, 0.71, 0.0] }
  - { name: cf4, uri: radio://1/90/2M/E7E7E7E704, initial_position: [-0.97, -0.71, 0.0] }
  - { name: cf5, uri: radio://1/90/2M/E7E7E7E705, initial_position: [0.37, -1.14, 0.0] }

formation:
  shape: polygon
  d_max: 1.5
  d_min: 0.5

trajectory:
  start: [0, 0, 0.8]
  yaw: path_facing
  max_speed: 0.5
  max_accel: 1.0
  segments:
    - line: { length: 4 }

mission:
  landing: in_place
  takeoff_height: 0.8
  min_drones: 3
  script:
    - takeoff
    - assemble
    - go
    - do: fault             # 3 s into the line the mocap loses cf4 for a second
      after_s: 3.0
      drone: cf4
      fault: occluded
      value: 1.0
    - land

positioning:
  source: external
  mocap:
    listen: 127.0.0.1:0

simulation:
  seed: 1
