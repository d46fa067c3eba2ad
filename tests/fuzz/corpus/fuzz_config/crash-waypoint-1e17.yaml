# flockd demo: three Crazyflies on the mock radio fly a triangle around a 17 m loop.
#
#   flockd --config config/examples/demo.yaml --check-config
#   flockd --config config/examples/demo.yaml
#
# Every key left out keeps its default; config/examples/reference.yaml lists them all.

radios:
  - { id: 0, driver: mock }          # simulated Crazyradio and Crazyflies, no hardware

drones:                               # on the ground, 1 m apart, under the start of the path
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, -1, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0, 0, 0] }
  - { name: cf3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [0, 1, 0] }

formation:
  shape: polygon                      # a triangle of radius d_max around the virtual centroid
  d_max: 1.0
  d_min: 0.5

trajectory:
  yaw: path_facing                    # the formation turns with the path
  max_speed: 0.5
  waypoints:                          # a loop of about 17 m; the VC starts at the first point
    - [0, 0, 1.0]
    - [4, 0, 1.0]
    - [6, 2, 1.0]
    - [6, 99999999999999995, 1.0]
    - [3, 6, 1.0]
    - [0, 4, 1.0]

simulation:
  seed: 1
