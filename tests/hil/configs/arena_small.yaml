# HIL: the demo's 17 m loop (config/examples/demo.yaml) in a room too small for it: the
# loop reaches x = 6 and the triangle's slots 1 m beyond; the wall x = 6 with a margin of
# 0.3 leaves 5.7. --check-config and --dry-run name the first reference outside; flown, the
# assembly is refused with that reason and what flies lands.

radios:
  - { id: 0, driver: mock }

drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, -1, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0, 0, 0] }
  - { name: cf3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [0, 1, 0] }

formation:
  shape: polygon
  d_max: 1.0
  d_min: 0.5

trajectory:
  yaw: path_facing
  max_speed: 0.5
  waypoints:
    - [0, 0, 1.0]
    - [4, 0, 1.0]
    - [6, 2, 1.0]
    - [6, 5, 1.0]
    - [3, 6, 1.0]
    - [0, 4, 1.0]

mission:
  script: [takeoff, assemble, go, land]

arena:
  min: [-2, -2, 0]
  max: [6, 7.5, 3]
  margin: 0.3

simulation:
  realtime: false
