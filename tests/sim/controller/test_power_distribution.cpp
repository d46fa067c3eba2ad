// power_distribution_quadrotor.c worked by hand: m1 = T - r + p + y, m2 = T - r - p - y,
// m3 = T + r - p + y, m4 = T + r + p - y with r = roll / 2, p = pitch / 2 truncated;
// all lowered by the excess over 65535, then at least the idle thrust.
#include <doctest/doctest.h>

#include "sim/controller/power_distribution.hpp"

namespace {

using namespace flockd::sim;

Control control(float thrust, std::int16_t roll, std::int16_t pitch, std::int16_t yaw) {
  Control c;
  c.thrust = thrust;
  c.roll = roll;
  c.pitch = pitch;
  c.yaw = yaw;
  return c;
}

using Pwm = std::array<std::uint16_t, 4>;

}  // namespace

TEST_CASE("power distribution: thrust alone goes to all four motors") {
  const MotorPwm m = power_distribution(control(36000, 0, 0, 0));
  CHECK(m.pwm == Pwm{36000, 36000, 36000, 36000});
  CHECK_FALSE(m.capped);
}

TEST_CASE("power distribution: roll, pitch and yaw mixing") {
  // roll 1000 -> r 500: right side (m1, m2) down, left (m3, m4) up
  CHECK(power_distribution(control(36000, 1000, 0, 0)).pwm == Pwm{35500, 35500, 36500, 36500});
  // pitch 1000 -> p 500: front (m1, m4) up
  CHECK(power_distribution(control(36000, 0, 1000, 0)).pwm == Pwm{36500, 35500, 35500, 36500});
  // yaw 200: m1, m3 up, m2, m4 down (not halved)
  CHECK(power_distribution(control(36000, 0, 0, 200)).pwm == Pwm{36200, 35800, 36200, 35800});
}

TEST_CASE("power distribution: halving truncates towards zero") {
  // 1001 / 2 = 500.5 -> 500; -1001 / 2 = -500.5 -> -500
  CHECK(mix_legacy(control(36000, 0, 1001, 0)) ==
        std::array<std::int32_t, 4>{36500, 35500, 35500, 36500});
  CHECK(mix_legacy(control(36000, -1001, 0, 0)) ==
        std::array<std::int32_t, 4>{36500, 36500, 35500, 35500});
  // a fractional thrust is truncated: 36000.9 -> 36000
  CHECK(mix_legacy(control(36000.9f, 0, 0, 0))[0] == 36000);
}

TEST_CASE("power distribution: over 65535, all four drop by the excess") {
  const MotorPwm m = power_distribution(control(65000, 2000, 0, 0));
  // r 1000: 64000, 64000, 66000, 66000; excess 66000 - 65535 = 465
  CHECK(m.pwm == Pwm{63535, 63535, 65535, 65535});
  CHECK(m.capped);
  // Mellinger's unclamped 67965.48: 67965 each, excess 2430 -> 65535 each
  CHECK(power_distribution(control(67965.48f, 0, 0, 0)).pwm == Pwm{65535, 65535, 65535, 65535});
}

TEST_CASE("power distribution: below 0 (or the idle thrust) a motor is floored") {
  // p -500: m1 = 100 - 500 = -400 -> 0, m2 = 600, m3 = 600, m4 -400 -> 0
  CHECK(power_distribution(control(100, 0, -1000, 0)).pwm == Pwm{0, 600, 600, 0});
  // idle 3000: every motor at least 3000
  CHECK(power_distribution(control(100, 0, -1000, 0), 3000).pwm == Pwm{3000, 3000, 3000, 3000});
  // a negative thrust (Mellinger upside down) gives idle on all
  CHECK(power_distribution(control(-5000, 0, 0, 0), 2000).pwm == Pwm{2000, 2000, 2000, 2000});
}
