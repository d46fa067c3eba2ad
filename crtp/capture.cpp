#include "crtp/capture.hpp"

#include <cmath>
#include <iomanip>
#include <istream>
#include <nlohmann/json.hpp>
#include <ostream>
#include <sstream>
#include <type_traits>
#include <variant>

#include "crtp/high_level_codec.hpp"
#include "crtp/localization_codec.hpp"
#include "crtp/packet.hpp"
#include "crtp/param_log_codec.hpp"
#include "crtp/platform_codec.hpp"
#include "crtp/setpoint_codec.hpp"
#include "crtp/supervisor_codec.hpp"

namespace flockd::crtp {

using Json = nlohmann::ordered_json;

namespace {

constexpr std::string_view kHexDigits = "0123456789ABCDEF";

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

Result<DataRate> rate_from(std::string_view s) {
  if (s == "250K") return DataRate::rate_250k;
  if (s == "1M") return DataRate::rate_1m;
  if (s == "2M") return DataRate::rate_2m;
  return unexpected(std::string("rate: expected 250K, 1M or 2M, got \"") + std::string(s) + "\"");
}

// ---- Words for packets ----

std::string num(double v, int precision = 3) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(precision) << v;
  return os.str();
}

// Built with a stream: gcc 12 at -O3 warns (-Wrestrict, a false positive) on
// "literal" + std::string temporaries.
std::string vec(const Vec3f& v) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(3) << '(' << v.x << ", " << v.y << ", " << v.z << ')';
  return os.str();
}

std::string quat(const Quaternion& q) {
  return "q(" + num(q.x) + ", " + num(q.y) + ", " + num(q.z) + ", " + num(q.w) + ")";
}

std::string text_of(std::span<const std::uint8_t> b) {
  std::string s;
  for (std::uint8_t c : b) {
    if (c == '\n') {
      s += "\\n";
    } else if (c >= 0x20 && c < 0x7F) {
      s += static_cast<char>(c);
    } else {
      s += '.';
    }
  }
  return s;
}

std::string port_channel(const CrtpPacket& p) {
  return std::to_string(p.port_number()) + ":" + std::to_string(p.channel());
}

std::string raw(const CrtpPacket& p) {
  return port_channel(p) + " " + std::string(to_string(p.port())) + " [" + to_hex(p.payload()) +
         "]";
}

template <class T>
std::string undecodable(const CrtpPacket& p, const Result<T>& r) {
  return raw(p) + " (undecodable: " + r.error() + ")";
}

std::string describe_setpoint(const GenericSetpoint& sp) {
  return std::visit(
      [](const auto& s) -> std::string {
        using T = std::decay_t<decltype(s)>;
        if constexpr (std::is_same_v<T, StopSetpoint>) {
          return "setpoint stop";
        } else if constexpr (std::is_same_v<T, PositionSetpoint>) {
          return "setpoint position " + vec(s.position) + " yaw " + num(s.yaw_deg, 1) + " deg";
        } else if constexpr (std::is_same_v<T, VelocityWorldSetpoint>) {
          return "setpoint velocity " + vec(s.velocity) + " yaw rate " + num(s.yaw_rate_deg_s, 1) +
                 " deg/s";
        } else if constexpr (std::is_same_v<T, HoverSetpoint>) {
          return "setpoint hover vx " + num(s.vx) + " vy " + num(s.vy) + " z " + num(s.z_distance) +
                 " yaw rate " + num(s.yaw_rate_deg_s, 1) + " deg/s";
        } else {
          return "setpoint full-state pos " + vec(s.position) + " vel " + vec(s.velocity) +
                 " acc " + vec(s.acceleration) + " " + quat(s.attitude) + " rates " +
                 vec(s.angular_rate);
        }
      },
      sp);
}

std::string describe_hl(const HlCommand& c) {
  return std::visit(
      [](const auto& s) -> std::string {
        using T = std::decay_t<decltype(s)>;
        const std::string g = [&] {
          if constexpr (requires { s.group_mask; }) {
            return " group " + std::to_string(s.group_mask);
          } else {
            return std::string();
          }
        }();
        if constexpr (std::is_same_v<T, HlTakeoff>) {
          return "hl takeoff to " + num(s.height_m) + " m in " + num(s.duration_s, 2) + " s" + g;
        } else if constexpr (std::is_same_v<T, HlLand>) {
          return "hl land to " + num(s.height_m) + " m in " + num(s.duration_s, 2) + " s" + g;
        } else if constexpr (std::is_same_v<T, HlStop>) {
          return "hl stop" + g;
        } else if constexpr (std::is_same_v<T, HlGoTo>) {
          return std::string("hl go_to ") + (s.relative ? "relative " : "") + "(" + num(s.x) +
                 ", " + num(s.y) + ", " + num(s.z) + ") yaw " + num(s.yaw_rad) + " rad in " +
                 num(s.duration_s, 2) + " s" + g;
        } else if constexpr (std::is_same_v<T, HlStartTrajectory>) {
          return "hl start trajectory " + std::to_string(s.trajectory_id) + " timescale " +
                 num(s.timescale, 2) + g;
        } else {
          return "hl define trajectory " + std::to_string(s.trajectory_id) + " " +
                 std::to_string(s.n_pieces) + " pieces at " + std::to_string(s.offset);
        }
      },
      c);
}

std::string describe_localization(const CrtpPacket& p) {
  // The deprecated emergency stops live on 6:1 too.
  if (auto s = decode_supervisor_request(p)) {
    return std::string("supervisor ") + std::string(to_string(s->command)) + " (legacy form)";
  }
  const auto m = decode_localization(p);
  if (!m) return undecodable(p, m);
  return std::visit(
      [](const auto& v) -> std::string {
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, ExtPosition>) {
          return "ext position " + vec(v.position);
        } else if constexpr (std::is_same_v<T, ExtPose>) {
          return "ext pose " + vec(v.position) + " " + quat(v.attitude);
        } else if constexpr (std::is_same_v<T, std::vector<PackedPosition>>) {
          std::string s = "packed positions";
          for (const auto& i : v) s += " [" + std::to_string(i.id) + " " + vec(i.position) + "]";
          return s;
        } else {
          std::string s = "packed poses";
          for (const auto& i : v) {
            s += " [" + std::to_string(i.id) + " " + vec(i.position) + " " + quat(i.attitude) + "]";
          }
          return s;
        }
      },
      *m);
}

std::string describe_param(const CrtpPacket& p, bool uplink) {
  switch (p.channel()) {
    case kTocChannel:
      if (uplink) {
        const auto r = decode_toc_request(TocKind::param, p);
        if (!r) return undecodable(p, r);
        return r->command == TocCommand::get_info_v2
                   ? "param toc info?"
                   : "param toc item " + std::to_string(r->id) + "?";
      } else if (const auto info = decode_toc_info_reply(TocKind::param, p)) {
        return "param toc info: " + std::to_string(info->count) + " items";
      } else {
        const auto item = decode_toc_item_reply(TocKind::param, p);
        if (!item) return undecodable(p, item);
        if (!*item) return "param toc: past the end";
        return "param toc item " + std::to_string((*item)->id) + " " + (*item)->group + "." +
               (*item)->name;
      }
    case kParamReadChannel:
      if (uplink) {
        const auto id = decode_param_read_request(p);
        if (!id) return undecodable(p, id);
        return "param read " + std::to_string(*id);
      } else {
        const auto r = decode_param_read_reply(p);
        if (!r) return undecodable(p, r);
        return "param " + std::to_string(r->id) + " status " + std::to_string(r->status) +
               " value [" + to_hex(r->value.span()) + "]";
      }
    case kParamWriteChannel: {
      const auto w = decode_param_write(p);
      if (!w) return undecodable(p, w);
      return std::string(uplink ? "param write " : "param written ") + std::to_string(w->id) +
             " = [" + to_hex(w->value.span()) + "]";
    }
    case kParamMiscChannel:
      if (uplink) {
        const auto s = decode_param_set_by_name(p);
        if (!s) return undecodable(p, s);
        return "param set " + s->group + "." + s->name + " = [" + to_hex(s->value.span()) + "]";
      } else if (const auto u = decode_param_value_updated(p)) {
        return "param " + std::to_string(u->id) + " updated [" + to_hex(u->value.span()) + "]";
      } else {
        const auto r = decode_param_set_by_name_reply(p);
        if (!r) return undecodable(p, r);
        return "param set " + r->group + "." + r->name + " result " + std::to_string(r->result);
      }
    default:
      return raw(p);
  }
}

std::string describe_log(const CrtpPacket& p, bool uplink) {
  switch (p.channel()) {
    case kTocChannel:
      if (uplink) {
        const auto r = decode_toc_request(TocKind::log, p);
        if (!r) return undecodable(p, r);
        return r->command == TocCommand::get_info_v2
                   ? "log toc info?"
                   : "log toc item " + std::to_string(r->id) + "?";
      } else if (const auto info = decode_toc_info_reply(TocKind::log, p)) {
        return "log toc info: " + std::to_string(info->count) + " items";
      } else {
        const auto item = decode_toc_item_reply(TocKind::log, p);
        if (!item) return undecodable(p, item);
        if (!*item) return "log toc: past the end";
        return "log toc item " + std::to_string((*item)->id) + " " + (*item)->group + "." +
               (*item)->name;
      }
    case kLogControlChannel:
      if (uplink) {
        const auto r = decode_log_control_request(p);
        if (!r) return undecodable(p, r);
        std::string s = std::string("log ") + std::string(to_string(r->command));
        if (r->command != LogControlCommand::reset) s += " block " + std::to_string(r->block_id);
        if (!r->entries.empty()) s += " (" + std::to_string(r->entries.size()) + " variables)";
        if (r->period_ms) s += " every " + std::to_string(r->period_ms) + " ms";
        return s;
      } else {
        const auto r = decode_log_control_reply(p);
        if (!r) return undecodable(p, r);
        return std::string("log ") + std::string(to_string(r->command)) + " block " +
               std::to_string(r->block_id) + " result " + std::to_string(r->result);
      }
    case kLogDataChannel: {
      const auto d = decode_log_data(p);
      if (!d) return undecodable(p, d);
      return "log data block " + std::to_string(d->block_id) + " at " +
             std::to_string(d->timestamp_ms) + " ms [" + to_hex(d->values.span()) + "]";
    }
    default:
      return raw(p);
  }
}

std::string describe_supervisor(const CrtpPacket& p, bool uplink) {
  if (uplink) {
    if (const auto r = decode_supervisor_request(p)) {
      std::string s = std::string("supervisor ") + std::string(to_string(r->command));
      if (r->command == SupervisorCommand::arm) s += r->arm ? " (arm)" : " (disarm)";
      return s;
    }
    const auto i = decode_supervisor_info_request(p);
    if (!i) return undecodable(p, i);
    return std::string("supervisor ") + std::string(to_string(*i)) + "?";
  }
  if (const auto a = decode_arm_reply(p)) {
    return std::string("supervisor arm ") + (a->success ? "ok" : "refused") +
           (a->is_armed ? ", armed" : ", not armed");
  }
  if (const auto c = decode_crash_recovery_reply(p)) {
    return std::string("supervisor recovery ") + (c->success ? "ok" : "refused");
  }
  const auto i = decode_supervisor_info_reply(p);
  if (!i) return undecodable(p, i);
  return std::string("supervisor ") + std::string(to_string(i->query)) + " = " +
         std::to_string(i->value);
}

std::string describe_platform(const CrtpPacket& p, bool uplink) {
  if (p.channel() == kPlatformVersionChannel) {
    if (uplink) {
      const auto v = decode_version_request(p);
      if (!v) return undecodable(p, v);
      return std::string("platform ") + std::string(to_string(*v)) + "?";
    }
    if (const auto v = decode_protocol_version_reply(p)) {
      return "platform protocol version " + std::to_string(*v);
    }
    const auto t = decode_version_text_reply(p);
    if (!t) return undecodable(p, t);
    return std::string("platform ") + std::string(to_string(t->command)) + " \"" + t->text + "\"";
  }
  if (p.channel() == kPlatformCommandChannel) {
    if (uplink) {
      if (const auto r = decode_supervisor_request(p)) {
        return std::string("supervisor ") + std::string(to_string(r->command)) + " (legacy form)";
      }
    } else if (const auto a = decode_arm_reply(p)) {
      return std::string("supervisor arm ") + (a->success ? "ok" : "refused") + " (legacy form)";
    }
  }
  return raw(p);
}

std::string describe_link_port(const CrtpPacket& p, bool uplink) {
  switch (p.channel()) {
    case kLinkEchoChannel:
      return std::string(uplink ? "echo " : "echo reply ") + std::to_string(p.size()) + " B";
    case kLinkSourceChannel:
      if (!uplink) {
        if (const auto s = decode_source_reply(p)) return "source reply \"" + *s + "\"";
      }
      return "source";
    case kLinkSinkChannel:
      return "sink " + std::to_string(p.size()) + " B";
    default:
      return raw(p);
  }
}

}  // namespace

std::string to_hex(std::span<const std::uint8_t> bytes) {
  std::string s;
  s.reserve(bytes.size() * 2);
  for (std::uint8_t b : bytes) {
    s += kHexDigits[b >> 4];
    s += kHexDigits[b & 0x0F];
  }
  return s;
}

Result<std::vector<std::uint8_t>> from_hex(std::string_view hex) {
  if (hex.size() % 2 != 0) return unexpected(std::string("odd number of hex digits"));
  std::vector<std::uint8_t> out;
  out.reserve(hex.size() / 2);
  for (std::size_t i = 0; i < hex.size(); i += 2) {
    const int hi = hex_value(hex[i]), lo = hex_value(hex[i + 1]);
    if (hi < 0 || lo < 0) return unexpected(std::string("not a hex digit"));
    out.push_back(static_cast<std::uint8_t>(hi << 4 | lo));
  }
  return out;
}

std::string address_hex(std::uint64_t address) {
  std::string s(10, '0');
  for (int i = 9; i >= 0; --i) {
    s[static_cast<std::size_t>(i)] = kHexDigits[address & 0x0F];
    address >>= 4;
  }
  return s;
}

std::string to_json_line(const CaptureRecord& r) {
  Json j;
  // Microsecond resolution is enough and keeps lines short.
  j["t"] = std::round(r.t * 1e6) / 1e6;
  if (r.dt > 0) j["dt"] = std::round(r.dt * 1e6) / 1e6;
  j["radio"] = r.radio;
  if (!r.link.empty()) j["link"] = r.link;
  j["channel"] = r.channel;
  j["rate"] = std::string(to_string(r.rate));
  j["address"] = address_hex(r.address);
  j["ack"] = r.ack;
  j["tx"] = to_hex(r.tx);
  if (!r.tx2.empty()) j["tx2"] = to_hex(r.tx2);
  j["acked"] = r.acked;
  j["retries"] = r.retries;
  j["rx"] = to_hex(r.rx);
  if (!r.error.empty()) j["error"] = r.error;
  return j.dump();
}

Result<CaptureRecord> parse_capture_line(std::string_view line) {
  const Json j = Json::parse(line.begin(), line.end(), nullptr, false);
  if (j.is_discarded()) return unexpected(std::string("not JSON"));
  if (!j.is_object()) return unexpected(std::string("not a JSON object"));
  CaptureRecord r;
  std::string err;
  auto field = [&](const char* name, auto check) -> const Json* {
    if (!err.empty()) return nullptr;
    const auto it = j.find(name);
    if (it == j.end()) {
      err = std::string(name) + ": missing";
      return nullptr;
    }
    if (!check(*it)) {
      err = std::string(name) + ": wrong type";
      return nullptr;
    }
    return &*it;
  };
  auto optional_field = [&](const char* name, auto check) -> const Json* {
    if (!err.empty() || !j.contains(name)) return nullptr;
    return field(name, check);
  };
  auto is_number = [](const Json& v) { return v.is_number(); };
  auto is_int = [](const Json& v) { return v.is_number_integer(); };
  auto is_bool = [](const Json& v) { return v.is_boolean(); };
  auto is_string = [](const Json& v) { return v.is_string(); };
  auto hex_field = [&](const char* name, std::vector<std::uint8_t>& out, bool required) {
    const Json* v = required ? field(name, is_string) : optional_field(name, is_string);
    if (!v) return;
    auto b = from_hex(v->get<std::string>());
    if (!b) {
      err = std::string(name) + ": " + b.error();
      return;
    }
    out = std::move(*b);
  };

  if (const Json* v = field("t", is_number)) r.t = v->get<double>();
  if (const Json* v = optional_field("dt", is_number)) r.dt = v->get<double>();
  if (const Json* v = field("radio", is_int)) r.radio = v->get<int>();
  if (const Json* v = optional_field("link", is_string)) r.link = v->get<std::string>();
  if (const Json* v = field("channel", is_int)) {
    r.channel = v->get<int>();
    if (r.channel < 0 || r.channel > kMaxRadioChannel) err = "channel: out of range";
  }
  if (const Json* v = field("rate", is_string)) {
    auto rate = rate_from(v->get<std::string>());
    if (rate) {
      r.rate = *rate;
    } else {
      err = rate.error();
    }
  }
  if (const Json* v = field("address", is_string)) {
    const auto s = v->get<std::string>();
    auto b = from_hex(s);
    if (s.size() != 10 || !b) {
      err = "address: expected 10 hex digits";
    } else {
      r.address = 0;
      for (std::uint8_t x : *b) r.address = (r.address << 8) | x;
    }
  }
  if (const Json* v = field("ack", is_bool)) r.ack = v->get<bool>();
  hex_field("tx", r.tx, true);
  hex_field("tx2", r.tx2, false);
  if (const Json* v = field("acked", is_bool)) r.acked = v->get<bool>();
  if (const Json* v = field("retries", is_int)) r.retries = v->get<int>();
  hex_field("rx", r.rx, true);
  if (const Json* v = optional_field("error", is_string)) r.error = v->get<std::string>();
  if (!err.empty()) return unexpected(err);
  if (r.tx.empty()) return unexpected(std::string("tx: empty"));
  return r;
}

CaptureWriter::CaptureWriter(std::ostream& out, Nanos epoch) : out_(&out), epoch_(epoch) {}

CaptureWriter::CaptureWriter(std::unique_ptr<std::ofstream> file, Nanos epoch)
    : file_(std::move(file)), out_(file_.get()), epoch_(epoch) {}

Result<std::unique_ptr<CaptureWriter>> CaptureWriter::open(const std::string& path, Nanos epoch) {
  auto file = std::make_unique<std::ofstream>(path, std::ios::out | std::ios::trunc);
  if (!*file) return unexpected("cannot open capture file " + path + " for writing");
  return std::unique_ptr<CaptureWriter>(new CaptureWriter(std::move(file), epoch));
}

void CaptureWriter::write(const CaptureRecord& r) {
  const std::string line = to_json_line(r);
  std::lock_guard lock(mutex_);
  *out_ << line << '\n';
  if (!*out_) {
    ++errors_;
    out_->clear();
    return;
  }
  ++lines_;
}

void CaptureWriter::flush() {
  std::lock_guard lock(mutex_);
  out_->flush();
}

std::uint64_t CaptureWriter::lines() const {
  std::lock_guard lock(mutex_);
  return lines_;
}

std::uint64_t CaptureWriter::write_errors() const {
  std::lock_guard lock(mutex_);
  return errors_;
}

std::string describe_radio_packet(std::span<const std::uint8_t> wire, bool uplink) {
  if (wire.empty()) return "(empty)";
  if (wire.size() == 3 && is_null_header(wire[0]) && wire[1] == kSafelinkCommand) {
    return std::string(uplink ? "safelink " : "safelink echo ") + (wire[2] ? "on" : "off");
  }
  if (is_null_header(wire[0])) {
    if (uplink) return "null";
    const auto e = decode_empty_ack(wire);
    if (e && e->rssi_neg_dbm)
      return "empty ack, rssi -" + std::to_string(*e->rssi_neg_dbm) + " dBm";
    return "empty ack";
  }
  const auto decoded = decode_packet(wire);
  if (!decoded) return "[" + to_hex(wire) + "] (not CRTP: " + decoded.error() + ")";
  const CrtpPacket& p = *decoded;
  const std::string where = port_channel(p) + " ";
  switch (p.port()) {
    case Port::console:
      return where + "console \"" + text_of(p.payload()) + "\"";
    case Port::param:
      return where + describe_param(p, uplink);
    case Port::log:
      return where + describe_log(p, uplink);
    case Port::localization:
      return where + describe_localization(p);
    case Port::setpoint_generic:
      if (p.channel() == kSetpointChannel) {
        const auto sp = decode_generic_setpoint(p);
        return sp ? where + describe_setpoint(*sp) : undecodable(p, sp);
      }
      if (p.channel() == kMetaCommandChannel) {
        const auto m = decode_meta_command(p);
        return m ? where + "notify setpoints stop" : undecodable(p, m);
      }
      return raw(p);
    case Port::setpoint_hl:
      if (uplink) {
        const auto c = decode_hl_command(p);
        return c ? where + describe_hl(*c) : undecodable(p, c);
      } else {
        const auto r = decode_hl_reply(p);
        if (!r) return undecodable(p, r);
        return where + "hl reply command " + std::to_string(r->command) + " result " +
               std::to_string(r->result);
      }
    case Port::supervisor:
      return where + describe_supervisor(p, uplink);
    case Port::platform:
      return where + describe_platform(p, uplink);
    case Port::link:
      return where + describe_link_port(p, uplink);
    default:
      return raw(p);
  }
}

std::string describe_record(const CaptureRecord& r) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(6) << r.t << " r" << r.radio << " ch" << r.channel << ' '
     << to_string(r.rate) << ' ' << address_hex(r.address);
  if (!r.link.empty()) os << ' ' << r.link;
  os << " -> ";
  // The header's two link bits (uplink, downlink toggle).
  auto bits = [](const std::vector<std::uint8_t>& b) {
    std::string s = "[00] ";
    s[1] = static_cast<char>('0' + ((b[0] >> 3) & 1));
    s[2] = static_cast<char>('0' + ((b[0] >> 2) & 1));
    return s;
  };
  os << bits(r.tx) << describe_radio_packet(r.tx, true);
  if (!r.tx2.empty()) os << " + " << describe_radio_packet(r.tx2, true);
  if (!r.error.empty()) {
    os << " !! usb error " << r.error;
  } else if (!r.ack) {
    os << " (no ack requested)";
  } else if (!r.acked) {
    os << " <- no ack";
  } else {
    os << " <- ack";
    if (r.retries) os << " after " << r.retries << (r.retries == 1 ? " retry" : " retries");
    if (!r.rx.empty()) os << ' ' << bits(r.rx) << describe_radio_packet(r.rx, false);
  }
  return os.str();
}

PrettyPrintSummary pretty_print_capture(std::istream& in, std::ostream& out) {
  PrettyPrintSummary s;
  std::string line;
  std::uint64_t number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto r = parse_capture_line(line);
    if (!r) {
      ++s.bad_lines;
      out << "line " << number << ": " << r.error() << '\n';
      continue;
    }
    ++s.lines;
    out << describe_record(*r) << '\n';
  }
  return s;
}

}  // namespace flockd::crtp
