#include "config/config_loader.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <system_error>
#include <tuple>

#include "base/listen_address.hpp"
#include "config/overrides.hpp"
#include "config/waypoints_csv.hpp"
#include "config/yaml_reader.hpp"
#include "crtp/uri.hpp"
#include "formation/arena.hpp"
#include "formation/formation_shape.hpp"
#include "formation/vc_trajectory.hpp"

namespace flockd::config {

using formation::LineAxis;
using formation::ShapeKind;
using formation::YawMode;

std::string Diagnostic::to_string() const {
  std::string s = file;
  if (line > 0) s += ":" + std::to_string(line) + ":" + std::to_string(column);
  s += ": ";
  if (!key.empty()) s += key + ": ";
  return s + reason;
}

std::string to_string(const std::vector<Diagnostic>& diagnostics) {
  std::string out;
  for (const auto& d : diagnostics) out += d.to_string() + "\n";
  return out;
}

namespace {

const std::vector<std::string> kSections = {"stream",      "radios",      "firmware_params",
                                            "drone_types", "drones",      "formation",
                                            "trajectory",  "mission",     "health",
                                            "telemetry",   "battery",     "preflight",
                                            "scan",        "control",     "web",
                                            "recording",   "positioning", "simulation",
                                            "arena"};

constexpr std::array kSetpointKinds{SetpointKind::full_state, SetpointKind::position};
constexpr std::array kStreamModes{StreamMode::streaming, StreamMode::onboard,
                                  StreamMode::auto_select};
constexpr std::array kOnboardFormats{OnboardFormat::auto_select, OnboardFormat::compressed,
                                     OnboardFormat::poly4d};
constexpr std::array kRadioDrivers{RadioDriver::crazyradio, RadioDriver::mock, RadioDriver::udp};
constexpr std::array kMockDongles{MockDongle::crazyradio2, MockDongle::crazyradio_pa};
constexpr std::array kLostPolicies{LostPolicy::land, LostPolicy::stop};
constexpr std::array kPositioningSources{PositioningSource::onboard, PositioningSource::external};
constexpr std::array kSimFirmwares{SimFirmware::modelled, SimFirmware::sitl};
constexpr std::array kMocapProtocols{MocapProtocol::plain, MocapProtocol::natnet,
                                     MocapProtocol::qualisys};
constexpr std::array kMocapStreams{MocapStream::udp, MocapStream::tcp};
constexpr std::array kPoseDeliveries{PoseDelivery::broadcast, PoseDelivery::unicast};
constexpr std::array kMocapTrackings{MocapTracking::rigid_bodies, MocapTracking::single_marker};
constexpr std::array kMocapUpAxes{MocapUpAxis::z, MocapUpAxis::y};
constexpr std::array kPoseSends{PoseSend::positions, PoseSend::poses};
constexpr std::array kLandingModes{formation::LandingMode::home, formation::LandingMode::in_place,
                                   formation::LandingMode::pads};
constexpr std::array kShapeKinds{ShapeKind::polygon, ShapeKind::line,   ShapeKind::grid,
                                 ShapeKind::wedge,   ShapeKind::layers, ShapeKind::offsets};
constexpr std::array kLayerShapes{ShapeKind::polygon, ShapeKind::line, ShapeKind::grid,
                                  ShapeKind::wedge};
constexpr std::array kLineAxes{LineAxis::lateral, LineAxis::longitudinal, LineAxis::vertical};
constexpr std::array kYawModes{YawMode::path_facing, YawMode::fixed, YawMode::waypoints};
constexpr std::array kScriptActions{
    ScriptAction::takeoff, ScriptAction::assemble,  ScriptAction::go,     ScriptAction::pause,
    ScriptAction::resume,  ScriptAction::formation, ScriptAction::detach, ScriptAction::attach,
    ScriptAction::land,    ScriptAction::estop,     ScriptAction::wait,   ScriptAction::fault};
constexpr std::array kObstacleKinds{formation::ObstacleKind::box,
                                    formation::ObstacleKind::cylinder};
constexpr std::array kSimFaults{SimFault::dead,       SimFault::alive,   SimFault::loss,
                                SimFault::latency,    SimFault::reboot,  SimFault::unplug,
                                SimFault::replug,     SimFault::stall,   SimFault::occluded,
                                SimFault::mocap_down, SimFault::battery, SimFault::signal};

// Shortest arc radius, line, figure-eight (m): a 1e-300 m radius makes the speed cap 0.
constexpr double kMinLength = 0.01;
// The brief's default: a polygon whose radius is d_max, as in the paper.
constexpr double kDefaultDMax = 1.414;
// sockaddr_un::sun_path is 108 bytes with the terminating NUL.
constexpr std::size_t kMaxSocketPath = 107;
constexpr int kMaxRadioId = 31;
// x, y, z of a waypoint or an offset, and its yaw (degrees).
const std::array kWaypointRanges{kCoordinate, kCoordinate, kCoordinate, kWaypointYawDegrees};
// A step's after_s, a wait's duration_s (s).
const Range kStepDelay = Range::closed(0, 3600);

// The keys that describe one shape (besides shape, d_min, d_max and phase).
std::vector<std::string> shape_keys(ShapeKind k) {
  switch (k) {
    case ShapeKind::polygon:
      return {"radius", "side"};
    case ShapeKind::line:
      return {"spacing", "axis"};
    case ShapeKind::grid:
      return {"spacing", "columns"};
    case ShapeKind::wedge:
      return {"spacing", "angle"};
    case ShapeKind::layers:
      return {"layers", "layer_spacing", "layer_shape"};
    case ShapeKind::offsets:
      return {"offsets"};
  }
  return {};
}

// Why a key of another shape is not read here: "does not apply to shape polygon (it is a key
// of line, grid, wedge)"; nullopt for a key no shape has.
std::optional<std::string> other_shape_key(ShapeKind kind, std::string_view key) {
  std::string users;
  for (ShapeKind k : kShapeKinds) {
    const auto keys = shape_keys(k);
    if (std::find(keys.begin(), keys.end(), key) != keys.end()) {
      users += (users.empty() ? "" : ", ") + std::string(to_string(k));
    }
  }
  if (users.empty()) return std::nullopt;
  return "does not apply to shape " + std::string(to_string(kind)) + " (it is a key of " + users +
         ")";
}

// The keys a script step takes besides `do`; for a fault, the ones of its kind.
std::vector<std::string> step_keys(ScriptAction a) {
  switch (a) {
    case ScriptAction::formation:
      return {"after_s", "shape"};
    case ScriptAction::detach:
    case ScriptAction::attach:
    case ScriptAction::land:
    case ScriptAction::estop:
      return {"after_s", "drone"};
    case ScriptAction::wait:
      return {"after_s", "duration_s"};
    case ScriptAction::fault:
      return {"after_s", "fault", "drone", "radio", "value"};
    case ScriptAction::takeoff:
    case ScriptAction::assemble:
    case ScriptAction::go:
    case ScriptAction::pause:
    case ScriptAction::resume:
      break;
  }
  return {"after_s"};
}

std::vector<std::string> fault_keys(SimFault f) {
  if (is_dongle_fault(f)) return {"after_s", "fault", "radio"};
  if (is_mocap_fault(f)) return {"after_s", "fault", "value"};
  if (fault_takes_value(f)) return {"after_s", "fault", "drone", "value"};
  return {"after_s", "fault", "drone"};
}

// Every key of any step.
const std::vector<std::string> kStepKeys = {"after_s", "duration_s", "drone", "radio",
                                            "fault",   "value",      "shape"};

// Actions that need the swarm in the air.
bool is_airborne(ScriptAction a) {
  return a == ScriptAction::assemble || a == ScriptAction::go || a == ScriptAction::formation ||
         a == ScriptAction::pause || a == ScriptAction::resume;
}

// A step written as a bare action name cannot give the keys these need.
bool needs_keys(ScriptAction a) {
  return a == ScriptAction::formation || a == ScriptAction::detach || a == ScriptAction::attach ||
         a == ScriptAction::wait || a == ScriptAction::fault;
}

std::string join(const std::vector<std::string>& words) {
  std::string out;
  for (const auto& w : words) out += (out.empty() ? "" : ", ") + w;
  return out;
}

bool is_name_char(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
}

bool valid_name(std::string_view v) {
  return !v.empty() && v.size() <= 32 && std::all_of(v.begin(), v.end(), is_name_char);
}

// A firmware parameter's TOC name: group.name, each part C-identifier characters, as the
// firmware's PARAM_GROUP_START and PARAM_ADD macros spell them.
bool valid_param_name(std::string_view v) {
  const auto dot = v.find('.');
  if (dot == std::string_view::npos || dot == 0 || dot + 1 == v.size()) return false;
  if (v.find('.', dot + 1) != std::string_view::npos) return false;
  return std::all_of(v.begin(), v.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.';
  });
}

std::optional<std::string> read_text_file(const std::filesystem::path& path, std::string& error) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    error = "is a directory";
    return std::nullopt;
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    error = std::generic_category().message(errno);
    return std::nullopt;
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) {
    error = std::generic_category().message(errno);
    return std::nullopt;
  }
  return ss.str();
}

// Octal permission bits, written 0660, "0660", 660 or 0o660.
std::optional<std::uint32_t> parse_mode(std::string_view s) {
  if (s.starts_with("0o")) s.remove_prefix(2);
  if (s.empty() || s.size() > 4) return std::nullopt;
  std::uint32_t v = 0;
  for (char c : s) {
    if (c < '0' || c > '7') return std::nullopt;
    v = v * 8 + static_cast<std::uint32_t>(c - '0');
  }
  return v <= 0777 ? std::optional(v) : std::nullopt;
}

// The link a URI names: two drones on the same link would answer each other's packets.
using LinkKey = std::tuple<std::string, int, crtp::DataRate, std::uint64_t>;
LinkKey link_of(const crtp::RadioUri& u) {
  std::string dongle = std::holds_alternative<int>(u.dongle)
                           ? "#" + std::to_string(std::get<int>(u.dongle))
                           : std::get<std::string>(u.dongle);
  return {dongle, u.channel, u.rate, u.address};
}

class ConfigReader {
 public:
  ConfigReader(DiagnosticSink& sink, std::filesystem::path base_dir)
      : sink_(sink), base_dir_(std::move(base_dir)) {}

  FlightConfig read(const YAML::Node& root);

 private:
  struct SeenDrone {
    Field uri_field;
    std::optional<crtp::RadioUri> uri;
    Field item;                        // drones[i]
    std::optional<Field> landing_pad;  // drones[i].landing_pad, when given
    std::optional<Field> mocap_name;   // drones[i].mocap_name, when given
  };
  std::optional<Field> source_field_;  // positioning.source, when given
  std::optional<Field> mocap_field_;   // positioning.mocap, when given

  void read_stream(const Field& f, StreamConfig& s);
  void read_radios(const std::optional<Field>& f, std::vector<RadioConfig>& radios);
  // A map of group.name: number; a key without a dot may hold its group's parameters as a
  // map, as Crazyswarm2 writes them (stabilizer: {controller: 2}).
  void read_firmware_params(const Field& f, std::vector<FirmwareParam>& out);
  void read_drone_types(const Field& f, std::vector<DroneTypeConfig>& types);
  void read_drones(const Field& f, std::vector<DroneConfig>& drones);
  void check_drone_radios(const std::vector<RadioConfig>& radios);
  // drones[].landing_pad against mission.landing: given for every drone with pads (and only
  // then), pairwise at least d_min apart horizontally.
  void check_landing_pads(const FlightConfig& cfg, const std::optional<Field>& landing);
  void read_formation(const std::optional<Field>& f, FormationConfig& fc);
  void read_shape_keys(MapReader& m, ShapeKind kind, formation::ShapeSpec& s);
  // The cross-key rules and the slots for the number of drones; errors at `field`'s key.
  bool check_feasible(const Field& field, const formation::ShapeSpec& shape,
                      const formation::FormationLimits& limits);
  void read_trajectory(const Field& f, formation::TrajectorySpec& t);
  std::optional<formation::WaypointsSegment> read_waypoints(const Field& f,
                                                            std::optional<bool> with_yaw);
  std::optional<formation::WaypointsSegment> read_waypoints_file(const Field& f,
                                                                 std::optional<bool> with_yaw);
  std::optional<formation::SegmentSpec> read_segment(const Field& f, std::optional<bool> with_yaw);
  void read_mission(const std::optional<Field>& f, FlightConfig& cfg);
  void read_script(const Field& f, const FlightConfig& cfg, std::vector<ScriptStep>& script);
  std::optional<ScriptStep> read_step(const Field& item, const FlightConfig& cfg);
  std::optional<formation::ShapeSpec> read_step_shape(const Field& f,
                                                      const formation::FormationLimits& limits);
  // A step's drone: a declared name. Its index in cfg.drones, or nullopt (reported).
  std::optional<std::size_t> read_drone_name(const Field& f, const FlightConfig& cfg,
                                             std::string& out);
  // A simulated fault on a drone or a radio needs driver: mock.
  void check_mock_drone(const Field& f, const FlightConfig& cfg, std::size_t drone);
  void read_health(const std::optional<Field>& f, HealthConfig& h, double rate_hz);
  void read_telemetry(const Field& f, TelemetryConfig& t);
  void read_battery(const Field& f, BatteryConfig& b);
  void read_preflight(const Field& f, PreflightConfig& p);
  void read_scan(const Field& f, ScanConfig& sc);
  std::optional<std::uint64_t> read_address(const Field& f);
  void read_sim_places(MapReader& m, const std::vector<DroneConfig>& drones, SimulationConfig& s);
  // `period_s`: 0 (meaning `zero_means`) or within `range`.
  void read_period_or_zero(MapReader& m, double& out, const Range& range,
                           std::string_view zero_means);
  void read_battery_levels(MapReader& m, const Field& f, BatteryLevels& levels);
  void read_control(const Field& f, ControlConfig& c);
  void read_recording(const Field& f, RecordingConfig& r);
  void read_web(const Field& f, WebConfig& w);
  void read_positioning(const Field& f, PositioningConfig& p);
  void read_mocap(const Field& f, MocapConfig& m);
  // External positioning: a mocap section, every drone's body named once, and on each
  // dongle the packed broadcasts' ids (the address's last byte) told apart.
  void check_mocap(const FlightConfig& cfg, const std::optional<Field>& positioning);
  void read_simulation(const Field& f, const std::vector<DroneConfig>& drones, SimulationConfig& s);
  // arena: the box, the polygon, the margin, the obstacles; then the drones' positions and
  // pads against them. Without one: the default sized from the flight.
  void read_arena(const std::optional<Field>& f, FlightConfig& cfg);
  std::optional<formation::Obstacle> read_obstacle(const Field& item,
                                                   const formation::ArenaSpec& a);
  void check_ground_points(const FlightConfig& cfg, const Field& arena_field);
  // min and max (both required), each coordinate of max above min's; errors at max[k].
  std::optional<std::pair<Vec3, Vec3>> read_box(MapReader& m);

  // A required number, reported when missing.
  std::optional<double> required_number(MapReader& m, std::string_view key, const Range& range);
  std::optional<formation::Vec3> read_point(const Field& f);  // z above the ground
  bool not_zero(const Field& f, double v);

  DiagnosticSink& sink_;
  std::filesystem::path base_dir_;
  Field root_field_;
  bool radios_declared_ = false;
  bool radios_ok_ = true;
  bool formation_ok_ = false;           // the formation section read without errors
  std::optional<Field> landing_field_;  // mission.landing, when given
  bool landing_ok_ = true;
  std::vector<SeenDrone> seen_drones_;
  std::vector<Field> obstacle_fields_;                 // arena.obstacles[k], as read
  std::optional<formation::VcTrajectory> trajectory_;  // built by read_trajectory
  std::vector<std::string> drone_type_names_;
};

std::optional<double> ConfigReader::required_number(MapReader& m, std::string_view key,
                                                    const Range& range) {
  auto f = m.require(key);
  if (!f) return std::nullopt;
  return read_number(sink_, *f, range);
}

std::optional<formation::Vec3> ConfigReader::read_point(const Field& f) {
  auto p = read_vec3(sink_, f);
  if (p && !(p->z() > 0.0)) {
    sink_.error(f.path + "[2]", f.item(2).mark(),
                "z must be > 0 (above the ground), got " + format_number(p->z()));
    return std::nullopt;
  }
  return p;
}

bool ConfigReader::not_zero(const Field& f, double v) {
  if (v != 0.0) return true;
  sink_.error(f.path, f.mark(), "must not be 0");
  return false;
}

FlightConfig ConfigReader::read(const YAML::Node& root) {
  FlightConfig cfg;
  cfg.formation.limits.d_max = kDefaultDMax;
  root_field_ = Field{root, "", root.Mark()};
  MapReader top(sink_, root_field_);
  if (!top.valid()) return cfg;

  if (auto f = top.get("stream")) read_stream(*f, cfg.stream);
  read_radios(top.get("radios"), cfg.radios);
  if (auto f = top.get("firmware_params")) read_firmware_params(*f, cfg.firmware_params);
  if (auto f = top.get("drone_types")) read_drone_types(*f, cfg.drone_types);
  if (auto f = top.require("drones")) read_drones(*f, cfg.drones);
  check_drone_radios(cfg.radios);
  read_formation(top.get("formation"), cfg.formation);
  if (auto f = top.require("trajectory")) read_trajectory(*f, cfg.trajectory);
  read_mission(top.get("mission"), cfg);
  check_landing_pads(cfg, landing_field_);
  read_health(top.get("health"), cfg.health, cfg.stream.rate_hz);
  if (auto f = top.get("telemetry")) read_telemetry(*f, cfg.telemetry);
  if (auto f = top.get("battery")) read_battery(*f, cfg.battery);
  if (auto f = top.get("preflight")) read_preflight(*f, cfg.preflight);
  if (auto f = top.get("scan")) read_scan(*f, cfg.scan);
  if (auto f = top.get("control")) read_control(*f, cfg.control);
  if (auto f = top.get("recording")) read_recording(*f, cfg.recording);
  if (auto f = top.get("web")) read_web(*f, cfg.web);
  const auto positioning = top.get("positioning");
  if (positioning) read_positioning(*positioning, cfg.positioning);
  check_mocap(cfg, positioning);
  if (auto f = top.get("simulation")) read_simulation(*f, cfg.drones, cfg.simulation);
  if (cfg.simulation.firmware == SimFirmware::sitl &&
      cfg.positioning.source == PositioningSource::external && cfg.positioning.mocap &&
      cfg.positioning.mocap->delivery == PoseDelivery::broadcast && source_field_) {
    // CrazySim's firmware gives every instance the compiled-in RADIO_ADDRESS
    // (configblocksitl.c), so each takes the packed items for id E7 only: none of flockd's.
    sink_.error(source_field_->path, source_field_->mark(),
                "external positioning by broadcast does not reach the SITL firmware: every "
                "cf2 instance answers packed poses for address byte E7 only; set "
                "positioning.mocap.delivery: unicast");
  }
  // Last: the default arena is sized from a config that is otherwise valid.
  read_arena(top.get("arena"), cfg);
  top.finish();
  return cfg;
}

void ConfigReader::read_stream(const Field& f, StreamConfig& s) {
  MapReader m(sink_, f);
  m.number("rate_hz", s.rate_hz, Range::positive(1000));
  m.enumeration("setpoint", s.setpoint, kSetpointKinds);
  m.number("lookahead_s", s.lookahead_s, Range::closed(0, 1));
  m.integer("priority", s.priority, 0, 99);
  m.boolean("lock_memory", s.lock_memory);
  m.enumeration("mode", s.mode, kStreamModes);
  m.enumeration("onboard_format", s.onboard_format, kOnboardFormats);
  m.number("onboard_lead_s", s.onboard_lead_s, Range::closed(0.2, 10));
  m.finish();
}

void ConfigReader::read_radios(const std::optional<Field>& f, std::vector<RadioConfig>& radios) {
  radios.clear();
  if (!f || f->node.IsNull()) {
    radios.push_back(RadioConfig{});  // one crazyradio, id 0
    return;
  }
  radios_declared_ = true;
  const std::size_t errors_before = sink_.count();
  auto items = read_sequence(sink_, *f, kMaxRadioId + 1);
  if (!items) {
    radios_ok_ = false;
    return;
  }
  if (items->empty()) {
    sink_.error(f->path, f->mark(),
                "at least one radio is needed (leave radios out for one crazyradio with id 0)");
  }
  std::map<int, Field> ids;
  std::map<std::string, Field> serials;
  for (const Field& item : *items) {
    MapReader m(sink_, item);
    RadioConfig r;
    if (auto id = m.require("id")) {
      if (auto v = read_integer(sink_, *id, 0, kMaxRadioId)) {
        r.id = static_cast<int>(*v);
        if (auto [it, fresh] = ids.emplace(r.id, *id); !fresh) {
          const std::string& first = it->second.path;  // radios[i].id
          sink_.error(id->path, id->mark(),
                      "radio id " + std::to_string(r.id) + " is declared twice (first as " +
                          first.substr(0, first.find(']') + 1) + " at " +
                          sink_.where(it->second.path, it->second.mark()) + ")");
        }
      }
    }
    m.enumeration("driver", r.driver, kRadioDrivers);
    if (auto serial = m.get("serial")) {
      if (auto v = read_string(sink_, *serial)) {
        r.serial = *v;
        if (!r.serial.empty()) {
          if (auto [it, fresh] = serials.emplace(r.serial, *serial); !fresh) {
            sink_.error(serial->path, serial->mark(),
                        "serial \"" + r.serial + "\" is given twice (first at " +
                            sink_.where(it->second.path, it->second.mark()) + ")");
          }
        }
      }
    }
    if (auto kind = m.get("mock_dongle")) {
      if (r.driver != RadioDriver::mock) {
        sink_.error(kind->path, kind->mark(),
                    "mock_dongle is for driver: mock, this radio's driver is " +
                        std::string(to_string(r.driver)));
      }
    }
    m.enumeration("mock_dongle", r.mock_dongle, kMockDongles);
    m.finish();
    if (r.driver == RadioDriver::udp) {
      // The virtual dongle of every udp:// link: one, named UDP.
      const std::string udp(crtp::kUdpDongleSerial);
      if (!r.serial.empty() && r.serial != udp) {
        auto serial = m.get("serial");
        sink_.error(
            serial->path, serial->mark(),
            "a udp radio's serial is " + udp + " (udp:// links name it), got \"" + r.serial + "\"");
      } else if (auto [it, fresh] = serials.emplace(udp, item); !fresh && r.serial.empty()) {
        sink_.error(item.path, item.mark(),
                    "a second udp radio (the first at " +
                        sink_.where(it->second.path, it->second.mark()) +
                        "): one serves every udp:// link");
      }
      r.serial = udp;
    }
    radios.push_back(r);
  }
  radios_ok_ = sink_.count() == errors_before;
}

void ConfigReader::read_firmware_params(const Field& f, std::vector<FirmwareParam>& out) {
  if (f.node.IsNull()) return;
  if (!f.node.IsMap()) {
    sink_.error(
        f.path, f.mark(),
        "expected a map of group.name: value (stabilizer.controller: 2), got " + describe(f.node));
    return;
  }
  std::map<std::string, Field> seen;
  const auto add = [&](const std::string& name, const Field& value) {
    if (!valid_param_name(name)) {
      sink_.error(value.path, value.key_mark,
                  "a firmware parameter is group.name (letters, digits and '_' either side of "
                  "one dot, e.g. stabilizer.controller), got \"" +
                      name + "\"");
      return;
    }
    if (auto [it, fresh] = seen.emplace(name, value); !fresh) {
      sink_.error(value.path, value.key_mark,
                  "parameter " + name + " is given twice (also at " +
                      sink_.where(it->second.path, it->second.key_mark) + ")");
      return;
    }
    const auto v = read_number(sink_, value);
    if (!v) return;
    if (!std::isfinite(*v)) {
      sink_.error(value.path, value.mark(), "must be a finite number, got " + format_number(*v));
      return;
    }
    out.push_back({name, *v});
  };
  for (auto it = f.node.begin(); it != f.node.end(); ++it) {
    const std::string key = it->first.Scalar();
    const Field value{it->second, f.path + "." + key, it->first.Mark()};
    if (key.find('.') == std::string::npos && it->second.IsMap()) {
      for (auto jt = it->second.begin(); jt != it->second.end(); ++jt) {
        const std::string name = jt->first.Scalar();
        add(key + "." + name, Field{jt->second, value.path + "." + name, jt->first.Mark()});
      }
    } else {
      add(key, value);
    }
  }
}

void ConfigReader::read_drone_types(const Field& f, std::vector<DroneTypeConfig>& types) {
  if (f.node.IsNull()) return;
  if (!f.node.IsMap()) {
    sink_.error(f.path, f.mark(),
                "expected a map of type names to their settings ({heavy: {firmware_params: "
                "{...}}}), got " +
                    describe(f.node));
    return;
  }
  for (auto it = f.node.begin(); it != f.node.end(); ++it) {
    DroneTypeConfig t;
    t.name = it->first.Scalar();
    const Field item{it->second, f.path + "." + t.name, it->first.Mark()};
    if (!valid_name(t.name)) {
      sink_.error(
          item.path, item.key_mark,
          "a type name is 1 to 32 letters, digits, '_', '-' or '.', got \"" + t.name + "\"");
    }
    MapReader m(sink_, item);
    if (auto fp = m.get("firmware_params")) read_firmware_params(*fp, t.firmware_params);
    if (auto b = m.get("battery")) {
      MapReader bm(sink_, *b);
      t.battery = BatteryLevels{};
      read_battery_levels(bm, *b, *t.battery);
      bm.finish();
    }
    m.finish();
    drone_type_names_.push_back(t.name);
    types.push_back(std::move(t));
  }
}

void ConfigReader::read_drones(const Field& f, std::vector<DroneConfig>& drones) {
  auto items = read_sequence(sink_, f, kMaxDrones);
  if (!items) return;
  if (items->empty()) sink_.error(f.path, f.mark(), "at least one drone is needed");
  std::map<std::string, Field> names;
  std::map<LinkKey, Field> links;
  for (const Field& item : *items) {
    MapReader m(sink_, item);
    DroneConfig d;
    SeenDrone seen;
    if (auto name = m.require("name")) {
      if (auto v = read_string(sink_, *name)) {
        if (!valid_name(*v)) {
          sink_.error(
              name->path, name->mark(),
              "a name is 1 to 32 letters, digits, '_', '-' or '.', got " + describe(name->node));
        } else if (auto [it, fresh] = names.emplace(*v, *name); !fresh) {
          sink_.error(name->path, name->mark(),
                      "duplicate name \"" + *v + "\" (also " + it->second.path + " at " +
                          sink_.where(it->second.path, it->second.mark()) + ")");
        }
        d.name = *v;
      }
    }
    if (auto uri = m.require("uri")) {
      if (auto v = read_string(sink_, *uri)) {
        auto parsed = crtp::parse_uri(*v);
        if (!parsed) {
          sink_.error(uri->path, uri->mark(), parsed.error());  // names the URI and the part
        } else {
          seen.uri_field = *uri;
          seen.uri = parsed.value();
          if (auto [it, fresh] = links.emplace(link_of(parsed.value()), *uri); !fresh) {
            sink_.error(uri->path, uri->mark(),
                        "duplicate URI: " + it->second.path + " at " +
                            sink_.where(it->second.path, it->second.mark()) +
                            " already uses this radio link");
          }
        }
        d.uri = *v;
      }
    }
    if (auto type = m.get("type")) {
      if (auto v = read_string(sink_, *type)) {
        const bool declared = std::find(drone_type_names_.begin(), drone_type_names_.end(), *v) !=
                              drone_type_names_.end();
        if (!v->empty() && !declared) {
          sink_.error(type->path, type->mark(),
                      "unknown drone type \"" + *v + "\"" +
                          (drone_type_names_.empty() ? std::string(" (drone_types declares none)")
                                                     : suggestion_for(*v, drone_type_names_)));
        }
        d.type = *v;
      }
    }
    if (auto fp = m.get("firmware_params")) read_firmware_params(*fp, d.firmware_params);
    m.vec3("initial_position", d.initial_position);
    m.angle("initial_yaw", d.initial_yaw, Range::closed(-360, 360));
    seen.item = item;
    if (auto mn = m.get("mocap_name")) {
      seen.mocap_name = *mn;
      if (auto v = read_string(sink_, *mn)) {
        if (v->empty() || v->size() > 64) {
          sink_.error(mn->path, mn->mark(), "a mocap name is 1 to 64 bytes");
        } else {
          d.mocap_name = *v;
        }
      }
    }
    if (auto pad = m.get("landing_pad")) {
      seen.landing_pad = *pad;
      if (auto v = read_vec3(sink_, *pad)) d.landing_pad = *v;
    }
    m.finish();
    drones.push_back(d);
    seen_drones_.push_back(seen);
  }
}

void ConfigReader::check_drone_radios(const std::vector<RadioConfig>& radios) {
  if (!radios_ok_) return;
  std::string declared;
  for (const auto& r : radios) declared += (declared.empty() ? "" : ", ") + std::to_string(r.id);
  for (const SeenDrone& d : seen_drones_) {
    if (!d.uri) continue;
    if (const int* index = std::get_if<int>(&d.uri->dongle)) {
      const auto radio = std::find_if(radios.begin(), radios.end(),
                                      [&](const RadioConfig& r) { return r.id == *index; });
      const bool found = radio != radios.end();
      if (found && radio->driver == RadioDriver::udp) {
        sink_.error(
            d.uri_field.path, d.uri_field.mark(),
            "radio " + std::to_string(*index) + " is driver: udp, which serves only udp:// links");
      }
      if (!found) {
        sink_.error(d.uri_field.path, d.uri_field.mark(),
                    "radio " + std::to_string(*index) + " is not declared in radios (" +
                        (radios_declared_ ? "declared: " + declared
                                          : std::string("radios is left out, so there is only "
                                                        "one crazyradio with id 0")) +
                        ")");
      }
    } else {
      const auto& serial = std::get<std::string>(d.uri->dongle);
      const bool found = std::any_of(radios.begin(), radios.end(),
                                     [&](const RadioConfig& r) { return r.serial == serial; });
      if (!found && d.uri->udp) {
        sink_.error(d.uri_field.path, d.uri_field.mark(),
                    "udp:// links need a radio with driver: udp in radios");
      } else if (!found) {
        sink_.error(d.uri_field.path, d.uri_field.mark(),
                    "no radio in radios has serial \"" + serial + "\"");
      }
    }
  }
}

void ConfigReader::check_landing_pads(const FlightConfig& cfg,
                                      const std::optional<Field>& landing) {
  if (!landing_ok_) return;
  const bool pads = cfg.mission.landing == formation::LandingMode::pads;
  const std::string mode(to_string(cfg.mission.landing));
  const std::string landing_at =
      landing ? " (mission.landing at " + sink_.where(landing->path, landing->mark()) + ")"
              : " (the default)";
  const double d_min = cfg.formation.limits.d_min;
  for (std::size_t i = 0; i < seen_drones_.size() && i < cfg.drones.size(); ++i) {
    const SeenDrone& d = seen_drones_[i];
    if (!pads) {
      if (d.landing_pad) {
        sink_.error(d.landing_pad->path, d.landing_pad->mark(),
                    "only used with mission.landing: pads; mission.landing is " + mode +
                        landing_at + ", so this drone lands " +
                        (mode == "home" ? "at its initial_position" : "where it is"));
      }
      continue;
    }
    if (!d.landing_pad) {
      sink_.error(d.item.path + ".landing_pad", d.item.mark(),
                  "required with mission.landing: pads" + landing_at);
      continue;
    }
    if (!cfg.drones[i].landing_pad) continue;  // given but not a point: reported already
    const Vec3& p = *cfg.drones[i].landing_pad;
    for (std::size_t j = 0; j < i; ++j) {
      const SeenDrone& other = seen_drones_[j];
      if (!other.landing_pad || !cfg.drones[j].landing_pad) continue;
      const double apart = (p.head<2>() - cfg.drones[j].landing_pad->head<2>()).norm();
      if (apart < d_min - 1e-9) {
        char metres[32];
        std::snprintf(metres, sizeof metres, "%.3f", apart);
        sink_.error(d.landing_pad->path, d.landing_pad->mark(),
                    std::string(metres) + " m from " + other.landing_pad->path + " (at " +
                        sink_.where(other.landing_pad->path, other.landing_pad->mark()) +
                        ") horizontally, below formation.d_min " + format_number(d_min) +
                        ": the two drones would land on each other");
        break;
      }
    }
  }
}

void ConfigReader::read_shape_keys(MapReader& m, ShapeKind kind, formation::ShapeSpec& s) {
  switch (kind) {
    case ShapeKind::polygon: {
      m.number("radius", s.radius, Range::closed(0, 100));
      auto side = m.get("side");
      if (side) {
        if (auto v = read_number(sink_, *side, Range::closed(0, 100))) s.side = *v;
      }
      if (s.radius > 0.0 && s.side > 0.0) {
        sink_.error(side->path, side->mark(), "give radius or side, not both");
      }
      break;
    }
    case ShapeKind::line:
      m.number("spacing", s.spacing, Range::positive(100));
      m.enumeration("axis", s.axis, kLineAxes);
      break;
    case ShapeKind::grid:
      m.number("spacing", s.spacing, Range::positive(100));
      m.integer("columns", s.columns, 0, 1000);
      break;
    case ShapeKind::wedge:
      m.number("spacing", s.spacing, Range::positive(100));
      m.angle("angle", s.wedge_angle, Range::open(0, 180));
      break;
    case ShapeKind::layers: {
      m.integer("layers", s.layer_count, 1, 100);
      m.number("layer_spacing", s.layer_spacing, Range::positive(100));
      if (!m.contains("layer_shape") || m.enumeration("layer_shape", s.layer_shape, kLayerShapes)) {
        read_shape_keys(m, s.layer_shape, s);
      } else {
        for (ShapeKind k : kLayerShapes) {
          for (const auto& key : shape_keys(k)) m.ignore(key);
        }
      }
      break;
    }
    case ShapeKind::offsets: {
      auto f = m.require("offsets");
      if (!f) break;
      auto items = read_sequence(sink_, *f);
      if (!items) break;
      if (items->empty()) sink_.error(f->path, f->mark(), "needs at least one [x, y, z]");
      for (const Field& item : *items) {
        if (auto v =
                read_numbers(sink_, item, 3, 4, "[x, y, z] or [x, y, z, yaw]", kWaypointRanges)) {
          formation::Slot slot;
          slot.offset = formation::Vec3((*v)[0], (*v)[1], (*v)[2]);
          if (v->size() == 4) slot.yaw = formation::deg2rad((*v)[3]);
          s.offsets.push_back(slot);
        }
      }
      break;
    }
  }
}

void ConfigReader::read_formation(const std::optional<Field>& f, FormationConfig& fc) {
  const std::size_t errors_before = sink_.count();
  const Field field = f ? *f : Field{YAML::Node(), "formation", root_field_.key_mark};
  MapReader m(sink_, field);
  const bool shape_ok = !m.contains("shape") || m.enumeration("shape", fc.shape.kind, kShapeKinds);
  if (auto d_max = m.get("d_max")) {
    if (d_max->node.IsNull()) {
      fc.limits.d_max.reset();
    } else if (auto v = read_number(sink_, *d_max, Range::positive(1000))) {
      fc.limits.d_max = *v;
    }
  }
  m.number("d_min", fc.limits.d_min, Range::positive(100));
  m.angle("phase", fc.shape.phase, Range::closed(-360, 360));
  if (shape_ok) {
    read_shape_keys(m, fc.shape.kind, fc.shape);
  } else {
    for (ShapeKind k : kShapeKinds) {
      for (const auto& key : shape_keys(k)) m.ignore(key);
    }
  }
  const ShapeKind kind = fc.shape.kind;
  m.finish([&](std::string_view key) { return other_shape_key(kind, key); });

  if (!m.valid() || sink_.count() != errors_before) return;
  formation_ok_ = true;
  check_feasible(field, fc.shape, fc.limits);
}

bool ConfigReader::check_feasible(const Field& field, const formation::ShapeSpec& shape,
                                  const formation::FormationLimits& limits) {
  const ShapeKind kind = shape.kind;
  const bool polygon = kind == ShapeKind::polygon ||
                       (kind == ShapeKind::layers && shape.layer_shape == ShapeKind::polygon);
  if (polygon && shape.radius == 0.0 && shape.side == 0.0 && !limits.d_max) {
    sink_.section_error(field.path, field.key_mark,
                        "a polygon needs radius or side when d_max is null (its radius is d_max)");
    return false;
  }
  if (seen_drones_.empty()) return true;
  const formation::FormationShape geometry(shape, limits);
  auto slots = geometry.slots(seen_drones_.size());
  if (!slots) {
    sink_.section_error(field.path, field.key_mark,
                        "infeasible for " + std::to_string(seen_drones_.size()) +
                            " drones: " + slots.error().message);
    return false;
  }
  return true;
}

std::optional<formation::WaypointsSegment> ConfigReader::read_waypoints(
    const Field& f, std::optional<bool> with_yaw) {
  auto items = read_sequence(sink_, f);
  if (!items) return std::nullopt;
  if (items->empty()) {
    sink_.error(f.path, f.mark(), "needs at least one waypoint");
    return std::nullopt;
  }
  formation::WaypointsSegment w;
  bool ok = true;
  const bool yaw_column = with_yaw.value_or(items->front().node.size() == 4);
  for (const Field& item : *items) {
    const std::size_t n = item.node.IsSequence() ? item.node.size() : 0;
    if (with_yaw == false && n == 4) {
      sink_.error(item.path, item.mark(),
                  "a 4th element (yaw) is only used with trajectory.yaw: waypoints");
      ok = false;
      continue;
    }
    const std::size_t want = yaw_column ? 4 : 3;
    auto v = read_numbers(sink_, item, want, want, yaw_column ? "[x, y, z, yaw]" : "[x, y, z]",
                          kWaypointRanges);
    if (!v) {
      ok = false;
      continue;
    }
    if (!((*v)[2] > 0.0)) {
      sink_.error(item.path + "[2]", item.item(2).mark(),
                  "z must be > 0 (above the ground), got " + format_number((*v)[2]));
      ok = false;
      continue;
    }
    w.points.emplace_back((*v)[0], (*v)[1], (*v)[2]);
    if (yaw_column) w.yaws.push_back(formation::deg2rad((*v)[3]));
  }
  if (!ok) return std::nullopt;
  return w;
}

std::optional<formation::WaypointsSegment> ConfigReader::read_waypoints_file(
    const Field& f, std::optional<bool> with_yaw) {
  auto name = read_string(sink_, f);
  if (!name) return std::nullopt;
  if (name->empty()) {
    sink_.error(f.path, f.mark(), "expected a CSV file name");
    return std::nullopt;
  }
  // A name given on the command line is taken from the working directory.
  std::filesystem::path path(*name);
  if (path.is_relative() && sink_.override_for(f.path) == nullptr) path = base_dir_ / path;
  std::string error;
  auto text = read_text_file(path, error);
  if (!text) {
    sink_.error(f.path, f.mark(), "cannot read \"" + path.string() + "\": " + error);
    return std::nullopt;
  }
  auto parsed = parse_waypoints_csv(*text, path.string(), with_yaw.value_or(false), f.path);
  if (!parsed) {
    for (auto d : parsed.error()) {
      if (d.line == 0) {
        sink_.error(f.path, f.mark(), "\"" + path.string() + "\": " + d.reason);
      } else {
        sink_.add(std::move(d));
      }
    }
    return std::nullopt;
  }
  return std::move(parsed).value();
}

std::optional<formation::SegmentSpec> ConfigReader::read_segment(const Field& f,
                                                                 std::optional<bool> with_yaw) {
  static const std::vector<std::string> kinds = {"waypoints", "line",    "arc",    "circle",
                                                 "helix",     "figure8", "rotate", "hold"};
  if (!f.node.IsMap() || f.node.size() != 1) {
    sink_.error(f.path, f.mark(),
                "expected a segment, a map with one key naming its kind (" + join(kinds) +
                    "), got " +
                    (f.node.IsMap() ? std::to_string(f.node.size()) + " keys" : describe(f.node)));
    return std::nullopt;
  }
  const auto entry = f.node.begin();
  const std::string kind = entry->first.Scalar();
  const Field v{entry->second, f.path + "." + kind, entry->first.Mark()};
  const std::size_t errors_before = sink_.count();

  if (kind == "waypoints") {
    auto w = read_waypoints(v, with_yaw);
    if (!w) return std::nullopt;
    return formation::SegmentSpec(std::move(*w));
  }
  if (kind == "rotate") {
    auto deg = read_number(sink_, v, Range::closed(-3600, 3600));
    if (!deg || !not_zero(v, *deg)) return std::nullopt;
    return formation::SegmentSpec(formation::RotateSegment{formation::deg2rad(*deg)});
  }
  if (kind == "hold") {
    auto s = read_number(sink_, v, Range::positive(formation::kMaxTrajectoryDuration));
    if (!s) return std::nullopt;
    return formation::SegmentSpec(formation::HoldSegment{*s});
  }
  if (std::find(kinds.begin(), kinds.end(), kind) == kinds.end()) {
    sink_.error(v.path, v.key_mark, "unknown segment kind" + suggestion_for(kind, kinds));
    return std::nullopt;
  }

  MapReader m(sink_, v);
  if (!m.valid()) return std::nullopt;
  if (v.node.IsNull()) {
    sink_.error(v.path, v.mark(), "expected a map of the " + kind + "'s parameters");
    return std::nullopt;
  }
  std::optional<formation::SegmentSpec> out;
  if (kind == "line") {
    formation::LineSegment line;
    auto to = m.get("to");
    auto length = m.get("length");
    if (to && length) {
      sink_.error(length->path, length->key_mark, "give to or length, not both");
    } else if (to) {
      line.to = read_point(*to);
    } else if (length) {
      if (auto l = read_number(sink_, *length, Range::closed(kMinLength, 1000))) line.length = *l;
    } else {
      sink_.error(v.path, v.mark(), "needs to: [x, y, z] or length");
    }
    out = line;
  } else if (kind == "arc") {
    formation::ArcSegment arc;
    if (auto r = required_number(m, "radius", Range::closed(kMinLength, 100))) arc.radius = *r;
    if (auto a = m.require("angle")) {
      if (auto deg = read_number(sink_, *a, Range::closed(-3600, 3600));
          deg && not_zero(*a, *deg)) {
        arc.angle = formation::deg2rad(*deg);
      }
    }
    m.number("climb", arc.climb, Range::closed(-100, 100));
    out = arc;
  } else if (kind == "circle" || kind == "helix") {
    formation::ArcSegment arc;
    if (auto r = required_number(m, "radius", Range::closed(kMinLength, 100))) arc.radius = *r;
    double turns = 1.0;
    auto t = kind == "helix" ? m.require("turns") : m.get("turns");
    if (t) {
      if (auto n = read_number(sink_, *t, Range::closed(-100, 100)); n && not_zero(*t, *n)) {
        turns = *n;
      }
    }
    arc.angle = formation::deg2rad(360.0 * turns);
    if (kind == "helix") {
      if (auto c = required_number(m, "climb", Range::closed(-100, 100))) arc.climb = *c;
    }
    out = arc;
  } else if (kind == "figure8") {
    formation::Figure8Segment f8;
    if (auto l = required_number(m, "length", Range::closed(kMinLength, 1000))) f8.length = *l;
    if (auto w = required_number(m, "width", Range::closed(kMinLength, 1000))) f8.width = *w;
    m.number("climb", f8.climb, Range::closed(-100, 100));
    out = f8;
  }
  m.finish();
  if (sink_.count() != errors_before) return std::nullopt;
  return out;
}

void ConfigReader::read_trajectory(const Field& f, formation::TrajectorySpec& t) {
  const std::size_t errors_before = sink_.count();
  MapReader m(sink_, f);
  if (!m.valid()) return;
  bool start_given = false;
  if (auto s = m.get("start")) {
    start_given = true;
    if (auto p = read_point(*s)) t.start = *p;
  }
  const bool start_yaw_given = m.contains("start_yaw");
  m.angle("start_yaw", t.start_yaw, Range::closed(-360, 360));
  // The yaw mode decides the waypoints' shape; if it is wrong, take rows as they come.
  std::optional<bool> with_yaw = false;
  if (m.contains("yaw")) {
    with_yaw = m.enumeration("yaw", t.yaw, kYawModes) ? std::optional(t.yaw == YawMode::waypoints)
                                                      : std::nullopt;
  }
  m.number("max_speed", t.limits.max_speed, Range::closed(kMinSpeed, 10));
  m.number("max_accel", t.limits.max_accel, Range::closed(kMinSpeed, 20));
  if (auto j = m.get("max_jerk")) {
    // 0: 4 * max_accel; a jerk near 0 would smooth every start over hours.
    const Range range = Range::closed(0.1, 500);
    if (auto v = read_number(sink_, *j)) {
      if (*v == 0.0 || range.contains(*v)) {
        t.limits.max_jerk = *v;
      } else {
        sink_.error(
            j->path, j->mark(),
            "must be 0 (4 * max_accel) or in " + range.to_string() + ", got " + format_number(*v));
      }
    }
  }
  m.angle("max_yaw_rate", t.limits.max_yaw_rate, Range::closed(1, 1440));
  m.angle("max_yaw_accel", t.limits.max_yaw_accel, Range::closed(1, 7200));

  // Three ways to give the path; exactly one is used.
  const std::array<std::optional<Field>, 3> paths = {m.get("waypoints"), m.get("waypoints_csv"),
                                                     m.get("segments")};
  std::optional<std::size_t> given;
  for (std::size_t i = 0; i < paths.size(); ++i) {
    if (!paths[i]) continue;
    if (given) {
      const Field& first = *paths[*given];
      sink_.error(paths[i]->path, paths[i]->key_mark,
                  "give only one of waypoints, waypoints_csv and segments (" + first.path +
                      " is given at " + sink_.where(first.path, first.key_mark) + ")");
      continue;
    }
    given = i;
  }
  t.segments.clear();
  if (!given) {
    sink_.error(f.path, f.key_mark, "needs waypoints, waypoints_csv or segments");
  } else if (*given == 0) {
    if (auto w = read_waypoints(*paths[0], with_yaw)) t.segments.emplace_back(std::move(*w));
  } else if (*given == 1) {
    if (auto w = read_waypoints_file(*paths[1], with_yaw)) t.segments.emplace_back(std::move(*w));
  } else if (auto items = read_sequence(sink_, *paths[2], kMaxSegments)) {
    if (items->empty()) sink_.error(paths[2]->path, paths[2]->mark(), "needs at least one segment");
    for (const Field& item : *items) {
      if (auto seg = read_segment(item, with_yaw)) t.segments.push_back(std::move(*seg));
    }
  }
  m.finish();

  // The VC starts where the path starts unless told otherwise.
  if (!t.segments.empty()) {
    if (const auto* w = std::get_if<formation::WaypointsSegment>(&t.segments.front())) {
      if (!start_given && !w->points.empty()) t.start = w->points.front();
      if (!start_yaw_given && !w->yaws.empty()) t.start_yaw = w->yaws.front();
    }
  }
  if (sink_.count() != errors_before) return;
  auto built = formation::VcTrajectory::build(t);
  if (!built) {
    sink_.section_error(f.path, f.key_mark, built.error());
  } else {
    trajectory_ = std::move(*built);
  }
}

void ConfigReader::read_mission(const std::optional<Field>& f, FlightConfig& cfg) {
  if (!f) return;
  MissionConfig& mc = cfg.mission;
  const std::size_t drone_count = cfg.drones.size();
  MapReader m(sink_, *f);
  m.number("takeoff_height", mc.takeoff_height, Range::positive(10));
  m.number("takeoff_speed", mc.takeoff_speed, Range::closed(kMinSpeed, 2));
  m.number("land_speed", mc.land_speed, Range::closed(kMinSpeed, 2));
  landing_field_ = m.get("landing");
  if (landing_field_) {
    if (auto v = read_enum<formation::LandingMode>(sink_, *landing_field_, kLandingModes)) {
      mc.landing = *v;
    } else {
      landing_ok_ = false;  // the pads are not checked against a mode that is not known
    }
  }
  if (auto md = m.get("min_drones")) {
    if (auto v = read_integer(sink_, *md, 1, 1000)) {
      mc.min_drones = static_cast<int>(*v);
      if (drone_count > 0 && static_cast<std::size_t>(*v) > drone_count) {
        sink_.error(md->path, md->mark(),
                    "must be <= the number of drones (" + std::to_string(drone_count) + "), got " +
                        std::to_string(*v));
      }
    }
  }
  m.number("keep_out_radius", mc.keep_out_radius, Range::positive(10));
  m.number("start_tolerance_m", mc.start_tolerance_m, Range::positive(10));
  m.number("connect_timeout_s", mc.connect_timeout_s, Range::positive(60));
  if (auto tf = m.get("transition")) {
    MapReader t(sink_, *tf);
    auto& tl = mc.transition;
    t.number("max_relative_speed", tl.max_relative_speed, Range::closed(kMinSpeed, 10));
    t.number("max_relative_accel", tl.max_relative_accel, Range::closed(kMinSpeed, 50));
    const bool min_ok = t.number("min_duration", tl.min_duration, Range::closed(0, 600));
    const bool max_ok = t.number("max_duration", tl.max_duration, Range::positive(600));
    if ((min_ok || max_ok) && tl.min_duration > tl.max_duration) {
      const Field at = *t.get(min_ok ? "min_duration" : "max_duration");
      sink_.error(at.path, at.mark(),
                  "min_duration (" + format_number(tl.min_duration) +
                      ") must be <= max_duration (" + format_number(tl.max_duration) + ")");
    }
    t.finish();
  }
  if (auto sf = m.get("script")) read_script(*sf, cfg, mc.script);
  m.finish();
}

void ConfigReader::read_script(const Field& f, const FlightConfig& cfg,
                               std::vector<ScriptStep>& script) {
  script.clear();
  if (f.node.IsNull()) return;  // `script:` with nothing: no script
  auto items = read_sequence(sink_, f, kMaxScriptSteps);
  if (!items) return;
  bool took_off = false;
  bool reported_order = false;
  for (const Field& item : *items) {
    auto step = read_step(item, cfg);
    if (!step) continue;
    if (step->action == ScriptAction::takeoff) {
      took_off = true;
    } else if (is_airborne(step->action) && !took_off && !reported_order) {
      sink_.error(item.path, item.mark(),
                  "'" + std::string(to_string(step->action)) +
                      "' needs the drones in the air, but no takeoff comes before it: takeoff "
                      "first");
      reported_order = true;
    }
    script.push_back(std::move(*step));
  }
}

std::optional<ScriptStep> ConfigReader::read_step(const Field& item, const FlightConfig& cfg) {
  std::vector<std::string> names;
  for (ScriptAction a : kScriptActions) names.emplace_back(to_string(a));
  const auto action_of = [&](const Field& f) -> std::optional<ScriptAction> {
    if (!f.node.IsScalar()) {
      sink_.error(f.path, f.mark(),
                  "expected an action (" + join(names) + "), got " + describe(f.node));
      return std::nullopt;
    }
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (f.node.Scalar() == names[i]) return kScriptActions[i];
    }
    sink_.error(f.path, f.mark(),
                "unknown action " + describe(f.node) + suggestion_for(f.node.Scalar(), names));
    return std::nullopt;
  };

  ScriptStep step;
  const YAML::Mark at = item.mark();
  // A step given with --set has no line in the file.
  step.line = sink_.override_for(item.path) == nullptr && at.line >= 0 ? at.line + 1 : 0;

  if (item.node.IsScalar()) {  // - takeoff
    auto action = action_of(item);
    if (!action) return std::nullopt;
    step.action = *action;
    if (needs_keys(*action)) {
      const std::string name(to_string(*action));
      const std::string keys =
          *action == ScriptAction::fault ? "fault, drone or radio" : step_keys(*action)[1];
      sink_.error(item.path, at,
                  "'" + name + "' needs " + keys + ": write the step as a map, {do: " + name +
                      ", " +
                      (*action == ScriptAction::fault ? std::string("fault: ..., drone: ...")
                                                      : keys + ": ...") +
                      "}");
      return std::nullopt;
    }
    return step;
  }
  if (!item.node.IsMap()) {
    sink_.error(item.path, at,
                "expected a step: an action name or a map with do: and the step's keys, got " +
                    describe(item.node));
    return std::nullopt;
  }

  const std::size_t errors_before = sink_.count();
  MapReader m(sink_, item);
  std::optional<ScriptAction> action;
  if (auto d = m.require("do")) action = action_of(*d);
  if (!action) {
    for (const auto& k : kStepKeys) m.ignore(k);
    m.finish();
    return std::nullopt;
  }
  step.action = *action;
  if (auto a = m.get("after_s")) {
    if (auto v = read_number(sink_, *a, kStepDelay)) step.after_s = *v;
  }
  std::optional<SimFault> fault;
  switch (*action) {
    case ScriptAction::wait:
      if (auto v = required_number(m, "duration_s", Range::positive(kStepDelay.hi))) {
        step.duration_s = *v;
      }
      break;
    case ScriptAction::detach:
    case ScriptAction::attach:
      if (auto d = m.require("drone")) read_drone_name(*d, cfg, step.drone);
      break;
    case ScriptAction::land:
    case ScriptAction::estop:
      if (auto d = m.get("drone")) read_drone_name(*d, cfg, step.drone);
      break;
    case ScriptAction::formation:
      if (auto s = m.require("shape")) step.shape = read_step_shape(*s, cfg.formation.limits);
      break;
    case ScriptAction::fault: {
      if (auto ff = m.require("fault")) fault = read_enum<SimFault>(sink_, *ff, kSimFaults);
      if (!fault) {
        for (const auto& k : fault_keys(SimFault::dead)) m.ignore(k);
        m.ignore("radio");
        m.ignore("value");
        break;
      }
      step.fault = *fault;
      if (is_mocap_fault(*fault)) {
        // (Without positioning.source: external there is no mock mocap: the station refuses
        // the step when it comes.)
        if (auto v = required_number(m, "value", Range{0, 3600, true, false})) step.value = *v;
        break;
      }
      if (is_dongle_fault(*fault)) {
        auto r = m.require("radio");
        if (!r) break;
        auto id = read_integer(sink_, *r, 0, kMaxRadioId);
        if (!id) break;
        step.radio = static_cast<int>(*id);
        if (!radios_ok_) break;
        const auto radio = std::find_if(cfg.radios.begin(), cfg.radios.end(),
                                        [&](const RadioConfig& rc) { return rc.id == *id; });
        if (radio == cfg.radios.end()) {
          std::string declared;
          for (const auto& rc : cfg.radios) {
            declared += (declared.empty() ? "" : ", ") + std::to_string(rc.id);
          }
          sink_.error(r->path, r->mark(),
                      "radio " + std::to_string(*id) + " is not declared in radios (" +
                          (radios_declared_ ? "declared: " + declared
                                            : std::string("radios is left out, so there is "
                                                          "only one crazyradio with id 0")) +
                          ")");
        } else if (radio->driver != RadioDriver::mock) {
          sink_.error(r->path, r->mark(),
                      "simulated faults need the mock radio, but radio " + std::to_string(*id) +
                          " is driver: " + std::string(to_string(radio->driver)));
        }
      } else {
        if (auto d = m.require("drone")) {
          if (auto index = read_drone_name(*d, cfg, step.drone)) check_mock_drone(*d, cfg, *index);
        }
        if (fault_takes_value(*fault)) {
          const Range range = *fault == SimFault::occluded  ? Range{0, 3600, true, false}
                              : *fault == SimFault::battery ? Range::closed(0, 4)
                              : *fault == SimFault::signal  ? Range::closed(-127, 0)
                                                            : Range::closed(0, 1);
          if (auto v = required_number(m, "value", range)) step.value = *v;
        }
      }
      break;
    }
    case ScriptAction::takeoff:
    case ScriptAction::assemble:
    case ScriptAction::go:
    case ScriptAction::pause:
    case ScriptAction::resume:
      break;
  }
  const std::string name(to_string(*action));
  m.finish([&](std::string_view key) -> std::optional<std::string> {
    if (std::find(kStepKeys.begin(), kStepKeys.end(), key) == kStepKeys.end()) return std::nullopt;
    if (fault) {
      return "not used by the '" + std::string(to_string(*fault)) + "' fault (it takes " +
             join(fault_keys(*fault)) + ")";
    }
    return "not used by '" + name + "' (it takes " + join(step_keys(*action)) + ")";
  });
  if (sink_.count() != errors_before) return std::nullopt;
  return step;
}

std::optional<std::size_t> ConfigReader::read_drone_name(const Field& f, const FlightConfig& cfg,
                                                         std::string& out) {
  auto v = read_string(sink_, f);
  if (!v) return std::nullopt;
  out = *v;
  std::vector<std::string> names;
  for (std::size_t i = 0; i < cfg.drones.size(); ++i) {
    if (cfg.drones[i].name == *v) return i;
    names.push_back(cfg.drones[i].name);
  }
  if (!cfg.drones.empty()) {
    sink_.error(f.path, f.mark(),
                "no drone is named " + describe(f.node) + suggestion_for(*v, names));
  }
  return std::nullopt;
}

void ConfigReader::check_mock_drone(const Field& f, const FlightConfig& cfg, std::size_t drone) {
  if (!radios_ok_ || drone >= seen_drones_.size() || !seen_drones_[drone].uri) return;
  const auto& dongle = seen_drones_[drone].uri->dongle;
  const auto radio = std::find_if(cfg.radios.begin(), cfg.radios.end(), [&](const RadioConfig& r) {
    if (const int* index = std::get_if<int>(&dongle)) return r.id == *index;
    return r.serial == std::get<std::string>(dongle);
  });
  if (radio == cfg.radios.end() || radio->driver == RadioDriver::mock) return;  // reported
  sink_.error(f.path, f.mark(),
              "simulated faults need the mock radio, but " + cfg.drones[drone].name +
                  " is on radio " + std::to_string(radio->id) +
                  ", which is driver: " + std::string(to_string(radio->driver)));
}

std::optional<formation::ShapeSpec> ConfigReader::read_step_shape(
    const Field& f, const formation::FormationLimits& limits) {
  const std::size_t errors_before = sink_.count();
  MapReader m(sink_, f);
  if (!m.valid()) return std::nullopt;
  if (f.node.IsNull()) {
    sink_.error(f.path, f.mark(), "expected a map: the shape's type and keys, {type: line, ...}");
    return std::nullopt;
  }
  formation::ShapeSpec s;
  bool type_ok = false;
  if (auto t = m.require("type")) {
    if (auto k = read_enum<ShapeKind>(sink_, *t, kShapeKinds)) {
      s.kind = *k;
      type_ok = true;
    }
  }
  m.angle("phase", s.phase, Range::closed(-360, 360));
  if (type_ok) {
    read_shape_keys(m, s.kind, s);
  } else {
    for (ShapeKind k : kShapeKinds) {
      for (const auto& key : shape_keys(k)) m.ignore(key);
    }
  }
  const ShapeKind kind = s.kind;
  m.finish([&](std::string_view key) -> std::optional<std::string> {
    if (key == "d_min" || key == "d_max") {
      return std::string(
          "formation.d_min and formation.d_max hold for every shape of the "
          "flight; set them in formation");
    }
    if (key == "shape") return std::string("a step's shape is named by type: here");
    return other_shape_key(kind, key);
  });
  if (!type_ok || sink_.count() != errors_before) return std::nullopt;
  // The formation's limits are checked with formation; wrong ones would say nothing here.
  if (formation_ok_ && !check_feasible(f, s, limits)) return std::nullopt;
  return s;
}

void ConfigReader::read_health(const std::optional<Field>& f, HealthConfig& h, double rate_hz) {
  const Field field = f ? *f : Field{YAML::Node(), "health", root_field_.key_mark};
  MapReader m(sink_, field);
  const std::size_t errors_before = sink_.count();
  m.number("degraded_after_s", h.degraded_after_s, Range::positive(10));
  // The firmware's watchdog levels a drone after 0.5 s without setpoints and stops its
  // motors after 2 s: a loss noticed later than that is noticed too late.
  m.number("lost_after_s", h.lost_after_s, Range::positive(2));
  m.enumeration("on_link_back", h.on_link_back, kLostPolicies);
  m.boolean("estop_watchdog", h.estop_watchdog);
  m.boolean("brace", h.brace);
  m.finish();
  if (sink_.count() != errors_before) return;
  const auto at = [&](std::string_view key) {
    auto k = m.get(key);
    return k ? *k : Field{YAML::Node(), m.path_of(key), field.mark()};
  };
  if (h.degraded_after_s >= h.lost_after_s) {
    const Field a = at("degraded_after_s");
    sink_.error(a.path, a.mark(),
                "must be less than lost_after_s (" + format_number(h.lost_after_s) + "), got " +
                    format_number(h.degraded_after_s));
  } else if (rate_hz > 0.0 && h.degraded_after_s <= 1.0 / rate_hz) {
    const Field a = at("degraded_after_s");
    sink_.error(a.path, a.mark(),
                "must be longer than one setpoint period (1 / stream.rate_hz = " +
                    format_number(1.0 / rate_hz) + " s), got " + format_number(h.degraded_after_s));
  }
}

void ConfigReader::read_battery_levels(MapReader& m, const Field& f, BatteryLevels& levels) {
  m.number("warning_v", levels.warning_v, Range::positive(10));
  m.number("critical_v", levels.critical_v, Range::positive(10));
  m.number("takeoff_min_v", levels.takeoff_min_v, Range::positive(10));
  if (levels.critical_v >= levels.warning_v) {
    sink_.error(f.path, f.mark(),
                "critical_v (" + format_number(levels.critical_v) + ") must be below warning_v (" +
                    format_number(levels.warning_v) + ")");
  }
}

void ConfigReader::read_period_or_zero(MapReader& m, double& out, const Range& range,
                                       std::string_view zero_means) {
  auto p = m.get("period_s");
  if (!p) return;
  auto v = read_number(sink_, *p);
  if (!v) return;
  if (*v == 0.0 || range.contains(*v)) {
    out = *v;
  } else {
    sink_.error(p->path, p->mark(),
                "must be 0 (" + std::string(zero_means) + ") or in " + range.to_string() +
                    ", got " + format_number(*v));
  }
}

void ConfigReader::read_battery(const Field& f, BatteryConfig& b) {
  MapReader m(sink_, f);
  read_period_or_zero(m, b.period_s, Range::closed(0.1, 2.5), "not watched");
  m.number("hold_s", b.hold_s, Range::closed(0, 10));
  read_battery_levels(m, f, b.levels);
  m.finish();
}

void ConfigReader::read_preflight(const Field& f, PreflightConfig& p) {
  MapReader m(sink_, f);
  m.boolean("on_takeoff", p.on_takeoff);
  m.number("min_ack_rate", p.min_ack_rate, Range::closed(0, 1));
  m.number("max_latency_ms", p.max_latency_ms, Range::positive(1000));
  m.number("max_retries", p.max_retries, Range::closed(0, 100));
  m.number("min_rssi_dbm", p.min_rssi_dbm, Range::closed(-127, 0));
  m.integer("min_protocol", p.min_protocol, 0, 100);
  m.finish();
}

std::optional<std::uint64_t> ConfigReader::read_address(const Field& f) {
  auto v = read_string(sink_, f);
  if (!v) return std::nullopt;
  std::string_view hex = *v;
  if (hex.starts_with("0x") || hex.starts_with("0X")) hex.remove_prefix(2);
  std::uint64_t a = 0;
  bool ok = !hex.empty() && hex.size() <= 10;
  for (char c : hex) {
    const int d = std::isdigit(static_cast<unsigned char>(c)) ? c - '0'
                  : (c >= 'a' && c <= 'f')                    ? c - 'a' + 10
                  : (c >= 'A' && c <= 'F')                    ? c - 'A' + 10
                                                              : -1;
    if (d < 0) ok = false;
    a = a << 4 | static_cast<std::uint64_t>(d < 0 ? 0 : d);
  }
  if (!ok) {
    sink_.error(f.path, f.mark(),
                "a radio address is 1 to 10 hex digits (E7E7E7E701), got " + describe(f.node));
    return std::nullopt;
  }
  return a;
}

void ConfigReader::read_scan(const Field& f, ScanConfig& sc) {
  MapReader m(sink_, f);
  if (auto c = m.get("channels")) {
    const std::array ranges{Range::closed(0, crtp::kMaxRadioChannel)};
    if (auto v = read_numbers(sink_, *c, 2, 2, "[first, last]", ranges)) {
      if ((*v)[0] != std::floor((*v)[0]) || (*v)[1] != std::floor((*v)[1]) || (*v)[0] > (*v)[1]) {
        sink_.error(
            c->path, c->mark(),
            "expected whole channels [first, last] with first <= last, got " + describe(c->node));
      } else {
        sc.first_channel = static_cast<int>((*v)[0]);
        sc.last_channel = static_cast<int>((*v)[1]);
      }
    }
  }
  if (auto r = m.get("rates")) {
    if (auto items = read_sequence(sink_, *r, 3)) {
      std::vector<crtp::DataRate> rates;
      constexpr std::array kRates{crtp::DataRate::rate_2m, crtp::DataRate::rate_1m,
                                  crtp::DataRate::rate_250k};
      for (const auto& item : *items) {
        auto v = read_enum<crtp::DataRate>(sink_, item, kRates);
        if (!v) continue;
        if (std::find(rates.begin(), rates.end(), *v) != rates.end()) {
          sink_.error(item.path, item.mark(), "rate " + describe(item.node) + " is listed twice");
        } else {
          rates.push_back(*v);
        }
      }
      if (items->empty())
        sink_.error(r->path, r->mark(), "lists no rate: nothing would be scanned");
      sc.rates = rates;
    }
  }
  if (auto a = m.get("addresses")) {
    if (auto items = read_sequence(sink_, *a, kMaxScanRange)) {
      sc.addresses.clear();
      for (const auto& item : *items) {
        if (auto v = read_address(item)) sc.addresses.push_back(*v);
      }
    }
  }
  if (auto r = m.get("address_range")) {
    if (auto items = read_sequence(sink_, *r, 2)) {
      if (items->size() != 2) {
        sink_.error(r->path, r->mark(),
                    "expected [first, last] addresses, got " + describe(r->node));
      } else {
        const auto lo = read_address((*items)[0]);
        const auto hi = read_address((*items)[1]);
        if (lo && hi && *lo > *hi) {
          sink_.error(r->path, r->mark(), "first address is above the last");
        } else if (lo && hi && *hi - *lo >= kMaxScanRange) {
          sink_.error(r->path, r->mark(),
                      "spans " + std::to_string(*hi - *lo + 1) + " addresses; at most " +
                          std::to_string(kMaxScanRange) +
                          " (each costs a sweep of every channel at every rate)");
        } else if (lo && hi) {
          sc.address_range = std::make_pair(*lo, *hi);
        }
      }
    }
  }
  m.integer("arc", sc.arc, 0, 15);
  m.finish();
}

void ConfigReader::read_telemetry(const Field& f, TelemetryConfig& t) {
  MapReader m(sink_, f);
  read_period_or_zero(m, t.period_s, Range::closed(0.01, 1), "no telemetry");
  m.finish();
}

void ConfigReader::read_control(const Field& f, ControlConfig& c) {
  MapReader m(sink_, f);
  if (auto s = m.get("socket")) {
    if (auto v = read_string(sink_, *s)) {
      if (v->empty() || v->front() != '/') {
        sink_.error(s->path, s->mark(), "must be an absolute path, got " + describe(s->node));
      } else if (v->size() > kMaxSocketPath) {
        sink_.error(s->path, s->mark(),
                    "is " + std::to_string(v->size()) +
                        " characters long; a UNIX socket path has "
                        "at most " +
                        std::to_string(kMaxSocketPath));
      } else {
        c.socket_path = *v;
      }
    }
  }
  if (auto g = m.get("group")) {
    if (auto v = read_string(sink_, *g)) {
      if (v->size() > 32 || !std::all_of(v->begin(), v->end(), is_name_char)) {
        sink_.error(g->path, g->mark(), "is not a group name: " + describe(g->node));
      } else {
        c.group = *v;
      }
    }
  }
  if (auto md = m.get("mode")) {
    const auto v = md->node.IsScalar() ? parse_mode(md->node.Scalar()) : std::nullopt;
    if (!v) {
      sink_.error(md->path, md->mark(),
                  "expected octal permission bits such as \"0660\", got " + describe(md->node));
    } else if ((*v & 0002) != 0) {
      sink_.error(md->path, md->mark(),
                  "must not let others write: anyone could fly the swarm (use 0660 and a group)");
    } else {
      c.mode = *v;
    }
  }
  m.integer("max_clients", c.max_clients, 1, 1024);
  m.finish();
}

void ConfigReader::read_web(const Field& f, WebConfig& w) {
  MapReader m(sink_, f);
  m.boolean("enabled", w.enabled);
  if (auto l = m.get("listen")) {
    if (auto v = read_string(sink_, *l)) {
      if (auto a = parse_listen(*v); !a) {
        sink_.error(l->path, l->mark(), a.error() + " (e.g. 127.0.0.1:8080)");
      } else if (a->multicast) {
        sink_.error(l->path, l->mark(), "a multicast group cannot serve a page");
      } else {
        w.listen = *v;
      }
    }
  }
  m.number("rate_hz", w.rate_hz, Range::closed(1, 50));
  if (auto t = m.get("token_file")) {
    if (auto v = read_string(sink_, *t)) {
      if (!v->empty() && v->front() != '/') {
        sink_.error(t->path, t->mark(),
                    "must be an absolute path (or \"\": beside the control socket), got " +
                        describe(t->node));
      } else if (v->size() > 4096) {
        sink_.error(t->path, t->mark(), "is longer than 4096 characters");
      } else {
        w.token_file = *v;
      }
    }
  }
  m.integer("max_clients", w.max_clients, 1, 1024);
  m.finish();
}

void ConfigReader::read_recording(const Field& f, RecordingConfig& r) {
  MapReader m(sink_, f);
  m.string("path", r.path);
  m.number("flush_interval_s", r.flush_interval_s, Range::positive(60));
  m.finish();
}

void ConfigReader::read_positioning(const Field& f, PositioningConfig& p) {
  MapReader m(sink_, f);
  if (auto k = m.get("source")) {
    source_field_ = *k;
    if (auto v = read_enum<PositioningSource>(sink_, *k, kPositioningSources)) p.source = *v;
  }
  if (auto mf = m.get("mocap")) {
    mocap_field_ = *mf;
    p.mocap.emplace();
    read_mocap(*mf, *p.mocap);
  }
  m.finish();
}

void ConfigReader::read_mocap(const Field& f, MocapConfig& c) {
  MapReader m(sink_, f);
  m.enumeration("protocol", c.protocol, kMocapProtocols);
  if (auto l = m.get("listen")) {
    if (auto v = read_string(sink_, *l)) {
      if (auto a = parse_listen(*v); !a) {
        sink_.error(l->path, l->mark(), a.error() + " (e.g. 0.0.0.0:5005 or [::1]:5005)");
      } else {
        c.listen = *v;
      }
    }
  }
  const bool qtm = c.protocol == MocapProtocol::qualisys;
  if (qtm) c.server = kDefaultQtmServer;
  if (auto l = m.get("server")) {
    if (auto v = read_string(sink_, *l)) {
      const std::string port = qtm ? "22223" : "1510";
      if (auto a = parse_listen(*v); !a) {
        sink_.error(l->path, l->mark(), a.error() + " (e.g. 192.168.1.10:" + port + ")");
      } else if (a->multicast || a->port == 0) {
        sink_.error(l->path, l->mark(),
                    "the server's own address and " +
                        std::string(qtm ? "little-endian RT port (22223)" : "command port (1510)") +
                        ", not a group or port 0");
      } else {
        c.server = *v;
      }
    }
  }
  m.enumeration("up_axis", c.up_axis, kMocapUpAxes);
  m.enumeration("stream", c.stream, kMocapStreams);
  m.enumeration("send", c.send, kPoseSends);
  m.enumeration("delivery", c.delivery, kPoseDeliveries);
  const auto tracking = m.get("tracking");
  m.enumeration("tracking", c.tracking, kMocapTrackings);
  if (c.tracking == MocapTracking::single_marker && tracking) {
    // One marker gives a position, not an attitude.
    if (c.send == PoseSend::poses) {
      sink_.error(tracking->path, tracking->mark(),
                  "single_marker measures no attitude: use send: positions");
    }
  }
  m.number("rate_hz", c.rate_hz, Range::closed(0, 1000));
  m.number("max_age_ms", c.max_age_ms, Range::closed(1, 1000));
  m.number("lost_after_ms", c.lost_after_ms, Range::closed(10, 10000));
  m.number("max_speed_m_s", c.max_speed_m_s, Range::positive(100));
  if (c.lost_after_ms < c.max_age_ms) {
    sink_.error(f.path, f.mark(),
                "lost_after_ms (" + format_number(c.lost_after_ms) +
                    ") must be at least max_age_ms (" + format_number(c.max_age_ms) + ")");
  }
  m.finish();
}

void ConfigReader::check_mocap(const FlightConfig& cfg, const std::optional<Field>& positioning) {
  if (!positioning) return;
  const auto& p = cfg.positioning;
  const Field source = source_field_ ? *source_field_ : *positioning;
  if (p.source == PositioningSource::external && !p.mocap) {
    // Flown without poses, a Kalman filter drifts on the accelerometer alone.
    sink_.error(source.path, source.mark(),
                "external positioning needs positioning.mocap: where the poses come from "
                "(docs/mocap.md)");
    return;
  }
  if (p.source != PositioningSource::external) {
    if (p.mocap) {
      const Field mf = mocap_field_ ? *mocap_field_ : *positioning;
      sink_.error(mf.path, mf.mark(),
                  "positioning.mocap is only used with source: external (the drones position "
                  "themselves with onboard)");
    }
    return;
  }
  // Each body once: two drones on one body would both fly on its poses.
  std::map<std::string, std::size_t> bodies;
  for (std::size_t i = 0; i < cfg.drones.size() && i < seen_drones_.size(); ++i) {
    const auto& d = cfg.drones[i];
    const std::string body = d.mocap_name.empty() ? d.name : d.mocap_name;
    if (auto [it, fresh] = bodies.emplace(body, i); !fresh) {
      const Field& at =
          seen_drones_[i].mocap_name ? *seen_drones_[i].mocap_name : seen_drones_[i].item;
      sink_.error(at.path, at.mark(),
                  "mocap body \"" + body + "\" is also " + cfg.drones[it->second].name +
                      "'s; each drone needs its own rigid body");
    }
  }
  // Single markers have no names: each drone is found first where it stands, so two
  // drones starting at one place (the default, the origin) could take each other's.
  if (p.mocap->tracking == MocapTracking::single_marker) {
    constexpr double kApart = 0.2;  // two gates' margins and then some
    for (std::size_t i = 0; i < cfg.drones.size() && i < seen_drones_.size(); ++i) {
      for (std::size_t j = 0; j < i; ++j) {
        const double d = (cfg.drones[i].initial_position - cfg.drones[j].initial_position).norm();
        if (d < kApart) {
          sink_.error(seen_drones_[i].item.path, seen_drones_[i].item.mark(),
                      "single_marker tracking finds each drone first at its initial_position, "
                      "and " +
                          cfg.drones[i].name + "'s is " + format_number(d) + " m from " +
                          cfg.drones[j].name +
                          "'s (at least 0.2 m): give each drone where it "
                          "stands");
          break;
        }
      }
    }
  }
  // Unicast poses go on each drone's own link: any link, any address.
  if (p.mocap->delivery == PoseDelivery::unicast) return;
  // A packed broadcast names each drone by its address's last byte: two drones of one
  // dongle with the same one would both take the other's pose.
  std::map<std::pair<std::string, int>, std::size_t> ids;
  for (std::size_t i = 0; i < seen_drones_.size() && i < cfg.drones.size(); ++i) {
    const auto& u = seen_drones_[i].uri;
    if (!u) continue;
    if (u->udp) {
      // The UDP device sends a broadcast to every drone, but a packed item names its drone
      // by the radio address's last byte, and a udp:// link has none of its own (its
      // address is made from the port; the drone behind it answers to its firmware's).
      sink_.error(seen_drones_[i].uri_field.path, seen_drones_[i].uri_field.mark(),
                  "packed pose broadcasts name a drone by its radio address, which a udp:// "
                  "link does not know; set positioning.mocap.delivery: unicast (or fly it "
                  "with onboard positioning)");
      continue;
    }
    const std::string dongle = std::holds_alternative<int>(u->dongle)
                                   ? std::to_string(std::get<int>(u->dongle))
                                   : std::get<std::string>(u->dongle);
    const int id = static_cast<int>(u->address & 0xFF);
    if (auto [it, fresh] = ids.emplace(std::make_pair(dongle, id), i); !fresh) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "%02X", static_cast<unsigned>(id));
      sink_.error(seen_drones_[i].uri_field.path, seen_drones_[i].uri_field.mark(),
                  "its address ends in " + std::string(hex) + " like " +
                      cfg.drones[it->second].name +
                      "'s on the same radio: packed poses name a drone by that byte, so "
                      "give each drone of a radio its own last address byte");
    }
  }
}

void ConfigReader::read_sim_places(MapReader& m, const std::vector<DroneConfig>& drones,
                                   SimulationConfig& s) {
  // A simulated drone heard at a configured drone's place would be a second drone answering
  // for it: both ack, and the link cannot tell.
  const auto place = [](const crtp::RadioUri& u) {
    return std::tuple(u.channel, u.rate, u.address);
  };
  const auto read_uri = [&](const Field& item) -> std::optional<crtp::RadioUri> {
    auto v = read_string(sink_, item);
    if (!v) return std::nullopt;
    auto u = crtp::parse_uri(*v);
    if (!u) {
      sink_.error(item.path, item.mark(), u.error());
      return std::nullopt;
    }
    if (u->udp) {
      sink_.error(item.path, item.mark(), "a simulated drone listens on a radio:// URI");
      return std::nullopt;
    }
    return *u;
  };
  if (auto l = m.get("listen_at")) {
    if (!l->node.IsMap()) {
      sink_.error(l->path, l->mark(),
                  "expected a map of drone names to URIs ({cf3: radio://0/60/2M/E7E7E7E703}), "
                  "got " +
                      describe(l->node));
    } else {
      for (auto it = l->node.begin(); it != l->node.end(); ++it) {
        const std::string name = it->first.Scalar();
        const Field item{it->second, l->path + "." + name, it->first.Mark()};
        const bool known = std::any_of(drones.begin(), drones.end(),
                                       [&](const DroneConfig& d) { return d.name == name; });
        if (!known) {
          sink_.error(item.path, item.key_mark, "no drone is named \"" + name + "\"");
          continue;
        }
        if (auto u = read_uri(item)) s.listen_at.emplace_back(name, *u);
      }
    }
  }
  if (auto u = m.get("unconfigured")) {
    if (auto items = read_sequence(sink_, *u, kMaxDrones)) {
      for (const auto& item : *items) {
        auto uri = read_uri(item);
        if (!uri) continue;
        for (const auto& d : drones) {
          auto own = crtp::parse_uri(d.uri);
          if (own && place(*own) == place(*uri)) {
            sink_.error(item.path, item.mark(),
                        "is where drone " + d.name + " listens: two drones would answer as one");
          }
        }
        s.unconfigured.push_back(*uri);
      }
    }
  }
}

void ConfigReader::read_simulation(const Field& f, const std::vector<DroneConfig>& drones,
                                   SimulationConfig& s) {
  MapReader m(sink_, f);
  read_sim_places(m, drones, s);
  if (auto seed = m.get("seed")) {
    if (auto v = read_unsigned(sink_, *seed)) s.seed = *v;
  }
  m.boolean("realtime", s.realtime);
  m.number("position_noise_m", s.position_noise_m, Range::closed(0, 1));
  m.number("position_rate_hz", s.position_rate_hz, Range::closed(1, 1000));
  m.number("position_bias_m", s.position_bias_m, Range::closed(0, 1));
  m.number("mocap_rate_hz", s.mocap_rate_hz, Range::closed(1, 1000));
  m.number("mocap_noise_m", s.mocap_noise_m, Range::closed(0, 1));
  m.number("mocap_latency_ms", s.mocap_latency_ms, Range::closed(0, 1000));
  m.vec3("wind", s.wind);
  m.number("gusts_m_s", s.gusts_m_s, Range::closed(0, 5));
  m.number("gust_time_s", s.gust_time_s, Range::closed(0.01, 60));
  m.number("mass_spread", s.mass_spread, Range::closed(0, 0.3));
  m.integer("protocol_version", s.protocol_version, 1, 100);
  if (auto fw = m.get("firmware_version")) {
    if (auto v = read_string(sink_, *fw)) {
      if (v->empty() || v->size() > 29) {
        sink_.error(fw->path, fw->mark(),
                    "a firmware tag of 1 to 29 characters (the platform service's reply), got " +
                        std::to_string(v->size()));
      } else {
        s.firmware_version = std::move(*v);
      }
    }
  }
  m.number("motor_spread", s.motor_spread, Range::closed(0, 0.3));
  m.number("tilt_spread_deg", s.tilt_spread_deg, Range::closed(0, 5));
  std::optional<Field> firmware = m.get("firmware");
  if (firmware) {
    if (auto v = read_enum<SimFirmware>(sink_, *firmware, kSimFirmwares)) s.firmware = *v;
  }
  m.string("sitl_binary", s.sitl_binary);
  m.string("sitl_log_dir", s.sitl_log_dir);
  m.finish();
  if (s.firmware == SimFirmware::sitl) {
    if (!s.realtime) {
      // The firmware is free-running on the wall clock (FreeRTOS' POSIX port): no lockstep.
      sink_.error(firmware->path, firmware->mark(),
                  "the real firmware runs on the wall clock: sitl needs simulation.realtime: true");
    }
    if (s.sitl_binary.empty()) {
      if (const char* env = std::getenv("FLOCKD_SITL_CF2")) s.sitl_binary = env;
    }
    if (s.sitl_binary.empty()) {
      sink_.error(firmware->path, firmware->mark(),
                  "sitl needs the firmware's cf2 binary: set simulation.sitl_binary or "
                  "FLOCKD_SITL_CF2 (scripts/sitl-firmware builds it)");
    }
  }
  if (s.wind.norm() > 10.0) {
    // Beyond what a 27 g drone holds against (its tilt limit): a typo, not a day outdoors.
    auto k = m.get("wind");
    const Field a = k ? *k : Field{YAML::Node(), m.path_of("wind"), f.mark()};
    char got[32];
    std::snprintf(got, sizeof got, "%.1f", s.wind.norm());
    sink_.error(a.path, a.mark(), std::string("must be at most 10 m/s, got ") + got + " m/s");
  }
}

std::optional<formation::Obstacle> ConfigReader::read_obstacle(const Field& item,
                                                               const formation::ArenaSpec& a) {
  const std::size_t errors_before = sink_.count();
  MapReader m(sink_, item);
  if (!m.valid()) return std::nullopt;
  formation::Obstacle o;
  o.name = item.path.substr(item.path.find('.') + 1);  // obstacles[2]
  m.string("name", o.name);
  bool kind_ok = false;
  if (auto k = m.require("kind")) {
    if (auto v = read_enum<formation::ObstacleKind>(sink_, *k, kObstacleKinds)) {
      o.kind = *v;
      kind_ok = true;
    }
  }
  if (kind_ok && o.kind == formation::ObstacleKind::box) {
    if (auto corners = read_box(m)) std::tie(o.min, o.max) = *corners;
  } else if (kind_ok) {
    if (auto c = m.require("center")) {
      if (auto v = read_numbers(sink_, *c, 2, 2, "[x, y]", std::span(&kCoordinate, 1))) {
        o.center = formation::Vec2((*v)[0], (*v)[1]);
      }
    }
    if (auto r = required_number(m, "radius", Range::closed(kMinLength, 100))) o.radius = *r;
    double bottom = a.min.z(), top = a.max.z();
    m.number("bottom", bottom, kCoordinate);
    if (m.number("top", top, kCoordinate) && !(bottom < top)) {
      const Field t = *m.get("top");
      sink_.error(
          t.path, t.mark(),
          "must be above bottom (" + format_number(bottom) + "), got " + format_number(top));
    }
    o.min = formation::Vec3(o.center.x() - o.radius, o.center.y() - o.radius, bottom);
    o.max = formation::Vec3(o.center.x() + o.radius, o.center.y() + o.radius, top);
  } else {
    for (const char* k : {"min", "max", "center", "radius", "bottom", "top"}) m.ignore(k);
  }
  const auto kind = o.kind;
  m.finish([&](std::string_view key) -> std::optional<std::string> {
    const bool box_key = key == "min" || key == "max";
    const bool cylinder_key = key == "center" || key == "radius" || key == "bottom" || key == "top";
    if (kind == formation::ObstacleKind::box && cylinder_key) {
      return std::string("not used by a box (it takes name, kind, min, max)");
    }
    if (kind == formation::ObstacleKind::cylinder && box_key) {
      return std::string(
          "not used by a cylinder (it takes name, kind, center, radius, bottom, top)");
    }
    return std::nullopt;
  });
  if (sink_.count() != errors_before) return std::nullopt;
  return o;
}

std::optional<std::pair<Vec3, Vec3>> ConfigReader::read_box(MapReader& m) {
  auto lo = m.require("min");
  auto hi = m.require("max");
  const auto vlo = lo ? read_vec3(sink_, *lo) : std::nullopt;
  const auto vhi = hi ? read_vec3(sink_, *hi) : std::nullopt;
  if (!vlo || !vhi) return std::nullopt;
  bool ok = true;
  for (std::size_t k = 0; k < 3; ++k) {
    const int axis = static_cast<int>(k);
    if ((*vlo)[axis] < (*vhi)[axis]) continue;
    const Field at = hi->item(k);
    sink_.error(at.path, at.mark(),
                "must be above " + lo->path + "[" + std::to_string(k) + "] (" +
                    format_number((*vlo)[axis]) + "), got " + format_number((*vhi)[axis]));
    ok = false;
  }
  if (!ok) return std::nullopt;
  return std::pair(*vlo, *vhi);
}

void ConfigReader::read_arena(const std::optional<Field>& f, FlightConfig& cfg) {
  formation::ArenaSpec& a = cfg.arena;
  if (!f) {
    if (sink_.count() > 0) return;  // sized from a config that is valid
    std::vector<Vec3> points;
    for (const auto& d : cfg.drones) {
      points.push_back(d.initial_position);
      points.push_back(d.initial_position + Vec3(0, 0, cfg.mission.takeoff_height));
      if (d.landing_pad) points.push_back(*d.landing_pad);
    }
    // The trajectory as read_trajectory built it (a config that is otherwise valid has one).
    const auto& traj = trajectory_;
    auto slots = formation::FormationShape(cfg.formation.shape, cfg.formation.limits)
                     .slots(cfg.drones.size());
    if (traj && slots) {
      double reach = 0.0, up = 0.0, down = 0.0;
      for (const auto& s : *slots) {
        reach = std::max(reach, s.offset.head<2>().norm());
        up = std::max(up, s.offset.z());
        down = std::min(down, s.offset.z());
      }
      for (double t = 0.0;; t += 0.1) {
        const Vec3 p = traj->sample(std::min(t, traj->duration())).position;
        for (const Vec3& corner : {Vec3(reach, reach, up), Vec3(-reach, -reach, down)}) {
          points.push_back(p + corner);
        }
        if (t >= traj->duration()) break;
      }
    }
    const double margin = a.margin;
    a = formation::default_arena(points, margin);
    return;
  }
  const std::size_t errors_before = sink_.count();
  MapReader m(sink_, *f);
  if (!m.valid()) return;
  const auto corners = read_box(m);
  const bool box_ok = corners.has_value();
  if (corners) std::tie(a.min, a.max) = *corners;
  m.number("margin", a.margin, Range::closed(0, 10));
  if (auto p = m.get("polygon")) {
    if (auto items = read_sequence(sink_, *p, 1000)) {
      for (const Field& item : *items) {
        if (auto v = read_numbers(sink_, item, 2, 2, "[x, y]", std::span(&kCoordinate, 1))) {
          a.polygon.emplace_back((*v)[0], (*v)[1]);
        }
      }
      if (a.polygon.size() == items->size()) {
        if (auto why = formation::polygon_problem(a.polygon)) {
          sink_.error(p->path, p->mark(), "the polygon " + *why);
        }
      }
    }
  }
  if (auto obs = m.get("obstacles"); obs && !obs->node.IsNull()) {
    if (auto items = read_sequence(sink_, *obs, 1000)) {
      for (const Field& item : *items) {
        if (auto o = read_obstacle(item, a)) {
          a.obstacles.push_back(std::move(*o));
          obstacle_fields_.push_back(item);
        }
      }
    }
  }
  m.finish();
  if (!box_ok || sink_.count() != errors_before) return;
  check_ground_points(cfg, *f);
}

void ConfigReader::check_ground_points(const FlightConfig& cfg, const Field& arena_field) {
  const formation::ArenaSpec& a = cfg.arena;
  // Where a drone sits and where it lands must be in the arena, clear of every obstacle by
  // the margin: a drone takes off and lands there whatever the plan.
  for (std::size_t i = 0; i < cfg.drones.size() && i < seen_drones_.size(); ++i) {
    const auto& d = cfg.drones[i];
    const SeenDrone& seen = seen_drones_[i];
    const auto check = [&](const Vec3& p, const std::string& key, const YAML::Mark& mark,
                           const char* what) {
      for (std::size_t k = 0; k < a.obstacles.size(); ++k) {
        const auto& o = a.obstacles[k];
        const double apart = formation::obstacle_distance(o, p);
        if (apart >= a.margin) continue;
        char metres[32];
        std::snprintf(metres, sizeof metres, "%.3f", apart);
        const Field& at = k < obstacle_fields_.size() ? obstacle_fields_[k] : arena_field;
        sink_.error(at.path, at.mark(),
                    "obstacle " + o.name + " is " + metres + " m from " + d.name + "'s " + what +
                        " " + formation::format_point(p) + " (" + key + " at " +
                        sink_.where(key, mark) + "), less than arena.margin " +
                        format_number(a.margin));
        return;
      }
      const auto c = formation::arena_clearance(a, p);
      if (c.clearance < -1e-9) {
        sink_.error(key, mark,
                    std::string(what) + " " + formation::format_point(p) +
                        " is outside the arena: " +
                        format_number(std::round(-c.clearance * 1000.0) / 1000.0) + " m beyond " +
                        c.what + " with the margin " + format_number(a.margin));
      }
    };
    const std::string base = seen.item.path;
    check(d.initial_position, base + ".initial_position", seen.item.mark(), "initial position");
    if (d.landing_pad && seen.landing_pad) {
      check(*d.landing_pad, seen.landing_pad->path, seen.landing_pad->mark(), "landing pad");
    }
  }
}

LoadResult load(std::string_view text, const std::string& name,
                const std::filesystem::path& base_dir, const std::vector<Override>& overrides) {
  DiagnosticSink sink(name);
  YAML::Node root;
  try {
    root = YAML::Load(std::string(text));
  } catch (const YAML::Exception& e) {
    const bool has_mark = !e.mark.is_null();
    sink.add(Diagnostic{name, has_mark ? e.mark.line + 1 : 1, has_mark ? e.mark.column + 1 : 1, "",
                        e.msg});
    return unexpected(sink.take());
  }
  if (!root.IsDefined() || root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  apply_overrides(root, overrides, kSections, sink);
  FlightConfig cfg = ConfigReader(sink, base_dir).read(root);
  if (sink.count() > 0) return unexpected(sink.take());
  cfg.source = name;
  return cfg;
}

}  // namespace

LoadResult load_config(const std::string& path, const std::vector<Override>& overrides) {
  std::string error;
  auto text = read_text_file(path, error);
  if (!text) return unexpected(std::vector{Diagnostic{path, 0, 0, "", "cannot read: " + error}});
  return load(*text, path, std::filesystem::path(path).parent_path(), overrides);
}

LoadResult load_config_from_string(std::string_view yaml, std::string_view name,
                                   const std::vector<Override>& overrides) {
  const std::string n(name);
  return load(yaml, n, std::filesystem::path(n).parent_path(), overrides);
}

}  // namespace flockd::config
