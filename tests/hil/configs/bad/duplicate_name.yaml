# Two drones with the same name.
radios:
  - { id: 0, driver: mock }
drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, 0, 0] }
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E702, initial_position: [1, 0, 0] }
trajectory:
  waypoints: [[0, 0, 1], [3, 0, 1]]
simulation: { realtime: true }
