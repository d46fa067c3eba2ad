# flockd demo: three Crazyflies on the mock radio fly a triangle around a 17 m loop. The
# script flies it unattended: 40 % of the way round cf2 goes dead, and cf1 and cf3 reshape
# and finish the loop.
#
#   flockd --config config/examples/demo.yaml --check-config
#   flockd --config config/examples/demo.yaml --dry-run     # the planned durations
#   flockd --config config/examples/demo.yaml --exit-when-done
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
    - [6, 5, 1.0]
    - [3, 6, 1.0]
    - [0, 4, 1.0]

mission:
  min_drones: 2                       # one drone may be lost; with a second, the others land
  script:
    - takeoff
    - assemble
    - go                              # the trajectory takes 36.1 s (flockd --dry-run)
    - do: fault                       # 14.4 s into it (40 %): cf2 is heard no more, its link
      after_s: 14.4                   # goes LOST and the other two reshape; 21.7 s remain
      drone: cf2
      fault: dead
    - land                            # when the trajectory is finished

simulation:
  seed: 1
