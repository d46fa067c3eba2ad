# HIL: firmware parameters at every level on four simulated Crazyflies on two mock dongles
# (cf1, cf2 on radio 0; cf3, cf4 on radio 1), in real time: written and read back at
# connect, then a short scripted flight. Run with --exit-when-done --report; the tests add
# `--set control.socket=<temp dir>/control.sock`.
#
#   all drones:      locSrv.extPosStdDev 0.001, and stabilizer.controller 2 (Mellinger,
#                    the default for full-state setpoints, written since none is given)
#   type mellinger:  ctrlMel.kp_xy 0.5 (cf2 and cf4)
#   cf4 itself:      ctrlMel.kp_xy 0.45 over its type's, ctrlMel.mass 0.03

firmware_params:
  locSrv.extPosStdDev: 0.001

drone_types:
  mellinger:
    firmware_params:
      ctrlMel.kp_xy: 0.5

radios:
  - { id: 0, driver: mock }
  - { id: 1, driver: mock }

drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [1.0, 0.0, 0.0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0.0, 1.0, 0.0],
      type: mellinger }
  - { name: cf3, uri: radio://1/90/2M/E7E7E7E703, initial_position: [-1.0, 0.0, 0.0] }
  - name: cf4
    uri: radio://1/90/2M/E7E7E7E704
    initial_position: [0.0, -1.0, 0.0]
    type: mellinger
    firmware_params:
      ctrlMel.kp_xy: 0.45
      ctrlMel.mass: 0.03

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
    - line: { length: 1.5 }

mission:
  landing: in_place                   # flat formation: straight down from the slots
  takeoff_height: 0.5
  min_drones: 2
  script: [takeoff, assemble, go, land]

simulation:
  realtime: true
  seed: 3
