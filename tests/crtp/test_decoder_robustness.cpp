#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <optional>
#include <random>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "all_decoders.hpp"
#include "test_helpers.hpp"

namespace {

using namespace flockd;
using namespace flockd::crtp;
using namespace flockd::crtp::test;

using Accepts = std::function<bool(const CrtpPacket&)>;

template <class F>
Accepts accepts(F decoder) {
  return [decoder](const CrtpPacket& p) { return decoder(p).has_value(); };
}

struct FixedRow {
  const char* legend;
  CrtpPacket good;
  Accepts decoder;
};

// ---- Generated inputs ----

// std::mt19937's raw output is fixed by the standard (the distribution classes are not), so
// these inputs are the same with any standard library: a failure replays everywhere.
class Gen {
 public:
  explicit Gen(std::uint32_t seed) : rng_(seed) {}
  std::uint32_t below(std::uint32_t n) { return static_cast<std::uint32_t>(rng_() % n); }
  std::uint8_t byte() { return static_cast<std::uint8_t>(rng_() & 0xFF); }

 private:
  std::mt19937 rng_;
};

// Random bytes of a random length 0..30.
Bytes garbage_payload(Gen& g) {
  Bytes b(g.below(31));
  for (auto& x : b) x = g.byte();
  return b;
}

// Payloads that look like the protocol often enough to be accepted: the first byte is
// usually a command or type code the codecs know and the length one a codec expects; the
// other bytes are random, with the edge values (0, 1, 0x7F, 0x80, 0xFF) over-represented.
Bytes structured_payload(Gen& g) {
  static constexpr std::array<std::uint8_t, 18> kLeads = {0x00, 0x01, 0x02, 0x03, 0x04, 0x05,
                                                          0x06, 0x07, 0x08, 0x09, 0x0A, 0x0C,
                                                          0x0D, 0x80, 0x81, 0x82, 0x8C, 0xFF};
  static constexpr std::array<std::size_t, 19> kLengths = {0,  1,  2,  3,  4,  5,  7,  9,  10, 12,
                                                           14, 15, 17, 21, 23, 24, 28, 29, 30};
  static constexpr std::array<std::uint8_t, 5> kEdges = {0x00, 0x01, 0x7F, 0x80, 0xFF};
  const std::size_t n = g.below(4) == 0 ? g.below(31) : kLengths[g.below(kLengths.size())];
  Bytes b(n);
  for (auto& x : b) x = g.below(4) == 0 ? kEdges[g.below(kEdges.size())] : g.byte();
  if (n > 0 && g.below(4) != 0) b[0] = kLeads[g.below(kLeads.size())];
  return b;
}

// Valid packets of every kind, whose mutants (below) reach the decoders' acceptance paths
// that random bytes seldom find (names, NUL terminators, sizes that must agree).
std::vector<CrtpPacket> good_packets() {
  std::vector<CrtpPacket> v;
  auto add = [&v](Result<CrtpPacket> p) {
    REQUIRE_MESSAGE(p.has_value(), (p ? std::string() : p.error()));
    v.push_back(*p);
  };
  FullStateSetpoint fs;
  fs.position = {1.25f, -0.5f, 1.0f};
  fs.attitude = {0.0f, 0.0f, 0.3826834f, 0.9238795f};
  add(encode_full_state_setpoint(fs));
  add(encode_position_setpoint({{0.5f, 1.0f, 1.5f}, 90.0f}));
  add(encode_velocity_world_setpoint({{0.1f, 0.2f, 0.0f}, 10.0f}, 8));
  add(encode_hover_setpoint({0.1f, 0.0f, 5.0f, 0.4f}, 12));
  add(encode_notify_setpoints_stop(250));
  add(encode_hl_takeoff({0, 1.0f, 0.5f, true, 2.0f}));
  add(encode_hl_go_to({3, true, false, 1.0f, 2.0f, 1.0f, 0.5f, 2.0f}));
  add(encode_hl_start_trajectory({0, false, true, false, 2, 1.5f}));
  add(encode_hl_define_trajectory({1, TrajectoryType::poly4d_compressed, 64, 5}));
  add(encode_hl_reply({7, 0, 1, 16}));
  add(encode_arm(true, 12));
  add(encode_crash_recovery(11));
  add(encode_emergency_stop_watchdog(11));
  add(encode_supervisor_info_request(SupervisorInfo::state_bitfield));
  add(encode_arm_reply({true, true}, 12));
  add(encode_crash_recovery_reply({true, false}, 11));
  add(encode_supervisor_info_reply({SupervisorInfo::state_bitfield, 0x0123}));
  add(encode_supervisor_info_reply({SupervisorInfo::is_flying, 1}));
  add(encode_ext_position({{1.0f, 2.0f, 0.5f}}));
  add(encode_ext_pose({{1.0f, 2.0f, 0.5f}, {0.0f, 0.0f, 0.7071068f, 0.7071068f}}));
  add(encode_packed_positions(
      std::vector<PackedPosition>{{1, {1.0f, 0.5f, 0.25f}}, {2, {-1.0f, 0.5f, 0.25f}}}));
  add(encode_packed_poses(
      std::vector<PackedPose>{{5, {1.0f, 0.5f, 0.25f}, {0, 0, 0.3826834f, 0.9238795f}}}));
  add(encode_toc_info_request(TocKind::log));
  add(encode_toc_item_request(TocKind::param, 258));
  add(encode_toc_info_reply(TocKind::log, {12, 0xDEADBEEF, 16, 128}));
  add(encode_toc_item_reply(TocKind::param, {3, 0x08, "stabilizer", "estimator"}));
  add(encode_toc_item_reply(TocKind::log, {4, 0x07, "stateEstimate", "x"}));
  add(encode_toc_item_end_reply(TocKind::log));
  add(encode_param_read_request(9));
  add(encode_param_read_reply({9, 0, *SmallBytes<8>::from(bytes({0x00, 0x00, 0x80, 0x3F}))}));
  add(encode_param_write(4, ParamValue(std::uint16_t{500})));
  add(encode_param_set_by_name("hlCommander", "vtoff", ParamValue(0.5f)));
  add(encode_param_set_by_name_reply({"hlCommander", "vtoff", 0}));
  add(encode_param_value_updated({4, *SmallBytes<8>::from(bytes({0x2A}))}));
  const std::vector<LogBlockEntry> entries = {{1, LogType::float32, LogType::float32},
                                              {7, LogType::fp16, LogType::float32}};
  add(encode_log_create_block(1, entries));
  add(encode_log_append_block(1, entries));
  add(encode_log_start_block_v2(1, 20));
  add(encode_log_control_reply({LogControlCommand::create_block, 1, 17}));
  add(encode_log_data(
      {1, 123456, *SmallBytes<kMaxLogValueBytes>::from(bytes({1, 2, 3, 4, 5, 6}))}));
  add(encode_version_request(VersionCommand::device_type));
  add(encode_protocol_version_reply(12));
  add(encode_version_text_reply({VersionCommand::firmware_version, "2026.04"}));
  add(encode_source_reply("Bitcraze Crazyflie"));
  add(encode_console("hello\n"));
  v.push_back(encode_mem_count_request());
  v.push_back(encode_mem_count_reply(4));
  v.push_back(encode_mem_info_request(2));
  v.push_back(encode_mem_info_reply({2, MemInfo{MemType::trajectory, kTrajectoryMemorySize, {}}}));
  add(encode_mem_read_request({2, 0x40, 24}));
  add(encode_mem_read_reply({2, 0x40, 0, *SmallBytes<kMemMaxRead>::from(bytes({1, 2, 3}))}));
  add(encode_mem_write_request({2, 0x40, *SmallBytes<kMemMaxWrite>::from(bytes({4, 5, 6}))}));
  v.push_back(encode_mem_write_reply({2, 0x40, 0}));
  return v;
}

// A payload near `base`: a few bytes changed, cut short or lengthened (or as it is).
Bytes mutant(Gen& g, const Bytes& base) {
  Bytes b = base;
  switch (g.below(4)) {
    case 0:
      break;
    case 1:
      for (std::uint32_t k = 1 + g.below(3); k > 0 && !b.empty(); --k) {
        b[g.below(static_cast<std::uint32_t>(b.size()))] = g.below(2) ? g.byte() : std::uint8_t{0};
      }
      break;
    case 2:
      b.resize(g.below(static_cast<std::uint32_t>(b.size()) + 1));
      break;
    default:
      for (std::uint32_t k = 1 + g.below(3); k > 0 && b.size() < kMaxPayload; --k)
        b.push_back(g.byte());
      break;
  }
  return b;
}

// ---- Every decoder, with what it must accept and how its values re-encode ----

enum class Outcome {
  accept,
  size,     // rejected for its length: the message says so ("N payload bytes, expected M", "empty")
  content,  // rejected for a field (an unknown type or command, a bad code): no size complaint
};

const char* to_string(Outcome o) {
  switch (o) {
    case Outcome::accept:
      return "accept";
    case Outcome::size:
      return "size";
    case Outcome::content:
      return "content";
  }
  return "?";
}

bool contains(std::string_view s, std::string_view what) {
  return s.find(what) != std::string_view::npos;
}

bool is_size_error(std::string_view e) {
  return contains(e, "payload bytes") || contains(e, "empty");
}

bool is_address_error(std::string_view e) {
  return contains(e, "expected port") || contains(e, "unknown channel");
}

using Address = std::pair<Port, std::uint8_t>;
using Decode = std::function<std::optional<std::string>(const CrtpPacket&)>;  // error, or accepted
using Spec = std::function<Outcome(const CrtpPacket&)>;
// Decodes an accepted packet, encodes the value again and checks the result; returns what
// is wrong, or nullopt.
using RoundTrip = std::function<std::optional<std::string>(const CrtpPacket&)>;

struct Probe {
  std::string name;
  std::vector<Address> homes;  // the only port/channel pairs where it may accept anything
  Decode decode;
  Spec spec;             // the documented rule, for the decoders that have a simple one
  RoundTrip round_trip;  // for the decoders that have an encoder
};

template <class F>
Decode error_of(F decoder) {
  return [decoder](const CrtpPacket& p) -> std::optional<std::string> {
    auto r = decoder(p);
    if (r) return std::nullopt;
    return std::string(r.error());
  };
}

Result<CrtpPacket> as_result(CrtpPacket p) {
  return p;
}
Result<CrtpPacket> as_result(Result<CrtpPacket> p) {
  return p;
}

// How an accepted value must come back through its encoder:
//   - canonical: the encoder gives back exactly the bytes decoded (every bit is a field);
//   - otherwise the re-encoded packet decodes to the same value (by `same`: the fields the
//     wire carries loosely, such as booleans as any non-zero byte, come back normalised),
//     and, with fixed_point, encoding that value again gives the same bytes.
// The encoder may refuse only for a documented reason (`refusals`, e.g. "not finite": the
// decoders pass NaN through, the encoders never send it).
struct RoundTripRules {
  bool canonical = false;
  bool fixed_point = true;  // false where a compressed quaternion is re-quantised
  std::vector<std::string> refusals = {"not finite"};
};

template <class Dec, class Enc, class Same = std::equal_to<>>
RoundTrip round_trip(Dec dec, Enc enc, RoundTripRules rules = {}, Same same = {}) {
  return [dec, enc, rules, same](const CrtpPacket& p) -> std::optional<std::string> {
    auto v1 = dec(p);
    if (!v1) return "the decoder rejected it the second time: " + std::string(v1.error());
    auto p2 = as_result(enc(*v1));
    if (!p2) {
      for (const auto& r : rules.refusals) {
        if (contains(p2.error(), r)) return std::nullopt;
      }
      return "the encoder refused the decoded value: " + p2.error();
    }
    if (rules.canonical) {
      if (!(*p2 == p)) return "re-encoded as " + hex(wire_of(*p2)) + ", not " + hex(wire_of(p));
      return std::nullopt;
    }
    auto v2 = dec(*p2);
    if (!v2) return "the re-encoded " + hex(wire_of(*p2)) + " is rejected: " + v2.error();
    if (!same(*v1, *v2)) return "re-encoded " + hex(wire_of(*p2)) + " decodes to another value";
    if (rules.fixed_point) {
      auto p3 = as_result(enc(*v2));
      if (!p3 || !(*p3 == *p2)) return "re-encoding " + hex(wire_of(*p2)) + " is not a fixed point";
    }
    return std::nullopt;
  };
}

// A compressed quaternion (smallest three, 9 bits each) comes back within its quantisation
// (and possibly negated: q and -q are the same rotation). A decoded one that is not a unit
// quaternion (garbage bits) is normalised by the encoder: nothing to compare then.
bool same_rotation(const Quaternion& a, const Quaternion& b) {
  const float norm = a.x * a.x + a.y * a.y + a.z * a.z + a.w * a.w;
  if (std::fabs(norm - 1.0f) > 1e-3f) return true;
  constexpr float kTolerance = 3.0f * 0.70710678f / 511.0f;
  auto close = [&](float s) {
    return std::fabs(a.x - s * b.x) <= kTolerance && std::fabs(a.y - s * b.y) <= kTolerance &&
           std::fabs(a.z - s * b.z) <= kTolerance && std::fabs(a.w - s * b.w) <= kTolerance;
  };
  return close(1.0f) || close(-1.0f);
}

struct SameSetpoint {
  bool operator()(const GenericSetpoint& a, const GenericSetpoint& b) const {
    const auto* fa = std::get_if<FullStateSetpoint>(&a);
    const auto* fb = std::get_if<FullStateSetpoint>(&b);
    if (!fa || !fb) return a == b;
    return fa->position == fb->position && fa->velocity == fb->velocity &&
           fa->acceleration == fb->acceleration && fa->angular_rate == fb->angular_rate &&
           same_rotation(fa->attitude, fb->attitude);
  }
};

struct SameLocalization {
  bool operator()(const LocalizationMessage& a, const LocalizationMessage& b) const {
    const auto* pa = std::get_if<std::vector<PackedPose>>(&a);
    const auto* pb = std::get_if<std::vector<PackedPose>>(&b);
    if (!pa || !pb) return a == b;
    if (pa->size() != pb->size()) return false;
    for (std::size_t i = 0; i < pa->size(); ++i) {
      const PackedPose& x = (*pa)[i];
      const PackedPose& y = (*pb)[i];
      if (x.id != y.id || !(x.position == y.position) || !same_rotation(x.attitude, y.attitude)) {
        return false;
      }
    }
    return true;
  }
};

// Set-by-name: an fp16 value comes back as the float32 it decodes to.
struct SameSetByName {
  bool operator()(const ParamSetByName& a, const ParamSetByName& b) const {
    if (a.group != b.group || a.name != b.name) return false;
    const auto va = decode_param_value(a.type, a.value.span());
    const auto vb = decode_param_value(b.type, b.value.span());
    if (!va || !vb) return false;
    const double x = std::visit([](auto v) { return static_cast<double>(v); }, *va);
    const double y = std::visit([](auto v) { return static_cast<double>(v); }, *vb);
    return x == y || (std::isnan(x) && std::isnan(y));
  }
};

Address addr(Port port, std::uint8_t channel) {
  return {port, channel};
}

std::uint8_t lead(const CrtpPacket& p) {
  return p.payload()[0];
}

// A rule "first byte selects a form of an exact size": empty -> size, an unknown first
// byte -> content, a known one of the wrong size -> size.
Outcome by_lead(const CrtpPacket& p,
                const std::function<std::optional<std::size_t>(std::uint8_t)>& size_for) {
  if (p.size() == 0) return Outcome::size;
  const auto n = size_for(lead(p));
  if (!n) return Outcome::content;
  return p.size() == *n ? Outcome::accept : Outcome::size;
}

Outcome exact_size(const CrtpPacket& p, std::size_t n) {
  return p.size() == n ? Outcome::accept : Outcome::size;
}

int version_of_port(const CrtpPacket& p) {
  return p.port() == Port::supervisor ? kProtocolSupervisorPort : kProtocolSupervisorPort - 1;
}

std::vector<Probe> probes() {
  std::vector<Probe> v;
  // 7:0 generic setpoints: stop 1 byte; position, velocity (1, 8), hover (5, 10) 17 bytes;
  // full state 29; types 2, 3, 4, 9, 11 are not decoded (attitude level).
  v.push_back({"generic setpoint",
               {addr(Port::setpoint_generic, kSetpointChannel)},
               error_of(decode_generic_setpoint),
               [](const CrtpPacket& p) {
                 return by_lead(p, [](std::uint8_t t) -> std::optional<std::size_t> {
                   if (t == 0) return 1;
                   if (t == 1 || t == 5 || t == 7 || t == 8 || t == 10) return 17;
                   if (t == 6) return 29;
                   return std::nullopt;
                 });
               },
               [](const CrtpPacket& p) -> std::optional<std::string> {
                 // Legacy types (1, 5) come back from the encoder of a pre-9 firmware.
                 const int version = lead(p) == 1 || lead(p) == 5 ? kProtocolSetpointsV2 - 1 : 12;
                 RoundTripRules rules;
                 rules.canonical = lead(p) != 6;  // full state: the quaternion is re-quantised
                 rules.fixed_point = false;
                 return round_trip(
                     decode_generic_setpoint,
                     [version](const GenericSetpoint& sp) { return encode_setpoint(sp, version); },
                     rules, SameSetpoint{})(p);
               }});
  v.push_back({"meta command",
               {addr(Port::setpoint_generic, kMetaCommandChannel)},
               error_of(decode_meta_command),
               [](const CrtpPacket& p) {
                 return by_lead(p, [](std::uint8_t t) -> std::optional<std::size_t> {
                   if (t == 0) return 5;
                   return std::nullopt;
                 });
               },
               round_trip(decode_meta_command,
                          [](const NotifySetpointsStop& m) {
                            return encode_notify_setpoints_stop(m.remain_valid_ms);
                          },
                          {.canonical = true})});
  // 8:0: takeoff_2 / land_2 15, stop 2, go_to_2 24, start_trajectory_2 10, the legacy
  // start_trajectory 9, define_trajectory 9 (memory location 1, type 0 or 1); the other
  // deprecated forms are not decoded.
  v.push_back(
      {"hl command",
       {addr(Port::setpoint_hl, kHighLevelChannel)},
       error_of(decode_hl_command),
       [](const CrtpPacket& p) {
         const Outcome o = by_lead(p, [](std::uint8_t t) -> std::optional<std::size_t> {
           switch (t) {
             case 7:
             case 8:
               return 15;
             case 3:
               return 2;
             case 12:
               return 24;
             case 13:
               return 10;
             case 5:
             case 6:
               return 9;
             default:
               return std::nullopt;
           }
         });
         if (o == Outcome::accept && lead(p) == 6 &&
             (p.payload()[2] != kTrajectoryLocationMem || p.payload()[3] > 1)) {
           return Outcome::content;
         }
         return o;
       },
       round_trip(decode_hl_command, [](const HlCommand& c) { return encode_hl_command(c); },
                  {.refusals = {"not finite", "must be > 0"}})});
  v.push_back({"hl reply",
               {addr(Port::setpoint_hl, kHighLevelChannel)},
               error_of(decode_hl_reply),
               [](const CrtpPacket& p) { return exact_size(p, 4); },
               round_trip(decode_hl_reply, encode_hl_reply, {.canonical = true})});
  // Arm [1, arm] and recovery [2] on 9:1 or 13:0; e-stop [3] and watchdog [4] on 9:1 or 6:1.
  v.push_back({"supervisor request",
               {addr(Port::supervisor, kSupervisorCommandChannel),
                addr(Port::platform, kPlatformCommandChannel),
                addr(Port::localization, kLocalizationGenericChannel)},
               error_of(decode_supervisor_request),
               [](const CrtpPacket& p) {
                 const Port port = p.port();
                 return by_lead(p, [port](std::uint8_t c) -> std::optional<std::size_t> {
                   const bool arm_family = c == 1 || c == 2;
                   const bool stop_family = c == 3 || c == 4;
                   if (port == Port::platform && !arm_family) return std::nullopt;
                   if (port == Port::localization && !stop_family) return std::nullopt;
                   if (!arm_family && !stop_family) return std::nullopt;
                   return c == 1 ? 2 : 1;
                 });
               },
               round_trip(decode_supervisor_request, [](const SupervisorRequest& r) {
                 const int version =
                     r.legacy ? kProtocolSupervisorPort - 1 : kProtocolSupervisorPort;
                 switch (r.command) {
                   case SupervisorCommand::arm:
                     return encode_arm(r.arm, version);
                   case SupervisorCommand::crash_recovery:
                     return encode_crash_recovery(version);
                   case SupervisorCommand::emergency_stop:
                     return encode_emergency_stop(version);
                   case SupervisorCommand::emergency_stop_watchdog:
                     break;
                 }
                 return encode_emergency_stop_watchdog(version);
               })});
  v.push_back({"supervisor info request",
               {addr(Port::supervisor, kSupervisorInfoChannel)},
               error_of(decode_supervisor_info_request),
               [](const CrtpPacket& p) {
                 if (p.size() != 1) return Outcome::size;
                 return lead(p) >= 0x01 && lead(p) <= 0x0C ? Outcome::accept : Outcome::content;
               },
               round_trip(decode_supervisor_info_request, encode_supervisor_info_request,
                          {.canonical = true})});
  // [code, success, state]: code 0x81 / 0x82 on 9:1, 0x01 / 0x02 on 13:0.
  auto pair_reply = [](std::uint8_t command) {
    return [command](const CrtpPacket& p) {
      if (p.size() != 3) return Outcome::size;
      const std::uint8_t code =
          p.port() == Port::supervisor ? static_cast<std::uint8_t>(command | 0x80) : command;
      return lead(p) == code ? Outcome::accept : Outcome::content;
    };
  };
  const std::vector<Address> reply_homes = {addr(Port::supervisor, kSupervisorCommandChannel),
                                            addr(Port::platform, kPlatformCommandChannel)};
  v.push_back({"arm reply", reply_homes, error_of(decode_arm_reply), pair_reply(0x01),
               [](const CrtpPacket& p) {
                 return round_trip(decode_arm_reply, [v = version_of_port(p)](const ArmReply& r) {
                   return encode_arm_reply(r, v);
                 })(p);
               }});
  v.push_back({"crash recovery reply", reply_homes, error_of(decode_crash_recovery_reply),
               pair_reply(0x02), [](const CrtpPacket& p) {
                 return round_trip(decode_crash_recovery_reply,
                                   [v = version_of_port(p)](const CrashRecoveryReply& r) {
                                     return encode_crash_recovery_reply(r, v);
                                   })(p);
               }});
  v.push_back({"supervisor info reply",
               {addr(Port::supervisor, kSupervisorInfoChannel)},
               error_of(decode_supervisor_info_reply),
               nullptr,
               round_trip(decode_supervisor_info_reply, encode_supervisor_info_reply)});
  // 6:0 position 12 bytes; 6:2 packed positions 7n (n = 1..4); 6:1 ext pose [8] 29 bytes,
  // packed poses [9] 1 + 11n (n = 1..2); other 6:1 types are not decoded.
  v.push_back({"localization",
               {addr(Port::localization, kExtPositionChannel),
                addr(Port::localization, kLocalizationGenericChannel),
                addr(Port::localization, kExtPositionPackedChannel)},
               error_of(decode_localization),
               [](const CrtpPacket& p) {
                 const std::size_t n = p.size();
                 if (p.channel() == kExtPositionChannel) return exact_size(p, 12);
                 if (p.channel() == kExtPositionPackedChannel) {
                   return n > 0 && n % 7 == 0 && n / 7 <= 4 ? Outcome::accept : Outcome::size;
                 }
                 if (n == 0) return Outcome::size;
                 if (lead(p) == 8) return exact_size(p, 29);
                 if (lead(p) == 9) {
                   return n > 1 && (n - 1) % 11 == 0 && (n - 1) / 11 <= 2 ? Outcome::accept
                                                                          : Outcome::size;
                 }
                 return Outcome::content;
               },
               round_trip(
                   decode_localization,
                   [](const LocalizationMessage& m) -> Result<CrtpPacket> {
                     if (const auto* a = std::get_if<ExtPosition>(&m))
                       return encode_ext_position(*a);
                     if (const auto* b = std::get_if<ExtPose>(&m)) return encode_ext_pose(*b);
                     if (const auto* c = std::get_if<std::vector<PackedPosition>>(&m)) {
                       return encode_packed_positions(*c);
                     }
                     return encode_packed_poses(std::get<std::vector<PackedPose>>(m));
                   },
                   // Packed poses carry a compressed quaternion (re-quantised); ext pose's four
                   // floats must not all be zero for the encoder.
                   {.fixed_point = false, .refusals = {"not finite", "quaternion is zero"}},
                   SameLocalization{})});
  for (TocKind kind : {TocKind::param, TocKind::log}) {
    const Port port = kind == TocKind::param ? Port::param : Port::log;
    const std::string k(to_string(kind));
    v.push_back({k + " toc request",
                 {addr(port, kTocChannel)},
                 error_of([kind](const CrtpPacket& p) { return decode_toc_request(kind, p); }),
                 [](const CrtpPacket& p) {
                   return by_lead(p, [](std::uint8_t c) -> std::optional<std::size_t> {
                     if (c == 3) return 1;
                     if (c == 2) return 3;
                     return std::nullopt;
                   });
                 },
                 round_trip([kind](const CrtpPacket& p) { return decode_toc_request(kind, p); },
                            [kind](const TocRequest& r) {
                              return r.command == TocCommand::get_info_v2
                                         ? encode_toc_info_request(kind)
                                         : encode_toc_item_request(kind, r.id);
                            },
                            {.canonical = true})});
    const std::size_t info_size = kind == TocKind::param ? 7 : 9;
    v.push_back({k + " toc info reply",
                 {addr(port, kTocChannel)},
                 error_of([kind](const CrtpPacket& p) { return decode_toc_info_reply(kind, p); }),
                 [info_size](const CrtpPacket& p) {
                   return by_lead(p, [info_size](std::uint8_t c) -> std::optional<std::size_t> {
                     if (c == 3) return info_size;
                     return std::nullopt;
                   });
                 },
                 round_trip([kind](const CrtpPacket& p) { return decode_toc_info_reply(kind, p); },
                            [kind](const TocInfo& i) { return encode_toc_info_reply(kind, i); },
                            {.canonical = true})});
    v.push_back({k + " toc item reply",
                 {addr(port, kTocChannel)},
                 error_of([kind](const CrtpPacket& p) { return decode_toc_item_reply(kind, p); }),
                 nullptr,
                 round_trip([kind](const CrtpPacket& p) { return decode_toc_item_reply(kind, p); },
                            [kind](const std::optional<TocItem>& i) -> Result<CrtpPacket> {
                              if (!i) return encode_toc_item_end_reply(kind);
                              return encode_toc_item_reply(kind, *i);
                            })});
  }
  v.push_back(
      {"param read request",
       {addr(Port::param, kParamReadChannel)},
       error_of(decode_param_read_request),
       [](const CrtpPacket& p) { return exact_size(p, 2); },
       round_trip(decode_param_read_request, encode_param_read_request, {.canonical = true})});
  v.push_back({"param read reply",
               {addr(Port::param, kParamReadChannel)},
               error_of(decode_param_read_reply),
               nullptr,
               round_trip(decode_param_read_reply, encode_param_read_reply)});
  v.push_back(
      {"param write",
       {addr(Port::param, kParamWriteChannel)},
       error_of(decode_param_write),
       nullptr,
       round_trip(decode_param_write,
                  [](const ParamWrite& w) { return encode_param_write_raw(w.id, w.value.span()); },
                  {.canonical = true})});
  v.push_back({"param set-by-name",
               {addr(Port::param, kParamMiscChannel)},
               error_of(decode_param_set_by_name),
               nullptr,
               round_trip(
                   decode_param_set_by_name,
                   [](const ParamSetByName& s) -> Result<CrtpPacket> {
                     auto value = decode_param_value(s.type, s.value.span());
                     if (!value) return unexpected(value.error());
                     return encode_param_set_by_name(s.group, s.name, *value);
                   },
                   // fp16 values come back as float32, 2 bytes longer. The firmware looks an
                   // empty group or name up (and answers ENOENT); the encoders never send one.
                   {.refusals = {"not finite", "exceeds 30 bytes", "is empty"}}, SameSetByName{})});
  v.push_back({"param set-by-name reply",
               {addr(Port::param, kParamMiscChannel)},
               error_of(decode_param_set_by_name_reply),
               nullptr,
               round_trip(decode_param_set_by_name_reply, encode_param_set_by_name_reply,
                          {.refusals = {"is empty"}})});
  v.push_back(
      {"param value-updated",
       {addr(Port::param, kParamMiscChannel)},
       error_of(decode_param_value_updated),
       nullptr,
       round_trip(decode_param_value_updated, encode_param_value_updated, {.canonical = true})});
  v.push_back(
      {"log control request",
       {addr(Port::log, kLogControlChannel)},
       error_of(decode_log_control_request),
       nullptr,
       round_trip(decode_log_control_request, [](const LogControlRequest& r) -> Result<CrtpPacket> {
         switch (r.command) {
           case LogControlCommand::create_block:
             return encode_log_create_block(r.block_id, r.entries);
           case LogControlCommand::append_block:
             return encode_log_append_block(r.block_id, r.entries);
           case LogControlCommand::delete_block:
             return encode_log_delete_block(r.block_id);
           case LogControlCommand::start_block:
             return encode_log_start_block(r.block_id, static_cast<std::uint8_t>(r.period_ms / 10));
           case LogControlCommand::start_block_v2:
             return encode_log_start_block_v2(r.block_id, r.period_ms);
           case LogControlCommand::stop_block:
             return encode_log_stop_block(r.block_id);
           case LogControlCommand::reset:
             return encode_log_reset();
           case LogControlCommand::create_block_v1:
           case LogControlCommand::append_block_v1:
             break;
         }
         return unexpected(std::string("v1 block commands have no encoder"));
       })});
  v.push_back(
      {"log control reply",
       {addr(Port::log, kLogControlChannel)},
       error_of(decode_log_control_reply),
       [](const CrtpPacket& p) {
         if (p.size() != 3) return Outcome::size;
         return lead(p) <= 8 ? Outcome::accept : Outcome::content;
       },
       round_trip(decode_log_control_reply, encode_log_control_reply, {.canonical = true})});
  v.push_back({"log data",
               {addr(Port::log, kLogDataChannel)},
               error_of(decode_log_data),
               [](const CrtpPacket& p) { return p.size() >= 4 ? Outcome::accept : Outcome::size; },
               round_trip(decode_log_data, encode_log_data, {.canonical = true})});
  // 13:1 requests [0, 1 or 2]; replies [0, version i32] and [1 or 2, text].
  v.push_back({"version request",
               {addr(Port::platform, kPlatformVersionChannel)},
               error_of(decode_version_request),
               [](const CrtpPacket& p) {
                 if (p.size() != 1) return Outcome::size;
                 return lead(p) <= 2 ? Outcome::accept : Outcome::content;
               },
               round_trip(decode_version_request, encode_version_request, {.canonical = true})});
  v.push_back({"protocol version reply",
               {addr(Port::platform, kPlatformVersionChannel)},
               error_of(decode_protocol_version_reply),
               [](const CrtpPacket& p) {
                 return by_lead(p, [](std::uint8_t c) -> std::optional<std::size_t> {
                   if (c == 0) return 5;
                   return std::nullopt;
                 });
               },
               round_trip(decode_protocol_version_reply, encode_protocol_version_reply,
                          {.canonical = true})});
  v.push_back({"version text reply",
               {addr(Port::platform, kPlatformVersionChannel)},
               error_of(decode_version_text_reply),
               [](const CrtpPacket& p) {
                 if (p.size() == 0) return Outcome::size;
                 return lead(p) == 1 || lead(p) == 2 ? Outcome::accept : Outcome::content;
               },
               round_trip(decode_version_text_reply, encode_version_text_reply)});
  v.push_back({"echo",
               {addr(Port::link, kLinkEchoChannel)},
               error_of(decode_echo),
               [](const CrtpPacket&) { return Outcome::accept; },
               round_trip(decode_echo,
                          [](const SmallBytes<kMaxPayload>& b) { return encode_echo(b.span()); },
                          {.canonical = true})});
  v.push_back({"source reply",
               {addr(Port::link, kLinkSourceChannel)},
               error_of(decode_source_reply),
               [](const CrtpPacket& p) { return exact_size(p, 30); },
               round_trip(decode_source_reply,
                          [](const std::string& s) { return encode_source_reply(s); })});
  // 4:0 [1] and [2, id]; replies [1, count] and [2, id] or [2, id, type, size, serial 8-12].
  const auto mem_lead = [](std::uint8_t cmd, std::size_t size) {
    return [cmd, size](const CrtpPacket& p) {
      return by_lead(p, [cmd, size](std::uint8_t c) -> std::optional<std::size_t> {
        if (c == cmd) return size;
        return std::nullopt;
      });
    };
  };
  v.push_back({"mem count request",
               {addr(Port::mem, kMemInfoChannel)},
               error_of(decode_mem_count_request),
               mem_lead(0x01, 1),
               {}});
  v.push_back({"mem count reply",
               {addr(Port::mem, kMemInfoChannel)},
               error_of(decode_mem_count_reply),
               mem_lead(0x01, 2),
               round_trip(decode_mem_count_reply, encode_mem_count_reply, {.canonical = true})});
  v.push_back({"mem info request",
               {addr(Port::mem, kMemInfoChannel)},
               error_of(decode_mem_info_request),
               mem_lead(0x02, 2),
               round_trip(decode_mem_info_request, encode_mem_info_request, {.canonical = true})});
  v.push_back({"mem info reply",
               {addr(Port::mem, kMemInfoChannel)},
               error_of(decode_mem_info_reply),
               [](const CrtpPacket& p) {
                 if (p.size() == 0) return Outcome::size;
                 if (lead(p) != 0x02) return Outcome::content;
                 return p.size() == 2 || (p.size() >= 15 && p.size() <= 19) ? Outcome::accept
                                                                            : Outcome::size;
               },
               round_trip(decode_mem_info_reply, encode_mem_info_reply, {.canonical = true})});
  // 4:1 [id, address, n] and [id, address, status, data when 0]; 4:2 [id, address, data]
  // and [id, address, status].
  v.push_back({"mem read request",
               {addr(Port::mem, kMemReadChannel)},
               error_of(decode_mem_read_request),
               [](const CrtpPacket& p) { return exact_size(p, 6); },
               // The firmware does not bound n; the encoder refuses what would overrun it.
               round_trip(decode_mem_read_request, encode_mem_read_request,
                          {.canonical = true, .refusals = {"expected 1 to 24"}})});
  v.push_back({"mem read reply",
               {addr(Port::mem, kMemReadChannel)},
               error_of(decode_mem_read_reply),
               [](const CrtpPacket& p) {
                 if (p.size() < 6) return Outcome::size;
                 return p.payload()[5] != 0 && p.size() > 6 ? Outcome::content : Outcome::accept;
               },
               round_trip(decode_mem_read_reply, encode_mem_read_reply, {.canonical = true})});
  v.push_back(
      {"mem write request",
       {addr(Port::mem, kMemWriteChannel)},
       error_of(decode_mem_write_request),
       [](const CrtpPacket& p) { return p.size() >= 6 ? Outcome::accept : Outcome::size; },
       round_trip(decode_mem_write_request, encode_mem_write_request, {.canonical = true})});
  v.push_back({"mem write reply",
               {addr(Port::mem, kMemWriteChannel)},
               error_of(decode_mem_write_reply),
               [](const CrtpPacket& p) { return exact_size(p, 6); },
               round_trip(decode_mem_write_reply, encode_mem_write_reply, {.canonical = true})});
  v.push_back({"console",
               {addr(Port::console, kConsoleChannel)},
               error_of(decode_console),
               [](const CrtpPacket&) { return Outcome::accept; },
               round_trip(decode_console, [](const std::string& s) { return encode_console(s); },
                          {.canonical = true})});
  return v;
}

bool is_home(const Probe& probe, const CrtpPacket& p) {
  for (const auto& [port, channel] : probe.homes) {
    if (p.port() == port && p.channel() == channel) return true;
  }
  return false;
}

// Per probe: what it accepted and rejected at home, for the counts.
struct Tally {
  int accepted = 0;
  int rejected = 0;
  int round_trips = 0;
};

// Runs one packet through a probe at one of its homes and checks everything that applies.
void check_at_home(const Probe& probe, const CrtpPacket& p, Tally& tally) {
  INFO(probe.name, " on ", hex(wire_of(p)));
  const std::optional<std::string> error = probe.decode(p);
  error ? ++tally.rejected : ++tally.accepted;
  if (probe.spec) {
    const Outcome want = probe.spec(p);
    INFO("expected: ", to_string(want), "; got: ", error.value_or("accepted"));
    switch (want) {
      case Outcome::accept:
        CHECK_FALSE(error.has_value());
        break;
      case Outcome::size:
        REQUIRE(error.has_value());
        CHECK(is_size_error(*error));
        break;
      case Outcome::content:
        REQUIRE(error.has_value());
        CHECK_FALSE(is_size_error(*error));
        CHECK_FALSE(is_address_error(*error));
        break;
    }
  }
  if (!error && probe.round_trip) {
    ++tally.round_trips;
    const auto broken = probe.round_trip(p);
    CHECK_MESSAGE(!broken.has_value(), broken.value_or(""));
  }
}

}  // namespace

TEST_CASE("fixed-length decoders reject one byte short and one byte long") {
  const std::vector<FixedRow> rows = {
      {"stop setpoint", encode_stop_setpoint(), accepts(decode_generic_setpoint)},
      {"position setpoint", encode_position_setpoint({}).value(), accepts(decode_generic_setpoint)},
      {"velocity setpoint", encode_velocity_world_setpoint({}, 12).value(),
       accepts(decode_generic_setpoint)},
      {"legacy velocity setpoint", encode_velocity_world_setpoint({}, 8).value(),
       accepts(decode_generic_setpoint)},
      {"hover setpoint", encode_hover_setpoint({}, 12).value(), accepts(decode_generic_setpoint)},
      {"full-state setpoint", encode_full_state_setpoint({}).value(),
       accepts(decode_generic_setpoint)},
      {"notify stop", encode_notify_setpoints_stop(), accepts(decode_meta_command)},
      {"hl takeoff", encode_hl_takeoff({0, 1.0f, 0.0f, false, 1.0f}).value(),
       accepts(decode_hl_command)},
      {"hl land", encode_hl_land({0, 0.0f, 0.0f, false, 1.0f}).value(), accepts(decode_hl_command)},
      {"hl stop", encode_hl_stop({}), accepts(decode_hl_command)},
      {"hl go_to", encode_hl_go_to({0, false, false, 0, 0, 0, 0, 1.0f}).value(),
       accepts(decode_hl_command)},
      {"hl start trajectory", encode_hl_start_trajectory({}).value(), accepts(decode_hl_command)},
      {"hl define trajectory", encode_hl_define_trajectory({}), accepts(decode_hl_command)},
      {"hl reply", encode_hl_reply({}), accepts(decode_hl_reply)},
      {"arm", encode_arm(true, 12), accepts(decode_supervisor_request)},
      {"arm legacy", encode_arm(true, 11), accepts(decode_supervisor_request)},
      {"e-stop", encode_emergency_stop(12), accepts(decode_supervisor_request)},
      {"e-stop legacy", encode_emergency_stop(11), accepts(decode_supervisor_request)},
      {"watchdog", encode_emergency_stop_watchdog(12), accepts(decode_supervisor_request)},
      {"info request", encode_supervisor_info_request(SupervisorInfo::is_armed),
       accepts(decode_supervisor_info_request)},
      {"arm reply", encode_arm_reply({}, 12), accepts(decode_arm_reply)},
      {"arm reply legacy", encode_arm_reply({}, 11), accepts(decode_arm_reply)},
      {"recovery reply", encode_crash_recovery_reply({}, 12), accepts(decode_crash_recovery_reply)},
      {"bitfield reply", encode_supervisor_info_reply({SupervisorInfo::state_bitfield, 3}),
       accepts(decode_supervisor_info_reply)},
      {"ext position", encode_ext_position({}).value(), accepts(decode_localization)},
      {"ext pose", encode_ext_pose({}).value(), accepts(decode_localization)},
      {"packed positions x4", encode_packed_positions(std::vector<PackedPosition>(4)).value(),
       accepts(decode_localization)},
      {"packed poses x2", encode_packed_poses(std::vector<PackedPose>(2)).value(),
       accepts(decode_localization)},
      {"param toc info request", encode_toc_info_request(TocKind::param),
       [](const CrtpPacket& p) { return decode_toc_request(TocKind::param, p).has_value(); }},
      {"log toc item request", encode_toc_item_request(TocKind::log, 3),
       [](const CrtpPacket& p) { return decode_toc_request(TocKind::log, p).has_value(); }},
      {"param toc info reply", encode_toc_info_reply(TocKind::param, {}),
       [](const CrtpPacket& p) { return decode_toc_info_reply(TocKind::param, p).has_value(); }},
      {"log toc info reply", encode_toc_info_reply(TocKind::log, {}),
       [](const CrtpPacket& p) { return decode_toc_info_reply(TocKind::log, p).has_value(); }},
      {"param read request", encode_param_read_request(1), accepts(decode_param_read_request)},
      {"log reset", encode_log_reset(), accepts(decode_log_control_request)},
      {"log start", encode_log_start_block(1, 10), accepts(decode_log_control_request)},
      {"log start v2", encode_log_start_block_v2(1, 10), accepts(decode_log_control_request)},
      {"log stop", encode_log_stop_block(1), accepts(decode_log_control_request)},
      {"log delete", encode_log_delete_block(1), accepts(decode_log_control_request)},
      {"log control reply", encode_log_control_reply({}), accepts(decode_log_control_reply)},
      {"version request", encode_version_request(VersionCommand::protocol_version),
       accepts(decode_version_request)},
      {"protocol version reply", encode_protocol_version_reply(12),
       accepts(decode_protocol_version_reply)},
      {"source reply", encode_source_reply("Bitcraze Crazyflie").value(),
       accepts(decode_source_reply)},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      CHECK(row.decoder(row.good));
      if (row.good.size() > 0) CHECK_FALSE(row.decoder(shorter(row.good)));
      if (row.good.size() < kMaxPayload) CHECK_FALSE(row.decoder(longer(row.good)));
      // The same payload on a neighbouring channel is never taken for this packet.
      const std::uint8_t other = static_cast<std::uint8_t>((row.good.channel() + 2) % 4);
      CHECK_FALSE(row.decoder(readdressed(row.good, row.good.port(), other)));
    }
  }
}

TEST_CASE("a decoder takes packets only on its own ports and channels") {
  // Garbage and protocol-like payloads on all 64 port/channel pairs: away from its home
  // every decoder rejects, with an address error; only the decoders of the packet's own
  // port accept anything (what a receiver dispatching by port relies on).
  const auto table = probes();
  Gen g(2024);
  int foreign_checked = 0;
  for (int i = 0; i < 160; ++i) {
    const Bytes payload = i % 2 == 0 ? garbage_payload(g) : structured_payload(g);
    for (std::uint8_t port = 0; port < 16; ++port) {
      for (std::uint8_t channel = 0; channel <= kMaxChannel; ++channel) {
        auto p = CrtpPacket::make(static_cast<Port>(port), channel, payload);
        REQUIRE(p.has_value());
        CHECK(run_all_decoders(*p) == run_decoders_for_port(*p));
        for (const auto& probe : table) {
          if (is_home(probe, *p)) continue;
          const auto error = probe.decode(*p);
          INFO(probe.name, " on ", hex(wire_of(*p)));
          REQUIRE(error.has_value());
          CHECK_MESSAGE(is_address_error(*error), *error);
          ++foreign_checked;
        }
      }
    }
  }
  CHECK(foreign_checked == 160 * (64 * static_cast<int>(table.size()) - [&] {
                             int homes = 0;
                             for (const auto& probe : table)
                               homes += static_cast<int>(probe.homes.size());
                             return homes;
                           }()));
}

TEST_CASE("at home, decoders accept exactly what their rule says and re-encode what they accept") {
  // Each decoder sees 3000 protocol-like payloads, and 40 mutants of a valid packet of every
  // kind, on each of its home addresses. Where it has
  // a simple documented rule (exact lengths, known codes), its verdict must be the rule's,
  // and a rejection must be of the rule's kind (a size or a field). Everything it accepts
  // must go back through its encoder (see RoundTripRules). Both verdicts must occur for each
  // decoder, so that no check here is vacuous.
  const auto table = probes();
  std::vector<Bytes> inputs;
  Gen g(7);
  for (int i = 0; i < 3000; ++i) inputs.push_back(structured_payload(g));
  for (const auto& good : good_packets()) {
    const Bytes base(good.payload().begin(), good.payload().end());
    for (int i = 0; i < 40; ++i) inputs.push_back(mutant(g, base));
  }
  std::vector<Tally> tallies(table.size());
  for (const auto& payload : inputs) {
    for (std::size_t k = 0; k < table.size(); ++k) {
      for (const auto& [port, channel] : table[k].homes) {
        check_at_home(table[k], CrtpPacket::make(port, channel, payload).value(), tallies[k]);
      }
    }
  }
  for (std::size_t k = 0; k < table.size(); ++k) {
    INFO(table[k].name, ": ", tallies[k].accepted, " accepted, ", tallies[k].rejected, " rejected");
    const int total = static_cast<int>(inputs.size() * table[k].homes.size());
    CHECK(tallies[k].accepted + tallies[k].rejected == total);
    CHECK(tallies[k].accepted > 0);
    if (table[k].round_trip) CHECK(tallies[k].round_trips == tallies[k].accepted);
    // Echo and console take any payload; every other decoder refuses some.
    if (table[k].name == "echo" || table[k].name == "console") {
      CHECK(tallies[k].accepted == total);
    } else {
      CHECK(tallies[k].rejected > 0);
    }
  }
}

TEST_CASE("all-zero and all-0xFF payloads of every length") {
  const auto table = probes();
  std::vector<Tally> tallies(table.size());
  for (std::size_t n = 0; n <= kMaxPayload; ++n) {
    for (std::uint8_t fill : {std::uint8_t{0x00}, std::uint8_t{0xFF}}) {
      const Bytes payload(n, fill);
      for (std::size_t k = 0; k < table.size(); ++k) {
        for (const auto& [port, channel] : table[k].homes) {
          check_at_home(table[k], CrtpPacket::make(port, channel, payload).value(), tallies[k]);
        }
      }
    }
    // 0xFF headers are the null packet (port 15 channel 3): decode_packet takes it (no
    // decoder listens there) and so does decode_empty_ack; nothing else does.
    const Bytes ff(n + 1, 0xFF);
    const std::size_t wire_bytes = n + 1;
    INFO(wire_bytes, " bytes");
    CHECK(run_raw_decoders(ff) == 2);
    CHECK(decode_empty_ack(ff).has_value());
    const Bytes zeros(n + 1, 0x00);
    // A zero header is console 0:0: decode_packet and the console take it, and with one
    // payload byte so does the int8 parameter value (type byte 0x00).
    CHECK(run_raw_decoders(zeros) == (n == 1 ? 3 : 2));
  }
  // The stop setpoint [0] and the notify-stop [0 0 0 0 0] are all zeros: exactly those two
  // lengths are accepted by the setpoint decoders.
  for (std::size_t k = 0; k < table.size(); ++k) {
    if (table[k].name == "generic setpoint" || table[k].name == "meta command") {
      CHECK(tallies[k].accepted == 1);
    }
  }
  // Oversized buffers (40 bytes, more than header + 30): every raw entry point rejects them
  // for their size.
  for (std::uint8_t fill : {std::uint8_t{0x00}, std::uint8_t{0xFF}}) {
    const Bytes big(40, fill);
    CHECK(run_raw_decoders(big) == 0);
    const auto packet = decode_packet(big);
    REQUIRE_FALSE(packet.has_value());
    CHECK(contains(packet.error(), "exceeds 31"));
    const auto safelink = decode_safelink_ack(big);
    REQUIRE_FALSE(safelink.has_value());
    CHECK(contains(safelink.error(), "expected 3"));
    const auto empty = decode_empty_ack(big);
    REQUIRE_FALSE(empty.has_value());
    CHECK(contains(empty.error(), "exceeds 31"));
  }
}

TEST_CASE("every committed fuzz seed is a packet some decoder accepts") {
  const std::filesystem::path dir =
      std::filesystem::path(FLOCKD_SOURCE_DIR) / "tests/fuzz/corpus/fuzz_crtp_decoders";
  REQUIRE(std::filesystem::is_directory(dir));
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    std::ifstream in(entry.path(), std::ios::binary);
    const std::vector<std::uint8_t> raw((std::istreambuf_iterator<char>(in)),
                                        std::istreambuf_iterator<char>());
    INFO(entry.path().filename().string());
    auto p = decode_packet(raw);
    REQUIRE(p.has_value());
    // The null packet, safelink probe and empty ack are link-level: decoded as raw bytes.
    CHECK(run_decoders_for_port(*p) + (decode_safelink_ack(raw).has_value() ? 1 : 0) +
              (decode_empty_ack(raw).has_value() ? 1 : 0) >
          0);
    ++files;
  }
  CHECK(files >= 10);
}
