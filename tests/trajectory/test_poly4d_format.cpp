// The poly4d layout against bytes worked out by hand from struct poly4d (pptraj.h): 33
// little-endian float32, x coefficients first, the duration last.
#include <doctest/doctest.h>

#include <cstdint>
#include <vector>

#include "trajectory/poly4d_format.hpp"

using namespace flockd::trajectory;

namespace {

Poly4dPiece sample_piece() {
  Poly4dPiece p;
  p.coeffs[0][0] = 1.0f;   // x(0) = 1 m
  p.coeffs[1][1] = -2.0f;  // y' = -2 m/s
  p.coeffs[2][0] = 0.5f;   // z(0) = 0.5 m
  p.coeffs[3][3] = 0.25f;  // yaw t^3 term
  p.duration = 2.0f;
  return p;
}

}  // namespace

TEST_SUITE("poly4d format") {
  TEST_CASE("one piece: 132 bytes, each field where struct poly4d puts it") {
    const std::vector<Poly4dPiece> pieces{sample_piece()};
    const auto bytes = encode_poly4d(pieces);
    REQUIRE(bytes.size() == 132);
    std::vector<std::uint8_t> want(132, 0);
    auto put = [&want](std::size_t at, std::uint8_t b2, std::uint8_t b3) {
      want[at + 2] = b2;
      want[at + 3] = b3;
    };
    put(0, 0x80, 0x3F);    // 1.0f = 0x3F800000, x p[0]
    put(36, 0x00, 0xC0);   // -2.0f = 0xC0000000, y p[1]: 32 + 4
    put(64, 0x00, 0x3F);   // 0.5f = 0x3F000000, z p[0]
    put(108, 0x80, 0x3E);  // 0.25f = 0x3E800000, yaw p[3]: 96 + 12
    put(128, 0x00, 0x40);  // 2.0f = 0x40000000, the duration
    CHECK(bytes == want);
    const auto back = decode_poly4d(bytes, 1);
    REQUIRE(back);
    CHECK(back->at(0) == sample_piece());
  }

  TEST_CASE("pieces follow each other; a short image is refused with the sizes") {
    Poly4dPiece second = sample_piece();
    second.duration = 0.5f;
    const std::vector<Poly4dPiece> pieces{sample_piece(), second};
    const auto bytes = encode_poly4d(pieces);
    REQUIRE(bytes.size() == 264);
    CHECK(bytes[128 + 132 + 3] == 0x3F);  // 0.5f = 0x3F000000: the second duration's top byte
    const auto back = decode_poly4d(bytes, 2);
    REQUIRE(back);
    CHECK(*back == pieces);
    const auto short_read = decode_poly4d(std::span(bytes).first(263), 2);
    REQUIRE_FALSE(short_read);
    CHECK(short_read.error() == "poly4d: 2 pieces need 264 bytes, got 263");
  }

  TEST_CASE("definitions: inside the 4096 bytes, aligned, at least one piece") {
    CHECK(kMaxPoly4dPieces == 31);  // the firmware's comment: 4k stores 31 pieces
    CHECK(check_poly4d_definition(0, 31));
    CHECK(check_poly4d_definition(4096 - 132, 1));
    auto past = check_poly4d_definition(4096 - 128, 1);
    REQUIRE_FALSE(past);
    CHECK(past.error() ==
          "poly4d: 1 pieces at offset 3968 end at byte 4100, past the 4096 bytes of trajectory "
          "memory");
    CHECK_FALSE(check_poly4d_definition(0, 32));
    auto unaligned = check_poly4d_definition(2, 1);
    REQUIRE_FALSE(unaligned);
    CHECK(unaligned.error() == "poly4d: offset 2 is not 4-byte aligned");
    CHECK_FALSE(check_poly4d_definition(0, 0));
    CHECK_FALSE(check_poly4d_definition(0, 256));
  }
}
