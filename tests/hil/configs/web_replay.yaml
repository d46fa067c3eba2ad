# HIL: the flight the replay test (tests/hil/test_web.py, WebReplayTest) records and then
# plays back in flockd-view. The same six drones, room and hexagon as web.yaml, flown by a
# script on the simulated clock (fast, the same every run): take off, assemble, fly 3 m;
# 2 s into the line cf5 (radio 1, not first) goes dead, the five others reshape and finish;
# land. The test adds `--set recording.path=...` and runs it with --exit-when-done.

radios:
  - { id: 0, driver: mock }
  - { id: 1, driver: mock }

drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, -2.5, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0, -1.5, 0] }
  - { name: cf3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [0, -0.5, 0] }
  - { name: cf4, uri: radio://1/90/2M/E7E7E7E704, initial_position: [0, 0.5, 0] }
  - { name: cf5, uri: radio://1/90/2M/E7E7E7E705, initial_position: [0, 1.5, 0] }
  - { name: cf6, uri: radio://1/90/2M/E7E7E7E706, initial_position: [0, 2.5, 0] }

formation:
  shape: polygon
  side: 1.2
  d_max: 1.5
  d_min: 0.5

trajectory:
  start: [0, 0, 0.6]
  yaw: path_facing
  max_speed: 0.5
  max_accel: 1.0
  segments:
    - line: { length: 3 }

mission:
  landing: in_place
  takeoff_height: 0.6
  min_drones: 2
  script:
    - takeoff
    - assemble
    - go
    - do: fault
      after_s: 2.0
      drone: cf5
      fault: dead
    - land

arena:
  min: [-3, -4, 0]
  max: [9, 4, 3]
  margin: 0.3
  obstacles:
    - { name: pillar, kind: cylinder, center: [3.0, 3.2], radius: 0.2 }
    - { name: table, kind: box, min: [6.5, -3.6, 0], max: [7.5, -2.8, 0.75] }

simulation:
  realtime: false
  seed: 5
