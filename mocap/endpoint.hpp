#pragma once
// Where a pose source listens, as a config spells it: "address:port" with a numeric IPv4
// address, or "[IPv6]:port". Pure (no sockets), so the config can refuse a bad one at load
// time with the same parser the source opens it with.

#include <cstdint>
#include <string>
#include <string_view>

#include "base/result.hpp"

namespace flockd::mocap {

struct ListenAddress {
  std::string address;  // numeric, without brackets
  std::uint16_t port = 0;
  bool v6 = false;
  bool multicast = false;  // 224.0.0.0/4 or ff00::/8: joined, not bound
};

Result<ListenAddress> parse_listen(std::string_view text);

}  // namespace flockd::mocap
