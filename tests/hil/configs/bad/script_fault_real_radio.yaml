# A scripted simulated fault on a drone whose radio is a real Crazyradio: faults need the
# mock radio. (Refused at load time, so no USB device is ever opened.)
radios:
  - { id: 0, driver: crazyradio }
drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, 0, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [1, 0, 0] }
trajectory:
  waypoints: [[0, 0, 1], [3, 0, 1]]
mission:
  script:
    - takeoff
    - do: fault
      drone: cf2
      fault: dead
    - land
