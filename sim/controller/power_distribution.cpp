#include "sim/controller/power_distribution.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace flockd::sim {

namespace {

// Float to int32 as the Cortex-M4's VCVT does it: towards zero, saturating, NaN to 0.
std::int32_t to_int32_saturating(float v) {
  if (std::isnan(v)) return 0;
  constexpr float lo = -2147483648.0f;
  constexpr float hi = 2147483648.0f;  // 2^31: the first float past INT32_MAX
  if (v <= lo) return std::numeric_limits<std::int32_t>::min();
  if (v >= hi) return std::numeric_limits<std::int32_t>::max();
  return static_cast<std::int32_t>(v);
}

}  // namespace

std::array<std::int32_t, 4> mix_legacy(const Control& c) {
  // int16_t r = roll / 2.0f: halved in float, truncated towards zero.
  const auto r = static_cast<std::int16_t>(static_cast<float>(c.roll) / 2.0f);
  const auto p = static_cast<std::int16_t>(static_cast<float>(c.pitch) / 2.0f);
  const float fr = r;
  const float fp = p;
  const float fy = c.yaw;
  return {
      to_int32_saturating(c.thrust - fr + fp + fy), to_int32_saturating(c.thrust - fr - fp - fy),
      to_int32_saturating(c.thrust + fr - fp + fy), to_int32_saturating(c.thrust + fr + fp - fy)};
}

MotorPwm cap_motors(const std::array<std::int32_t, 4>& uncapped, std::uint32_t idle_thrust) {
  constexpr std::int64_t max_allowed = std::numeric_limits<std::uint16_t>::max();
  MotorPwm out;
  std::int64_t highest = 0;  // the firmware starts its search at 0
  for (const std::int32_t m : uncapped) highest = std::max<std::int64_t>(highest, m);
  std::int64_t reduction = 0;
  if (highest > max_allowed) {
    reduction = highest - max_allowed;
    out.capped = true;
  }
  // capMinThrust returns uint16_t: an idle thrust above 65535 wraps as in the firmware.
  const auto idle = static_cast<std::uint16_t>(idle_thrust);
  for (std::size_t i = 0; i < 4; ++i) {
    // 64-bit: a very negative motor minus a large reduction would overflow int32 (the
    // firmware wraps there; nothing flies in that corner).
    const std::int64_t v = uncapped[i] - reduction;
    out.pwm[i] = v < static_cast<std::int64_t>(idle_thrust) ? idle : static_cast<std::uint16_t>(v);
  }
  return out;
}

}  // namespace flockd::sim
