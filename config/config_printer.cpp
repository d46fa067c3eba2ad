// print_config: the effective configuration as YAML in the schema's layout. Strings are
// always double-quoted so that a name like "true" or "0660" reads back as the same string;
// numbers use the shortest text that reads back as the same double.

#include <charconv>
#include <cmath>
#include <cstdio>
#include <variant>

#include "config/config_loader.hpp"
#include "config/yaml_reader.hpp"

namespace flockd::config {

namespace {

std::string number(double v) {
  return v == 0.0 ? "0" : format_number(v);
}

// Degrees that convert back to exactly `rad`: the fewest decimals that do, so 90 prints as
// 90 and not as 90.00000000000001.
std::string degrees(double rad) {
  if (rad == 0.0) return "0";
  const double deg = formation::rad2deg(rad);
  const auto reads_back = [&](double d) { return formation::deg2rad(d) == rad; };
  for (int decimals = 0; decimals <= 15; ++decimals) {
    char buf[400];
    const auto [end, ec] =
        std::to_chars(buf, buf + sizeof buf, deg, std::chars_format::fixed, decimals);
    if (ec != std::errc()) break;
    double d = 0.0;
    std::from_chars(buf, end, d);
    if (reads_back(d)) return std::string(buf, end);
  }
  for (int precision = 1; precision <= 17; ++precision) {
    char buf[64];
    const auto [end, ec] =
        std::to_chars(buf, buf + sizeof buf, deg, std::chars_format::general, precision);
    if (ec != std::errc()) break;
    double d = 0.0;
    std::from_chars(buf, end, d);
    if (reads_back(d)) return std::string(buf, end);
  }
  // rad2deg and deg2rad round; the degrees that map back may be a few ulps away.
  double up = deg, down = deg;
  for (int i = 0; i < 64; ++i) {
    if (reads_back(up)) return format_number(up);
    if (reads_back(down)) return format_number(down);
    up = std::nextafter(up, HUGE_VAL);
    down = std::nextafter(down, -HUGE_VAL);
  }
  // Not every double is deg2rad of some double; this one reads back within an ulp.
  return format_number(deg);
}

std::string quoted(std::string_view s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\x%02x", static_cast<unsigned>(c));
          out += buf;
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

std::string vec(const formation::Vec3& v) {
  return "[" + number(v.x()) + ", " + number(v.y()) + ", " + number(v.z()) + "]";
}

std::string boolean(bool b) {
  return b ? "true" : "false";
}

class Writer {
 public:
  void section(std::string_view name) { out_ += std::string(name) + ":\n"; }
  void key(int indent, std::string_view name, std::string_view value) {
    out_ += std::string(indent, ' ') + std::string(name) + ": " + std::string(value) + "\n";
  }
  void open(int indent, std::string_view name) {
    out_ += std::string(indent, ' ') + std::string(name) + ":\n";
  }
  // "  - name: value": the first key of a map inside a sequence.
  void item(int indent, std::string_view name, std::string_view value) {
    out_ += std::string(indent, ' ') + "- " + std::string(name) + ": " + std::string(value) + "\n";
  }
  void raw(std::string_view text) { out_ += text; }
  std::string take() { return std::move(out_); }

 private:
  std::string out_;
};

// firmware_params at `indent`: {} when empty, else one group.name: value a line.
void firmware_params(Writer& w, int indent, const std::vector<FirmwareParam>& params) {
  if (params.empty()) {
    w.key(indent, "firmware_params", "{}");
    return;
  }
  w.open(indent, "firmware_params");
  for (const auto& p : params) w.key(indent + 2, p.name, number(p.value));
}

// The keys of one shape, at `indent` (formation: 2; a script step's shape: 8).
void shape_keys(Writer& w, formation::ShapeKind kind, const formation::ShapeSpec& s, int indent) {
  using formation::ShapeKind;
  switch (kind) {
    case ShapeKind::polygon:
      w.key(indent, "radius", number(s.radius));
      w.key(indent, "side", number(s.side));
      break;
    case ShapeKind::line:
      w.key(indent, "spacing", number(s.spacing));
      w.key(indent, "axis", to_string(s.axis));
      break;
    case ShapeKind::grid:
      w.key(indent, "spacing", number(s.spacing));
      w.key(indent, "columns", std::to_string(s.columns));
      break;
    case ShapeKind::wedge:
      w.key(indent, "spacing", number(s.spacing));
      w.key(indent, "angle", degrees(s.wedge_angle));
      break;
    case ShapeKind::layers:
      w.key(indent, "layers", std::to_string(s.layer_count));
      w.key(indent, "layer_spacing", number(s.layer_spacing));
      w.key(indent, "layer_shape", to_string(s.layer_shape));
      // A layer shape is never layers or offsets (the loader refuses them).
      if (s.layer_shape != ShapeKind::layers && s.layer_shape != ShapeKind::offsets) {
        shape_keys(w, s.layer_shape, s, indent);
      }
      break;
    case ShapeKind::offsets: {
      w.open(indent, "offsets");
      for (const auto& slot : s.offsets) {
        std::string row = "[" + number(slot.offset.x()) + ", " + number(slot.offset.y()) + ", " +
                          number(slot.offset.z());
        if (slot.yaw != 0.0) row += ", " + degrees(slot.yaw);
        w.raw(std::string(indent + 2, ' ') + "- " + row + "]\n");
      }
      break;
    }
  }
}

// One step of mission.script, as a map with only the keys its action takes.
void script_step(Writer& w, const ScriptStep& s) {
  w.item(4, "do", to_string(s.action));
  if (s.after_s) w.key(6, "after_s", number(*s.after_s));
  switch (s.action) {
    case ScriptAction::wait:
      w.key(6, "duration_s", number(s.duration_s));
      break;
    case ScriptAction::detach:
    case ScriptAction::attach:
      w.key(6, "drone", quoted(s.drone));
      break;
    case ScriptAction::land:
    case ScriptAction::estop:
      if (!s.drone.empty()) w.key(6, "drone", quoted(s.drone));
      break;
    case ScriptAction::formation:
      if (s.shape) {
        w.open(6, "shape");
        w.key(8, "type", to_string(s.shape->kind));
        w.key(8, "phase", degrees(s.shape->phase));
        shape_keys(w, s.shape->kind, *s.shape, 8);
      }
      break;
    case ScriptAction::fault:
      w.key(6, "fault", to_string(s.fault));
      if (is_dongle_fault(s.fault)) {
        w.key(6, "radio", std::to_string(s.radio.value_or(0)));
      } else {
        w.key(6, "drone", quoted(s.drone));
        if (fault_takes_value(s.fault)) {
          w.key(6, "value", number(s.value));
        }
      }
      break;
    case ScriptAction::takeoff:
    case ScriptAction::assemble:
    case ScriptAction::go:
    case ScriptAction::pause:
    case ScriptAction::resume:
      break;
  }
}

std::string waypoint_rows(const formation::WaypointsSegment& wp) {
  std::string rows = "[";
  for (std::size_t i = 0; i < wp.points.size(); ++i) {
    const auto& p = wp.points[i];
    rows += std::string(i == 0 ? "" : ", ") + "[" + number(p.x()) + ", " + number(p.y()) + ", " +
            number(p.z());
    if (i < wp.yaws.size()) rows += ", " + degrees(wp.yaws[i]);
    rows += "]";
  }
  return rows + "]";
}

std::string segment(const formation::SegmentSpec& spec) {
  struct Visitor {
    std::string operator()(const formation::WaypointsSegment& s) const {
      return "waypoints: " + waypoint_rows(s);
    }
    std::string operator()(const formation::LineSegment& s) const {
      return s.to ? "line: {to: " + vec(*s.to) + "}" : "line: {length: " + number(s.length) + "}";
    }
    std::string operator()(const formation::ArcSegment& s) const {
      return "arc: {radius: " + number(s.radius) + ", angle: " + degrees(s.angle) +
             ", climb: " + number(s.climb) + "}";
    }
    std::string operator()(const formation::Figure8Segment& s) const {
      return "figure8: {length: " + number(s.length) + ", width: " + number(s.width) +
             ", climb: " + number(s.climb) + "}";
    }
    std::string operator()(const formation::RotateSegment& s) const {
      return "rotate: " + degrees(s.angle);
    }
    std::string operator()(const formation::HoldSegment& s) const {
      return "hold: " + number(s.duration);
    }
  };
  return std::visit(Visitor{}, spec);
}

}  // namespace

std::string print_config(const FlightConfig& c) {
  Writer w;
  w.raw("# flockd configuration: every key with its effective value (angles in degrees).\n");
  if (!c.source.empty()) w.raw("# Read from " + quoted(c.source) + ".\n");

  w.section("stream");
  w.key(2, "rate_hz", number(c.stream.rate_hz));
  w.key(2, "setpoint", to_string(c.stream.setpoint));
  w.key(2, "lookahead_s", number(c.stream.lookahead_s));
  w.key(2, "priority", std::to_string(c.stream.priority));
  w.key(2, "lock_memory", boolean(c.stream.lock_memory));
  w.key(2, "mode", to_string(c.stream.mode));
  w.key(2, "onboard_format", to_string(c.stream.onboard_format));
  w.key(2, "onboard_lead_s", number(c.stream.onboard_lead_s));

  w.section("radios");
  for (const auto& r : c.radios) {
    w.item(2, "id", std::to_string(r.id));
    w.key(4, "driver", to_string(r.driver));
    w.key(4, "serial", quoted(r.serial));
    if (r.driver == RadioDriver::mock) w.key(4, "mock_dongle", to_string(r.mock_dongle));
  }

  firmware_params(w, 0, c.firmware_params);
  if (c.drone_types.empty()) {
    w.key(0, "drone_types", "{}");
  } else {
    w.section("drone_types");
    for (const auto& t : c.drone_types) {
      w.open(2, quoted(t.name));
      firmware_params(w, 4, t.firmware_params);
      if (t.battery) {
        w.open(4, "battery");
        w.key(6, "warning_v", number(t.battery->warning_v));
        w.key(6, "critical_v", number(t.battery->critical_v));
        w.key(6, "takeoff_min_v", number(t.battery->takeoff_min_v));
      }
    }
  }

  w.section("drones");
  for (const auto& d : c.drones) {
    w.item(2, "name", quoted(d.name));
    w.key(4, "uri", quoted(d.uri));
    if (!d.type.empty()) w.key(4, "type", quoted(d.type));
    w.key(4, "initial_position", vec(d.initial_position));
    w.key(4, "initial_yaw", degrees(d.initial_yaw));
    if (!d.mocap_name.empty()) w.key(4, "mocap_name", quoted(d.mocap_name));
    if (d.landing_pad) w.key(4, "landing_pad", vec(*d.landing_pad));
    if (!d.firmware_params.empty()) firmware_params(w, 4, d.firmware_params);
  }

  const auto& f = c.formation;
  w.section("formation");
  w.key(2, "shape", to_string(f.shape.kind));
  w.key(2, "d_max", f.limits.d_max ? number(*f.limits.d_max) : "null");
  w.key(2, "d_min", number(f.limits.d_min));
  w.key(2, "phase", degrees(f.shape.phase));
  shape_keys(w, f.shape.kind, f.shape, 2);

  const auto& t = c.trajectory;
  w.section("trajectory");
  w.key(2, "start", vec(t.start));
  w.key(2, "start_yaw", degrees(t.start_yaw));
  w.key(2, "yaw", to_string(t.yaw));
  w.key(2, "max_speed", number(t.limits.max_speed));
  w.key(2, "max_accel", number(t.limits.max_accel));
  w.key(2, "max_jerk", number(t.limits.max_jerk));
  w.key(2, "max_yaw_rate", degrees(t.limits.max_yaw_rate));
  w.key(2, "max_yaw_accel", degrees(t.limits.max_yaw_accel));
  w.open(2, "segments");
  for (const auto& s : t.segments) w.raw("    - " + segment(s) + "\n");

  const auto& m = c.mission;
  w.section("mission");
  w.key(2, "takeoff_height", number(m.takeoff_height));
  w.key(2, "takeoff_speed", number(m.takeoff_speed));
  w.key(2, "land_speed", number(m.land_speed));
  w.key(2, "landing", to_string(m.landing));
  w.key(2, "min_drones", std::to_string(m.min_drones));
  w.key(2, "keep_out_radius", number(m.keep_out_radius));
  w.key(2, "start_tolerance_m", number(m.start_tolerance_m));
  w.key(2, "connect_timeout_s", number(m.connect_timeout_s));
  w.open(2, "transition");
  w.key(4, "max_relative_speed", number(m.transition.max_relative_speed));
  w.key(4, "max_relative_accel", number(m.transition.max_relative_accel));
  w.key(4, "min_duration", number(m.transition.min_duration));
  w.key(4, "max_duration", number(m.transition.max_duration));
  if (m.script.empty()) {
    w.key(2, "script", "[]");
  } else {
    w.open(2, "script");
    for (const auto& step : m.script) script_step(w, step);
  }

  w.section("health");
  w.key(2, "degraded_after_s", number(c.health.degraded_after_s));
  w.key(2, "lost_after_s", number(c.health.lost_after_s));
  w.key(2, "on_link_back", to_string(c.health.on_link_back));
  w.key(2, "estop_watchdog", boolean(c.health.estop_watchdog));
  w.key(2, "brace", boolean(c.health.brace));

  w.section("telemetry");
  w.key(2, "period_s", number(c.telemetry.period_s));

  w.section("battery");
  w.key(2, "period_s", number(c.battery.period_s));
  w.key(2, "hold_s", number(c.battery.hold_s));
  w.key(2, "warning_v", number(c.battery.levels.warning_v));
  w.key(2, "critical_v", number(c.battery.levels.critical_v));
  w.key(2, "takeoff_min_v", number(c.battery.levels.takeoff_min_v));

  w.section("preflight");
  w.key(2, "on_takeoff", boolean(c.preflight.on_takeoff));
  w.key(2, "min_ack_rate", number(c.preflight.min_ack_rate));
  w.key(2, "max_latency_ms", number(c.preflight.max_latency_ms));
  w.key(2, "max_retries", number(c.preflight.max_retries));
  w.key(2, "min_rssi_dbm", number(c.preflight.min_rssi_dbm));
  w.key(2, "min_protocol", std::to_string(c.preflight.min_protocol));

  const auto address = [](std::uint64_t a) { return quoted(crtp::address_text(a)); };
  w.section("scan");
  w.key(2, "channels",
        "[" + std::to_string(c.scan.first_channel) + ", " + std::to_string(c.scan.last_channel) +
            "]");
  std::string rates;
  for (auto r : c.scan.rates) rates += (rates.empty() ? "" : ", ") + std::string(to_string(r));
  w.key(2, "rates", "[" + rates + "]");
  std::string addresses;
  for (auto a : c.scan.addresses) addresses += (addresses.empty() ? "" : ", ") + address(a);
  w.key(2, "addresses", "[" + addresses + "]");
  if (c.scan.address_range) {
    w.key(2, "address_range",
          "[" + address(c.scan.address_range->first) + ", " +
              address(c.scan.address_range->second) + "]");
  }
  w.key(2, "arc", std::to_string(c.scan.arc));

  char mode[16];
  std::snprintf(mode, sizeof mode, "\"%04o\"", static_cast<unsigned>(c.control.mode));
  w.section("control");
  w.key(2, "socket", quoted(c.control.socket_path));
  w.key(2, "group", quoted(c.control.group));
  w.key(2, "mode", mode);
  w.key(2, "max_clients", std::to_string(c.control.max_clients));

  w.section("web");
  w.key(2, "enabled", boolean(c.web.enabled));
  w.key(2, "listen", quoted(c.web.listen));
  w.key(2, "rate_hz", number(c.web.rate_hz));
  w.key(2, "token_file", quoted(c.web.token_file));
  w.key(2, "max_clients", std::to_string(c.web.max_clients));

  w.section("recording");
  w.key(2, "path", quoted(c.recording.path));
  w.key(2, "flush_interval_s", number(c.recording.flush_interval_s));

  w.section("positioning");
  w.key(2, "source", to_string(c.positioning.source));
  if (const auto& mc = c.positioning.mocap) {
    w.open(2, "mocap");
    w.key(4, "protocol", to_string(mc->protocol));
    w.key(4, "listen", quoted(mc->listen));
    w.key(4, "server", quoted(mc->server));
    w.key(4, "up_axis", to_string(mc->up_axis));
    w.key(4, "stream", to_string(mc->stream));
    w.key(4, "send", to_string(mc->send));
    w.key(4, "delivery", to_string(mc->delivery));
    w.key(4, "tracking", to_string(mc->tracking));
    w.key(4, "rate_hz", number(mc->rate_hz));
    w.key(4, "max_age_ms", number(mc->max_age_ms));
    w.key(4, "lost_after_ms", number(mc->lost_after_ms));
    w.key(4, "max_speed_m_s", number(mc->max_speed_m_s));
  }

  w.section("simulation");
  w.key(2, "seed", std::to_string(c.simulation.seed));
  w.key(2, "realtime", boolean(c.simulation.realtime));
  w.key(2, "position_noise_m", number(c.simulation.position_noise_m));
  w.key(2, "position_rate_hz", number(c.simulation.position_rate_hz));
  w.key(2, "position_bias_m", number(c.simulation.position_bias_m));
  w.key(2, "mocap_rate_hz", number(c.simulation.mocap_rate_hz));
  w.key(2, "mocap_noise_m", number(c.simulation.mocap_noise_m));
  w.key(2, "mocap_latency_ms", number(c.simulation.mocap_latency_ms));
  w.key(2, "wind", vec(c.simulation.wind));
  w.key(2, "gusts_m_s", number(c.simulation.gusts_m_s));
  w.key(2, "gust_time_s", number(c.simulation.gust_time_s));
  w.key(2, "mass_spread", number(c.simulation.mass_spread));
  w.key(2, "protocol_version", std::to_string(c.simulation.protocol_version));
  w.key(2, "firmware_version", quoted(c.simulation.firmware_version));
  w.key(2, "motor_spread", number(c.simulation.motor_spread));
  w.key(2, "tilt_spread_deg", number(c.simulation.tilt_spread_deg));
  w.key(2, "firmware", to_string(c.simulation.firmware));
  if (!c.simulation.sitl_binary.empty()) w.key(2, "sitl_binary", quoted(c.simulation.sitl_binary));
  if (!c.simulation.sitl_log_dir.empty()) {
    w.key(2, "sitl_log_dir", quoted(c.simulation.sitl_log_dir));
  }
  if (!c.simulation.listen_at.empty()) {
    w.raw("  listen_at:\n");
    for (const auto& [name, uri] : c.simulation.listen_at) w.key(4, name, quoted(uri.to_string()));
  }
  if (!c.simulation.unconfigured.empty()) {
    std::string list;
    for (const auto& u : c.simulation.unconfigured) {
      list += (list.empty() ? "" : ", ") + quoted(u.to_string());
    }
    w.key(2, "unconfigured", "[" + list + "]");
  }

  // A default arena is not printed: it is sized from the rest, and follows it.
  if (!c.arena.is_default) {
    const auto xy = [](const formation::Vec2& p) {
      return "[" + number(p.x()) + ", " + number(p.y()) + "]";
    };
    w.section("arena");
    w.key(2, "min", vec(c.arena.min));
    w.key(2, "max", vec(c.arena.max));
    if (!c.arena.polygon.empty()) {
      std::string corners;
      for (const auto& p : c.arena.polygon) corners += (corners.empty() ? "" : ", ") + xy(p);
      w.key(2, "polygon", "[" + corners + "]");
    }
    w.key(2, "margin", number(c.arena.margin));
    if (c.arena.obstacles.empty()) {
      w.key(2, "obstacles", "[]");
    } else {
      w.open(2, "obstacles");
      for (const auto& o : c.arena.obstacles) {
        w.item(4, "name", quoted(o.name));
        w.key(6, "kind", to_string(o.kind));
        if (o.kind == formation::ObstacleKind::box) {
          w.key(6, "min", vec(o.min));
          w.key(6, "max", vec(o.max));
        } else {
          w.key(6, "center", xy(o.center));
          w.key(6, "radius", number(o.radius));
          w.key(6, "bottom", number(o.min.z()));
          w.key(6, "top", number(o.max.z()));
        }
      }
    }
  }
  return w.take();
}

}  // namespace flockd::config
