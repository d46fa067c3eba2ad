# The demo's loop in a netted lab of 9 m x 9 m x 3 m with a pillar and a table:
#
#   flockd --config config/examples/arena.yaml --check-config
#   flockd --config config/examples/arena.yaml --dry-run
#
# docs/configuration.md, "Arena", describes every key.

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
  max_speed: 0.5
  waypoints:
    - [0, 0, 1.0]
    - [4, 0, 1.0]
    - [6, 2, 1.0]
    - [6, 5, 1.0]
    - [3, 6, 1.0]
    - [0, 4, 1.0]

arena:
  min: [-2, -2.5, 0]                # the net's corners, m; min.z is the floor
  max: [8, 7.5, 3]
  margin: 0.3                       # kept from the walls, the ceiling and every obstacle
  obstacles:
    - { name: pillar, kind: cylinder, center: [3.2, 3.0], radius: 0.15 }  # floor to ceiling
    - { name: table, kind: box, min: [-1.8, 5.5, 0], max: [-0.8, 7.0, 0.75] }
