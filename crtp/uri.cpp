#include "crtp/uri.hpp"

#include <array>
#include <charconv>
#include <cstddef>

namespace flockd::crtp {
namespace {

constexpr std::string_view kScheme = "radio://";
constexpr std::string_view kUdpScheme = "udp://";
constexpr std::size_t kMaxUriLength = 256;  // bounds the work and the error text
constexpr std::size_t kMinSerialLength = 6;
constexpr std::size_t kMaxSerialLength = 32;
constexpr std::size_t kMaxAddressDigits = 10;

bool is_digit(char c) {
  return c >= '0' && c <= '9';
}
bool is_hex(char c) {
  return is_digit(c) || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F');
}
char to_upper(char c) {
  return (c >= 'a' && c <= 'z') ? static_cast<char>(c - 'a' + 'A') : c;
}

bool all_of(std::string_view s, bool (*pred)(char)) {
  for (char c : s) {
    if (!pred(c)) return false;
  }
  return true;
}

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (to_upper(a[i]) != to_upper(b[i])) return false;
  }
  return true;
}

std::string quoted(std::string_view s) {
  return "'" + std::string(s) + "'";
}

// Decimal digits only (no sign, no spaces). nullopt if not a number or too big to matter.
std::optional<std::uint64_t> parse_decimal(std::string_view s) {
  if (s.empty() || s.size() > 18 || !all_of(s, is_digit)) return std::nullopt;
  std::uint64_t v = 0;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || ptr != s.data() + s.size()) return std::nullopt;
  return v;
}

Result<std::variant<int, std::string>> parse_dongle(std::string_view s) {
  if (s.empty()) return unexpected(std::string("dongle is empty"));
  if (all_of(s, is_digit)) {
    auto v = parse_decimal(s);
    if (!v || *v > static_cast<std::uint64_t>(kMaxDongleIndex)) {
      return unexpected("dongle index " + std::string(s) + " out of range 0.." +
                        std::to_string(kMaxDongleIndex));
    }
    return std::variant<int, std::string>(static_cast<int>(*v));
  }
  if (!all_of(s, is_hex) || s.size() < kMinSerialLength || s.size() > kMaxSerialLength) {
    return unexpected("dongle " + quoted(s) +
                      " is neither a decimal index nor a serial of 6..32 hex digits");
  }
  std::string serial;
  serial.reserve(s.size());
  for (char c : s) serial.push_back(to_upper(c));
  return std::variant<int, std::string>(std::move(serial));
}

Result<int> parse_channel(std::string_view s) {
  if (s.empty()) return unexpected(std::string("channel is empty"));
  if (!all_of(s, is_digit)) return unexpected("channel " + quoted(s) + " is not a decimal number");
  auto v = parse_decimal(s);
  if (!v || *v > static_cast<std::uint64_t>(kMaxRadioChannel)) {
    return unexpected("channel " + std::string(s) + " out of range 0.." +
                      std::to_string(kMaxRadioChannel));
  }
  return static_cast<int>(*v);
}

Result<DataRate> parse_rate(std::string_view s) {
  if (s.empty()) return unexpected(std::string("data rate is empty"));
  if (iequals(s, "250K")) return DataRate::rate_250k;
  if (iequals(s, "1M")) return DataRate::rate_1m;
  if (iequals(s, "2M")) return DataRate::rate_2m;
  return unexpected("data rate " + quoted(s) + " unknown (expected 250K, 1M or 2M)");
}

Result<std::uint64_t> parse_address(std::string_view s) {
  if (s.empty()) return unexpected(std::string("address is empty"));
  if (!all_of(s, is_hex)) return unexpected("address " + quoted(s) + " is not hexadecimal");
  if (s.size() > kMaxAddressDigits) {
    return unexpected("address " + quoted(s) + " has " + std::to_string(s.size()) +
                      " hex digits, at most 10 (40 bits)");
  }
  std::uint64_t v = 0;
  std::from_chars(s.data(), s.data() + s.size(), v, 16);  // cannot fail: <= 10 hex digits
  return v;
}

Status parse_options(std::string_view query, RadioUri& out) {
  if (query.empty()) return unexpected(std::string("empty option list after '?'"));
  std::array<bool, 3> seen{};
  while (true) {
    const std::size_t amp = query.find('&');
    const std::string_view item = query.substr(0, amp);
    if (item.empty()) return unexpected(std::string("empty option in query"));
    const std::size_t eq = item.find('=');
    if (eq == std::string_view::npos) {
      return unexpected("option " + quoted(item) + " has no value (expected <name>=0|1)");
    }
    const std::string_view key = item.substr(0, eq);
    const std::string_view value = item.substr(eq + 1);
    std::size_t index = 0;
    bool* field = nullptr;
    if (key == "safelink") {
      index = 0;
      field = &out.safelink;
    } else if (key == "autoping") {
      index = 1;
      field = &out.autoping;
    } else if (key == "ackfilter") {
      index = 2;
      field = &out.ack_filter;
    } else {
      return unexpected("option " + quoted(key) +
                        " unknown (expected safelink, autoping or ackfilter)");
    }
    if (seen[index]) return unexpected("option " + quoted(key) + " given twice");
    seen[index] = true;
    if (value == "0") {
      *field = false;
    } else if (value == "1") {
      *field = true;
    } else {
      return unexpected("option " + std::string(key) + "=" + std::string(value) +
                        ": value must be 0 or 1");
    }
    if (amp == std::string_view::npos) break;
    query.remove_prefix(amp + 1);
  }
  return {};
}

// udp://A.B.C.D:PORT
Result<RadioUri> parse_udp(std::string_view rest) {
  const std::size_t colon = rest.rfind(':');
  if (colon == std::string_view::npos) {
    return unexpected(std::string("expected udp://<IPv4 address>:<port>"));
  }
  const std::string_view host = rest.substr(0, colon);
  const std::string_view port = rest.substr(colon + 1);
  const auto not_ipv4 = [&] {
    return unexpected("host " + quoted(host) + " is not an IPv4 address");
  };
  int octets = 0;
  std::string_view h = host;
  while (true) {
    const std::size_t dot = h.find('.');
    const std::string_view octet = h.substr(0, dot);
    if (octet.empty() || octet.size() > 3 || !all_of(octet, is_digit)) return not_ipv4();
    int v = 0;
    std::from_chars(octet.data(), octet.data() + octet.size(), v);
    if (v > 255) return not_ipv4();
    ++octets;
    if (dot == std::string_view::npos) break;
    h.remove_prefix(dot + 1);
  }
  if (octets != 4) return not_ipv4();
  int p = 0;
  if (port.empty() || port.size() > 5 || !all_of(port, is_digit) ||
      (std::from_chars(port.data(), port.data() + port.size(), p), p < 1 || p > 65535)) {
    return unexpected("port " + quoted(port) + " is not a number in 1..65535");
  }
  RadioUri u;
  u.dongle = std::string(kUdpDongleSerial);
  u.channel = 0;
  u.address = udp_link_address(static_cast<std::uint16_t>(p));
  u.safelink = false;
  u.udp = UdpEndpoint{std::string(host), static_cast<std::uint16_t>(p)};
  return u;
}

Result<RadioUri> parse_parts(std::string_view uri) {
  if (uri.size() > kMaxUriLength) {
    return unexpected("longer than " + std::to_string(kMaxUriLength) + " characters");
  }
  if (uri.size() >= kUdpScheme.size() && iequals(uri.substr(0, kUdpScheme.size()), kUdpScheme)) {
    return parse_udp(uri.substr(kUdpScheme.size()));
  }
  if (uri.size() < kScheme.size() || !iequals(uri.substr(0, kScheme.size()), kScheme)) {
    const std::size_t sep = uri.find("://");
    if (sep != std::string_view::npos) {
      return unexpected("scheme " + quoted(uri.substr(0, sep)) +
                        " not supported (expected radio or udp)");
    }
    return unexpected(std::string("does not start with radio://"));
  }
  std::string_view rest = uri.substr(kScheme.size());
  std::string_view query;
  bool has_query = false;
  if (const std::size_t q = rest.find('?'); q != std::string_view::npos) {
    query = rest.substr(q + 1);
    rest = rest.substr(0, q);
    has_query = true;
  }

  std::array<std::string_view, 4> parts{};
  std::size_t count = 0;
  while (true) {
    const std::size_t slash = rest.find('/');
    if (count == parts.size()) {
      return unexpected(std::string(
          "too many path parts (expected radio://<dongle>/<channel>/<rate>/<address>)"));
    }
    parts[count++] = rest.substr(0, slash);
    if (slash == std::string_view::npos) break;
    rest.remove_prefix(slash + 1);
  }

  RadioUri out;
  auto dongle = parse_dongle(parts[0]);
  if (!dongle) return unexpected(dongle.error());
  out.dongle = std::move(dongle).value();
  if (count >= 2) {
    auto channel = parse_channel(parts[1]);
    if (!channel) return unexpected(channel.error());
    out.channel = *channel;
  }
  if (count >= 3) {
    auto rate = parse_rate(parts[2]);
    if (!rate) return unexpected(rate.error());
    out.rate = *rate;
  }
  if (count >= 4) {
    auto address = parse_address(parts[3]);
    if (!address) return unexpected(address.error());
    out.address = *address;
  }
  if (has_query) {
    if (auto st = parse_options(query, out); !st) return unexpected(st.error());
  }
  return out;
}

}  // namespace

std::string_view to_string(DataRate r) {
  switch (r) {
    case DataRate::rate_250k:
      return "250K";
    case DataRate::rate_1m:
      return "1M";
    case DataRate::rate_2m:
      return "2M";
  }
  return "?";
}

std::string address_text(std::uint64_t address) {
  // Most significant first: the order the dongle is given the bytes.
  constexpr std::string_view kHex = "0123456789ABCDEF";
  std::string s;
  for (int shift = 36; shift >= 0; shift -= 4) s += kHex[(address >> shift) & 0xF];
  return s;
}

std::string RadioUri::to_string() const {
  if (udp) return std::string(kUdpScheme) + udp->host + ":" + std::to_string(udp->port);
  std::string s(kScheme);
  if (const int* index = std::get_if<int>(&dongle)) {
    s += std::to_string(*index);
  } else {
    s += std::get<std::string>(dongle);
  }
  s += '/';
  s += std::to_string(channel);
  s += '/';
  s += crtp::to_string(rate);
  s += '/';
  s += address_text(address);
  std::string opts;
  auto add = [&opts](std::string_view name, bool value, bool def) {
    if (value == def) return;
    opts += opts.empty() ? '?' : '&';
    opts += name;
    opts += value ? "=1" : "=0";
  };
  add("safelink", safelink, true);
  add("autoping", autoping, true);
  add("ackfilter", ack_filter, true);
  return s + opts;
}

Result<RadioUri> parse_uri(std::string_view uri) {
  auto r = parse_parts(uri);
  if (!r) {
    // Quote at most the first 64 characters so a garbage line does not flood the log.
    std::string shown(uri.substr(0, 64));
    if (uri.size() > 64) shown += "...";
    return unexpected("invalid URI \"" + shown + "\": " + r.error());
  }
  return r;
}

}  // namespace flockd::crtp
