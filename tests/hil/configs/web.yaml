# HIL: the live view (tests/hil/test_web.py, test_web_abuse.py). Six simulated Crazyflies on
# two mock dongles (cf1-cf3 on radio 0, cf4-cf6 on radio 1; link ids are per dongle, so cf5
# is link 1 of radio 1 as cf2 is of radio 0), in real time, in a room with a pillar and a
# table beside the path. The web server is on, on an ephemeral loopback port (the tests read
# the bound address from `status` or `flockctl web-url`); its token goes to `web-token` next
# to the control socket (the tests add `--set control.socket=<temp dir>/flockd.sock`).
#
# A hexagon of side 1.2 m around the VC's start [0, 0, 0.6]; the drones start in a row
# across y. The VC flies 5 m along +x, then holds there long enough for any test's flight.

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
    - line: { length: 5 }
    - hold: 120

mission:
  landing: in_place                   # a flat hexagon: straight down from its slots
  takeoff_height: 0.6
  min_drones: 2

arena:
  min: [-3, -4, 0]
  max: [9, 4, 3]
  margin: 0.3
  obstacles:
    - { name: pillar, kind: cylinder, center: [3.0, 3.2], radius: 0.2 }
    - { name: table, kind: box, min: [6.5, -3.6, 0], max: [7.5, -2.8, 0.75] }

web:
  enabled: true
  listen: 127.0.0.1:0                 # ephemeral: every test gets its own port
  rate_hz: 10

simulation:
  realtime: true
  seed: 5
