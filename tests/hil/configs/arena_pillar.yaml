# HIL: a reshape that must bend around a pillar. Three drones abreast (1 m apart) fly 8 m
# along +x past a pillar at (4, 0.45): it passes between cf2 (y = 0) and cf3 (y = 1), 0.40 m
# from each beyond its radius, 0.10 m beyond the margin. 8.75 s into the line, right before
# the pillar, the script asks for a column along the path: cf3 must cross y = 0.45, and
# crossing at once would take it within the pillar's margin, so the planner stretches the
# blend until the pillar has passed (strategy `lengthened`). On the simulated clock, so that
# the moment of the reshape is the same in every run.

radios:
  - { id: 0, driver: mock }

drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, -1, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0, 0, 0] }
  - { name: cf3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [0, 1, 0] }

formation: { shape: line, spacing: 1.0, d_max: null, d_min: 0.5 }

trajectory:
  max_speed: 0.5
  waypoints: [[0, 0, 1], [8, 0, 1]]

mission:
  landing: in_place
  script:
    - takeoff
    - assemble
    - go
    - do: formation
      after_s: 8.75
      shape: { type: line, axis: longitudinal, spacing: 1.0 }
    - land

arena:
  min: [-2, -2, 0]
  max: [10, 2, 3]
  margin: 0.3
  obstacles:
    - { name: pillar, kind: cylinder, center: [4.0, 0.45], radius: 0.05 }

simulation:
  realtime: false
