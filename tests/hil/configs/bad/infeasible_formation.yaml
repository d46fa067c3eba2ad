# A formation that cannot hold the drones: a triangle of radius 1.0 has sides of 1.732 m,
# below d_min 2.0.
radios:
  - { id: 0, driver: mock }
drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, 0, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [1, 0, 0] }
  - { name: cf3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [2, 0, 0] }
formation:
  shape: polygon
  d_max: 1.0
  d_min: 2.0
trajectory:
  waypoints: [[0, 0, 1], [3, 0, 1]]
simulation: { realtime: true }
