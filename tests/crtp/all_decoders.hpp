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
#include "crtp/packet.hpp"
#include "crtp/param_log_codec.hpp"
#include "crtp/platform_codec.hpp"
#include "crtp/quaternion.hpp"
#include "crtp/setpoint_codec.hpp"
#include "crtp/supervisor_codec.hpp"

namespace flockd::crtp::test {

// Runs every packet decoder on p; returns how many accepted it.
inline int run_all_decoders(const CrtpPacket& p) {
  int ok = 0;
  auto count = [&ok](const auto& r) { ok += r.has_value() ? 1 : 0; };
  count(decode_generic_setpoint(p));
  count(decode_meta_command(p));
  count(decode_hl_command(p));
  count(decode_hl_reply(p));
  count(decode_supervisor_request(p));
  count(decode_supervisor_info_request(p));
  count(decode_arm_reply(p));
  count(decode_crash_recovery_reply(p));
  count(decode_supervisor_info_reply(p));
  count(decode_localization(p));
  for (TocKind kind : {TocKind::param, TocKind::log}) {
    count(decode_toc_request(kind, p));
    count(decode_toc_info_reply(kind, p));
    count(decode_toc_item_reply(kind, p));
  }
  count(decode_param_read_request(p));
  count(decode_param_read_reply(p));
  count(decode_param_write(p));
  count(decode_param_set_by_name(p));
  count(decode_param_set_by_name_reply(p));
  count(decode_param_value_updated(p));
  count(decode_log_control_request(p));
  count(decode_log_control_reply(p));
  if (auto d = decode_log_data(p)) {
    ++ok;
    // Unpack the values with a few type layouts.
    for (LogType t : {LogType::uint8, LogType::int16, LogType::float32, LogType::fp16}) {
      const std::size_t n = d->values.size() / log_type_size(t);
      const std::vector<LogType> types(n, t);
      count(unpack_log_values(d->values.span(), types));
    }
  }
  count(decode_version_request(p));
  count(decode_protocol_version_reply(p));
  count(decode_version_text_reply(p));
  count(decode_echo(p));
  count(decode_source_reply(p));
  count(decode_console(p));
  return ok;
}

// Raw-byte entry points: the radio payload as received, plus the helpers that take bytes.
inline int run_raw_decoders(std::span<const std::uint8_t> bytes) {
  int ok = 0;
  if (auto p = decode_packet(bytes)) ok += 1 + run_all_decoders(*p);
  ok += decode_safelink_ack(bytes).has_value() ? 1 : 0;
  ok += decode_empty_ack(bytes).has_value() ? 1 : 0;
  if (bytes.size() >= 4) {
    const std::uint32_t comp = static_cast<std::uint32_t>(bytes[0]) |
                               (static_cast<std::uint32_t>(bytes[1]) << 8) |
                               (static_cast<std::uint32_t>(bytes[2]) << 16) |
                               (static_cast<std::uint32_t>(bytes[3]) << 24);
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
