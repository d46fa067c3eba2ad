# Paper experiment "Dynamic Formation" (Pita-Romero et al., Sec. IV-B.3, Fig. 8): four drones
# in a 2 m square fly a straight line; one drone fails and the others become a 2 m
# equilateral triangle of three without stopping. The paper reports the reconfiguration
# took "around 1.5 s"; it has no table for this experiment.
#
#   flockd --config config/examples/paper-dynamic.yaml --runs 10 --seed 1 --exit-when-done \
#          --report out/paper-dynamic.json [--set stream.setpoint=position]
#
# What the paper did: the failure was simulated and the reconfiguration was started by hand
# ("done manually"); the failed drone was P_3 (here drone3). The line's length and speed are
# not given.
#
# What differs: here the failure is injected, not commanded: 12 s into the trajectory the
# mock radio stops hearing drone3 (`fault: dead`), its link goes DEGRADED after 0.1 s and
# LOST after health.lost_after_s = 0.3 s (the default), flockd detaches it and the other
# three move to the polygon's slots for three drones (side kept at 2 m), keeping d_min at
# every instant and out of the keep-out sphere around drone3's last position, while the VC
# flies on. The reshape is planned within mission.transition's limits (relative speed
# 2 m/s, acceleration 4 m/s^2). The polygon puts drone 0 in front, so the square flies
# corner first (a diamond); the triangle comes out in the orientation flockd's reshape finds
# quickest clear of the keep-out (a vertex to the left, where drone1 already is), not
# necessarily vertex first as the paper's. The line is 15 m at 0.5 m/s (the paper's
# slowest linear speed). Separation metrics are over the whole steady window: the square's
# 2 m and 2.83 m pairs before the fault, the triangle's 2 m after it.
# Bands for the CI test (tests/hil_results): paper-dynamic.bands.json, next to this file.

radios:
  - { id: 0, driver: mock }

drones:
  - { name: drone0, uri: radio://0/80/2M/E7E7E7E701, initial_position: [-2, 0, 0] }
  - { name: drone1, uri: radio://0/80/2M/E7E7E7E702, initial_position: [-2, 1, 0] }
  - { name: drone2, uri: radio://0/80/2M/E7E7E7E703, initial_position: [-3, 0, 0] }
  - { name: drone3, uri: radio://0/80/2M/E7E7E7E704, initial_position: [-2, -1, 0] }

formation:
  shape: polygon
  side: 2.0                           # 2 m square of four; 2 m triangle of three
  d_max: 1.5                          # the square's corners are 1.414 m from the VC
  d_min: 0.5

trajectory:
  yaw: path_facing
  max_speed: 0.5
  max_accel: 1.0
  waypoints: [[0, 0, 1.0], [15, 0, 1.0]]

health:
  lost_after_s: 0.3                   # detect the failure in 0.3 s (the default)

mission:
  landing: in_place                   # a flat formation lands under its slots, as the paper's did
  min_drones: 3                       # the triangle; with a second failure, land
  keep_out_radius: 0.6
  script:
    - takeoff
    - assemble
    - go                              # 15 m at 0.5 m/s: about 31 s
    - do: fault                       # 12 s into the line drone3 is heard no more
      after_s: 12.0
      drone: drone3
      fault: dead
    - land                            # when the trajectory is finished

simulation:
  seed: 1
