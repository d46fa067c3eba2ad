#pragma once
// Every CRTP decoder behind one call, shared by the robustness test and the libFuzzer
// harness (tests/fuzz/fuzz_crtp_decoders.cpp). Header-only so both can include it.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "crtp/high_level_codec.hpp"
#include "crtp/localization_codec.hpp"
#include "crtp/mem_codec.hpp"
#include "crtp/packet.hpp"
#include "crtp/param_log_codec.hpp"
#include "crtp/platform_codec.hpp"
#include "crtp/quaternion.hpp"
#include "crtp/setpoint_codec.hpp"
#include "crtp/supervisor_codec.hpp"

namespace flockd::crtp::test {

namespace detail {

template <class R>
int accepted(const R& r) {
  return r.has_value() ? 1 : 0;
}

inline int run_log_data(const CrtpPacket& p) {
  auto d = decode_log_data(p);
  if (!d) return 0;
  int ok = 1;
  // Unpack the values with a few type layouts.
  for (LogType t : {LogType::uint8, LogType::int16, LogType::float32, LogType::fp16}) {
    const std::vector<LogType> types(d->values.size() / log_type_size(t), t);
    ok += accepted(unpack_log_values(d->values.span(), types));
  }
  return ok;
}

}  // namespace detail

// The decoders that listen on p's port (what a receiver would dispatch to).
inline int run_decoders_for_port(const CrtpPacket& p) {
  using detail::accepted;
  switch (p.port()) {
    case Port::setpoint_generic:
      return accepted(decode_generic_setpoint(p)) + accepted(decode_meta_command(p));
    case Port::setpoint_hl:
      return accepted(decode_hl_command(p)) + accepted(decode_hl_reply(p));
    case Port::supervisor:
      return accepted(decode_supervisor_request(p)) + accepted(decode_supervisor_info_request(p)) +
             accepted(decode_arm_reply(p)) + accepted(decode_crash_recovery_reply(p)) +
             accepted(decode_supervisor_info_reply(p));
    case Port::localization:
      return accepted(decode_localization(p)) + accepted(decode_supervisor_request(p));
    case Port::param:
      return accepted(decode_toc_request(TocKind::param, p)) +
             accepted(decode_toc_info_reply(TocKind::param, p)) +
             accepted(decode_toc_item_reply(TocKind::param, p)) +
             accepted(decode_param_read_request(p)) + accepted(decode_param_read_reply(p)) +
             accepted(decode_param_write(p)) + accepted(decode_param_set_by_name(p)) +
             accepted(decode_param_set_by_name_reply(p)) + accepted(decode_param_value_updated(p));
    case Port::log:
      return accepted(decode_toc_request(TocKind::log, p)) +
             accepted(decode_toc_info_reply(TocKind::log, p)) +
             accepted(decode_toc_item_reply(TocKind::log, p)) +
             accepted(decode_log_control_request(p)) + accepted(decode_log_control_reply(p)) +
             detail::run_log_data(p);
    case Port::platform:
      return accepted(decode_version_request(p)) + accepted(decode_protocol_version_reply(p)) +
             accepted(decode_version_text_reply(p)) + accepted(decode_supervisor_request(p)) +
             accepted(decode_arm_reply(p)) + accepted(decode_crash_recovery_reply(p));
    case Port::link:
      return accepted(decode_echo(p)) + accepted(decode_source_reply(p));
    case Port::console:
      return accepted(decode_console(p));
    case Port::mem:
      return accepted(decode_mem_count_request(p)) + accepted(decode_mem_count_reply(p)) +
             accepted(decode_mem_info_request(p)) + accepted(decode_mem_info_reply(p)) +
             accepted(decode_mem_read_request(p)) + accepted(decode_mem_read_reply(p)) +
             accepted(decode_mem_write_request(p)) + accepted(decode_mem_write_reply(p));
    case Port::setpoint_rpyt:
      return 0;
  }
  return 0;  // unassigned ports
}

// Every packet decoder on p regardless of its port: the foreign ones must reject it.
inline int run_all_decoders(const CrtpPacket& p) {
  using detail::accepted;
  int ok = 0;
  ok += accepted(decode_generic_setpoint(p)) + accepted(decode_meta_command(p));
  ok += accepted(decode_hl_command(p)) + accepted(decode_hl_reply(p));
  ok += accepted(decode_supervisor_request(p)) + accepted(decode_supervisor_info_request(p));
  ok += accepted(decode_arm_reply(p)) + accepted(decode_crash_recovery_reply(p));
  ok += accepted(decode_supervisor_info_reply(p)) + accepted(decode_localization(p));
  for (TocKind kind : {TocKind::param, TocKind::log}) {
    ok += accepted(decode_toc_request(kind, p)) + accepted(decode_toc_info_reply(kind, p)) +
          accepted(decode_toc_item_reply(kind, p));
  }
  ok += accepted(decode_param_read_request(p)) + accepted(decode_param_read_reply(p));
  ok += accepted(decode_param_write(p)) + accepted(decode_param_set_by_name(p));
  ok += accepted(decode_param_set_by_name_reply(p)) + accepted(decode_param_value_updated(p));
  ok += accepted(decode_log_control_request(p)) + accepted(decode_log_control_reply(p));
  ok += detail::run_log_data(p);
  ok += accepted(decode_version_request(p)) + accepted(decode_protocol_version_reply(p));
  ok += accepted(decode_version_text_reply(p)) + accepted(decode_echo(p));
  ok += accepted(decode_source_reply(p)) + accepted(decode_console(p));
  ok += accepted(decode_mem_count_request(p)) + accepted(decode_mem_count_reply(p));
  ok += accepted(decode_mem_info_request(p)) + accepted(decode_mem_info_reply(p));
  ok += accepted(decode_mem_read_request(p)) + accepted(decode_mem_read_reply(p));
  ok += accepted(decode_mem_write_request(p)) + accepted(decode_mem_write_reply(p));
  return ok;
}

// Raw-byte entry points: the radio payload as received, plus the helpers that take bytes.
inline int run_raw_decoders(std::span<const std::uint8_t> bytes) {
  int ok = 0;
  if (auto p = decode_packet(bytes)) ok += 1 + run_decoders_for_port(*p);
  ok += decode_safelink_ack(bytes).has_value() ? 1 : 0;
  ok += decode_empty_ack(bytes).has_value() ? 1 : 0;
  if (bytes.size() >= 4) {
    const std::uint32_t comp =
        static_cast<std::uint32_t>(bytes[0]) | (static_cast<std::uint32_t>(bytes[1]) << 8) |
        (static_cast<std::uint32_t>(bytes[2]) << 16) | (static_cast<std::uint32_t>(bytes[3]) << 24);
    const Quaternion q = quat_decompress(comp);
    (void)quat_compress(q);
  }
  if (bytes.size() >= 2) {
    (void)half_to_float(static_cast<std::uint16_t>(bytes[0] | (bytes[1] << 8)));
    if (auto info = param_type_info(bytes[0])) {
      ok += decode_param_value(info->type, bytes.subspan(1)).has_value() ? 1 : 0;
    }
    ok += log_type_from_toc(bytes[0]).has_value() ? 1 : 0;
  }
  return ok;
}

// The payload on every port/channel pair, so each decoder sees it (not only the pair the
// header byte happens to name).
inline int run_payload_everywhere(std::span<const std::uint8_t> payload) {
  int ok = 0;
  const auto body = payload.first(std::min(payload.size(), kMaxPayload));
  for (std::uint8_t port = 0; port < 16; ++port) {
    for (std::uint8_t channel = 0; channel <= kMaxChannel; ++channel) {
      auto p = CrtpPacket::make(static_cast<Port>(port), channel, body);
      if (p) ok += run_all_decoders(*p);
    }
  }
  return ok;
}

}  // namespace flockd::crtp::test
