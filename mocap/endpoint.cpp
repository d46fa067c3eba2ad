#include "mocap/endpoint.hpp"

#include <arpa/inet.h>

#include <charconv>

namespace flockd::mocap {

Result<ListenAddress> parse_listen(std::string_view text) {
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

}  // namespace flockd::mocap
