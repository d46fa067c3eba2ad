#pragma once
// A listening address as a config spells it: "address:port" with a numeric IPv4 address,
// or "[IPv6]:port". Pure (no sockets, no resolver), so the config refuses a bad one at load
// time with the same parser the pose sources and the live view open it with.

#include <arpa/inet.h>

#include <charconv>
#include <cstdint>
#include <string>
#include <string_view>

#include "base/result.hpp"

namespace flockd {

struct ListenAddress {
  std::string address;  // numeric, without brackets
  std::uint16_t port = 0;
  bool v6 = false;
  bool multicast = false;  // 224.0.0.0/4 or ff00::/8: joined, not bound
};

inline Result<ListenAddress> parse_listen(std::string_view text) {
  const std::string quoted = "\"" + std::string(text) + "\"";
  std::string_view host, port;
  if (!text.empty() && text.front() == '[') {
    const auto close = text.find(']');
    if (close == std::string_view::npos || close + 1 >= text.size() || text[close + 1] != ':') {
      return unexpected(quoted + ": expected [address]:port");
    }
    host = text.substr(1, close - 1);
    port = text.substr(close + 2);
  } else {
    const auto colon = text.rfind(':');
    if (colon == std::string_view::npos) return unexpected(quoted + ": expected address:port");
    host = text.substr(0, colon);
    port = text.substr(colon + 1);
  }
  unsigned value = 0;
  const auto [end, ec] = std::from_chars(port.data(), port.data() + port.size(), value);
  if (port.empty() || ec != std::errc{} || end != port.data() + port.size() || value > 65535) {
    return unexpected(quoted + ": port must be 0..65535");
  }
  ListenAddress a;
  a.address = std::string(host);
  a.port = static_cast<std::uint16_t>(value);
  unsigned char bytes[16];
  if (inet_pton(AF_INET, a.address.c_str(), bytes) == 1) {
    a.multicast = (bytes[0] & 0xF0) == 0xE0;
  } else if (inet_pton(AF_INET6, a.address.c_str(), bytes) == 1) {
    a.v6 = true;
    a.multicast = bytes[0] == 0xFF;
  } else {
    return unexpected(quoted + ": \"" + a.address + "\" is not a numeric address");
  }
  return a;
}

// 127.0.0.0/8 and ::1: addresses no other machine can reach.
inline bool is_loopback(const ListenAddress& a) {
  unsigned char bytes[16];
  if (!a.v6) return inet_pton(AF_INET, a.address.c_str(), bytes) == 1 && bytes[0] == 127;
  static constexpr unsigned char kV6Loopback[16] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1};
  return inet_pton(AF_INET6, a.address.c_str(), bytes) == 1 &&
         std::char_traits<char>::compare(reinterpret_cast<const char*>(bytes),
                                         reinterpret_cast<const char*>(kV6Loopback), 16) == 0;
}

}  // namespace flockd
