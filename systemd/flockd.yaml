# /etc/flockd/flockd.yaml: the config the flockd service runs with (flockd.service:
# flockd --config /etc/flockd/flockd.yaml). An example to edit for your lab: the dongles,
# the drones' URIs and where they sit, the formation and the path. Every key, with its
# default and range: docs/configuration.md and config/examples/reference.yaml.
#
# Units: metres, seconds, degrees. After every edit, before restarting the service:
#   flockd --config /etc/flockd/flockd.yaml --check-config   # errors as file:line:col, exit 78
#   flockd --config /etc/flockd/flockd.yaml --dry-run        # the plan's figures, nothing flies
# `cmake --install` never overwrites this file once it exists; the shipped version is also
# in /usr/share/doc/flockd/flockd.yaml.

stream:
  rate_hz: 100            # setpoints per drone per second
  setpoint: full_state    # position + velocity + acceleration feed-forward
  priority: 0             # SCHED_FIFO priority of the streaming loop, 1..49 (the unit grants
                          # CAP_SYS_NICE); 0 = normal scheduling
  lock_memory: false      # mlockall at start-up (the unit grants CAP_IPC_LOCK)

# One entry per Crazyradio dongle (PA or 2.0). Drone URIs name a dongle by this id.
radios:
  - id: 0
    driver: crazyradio    # a real dongle over USB (mock: the simulated radio, no hardware)
    serial: ""            # "" = the first dongle found; set it to pin the id to one dongle

# Start with ONE drone (docs/operations.md, first flight), then add the others.
drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0.0, -1.0, 0.0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0.0, 0.0, 0.0] }
  - { name: cf3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [0.0, 1.0, 0.0] }

formation:
  shape: polygon          # N drones on a circle around the virtual centroid
  d_max: 1.0              # no slot farther than this from the VC, m
  d_min: 0.5              # no two slots closer than this, m

# The VC's path: low and slow.
trajectory:
  waypoints: [[0, 0, 1.0], [2, 0, 1.0], [2, 2, 1.0], [0, 2, 1.0], [0, 0, 1.0]]
  max_speed: 0.3          # m/s
  max_accel: 0.5          # m/s^2
  yaw: path_facing

mission:
  takeoff_height: 1.0     # m above each drone's initial position
  land_speed: 0.3         # m/s; SIGTERM (systemctl stop) lands everything at this speed
  min_drones: 1           # fewer attached drones than this: land

health:
  degraded_after_s: 0.1   # no ack for this long: DEGRADED
  lost_after_s: 0.3       # no ack for this long: LOST, detached, the others reshape
  on_link_back: land      # a lost drone whose link comes back is told to land
  estop_watchdog: false   # true: arm the firmware's emergency-stop watchdog, so a drone that
                          # hears nothing for 1 s stops its motors (docs/operations.md)

# The control socket flockctl talks to. /run/flockd is the unit's RuntimeDirectory=; group
# flockd may connect (operators: usermod -aG flockd <user>), others may not.
control:
  socket: /run/flockd/control.sock
  group: flockd
  mode: "0660"

# Flight recordings go under /var/lib/flockd (the unit's StateDirectory=, the only other
# writable place), e.g. path: /var/lib/flockd/flight.rec. "" = no recording.
recording:
  path: ""
