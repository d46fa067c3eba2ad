// The compressed layout against bytes worked out by hand from pptraj_compressed.c: the
// 8-byte start, per piece a header (2 bits per axis), the duration in ms and the stored
// control points, and a piece of duration 0 at the end.
#include <doctest/doctest.h>

#include <cstdint>
#include <vector>

#include "trajectory/compressed_format.hpp"

using namespace flockd::trajectory;

namespace {

CompressedTrajectory sample() {
  CompressedTrajectory t;
  t.start = {100, -200, 300, 0};
  CompressedPiece p;
  p.duration_ms = 1500;
  p.axes[0] = {CompressedCurve::linear, {500}};
  p.axes[2] = {CompressedCurve::cubic, {310, 320, 330}};
  t.pieces.push_back(p);
  return t;
}

}  // namespace

TEST_SUITE("compressed format") {
  TEST_CASE("a linear x, a cubic z: 22 bytes by hand") {
    const auto bytes = encode_compressed(sample());
    REQUIRE(bytes);
    const std::vector<std::uint8_t> want{0x64, 0x00, 0x38, 0xFF, 0x2C, 0x01,
                                         0x00, 0x00,  // start 100, -200, 300 mm, yaw 0
                                         0x21,        // x linear (1), z cubic (2 << 4)
                                         0xDC, 0x05,  // 1500 ms
                                         0xF4, 0x01,  // x: 500 mm
                                         0x36, 0x01, 0x40, 0x01, 0x4A, 0x01,  // z: 310, 320, 330 mm
                                         0x00, 0x00, 0x00};                   // the end: duration 0
    CHECK(*bytes == want);
    CHECK(compressed_size(sample()) == 22);
    const auto back = decode_compressed(*bytes);
    REQUIRE(back);
    CHECK(*back == sample());
  }

  TEST_CASE("sizes: 59 bytes for a full piece, 45 with a constant yaw") {
    CompressedPiece p;
    p.duration_ms = 1000;
    for (auto& a : p.axes) a = {CompressedCurve::septic, std::vector<std::int16_t>(7, 1)};
    CHECK(compressed_piece_size(p) == 59);
    p.axes[3] = {};
    CHECK(compressed_piece_size(p) == 45);
    // The header of a septic x, y, z and a constant yaw: 3 | 3 << 2 | 3 << 4 = 0x3F.
    CompressedTrajectory t;
    t.pieces.push_back(p);
    const auto bytes = encode_compressed(t);
    REQUIRE(bytes);
    CHECK(bytes->at(8) == 0x3F);
    CHECK(bytes->size() == 8 + 45 + 3);
  }

  TEST_CASE("refused: a piece of duration 0, a point count not its curve's, too large") {
    auto t = sample();
    t.pieces[0].duration_ms = 0;
    auto r = encode_compressed(t);
    REQUIRE_FALSE(r);
    CHECK(r.error() == "compressed: piece 0 has duration 0 (the end marker)");
    t = sample();
    t.pieces[0].axes[2].points.pop_back();
    r = encode_compressed(t);
    REQUIRE_FALSE(r);
    CHECK(r.error() == "compressed: piece 0 z: a cubic curve stores 3 points, got 2");
    t = sample();
    CompressedPiece full;
    full.duration_ms = 100;
    for (auto& a : full.axes) a = {CompressedCurve::septic, std::vector<std::int16_t>(7, 0)};
    t.pieces.assign(70, full);  // 8 + 70 * 59 + 3 = 4141 bytes
    r = encode_compressed(t);
    REQUIRE_FALSE(r);
    CHECK(r.error() == "compressed: 4141 bytes, more than the 4096 of trajectory memory");
  }

  TEST_CASE("a walk that runs off the bytes before an end marker is an error") {
    auto bytes = *encode_compressed(sample());
    bytes.resize(bytes.size() - 3);  // no end marker
    auto r = decode_compressed(bytes);
    REQUIRE_FALSE(r);
    CHECK(r.error() ==
          "compressed: the pieces run past the end (19 bytes) at byte 19 without an end marker");
    bytes.resize(15);  // inside the piece's points
    r = decode_compressed(bytes);
    REQUIRE_FALSE(r);
    CHECK(r.error() == "compressed: piece 0 at byte 8 runs past the end (15 bytes)");
    CHECK_FALSE(decode_compressed(std::span(bytes).first(7)));
  }

  TEST_CASE("the curves' names and stored points") {
    CHECK(to_string(CompressedCurve::constant) == "constant");
    CHECK(to_string(CompressedCurve::septic) == "septic");
    CHECK(stored_points(CompressedCurve::linear) == 1);
    CHECK(stored_points(CompressedCurve::cubic) == 3);
  }
}
