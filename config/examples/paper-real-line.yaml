# Paper real-flight experiment "linear trajectory" (Pita-Romero et al., Sec. IV-C, Table III,
# first rows): two Crazyflies in a line 1 m apart, the VC between them; once positioned, the
# swarm turns to face the path and flies a 3 m straight line.
#
#   flockd --config config/examples/paper-real-line.yaml --runs 10 --seed 1 --exit-when-done \
#          --report out/paper-real-line.json [--set stream.setpoint=position]
#
# What the paper did: real Crazyflie 2.1s through Aerostack2 (position references), indoors
# with external positioning; one flight reported (Table III). Its speed is not given; its
# figures' colour maps reach about 0.5 m/s.
#
# What differs: flockd flies this in its simulator (mock radio, simulated Crazyflies with
# the firmware's PID gains, 2 mm position noise), not on real drones, and ten runs; so the
# real flight's disturbances (air, battery, positioning) are missing and flockd's numbers
# are those of the method, not of a lab. The formation is a lateral line (drone0 on the
# right, drone1 on the left); the VC starts facing +y (start_yaw 90) and the path runs along
# +x, so flockd inserts the turn to face the path (-90 deg) before the line, as the paper's
# swarm did; max_speed 0.5 m/s.
# Bands for the CI test (tests/hil_results): paper-real-line.bands.json, next to this file.

radios:
  - { id: 0, driver: mock }

drones:
  - { name: drone0, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0.5, -1, 0] }
  - { name: drone1, uri: radio://0/80/2M/E7E7E7E702, initial_position: [-0.5, -1, 0] }

formation:
  shape: line
  axis: lateral
  spacing: 1.0                        # 1 m apart, the VC in the middle
  d_max: 1.0
  d_min: 0.5

trajectory:
  yaw: path_facing
  max_speed: 0.5
  max_accel: 1.0
  max_yaw_rate: 45
  start: [0, 0, 1.0]
  start_yaw: 90                       # facing +y: the swarm turns to face the path first
  waypoints: [[0, 0, 1.0], [3, 0, 1.0]]

mission:
  landing: in_place                   # a flat formation lands under its slots, as the paper's did
  min_drones: 2
  script:
    - takeoff
    - assemble
    - go
    - land

simulation:
  seed: 1
