# Paper experiment "Curvilinear trajectory" (Pita-Romero et al., Sec. IV-B.2, Table II): the
# three-drone triangle of the linear experiment on a 20 m curve, path-facing (the formation
# turns with the path), ten simulated runs at each of 0.5, 1 and 2 m/s.
#
#   flockd --config config/examples/paper-curvilinear.yaml --runs 10 --seed 1 \
#          --exit-when-done --report out/paper-curvilinear.json \
#          [--set trajectory.max_speed=1.0] [--set stream.setpoint=position]
#
# What the paper did: Aerostack2's polynomial trajectory along a 20 m curve (its shape is not
# given; its Fig. 6 and the text put drone2 on the outside of the curve, drone1 on the
# inside), position references, Aerostack2's dynamic-model simulator. The geometry is read
# from its measured separations (Table II: drone1-drone2 2.00 m, drone0 to the others
# 2.17-2.27 m), as in paper-linear.yaml: drone0 1 m ahead of the VC, drone1 and drone2 1 m
# behind and 1 m to the left and right.
#
# What differs: the curve is one left-turning arc of radius 8 m through 143.24 deg (2.5 rad:
# 20.0 m), so that drone1 (left) is inside and drone2 (right) outside, as in the paper; the
# VC flies flockd's jerk-limited profile, whose limit covers the whole acceleration, along
# and across the path (max_accel 1 m/s^2); flockd's simulated Crazyflies on the mock radio;
# the metrics window is from 1 s after `go` to the end of the trajectory. The speed is swept
# with --set trajectory.max_speed; both setpoint kinds are run.
# Bands for the CI test (tests/hil_results): paper-curvilinear.bands.json, next to this file.

radios:
  - { id: 0, driver: mock }

drones:
  - { name: drone0, uri: radio://0/80/2M/E7E7E7E701, initial_position: [-2, 0, 0] }
  - { name: drone1, uri: radio://0/80/2M/E7E7E7E702, initial_position: [-2, 1, 0] }
  - { name: drone2, uri: radio://0/80/2M/E7E7E7E703, initial_position: [-2, -1, 0] }

formation:
  shape: offsets
  offsets:
    - [1.0, 0.0, 0.0]                 # drone0, ahead of the VC
    - [-1.0, 1.0, 0.0]                # drone1, behind on the left: inside the curve
    - [-1.0, -1.0, 0.0]               # drone2, behind on the right: outside the curve
  d_max: 1.5
  d_min: 0.5

trajectory:
  yaw: path_facing
  max_speed: 0.5                      # swept: 0.5, 1, 2 m/s
  max_accel: 1.0
  start: [0, 0, 1.0]
  start_yaw: 0
  segments:
    - arc: { radius: 8.0, angle: 143.239, climb: 0 }   # 20.0 m, turning left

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
