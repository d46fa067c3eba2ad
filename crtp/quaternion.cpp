#include "crtp/quaternion.hpp"

#include <array>
#include <cmath>

namespace flockd::crtp {
namespace {

constexpr float kSqrt1_2 = 0.70710678118654752f;
constexpr std::uint32_t kMagMask = (1u << 9) - 1;  // 511

}  // namespace

std::uint32_t quat_compress(const Quaternion& q) {
  std::array<float, 4> v = {q.x, q.y, q.z, q.w};
  const float norm = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3]);
  if (!std::isfinite(norm) || norm <= 0.0f) return 3u << 30;  // identity
  for (float& c : v) c /= norm;

  // Strictly greater keeps the first of equal magnitudes, as the firmware does.
  std::uint32_t largest = 0;
  for (std::uint32_t i = 1; i < 4; ++i) {
    if (std::fabs(v[i]) > std::fabs(v[largest])) largest = i;
  }
  const bool negate = v[largest] < 0.0f;

  std::uint32_t comp = largest;
  for (std::uint32_t i = 0; i < 4; ++i) {
    if (i == largest) continue;
    const std::uint32_t sign = ((v[i] < 0.0f) != negate) ? 1u : 0u;
    // |v[i]| <= 1/sqrt(2) for a non-largest component; clamp so rounding cannot reach the
    // sign bit.
    auto mag = static_cast<std::uint32_t>(
        static_cast<float>(kMagMask) * (std::fabs(v[i]) / kSqrt1_2) + 0.5f);
    if (mag > kMagMask) mag = kMagMask;
    comp = (comp << 10) | (sign << 9) | mag;
  }
  return comp;
}

Quaternion quat_decompress(std::uint32_t comp) {
  std::array<float, 4> v{};
  const std::uint32_t largest = comp >> 30;
  float sum_squares = 0.0f;
  // The last-written field (lowest bits) belongs to the highest remaining index.
  for (int i = 3; i >= 0; --i) {
    if (static_cast<std::uint32_t>(i) == largest) continue;
    const std::uint32_t mag = comp & kMagMask;
    const bool negative = ((comp >> 9) & 1u) != 0;
    comp >>= 10;
    float c = kSqrt1_2 * static_cast<float>(mag) / static_cast<float>(kMagMask);
    if (negative) c = -c;
    v[static_cast<std::size_t>(i)] = c;
    sum_squares += c * c;
  }
  // Three fields of up to 1/sqrt(2) each can sum above 1 for garbage input: clamp.
  const float rest = 1.0f - sum_squares;
  v[largest] = rest > 0.0f ? std::sqrt(rest) : 0.0f;
  return {v[0], v[1], v[2], v[3]};
}

}  // namespace flockd::crtp
