# A YAML syntax error: the flow sequence on line 9 is never closed.
radios:
  - { id: 0, driver: mock }
drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, 0, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [1, 0, 0] }
trajectory:
  max_speed: 0.5
  waypoints: [[0, 0, 1], [3, 0, 1]
simulation: { realtime: true }
