# fuzz_control's flight: three simulated Crazyflies on one mock radio (tests/hil/configs/
# flight3.yaml without the real-time and HIL settings). Each drone sits under its slot of the
# triangle, so assembling is short; take-off to 0.5 m, a 3 m line at 0.5 m/s: a whole flight
# fits in the harness's 40 s of simulated time per input. The e-stop watchdog is on, so its
# broadcasts are on the air too.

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
  takeoff_height: 0.5
  min_drones: 2

health:
  estop_watchdog: true

simulation:
  seed: 1
