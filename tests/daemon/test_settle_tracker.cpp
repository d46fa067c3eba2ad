// SettleTracker on synthetic series of "the farthest member from its slot", answers by hand.
#include <doctest/doctest.h>

#include <cmath>

#include "daemon/settle_tracker.hpp"

using flockd::daemon::SettleTracker;

TEST_SUITE("settle tracker") {
  TEST_CASE("settled at the first sample after which every later one is within") {
    SettleTracker loose(0.10), tight(0.05);
    // Within 0.10 at 0.2 s, out again at 0.3 s, within for good from 0.4 s; within 0.05
    // (the bound included) from 0.5 s.
    const double series[][2] = {{0.0, 0.50}, {0.1, 0.20}, {0.2, 0.09}, {0.3, 0.12},
                                {0.4, 0.08}, {0.5, 0.05}, {0.6, 0.03}};
    for (const auto& s : series) {
      loose.add(s[0], s[1]);
      tight.add(s[0], s[1]);
    }
    REQUIRE(loose.within_since().has_value());
    CHECK(*loose.within_since() == doctest::Approx(0.4));
    CHECK(loose.within_for() == doctest::Approx(0.2));
    REQUIRE(tight.within_since().has_value());
    CHECK(*tight.within_since() == doctest::Approx(0.5));
    CHECK(tight.farthest() == doctest::Approx(0.03).scale(0));
  }

  TEST_CASE("a member leaving again starts the run again; closing makes the answer final") {
    SettleTracker t(0.10);
    t.add(1.0, 0.05);
    CHECK(*t.within_since() == doctest::Approx(1.0));
    t.add(1.1, 0.11);  // out: not settled
    CHECK_FALSE(t.within_since().has_value());
    CHECK(t.within_for() == 0.0);
    t.add(1.2, 0.10);  // the bound counts as within
    t.add(1.3, 0.02);
    t.close();
    t.add(1.4, 0.50);  // after the window: ignored
    CHECK(t.closed());
    CHECK(*t.within_since() == doctest::Approx(1.2));
    CHECK(t.farthest() == doctest::Approx(0.02).scale(0));
  }

  TEST_CASE("never within before the window closes: no settle time") {
    SettleTracker t(0.05);
    CHECK_FALSE(t.sampled());
    t.add(0.0, 0.30);
    t.add(0.1, 0.06);
    t.add(0.2, INFINITY);  // a member's position unknown counts as away
    t.close();
    CHECK_FALSE(t.within_since().has_value());
    CHECK(std::isinf(t.farthest()));
  }
}
