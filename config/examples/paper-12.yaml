# Paper experiment "Scalability of the algorithm" (Pita-Romero et al., Sec. IV-B.4): twelve
# drones fly one formation along a 3D trajectory. The paper shows it only in its video; it
# gives no geometry, trajectory or table.
#
#   flockd --config config/examples/paper-12.yaml --runs 10 --seed 1 --exit-when-done \
#          --report out/paper-12.json [--set stream.setpoint=position]
#
# What is flown here: two stacked hexagons (formation `layers`: 2 layers of a 6-drone
# polygon of side 1.5 m, 1 m apart: the lower layer 0.5 m below the VC, the upper 0.5 m
# above), path-facing along one turn of a climbing helix (radius 4 m, 1.5 m of climb: about
# 25 m of 3D path) at 1 m/s. Twelve drones on two mock Crazyradios, six per dongle on their
# own channels (80 and 90), as a lab would split them so that each dongle streams to six
# drones at 100 Hz. They start on the ground in two rows of six, 1 m apart, behind the
# start, and assemble into the two layers.
#
# What differs: everything about the set-up is flockd's choice, since the paper gives none;
# the point, as in the paper, is that one VC trajectory and one geometry fly all twelve.
# Landing: the lower layer descends first; an upper drone waits until the one under it is
# down. (flockd --dry-run's simpler plan lands everyone at once and so reports this
# formation's landing as infeasible; the mission does not.)
# Bands for the CI test (tests/hil_results): paper-12.bands.json, next to this file.

radios:
  - { id: 0, driver: mock }
  - { id: 1, driver: mock }

drones:                               # six per dongle
  - { name: drone0, uri: radio://0/80/2M/E7E7E7E700, initial_position: [-4, -2.5, 0] }
  - { name: drone1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [-4, -1.5, 0] }
  - { name: drone2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [-4, -0.5, 0] }
  - { name: drone3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [-4, 0.5, 0] }
  - { name: drone4, uri: radio://0/80/2M/E7E7E7E704, initial_position: [-4, 1.5, 0] }
  - { name: drone5, uri: radio://0/80/2M/E7E7E7E705, initial_position: [-4, 2.5, 0] }
  - { name: drone6, uri: radio://1/90/2M/E7E7E7E706, initial_position: [-5, -2.5, 0] }
  - { name: drone7, uri: radio://1/90/2M/E7E7E7E707, initial_position: [-5, -1.5, 0] }
  - { name: drone8, uri: radio://1/90/2M/E7E7E7E708, initial_position: [-5, -0.5, 0] }
  - { name: drone9, uri: radio://1/90/2M/E7E7E7E709, initial_position: [-5, 0.5, 0] }
  - { name: drone10, uri: radio://1/90/2M/E7E7E7E70A, initial_position: [-5, 1.5, 0] }
  - { name: drone11, uri: radio://1/90/2M/E7E7E7E70B, initial_position: [-5, 2.5, 0] }

formation:
  shape: layers
  layers: 2
  layer_spacing: 1.0
  layer_shape: polygon
  side: 1.5                           # a hexagon of side 1.5 m (radius 1.5 m) in each layer
  d_max: 2.0                          # every slot is 1.58 m from the VC
  d_min: 0.5

trajectory:
  yaw: path_facing
  max_speed: 1.0
  max_accel: 1.0
  start: [0, 0, 1.5]
  start_yaw: 0
  segments:
    - helix: { radius: 4.0, turns: 1, climb: 1.5 }

mission:
  min_drones: 12
  script:
    - takeoff
    - assemble
    - go
    - land                            # lower layer first, then the upper one

simulation:
  seed: 1
