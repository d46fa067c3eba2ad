// The demo flown on the mock radio through the real links and schedulers: the metrics the
// formation engine promises, and the lag of position-only setpoints the paper measured.
#include <doctest/doctest.h>

#include "config/config_loader.hpp"
#include "daemon/flight_planner.hpp"
#include "daemon/sim_flight.hpp"

using namespace flockd;

namespace {

daemon::SimFlightResult fly(const std::vector<config::Override>& overrides) {
  auto cfg = config::load_config(FLOCKD_SOURCE_DIR "/config/examples/demo.yaml", overrides);
  REQUIRE_MESSAGE(cfg.has_value(), config::to_string(cfg.error()));
  auto flight = daemon::plan_flight(*cfg);
  REQUIRE(flight.has_value());
  auto flown = daemon::fly_on_mock(*cfg, flight->plan);
  REQUIRE_MESSAGE(flown.has_value(), (flown ? "" : flown.error()));
  return *flown;
}

}  // namespace

TEST_SUITE("sim_flight") {
  TEST_CASE("full-state setpoints: the formation flies within centimetres of its references") {
    const auto r = fly({});
    const auto& m = r.metrics;
    REQUIRE(m.cohesion.size() == 3);
    for (std::size_t i = 0; i < 3; ++i) {
      CAPTURE(i);
      CHECK(m.reference_error[i].count() > 3000);  // the whole steady-state window
      CHECK(m.reference_error[i].mean() < 0.05);
      CHECK(m.alignment[i].mean() < 0.05);
      CHECK(m.cohesion[i].mean() == doctest::Approx(1.0).epsilon(0.02));  // d_max 1.0
      for (std::size_t j = 0; j < 3; ++j) {
        if (j == i) continue;
        // A triangle of circumradius 1: sides sqrt(3), within 2 %.
        CHECK(m.separation[i][j].mean() == doctest::Approx(std::sqrt(3.0)).epsilon(0.02));
      }
      CHECK(r.ack_rate[i] > 0.99);
      CHECK(r.setpoints_sent[i] > 4000);
    }
    CHECK(m.min_separation >= 0.5);  // d_min over the whole flight, assembly included
  }

  TEST_CASE("position-only setpoints lag as a real Crazyflie does") {
    const auto full = fly({});
    const auto pos = fly({{"stream.setpoint", "position"}});
    for (std::size_t i = 0; i < 3; ++i) {
      CAPTURE(i);
      CHECK(pos.metrics.reference_error[i].mean() > 0.1);
      CHECK(pos.metrics.reference_error[i].mean() > 5.0 * full.metrics.reference_error[i].mean());
    }
  }

  TEST_CASE("the same seed flies the same flight") {
    const auto a = fly({});
    const auto b = fly({});
    CHECK(a.metrics.reference_error[0].mean() == b.metrics.reference_error[0].mean());
    CHECK(a.metrics.min_separation == b.metrics.min_separation);
  }
}
