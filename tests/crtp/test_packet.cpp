#include <doctest/doctest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "crtp/packet.hpp"
#include "crtp/quaternion.hpp"
#include "test_helpers.hpp"

namespace {

using namespace flockd::crtp;
using namespace flockd::crtp::test;

}  // namespace

TEST_CASE("CRTP header byte: port << 4 | link bits << 2 | channel") {
  struct Row {
    const char* legend;
    Port port;
    std::uint8_t channel;
    std::uint8_t header;
  };
  const std::vector<Row> rows = {
      {"console 0:0", Port::console, 0, 0x00},
      {"param 2:3", Port::param, 3, 0x23},
      {"generic setpoint 7:0", Port::setpoint_generic, 0, 0x70},
      {"meta command 7:1", Port::setpoint_generic, 1, 0x71},
      {"high level 8:0", Port::setpoint_hl, 0, 0x80},
      {"supervisor 9:1", Port::supervisor, 1, 0x91},
      {"platform 13:1", Port::platform, 1, 0xD1},
      {"link null 15:3", Port::link, 3, 0xF3},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      CHECK(encode_header(row.port, row.channel) == row.header);
      const CrtpHeader h = decode_header(row.header);
      CHECK(h.port == static_cast<std::uint8_t>(row.port));
      CHECK(h.channel == row.channel);
      CHECK(h.link_bits == 0);
    }
  }
  SUBCASE("link bits are decoded and dropped") {
    CHECK(decode_header(0xFF) == CrtpHeader{15, 3, 3});
    CHECK(decode_header(0x2C) == CrtpHeader{2, 0, 3});
    CHECK(decode_header(0x78) == CrtpHeader{7, 0, 2});
    auto p = decode_packet(bytes({0x7C, 0x00}));
    REQUIRE(p.has_value());
    CHECK(p->port() == Port::setpoint_generic);
    CHECK(p->channel() == 0);
    CHECK(wire_of(*p) == bytes({0x70, 0x00}));
  }
}

TEST_CASE("CrtpPacket construction and wire form") {
  SUBCASE("payload of 30 bytes is the maximum") {
    const Bytes payload(30, 0xAB);
    auto p = CrtpPacket::make(Port::link, 0, payload);
    REQUIRE(p.has_value());
    CHECK(p->size() == 30);
    const Bytes w = wire_of(*p);
    REQUIRE(w.size() == 31);
    CHECK(w[0] == 0xF0);
    CHECK(Bytes(w.begin() + 1, w.end()) == payload);
  }
  SUBCASE("31 payload bytes are rejected") {
    auto p = CrtpPacket::make(Port::link, 0, Bytes(31, 0));
    REQUIRE_FALSE(p.has_value());
    CHECK(p.error().find("exceeds 30") != std::string::npos);
  }
  SUBCASE("channel 4 is rejected") {
    auto p = CrtpPacket::make(Port::link, 4, Bytes{});
    REQUIRE_FALSE(p.has_value());
    CHECK(p.error().find("channel 4") != std::string::npos);
  }
  SUBCASE("port 16 is rejected") {
    auto p = CrtpPacket::make(static_cast<Port>(16), 0, Bytes{});
    REQUIRE_FALSE(p.has_value());
    CHECK(p.error().find("port 16") != std::string::npos);
  }
  SUBCASE("empty payload") {
    auto p = CrtpPacket::make(Port::platform, 1, Bytes{});
    REQUIRE(p.has_value());
    CHECK(wire_of(*p) == bytes({0xD1}));
  }
  SUBCASE("default packet") {
    const CrtpPacket p;
    CHECK(p.port() == Port::console);
    CHECK(p.channel() == 0);
    CHECK(p.size() == 0);
  }
  SUBCASE("equality compares port, channel and payload") {
    CHECK(packet(bytes({0x70, 0x00})) == packet(bytes({0x70, 0x00})));
    CHECK_FALSE(packet(bytes({0x70, 0x00})) == packet(bytes({0x71, 0x00})));
    CHECK_FALSE(packet(bytes({0x70, 0x00})) == packet(bytes({0x70, 0x00, 0x00})));
  }
}

TEST_CASE("decode_packet rejects empty and oversized buffers") {
  auto empty = decode_packet(Bytes{});
  REQUIRE_FALSE(empty.has_value());
  CHECK(empty.error().find("empty") != std::string::npos);
  auto big = decode_packet(Bytes(32, 0x70));
  REQUIRE_FALSE(big.has_value());
  CHECK(big.error().find("32 bytes") != std::string::npos);
  auto unassigned = decode_packet(bytes({0xA1, 0x01}));  // port 10 is unused but valid
  REQUIRE(unassigned.has_value());
  CHECK(unassigned->port_number() == 10);
  CHECK(to_string(unassigned->port()) == "unassigned");
}

TEST_CASE("null header detection masks the link bits") {
  CHECK(is_null_header(0xFF));
  CHECK(is_null_header(0xF3));
  CHECK(is_null_header(0xF7));
  CHECK(is_null_header(0xFB));
  CHECK_FALSE(is_null_header(0xF0));
  CHECK_FALSE(is_null_header(0xF1));
  CHECK_FALSE(is_null_header(0x73));
}

TEST_CASE("Port to_string") {
  CHECK(to_string(Port::console) == "console");
  CHECK(to_string(Port::param) == "param");
  CHECK(to_string(Port::setpoint_rpyt) == "setpoint_rpyt");
  CHECK(to_string(Port::mem) == "mem");
  CHECK(to_string(Port::log) == "log");
  CHECK(to_string(Port::localization) == "localization");
  CHECK(to_string(Port::setpoint_generic) == "setpoint_generic");
  CHECK(to_string(Port::setpoint_hl) == "setpoint_hl");
  CHECK(to_string(Port::supervisor) == "supervisor");
  CHECK(to_string(Port::platform) == "platform");
  CHECK(to_string(Port::link) == "link");
}

TEST_CASE("quaternion compression: hand-computed vectors") {
  struct Row {
    const char* legend;
    Quaternion q;
    std::uint32_t comp;
  };
  // Worked by hand from quatcompress.h: index of the largest |q_i| in bits 31..30, then per
  // other component (increasing index) sign<<9 | round(511 * |q_i| * sqrt(2)).
  const std::vector<Row> rows = {
      // largest w (3), others 0 -> 3 << 30
      {"identity", {0.0f, 0.0f, 0.0f, 1.0f}, 0xC0000000u},
      // tie: the first (x) wins; mag = int(511 * 0.5 * sqrt 2 + 0.5) = 361 = 0x169
      {"all halves", {0.5f, 0.5f, 0.5f, 0.5f}, 0x1695A569u},
      // largest w; z: sign 1, mag int(511 * 0.6 * sqrt 2 + 0.5) = 434 = 0x1B2 -> 0x3B2
      {"negative z", {0.0f, 0.0f, -0.6f, 0.8f}, 0xC00003B2u},
      // largest x = -0.7 (tie with w, first wins), negative -> all signs flipped: y, z get
      // sign 1 (0x200 | 100 = 0x264), w gets sign 1 (0x200 | 506 = 0x3FA)
      {"tie and negate", {-0.7f, 0.1f, 0.1f, 0.7f}, 0x248923FAu},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      CHECK(quat_compress(row.q) == row.comp);
    }
  }
  SUBCASE("decompress the identity") {
    CHECK(quat_decompress(0xC0000000u) == Quaternion{0.0f, 0.0f, 0.0f, 1.0f});
  }
  SUBCASE("zero and non-finite quaternions encode the identity") {
    CHECK(quat_compress({0.0f, 0.0f, 0.0f, 0.0f}) == 0xC0000000u);
    CHECK(quat_compress({NAN, 0.0f, 0.0f, 1.0f}) == 0xC0000000u);
  }
  SUBCASE("garbage decompresses to a finite quaternion") {
    const Quaternion q = quat_decompress(0xFFFFFFFFu);
    CHECK(std::isfinite(q.x));
    CHECK(std::isfinite(q.y));
    CHECK(std::isfinite(q.z));
    CHECK(std::isfinite(q.w));
  }
}

TEST_CASE("quaternion compression round-trips within the 9-bit resolution") {
  std::mt19937 rng(12345);
  std::normal_distribution<float> n(0.0f, 1.0f);
  for (int i = 0; i < 2000; ++i) {
    Quaternion q{n(rng), n(rng), n(rng), n(rng)};
    const float norm = std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
    q = {q.x / norm, q.y / norm, q.z / norm, q.w / norm};
    const Quaternion d = quat_decompress(quat_compress(q));
    const float dot = q.x * d.x + q.y * d.y + q.z * d.z + q.w * d.w;
    // q and -q are the same rotation; align the sign before comparing components.
    const float s = dot < 0.0f ? -1.0f : 1.0f;
    INFO("q = " << q.x << " " << q.y << " " << q.z << " " << q.w);
    CHECK(std::fabs(dot) > 0.99999f);
    // One 9-bit step is sqrt(1/2) / 511 ~ 0.0014; the rebuilt component adds a little more.
    CHECK(std::fabs(s * d.x - q.x) < 0.003f);
    CHECK(std::fabs(s * d.y - q.y) < 0.003f);
    CHECK(std::fabs(s * d.z - q.z) < 0.003f);
    CHECK(std::fabs(s * d.w - q.w) < 0.003f);
  }
}
