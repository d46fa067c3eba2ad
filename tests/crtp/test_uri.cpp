#include <doctest/doctest.h>

#include <string>
#include <string_view>
#include <vector>

#include "crtp/uri.hpp"

namespace {

using flockd::crtp::DataRate;
using flockd::crtp::parse_uri;
using flockd::crtp::RadioUri;

struct GoodRow {
  std::string_view legend;
  std::string_view uri;
  RadioUri expected;
  std::string_view canonical;
};

RadioUri make(std::variant<int, std::string> dongle, int channel, DataRate rate,
              std::uint64_t address, bool safelink = true, bool autoping = true,
              bool ack_filter = true) {
  RadioUri u;
  u.dongle = std::move(dongle);
  u.channel = channel;
  u.rate = rate;
  u.address = address;
  u.safelink = safelink;
  u.autoping = autoping;
  u.ack_filter = ack_filter;
  return u;
}

}  // namespace

TEST_CASE("parse_uri accepts good URIs") {
  const std::vector<GoodRow> rows = {
      {"full form", "radio://0/80/2M/E7E7E7E7E7", make(0, 80, DataRate::rate_2m, 0xE7E7E7E7E7),
       "radio://0/80/2M/E7E7E7E7E7"},
      {"dongle only: all defaults", "radio://0", make(0, 80, DataRate::rate_2m, 0xE7E7E7E7E7),
       "radio://0/80/2M/E7E7E7E7E7"},
      {"no rate, no address", "radio://1/42", make(1, 42, DataRate::rate_2m, 0xE7E7E7E7E7),
       "radio://1/42/2M/E7E7E7E7E7"},
      {"no address", "radio://2/100/1M", make(2, 100, DataRate::rate_1m, 0xE7E7E7E7E7),
       "radio://2/100/1M/E7E7E7E7E7"},
      {"250K, short lower-case address is left-padded", "radio://0/0/250k/a",
       make(0, 0, DataRate::rate_250k, 0xA), "radio://0/0/250K/000000000A"},
      {"channel 125 is the top", "radio://0/125/2M/E7E7E7E70A",
       make(0, 125, DataRate::rate_2m, 0xE7E7E7E70A), "radio://0/125/2M/E7E7E7E70A"},
      {"leading zeros in channel", "radio://0/007/2M/1", make(0, 7, DataRate::rate_2m, 0x1),
       "radio://0/7/2M/0000000001"},
      {"mixed-case address", "radio://0/80/2M/e7E7e7E7e7",
       make(0, 80, DataRate::rate_2m, 0xE7E7E7E7E7), "radio://0/80/2M/E7E7E7E7E7"},
      {"upper-case scheme", "RADIO://3/80/2M", make(3, 80, DataRate::rate_2m, 0xE7E7E7E7E7),
       "radio://3/80/2M/E7E7E7E7E7"},
      {"dongle index 255", "radio://255", make(255, 80, DataRate::rate_2m, 0xE7E7E7E7E7),
       "radio://255/80/2M/E7E7E7E7E7"},
      {"serial, lower-case, is stored upper-case", "radio://e1f2a3b4c5/80/2M/E7E7E7E7E7",
       make(std::string("E1F2A3B4C5"), 80, DataRate::rate_2m, 0xE7E7E7E7E7),
       "radio://E1F2A3B4C5/80/2M/E7E7E7E7E7"},
      {"serial with six characters", "radio://00000A/10",
       make(std::string("00000A"), 10, DataRate::rate_2m, 0xE7E7E7E7E7),
       "radio://00000A/10/2M/E7E7E7E7E7"},
      {"broadcast address", "radio://0/80/2M/FFE7E7E7E7",
       make(0, 80, DataRate::rate_2m, 0xFFE7E7E7E7), "radio://0/80/2M/FFE7E7E7E7"},
      {"all options off", "radio://0/80/2M/E7E7E7E7E7?safelink=0&autoping=0&ackfilter=0",
       make(0, 80, DataRate::rate_2m, 0xE7E7E7E7E7, false, false, false),
       "radio://0/80/2M/E7E7E7E7E7?safelink=0&autoping=0&ackfilter=0"},
      {"options in any order, default values dropped from canonical",
       "radio://0/80/2M/E7E7E7E7E7?ackfilter=0&safelink=1",
       make(0, 80, DataRate::rate_2m, 0xE7E7E7E7E7, true, true, false),
       "radio://0/80/2M/E7E7E7E7E7?ackfilter=0"},
      {"options after a short path", "radio://0?autoping=0",
       make(0, 80, DataRate::rate_2m, 0xE7E7E7E7E7, true, false, true),
       "radio://0/80/2M/E7E7E7E7E7?autoping=0"},
  };
  for (const auto& row : rows) {
    SUBCASE(std::string(row.legend).c_str()) {
      auto r = parse_uri(row.uri);
      REQUIRE_MESSAGE(r.has_value(), r.error());
      CHECK(*r == row.expected);
      CHECK(r->to_string() == row.canonical);
      // The canonical form parses back to the same value.
      auto again = parse_uri(r->to_string());
      REQUIRE(again.has_value());
      CHECK(*again == row.expected);
    }
  }
}

TEST_CASE("parse_uri rejects bad URIs with a message naming the part") {
  struct BadRow {
    std::string_view legend;
    std::string_view uri;
    std::string_view message_part;
  };
  const std::vector<BadRow> rows = {
      {"empty", "", "does not start with radio://"},
      {"other scheme", "usb://0", "scheme 'usb' not supported"},
      {"no scheme", "0/80/2M", "does not start with radio://"},
      {"empty dongle", "radio://", "dongle is empty"},
      {"empty dongle with path", "radio:///80", "dongle is empty"},
      {"dongle index too big", "radio://256", "dongle index 256 out of range 0..255"},
      {"huge all-digit dongle", "radio://1234567890123456789012", "out of range 0..255"},
      {"serial too short", "radio://ABCDE", "neither a decimal index nor a serial"},
      {"serial not hex", "radio://ABCDEFG", "neither a decimal index nor a serial"},
      {"wildcard dongle unsupported", "radio://*/80", "neither a decimal index nor a serial"},
      {"channel out of range", "radio://0/130", "channel 130 out of range 0..125"},
      {"channel negative", "radio://0/-1", "channel '-1' is not a decimal number"},
      {"channel empty", "radio://0//2M", "channel is empty"},
      {"channel with space", "radio://0/ 80", "channel ' 80' is not a decimal number"},
      {"channel huge", "radio://0/99999999999999999999999", "out of range 0..125"},
      {"unknown rate", "radio://0/80/3M", "data rate '3M' unknown"},
      {"rate empty", "radio://0/80//E7", "data rate is empty"},
      {"address empty (trailing slash)", "radio://0/80/2M/", "address is empty"},
      {"address not hex", "radio://0/80/2M/E7E7XYZ", "address 'E7E7XYZ' is not hexadecimal"},
      {"address 0x prefix", "radio://0/80/2M/0xE7", "is not hexadecimal"},
      {"address too long", "radio://0/80/2M/E7E7E7E7E7E7", "has 12 hex digits, at most 10"},
      {"too many parts", "radio://0/80/2M/E7E7E7E7E7/1", "too many path parts"},
      {"empty query", "radio://0/80/2M/E7E7E7E7E7?", "empty option list"},
      {"empty option", "radio://0/80/2M/E7E7E7E7E7?safelink=0&", "empty option in query"},
      {"option without value", "radio://0/80/2M/E7E7E7E7E7?safelink", "has no value"},
      {"unknown option", "radio://0/80/2M/E7E7E7E7E7?broadcast=1", "option 'broadcast' unknown"},
      {"bad option value", "radio://0/80/2M/E7E7E7E7E7?safelink=2",
       "option safelink=2: value must be 0 or 1"},
      {"duplicate option", "radio://0?safelink=0&safelink=0", "option 'safelink' given twice"},
      {"way too long",
       "radio://0/80/2M/E7E7E7E7E7?safelink=0&autoping=0&ackfilter=0&safelink=0&autoping=0&"
       "ackfilter=0&safelink=0&autoping=0&ackfilter=0&safelink=0&autoping=0&ackfilter=0&safelink="
       "0&autoping=0&ackfilter=0&safelink=0&autoping=0&ackfilter=0&safelink=0&autoping=0&ackfilter"
       "=0&safelink=0&autoping=0&ackfilter=0",
       "longer than 256 characters"},
  };
  for (const auto& row : rows) {
    SUBCASE(std::string(row.legend).c_str()) {
      auto r = parse_uri(row.uri);
      REQUIRE_FALSE(r.has_value());
      INFO("error: " << r.error());
      CHECK(r.error().find(row.message_part) != std::string::npos);
      CHECK(r.error().rfind("invalid URI \"", 0) == 0);
    }
  }
}

TEST_CASE("DataRate to_string") {
  CHECK(to_string(DataRate::rate_250k) == "250K");
  CHECK(to_string(DataRate::rate_1m) == "1M");
  CHECK(to_string(DataRate::rate_2m) == "2M");
}

TEST_CASE("default RadioUri is the firmware default link") {
  const RadioUri u;
  CHECK(u.to_string() == "radio://0/80/2M/E7E7E7E7E7");
  CHECK(u.channel == flockd::crtp::kDefaultChannel);
  CHECK(u.address == flockd::crtp::kDefaultAddress);
}

TEST_CASE("udp:// URIs: CrazySim's links, on the virtual dongle UDP") {
  const auto u = parse_uri("udp://127.0.0.1:19850");
  REQUIRE(u.has_value());
  REQUIRE(u->udp.has_value());
  CHECK(u->udp->host == "127.0.0.1");
  CHECK(u->udp->port == 19850);
  CHECK(std::get<std::string>(u->dongle) == "UDP");
  CHECK(u->address == 0xE7E7E74D8Aull);  // 19850 = 0x4D8A
  CHECK_FALSE(u->safelink);              // no radio chip to keep it
  CHECK(u->to_string() == "udp://127.0.0.1:19850");
  CHECK(parse_uri(u->to_string()).value() == *u);
  CHECK(parse_uri("UDP://10.0.0.2:1").value().udp->port == 1);

  const std::vector<std::pair<std::string_view, std::string_view>> bad = {
      {"udp://127.0.0.1", "expected udp://<IPv4 address>:<port>"},
      {"udp://localhost:19850", "is not an IPv4 address"},
      {"udp://127.0.0:19850", "is not an IPv4 address"},
      {"udp://127.0.0.256:19850", "is not an IPv4 address"},
      {"udp://1.2.3.4.5:19850", "is not an IPv4 address"},
      {"udp://127.0.0.1:0", "not a number in 1..65535"},
      {"udp://127.0.0.1:65536", "not a number in 1..65535"},
      {"udp://127.0.0.1:19x50", "not a number in 1..65535"},
      {"udp://127.0.0.1:", "not a number in 1..65535"},
  };
  for (const auto& row : bad) {
    INFO(row.first);  // (not a structured binding: clang 14 cannot capture one in INFO)
    const auto r = parse_uri(row.first);
    REQUIRE_FALSE(r.has_value());
    CHECK(r.error().find(row.second) != std::string::npos);
  }
}
