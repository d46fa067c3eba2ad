# Paper real-flight experiment "z-axis rotation" (Pita-Romero et al., Sec. IV-C, Table III,
# last rows): three Crazyflies in a line 1 m apart, the VC at the middle drone (drone1); the
# formation turns in place 120 deg counter-clockwise, then 90 deg clockwise.
#
#   flockd --config config/examples/paper-real-rotation.yaml --runs 10 --seed 1 \
#          --exit-when-done --report out/paper-real-rotation.json [--set stream.setpoint=position]
#
# What the paper did: real Crazyflie 2.1s through Aerostack2 (position references), one
# flight (Table III). Its rotation rate is not given; the colour map of its Fig. 12 spans
# 0-0.5 m/s for drones 1 m from the centre.
#
# What differs: flockd's simulator (mock radio, simulated Crazyflies with the firmware's
# PID gains), ten runs, no real-world disturbances. The two turns are trajectory segments
# `rotate: 120` and `rotate: -90`; the VC's yaw rate is capped at 25 deg/s (the outer drones
# at 0.44 m/s, within the paper's colour map). Between the turns the VC comes to rest (every
# segment ends at rest).
# Bands for the CI test (tests/hil_results): paper-real-rotation.bands.json, next to this file.

radios:
  - { id: 0, driver: mock }

drones:
  - { name: drone0, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, -1, 0] }
  - { name: drone1, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0, 0, 0] }
  - { name: drone2, uri: radio://0/80/2M/E7E7E7E703, initial_position: [0, 1, 0] }

formation:
  shape: line
  axis: lateral
  spacing: 1.0                        # drone1 at the VC, the others 1 m either side
  d_max: 1.0
  d_min: 0.5

trajectory:
  yaw: path_facing
  max_speed: 0.5
  max_yaw_rate: 25
  max_yaw_accel: 50
  start: [0, 0, 1.0]
  start_yaw: 0
  segments:
    - rotate: 120                     # counter-clockwise
    - rotate: -90                     # clockwise

mission:
  landing: in_place                   # a flat formation lands under its slots, as the paper's did
  min_drones: 3
  script:
    - takeoff
    - assemble
    - go
    - land

simulation:
  seed: 1
