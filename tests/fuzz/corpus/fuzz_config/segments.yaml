drones:
  - { name: a, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, 0, 0] }
  - { name: b, uri: radio://0/80/2M/E7E7E7E702, initial_position: [1, 0, 0] }
formation: { shape: line, spacing: 1.0, d_min: 0.5 }
trajectory:
  start: [0, 0, 1]
  segments:
    - { arc: { radius: 2, angle: 90 } }
    - { rotate: 45 }
    - { hold: 1 }
    - { line: { length: 3 } }
