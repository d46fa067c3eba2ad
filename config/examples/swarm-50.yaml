# 50 Crazyflies on 3 Crazyradios, flown onboard (issue 13): the formation compiled into
# trajectories each drone's high-level planner flies, started by one broadcast; poses from
# the (mock) mocap at 100 Hz on the air the whole time. The paper's polygon on a curvilinear
# VC path at 1 m/s; a drone of the second dongle fails mid-flight and the rest reshape.
#
#   flockd --config config/examples/swarm-50.yaml --exit-when-done --report out/swarm-50.json
#
# Held to config/examples/swarm-50.bands.json (tests/hil_results). One of the issue's targets
# is not met yet: the survivors settle within 0.10 m of their new slots 3.2 s after the fault
# (target 2.5 s); docs/onboard.md, "50 drones on 3 dongles", says why. The upload is
# compressed with the yaw (the simulated drones answer firmware 2026.08): 9-15 ms of air per
# 10 s of flight (target 20 ms).
#
# Streaming 50 drones at 100 Hz with poses does not fit 3 dongles (flockd --check-config says
# by how much). Take-off, assembly, the reshape after the fault and the landing are streamed
# (docs/onboard.md), at 30 Hz, which the air budget says fits.

radios:
  - { id: 0, driver: mock }
  - { id: 1, driver: mock }
  - { id: 2, driver: mock }

drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [-7.5, -2.0, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [-6.5, -2.0, 0] }
  - { name: cf3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [-5.5, -2.0, 0] }
  - { name: cf4, uri: radio://0/80/2M/E7E7E7E704, initial_position: [-4.5, -2.0, 0] }
  - { name: cf5, uri: radio://0/80/2M/E7E7E7E705, initial_position: [-3.5, -2.0, 0] }
  - { name: cf6, uri: radio://0/80/2M/E7E7E7E706, initial_position: [-2.5, -2.0, 0] }
  - { name: cf7, uri: radio://0/80/2M/E7E7E7E707, initial_position: [-1.5, -2.0, 0] }
  - { name: cf8, uri: radio://0/80/2M/E7E7E7E708, initial_position: [-0.5, -2.0, 0] }
  - { name: cf9, uri: radio://0/80/2M/E7E7E7E709, initial_position: [0.5, -2.0, 0] }
  - { name: cf10, uri: radio://0/80/2M/E7E7E7E70A, initial_position: [1.5, -2.0, 0] }
  - { name: cf11, uri: radio://0/80/2M/E7E7E7E70B, initial_position: [-7.5, -1.0, 0] }
  - { name: cf12, uri: radio://0/80/2M/E7E7E7E70C, initial_position: [-6.5, -1.0, 0] }
  - { name: cf13, uri: radio://0/80/2M/E7E7E7E70D, initial_position: [-5.5, -1.0, 0] }
  - { name: cf14, uri: radio://0/80/2M/E7E7E7E70E, initial_position: [-4.5, -1.0, 0] }
  - { name: cf15, uri: radio://0/80/2M/E7E7E7E70F, initial_position: [-3.5, -1.0, 0] }
  - { name: cf16, uri: radio://0/80/2M/E7E7E7E710, initial_position: [-2.5, -1.0, 0] }
  - { name: cf17, uri: radio://0/80/2M/E7E7E7E711, initial_position: [-1.5, -1.0, 0] }
  - { name: cf18, uri: radio://1/90/2M/E7E7E7E712, initial_position: [-0.5, -1.0, 0] }
  - { name: cf19, uri: radio://1/90/2M/E7E7E7E713, initial_position: [0.5, -1.0, 0] }
  - { name: cf20, uri: radio://1/90/2M/E7E7E7E714, initial_position: [1.5, -1.0, 0] }
  - { name: cf21, uri: radio://1/90/2M/E7E7E7E715, initial_position: [-7.5, 0.0, 0] }
  - { name: cf22, uri: radio://1/90/2M/E7E7E7E716, initial_position: [-6.5, 0.0, 0] }
  - { name: cf23, uri: radio://1/90/2M/E7E7E7E717, initial_position: [-5.5, 0.0, 0] }
  - { name: cf24, uri: radio://1/90/2M/E7E7E7E718, initial_position: [-4.5, 0.0, 0] }
  - { name: cf25, uri: radio://1/90/2M/E7E7E7E719, initial_position: [-3.5, 0.0, 0] }
  - { name: cf26, uri: radio://1/90/2M/E7E7E7E71A, initial_position: [-2.5, 0.0, 0] }
  - { name: cf27, uri: radio://1/90/2M/E7E7E7E71B, initial_position: [-1.5, 0.0, 0] }
  - { name: cf28, uri: radio://1/90/2M/E7E7E7E71C, initial_position: [-0.5, 0.0, 0] }
  - { name: cf29, uri: radio://1/90/2M/E7E7E7E71D, initial_position: [0.5, 0.0, 0] }
  - { name: cf30, uri: radio://1/90/2M/E7E7E7E71E, initial_position: [1.5, 0.0, 0] }
  - { name: cf31, uri: radio://1/90/2M/E7E7E7E71F, initial_position: [-7.5, 1.0, 0] }
  - { name: cf32, uri: radio://1/90/2M/E7E7E7E720, initial_position: [-6.5, 1.0, 0] }
  - { name: cf33, uri: radio://1/90/2M/E7E7E7E721, initial_position: [-5.5, 1.0, 0] }
  - { name: cf34, uri: radio://1/90/2M/E7E7E7E722, initial_position: [-4.5, 1.0, 0] }
  - { name: cf35, uri: radio://2/70/2M/E7E7E7E723, initial_position: [-3.5, 1.0, 0] }
  - { name: cf36, uri: radio://2/70/2M/E7E7E7E724, initial_position: [-2.5, 1.0, 0] }
  - { name: cf37, uri: radio://2/70/2M/E7E7E7E725, initial_position: [-1.5, 1.0, 0] }
  - { name: cf38, uri: radio://2/70/2M/E7E7E7E726, initial_position: [-0.5, 1.0, 0] }
  - { name: cf39, uri: radio://2/70/2M/E7E7E7E727, initial_position: [0.5, 1.0, 0] }
  - { name: cf40, uri: radio://2/70/2M/E7E7E7E728, initial_position: [1.5, 1.0, 0] }
  - { name: cf41, uri: radio://2/70/2M/E7E7E7E729, initial_position: [-7.5, 2.0, 0] }
  - { name: cf42, uri: radio://2/70/2M/E7E7E7E72A, initial_position: [-6.5, 2.0, 0] }
  - { name: cf43, uri: radio://2/70/2M/E7E7E7E72B, initial_position: [-5.5, 2.0, 0] }
  - { name: cf44, uri: radio://2/70/2M/E7E7E7E72C, initial_position: [-4.5, 2.0, 0] }
  - { name: cf45, uri: radio://2/70/2M/E7E7E7E72D, initial_position: [-3.5, 2.0, 0] }
  - { name: cf46, uri: radio://2/70/2M/E7E7E7E72E, initial_position: [-2.5, 2.0, 0] }
  - { name: cf47, uri: radio://2/70/2M/E7E7E7E72F, initial_position: [-1.5, 2.0, 0] }
  - { name: cf48, uri: radio://2/70/2M/E7E7E7E730, initial_position: [-0.5, 2.0, 0] }
  - { name: cf49, uri: radio://2/70/2M/E7E7E7E731, initial_position: [0.5, 2.0, 0] }
  - { name: cf50, uri: radio://2/70/2M/E7E7E7E732, initial_position: [1.5, 2.0, 0] }

formation:
  shape: polygon
  side: 0.8
  d_max: 7.0
  d_min: 0.5

trajectory:
  max_speed: 1.0
  max_accel: 0.5
  start: [0, 0, 1.5]
  start_yaw: 0
  segments:
    - arc: { radius: 12.0, angle: 60, climb: 0 }

stream:
  mode: onboard
  rate_hz: 30     # take-off, assembly, reshapes and landing are streamed: 17 drones and 100 Hz
                  # of poses fit a Crazyradio 2.0 at 30 setpoints/s (flockd --check-config)
  onboard_lead_s: 4.0  # go -> start: 17 uploads a dongle (236 bytes at most, read back) take
                       # 1.1 s beside the poses, after the compiles (two a tick); 2.7 s as
                       # poly4d (firmware before 2026.08)

preflight:
  # 17 links share a dongle's slots (and 100 Hz of poses): an echo waits for its link's turn
  # twice, 110-135 ms measured on the mock radio, where one drone a dongle answers in 1-2 ms.
  max_latency_ms: 250

telemetry:
  period_s: 0.1   # 10 Hz of state a drone: 17 drones a dongle at 50 Hz would need 850 polls a
                  # second to fetch it, with 500 pose broadcasts a second already on the air

positioning:
  source: external
  mocap:
    listen: 127.0.0.1:0

mission:
  min_drones: 40
  script:
    - { do: wait, duration_s: 4.0 }   # the connect's TOC and parameter traffic, 17 drones a
                                      # dongle, settles before preflight measures the links
    - takeoff
    - assemble
    - go
    - { do: fault, after_s: 6.0, drone: cf23, fault: dead }
    - land

simulation:
  seed: 1
