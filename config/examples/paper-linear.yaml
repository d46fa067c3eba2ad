# Paper experiment "Linear Trajectory" (Pita-Romero et al., Sec. IV-B.1, Table I): three
# drones keep a triangle around the virtual centroid (VC) along a 15 m straight line, ten
# simulated runs at each of 0.5, 1 and 2 m/s.
#
#   flockd --config config/examples/paper-linear.yaml --runs 10 --seed 1 --exit-when-done \
#          --report out/paper-linear.json [--set trajectory.max_speed=1.0] \
#          [--set stream.setpoint=position]
#
# What the paper did: Crazyflie 2.1 in Aerostack2's dynamic-model simulator, position
# references streamed by Aerostack2, a polynomial trajectory for the VC. Its prose says "an
# equilateral triangle, 2 m side, 1.414 m from the VC", but its measured separations
# (drone1-drone2 2.02 m, drone0-drone1/drone2 2.21-2.31 m; Table I) and cohesions (drone0
# nearer the VC than the other two) fit an isosceles triangle: drone0 1 m ahead of the VC,
# drone1 and drone2 1 m behind it and 1 m to either side (1.414 m from the VC, 2 m apart,
# sqrt(5) = 2.236 m from drone0). That is the geometry flown here, as explicit offsets.
#
# What differs: flockd's own simulated Crazyflies (firmware PID gains) on the mock radio, at
# 100 Hz, with the simulator's truth as the measured state (as the paper's simulator); the
# VC flies flockd's jerk-limited profile (max_accel 1 m/s^2) instead of Aerostack2's
# polynomial; the metrics window is flockd's steady-state window (from 1 s after `go` to the
# end of the trajectory), the paper "prunes" take-off, landing and set-up by hand. The
# speed is swept with --set trajectory.max_speed; both setpoint kinds are run: position
# (as the paper streamed them) and full_state (flockd's feed-forward, the default).
# Bands for the CI test (tests/hil_results): paper-linear.bands.json, next to this file.

radios:
  - { id: 0, driver: mock }

drones:                               # on the ground 1 m apart, behind the start of the line
  - { name: drone0, uri: radio://0/80/2M/E7E7E7E701, initial_position: [-2, 0, 0] }
  - { name: drone1, uri: radio://0/80/2M/E7E7E7E702, initial_position: [-2, 1, 0] }
  - { name: drone2, uri: radio://0/80/2M/E7E7E7E703, initial_position: [-2, -1, 0] }

formation:
  shape: offsets                      # slots in the VC frame: x forward, y left
  offsets:
    - [1.0, 0.0, 0.0]                 # drone0, ahead of the VC
    - [-1.0, 1.0, 0.0]                # drone1, behind on the left
    - [-1.0, -1.0, 0.0]               # drone2, behind on the right
  d_max: 1.5                          # the rear slots are 1.414 m from the VC
  d_min: 0.5

trajectory:
  yaw: path_facing
  max_speed: 0.5                      # swept: 0.5, 1, 2 m/s
  max_accel: 1.0
  waypoints: [[0, 0, 1.0], [15, 0, 1.0]]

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
