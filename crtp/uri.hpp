#pragma once
// Crazyflie link URIs: radio://<dongle index|serial>/<channel>/<250K|1M|2M>/<address>[?opts]
//
// Grammar accepted by parse_uri (everything after the dongle is optional, right to left):
//   radio://<dongle>[/<channel>[/<rate>[/<address>]]][?<opt>=0|1[&<opt>=0|1]...]
//   dongle   decimal index 0..255, or a dongle USB serial: at least 6 hex digits (at most 32),
//            not all decimal (an all-decimal string is always read as an index). The serial is
//            stored upper-case, as cflib prints it.
//   channel  decimal 0..125 (default 80, the Crazyflie firmware default)
//   rate     250K, 1M or 2M, case-insensitive (default 2M)
//   address  1..10 hex digits, case-insensitive (default E7E7E7E7E7)
//   opt      safelink, autoping, ackfilter; each at most once; all default to 1
// The scheme is case-insensitive; no whitespace is trimmed.
//
// Or a Crazyflie over UDP, as CrazySim serves them and cflib names them:
//   udp://<IPv4 address>:<port>      e.g. udp://127.0.0.1:19850
// on the virtual dongle "UDP" (crtp/udp_radio.hpp) at address udp_link_address(port), no
// safelink (there is no radio chip to keep it).

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>

#include "base/result.hpp"

namespace flockd::crtp {

enum class DataRate { rate_250k, rate_1m, rate_2m };
std::string_view to_string(DataRate r);  // "250K", "1M", "2M"

inline constexpr int kDefaultChannel = 80;    // Crazyflie firmware default (config.h)
inline constexpr int kMaxRadioChannel = 125;  // nRF51 / Crazyradio PA (kMaxChannel: CRTP)
inline constexpr int kMaxDongleIndex = 255;
inline constexpr std::uint64_t kDefaultAddress = 0xE7E7E7E7E7;
// The fixed second address every Crazyflie listens on; never acked.
inline constexpr std::uint64_t kBroadcastAddress = 0xFFE7E7E7E7;

struct UdpEndpoint {
  std::string host;  // IPv4 address, dotted
  std::uint16_t port = 0;
  bool operator==(const UdpEndpoint&) const = default;
};

// The radio address a udp://HOST:PORT link has on the virtual dongle: E7E7E7 and the port;
// two drones on one port are one link (and refused as such).
inline constexpr std::uint64_t kUdpAddressBase = 0xE7E7E70000ull;
inline std::uint64_t udp_link_address(std::uint16_t port) {
  return kUdpAddressBase | port;
}
// The virtual dongle's serial, the dongle of every udp:// URI.
inline constexpr std::string_view kUdpDongleSerial = "UDP";

struct RadioUri {
  std::variant<int, std::string> dongle = 0;  // index, or serial
  int channel = 80;                           // 0..125
  DataRate rate = DataRate::rate_2m;
  std::uint64_t address = 0xE7E7E7E7E7;  // 40 bits
  bool safelink = true;
  bool autoping = true;
  bool ack_filter = true;
  std::optional<UdpEndpoint> udp;  // set for udp:// URIs

  std::string to_string() const;  // canonical form, parses back to the same value
  bool operator==(const RadioUri&) const = default;
};

// Error text says which part is wrong and why.
Result<RadioUri> parse_uri(std::string_view uri);

// Ten upper-case hex digits, most significant first, as a URI writes an address
// (E7E7E7E701).
std::string address_text(std::uint64_t address);

}  // namespace flockd::crtp
