# HIL, SITL tier: three Crazyflies over udp:// as CrazySim serves them (here flockd-sitl
# serves them: the real firmware on flockd's physics), flying the HIL line: take off,
# assemble, 3 m, land. The tests replace the ports with free ones.

radios:
  - { id: 0, driver: udp }

drones:
  - { name: cf1, uri: "udp://127.0.0.1:19850", initial_position: [1.0, 0.0, 0.0] }
  - { name: cf2, uri: "udp://127.0.0.1:19851", initial_position: [-0.5, 0.866, 0.0] }
  - { name: cf3, uri: "udp://127.0.0.1:19852", initial_position: [-0.5, -0.866, 0.0] }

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
  landing: in_place
  takeoff_height: 0.5
  min_drones: 3
  script:
    - takeoff
    - assemble
    - go
    - land
