// The battery watch: levels against samples written out by hand (times and volts), with
// the hold, the hysteresis, the latched critical and the implausible reading.
#include <doctest/doctest.h>

#include <cmath>

#include "daemon/battery_monitor.hpp"

namespace {

using flockd::daemon::BatteryLevel;
using flockd::daemon::BatteryMonitor;

// Warning 3.4 V, critical 3.2 V, held 1 s: the defaults.
BatteryMonitor monitor() {
  return BatteryMonitor({3.4, 3.2, 3.8}, 1.0);
}

}  // namespace

TEST_SUITE("battery monitor") {
  TEST_CASE("a good battery: ok at its first sample, no change after") {
    auto m = monitor();
    CHECK(m.level() == BatteryLevel::unknown);
    CHECK(m.sample(0.0, 3.9) == BatteryLevel::ok);
    for (int k = 1; k < 20; ++k) CHECK_FALSE(m.sample(0.5 * k, 3.9 - 0.01 * k).has_value());
    CHECK(m.level() == BatteryLevel::ok);
    CHECK(m.volts() == doctest::Approx(3.71));
  }

  TEST_CASE("below warning for 1 s: warning; a dip shorter than the hold is not") {
    auto m = monitor();
    m.sample(0.0, 3.6);
    // A climb's sag: 0.5 s below, then back.
    CHECK_FALSE(m.sample(0.5, 3.35).has_value());
    CHECK_FALSE(m.sample(1.0, 3.35).has_value());  // 0.5 s below: not yet
    CHECK_FALSE(m.sample(1.5, 3.5).has_value());
    CHECK(m.level() == BatteryLevel::ok);
    // Then for good: below at 2.0, 2.5, and at 3.0 it has been 1 s.
    CHECK_FALSE(m.sample(2.0, 3.39).has_value());
    CHECK_FALSE(m.sample(2.5, 3.38).has_value());
    CHECK(m.sample(3.0, 3.37) == BatteryLevel::warning);
  }

  TEST_CASE("a warning clears only 50 mV above the level, held 1 s") {
    auto m = monitor();
    m.sample(0.0, 3.3);
    CHECK(m.sample(1.0, 3.3) == BatteryLevel::warning);
    CHECK_FALSE(m.sample(2.0, 3.44).has_value());  // above 3.4 but within the hysteresis
    CHECK_FALSE(m.sample(3.0, 3.44).has_value());
    CHECK_FALSE(m.sample(4.0, 3.46).has_value());  // 3.45 and up: the clearing starts
    CHECK(m.sample(5.0, 3.47) == BatteryLevel::ok);
  }

  TEST_CASE("below critical for 1 s: critical, from ok straight; it stays critical") {
    auto m = monitor();
    m.sample(0.0, 3.8);
    CHECK_FALSE(m.sample(0.5, 3.1).has_value());  // an injected sag of 0.7 V
    CHECK_FALSE(m.sample(1.0, 3.1).has_value());
    CHECK(m.sample(1.5, 3.1) == BatteryLevel::critical);
    // Landed, motors off: the voltage recovers; the battery is still the same battery.
    CHECK_FALSE(m.sample(5.0, 3.7).has_value());
    CHECK_FALSE(m.sample(6.0, 0.0).has_value());
    CHECK(m.level() == BatteryLevel::critical);
  }

  TEST_CASE("warning first, then critical: each after its own hold") {
    auto m = monitor();
    m.sample(0.0, 3.35);
    CHECK(m.sample(1.0, 3.3) == BatteryLevel::warning);
    CHECK_FALSE(m.sample(1.5, 3.15).has_value());  // below critical from 1.5 s
    CHECK_FALSE(m.sample(2.0, 3.15).has_value());
    CHECK(m.sample(2.5, 3.1) == BatteryLevel::critical);
  }

  TEST_CASE("a reading no battery gives is unmeasured, never critical") {
    auto m = monitor();
    CHECK(m.sample(0.0, 0.0) == BatteryLevel::unmeasured);  // no nRF sample (SITL)
    CHECK_FALSE(m.sample(5.0, 0.0).has_value());
    CHECK_FALSE(m.sample(6.0, std::nan("")).has_value());
    CHECK(m.level() == BatteryLevel::unmeasured);
    CHECK(m.sample(7.0, 4.1) == BatteryLevel::ok);
    // A zero among low readings does not extend their run: the hold starts again.
    CHECK_FALSE(m.sample(8.0, 3.1).has_value());
    CHECK(m.sample(8.5, 0.0) == BatteryLevel::unmeasured);
    CHECK(m.sample(9.0, 3.1) == BatteryLevel::ok);
    CHECK_FALSE(m.sample(9.5, 3.1).has_value());
    CHECK(m.sample(10.0, 3.1) == BatteryLevel::critical);
  }

  TEST_CASE("hold 0: the first sample below a level counts") {
    BatteryMonitor m({3.7, 3.5, 4.0}, 0.0);  // a type with a bigger battery's levels
    CHECK(m.sample(0.0, 3.6) == BatteryLevel::warning);
    CHECK(m.sample(0.1, 3.45) == BatteryLevel::critical);
  }
}
