# flockd reference configuration: every key, with its meaning, units, default and allowed
# values. It loads as it is (flockd --config config/examples/reference.yaml --check-config);
# copy what you need. Keys left out keep their defaults; only `drones` and `trajectory` are
# required. docs/configuration.md has the same keys as a table.
#
# Units: metres, seconds, metres per second (squared); ANGLES ARE IN DEGREES (positive is
# counter-clockwise seen from above; yaw 0 faces +x). Ranges: (a, b] excludes a, includes b.
# A mistake anywhere is reported as file:line:col: key: reason, all at once, and flockd exits
# with status 78 before it opens any radio.

# ---- setpoint streaming ---------------------------------------------------------------
stream:
  rate_hz: 100            # setpoints per drone per second; (0, 1000]; default 100
  setpoint: full_state    # full_state (position, velocity, acceleration, attitude, rates:
                          # the formation's feed-forward) | position (position and yaw only);
                          # default full_state
  lookahead_s: 0.0        # stream each setpoint this far ahead of its reference (extrapolated),
                          # for the hold until the next one and the radio's delay; the
                          # mission and its metrics stay at the tick; [0, 1] s; default 0
  priority: 0             # SCHED_FIFO priority of the streaming loop; [0, 99]; 0 = normal
                          # scheduling; default 0
  lock_memory: false      # mlockall at start-up, so the streaming loop never waits for pages;
                          # default false
  mode: streaming         # streaming | onboard (the flight compiled into trajectories the
                          # drones' planners fly, docs/onboard.md) | auto (onboard when the
                          # air budget says streaming does not fit); default streaming
  onboard_format: auto    # auto (compressed where the yaw stays 0, else poly4d) | compressed
                          # | poly4d; default auto
  onboard_lead_s: 1.0     # onboard: from go to the start, to compile, upload and define;
                          # [0.2, 10] s; default 1.0

# ---- Crazyradio dongles ---------------------------------------------------------------
# Left out: one crazyradio with id 0. Every radio a drone URI names must be declared here.
radios:
  - id: 0                 # required; the dongle index used in drone URIs (radio://<id>/...);
                          # [0, 31]; unique
    driver: crazyradio    # crazyradio (a real dongle over USB) | mock (the simulated radio and
                          # Crazyflies: no hardware) | udp (udp://HOST:PORT links, as CrazySim
                          # serves them; serial UDP); default crazyradio
    serial: ""            # optional: bind this id to the dongle with this USB serial; a URI
                          # may also name a dongle by serial (radio://<serial>/...); unique
                          # when not empty; default "" (the id-th dongle found)
    # mock_dongle: crazyradio2   # driver: mock only: crazyradio2 (a Crazyradio 2.0, 5.4) |
                                 # crazyradio_pa (a Crazyradio PA, 99.55)

# ---- firmware parameters (docs/configuration.md, "Firmware parameters") ---------------
# group.name: number, by the firmware's param TOC name; written and read back at connect
# (a name the TOC lacks, a value its type cannot hold or a read-back that differs refuses
# the drone). Precedence: drones[].firmware_params > drone_types.<type>.firmware_params >
# firmware_params. With stream.setpoint full_state and no stabilizer.controller anywhere,
# every drone gets stabilizer.controller: 2 (Mellinger); the PID ignores feed-forward.
firmware_params: {}       # every drone; default {}; e.g.
                          #   firmware_params:
                          #     locSrv.extPosStdDev: 0.001
                          #     stabilizer: {estimator: 2}   # a group, as Crazyswarm2 writes
drone_types: {}           # type name -> settings (firmware_params) for the drones that name
                          # it in drones[].type; default {}; e.g.
                          #   drone_types:
                          #     heavy: {firmware_params: {ctrlMel.mass: 0.034}}

# ---- the swarm ------------------------------------------------------------------------
drones:
  - name: cf1             # required; 1 to 32 of A-Z a-z 0-9 _ - . ; unique
    uri: radio://0/80/2M/E7E7E7E701
                          # required; radio://<dongle id|serial>/<channel 0..125>/<250K|1M|2M>/
                          # <address, up to 10 hex digits>[?safelink=0|1&autoping=0|1&
                          # ackfilter=0|1]; quote it in a {flow: map} when it has a '?'.
                          # Unique per link (dongle, channel, rate, address)
    initial_position: [0.0, -1.0, 0.0]
                          # [x, y, z] m where the drone sits before take-off; every position
                          # in the config has x, y, z in [-1000, 1000]; default [0, 0, 0]
    initial_yaw: 0        # deg, [-360, 360]; default 0
    # mocap_name: cf1     # its rigid body in the mocap (external positioning); default: name
    # type: heavy         # a drone_types name: its firmware_params apply; default: none
    # firmware_params: {ctrlMel.mass: 0.036}
                          # this drone's, over its type's and the top level's; default {}
    # landing_pad: [0.0, -1.0, 0.0]
                          # [x, y, z] m where it lands with mission.landing: pads (required
                          # for every drone then, refused otherwise); every two pads at least
                          # formation.d_min apart horizontally; default: none
  - name: cf2
    uri: radio://0/80/2M/E7E7E7E702
    initial_position: [0.0, 0.0, 0.0]
  - name: cf3
    uri: radio://0/80/2M/E7E7E7E703
    initial_position: [0.0, 1.0, 0.0]

# ---- the formation: where each drone sits in the virtual centroid's (VC's) frame --------
# x forward, y left, z up. Checked at load time for the number of drones: every pair at
# least d_min apart, every slot within d_max of the VC.
formation:
  shape: polygon          # polygon | line | grid | wedge | layers | offsets; default polygon
  d_max: 1.414            # cohesion: no slot farther than this from the VC, m; (0, 1000] or
                          # null (no bound); default 1.414
  d_min: 0.5              # separation: no two slots closer than this, m; (0, 100]; default 0.5
  phase: 0                # rotation of the whole shape about z, deg; [-360, 360]; default 0
  # polygon: N drones on a circle, drone 0 in front.
  radius: 0               # circumradius, m; [0, 100]; 0 = d_max (the paper's formation);
                          # default 0
  side: 0                 # or the side length, kept as N changes, m; [0, 100]; 0 = unused;
                          # give radius or side, not both; default 0
  # line:    spacing, axis
  #   spacing: 1.0        # distance between neighbours, m; (0, 100]; default 1 (line, grid, wedge,
  #                       # and layers of those)
  #   axis: lateral       # lateral (across the heading) | longitudinal (along it) | vertical;
  #                       # default lateral
  # grid:    spacing, columns
  #   columns: 0          # drones per row; [0, 1000]; 0 = ceil(sqrt(N)); default 0
  # wedge:   spacing, angle
  #   angle: 90           # full opening angle of the V, deg; (0, 180); default 90
  # layers:  stacked copies of one planar shape, the drones spread over them
  #   layers: 2           # number of layers; [1, 100]; default 2
  #   layer_spacing: 1.0  # vertical distance between layers, m; (0, 100]; default 1
  #   layer_shape: polygon  # polygon | line | grid | wedge, with that shape's keys; default polygon
  # offsets: explicit slots in the VC frame, in priority order (the first N are used)
  #   offsets:
  #     - [0.0, 0.0, 0.0]          # [x, y, z] m
  #     - [-1.0, 0.5, 0.0, 90]     # [x, y, z, yaw deg]: a slot may face its own way

# ---- the VC's trajectory ----------------------------------------------------------------
trajectory:
  start: [0, 0, 1]        # [x, y, z] m where the VC starts (after take-off and assembly); z > 0;
                          # default: the first waypoint if the path starts with waypoints,
                          # else [0, 0, 1]
  start_yaw: 0            # deg, [-360, 360]; default 0 (with yaw: waypoints, the first
                          # waypoint's yaw)
  yaw: path_facing        # path_facing (the formation turns with the path) | fixed (keeps
                          # start_yaw) | waypoints (interpolates each waypoint's yaw, given as
                          # a 4th element); default path_facing
  max_speed: 0.5          # m/s; [0.01, 10]; default 0.5
  max_accel: 1.0          # m/s^2, of the whole acceleration; [0.01, 20]; default 1
  max_jerk: 0             # m/s^3; 0 or [0.1, 500]; 0 = 4 * max_accel; default 0
  max_yaw_rate: 90        # deg/s; [1, 1440]; default 90
  max_yaw_accel: 180      # deg/s^2; [1, 7200]; default 180
  # The path: exactly one of waypoints, waypoints_csv and segments.
  #   waypoints: [[0, 0, 1], [15, 0, 1]]
  #                       # shorthand for one waypoints segment: [x, y, z] m, z > 0 (at most 10000;
  #                       # yaw in [-3600, 3600] deg)
  #                       # ([x, y, z, yaw deg] with yaw: waypoints); a smooth spline through all
  #   waypoints_csv: path.csv
  #                       # the same from a CSV file, relative to this file's folder (to the
  #                       # working directory when given with --set): x,y,z[,yaw_deg] per row,
  #                       # an optional header row, '#' comments
  segments:               # a list of pieces, each starting where the last one ended
    - waypoints: [[0, 0, 1], [2, 0, 1], [3, 1, 1]]
                          # a spline through the points (the first may be where the VC is)
    - line: { length: 2 } # straight on along the current heading, m; [0.01, 1000]
    - line: { to: [5, 6, 1.2] }
                          # or straight to a point; give to or length
    - arc: { radius: 2, angle: 90, climb: 0 }
                          # radius m [0.01, 100]; angle deg, > 0 turns left, not 0,
                          # [-3600, 3600]; climb m gained over the arc, [-100, 100], default 0
    - circle: { radius: 2, turns: 1 }
                          # an arc of 360 * turns deg; turns [-100, 100], not 0, < 0 turns
                          # right; default 1
    - helix: { radius: 2, turns: 1, climb: 0.5 }
                          # a circle that climbs; radius, turns and climb required
    - figure8: { length: 3, width: 1.5, climb: 0 }
                          # a figure eight, first lobe to the left; length along the heading
                          # and width across it, m, [0.01, 1000]; climb [-100, 100], default 0
    - rotate: 90          # turn in place, deg, not 0, [-3600, 3600]
    - hold: 2.0           # wait in place, s; (0, 1800]

# ---- the mission ------------------------------------------------------------------------
mission:
  takeoff_height: 1.0     # m above each drone's initial position; (0, 10]; default 1
  takeoff_speed: 0.5      # m/s; [0.01, 2]; default 0.5
  land_speed: 0.4         # m/s; [0.01, 2]; default 0.4
  landing: home           # where each drone lands: home (its initial_position) | in_place
                          # (straight down, if every two are d_min apart horizontally; else
                          # home) | pads (drones[].landing_pad); default home. The way there
                          # keeps d_min, drones on the ground included (docs/formation.md)
  min_drones: 1           # fewer attached drones than this: do not fly, or land; [1, number of
                          # drones]; default 1
  keep_out_radius: 0.6    # sphere the others avoid around a lost drone's last position, m;
                          # (0, 10]; default 0.6
  start_tolerance_m: 0.25 # take-off is refused while a drone reports a position further than
                          # this from where it should stand (positioning not converged, pads
                          # swapped), m; (0, 10]; default 0.25
  connect_timeout_s: 3.0  # how long start-up waits for the drones to answer before leaving out
                          # those that did not, s; (0, 60]; default 3
  transition:             # assembly (from the ground to the slots) and reshapes (N changes)
    max_relative_speed: 2.0   # peak speed of a slot in the VC frame, m/s; [0.01, 10]; default 2
    max_relative_accel: 4.0   # peak acceleration of a slot in the VC frame, m/s^2; [0.01, 50];
                              # default 4
    min_duration: 0.3         # s; [0, 600], <= max_duration; default 0.3
    max_duration: 30          # s; (0, 600]; a transition that needs longer is refused;
                              # default 30
  script: []              # an unattended mission, run step by step; [] = commands come from the
                          # control socket; default []. docs/configuration.md, "Scripted
                          # missions", has the whole story. A step is an action name, or a map
                          # with do: and that action's keys (any other key is an error):
  # script:
  #   - takeoff           # hover at takeoff_height; must come before assemble, go, formation,
  #                       # pause and resume
  #   - assemble          # into the formation at trajectory.start
  #   - go                # fly the trajectory
  #   - do: pause         # every step takes after_s: start this long after the previous step
  #     after_s: 4.0      # started, s, [0, 3600]; left out: when the mission has settled (takeoff:
  #                       # hovering, assemble: formed, go: trajectory finished, land: landed,
  #                       # wait: its duration elapsed, the others at once)
  #   - resume
  #   - do: formation     # reshape; shape: type (a formation shape), phase and that shape's
  #     shape: {type: line, spacing: 1.0, axis: lateral}
  #                       # keys, as in formation, within formation.d_min and d_max
  #   - do: detach        # take a drone out of the formation (the others reshape); attach:
  #     drone: cf3        # back in; drone: a name from drones
  #   - do: attach
  #     drone: cf3
  #   - do: wait          # do nothing for duration_s, s; (0, 3600]; required
  #     duration_s: 2.0
  #   - do: fault         # a simulated fault: ONLY WITH driver: mock (the drone's radio, or
  #     after_s: 5.0      # radio). fault: dead | alive | loss | latency | reboot (these need
  #     drone: cf2        # drone) | unplug | replug | stall (these need radio: a radios id)
  #     fault: loss       # loss and latency need value: loss a probability, latency
  #     value: 0.2        # seconds; [0, 1]
  #   - do: land          # land every drone; drone: only that one (estop: the same, motors
  #     drone: cf1        # off at once)
  #   - land

# ---- link health ------------------------------------------------------------------------
health:
  degraded_after_s: 0.1   # no ack for this long: DEGRADED; (0, 10], < lost_after_s and longer
                          # than one setpoint period (1 / rate_hz); default 0.1
  lost_after_s: 0.3       # no ack for this long: LOST, detached, the others reshape; (0, 2]
                          # (the firmware levels a drone after 0.5 s without setpoints and
                          # stops it after 2 s); default 0.3
  on_link_back: land      # what a lost drone whose link comes back is told: land | stop
                          # (motors off); default land
  estop_watchdog: false   # arm the firmware supervisor's emergency-stop watchdog: a drone that
                          # stops hearing the station stops its motors; default false
  brace: true             # a member DEGRADED in flight with a drone trailing it too close: the
                          # drones in its way step aside at once, and back if it recovers;
                          # default true

# ---- telemetry --------------------------------------------------------------------------
telemetry:
  period_s: 0.02          # period of each drone's telemetry log block, s; 0 or [0.01, 1];
                          # 0 = no telemetry log block; default 0.02

# ---- battery ------------------------------------------------------------------------------
# Each drone's pm.vbat in a second log block, watched in flight (under load).
battery:
  period_s: 0.5           # the pm log block's period, s; 0 or [0.1, 2.5]; 0 = not watched
  hold_s: 1.0             # below a level this long before it counts, s; [0, 10]
  warning_v: 3.4          # below: a battery event (warning); (0, 10]
  critical_v: 3.2         # below: the drone lands where it is, the others reshape; below
                          # warning_v
  takeoff_min_v: 3.8      # at rest, before a take-off: below, preflight keeps it grounded.
                          # drone_types.<type>.battery: {warning_v, critical_v,
                          # takeoff_min_v} overrides them for a type's drones

# ---- preflight -----------------------------------------------------------------------------
preflight:
  on_takeoff: true        # check every drone on each takeoff; a no-go stays on the ground
  min_ack_rate: 0.9       # a link with fewer acks over its last second is a no-go; [0, 1]
  max_latency_ms: 10      # a link with a higher median latency is a no-go, ms; (0, 1000]
  max_retries: 0.5        # a link with more retransmissions per acked packet over its last
                          # second is a no-go (a lossy link still gets acks); [0, 100]
  min_rssi_dbm: -80       # a link whose acks arrive weaker is a no-go, dBm (only a
                          # Crazyradio 2.0 >= 5.3 measures it); [-127, 0]
  min_protocol: 7         # an older CRTP protocol (firmware before 2023.11) is a no-go

# ---- scan (docs/operations.md, "Scan") --------------------------------------------------
scan:
  channels: [0, 125]      # swept at every address; a Crazyradio 2.0 reaches 100
  rates: [2M, 1M, 250K]   # a Crazyradio 2.0 does not send 250K
  addresses: ["E7E7E7E7E7"]   # besides the drones' own; default the factory address
  # address_range: ["E7E7E7E700", "E7E7E7E7FF"]   # every address between, at most 256
  arc: 1                  # retries per channel while sweeping; [0, 15]

# ---- control socket ---------------------------------------------------------------------
control:
  socket: /run/flockd/control.sock
                          # UNIX socket path; absolute, at most 107 characters;
                          # default /run/flockd/control.sock
  group: ""               # group that owns the socket; "" = the daemon's own; default ""
  mode: "0660"            # octal permission bits; others may not write (anyone could fly the
                          # swarm); default "0660"
  max_clients: 16         # [1, 1024]; default 16

# ---- the live view (docs/live-view.md) ---------------------------------------------------
web:
  enabled: false          # serve the live view's page; default false
  listen: 127.0.0.1:8080  # address:port (numeric); another than loopback is warned about: use
                          # an SSH tunnel (docs/operations.md); default 127.0.0.1:8080
  rate_hz: 10             # frames a second; [1, 50]; default 10
  token_file: ""          # where the command token is written; "" = beside the control
                          # socket, named after it (control.web-token); absolute; default ""
  max_clients: 64         # browsers at once; [1, 1024]; default 64

# ---- flight recorder --------------------------------------------------------------------
recording:
  path: ""                # file to record every tick to; "" = no recording; default ""
  flush_interval_s: 0.5   # s; (0, 60]; default 0.5

# ---- positioning -------------------------------------------------------------------------
positioning:
  source: onboard         # onboard: the drones measure themselves (Lighthouse, Loco); external:
                          # motion capture, flockd receives the poses (mocap, below) and sends
                          # each drone its own on its dongle; default onboard
  # mocap:                # required with source: external, refused otherwise (docs/mocap.md)
  #   protocol: plain     # plain: flockd's UDP input, binary or JSON; natnet: OptiTrack
  #                       # Motive (NatNet 3.0-4.x); qualisys: QTM's RT protocol; default plain
  #   listen: 0.0.0.0:5005  # plain: address:port the poses arrive on; a multicast group is
  #                       # joined; default 0.0.0.0:5005
  #   server: 127.0.0.1:1510  # natnet: Motive's address and command port; the data port,
  #                       # multicast or unicast, come from it; default 127.0.0.1:1510;
  #                       # qualisys: QTM's address and little-endian RT port (base + 1);
  #                       # default 127.0.0.1:22223
  #   up_axis: z          # natnet, qualisys: z if the mocap streams z up (QTM's default), y
  #                       # for Motive's default (y up, turned into flockd's z up); default z
  #   stream: udp         # qualisys: frames as UDP datagrams to flockd's own port, or tcp on
  #                       # the command connection; default udp
  #   send: positions     # positions (packed, 4 drones a packet) or poses (with the attitude,
  #                       # 2 a packet; firmware from 2025 on); default positions
  #   delivery: broadcast # broadcast: packed, per dongle, unacked; unicast: each drone's own
  #                       # on its link, acked (one exchange each; udp:// links and the SITL
  #                       # firmware need it); default broadcast
  #   tracking: rigid_bodies  # rigid_bodies: a named body a drone; single_marker: one
  #                       # unlabelled marker a drone, identities kept by flockd (plain input,
  #                       # send: positions); default rigid_bodies
  #   rate_hz: 0          # pose broadcasts per dongle per second at most; 0: every frame;
  #                       # [0, 1000]; default 0
  #   max_age_ms: 30      # an older pose is not sent, ms since exposure; [1, 1000]; default 30
  #   lost_after_ms: 500  # a flying drone without a pose this long is treated like a lost
  #                       # link; [10, 10000], >= max_age_ms; default 500
  #   max_speed_m_s: 10   # a faster jump is an outlier, dropped; (0, 100]; default 10

# ---- simulation (driver: mock) ----------------------------------------------------------
simulation:
  seed: 1                 # random seed, [0, 2^64 - 1]; the same seed flies the same flight;
                          # default 1
  realtime: false         # true: run at wall-clock speed; false: a simulated clock, as fast as
                          # it runs; default false
  position_noise_m: 0.002 # onboard positioning: std of each measurement, m; [0, 1]; default
                          # 0.002
  position_rate_hz: 100   # its measurements per second; [1, 1000]; default 100
  position_bias_m: 0      # std of each drone's constant offset per axis, m; [0, 1]; default 0
  mocap_rate_hz: 100      # the mock mocap (positioning.source: external): frames per second of
                          # every drone's truth over the plain input; [1, 1000]; default 100
  mocap_noise_m: 0.001    # its white noise per axis, m; [0, 1]; default 0.001
  mocap_latency_ms: 5     # exposure to send, ms; [0, 1000]; default 5
  wind: [0, 0, 0]         # steady wind, m/s, world; at most 10 m/s; default none
  gusts_m_s: 0.1          # gusts: std per horizontal axis, m/s; [0, 5]; default 0.1 (drafts)
  gust_time_s: 2          # their correlation time, s; [0.01, 60]; default 2
  protocol_version: 12    # what the simulated drones answer for their CRTP protocol
  firmware_version: "2026.08"  # their firmware tag; before 2026.08 a compressed yaw reads at
                               # the old scale, so flockd writes yawing trajectories as poly4d
  mass_spread: 0.02       # relative std of each drone's mass; [0, 0.3]; default 0.02
  motor_spread: 0.03      # relative std of each motor's thrust; [0, 0.3]; default 0.03
  tilt_spread_deg: 0.5    # std of each drone's thrust axis tilt per body axis, deg; [0, 5];
                          # default 0.5
  firmware: modelled      # modelled: flockd's model of the firmware; sitl: the real firmware,
                          # a cf2 process per drone (needs realtime: true); default modelled
  # sitl_binary: build/sitl/cf2   # the cf2 executable; default $FLOCKD_SITL_CF2
  # sitl_log_dir: /tmp/cf2-logs   # each instance's output as NAME.log; default discarded
  # listen_at: {cf3: "radio://0/60/2M/E7E7E7E703"}   # a drone listening elsewhere
  # unconfigured: ["radio://0/80/2M/E7E7E7E7E7"]     # a drone no entry of drones is

# ---- arena (docs/configuration.md, "Arena") ---------------------------------------------
# Left out: a default box around the drones, their pads and the trajectory with its slots
# (--check-config says so), which checks the config's own plan only.
# arena:
#   min: [-2, -2.5, 0]    # one corner of the room's box, m; min.z is the floor; each < max
#   max: [8, 7.5, 3]      # the opposite corner; max.z is the ceiling
#   polygon: [[-2, -2.5], [8, -2.5], [8, 7.5], [-2, 7.5]]
#                         # optional: the outline in the plane, convex, 3 to 1000 corners
#   margin: 0.3           # kept from the walls, the ceiling and obstacles, m; [0, 10]; default 0.3
#   obstacles:            # boxes and vertical cylinders
#     - { name: pillar, kind: cylinder, center: [3.2, 3.0], radius: 0.15 }
#                         # bottom, top: default the floor and the ceiling
#     - { name: table, kind: box, min: [-1.8, 5.5, 0], max: [-0.8, 7.0, 0.75] }
