#pragma once
// The whole configuration of a flight and of the station, as plain validated values.
// config/config_loader.hpp turns YAML into this; nothing here does I/O.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "crtp/uri.hpp"
#include "formation/arena.hpp"
#include "formation/flight_plan.hpp"
#include "formation/formation_shape.hpp"
#include "formation/transition.hpp"
#include "formation/vc_trajectory.hpp"

namespace flockd::config {

using formation::Vec3;

enum class SetpointKind { full_state, position };
std::string_view to_string(SetpointKind k);

// How the flight phase reaches the drones: setpoints streamed every tick, trajectories
// compiled and uploaded to their high-level planners (docs/onboard.md), or onboard when the
// air budget says streaming does not fit (auto).
enum class StreamMode { streaming, onboard, auto_select };
std::string_view to_string(StreamMode m);  // "streaming", "onboard", "auto"

// The onboard format: compressed where the yaw stays zero, else poly4d (auto).
enum class OnboardFormat { auto_select, compressed, poly4d };
std::string_view to_string(OnboardFormat f);  // "auto", "compressed", "poly4d"

// crazyradio: a dongle over libusb; mock: the simulator's; udp: Crazyflies over UDP
// (udp:// links, e.g. CrazySim's), on a virtual dongle whose serial is UDP.
enum class RadioDriver { crazyradio, mock, udp };
std::string_view to_string(RadioDriver d);

// Which dongle a mock radio is: a Crazyradio 2.0 (firmware 5.4: inline mode with RSSI) or a
// Crazyradio PA (99.55: legacy mode, two broadcasts a transfer, 250K).
enum class MockDongle { crazyradio2, crazyradio_pa };
std::string_view to_string(MockDongle d);

enum class LostPolicy { land, stop };
std::string_view to_string(LostPolicy p);

// Where the drones' estimators get their positions: onboard (Lighthouse, Loco: the drone
// measures itself; flockd sends nothing) or external (motion capture: flockd receives the
// poses, positioning.mocap, and sends each drone its own).
enum class PositioningSource { onboard, external };
std::string_view to_string(PositioningSource s);

// The mocap's protocol (docs/mocap.md): the plain UDP input, OptiTrack NatNet, or Qualisys
// RT.
enum class MocapProtocol { plain, natnet, qualisys };
std::string_view to_string(MocapProtocol p);

// Which of the mocap's axes is up (NatNet: Motive streams y up unless told z; QTM: z up).
enum class MocapUpAxis { z, y };
std::string_view to_string(MocapUpAxis a);

// How QTM streams its frames to flockd: UDP datagrams to flockd's own port, or on the TCP
// command connection (no datagram loss, but a late frame holds the next ones back).
enum class MocapStream { udp, tcp };
std::string_view to_string(MocapStream s);

// What goes on the air to each drone: its position (packed, 4 drones a packet) or its pose
// with the attitude (packed, 2 a packet). Positions by default: firmware older than 2025
// mis-fuses a pose's quaternion once the yaw leaves +-90 degrees (crazyflie-firmware issue
// 1292; docs/mock-radio.md).
enum class PoseSend { positions, poses };
std::string_view to_string(PoseSend s);

// How the poses reach the drones: packed broadcasts per dongle (one packet for 4 positions
// or 2 poses, unacked), or unicast, each drone's own on its link (acked and retried, one
// exchange per drone per pose, so a dongle carries fewer drones; the only way over udp://
// links and to the SITL firmware, whose instances share one address).
enum class PoseDelivery { broadcast, unicast };
std::string_view to_string(PoseDelivery d);

// How a drone is found in the mocap: a named rigid body, or one unlabelled marker whose
// identity flockd keeps (daemon/marker_tracker.hpp), for swarms too big for rigid bodies.
enum class MocapTracking { rigid_bodies, single_marker };
std::string_view to_string(MocapTracking t);

// What flies each simulated Crazyflie: the firmware's modules as flockd models them, or the
// real firmware (CrazySim's cf2 in a process, docs/mock-radio.md), in real time only.
enum class SimFirmware { modelled, sitl };
std::string_view to_string(SimFirmware f);

inline constexpr const char* kDefaultNatNetServer = "127.0.0.1:1510";
inline constexpr const char* kDefaultQtmServer = "127.0.0.1:22223";

struct MocapConfig {
  MocapProtocol protocol = MocapProtocol::plain;
  std::string listen = "0.0.0.0:5005";  // plain: host:port (a multicast group is joined)
  // natnet: the server's command port; qualisys: QTM's little-endian RT port. Unset: the
  // protocol's default port on this host (kDefaultNatNetServer, kDefaultQtmServer).
  std::string server = kDefaultNatNetServer;
  MocapUpAxis up_axis = MocapUpAxis::z;   // natnet, qualisys: y turns a y-up frame to z up
  MocapStream stream = MocapStream::udp;  // qualisys
  PoseSend send = PoseSend::positions;
  PoseDelivery delivery = PoseDelivery::broadcast;
  MocapTracking tracking = MocapTracking::rigid_bodies;
  double rate_hz = 0.0;      // on the air per dongle; 0: every frame as it arrives
  double max_age_ms = 30.0;  // since exposure; an older pose is not sent (worse than none)
  // No valid pose this long in flight: the drone cannot trust its estimate; it is treated
  // like a lost link (detached, landed, the formation reshapes).
  double lost_after_ms = 500.0;
  double max_speed_m_s = 10.0;  // a jump faster than this is an outlier, dropped
};

struct PositioningConfig {
  PositioningSource source = PositioningSource::onboard;
  std::optional<MocapConfig> mocap;  // required with source: external, refused otherwise
};

struct StreamConfig {
  double rate_hz = 100.0;  // setpoints per drone per second
  SetpointKind setpoint = SetpointKind::full_state;
  // Stream each setpoint this far ahead of its reference (extrapolated: lead_reference), for
  // the hold until the next setpoint and the radio's delay; the mission stays at the tick.
  double lookahead_s = 0.0;
  int priority = 0;          // SCHED_FIFO priority of the streaming loop; 0: normal scheduling
  bool lock_memory = false;  // mlockall at start-up
  StreamMode mode = StreamMode::streaming;
  OnboardFormat onboard_format = OnboardFormat::auto_select;
  double onboard_lead_s = 1.0;  // go -> the trajectories start: compiled, uploaded, defined
};

struct RadioConfig {
  int id = 0;  // the dongle index used in drone URIs
  RadioDriver driver = RadioDriver::crazyradio;
  std::string serial;                                // optional: bind this id to a dongle serial
  MockDongle mock_dongle = MockDongle::crazyradio2;  // driver: mock only
};

// One firmware parameter flockd sets at connect, by its TOC name (docs/configuration.md,
// "Firmware parameters"). The value is checked against the parameter's TOC type only at
// connect, since only the drone's TOC knows the type.
struct FirmwareParam {
  std::string name;  // "group.name", e.g. stabilizer.controller
  double value = 0.0;
  bool operator==(const FirmwareParam&) const = default;
};

// The controller flockd sets for full-state setpoints when the config sets none: the stock
// PID ignores a setpoint's velocity and acceleration, Mellinger flies them as feed-forward.
inline constexpr std::string_view kControllerParam = "stabilizer.controller";
inline constexpr double kMellingerController = 2;
// With positioning.source: external, unless firmware_params says otherwise.
inline constexpr std::string_view kExtPosStdDevParam = "locSrv.extPosStdDev";
inline constexpr std::string_view kExtQuatStdDevParam = "locSrv.extQuatStdDev";
inline constexpr double kExternalPosStdDev = 1e-3;   // m
inline constexpr double kExternalQuatStdDev = 0.05;  // rad
// With drones[].initial_yaw not 0: the Kalman filter's initial heading, then its re-init.
inline constexpr std::string_view kInitialYawParam = "kalman.initialYaw";
inline constexpr std::string_view kResetEstimationParam = "kalman.resetEstimation";

// The battery watch in flight (docs/configuration.md, "battery"): each drone's pm.vbat,
// logged in a second block. Below warning_v for hold_s: an event. Below critical_v for
// hold_s: the drone leaves the formation and lands where it is, the others reshape. The
// voltages are under load (a hovering Crazyflie 2.1 sags 0.2-0.4 V from rest); the
// defaults sit at and above the firmware's own low level (pm.lowVoltage, 3.2 V,
// platform_defaults_cf2.h), where the firmware only blinks its LEDs.
struct BatteryLevels {
  double warning_v = 3.4;
  double critical_v = 3.2;
  // At rest (motors off), before a take-off: below, preflight keeps the drone on the
  // ground. A charged 1S LiPo rests at 4.2 V; Crazyswarm2's cf21 type warns below 3.8 V.
  double takeoff_min_v = 3.8;
  bool operator==(const BatteryLevels&) const = default;
};

struct BatteryConfig {
  double period_s = 0.5;  // 0 or in [0.1, 2.5]: the pm log block's period; 0: not watched
  double hold_s = 1.0;    // below a level this long before it counts (a climb's sag is not)
  BatteryLevels levels;   // for drones whose type sets none
};

// The checks before a take-off (daemon/preflight.hpp; docs/operations.md, "Preflight").
struct PreflightConfig {
  bool on_takeoff = true;        // run on every takeoff: a no-go drone stays on the ground
  double min_ack_rate = 0.9;     // the link's acks over its last second
  double max_latency_ms = 10.0;  // the link's median latency
  // Retransmissions per acked packet over its last second: a link that loses packets
  // still gets its acks, after retries (30 % loss each way: about 1 retry a packet).
  double max_retries = 0.5;
  // The acks' mean signal over the last second, where the dongle measures it (a Crazyradio
  // 2.0 from firmware 5.3): weaker is a no-go. 5 dB above the Crazyflie nRF51's sensitivity
  // at 2 Mbit/s (-85 dBm): a link this weak drops packets when a body or a prop turns.
  double min_rssi_dbm = -80.0;
  // The oldest CRTP protocol flockd flies: 7, firmware 2023.11, just before the oldest it
  // has flown (the SITL tier's, April 2024). Older firmware is a no-go.
  int min_protocol = 7;
};

// Where flockctl scan and flockd --scan look (docs/operations.md, "Scan"): every configured
// drone's address, and these, on every channel of the range at every rate listed. The
// configured places are always looked at.
struct ScanConfig {
  int first_channel = 0;  // channels: [first, last]
  int last_channel = crtp::kMaxRadioChannel;
  std::vector<crtp::DataRate> rates = {crtp::DataRate::rate_2m, crtp::DataRate::rate_1m,
                                       crtp::DataRate::rate_250k};
  // Besides the drones' own: the factory default, a Crazyflie fresh from the box.
  std::vector<std::uint64_t> addresses = {crtp::kDefaultAddress};
  // [first, last], at most kMaxScanRange addresses (each costs a sweep per rate).
  std::optional<std::pair<std::uint64_t, std::uint64_t>> address_range;
  int arc = 1;  // retries per channel while scanning (cflib scans with 1)
};
inline constexpr std::uint64_t kMaxScanRange = 256;

// Settings shared by the drones that name this type (drones[].type), as Crazyswarm2's
// robot_types.
struct DroneTypeConfig {
  std::string name;
  std::vector<FirmwareParam> firmware_params;
  std::optional<BatteryLevels> battery;  // over the top-level battery levels
};

struct DroneConfig {
  std::string name;
  std::string type;  // a drone_types name, or empty
  std::string uri;   // validated with crtp::parse_uri
  Vec3 initial_position = Vec3::Zero();
  double initial_yaw = 0.0;  // rad (degrees in YAML)
  std::string mocap_name;    // its rigid body in the mocap; empty: its name
  // Where it lands with mission.landing: pads (required then, and only then).
  std::optional<Vec3> landing_pad;
  std::vector<FirmwareParam> firmware_params;  // over its type's and the top-level ones
};

struct FormationConfig {
  formation::ShapeSpec shape;
  formation::FormationLimits limits;
};

// One step of a scripted mission (mission.script); docs/configuration.md, "Scripted missions".
enum class ScriptAction {
  takeoff,
  assemble,
  go,
  pause,
  resume,
  formation,
  detach,
  attach,
  land,
  estop,
  wait,
  fault
};
std::string_view to_string(ScriptAction a);

// Simulated faults (mock radio only). Drone faults: dead alive loss latency reboot; dongle
// faults: unplug replug stall.
enum class SimFault {
  dead,
  alive,
  loss,
  latency,
  reboot,
  unplug,
  replug,
  stall,
  occluded,    // the mock mocap loses one drone for `value` s
  mocap_down,  // the mock mocap sends nothing for `value` s
  battery,     // one drone's battery sags by `value` V from now on (modelled firmware)
  signal       // one drone's signal to its dongle is `value` dBm from now on (-40 at start)
};
std::string_view to_string(SimFault f);
bool is_dongle_fault(SimFault f);
// Faults of the mock mocap as a whole (no drone, no radio).
bool is_mocap_fault(SimFault f);
// loss (a probability), latency, occluded and mocap_down (seconds), battery (volts) take a
// value.
bool fault_takes_value(SimFault f);

struct ScriptStep {
  ScriptAction action = ScriptAction::wait;
  // Start this long after the previous step started; absent: when the mission has settled
  // after the previous step.
  std::optional<double> after_s;
  double duration_s = 0.0;  // wait: how long (required for wait, > 0)
  // detach/attach (required), land/estop (optional: one drone), fault (drone faults: required)
  std::string drone;
  std::optional<int> radio;         // fault (dongle faults: required, a declared radio id)
  SimFault fault = SimFault::dead;  // fault (required)
  // fault loss: probability in [0, 1] (required for loss); latency: seconds in [0, 1]
  // (required for latency); occluded, mocap_down: seconds in (0, 3600] (required);
  // battery: volts in [0, 4] (required); signal: dBm in [-127, 0] (required)
  double value = 0.0;
  // formation (required): same keys and validation as formation.shape
  std::optional<formation::ShapeSpec> shape;
  int line = 0;  // 1-based source line of the step (for logs and errors at run time)
};

struct MissionConfig {
  double takeoff_height = 1.0;             // m above each drone's initial position
  double takeoff_speed = 0.5;              // m/s
  double land_speed = 0.4;                 // m/s
  int min_drones = 1;                      // fewer attached drones than this: do not fly / land
  formation::TransitionLimits transition;  // assembly and reshape limits
  double keep_out_radius = 0.6;            // around a lost drone's last position (m)
  // Take-off is refused while a drone reports a position further than this from where it
  // should stand (its initial position, or where it was landed).
  double start_tolerance_m = 0.25;
  double connect_timeout_s = 3.0;  // start-up waits this long for the drones to answer
  std::vector<ScriptStep> script;  // empty: commands come from the control socket
  // Where the drones land: home (initial positions), in_place (straight down, when every
  // pair is d_min apart horizontally; else home), pads (drones[].landing_pad).
  formation::LandingMode landing = formation::LandingMode::home;
};

struct HealthConfig {
  double degraded_after_s = 0.1;  // no ack for this long: DEGRADED
  // No ack for this long: LOST. Before the firmware's own 0.5 s level-out, while the lost
  // drone is still on its last setpoint (predictable) and a drone close behind it still
  // has time to step aside; at 100 Hz even 30 % loss misses 30 acks in a row ~1e-16.
  double lost_after_s = 0.3;
  LostPolicy on_link_back = LostPolicy::land;
  bool estop_watchdog = false;  // arm the firmware supervisor's emergency-stop watchdog
  // A member's link DEGRADED in flight with a drone trailing it too close to stop short of
  // it: the drones in its way step aside at once (it keeps its slot), and back if it
  // recovers. 0.2 s earlier than at LOST is what a column 0.7 m apart at 1.5 m/s needs.
  bool brace = true;
};

struct TelemetryConfig {
  double period_s = 0.02;  // 0 or in [0.01, 1]; 0: no telemetry log block
};

struct ControlConfig {
  std::string socket_path = "/run/flockd/control.sock";
  std::string group;          // empty: the daemon's own group
  std::uint32_t mode = 0660;  // octal in YAML as a string "0660" or an integer
  int max_clients = 16;
};

// The live view (docs/live-view.md): a page served by flockd itself, opt-in.
struct WebConfig {
  bool enabled = false;
  std::string listen = "127.0.0.1:8080";  // a non-loopback address is a choice (warned)
  double rate_hz = 10.0;                  // frames a second to every browser
  std::string token_file;                 // empty: "web-token" beside control.socket
  int max_clients = 64;
};

struct RecordingConfig {
  std::string path;  // empty: no recording
  double flush_interval_s = 0.5;
};

struct SimulationConfig {
  std::uint64_t seed = 1;
  bool realtime = false;  // false: simulated clock, as fast as it runs
  // The simulated onboard positioning system (positioning.source: onboard), fused by each
  // drone's Kalman filter (sim/kalman_core.hpp):
  double position_noise_m = 0.002;  // std of each position measurement
  double position_rate_hz = 100.0;  // measurements per second
  double position_bias_m = 0.0;     // std of each drone's constant offset, per axis
  // The real world's spread, drawn per drone and per run from the seed (sim/dynamics.hpp):
  formation::Vec3 wind = formation::Vec3::Zero();  // steady, m/s, world
  double gusts_m_s = 0.1;     // std of the gusts per horizontal axis (indoor drafts)
  double gust_time_s = 2.0;   // their correlation time
  double mass_spread = 0.02;  // relative std of each drone's mass (27 g nominal)
  int protocol_version = 12;  // what the simulated drones' platform service answers
  // Their firmware tag (13:1): where releases differ, the simulated build behaves as the
  // tag's (the compressed trajectories' yaw scale changed in 2026.08).
  std::string firmware_version = "2026.08";
  double motor_spread = 0.03;    // relative std of each motor's thrust
  double tilt_spread_deg = 0.5;  // std of each drone's thrust axis tilt, per body axis
  // The mock mocap (positioning.source: external): every drone's truth served over the
  // plain input at this rate, with this white noise and latency (exposure to send).
  double mocap_rate_hz = 100.0;
  double mocap_noise_m = 0.001;
  double mocap_latency_ms = 5.0;
  SimFirmware firmware = SimFirmware::modelled;
  std::string sitl_binary;   // the cf2 executable; empty: $FLOCKD_SITL_CF2 at load
  std::string sitl_log_dir;  // each instance's output as NAME.log here; empty: discarded
  // Where a simulated drone really listens, when not where its URI says (a drone flashed
  // with another channel or address): drone name -> URI. For scan's tests and demos.
  std::vector<std::pair<std::string, crtp::RadioUri>> listen_at;
  // Simulated Crazyflies in the room that no drone of the config is (one fresh from the
  // box): their URIs. They stay on the ground, off every pad.
  std::vector<crtp::RadioUri> unconfigured;
};

struct FlightConfig {
  std::string source;  // file the config came from
  StreamConfig stream;
  std::vector<RadioConfig> radios;
  std::vector<DroneConfig> drones;
  std::vector<FirmwareParam> firmware_params;  // for every drone
  std::vector<DroneTypeConfig> drone_types;
  FormationConfig formation;
  formation::TrajectorySpec trajectory;
  MissionConfig mission;
  HealthConfig health;
  TelemetryConfig telemetry;
  BatteryConfig battery;
  PreflightConfig preflight;
  ScanConfig scan;
  ControlConfig control;
  WebConfig web;
  RecordingConfig recording;
  PositioningConfig positioning;
  SimulationConfig simulation;
  // The flight area (arena); a config without one gets formation::default_arena, sized from
  // the pads, the initial positions and the trajectory with its slots (is_default).
  formation::ArenaSpec arena;
};

// Which level of the config gave a drone's parameter (precedence drone > type > all).
// Where an effective parameter comes from: a level of firmware_params, or a default flockd
// adds: the Mellinger for full state, the external positions' std for motion capture.
enum class ParamSource { all, type, drone, full_state_default, external_default, initial_yaw };
std::string_view to_string(ParamSource s);

struct EffectiveParam {
  std::string name;
  double value = 0.0;
  ParamSource source = ParamSource::all;
  bool operator==(const EffectiveParam&) const = default;
};

// The parameters flockd writes to drone `drone` at connect: the top-level ones, then its
// type's, then its own, a later level replacing a name an earlier one gave (in the order
// first given); with full-state setpoints and no stabilizer.controller at any level,
// stabilizer.controller = 2 (Mellinger) last.
std::vector<EffectiveParam> effective_firmware_params(const FlightConfig& config,
                                                      std::size_t drone);

// Drone `drone`'s battery levels: its type's, else the top-level ones.
BatteryLevels battery_levels(const FlightConfig& config, std::size_t drone);

}  // namespace flockd::config
