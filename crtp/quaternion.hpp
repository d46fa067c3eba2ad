#pragma once
// "Smallest three" quaternion compression into 32 bits, as used by the full-state setpoint
// and the packed external pose (firmware quatcompress.h, MIT, J. A. Preiss).
//
// Layout: bits 31..30 = index of the largest |component| (0 x, 1 y, 2 z, 3 w); then three
// 10-bit fields for the other components in increasing index order (first in bits 29..20),
// each [sign bit 9][magnitude bits 8..0], magnitude = round(511 * |q_i| * sqrt(2)). The
// quaternion is implicitly negated so the dropped component is positive (q and -q are the
// same rotation).

#include <cstdint>

namespace flockd::crtp {

struct Quaternion {
  float x = 0.0f;
  float y = 0.0f;
  float z = 0.0f;
  float w = 1.0f;
  bool operator==(const Quaternion&) const = default;
};

// Normalises q first. q must be finite and non-zero (the encoders check); otherwise the
// identity is encoded.
std::uint32_t quat_compress(const Quaternion& q);

// Always returns a unit quaternion (up to the 9-bit resolution) with the dropped component
// >= 0, so the result may be -q of what was compressed.
Quaternion quat_decompress(std::uint32_t comp);

}  // namespace flockd::crtp
