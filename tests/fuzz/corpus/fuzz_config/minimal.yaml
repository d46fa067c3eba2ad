drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701 }
trajectory: { waypoints: [[0, 0, 1], [5, 0, 1]] }
