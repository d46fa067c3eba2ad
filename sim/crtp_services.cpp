#include "sim/crtp_services.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <variant>

#include "crtp/platform_codec.hpp"
#include "crtp/wire.hpp"

namespace flockd::sim {

using namespace crtp;
using namespace fw_errno;

namespace {

constexpr std::size_t kMaxLogBlocks = 16;
constexpr std::size_t kMaxLogOps = 128;

// A reply to a request the service handled.
template <class Packet>
Handling reply(TransmitQueue& out, const Packet& p) {
  out.send(p);
  return Handling::handled;
}

struct ParamDef {
  std::string_view group;
  std::string_view name;
  ParamType type;
  std::uint8_t flags;
  double initial;
};

// Group, name, type and flags as the firmware's PARAM_ADD / PARAM_ADD_CORE declare them
// (PARAM_PERSISTENT sets the TOC's extended flag); the defaults are what a read returns
// after boot.
constexpr std::uint8_t kPersistent = kParamFlagExtended;
constexpr std::array<ParamDef, static_cast<std::size_t>(ParamId::count)> kParams = {{
    // stabilizer.c; 2 = EKF, what a drone with a positioning deck selects at boot.
    {"stabilizer", "estimator", ParamType::uint8, kParamFlagCore, 2},
    // stabilizer.c; controllerInit(auto select) picks PID (1), and that is what reads back.
    {"stabilizer", "controller", ParamType::uint8, kParamFlagCore, 1},
    {"stabilizer", "stop", ParamType::uint8, kParamFlagCore, 0},  // supervisor.c
    // commander.c: a no-op kept for old clients; `static bool enableHighLevel = false`.
    {"commander", "enHighLevel", ParamType::uint8, kParamFlagCore, 0},
    {"hlCommander", "vtoff", ParamType::float32, kParamFlagCore, 0.5},
    {"hlCommander", "vland", ParamType::float32, kParamFlagCore, 0.5},
    {"hlCommander", "groupmask", ParamType::uint8, kParamFlagCore, 0},
    {"crtpsrv", "echoDelay", ParamType::uint16, 0, 0},
    {"locSrv", "extPosStdDev", ParamType::float32, kParamFlagCore, 0.01},
    {"firmware", "revision0", ParamType::uint32, kParamFlagReadOnly, 0x20260400},
    {"locSrv", "extQuatStdDev", ParamType::float32, kParamFlagCore, 4.5e-3},
    // controller_mellinger.c; mass is CF_MASS (platform_defaults_cf2.h).
    {"ctrlMel", "kp_xy", ParamType::float32, kParamFlagCore | kPersistent, 0.4},
    {"ctrlMel", "mass", ParamType::float32, kParamFlagCore | kPersistent, 0.027},
    // estimator_kalman.c: resetEstimation (the Kalman task re-inits and clears it), and
    // kalmanCoreDefaultParams' initial state, used at the next init.
    {"kalman", "resetEstimation", ParamType::uint8, kParamFlagCore, 0},
    {"kalman", "initialX", ParamType::float32, kParamFlagCore, 0},
    {"kalman", "initialY", ParamType::float32, kParamFlagCore, 0},
    {"kalman", "initialZ", ParamType::float32, kParamFlagCore, 0},
    {"kalman", "initialYaw", ParamType::float32, kParamFlagCore, 0},
}};

// controller.h and estimator.h (with CONFIG_ESTIMATOR_KALMAN_ENABLE, without UKF and OOT):
// the number of types, and what 0 (auto select) resolves to (DEFAULT_CONTROLLER,
// DEFAULT_ESTIMATOR).
constexpr double kControllerTypes = 5;  // auto, PID, Mellinger, INDI, Brescianini
constexpr double kDefaultController = 1;
constexpr double kEstimatorTypes = 3;  // auto, complementary, EKF
constexpr double kDefaultEstimator = 1;

// The value the stabilizer loop leaves in a selector parameter written `v`: 0 becomes the
// default, a type beyond the last is ignored (controllerInit and stateEstimatorSwitchTo
// return early) and the current type stays.
double resolved_selector(double v, double current, double types, double default_type) {
  if (v >= types) return current;
  return v == 0 ? default_type : v;
}

struct LogDef {
  std::string_view group;
  std::string_view name;
  LogType type;
};

constexpr std::array<LogDef, static_cast<std::size_t>(LogVar::count)> kLogVars = {{
    {"stateEstimate", "x", LogType::float32},
    {"stateEstimate", "y", LogType::float32},
    {"stateEstimate", "z", LogType::float32},
    {"stateEstimate", "vx", LogType::float32},
    {"stateEstimate", "vy", LogType::float32},
    {"stateEstimate", "vz", LogType::float32},
    {"stateEstimate", "yaw", LogType::float32},  // degrees
    {"pm", "vbat", LogType::float32},
    {"pm", "state", LogType::int8},  // 0 battery, 3 low power
    {"supervisor", "info", LogType::uint16},
    {"radio", "rssi", LogType::uint8},
    {"radio", "isConnected", LogType::uint8},
    {"radio", "numRxBc", LogType::uint16},
    {"radio", "numRxUc", LogType::uint16},
    {"stabilizer", "thrust", LogType::float32},  // PWM units 0..65535
}};

// CRC-32 (IEEE) of the names and types: the TOC fingerprint clients cache by.
std::uint32_t crc32(std::string_view s) {
  std::uint32_t crc = 0xFFFFFFFFu;
  for (char c : s) {
    crc ^= static_cast<std::uint8_t>(c);
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

std::uint8_t param_toc_type(const ParamDef& d) {
  return static_cast<std::uint8_t>(static_cast<std::uint8_t>(d.type) | d.flags);
}

std::uint32_t param_toc_crc() {
  std::string s;
  for (const auto& d : kParams) {
    s.append(d.group).append(".").append(d.name).push_back(static_cast<char>(param_toc_type(d)));
  }
  return crc32(s);
}

std::uint32_t log_toc_crc() {
  std::string s;
  for (const auto& d : kLogVars) {
    s.append(d.group).append(".").append(d.name).push_back(static_cast<char>(d.type));
  }
  return crc32(s);
}

ParamValue typed_param(ParamType t, double v) {
  switch (t) {
    case ParamType::int8:
      return static_cast<std::int8_t>(v);
    case ParamType::int16:
      return static_cast<std::int16_t>(v);
    case ParamType::int32:
      return static_cast<std::int32_t>(v);
    case ParamType::int64:
      return static_cast<std::int64_t>(v);
    case ParamType::uint8:
      return static_cast<std::uint8_t>(v);
    case ParamType::uint16:
      return static_cast<std::uint16_t>(v);
    case ParamType::uint32:
      return static_cast<std::uint32_t>(v);
    case ParamType::uint64:
      return static_cast<std::uint64_t>(v);
    case ParamType::float64:
      return v;
    case ParamType::fp16:
    case ParamType::float32:
      return static_cast<float>(v);
  }
  return static_cast<float>(v);
}

double as_double(const ParamValue& v) {
  return std::visit([](auto x) { return static_cast<double>(x); }, v);
}

// IEEE 754 binary16, round half up; overflow to infinity.
std::uint16_t float_to_half(float f) {
  const std::uint32_t x = std::bit_cast<std::uint32_t>(f);
  const auto sign = static_cast<std::uint16_t>((x >> 16) & 0x8000u);
  const std::uint32_t exp8 = (x >> 23) & 0xFFu;
  std::uint32_t mant = x & 0x7FFFFFu;
  if (exp8 == 0xFF) return static_cast<std::uint16_t>(sign | 0x7C00u | (mant ? 0x200u : 0u));
  const int exp = static_cast<int>(exp8) - 127 + 15;
  if (exp >= 31) return static_cast<std::uint16_t>(sign | 0x7C00u);
  if (exp <= 0) {
    if (exp < -10) return sign;
    mant |= 0x800000u;
    const int shift = 14 - exp;
    std::uint32_t h = mant >> shift;
    if ((mant >> (shift - 1)) & 1u) ++h;
    return static_cast<std::uint16_t>(sign | h);
  }
  std::uint32_t h = (static_cast<std::uint32_t>(exp) << 10) | (mant >> 13);
  if (mant & 0x1000u) ++h;  // a carry into the exponent is the right rounding
  return static_cast<std::uint16_t>(sign | h);
}

// The firmware converts a float to the fetch type like an ARM VCVT: truncate, saturate.
void put_log_value(wire::PayloadWriter& w, LogType t, double v) {
  auto sat = [v](double lo, double hi) {
    if (!std::isfinite(v)) return 0.0;
    return std::clamp(std::trunc(v), lo, hi);
  };
  switch (t) {
    case LogType::uint8:
      w.u8(static_cast<std::uint8_t>(sat(0, 255)));
      return;
    case LogType::uint16:
      w.u16(static_cast<std::uint16_t>(sat(0, 65535)));
      return;
    case LogType::uint32:
      w.u32(static_cast<std::uint32_t>(sat(0, 4294967295.0)));
      return;
    case LogType::int8:
      w.i8(static_cast<std::int8_t>(sat(-128, 127)));
      return;
    case LogType::int16:
      w.i16(static_cast<std::int16_t>(sat(-32768, 32767)));
      return;
    case LogType::int32:
      w.i32(static_cast<std::int32_t>(sat(-2147483648.0, 2147483647.0)));
      return;
    case LogType::float32:
      w.f32(static_cast<float>(v));
      return;
    case LogType::fp16:
      w.u16(float_to_half(static_cast<float>(v)));
      return;
  }
}

}  // namespace

std::string_view to_string(ParamId id) {
  if (id >= ParamId::count) return "?";
  return kParams[static_cast<std::size_t>(id)].name;
}

std::string_view to_string(LogVar v) {
  if (v >= LogVar::count) return "?";
  return kLogVars[static_cast<std::size_t>(v)].name;
}

void ParamService::reset() {
  values_.clear();
  for (const auto& d : kParams) values_.push_back(d.initial);
}

Handling ParamService::on_packet(const CrtpPacket& p, TransmitQueue& out) {
  const std::size_t count = kParams.size();
  switch (p.channel()) {
    case kTocChannel: {
      auto req = decode_toc_request(TocKind::param, p);
      if (!req) break;
      if (req->command == TocCommand::get_info_v2) {
        static const std::uint32_t crc = param_toc_crc();
        return reply(out, encode_toc_info_reply(TocKind::param,
                                                {static_cast<std::uint16_t>(count), crc, 0, 0}));
      }
      if (req->id >= count) return reply(out, encode_toc_item_end_reply(TocKind::param));
      const auto& d = kParams[req->id];
      return reply(
          out, encode_toc_item_reply(TocKind::param, {req->id, param_toc_type(d),
                                                      std::string(d.group), std::string(d.name)}));
    }
    case kParamReadChannel: {
      auto id = decode_param_read_request(p);
      if (!id) break;
      if (*id >= count) return reply(out, encode_param_read_reply({*id, kEnoent, {}}));
      return reply(out,
                   encode_param_read_reply(
                       {*id, 0, encode_param_value(typed_param(kParams[*id].type, values_[*id]))}));
    }
    case kParamWriteChannel: {
      auto w = decode_param_write(p);
      if (!w) break;
      if (w->id >= count) {
        const std::array<std::uint8_t, 1> not_found{kEnoent};
        return reply(out, encode_param_write_raw(w->id, not_found));
      }
      const auto& d = kParams[w->id];
      if (d.flags & kParamFlagReadOnly) return Handling::handled;  // no answer
      auto v = decode_param_value(d.type, w->value.span());
      if (!v) break;
      store(static_cast<ParamId>(w->id), as_double(*v));
      return reply(out, encode_param_write_raw(w->id, w->value.span()));
    }
    case kParamMiscChannel: {
      auto s = decode_param_set_by_name(p);
      if (!s) break;
      return reply(out, encode_param_set_by_name_reply({s->group, s->name, set_by_name(*s)}));
    }
    default:
      break;
  }
  return Handling::unsupported;
}

void ParamService::store(ParamId id, double v) {
  double& value = values_[static_cast<std::size_t>(id)];
  if (id == ParamId::controller) {
    value = resolved_selector(v, value, kControllerTypes, kDefaultController);
  } else if (id == ParamId::estimator) {
    value = resolved_selector(v, value, kEstimatorTypes, kDefaultEstimator);
  } else {
    value = v;
  }
}

bool ParamService::write(std::string_view full_name, double value) {
  for (std::size_t i = 0; i < kParams.size(); ++i) {
    const auto& d = kParams[i];
    if (full_name.size() != d.group.size() + 1 + d.name.size() || !full_name.starts_with(d.group) ||
        full_name[d.group.size()] != '.' || !full_name.ends_with(d.name)) {
      continue;
    }
    if (d.flags & kParamFlagReadOnly) return false;
    store(static_cast<ParamId>(i), value);
    return true;
  }
  return false;
}

std::uint8_t ParamService::set_by_name(const ParamSetByName& s) {
  for (std::size_t i = 0; i < kParams.size(); ++i) {
    const auto& d = kParams[i];
    if (d.group != s.group || d.name != s.name) continue;
    if (d.flags & kParamFlagReadOnly) return kEacces;
    if (d.type != s.type) return kEinval;
    auto v = decode_param_value(d.type, s.value.span());
    if (!v) return kEinval;
    store(static_cast<ParamId>(i), as_double(*v));
    return 0;
  }
  return kEnoent;
}

std::size_t LogService::Block::value_bytes() const {
  std::size_t n = 0;
  for (const auto& e : entries) n += log_type_size(e.fetch_as);
  return n;
}

Handling LogService::on_packet(const CrtpPacket& p, Nanos t, TransmitQueue& out) {
  if (p.channel() == kTocChannel) {
    auto req = decode_toc_request(TocKind::log, p);
    if (!req) {
      return Handling::unsupported;
    }
    if (req->command == TocCommand::get_info_v2) {
      static const std::uint32_t crc = log_toc_crc();
      return reply(
          out, encode_toc_info_reply(TocKind::log, {static_cast<std::uint16_t>(kLogVars.size()),
                                                    crc, static_cast<std::uint8_t>(kMaxLogBlocks),
                                                    static_cast<std::uint8_t>(kMaxLogOps)}));
    }
    if (req->id >= kLogVars.size()) return reply(out, encode_toc_item_end_reply(TocKind::log));
    const auto& d = kLogVars[req->id];
    return reply(out,
                 encode_toc_item_reply(TocKind::log, {req->id, static_cast<std::uint8_t>(d.type),
                                                      std::string(d.group), std::string(d.name)}));
  }
  if (p.channel() != kLogControlChannel) {
    return Handling::unsupported;
  }
  auto req = decode_log_control_request(p);
  if (!req) {
    return Handling::unsupported;
  }
  out.send(encode_log_control_reply({req->command, req->block_id, control(*req, t)}));
  return Handling::handled;
}

std::size_t LogService::ops() const {
  std::size_t n = 0;
  for (const auto& b : blocks_) n += b.entries.size();
  return n;
}

LogService::Block* LogService::find(std::uint8_t id) {
  for (auto& b : blocks_) {
    if (b.id == id) return &b;
  }
  return nullptr;
}

std::uint8_t LogService::add_entries(Block& b, const std::vector<LogBlockEntry>& entries) {
  for (const auto& e : entries) {
    if (e.var_id >= kLogVars.size()) return kEnoent;
  }
  if (ops() + entries.size() > kMaxLogOps) return kEnomem;
  std::size_t bytes = b.value_bytes();
  for (const auto& e : entries) bytes += log_type_size(e.fetch_as);
  if (bytes > kMaxLogValueBytes) return kE2big;
  b.entries.insert(b.entries.end(), entries.begin(), entries.end());
  return 0;
}

std::uint8_t LogService::control(const LogControlRequest& r, Nanos t) {
  Block* b = find(r.block_id);
  switch (r.command) {
    case LogControlCommand::create_block: {
      if (b) return kEexist;
      if (blocks_.size() >= kMaxLogBlocks) return kEnomem;
      Block fresh;
      fresh.id = r.block_id;
      if (const std::uint8_t e = add_entries(fresh, r.entries); e != 0) return e;
      blocks_.push_back(std::move(fresh));
      return 0;
    }
    case LogControlCommand::append_block:
      if (!b) return kEnoent;
      return add_entries(*b, r.entries);
    case LogControlCommand::delete_block:
      if (!b) return kEnoent;
      blocks_.erase(blocks_.begin() + (b - blocks_.data()));
      return 0;
    case LogControlCommand::start_block:
    case LogControlCommand::start_block_v2:
      if (!b) return kEnoent;
      b->running = true;
      b->once = r.period_ms == 0;
      b->period = std::chrono::milliseconds(r.period_ms);
      b->next = t + b->period;
      return 0;
    case LogControlCommand::stop_block:
      if (!b) return kEnoent;
      b->running = false;
      return 0;
    case LogControlCommand::reset:
      blocks_.clear();
      return 0;
    case LogControlCommand::create_block_v1:
    case LogControlCommand::append_block_v1:
      return kEnoexec;
  }
  return kEnoexec;
}

std::uint64_t LogService::run(Nanos t, Nanos boot_time, const Values& values, TransmitQueue& out) {
  std::uint64_t sent = 0;
  for (auto& b : blocks_) {
    if (!b.running || b.next > t) continue;
    wire::PayloadWriter w;
    for (const auto& e : b.entries) {
      put_log_value(w, e.fetch_as, values(static_cast<LogVar>(e.var_id)));
    }
    const auto uptime_ms = std::chrono::duration_cast<std::chrono::milliseconds>(t - boot_time);
    LogData d;
    d.block_id = b.id;
    d.timestamp_ms = static_cast<std::uint32_t>(uptime_ms.count()) & 0xFFFFFFu;
    d.values = *SmallBytes<kMaxLogValueBytes>::from(w.view());
    ++sent;
    out.send(encode_log_data(d));
    if (b.once) {
      b.running = false;
    } else {
      b.next += b.period;
      if (b.next <= t) b.next = t + b.period;  // late: no burst, like a timer
    }
  }
  return sent;
}

std::size_t LogService::running() const {
  return static_cast<std::size_t>(
      std::count_if(blocks_.begin(), blocks_.end(), [](const Block& b) { return b.running; }));
}

Handling on_platform_version(const CrtpPacket& p, const PlatformIdentity& identity,
                             TransmitQueue& out) {
  auto which = decode_version_request(p);
  if (!which) {
    return Handling::unsupported;
  }
  switch (*which) {
    case VersionCommand::protocol_version:
      out.send(encode_protocol_version_reply(identity.protocol_version));
      break;
    case VersionCommand::firmware_version:
      out.send(encode_version_text_reply({*which, identity.firmware_version}));
      break;
    case VersionCommand::device_type:
      out.send(encode_version_text_reply({*which, identity.device_type}));
      break;
  }
  return Handling::handled;
}

Handling on_link(const CrtpPacket& p, TransmitQueue& out) {
  if (p.channel() == kLinkEchoChannel) {
    out.send(p);
  } else if (p.channel() == kLinkSourceChannel) {
    out.send(encode_source_reply(kSourceMagic));
  } else if (p.channel() != kLinkSinkChannel) {
    return Handling::unsupported;
  }
  return Handling::handled;
}

}  // namespace flockd::sim
