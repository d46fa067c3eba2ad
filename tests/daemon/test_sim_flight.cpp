// The demo flown on the mock radio through the real links and schedulers: the metrics the
// formation engine promises, and the lag of position-only setpoints the paper measured.
#include <doctest/doctest.h>

#include "config/config_loader.hpp"
#include "crtp/uri.hpp"
#include "daemon/flight_planner.hpp"
#include "daemon/mock_swarm.hpp"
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
      CHECK(m.cohesion[i].mean() == doctest::Approx(1.0).epsilon(0.02).scale(0));  // d_max 1.0
      for (std::size_t j = 0; j < 3; ++j) {
        if (j == i) continue;
        // A triangle of circumradius 1: sides sqrt(3), within 2 %.
        CHECK(m.separation[i][j].mean() == doctest::Approx(std::sqrt(3.0)).epsilon(0.02).scale(0));
      }
      CHECK(r.ack_rate[i] > 0.99);
      CHECK(r.setpoints_sent[i] > 4000);
    }
    CHECK(m.min_separation >= 0.5);  // d_min over the whole flight, assembly included
  }

  TEST_CASE("a drone set down at 90 degrees flies as well: its filter starts at its heading") {
    // Positions alone make yaw only weakly observable to the Kalman filter, which starts at
    // yaw 0 unless told (kalman.initialYaw). flockd writes it from initial_yaw; written 0
    // instead (as before flockd did), cf2 flies its first metres on a yaw estimate a quarter
    // turn off.
    const auto told = fly({{"drones[1].initial_yaw", "90"}});
    const auto untold = fly(
        {{"drones[1].initial_yaw", "90"}, {"drones[1].firmware_params", "{kalman.initialYaw: 0}"}});
    CHECK(told.max_reference_error < 0.05);
    CHECK(told.metrics.reference_error[1].mean() < 0.05);
    CHECK(untold.max_reference_error > 0.5);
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

TEST_SUITE("sim_flight") {
  TEST_CASE("the real world's spread: drawn per drone from the seed, reproducible, and flown") {
    auto cfg = config::load_config(FLOCKD_SOURCE_DIR "/config/examples/demo.yaml");
    REQUIRE(cfg.has_value());
    const auto uri = [&](std::size_t i) { return *crtp::parse_uri(cfg->drones[i].uri); };
    const auto a0 = daemon::simulated_crazyflie_config(*cfg, 0, uri(0));
    const auto a1 = daemon::simulated_crazyflie_config(*cfg, 1, uri(1));
    // The defaults: 2 % of mass, 3 % of motor thrust, gusts of 0.1 m/s.
    CHECK(a0.dynamics.mass != a1.dynamics.mass);
    CHECK(std::abs(a0.dynamics.mass / 0.027 - 1.0) <= 3 * 0.02 + 1e-12);
    CHECK(a0.dynamics.motor_gain[0] != a0.dynamics.motor_gain[1]);
    for (double g : a0.dynamics.motor_gain) CHECK(std::abs(g - 1.0) <= 3 * 0.03 + 1e-12);
    CHECK(a0.dynamics.gust_std == 0.1);
    // The same seed, the same airframe; another seed, another.
    const auto again = daemon::simulated_crazyflie_config(*cfg, 0, uri(0));
    CHECK(again.dynamics.mass == a0.dynamics.mass);
    CHECK(again.dynamics.motor_gain == a0.dynamics.motor_gain);
    auto other = *cfg;
    other.simulation.seed = 2;
    CHECK(daemon::simulated_crazyflie_config(other, 0, uri(0)).dynamics.mass != a0.dynamics.mass);
    // None asked for: the nominal Crazyflie.
    auto none = *cfg;
    none.simulation.mass_spread = none.simulation.motor_spread = 0.0;
    const auto n0 = daemon::simulated_crazyflie_config(none, 0, uri(0));
    CHECK(n0.dynamics.mass == 0.027);
    CHECK(n0.dynamics.motor_gain == std::array<double, 4>{1.0, 1.0, 1.0, 1.0});

    // Flown: two seeds differ, one seed twice does not (a run is its seed).
    const auto s1 = fly({});
    const auto s1b = fly({});
    const auto s2 = fly({{"simulation.seed", "2"}});
    CHECK(s1.metrics.reference_error[0].mean() == s1b.metrics.reference_error[0].mean());
    CHECK(s1.metrics.reference_error[0].mean() != s2.metrics.reference_error[0].mean());
  }
}
