# HIL: the demo's scripted mission, shortened, in real time: three drones take off,
# assemble, fly a 3 m line, cf2 goes dead 3 s into it, cf1 and cf3 reshape and finish the
# line, then everyone lands. Run with --exit-when-done --report; the tests add
# `--set control.socket=<temp dir>/control.sock`.

radios:
  - { id: 0, driver: mock }

drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [1.0, 0.0, 0.0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [-0.5, 0.866, 0.0] }
  - { name: cf3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [-0.5, -0.866, 0.0] }

formation:
  shape: polygon
  d_max: 1.0
  d_min: 0.5

trajectory:
  start: [0, 0, 0.5]
  yaw: path_facing
  max_speed: 0.5
  max_accel: 1.0
  segments:
    - line: { length: 3 }

mission:
  landing: in_place                   # flat formation: straight down from the slots
  takeoff_height: 0.5
  min_drones: 2
  script:
    - takeoff
    - assemble
    - go
    - do: fault             # 3 s into the line: cf2 is heard no more
      after_s: 3.0
      drone: cf2
      fault: dead
    - land                  # when the line is finished

simulation:
  realtime: true
  seed: 1
